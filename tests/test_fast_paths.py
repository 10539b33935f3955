"""Shortcuts of the hot path: each must equal the plain formula it replaces.

The eye in logs and in one exponential (against the numpy reference path), identity MTFs
left out of chains only when their values are concrete (the one-kernel arccos is held to
2 ulp by tests/test_elementary.py), balanced materialisation, and the thermal eye field
that does not depend on the focal length.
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


def test_traced_evaluate_skips_identities_and_matches_the_compiled_call(monkeypatch):
    import ttpjax
    from ttpjax import mtf
    from ttpjax.scenarios import build, load_config, set_path

    cfg = load_config("exp25-mwir")  # boost gain 1, no jitter, no display spot
    sc = build(cfg)
    r = jnp.asarray([0.54, 1.62, 3.24])
    kw = dict(atmosphere=sc.atmosphere, enhancement=sc.enhancement)
    calls = []
    boost = mtf.Boost.__call__
    monkeypatch.setattr(mtf.Boost, "__call__", lambda self, f: calls.append(1) or boost(self, f))
    eager = ttpjax.evaluate(sc.imager, sc.target, sc.task, r, **kw).probability
    assert calls  # its own jit traces every leaf: the boost is evaluated (and is 1)
    calls.clear()

    def p(f_number):
        s = build(set_path(cfg, "imager.f_number", f_number))
        return ttpjax.evaluate(s.imager, s.target, s.task, r, **kw).probability

    traced = jax.jit(p)(2.0)
    assert not calls  # inside a trace the concrete gain 1 is seen, and the boost skipped
    np.testing.assert_allclose(np.asarray(traced), np.asarray(eager), rtol=1e-13)
