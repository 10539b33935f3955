"""Exact derivatives at one design (ttpjax.design.sensitivity): jax.grad of the objectives
against fourth-order central differences of the numpy reference path, and the
elasticities' scaling law.
"""

import numpy as np
import pytest

from ttpjax import design
from ttpjax.grids import make_grid
from ttpjax.scenarios import load_config

FINE = 2048  # JAX grid for the gradient checks (the default 384 is ~1e-5 in derivatives)


def _reference_fd(problem, objective, theta, i, rel=1e-3):
    """Fourth-order central difference of the reference objective along parameter i."""
    h = rel * abs(theta[i])
    e = np.zeros_like(theta)
    e[i] = h

    def f(t):
        return design.reference_objective(problem.config_at(t), objective)

    return (-f(theta + 2 * e) + 8 * f(theta + e) - 8 * f(theta - e) + f(theta - 2 * e)) / (12 * h)


def _check_gradients(problem, objective, points, rtol):
    worst = 0.0
    for theta in points:
        v, g = problem.value_and_grad(theta)
        v_ref = design.reference_objective(problem.config_at(theta), objective)
        assert v == pytest.approx(v_ref, rel=1e-5)
        for i, path in enumerate(problem.paths):
            fd = _reference_fd(problem, objective, theta, i)
            err = abs(g[i] - fd) / abs(fd)
            worst = max(worst, err)
            assert np.isfinite(g[i])
            assert err < rtol, f"{path} at {theta}: grad {g[i]!r} vs reference FD {fd!r}"
    print(f"{objective}: worst relative gradient error vs reference FD {worst:.2e}")
    return worst


def _random_points(start, n, seed, spread=0.15):
    rng = np.random.default_rng(seed)
    return [start * np.exp(rng.uniform(-spread, spread, start.shape)) for _ in range(n)]


# slow: the reference-gradient registry's default subset (tests/design/
# test_reference_gradients.py) checks a generic gradient against the reference by default
@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:reference quad:scipy.integrate.IntegrationWarning")
def test_gradient_probability_matches_reference_fd(tight_reference):
    """jax.grad of P(2 km) (report-4.5, sampled generic imager) against 4th-order central
    differences of the reference path at randomised interior points.

    Tolerance 1e-5 relative: the reference FD is accurate to ~1e-9 with the tightened
    quadrature; what is left is the JAX discretisation (log grid of FINE nodes, the SRR
    rule's fixed nodes), measured at < 3e-6 here.
    """
    cfg = load_config("report-4.5")
    params = ["imager.display.luminance_fL", "imager.noise_psd_fL2_s_mrad2",
              "imager.h_pre[0].sigma_mrad", "imager.display.magnification"]
    prob = design.Problem(cfg, "probability@2.0", params, grid=make_grid(FINE))
    worst = _check_gradients(prob, "probability@2.0", _random_points(prob.start, 2, 1), 1e-5)
    assert worst < 1e-5


def test_gradient_api_and_elasticity():
    cfg = load_config("report-4.5")
    grid = make_grid(FINE)
    params = ["imager.display.luminance_fL", "imager.noise_psd_fL2_s_mrad2"]
    res = design.gradient(cfg, "probability@2.0", params, grid=grid)
    g, e = res["gradient"], res["elasticity"]
    # P depends on psd / L^2 only (the 5 fL eye fits do not see L): e_L = -2 e_psd
    assert e["imager.display.luminance_fL"] == pytest.approx(
        -2.0 * e["imager.noise_psd_fL2_s_mrad2"], rel=1e-9)
    assert e["imager.display.luminance_fL"] == pytest.approx(
        5.0 * g["imager.display.luminance_fL"] / res["value"])
    # elasticities(): the same numbers with the parameters' values (report-4.5: 5 fL)
    el = design.elasticities(cfg, params, "probability@2.0", grid=grid)
    assert list(el) == params and el[params[0]]["value"] == 5.0
    assert el[params[1]]["value"] == cfg["imager"]["noise_psd_fL2_s_mrad2"]
    assert el[params[0]]["elasticity"] == pytest.approx(-2.0 * el[params[1]]["elasticity"],
                                                        rel=1e-9)
    assert {p: r["elasticity"] for p, r in el.items()} == pytest.approx(e, rel=1e-12)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:reference quad:scipy.integrate.IntegrationWarning")
def test_gradient_range_at_p_matches_reference_fd(tight_reference):
    """d R50 / d theta through the implicit-function derivative, vs reference FD."""
    cfg = load_config("report-4.5")
    params = ["imager.display.luminance_fL", "imager.h_pre[0].sigma_mrad",
              "imager.h_post[0].sigma_mrad", "imager.display.magnification"]
    prob = design.Problem(cfg, "range@0.5", params, grid=make_grid(FINE))
    _check_gradients(prob, "range@0.5", _random_points(prob.start, 2, 2), 1e-5)


@pytest.mark.slow
def test_range_elasticity_of_target_size_is_one():
    """Without atmospheric extinction the model sees the target only through its angular
    size (size / range), so R50 scales with the size: d ln R50 / d ln size = 1, while the
    F# elasticity is that of an independent quantity (not 0, not 1)."""
    cfg = load_config("exp25-mwir")
    assert cfg["atmosphere"].get("extinction_per_km", 0.0) == 0.0 and \
        "transmission_per_km" not in cfg["atmosphere"]
    el = design.elasticities(cfg, ["target.size_m", "imager.f_number"], "range@0.5")
    assert el["target.size_m"]["elasticity"] == pytest.approx(1.0, rel=1e-9)
    assert el["target.size_m"]["value"] == cfg["target"]["size_m"]
    assert 0.0 < abs(el["imager.f_number"]["elasticity"]) < 1.0
