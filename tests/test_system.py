"""Shortcuts of the hot path: each must equal the plain formula it replaces.

The eye in logs and in one exponential (against the numpy reference path), identity MTFs
left out of chains only when their values are concrete, and the specialised System of an
eager call (the one-kernel arccos is held to 2 ulp by tests/test_elementary.py), balanced
materialisation, the padded ranges and cheap dispatch of eager calls, and the thermal eye
field that does not depend on the focal length.
"""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from ttpjax import eye  # noqa: E402
from ttpjax._numerics import as_float, materialise, materialise_rows  # noqa: E402
from ttpjax.mtf import Boost, Detector, Gaussian, Tabulated  # noqa: E402
from ttpjax.reference import eye as ref_eye  # noqa: E402
from ttpjax.system import Observer, chain_mtf  # noqa: E402

F_EYE = np.concatenate([[0.0], np.geomspace(1e-4, 30.0, 300)])  # cy/mrad at the eye


@pytest.mark.parametrize("lum", [1e-3, 0.05, 5.0, 300.0])
@pytest.mark.parametrize("eyes", [1, 2])
def test_eye_mtf_matches_reference(lum, eyes):
    got = np.asarray(eye.eye_mtf(F_EYE, lum, eyes))
    want = ref_eye.eye_mtf(F_EYE, lum, eyes, "appendix-e")
    # exp(-x) carries x times the rounding of x: x reaches ~500 in the far tail
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-300)
    assert got[0] == 1.0


@pytest.mark.parametrize("lum", [1e-3, 5.0, 300.0])
@pytest.mark.parametrize("eyes", [1, 2])
def test_log_ctf_of_the_eye_matches_reference(lum, eyes):
    f = F_EYE[(F_EYE > 0.0) & (F_EYE < 5.0)]  # the reference overflows far beyond
    obs = Observer(field_deg=8.0, eyes=eyes)
    got = np.asarray(eye.observer_log_ctf(obs, f, lum, 3.0))
    want = np.log(ref_eye.ctf_eye(f, lum, 8.0, eyes, "barten"))
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(np.asarray(eye.observer_ctf(obs, f, lum, 3.0)), np.exp(want),
                               rtol=1e-12)
    fit = Observer(ctf_model="fit-5fl", mtf_model="fit-5fl")
    np.testing.assert_allclose(np.asarray(eye.observer_log_ctf(fit, f, 5.0, 4.0)),
                               np.log(ref_eye.ctf_eye(f, 5.0, model="fit-5fl", magnification=4.0)),
                               rtol=1e-13, atol=1e-13)


def test_eye_mtf_gradient_is_finite_at_zero_frequency():
    g = jax.grad(lambda f, lum: eye.eye_mtf(f, lum).sum(), argnums=(0, 1))(jnp.asarray(F_EYE), 5.0)
    assert np.all(np.isfinite(np.asarray(g[0]))) and np.isfinite(float(g[1]))
    assert float(g[0][0]) == 0.0


def test_as_float_keeps_constants_concrete_under_jit():
    seen = {}

    @jax.jit
    def f(x):
        seen["constant"] = isinstance(as_float(2.0), jax.core.Tracer)
        seen["traced"] = isinstance(as_float(x), jax.core.Tracer)
        return x

    f(1.0)
    assert seen == {"constant": False, "traced": True}


def test_identity_components_are_left_out_only_when_concrete():
    f = jnp.linspace(0.0, 20.0, 57)
    det = Detector(0.05)
    assert Gaussian(0.0).is_identity() and Boost(1.0, 0.1).is_identity()
    assert not Gaussian(1e-3).is_identity() and not Boost(1.5, 0.1).is_identity()
    # values equal the product with the identities evaluated
    np.testing.assert_array_equal(np.asarray(chain_mtf((Gaussian(0.0), det, Boost(1.0, 0.1)), f)),
                                  np.asarray(det(f)))
    flags = {}

    def p(gain, sigma):
        chain = (Boost(gain, 0.1), Gaussian(sigma), det)
        flags["identity"] = [c.is_identity() for c in chain]
        return chain_mtf(chain, f).sum()

    # traced leaves (swept or differentiated) are never dropped: d/dgain at gain = 1
    g_gain, g_sigma = jax.grad(p, argnums=(0, 1))(1.0, 0.0)
    assert flags["identity"] == [False, False, False]
    want = np.sum((1.0 - np.cos(2 * np.pi * 0.1 * np.asarray(f))) / 2 * np.asarray(det(f)))
    assert float(g_gain) == pytest.approx(want, rel=1e-12)
    assert float(g_sigma) == 0.0  # d exp(-2 pi^2 s^2 f^2)/ds = 0 at s = 0

    @jax.jit
    def built_inside(x):
        chain = (Gaussian(0.0), Boost(1.0, x), det)
        flags["inside"] = [c.is_identity() for c in chain]
        return chain_mtf(chain, f)

    built_inside(0.1)
    assert flags["inside"] == [True, True, False]


