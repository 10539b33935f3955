"""Pareto fronts (ttpjax.design.pareto): a front against its closed form on a toy model
(values, active set, shadow prices, the envelope theorem, one compiled search), input
errors before any compile, and on the real model a point against one ttpjax.optimize and
against a brute-force grid with feasibility masking (slow)."""

import math

import numpy as np
import pytest

import ttpjax
from ttpjax import design
from ttpjax.design import pareto as pareto_mod
from ttpjax.params import ParameterError
from ttpjax.scenarios import load_config

#: exp25-mwir: 256 detectors on a 30 um pitch span 0.768 cm.
ARRAY_CM = 0.768
APERTURE_CM = 11.0


def _toy_optimum(fov_deg):
    """The toy's front in closed form: maximise focal length / 22 with F# free at a fixed
    11 cm aperture (focal length = 11 F# cm) and 0.8 <= F# <= 6, subject to
    2 atan(0.768 / (2 f)) >= FOV: f* = min(0.768 / (2 tan(FOV / 2)), 66) cm. Returns (F#*,
    objective*, d objective* / d FOV per degree (0 where the F# bound holds instead))."""
    half = math.radians(fov_deg) / 2.0
    f = ARRAY_CM / (2.0 * math.tan(half))
    if f >= 6.0 * APERTURE_CM:
        return 6.0, 6.0 * APERTURE_CM / 22.0, 0.0
    slope = -ARRAY_CM / 22.0 / (4.0 * math.sin(half) ** 2) * math.pi / 180.0
    return f / APERTURE_CM, f / 22.0, slope


def test_front_of_a_toy_model_matches_its_closed_form(toy_search):
    """With the model replaced by the toy of :func:`_toy_optimum` (the search loop is real,
    the model is not compiled): the front at FOV 0.5 (F# bound active, the FOV constraint
    not), 1.45, 1.5, 1.55 deg matches the closed form; it falls as the limit tightens; the
    shadow price equals the closed-form derivative and the front's own central
    difference (the envelope theorem); both batches run one traced search loop; the last
    recorded iterate is the returned optimum."""
    _, loop_traces = toy_search
    limits = [0.5, 1.45, 1.5, 1.55]
    # an objective no real test uses: the toy's traces are cached under its own key
    front = ttpjax.pareto("exp25-mwir", "probability@9.87653", ["imager.f_number"],
                          versus="min_fov_deg", values=limits,
                          bounds={"imager.f_number": (0.8, 6.0)},
                          constraints=[design.fixed_aperture(APERTURE_CM)],
                          solver="projected-gradient")  # the cheapest loop to compile
    assert len(loop_traces) == 1, "both batches of the front: one traced search"
    assert front.key == "min_fov_h_deg" and front.unit == "deg" and front.tighter == 1
    assert np.array_equal(front.limits, limits)
    assert front.feasible.all() and front.converged.all()
    assert front.active.tolist() == [False, True, True, True]
    want = [_toy_optimum(v) for v in limits]
    # the augmented Lagrangian ends within ~3e-4 (relative) of an active constraint
    for j, (f_number, value, slope) in enumerate(want):
        assert front.value[j] == pytest.approx(value, rel=1e-3)
        assert front.points[j].optimal["imager.f_number"] == pytest.approx(f_number, rel=1e-3)
        assert front.shadow_price[j] == pytest.approx(slope, rel=2e-2, abs=1e-6)
    assert np.all(np.diff(front.value[front.active]) <= 1e-9), "tighter limit, lower optimum"
    # envelope theorem: the shadow price at 1.5 deg is the front's slope there; the
    # central difference over +-0.05 deg differs from the derivative by ~(0.05/1.5)^2
    central = (front.value[3] - front.value[1]) / (limits[3] - limits[1])
    assert front.shadow_price[2] == pytest.approx(central, rel=2e-2)
    for res in front.points:
        assert res.iterates["imager.f_number"][-1] == pytest.approx(
            res.optimal["imager.f_number"], rel=1e-12)
        assert len(res.iterates["imager.f_number"]) == len(res.history)
    rows = front.rows()
    assert [r["limit"] for r in rows] == limits and rows[0]["active"] is False
    assert "shadow price" in front.table()


def test_pareto_input_errors_before_any_compile(monkeypatch):
    """An unknown versus name, too few or repeated limits, a limit outside its key's
    domain, a bad NAME:START:STOP:NUM: ParameterError naming it, raised before any
    problem is set up."""

    def no_problem(*a, **k):
        raise AssertionError("reached the problem set-up")

    monkeypatch.setattr(pareto_mod, "Problem", no_problem)
    p = ["imager.f_number"]
    cases = [
        (dict(versus="min_fov"), ["'min_fov'", "did you mean 'min_fov_deg'", "max_aperture_mm"]),
        (dict(values=[10.0]), ["2 to 200 limits, got 1"]),
        (dict(values=[10.0, 10.0]), ["repeated"]),
        (dict(values=[10.0, 190.0]), ["constraints.min_fov_h_deg", "190", "180"]),
        (dict(versus="max_aperture_mm", values=[-5.0, 10.0]), ["max_aperture_mm", "-5"]),
        (dict(solver="newton"), ["'newton'", "lbfgsb"]),
        (dict(max_steps=0), ["max_steps"]),
    ]
    for change, words in cases:
        kw = {"versus": "min_fov_deg", "values": [10.0, 20.0], **change}
        with pytest.raises(ParameterError) as err:
            ttpjax.pareto("exp25-mwir", "range@0.5", p, **kw)
        for w in words:
            assert w in str(err.value), (change, str(err.value))
    assert pareto_mod.parse_versus("min_fov_deg:10:40:16") == (
        "min_fov_deg", np.linspace(10.0, 40.0, 16).tolist())
    for text, words in [("min_fov_deg:10:40:1", ["NUM an integer from 2"]),
                        ("min_fov_deg:10:40", ["NAME:START:STOP:NUM"]),
                        ("min_fov_deg:10:x:4", ["NAME:START:STOP:NUM"]),
                        ("min_fov_deg:10:10:4", ["START != STOP"]),
                        ("fov:10:40:4", ["'fov'", "min_fov_deg"])]:
        with pytest.raises(ParameterError) as err:
            pareto_mod.parse_versus(text)
        for w in words:
            assert w in str(err.value), (text, str(err.value))


