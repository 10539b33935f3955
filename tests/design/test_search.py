"""Design searches (ttpjax.design.search): the solver loops on a toy, the solvers against
each other and a dense grid, input errors before any compile, the result's table, JSON
and files, and a search with other constraint numbers compiling nothing.

Each new problem compiles the model once, so the fast set compiles one problem; solver
comparisons and the thermal search are ``slow``.
"""

import jax
import numpy as np
import pytest

import ttpjax
import ttpjax.design.search as search
from ttpjax import design
from ttpjax.config_paths import set_value
from ttpjax.design.search import _host_model
from ttpjax.scenarios import load_config

_COMPILES = []
_LISTENING = []


def _backend_compiles():
    """The running list of XLA backend compile times (one entry per compile)."""
    if not _LISTENING:
        jax.monitoring.register_event_duration_secs_listener(
            lambda name, secs, **_: _COMPILES.append(secs)
            if name.endswith("backend_compile_duration") else None)
        _LISTENING.append(True)
    return _COMPILES


@pytest.mark.slow
def test_lbfgsb_and_bfgs_agree_and_multistart():
    """LBFGSB (box) and optimistix BFGS (logit space) reach the same optimum of P(2 km).

    Measured: 0.7274036 (LBFGSB) and 0.7274030 (BFGS), luminance 20.0 and 19.988 fL (the
    upper bound, which BFGS approaches only asymptotically in logit space).
    """
    opt = design

    cfg = load_config("report-4.5")
    params = ["imager.display.luminance_fL", "imager.h_pre[0].sigma_mrad"]
    bounds = {params[0]: (1.0, 20.0), params[1]: (0.03, 0.2)}
    a = opt.optimize(cfg, "probability@2.0", params, solver="lbfgsb", bounds=bounds)
    b = opt.optimize(cfg, "probability@2.0", params, solver="bfgs", bounds=bounds)
    assert a.converged and b.converged
    assert a.value_optimal > a.value_initial
    assert a.value_optimal == pytest.approx(b.value_optimal, rel=1e-5)
    for p in params:
        assert a.optimal[p] == pytest.approx(b.optimal[p], rel=2e-3)
    m = opt.optimize(cfg, "probability@2.0", params, solver="lbfgsb", bounds=bounds,
                     multistart=3)
    assert m.spread["n"] == 4 and m.spread["max"] == pytest.approx(a.value_optimal, rel=1e-6)
    assert m.spread["std"] < 1e-3 * m.spread["max"]
    assert len(a.history) == a.iterations + 1


@pytest.mark.slow
def test_bfgs_from_a_bound_start():
    """optimistix BFGS and L-BFGS started on a bound (boost gain 1, the lower bound of
    [1, 6]) reach LBFGSB's interior optimum of R50.

    The defect this guards: in u = logit(w) the objective near a bound is exponentially
    flat and concave, so BFGS skipped every Hessian update and backtracking Armijo kept the
    unit step: 100 iterations from gain 1 to 1.047, not converged (LBFGSB: 3.068). With the
    growing, capped step (``_optimistix.TrustRegionBFGS``) measured: gain 3.0681474 vs LBFGSB's
    3.0681479, R50 2.9697614 km both, 21 BFGS steps (24 evaluations, projected gradient
    4e-9; LBFGSB 9 iterations, 12 evaluations); L-BFGS the same.
    """
    opt = design
    cfg = load_config("report-4.5")
    cfg = set_value(cfg, "imager.h_post", cfg["imager"]["h_post"] + [
        {"kind": "boost", "gain": 1.0, "pitch_mrad": 1.0 / 15.0}])
    params = ["imager.h_post[1].gain"]
    bounds = {params[0]: (1.0, 6.0)}
    a = opt.optimize(cfg, "range@0.5", params, solver="lbfgsb", bounds=bounds)
    assert a.converged and a.optimal[params[0]] == pytest.approx(3.068, rel=1e-3)
    # one initial R50: the summary's (range_at_probability on the plain config) is the
    # range@0.5 objective's initial value (the same root finder on the traced config)
    s = a.summarize()
    assert s["range_km_initial"]["0.5"] == pytest.approx(a.value_initial, rel=1e-10)
    assert s["range_km_optimal"]["0.5"] == pytest.approx(a.value_optimal, rel=1e-10)
    for solver in ("bfgs", "lbfgs"):
        b = opt.optimize(cfg, "range@0.5", params, solver=solver, bounds=bounds)
        assert b.converged, (solver, b.status)
        assert b.iterations <= 50, (solver, b.iterations)
        assert b.optimal[params[0]] == pytest.approx(a.optimal[params[0]], rel=1e-4), solver
        assert b.value_optimal == pytest.approx(a.value_optimal, rel=1e-7), solver