def test_tabulated_may_exceed_one_reads_its_table():
    x = [0.5, 1.0, 2.0]
    assert not Tabulated(x, [0.9, 0.5, 0.0]).may_exceed_one
    assert Tabulated(x, [1.2, 0.5, 0.0]).may_exceed_one
    assert Tabulated(x, [0.5, -1.1, 0.0]).may_exceed_one
    flag = {}

    @jax.jit
    def traced(y):
        flag["v"] = Tabulated(jnp.asarray(x), y).may_exceed_one
        return y

    traced(jnp.asarray([0.9, 0.5, 0.0]))
    assert flag["v"] is True


def test_materialise_keeps_every_row():
    rng = np.random.default_rng(3)
    rows = [jnp.asarray(rng.normal(size=n)) for n in (7, 5, 9, 3, 8)]  # 5 rows: 3 + 2
    for out in (materialise_rows(*rows), jax.jit(materialise_rows)(*rows)):
        assert len(out) == 5
        for a, b in zip(out, rows):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    one = jnp.asarray(rng.normal(size=(1, 11)))
    np.testing.assert_array_equal(np.asarray(jax.jit(materialise)(one)), np.asarray(one))
    np.testing.assert_array_equal(np.asarray(materialise_rows(one[0])[0]), np.asarray(one[0]))


def test_thermal_eye_field_does_not_depend_on_focal_length():
    from ttpjax.scenarios import build, load_config, set_path

    cfg = load_config("exp25-mwir")
    obs = {fo: build(set_path(cfg, "imager.focal_length_cm", fo)).imager.observer.field_deg
           for fo in (11.0, 22.0, 44.0)}
    assert len({float(v) for v in obs.values()}) == 1
    im = build(cfg).imager
    want = im.display.field_deg(float(im.fov_h_mrad / im.fov_v_mrad))
    assert float(obs[22.0]) == pytest.approx(float(want), rel=1e-15)


def test_reconstruction_overshoots_only_with_negative_taps():
    from ttpjax.mtf import Reconstruction

    assert not Reconstruction(0.1).may_exceed_one
    assert not Reconstruction(0.1, "fir", [1.0, 1.0]).may_exceed_one
    eq_a1 = Reconstruction.eq_a1(0.2)
    assert eq_a1.may_exceed_one  # Eq A-1 has negative taps
    f = jnp.linspace(0.0, 40.0, 4001)
    assert float(jnp.max(jnp.abs(Reconstruction(0.1, "fir", [0.3, 1.0, 0.3])(f)))) <= 1.0 + 1e-15


def _small_system(gain_h):
    from ttpjax.system import NoiseSource, System

    post_h = (Boost(gain_h, 0.05), Gaussian(0.0), Detector(0.05))
    post_v = (Gaussian(0.0), Tabulated([2.0, 8.0], [0.9, 0.2]))
    return System(h_pre=(Detector(0.05),), h_post=post_h, v_pre=(Gaussian(0.02),),
                  v_post=post_v, noise=(NoiseSource(1e-5, post_h, post_v),),
                  luminance_fL=5.0, magnification=4.0)


def test_evaluate_skips_identities_and_matches_the_fully_traced_model(monkeypatch):
    import equinox as eqx

    import ttpjax
    from ttpjax import mtf

    system, target, task = _small_system(1.0), ttpjax.Target(2.0, 0.3), ttpjax.Task(10.0)
    r = jnp.asarray([0.3, 1.0, 3.0])
    calls = []
    boost = mtf.Boost.__call__
    monkeypatch.setattr(mtf.Boost, "__call__", lambda self, f: calls.append(1) or boost(self, f))
    # every leaf traced: nothing is known, so the boost (gain 1) and the peak search run
    full = eqx.filter_jit(lambda s: ttpjax.evaluate(s, target, task, r))(system).probability
    assert calls
    calls.clear()
    # eager: the System is specialised on its concrete values
    eager = ttpjax.evaluate(system, target, task, r).probability
    assert not calls

    def p(lum):
        return ttpjax.evaluate(eqx.tree_at(lambda s: s.luminance_fL, system, lum), target, task,
                               r).probability

    traced = jax.jit(p)(5.0)
    assert not calls  # inside a trace the concrete gain 1 is seen, and the boost skipped
    np.testing.assert_allclose(np.asarray(eager), np.asarray(full), rtol=1e-13)
    np.testing.assert_allclose(np.asarray(traced), np.asarray(full), rtol=1e-13)


