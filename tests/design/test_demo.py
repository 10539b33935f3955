"""The demo's design problem (ttpjax.design.demo): its optimum satisfies the KKT conditions.

The shadow price of each active limit must equal the derivative of the optimal R50 with
respect to that limit, measured by re-optimising at the limit +- h (a central difference
of the optimum: the envelope theorem, checked against the thing it predicts). The interior
parameters (F#, boost) must have a zero derivative, and the brute-force grid must not beat
the optimum by more than the grid's own resolution. Slow: several searches of the full
model.
"""

import math

import numpy as np
import pytest

from ttpjax.design import Problem, demo
from ttpjax.design.search import solve_batch
from ttpjax.design.search._common import BOUND_MARGIN

#: Relative step of the limits in the re-optimisations: large enough that the solver's
#: tolerance (1e-6 of R50, ~7e-6 km) is small against the change of R50 (~1e-2 km), small
#: enough that the curvature term of the central difference (h^2 R'''/6) stays below 1e-3.
H = 0.01
#: Relative tolerance of a price against its re-optimised central difference: the
#: difference's truncation (~h^2) and the searches' tolerance (1e-6 of R50 over 2 h R'),
#: and the prices' own central differences of R50 (relative step 1e-4).
RTOL = 0.02


@pytest.fixture(scope="module")
def demo_optimum():
    res = demo.optimum()
    grid, prices, ela = demo.evaluate(res)
    return res, grid, {r["name"]: r for r in prices}, ela


def _starts(problems, theta):
    """Every problem starts from the demo optimum (unit box, kept inside the margin)."""
    w = [np.clip(np.asarray(p.to_unit(np.asarray([theta[q] for q in p.paths]))),
                 BOUND_MARGIN, 1.0 - BOUND_MARGIN) for p in problems]
    return np.asarray(w)[:, None, :]


def _solve(problems, theta):
    return [r.value_optimal for r in solve_batch(problems, "lbfgsb", 100, 1e-7,
                                                 starts=_starts(problems, theta))]


@pytest.mark.slow
def test_demo_optimum_is_interior_where_it_should_be(demo_optimum):
    res, _, _, ela = demo_optimum
    assert res.converged
    lo, hi = demo.BOUNDS[demo.F]
    assert lo * 1.05 < res.optimal[demo.F] < hi / 1.05
    lo, hi = demo.BOUNDS[demo.BOOST]
    assert lo * 1.05 < res.optimal[demo.BOOST] < hi / 1.05
    # stationarity in the interior parameters (the search's tolerance: 1e-6 of R50 per
    # unit-box step, i.e. elasticities ~1e-5)
    assert abs(ela[demo.F]) < 1e-3 and abs(ela[demo.BOOST]) < 1e-3
    lam = demo.f_lambda_over_d(res.config)
    assert lam["where"] == "inside"  # the noise-limited optimum, inside Holst's band


@pytest.mark.slow
def test_demo_shadow_prices_match_reoptimised_limits(demo_optimum):
    """Aperture, field and array limit: one batch of searches of the demo's own structure
    (the limits are traced numbers)."""
    res, _, prices, _ = demo_optimum
    d, fov, n = demo.APERTURE_MM, demo.FOV_DEG, demo.N_MAX
    cases = {"fixed aperture": [dict(aperture_mm=d * (1 + s * H)) for s in (1, -1)],
             "field of view": [dict(fov_deg=fov * (1 + s * H)) for s in (1, -1)],
             "maximum array size": [dict(n_max=n * (1 + s * H)) for s in (1, -1)]}
    problems = []
    for kws in cases.values():
        for kw in kws:
            problems.append(Problem(
                demo.demo_config(fov_deg=kw.get("fov_deg", fov)), demo.OBJECTIVE,
                list(demo.BOUNDS), bounds=demo.BOUNDS, check=False,
                constraints=demo.demo_constraints(kw.get("aperture_mm", d),
                                                  kw.get("n_max", n))))
    r = _solve(problems, res.optimal)
    limits = {"fixed aperture": d, "field of view": fov, "maximum array size": n / 1e3}
    for i, name in enumerate(cases):
        fd = (r[2 * i] - r[2 * i + 1]) / (2.0 * H * limits[name])
        price = prices[name]["price"]
        assert price == pytest.approx(fd, rel=RTOL, abs=1e-4), (name, price, fd)
    assert prices["fixed aperture"]["price"] > 0.0  # a larger aperture buys range
    assert prices["field of view"]["price"] < 0.0  # a wider field costs range
    assert not prices["maximum array size"]["active"]


@pytest.mark.slow
def test_demo_bound_prices_match_reoptimised_bounds(demo_optimum):
    """The pitch floor (central) and the fill factor's ceiling of 1 (one-sided, second
    order: the fill cannot exceed 1): F# and boost re-optimised with the pitch and the fill
    held, one batch of one structure."""
    res, _, prices, _ = demo_optimum
    p0, f0 = res.optimal[demo.PITCH], res.optimal[demo.FILL]
    assert p0 == pytest.approx(demo.BOUNDS[demo.PITCH][0], rel=1e-3)
    assert f0 == pytest.approx(1.0, rel=1e-3)
    held = [(p0 * (1 + H), 1.0), (p0 * (1 - H), 1.0), (p0, 1.0), (p0, 1.0 - H),
            (p0, 1.0 - 2 * H)]
    free = [demo.F, demo.BOOST]
    problems = []
    for pitch, fill in held:
        cfg = demo.demo_config()
        cfg["imager"].update(pitch_um=pitch, fill_factor=fill)
        problems.append(Problem(cfg, demo.OBJECTIVE, free, check=False,
                                bounds={p: demo.BOUNDS[p] for p in free},
                                constraints=demo.demo_constraints()))
    r = _solve(problems, res.optimal)
    assert r[2] == pytest.approx(res.value_optimal, rel=1e-5)
    by_path = {row.get("path"): row["price"] for row in prices.values()}
    fd_pitch = (r[0] - r[1]) / (2.0 * H * p0)
    fd_fill = (3.0 * r[2] - 4.0 * r[3] + r[4]) / (2.0 * H)
    assert by_path[demo.PITCH] == pytest.approx(fd_pitch, rel=RTOL)
    assert by_path[demo.PITCH] < 0.0  # a coarser floor costs range
    assert by_path[demo.FILL] == pytest.approx(fd_fill, rel=RTOL)


@pytest.mark.slow
def test_demo_grid_does_not_beat_the_optimum(demo_optimum):
    res, grid, _, _ = demo_optimum
    # no feasible grid design is better than the optimum (beyond the search's tolerance)
    assert grid.value <= res.value_optimal * (1 + 1e-6)
    # and the grid's best is as close as the grid can resolve: within its R50 step
    assert res.value_optimal - grid.value <= grid.resolution
    assert math.isfinite(grid.resolution) and grid.resolution > 0.0
    # every grid design it evaluated meets the constraints (NaN marks the others)
    assert np.all(np.isfinite(grid.values[grid.feasible]))
    assert np.all(np.isnan(grid.values[~grid.feasible]))


@pytest.mark.slow
def test_demo_grid_is_taken_at_the_searchs_start(demo_optimum):
    """run() computes the grid from start_config() while the search runs: the same design
    as the search's own start."""
    res = demo_optimum[0]
    assert demo.start_config() == res.config_initial