@pytest.mark.slow
def test_brute_force_agreement():
    """Gradient search vs a dense vmap grid (2 parameters, 41 x 41 = 1681 evaluations)."""
    opt = design

    cfg = load_config("report-4.5")
    cfg = set_value(cfg, "imager.h_post", cfg["imager"]["h_post"] + [
        {"kind": "boost", "gain": 1.0, "pitch_mrad": 1.0 / 15.0}])
    params = ["imager.h_post[1].gain", "imager.display.magnification"]
    bounds = {params[0]: (1.0, 6.0), params[1]: (4.0, 30.0)}
    gs = opt.grid_search(cfg, "range@0.5", params, points=41, bounds=bounds)
    r = opt.optimize(cfg, "range@0.5", params, solver="lbfgsb", bounds=bounds)
    assert r.value_optimal >= gs["value"] - 1e-6
    assert gs["evaluations"] >= 10 * r.evaluations


def _toy_host(static):
    """Stands in for the model: maximise 1 + 0.4 w - 0.3 w^2 on the unit box (optimum
    w = 2/3, linear at the lower bound like R50 against a boost gain)."""

    def host(w, args):
        w = np.asarray(w, float)
        return (np.asarray(-(1.0 + 0.4 * w - 0.3 * w**2).sum(), float),
                np.asarray(-(0.4 - 0.6 * w), float))

    return host


@pytest.mark.parametrize("solver", ["projected-gradient", "bfgs", "lbfgs", "lbfgsb"])
def test_every_solver_from_a_bound_start_toy(solver, monkeypatch):
    """The solver loops alone (no model): started on the lower bound, every solver reaches
    the interior optimum and reports a convergence reason (optimistix BFGS with
    backtracking Armijo crawled from such a start, see test_bfgs_from_a_bound_start)."""
    import jax
    import jax.numpy as jnp

    monkeypatch.setattr(_host_model, "host_value_and_grad", _toy_host)
    run = jax.jit(lambda w0: search._run_one(w0, None, solver, 100, 1e-6, None))
    w, f, k, reason, hist, path = run(jnp.zeros(1))
    assert int(reason) > 0, search.STATUS[int(reason)]
    # the recorded iterates end at the returned point, one per recorded objective value
    assert float(np.asarray(path)[int(k), 0]) == float(w[0])
    assert np.array_equal(np.isfinite(np.asarray(path)[:, 0]), np.isfinite(np.asarray(hist)))
    assert float(w[0]) == pytest.approx(2.0 / 3.0, abs=2e-3)
    assert float(f) == pytest.approx(-(1.0 + 0.4**2 / 1.2), rel=1e-8)
    assert int(k) <= 40
    h = np.asarray(hist)[: int(k) + 1]
    assert np.all(np.isfinite(h)) and h[-1] <= h[0]


def test_optimize_input_errors_before_any_compile(tmp_path, monkeypatch):
    """Unknown solver, parameter, objective, scenario or bad options: a ParameterError
    naming the input and what is allowed, raised before anything is compiled (the
    problem is never set up)."""
    from ttpjax.params import ParameterError

    def no_problem(*a, **k):
        raise AssertionError("reached the problem set-up")

    monkeypatch.setattr(search, "Problem", no_problem)

    p = ["imager.display.magnification"]
    cases = [
        (dict(solver="newton"), ["'newton'", "lbfgsb", "projected-gradient", "bfgs", "lbfgs"]),
        (dict(solver="bfgss"), ["did you mean 'bfgs'"]),
        (dict(params=["imager.display.magnificaton"]),
         ["imager.display.magnificaton", "did you mean imager.display.magnification"]),
        (dict(params=["imager.h_post[3].gain"]), ["imager.h_post[3].gain"]),
        (dict(params=["imager.observer.ctf_model"]), ["not a continuous"]),
        (dict(params=[]), ["params"]),
        (dict(objective="range@1.5"), ["range@p needs 0 < p < 1"]),
        (dict(objective="speed@2"), ["'speed@2'", "probability", "mean-probability"]),
        (dict(max_steps=0), ["max_steps"]),
        (dict(multistart=-1), ["multistart"]),
        (dict(scenario="no-such-scenario"), ["no-such-scenario", "report-4.5"]),
        (dict(scenario=3.5), ["expected an embedded scenario name"]),
        (dict(out=tmp_path / "a-file"), ["out = ", "not a directory"]),
        (dict(out="/proc/optx"), ["out = '/proc/optx'", "cannot write in '/proc'"]),
    ]
    (tmp_path / "a-file").write_text("x")
    for change, needles in cases:
        kw = dict(scenario="report-4.5", objective="range@0.5", params=p)
        kw.update(change)
        with pytest.raises(ParameterError) as err:
            ttpjax.optimize(kw.pop("scenario"), kw.pop("objective"), kw.pop("params"), **kw)
        for needle in needles:
            assert needle in str(err.value), (change, str(err.value))