@pytest.mark.parametrize("gain_h", [1.0, 2.5])
def test_specialise_prunes_identities_and_decides_the_peak_search(gain_h):
    import ttpjax
    from ttpjax.ctf import system_curves
    from ttpjax.system import specialise

    system = _small_system(gain_h)
    s = specialise(system)
    assert [type(c).__name__ for c in s.h_post] == ["Boost"] * (gain_h > 1) + ["Detector"]
    assert [type(c).__name__ for c in s.v_post] == ["Tabulated"]
    assert s.noise[0].h_filters == s.h_post and s.noise[0].v_filters == s.v_post
    assert s.peak_search == (gain_h > 1, False)
    grid = ttpjax.default_grid()
    curves = jax.jit(system_curves, static_argnums=1)
    got, want = curves(s, grid), curves(system, grid)
    assert (float(got.gain) < 1.0) == (gain_h > 1)  # the boost's peak is normalised
    for name in ("gain", "mtf_h", "mtf_v", "noise_h", "noise_v", "log_eye_h", "log_eye_v"):
        np.testing.assert_allclose(np.asarray(getattr(got, name)),
                                   np.asarray(getattr(want, name)), rtol=1e-13, atol=0.0)


def test_eager_evaluate_and_range_search_share_one_executable():
    import jax.monitoring

    import ttpjax

    imager, target, task = _small_system(2.5), ttpjax.Target(2.0, 0.3), ttpjax.Task(10.0)
    compiled = []

    def listen(event, _, **kw):
        if event.endswith("backend_compile_duration"):
            compiled.append(kw.get("fun_name", ""))

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        perf = ttpjax.evaluate(imager, target, task, jnp.asarray([0.5, 1.0, 2.0]))
        assert perf.probability.shape == (3,)
        assert any("_evaluate_compiled" in name for name in compiled)
        compiled.clear()
        r50, ok = ttpjax.range_at_probability(imager, target, task, 0.5)
        long = ttpjax.evaluate(imager, target, task, jnp.geomspace(0.1, 10.0, 32))
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
    assert not any("_evaluate_compiled" in name for name in compiled)  # 3 ranges ran as 32
    assert bool(ok)
    at = ttpjax.evaluate(imager, target, task, jnp.asarray([float(r50)])).probability
    assert float(at[0]) == pytest.approx(0.5, abs=1e-10)
    # the padded ranges are cut off, and each range is evaluated on its own
    np.testing.assert_array_equal(np.asarray(long.probability)[[15]],
                                  np.asarray(ttpjax.evaluate(imager, target, task,
                                                             long.range_km[15:16]).probability))
    p = np.asarray(long.probability)
    assert np.all(np.diff(p) <= 0.0) and p[-1] < 0.5 < p[0]


def test_flat_jit_traces_arrays_and_keeps_the_rest_static():
    from ttpjax._dispatch import flat_jit, flatten, unflatten

    def tree(a, b):
        return {"a": a, "b": b}, (None, "x"), np.arange(2.0)

    key, arrays = flatten(tree(jnp.ones(3), 2.0))
    assert len(arrays) == 2
    back = unflatten(key, arrays)
    assert back[0]["b"] == 2.0 and isinstance(back[0]["b"], float) and back[1] == (None, "x")
    traces = []

    @flat_jit
    def f(t):
        traces.append(t[0]["b"])
        assert isinstance(t[0]["b"], float)  # static: known while tracing
        return t[0]["a"] * t[0]["b"] + t[2].sum()

    np.testing.assert_array_equal(np.asarray(f(tree(jnp.ones(3), 2.0))), [3.0, 3.0, 3.0])
    np.testing.assert_array_equal(np.asarray(f(tree(jnp.zeros(3), 2.0))), [1.0, 1.0, 1.0])
    assert traces == [2.0]  # new array values: no new trace
    f(tree(jnp.zeros(3), 3.0))
    assert traces == [2.0, 3.0]  # a new static value: a new trace
    k, a = flatten((tree(jnp.full(3, 2.0), 3.0),))
    np.testing.assert_array_equal(np.asarray(f.flat(k, a)), [7.0, 7.0, 7.0])