def test_a_start_infeasible_at_every_limit_is_refused():
    """exp25-mwir's field is 2.0 deg: a front of minimum fields 10 and 20 deg starts
    outside every limit's feasible set (ValueError naming the constraint), before any
    search compiles."""
    with pytest.raises(ValueError, match="every limit.*minimum field of view"):
        ttpjax.pareto("exp25-mwir", "range@0.5", ["imager.f_number"], versus="min_fov_deg",
                      values=[10.0, 20.0])


@pytest.mark.slow
def test_thermal_front_against_optimize_and_a_feasible_grid():
    """The real model: R50 of exp25-mwir over F# and pitch against a minimum horizontal
    field of view of 1.8 to 3.0 deg (2.0 deg at the start; a larger field needs a larger
    pitch, 2 atan(256 p / 2 f) with f = 22 cm). The front falls where the constraint is
    active; its point at 2.6 deg equals one ttpjax.optimize with that constraint (started
    at a pitch inside its feasible set; to within what that search's stop short of the
    limit costs) and is no worse than the best feasible point of
    a 41 x 41 grid and within the grid's spacing of it; its shadow price there agrees with
    the front's central difference (envelope theorem)."""
    params = ["imager.f_number", "imager.pitch_um"]
    bounds = {"imager.f_number": (1.0, 6.0), "imager.pitch_um": (28.0, 60.0)}
    limits = [1.8, 2.2, 2.6, 3.0]
    front = ttpjax.pareto("exp25-mwir", "range@0.5", params, versus="min_fov_deg",
                          values=limits, bounds=bounds)
    assert front.feasible.all() and front.converged.all(), front.table()
    act = front.active
    assert act[1:].all(), front.table()
    assert np.all(np.diff(front.value[act]) <= 1e-6), front.table()
    j = 2
    single = ttpjax.optimize("exp25-mwir", "range@0.5", params, bounds=bounds,
                             overrides=["imager.pitch_um=45.0", "constraints.min_fov_h_deg=2.6"])
    assert single.converged
    # one search stops its augmented Lagrangian rounds once feasible, here with g ~ 7e-4
    # (the field that much above its limit), which costs |price| x limit x g of R50; the
    # front's second batch starts from the multipliers of the first and ends on the limit
    g_single = single.constraints["minimum field of view (h)"]
    assert 0.0 <= g_single <= 1e-3
    loss = abs(front.shadow_price[j]) * limits[j] * g_single
    assert single.value_optimal - 1e-9 <= front.value[j] <= single.value_optimal + 1.2 * loss \
        + 1e-6
    for p in params:
        assert front.points[j].optimal[p] == pytest.approx(single.optimal[p], rel=1e-2)
    # the grid evaluates every design (its start need not be feasible); the constraint
    # masks it afterwards
    gs = design.grid_search(load_config("exp25-mwir"), "range@0.5", params, points=41,
                            bounds=bounds)
    ax = gs["axes"]
    mesh = np.meshgrid(ax[params[0]], ax[params[1]], indexing="ij")
    cfg = load_config("exp25-mwir", ["constraints.min_fov_h_deg=2.6"])
    feas = design.feasibility(cfg, {p: m.ravel() for p, m in zip(params, mesh)})["feasible"]
    best = float(np.max(np.where(feas, gs["values"].ravel(), -np.inf)))
    assert front.value[j] >= best - 1e-9
    assert front.value[j] - best <= 0.02 * best  # a grid step in pitch moves R50 < 2 %
    central = (front.value[3] - front.value[1]) / (limits[3] - limits[1])
    assert front.shadow_price[j] == pytest.approx(central, rel=5e-2)


@pytest.mark.slow
def test_front_against_a_fixed_aperture_on_the_toy(toy_search):
    """The toy of :func:`_toy_optimum` at a minimum field of view of 1.5 deg, the aperture
    swept instead (8, 10, 12 cm, a coupling: focal length = F# D): the best focal length
    is the field's, 0.768 / (2 tan(0.75 deg)) cm, at every aperture (F#* = f / D inside
    0.8-6), so the front is flat; a coupling has no multiplier (shadow price NaN) and is
    always active."""
    front = ttpjax.pareto("exp25-mwir", "probability@9.87652", ["imager.f_number"],
                          versus="fixed_aperture_mm", values=[80.0, 100.0, 120.0],
                          bounds={"imager.f_number": (0.8, 6.0)},
                          overrides=["constraints.min_fov_h_deg=1.5"])
    f = ARRAY_CM / (2.0 * math.tan(math.radians(1.5) / 2.0))
    assert front.unit == "mm" and front.tighter == 0
    assert front.feasible.all() and front.active.all()
    assert np.isnan(front.shadow_price).all() and np.isnan(front.g).all()
    np.testing.assert_allclose(front.value, f / 22.0, rtol=1e-3)
    np.testing.assert_allclose([r.optimal["imager.f_number"] for r in front.points],
                               [f / 8.0, f / 10.0, f / 12.0], rtol=1e-3)
