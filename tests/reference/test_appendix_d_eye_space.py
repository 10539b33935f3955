"""Appendix D in eye space (ttpjax.reference.speckle_eye_space) against the JAX path.

The reference writes Eqs D.6, D.11-D.14, D.23 and D.24 in the report's eye-space form
(sigma_h^2 integrated anew at every eye frequency, the eye-space MTFs at v / M), while the
JAX path maps the imager onto the object-space core (SMAG = M, QH(xi) QV). Agreement to
1e-3 on the lrg-speckle scenario (horizontal metric, Eq D.23) checks that mapping, not
only the quadrature. Observed: R50 within 4e-5 relative; metric and P within 4e-5 except
2 shots at 7.5 and 10 km (3.9e-4, 5.4e-4). Those come from the JAX path's default
192-node log-frequency grid: with 384 nodes the 10 km metric is within 2.1e-5 of the
reference, with 768 nodes within 5e-7.
"""

import numpy as np
import pytest

import ttpjax
from ttpjax import scenarios
from ttpjax.reference.speckle_eye_space import (
    AppendixD,
    appendix_d_performance,
    appendix_d_range_at_probability,
)

RANGES = [1.0, 3.0, 5.0, 7.5, 10.0, 15.0]  # Table D.2
CONDITIONS = {"incoherent": ["imager.mode='incoherent'"], "1 shot": ["imager.shots=1"],
              "2 shots": ["imager.shots=2"], "8 shots": ["imager.shots=8"]}
RTOL = 1e-3


@pytest.mark.parametrize("range_km", [1.0, 15.0])
def test_eq_d12_rule_matches_adaptive_quadrature(range_km):
    """The shared composite rule of sigma_h^2 (Eq D.12) against scipy quad per frequency,
    at the shortest range (noise filters cut by the eye) and the longest (by the optics
    cutoff)."""
    model = AppendixD(scenarios.load("lrg-speckle").imager.spec(), range_km)
    fe = np.array([1e-4, 1e-2, 0.1, 0.3, 1.0, 3.0])
    fe = fe[fe < model.f0 / model.M]
    quad = np.array([model.sigma_h2_over_l_quad(x) for x in fe])
    np.testing.assert_allclose(model.sigma_h2_over_l(fe), quad, rtol=1e-8)


def test_eye_space_geometry_and_limits():
    """M = 0.01028 R (Eq D.5); unfiltered sigma_h^2/L tends to the S_n/L area 2 (Eq D.14)
    as the filters widen; the incoherent condition has no noise."""
    spec = scenarios.load("lrg-speckle").imager.spec()
    model = AppendixD(spec, 5.0)
    assert model.M == pytest.approx(51.4, rel=1e-12)
    v = np.linspace(0.0, model.f0, 200_001)
    assert 2.0 * np.trapezoid(model.s_n_over_l(v), v) == pytest.approx(2.0, rel=1e-6)
    assert AppendixD({**spec, "speckle_contrast": 0.0}, 5.0).noise_ratio(0.2) == 0.0
    with pytest.raises(ValueError, match="ctf_model"):
        AppendixD({**spec, "observer": {**spec["observer"], "ctf_model": "fit-5fl"}}, 5.0)


@pytest.mark.slow
@pytest.mark.parametrize("condition", list(CONDITIONS))
def test_eye_space_reference_matches_jax(condition):
    sc = scenarios.load("lrg-speckle", CONDITIONS[condition])
    assert sc.task.direction == "horizontal"  # Eq D.23: the one CTF of Eq D.6
    spec, contrast = sc.imager.spec(), float(sc.target.contrast)
    perf = ttpjax.evaluate(sc.imager, sc.target, sc.task, np.array(RANGES))
    ref = appendix_d_performance(spec, contrast, RANGES, v50=float(sc.task.v50))
    n_jax, p_jax = np.asarray(perf.n_resolved), np.asarray(perf.probability)
    band = ref["metric"] > 0.0  # 1 shot at 15 km: C_t below CTF_sys everywhere, no band
    np.testing.assert_array_equal(n_jax > 0.0, band)
    np.testing.assert_allclose(n_jax[band], ref["metric"][band], rtol=RTOL)
    np.testing.assert_allclose(p_jax[band], ref["probability"][band], rtol=RTOL)
    assert np.all(p_jax[~band] == 0.0) and np.all(ref["probability"][~band] == 0.0)
    r_jax, ok = ttpjax.range_at_probability(sc.imager, sc.target, sc.task, 0.5)
    r_ref = appendix_d_range_at_probability(spec, contrast, 0.5, v50=float(sc.task.v50))
    assert bool(ok)
    assert float(r_jax) == pytest.approx(r_ref, rel=RTOL)
