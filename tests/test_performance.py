"""P against range: monotone in range, finite gradients everywhere, the range at P as a root
with its implicit-function derivative, smooth in the parameters, the band limit, the eager
executable shared by evaluate and the range search, and bad input."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ttpjax
from tests.test_system import _small_system
from ttpjax.mtf import Detector, Gaussian
from ttpjax.performance import ModelValidityWarning

GRID = ttpjax.default_grid()
TARGET = ttpjax.Target(size_m=3.0, contrast=0.2)
TASK = ttpjax.Task(v50=20.0)
ATM = ttpjax.Atmosphere.from_transmission(0.85, 3.0)


def _imager(**changes):
    im = ttpjax.report_4_5_imager(sampled=True)
    for name, value in changes.items():
        im = eqx.tree_at(lambda m, n=name: getattr(m, n), im, jnp.asarray(value, float))
    return im


def test_ttp_and_probability_fall_with_range():
    r = jnp.geomspace(0.2, 20.0, 32)  # the range search's executable (32 ranges)
    perf = ttpjax.evaluate(_imager(), TARGET, TASK, r, atmosphere=ATM)
    assert np.all(np.diff(np.asarray(perf.ttp)) < 0)
    assert np.all(np.diff(np.asarray(perf.probability)) < 0)
    assert np.all((np.asarray(perf.probability) >= 0) & (np.asarray(perf.probability) <= 1))


def _p_of(params, range_km):
    lum, smag, psd, contrast = params
    im = eqx.tree_at(
        lambda m: (m.luminance_fL, m.magnification, m.noise_psd), _imager(), (lum, smag, psd)
    )
    return ttpjax.probability(im, ttpjax.Target(3.0, contrast), TASK, range_km[None],
                              atmosphere=ATM)[0]


_value_and_grad_p = jax.jit(jax.value_and_grad(_p_of))  # one compile for all cases below


@pytest.mark.slow
def test_no_band_gives_zero_and_finite_gradient():
    # Contrast far below the CTF everywhere: TTP = 0, P = 0, gradients finite.
    val, grad = _value_and_grad_p(jnp.array([5.0, 10.0, 0.0054**2, 1e-6]), jnp.asarray(2.0))
    assert float(val) == 0.0
    assert np.all(np.isfinite(np.asarray(grad)))


@pytest.mark.slow
@pytest.mark.parametrize("range_km", [0.05, 1.0, 3.0, 30.0])  # P near 1, middle, near 0
def test_gradients_finite_everywhere(range_km):
    x = jnp.array([5.0, 10.0, 0.0054**2, 0.2])
    val, grad = _value_and_grad_p(x, jnp.asarray(range_km))
    assert np.isfinite(float(val)) and np.all(np.isfinite(np.asarray(grad)))


@pytest.mark.slow
def test_diffraction_and_detector_chain_is_finite_beyond_cutoff(debug_nans):
    # Optics cutoff inside the grid: MTF exactly 0 beyond it must not give NaN or inf.
    from ttpjax.mtf import Diffraction

    im = eqx.tree_at(lambda m: m.h_pre, _imager(), (Diffraction(4.0, 20.0), Detector(0.067)))

    def p(lum):
        return ttpjax.probability(eqx.tree_at(lambda m: m.luminance_fL, im, lum), TARGET, TASK,
                                  jnp.array([1.0]))[0]

    assert np.isfinite(float(jax.grad(p)(5.0)))


def _r50(x):
    """R50 (km) of the report 4.5 imager at luminance x[0] (fL), target contrast x[1]."""
    return ttpjax.range_at_probability(_imager(luminance_fL=x[0]), ttpjax.Target(3.0, x[1]),
                                       TASK, 0.5, atmosphere=ATM)[0]


_r50_grad = jax.jit(jax.grad(_r50))  # one compile for the two tests below


def test_range_at_probability_is_root_and_differentiable():
    r50, ok = ttpjax.range_at_probability(_imager(), TARGET, TASK, 0.5, atmosphere=ATM)
    assert bool(ok)
    p = ttpjax.probability(_imager(), TARGET, TASK, jnp.array([float(r50)]), atmosphere=ATM)
    assert float(p[0]) == pytest.approx(0.5, abs=1e-10)

    def f(lum):
        return float(_r50(jnp.array([lum, TARGET.contrast])))

    h = 1e-4
    fd = (f(5.0 + h) - f(5.0 - h)) / (2 * h)
    # Implicit-function derivative vs central difference of the same function.
    assert float(_r50_grad(jnp.array([5.0, TARGET.contrast]))[0]) == pytest.approx(fd, rel=1e-5)


def test_r50_outside_the_bracket_returns_the_end():
    """Documented (performance.range_at_probability): when p is not reached inside
    [r_min, r_max] the nearer end is returned, bracketed False, gradient 0. Here P(10 m) is
    already ~0 (contrast 1e-4), so R50 should be r_min = 0.01 km."""
    target = ttpjax.Target(3.0, 1e-4)
    p = ttpjax.probability(_imager(), target, TASK, jnp.array([0.01]), atmosphere=ATM)
    assert float(p[0]) < 1e-6
    r, ok = ttpjax.range_at_probability(_imager(), target, TASK, 0.5, atmosphere=ATM)
    assert not bool(ok) and float(r) == pytest.approx(0.01, rel=1e-12)
    np.testing.assert_array_equal(np.asarray(_r50_grad(jnp.array([5.0, 1e-4]))), 0.0)


@pytest.mark.slow
def test_ttp_is_smooth_in_parameters_no_staircase():
    # A staircase (grid-snapped band edge) would make the finite difference jump with h.
    def ttp(lum):
        return ttpjax.evaluate(_imager(luminance_fL=lum), TARGET, TASK, jnp.array([1.0])).ttp[0]

    g = float(jax.grad(ttp)(5.0))
    for h in (1e-3, 1e-5):
        fd = float((ttp(5.0 + h) - ttp(5.0 - h)) / (2 * h))
        assert fd == pytest.approx(g, rel=1e-4)


@pytest.mark.slow
def test_band_limit_cuts_ttp():
    r = jnp.array([1.0])
    full = ttpjax.evaluate(_imager(), TARGET, TASK, r)
    cut = ttpjax.evaluate(_imager(), TARGET, TASK, r, band_limit_h=3.0, band_limit_v=3.0)
    assert float(cut.ttp[0]) < float(full.ttp[0])
    assert float(cut.n_johnson[0]) == pytest.approx(3.0 * 3.0 / 1.0, rel=1e-12)


@pytest.mark.slow
def test_vmap_sweep_of_1000_designs_compiles_once():
    traces = []

    def one(lum, psd):
        traces.append(1)
        im = eqx.tree_at(lambda m: (m.luminance_fL, m.noise_psd), _imager(), (lum, psd))
        return ttpjax.probability(im, TARGET, TASK, jnp.array([1.0, 2.0]))

    sweep = jax.jit(jax.vmap(one))
    rng = np.random.default_rng(0)
    for _ in range(2):
        lum = jnp.asarray(rng.uniform(1.0, 10.0, 1000))
        psd = jnp.asarray(rng.uniform(1e-6, 1e-4, 1000))
        out = sweep(lum, psd)
        assert out.shape == (1000, 2) and np.all(np.isfinite(np.asarray(out)))
    assert len(traces) == 1


def test_bad_ranges_rejected():
    for bad in ([0.0], [-1.0], [np.nan], []):
        with pytest.raises(ValueError, match="range_km"):
            ttpjax.evaluate(_imager(), TARGET, TASK, bad)


@pytest.mark.slow
def test_eager_evaluate_and_range_search_share_one_executable(no_compilation_cache):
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


def test_fill_factor_one_is_valid_and_detector_equals_pitch():
    pitch = 1 / 15
    im = eqx.tree_at(lambda m: m.h_pre, _imager(), (Gaussian.from_coefficient(0.035),
                                                      Detector(pitch)))
    perf = ttpjax.evaluate(im, ttpjax.Target(3.0, 0.2), ttpjax.Task(20.0), jnp.array([1.0]))
    assert np.isfinite(float(perf.probability[0]))
    assert float(Detector(pitch)(1.0 / pitch)) == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("lum", [1e-4, 5e3])
def test_luminance_outside_report_validity_warns(lum):
    im = eqx.tree_at(lambda m: m.luminance_fL, _imager(), jnp.asarray(lum))
    with pytest.warns(ModelValidityWarning, match="luminance_fL"):
        perf = ttpjax.evaluate(im, ttpjax.Target(3.0, 0.2), ttpjax.Task(20.0), jnp.array([1.0]))
    assert np.isfinite(float(perf.probability[0]))


@pytest.mark.parametrize("lum", [0.0, -1.0, float("nan")])
def test_nonpositive_luminance_is_an_error(lum):
    im = eqx.tree_at(lambda m: m.luminance_fL, _imager(), jnp.asarray(lum))
    with pytest.raises(ValueError, match="luminance_fL"):
        ttpjax.evaluate(im, ttpjax.Target(3.0, 0.2), ttpjax.Task(20.0), jnp.array([1.0]))