def test_load_scenario_name_path_dict(tmp_path):
    from ttpjax import scenarios as S

    by_name = design.load_scenario("report-4.5", ["imager.display.magnification=12.0"])
    toml = tmp_path / "mine.toml"
    toml.write_text((S.SCENARIO_DIR / "report-4.5.toml").read_text())
    by_path = design.load_scenario(toml, [("imager.display.magnification", 12.0)])
    by_str = design.load_scenario(str(toml), ["imager.display.magnification=12.0"])
    by_dict = design.load_scenario(S.read("report-4.5"),
                                       ["imager.display.magnification=12.0"])
    again = design.load_scenario(by_dict)
    assert by_name == by_path == by_str == by_dict == again
    assert by_name["imager"]["display"]["magnification"] == 12.0


def _synthetic_result():
    """An OptimizeResult with a summary, as optimize() makes it (no model run)."""
    r = np.linspace(0.1, 6.0, 8)
    return design.OptimizeResult(
        initial={"imager.display.magnification": 10.0, "imager.pitch_um": 30.0},
        optimal={"imager.display.magnification": 16.25, "imager.pitch_um": 30.0},
        value_initial=2.7464, value_optimal=3.1234, iterations=7, converged=True,
        solver="lbfgsb", grad_norm=3.2e-8, history=np.array([2.7464, 3.0, 3.12, 3.1234]),
        objective="range@0.5", unit="km",
        units={"imager.display.magnification": "", "imager.pitch_um": "um"},
        bounds={"imager.display.magnification": (2.0, 40.0), "imager.pitch_um": (30.0, 60.0)},
        evaluations=9, scenario="report-4.5", status=design.STATUS[1],
        summary={"task": "V50 20 cycles", "probabilities": [0.5, 0.8, 0.9],
                 "range_km_initial": {"0.5": 2.7464, "0.8": 1.6458, "0.9": None},
                 "range_km_optimal": {"0.5": 3.1234, "0.8": 1.9, "0.9": 1.4},
                 "r_star_km": 2.7464, "r_star": "initial range at P = 0.5",
                 "p_at_r_star": [0.5, 0.61],
                 "curve": {"range_km": r.tolist(), "initial": np.exp(-r / 4).tolist(),
                           "optimal": np.exp(-r / 5).tolist()}})


def test_result_table_json_and_files(tmp_path):
    """The before/after table (units, bounds, objective, task ranges, P at R*) and the
    files written to an out folder (convergence, P vs range, JSON)."""
    import json

    res = _synthetic_result()
    text = res.table()
    for needle in ("report-4.5", "lbfgsb", "7 iterations", "converged: gradient test",
                   "imager.display.magnification", "imager.pitch_um", " um ", "[2, 40]",
                   "[30, 60]", "objective range@0.5", "2.7464", "3.1234", "V50 20 cycles",
                   "range at P = 0.5", "range at P = 0.9", "not crossed",
                   "P at R* = 2.746 km (initial range at P = 0.5)", "0.61"):
        assert needle in text, (needle, text)
    files = res.save(tmp_path / "out", stem="t")
    assert [f.name for f in files] == ["t-convergence.png", "t-p-vs-range.png", "t-result.json"]
    for f in files[:2]:
        assert f.read_bytes().startswith(b"\x89PNG\r\n\x1a\n") and f.stat().st_size > 5000
    data = json.loads(files[2].read_text())
    assert data["optimal"] == res.optimal and data["status"] == res.status
    assert data["summary"]["range_km_initial"]["0.9"] is None
    assert data["files"][-1].endswith("t-result.json") and data["history"][-1] == 3.1234


