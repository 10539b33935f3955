"""Property: any search (every solver, random bounds inside the parameters' domains, random
starting designs, a minimum field of view that may bind) returns a design inside its bounds
and satisfying its constraints."""

import math

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import ttpjax
from ttpjax import design
from ttpjax.config_paths import get_value, set_value
from ttpjax.design import param_limits
from ttpjax.scenarios import load_config

SOLVERS = ("lbfgsb", "projected-gradient", "bfgs", "lbfgs")
CFG = load_config("exp25-mwir")  # detector 28 um, 256 rows, Fo 22 cm
PARAMS = ("imager.f_number", "imager.pitch_um")


@st.composite
def searches(draw):
    """(solver, bounds, start config, minimum FOV mrad) with the start inside the bounds
    and feasible."""
    f_lo = draw(st.floats(0.5, 3.0))
    f_hi = draw(st.floats(f_lo + 0.2, 8.0))
    p_lo = draw(st.floats(28.0, 40.0))  # >= the detector: every design is valid
    p_hi = draw(st.floats(p_lo + 1.0, 60.0))
    f0, p0 = draw(st.floats(f_lo, f_hi)), draw(st.floats(p_lo, p_hi))
    fov_start = math.degrees(2.0 * math.atan(256 * 1e-4 * p0 / (2.0 * 22.0)))  # deg
    fov = draw(st.floats(0.5 * fov_start, fov_start))
    cfg = set_value(set_value(CFG, PARAMS[0], f0), PARAMS[1], p0)
    return (draw(st.sampled_from(SOLVERS)), {PARAMS[0]: (f_lo, f_hi), PARAMS[1]: (p_lo, p_hi)},
            cfg, fov)


@pytest.mark.slow
@settings(max_examples=8, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(case=searches())
def test_any_search_stays_inside_its_domain_and_constraints(case):
    solver, bounds, cfg, fov = case
    for path, (lo, hi) in bounds.items():
        d_lo, d_hi = param_limits(cfg, path)
        assert d_lo <= lo < hi <= d_hi
    assume(all(lo <= get_value(cfg, p) <= hi for p, (lo, hi) in bounds.items()))
    res = ttpjax.optimize(cfg, "range@0.5", list(PARAMS), solver=solver, bounds=bounds,
                          constraints=[design.min_field_of_view(fov)], max_steps=25)
    for path, (lo, hi) in bounds.items():
        assert lo <= res.optimal[path] <= hi, (path, res.optimal[path], lo, hi)
    assert math.isfinite(res.value_optimal) and res.value_optimal > 0.0
    assert res.constraints["minimum field of view (h)"] >= -1e-4, res.constraints