# slow: compiles a real search; the toy searches above check the solvers by default
@pytest.mark.slow
def test_optimize_entry_point_prints_and_writes(tmp_path, capsys):
    """ttpjax.optimize on a TOML path with out= and verbose=True: one compiled problem
    (P at 2 km of report-4.5 over the display magnification)."""
    import json

    from ttpjax import scenarios as S

    toml = tmp_path / "r45.toml"
    toml.write_text((S.SCENARIO_DIR / "report-4.5.toml").read_text())
    res = ttpjax.optimize(toml, "probability@2.0", "imager.display.magnification",
                          bounds={"imager.display.magnification": (2.0, 40.0)},
                          solver="projected-gradient", out=tmp_path / "o", verbose=True,
                          max_steps=20)
    out = capsys.readouterr().out
    assert isinstance(res, design.OptimizeResult) and res.converged
    assert res.value_optimal > res.value_initial and res.grad_norm >= 0.0
    assert res.optimal["imager.display.magnification"] > 10.0
    assert res.config["imager"]["display"]["magnification"] == pytest.approx(
        res.optimal["imager.display.magnification"])
    s = res.summary
    assert s["r_star_km"] == 2.0 and s["p_at_r_star"][0] == pytest.approx(res.value_initial)
    assert s["p_at_r_star"][1] == pytest.approx(res.value_optimal, rel=1e-9)
    assert s["range_km_optimal"]["0.5"] > s["range_km_initial"]["0.5"] > 2.0
    for needle in ("imager.display.magnification", "objective probability@2", "range at P",
                   "P at R* = 2 km", "optimize-convergence.png", "optimize-p-vs-range.png"):
        assert needle in out, needle
    names = sorted(p.name for p in (tmp_path / "o").iterdir())
    assert names == ["optimize-convergence.png", "optimize-p-vs-range.png",
                     "optimize-result.json"]
    assert json.loads((tmp_path / "o" / "optimize-result.json").read_text())["converged"] is True


@pytest.mark.slow
def _f_number_at_fov(fov_deg, aperture_cm):
    """exp25-mwir's F# at a fixed aperture where its field of view is fov_deg: the 256 x 30
    um array spans 0.768 cm, so the focal length is 0.768 / (2 tan(FOV / 2)) cm."""
    return 0.768 / (2.0 * np.tan(np.radians(fov_deg) / 2.0)) / aperture_cm


def test_other_constraint_numbers_reuse_the_compiled_search(toy_search):
    """Through ttpjax.optimize with the model replaced by a toy (maximise the focal length;
    F# free at a fixed 11 cm aperture, so the minimum-FOV constraint is active at
    F# = 256 x 30 um x 0.1 / (11 cm x FOV)): a second search with another minimum FOV and
    another aperture traces neither the model nor the search loop, and finds its own
    optimum (the augmented Lagrangian ends within ~3e-4 of the constraint here)."""
    model_traces, loop_traces = toy_search
    cfg = load_config("exp25-mwir")
    counts = []
    # an objective no real test uses: the toy's traces are cached under its own key
    for fov, d in ((1.72, 11.0), (2.06, 10.0)):
        r = ttpjax.optimize(cfg, "probability@9.87654", ["imager.f_number"],
                            bounds={"imager.f_number": (0.8, 6.0)},
                            constraints=[design.fixed_aperture(d), design.min_field_of_view(fov)])
        assert r.converged, r.status
        assert r.optimal["imager.f_number"] == pytest.approx(_f_number_at_fov(fov, d), rel=1e-3)
        assert abs(r.constraints["minimum field of view (h)"]) < 1e-3
        counts.append((len(model_traces), len(loop_traces)))
    assert counts[0][0] >= 1 and counts[0][1] >= 1
    assert counts[1] == counts[0], counts


@pytest.mark.slow
def test_thermal_search_with_another_fov_compiles_nothing():
    """The real model: R50 of exp25-mwir over F# at a fixed 11 cm aperture, minimum FOV
    1.72 then 1.89 deg (active: the F# of that field, :func:`_f_number_at_fov`): the first
    search compiles the model and the search, the second, with another minimum FOV,
    compiles nothing (XLA backend compile events counted)."""
    compiles = _backend_compiles()
    cfg = load_config("exp25-mwir")
    new, results = [], []
    for fov in (1.72, 1.89):
        n0 = len(compiles)
        r = ttpjax.optimize(cfg, "range@0.5", ["imager.f_number"],
                            bounds={"imager.f_number": (0.8, 6.0)}, max_steps=30,
                            constraints=[design.fixed_aperture(11.0),
                                         design.min_field_of_view(fov)])
        new.append(len(compiles) - n0)
        assert r.converged, r.status
        assert r.optimal["imager.f_number"] == pytest.approx(_f_number_at_fov(fov, 11.0),
                                                             rel=1e-4)
        results.append((fov, r))
    assert new[0] > 0 and new[1] == 0, new
    # the shadow price of the active limit against the chain rule along the boundary:
    # dR50*/dFOV = dR50/dF# (at the fixed aperture) x dF#/dFOV of the boundary design
    fov, r = results[0]
    g = design.gradient(r.config, "range@0.5", ["imager.f_number"],
                        constraints=[design.fixed_aperture(11.0)])["gradient"]
    h = 1e-4
    df_dfov = (_f_number_at_fov(fov + h, 11.0) - _f_number_at_fov(fov - h, 11.0)) / (2 * h)
    price = r.shadow_prices["minimum field of view (h)"]
    assert price["unit"] == "km per deg"
    assert price["value"] == pytest.approx(g["imager.f_number"] * df_dfov, rel=2e-3)
