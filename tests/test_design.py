"""Differentiable sensor design: objectives, paths, constraints, exact gradients
against central finite differences of the numpy reference path, and the solvers.

Compile time dominates (each new problem compiles the model once, 20-60 s), so the fast
set compiles one problem; solver comparisons, range-at-P and thermal gradient checks are
``slow``.
"""

import math
import re

import numpy as np
import pytest

import ttpjax  # noqa: F401  (x64)
import ttpjax.solvers as opt_module  # noqa: F401
from ttpjax import design
from ttpjax.grids import make_grid
from ttpjax.scenarios import load_config

FINE = 2048  # JAX grid for the gradient checks (the default 384 is ~1e-5 in derivatives)


@pytest.fixture(scope="module")
def tight_reference():
    """The reference quadrature at tight tolerances, so that its central differences are
    accurate to better than 1e-7 relative (default epsrel 1e-7 would give ~1e-3 noise with a
    1e-4 relative step)."""
    import ttpjax.reference.model as rm

    # at 1e-13 scipy's quad may report round-off ("reference quad" IntegrationWarning): the
    # integral is then at machine precision, which is what we want; the gradient tests
    # ignore that warning.
    saved = rm._EPSREL_METRIC, rm._EPSREL, rm._EPSABS_T
    rm._EPSREL_METRIC, rm._EPSREL, rm._EPSABS_T = 1e-13, 1e-13, 1e-18
    yield rm
    rm._EPSREL_METRIC, rm._EPSREL, rm._EPSABS_T = saved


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


# --------------------------------------------------------------------------- parsing


def test_parse_objective():
    o = design.parse_objective("probability@2.0")
    assert o.terms == (design.Term("probability", 2.0),)
    assert design.parse_objective("range@0.5").unit == "km"
    m = design.parse_objective("mean-probability@1:3").terms[0]
    assert (m.kind, m.a, m.b) == ("mean-probability", 1.0, 3.0)
    w = design.parse_objective("0.2*range@0.5[detect] + 0.8*range@0.5[identify]")
    assert [t.weight for t in w.terms] == [0.2, 0.8]
    assert [t.task for t in w.terms] == ["detect-medium-clutter", "identify-12-target"]
    assert design.parse_objective("probability@1.5e0[v50=20]").terms[0].task == "v50=20"
    for bad in ("range@1.5", "mean-probability@3:1", "speed@2", "probability@2[nothing]", ""):
        with pytest.raises(ValueError):
            design.parse_objective(bad)


def test_parse_objective_band_limit():
    """A term may carry a TTP band limit: band<=F (cy/mrad) or band<=half-sample, alone or
    after the task; labels parse back to the same terms."""
    (t,) = design.parse_objective("range@0.5[band<=half-sample]").terms
    assert (t.kind, t.task, t.band) == ("range", None, design.HALF_SAMPLE)
    obj = design.parse_objective(
        "0.3*probability@2[identify, band<=3.5] + 0.7*mean-probability@1:3[band <= 2e0]")
    assert [(t.task, t.band) for t in obj.terms] == [("identify-12-target", 3.5), (None, 2.0)]
    assert obj.text == ("0.3*probability@2[identify-12-target, band<=3.5] + "
                        "0.7*mean-probability@1:3[band<=2]")
    assert design.parse_objective(obj.text) == obj
    assert design.parse_objective("range@0.5").terms[0].band is None
    cases = {"range@0.5[band<=0]": "F > 0", "range@0.5[band<=fast]": "band<=half-sample",
             "range@0.5[band=3]": "write the band limit as band<=F",
             "range@0.5[identify, detect]": "more than one task",
             "range@0.5[band<=1, band<=2]": "more than one band limit",
             "range@0.5[band<=3, nothing]": "'nothing' is not a Table 6.2 preset"}
    for text, needle in cases.items():
        with pytest.raises(ValueError, match=re.escape(needle)):
            design.parse_objective(text)


def test_paths_with_indices():
    cfg = load_config("report-4.5")
    assert design.parse_path("imager.h_post[1].gain") == ("imager", "h_post", 1, "gain")
    new = design.set_value(cfg, "imager.h_pre[0].coef_mrad2", 0.05)
    assert design.get_value(new, "imager.h_pre[0].coef_mrad2") == 0.05
    assert design.get_value(cfg, "imager.h_pre[0].coef_mrad2") == 0.035  # not mutated
    with pytest.raises(ValueError, match="no such key"):
        design.get_value(cfg, "imager.display.brightness")
    with pytest.raises(ValueError, match="out of range"):
        design.set_value(cfg, "imager.h_pre[3].sigma_mrad", 1.0)
    paths = design.numeric_paths(cfg)
    assert "imager.display.luminance_fL" in paths and "imager.h_pre[0].coef_mrad2" in paths
    # a coef_mrad2 Gaussian freed by its sigma is rewritten to the same MTF
    p = design.Problem(cfg, "range@0.5", ["imager.h_pre[0].sigma_mrad"])
    assert p.start[0] == pytest.approx(math.sqrt(0.035 / (2 * math.pi**2)))


def test_bounds_and_transforms():
    cfg = load_config("report-4.5")
    lo, hi = design.default_bounds(cfg, "imager.display.luminance_fL")
    assert (lo, hi) == (0.5, 50.0)
    (fp,) = design.free_params(cfg, ["imager.display.luminance_fL"])
    assert fp.transform == "log"
    assert float(fp.from_unit(fp.to_unit(7.0))) == pytest.approx(7.0)
    with pytest.raises(ValueError, match="outside its bounds"):
        design.free_params(cfg, ["imager.display.luminance_fL"],
                           {"imager.display.luminance_fL": (6.0, 9.0)})
    with pytest.raises(ValueError, match="not free"):
        design.free_params(cfg, ["imager.display.luminance_fL"], {"imager.x": (1, 2)})


def test_constraint_violated_at_start_raises():
    cfg = load_config("exp25-mwir")  # 256 x 30 um / 22 cm = 34.9 mrad
    fov = design.min_field_of_view(40.0)
    with pytest.raises(ValueError, match="minimum field of view"):
        design.Problem(cfg, "range@0.5", ["imager.f_number"], constraints=[fov])
    design.Problem(cfg, "range@0.5", ["imager.f_number"],
                   constraints=[design.min_field_of_view(30.0)])
    big = design.set_value(cfg, "imager.detector_um", 29.0)
    with pytest.raises(ValueError, match="detector no larger than its pitch"):
        design.Problem(big, "range@0.5", ["imager.pitch_um"],
                       constraints=[design.detector_within_pitch()],
                       bounds={"imager.pitch_um": (20.0, 40.0)}).check_feasible(
            np.array([28.0]))
    with pytest.raises(ValueError, match="derived"):
        design.Problem(cfg, "range@0.5", ["imager.focal_length_cm"],
                       constraints=[design.fixed_aperture()])


# --------------------------------------------------------------------------- gradients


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
    res = design.gradient(cfg, "probability@2.0", ["imager.display.luminance_fL",
                                                   "imager.noise_psd_fL2_s_mrad2"],
                          grid=make_grid(FINE))
    g, e = res["gradient"], res["elasticity"]
    # P depends on psd / L^2 only (the 5 fL eye fits do not see L): e_L = -2 e_psd
    assert e["imager.display.luminance_fL"] == pytest.approx(
        -2.0 * e["imager.noise_psd_fL2_s_mrad2"], rel=1e-9)
    assert e["imager.display.luminance_fL"] == pytest.approx(
        5.0 * g["imager.display.luminance_fL"] / res["value"])


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:reference quad:scipy.integrate.IntegrationWarning")
def test_gradient_range_at_p_matches_reference_fd(tight_reference):
    """d R50 / d theta through the implicit-function derivative, vs reference FD."""
    cfg = load_config("report-4.5")
    params = ["imager.display.luminance_fL", "imager.h_pre[0].sigma_mrad",
              "imager.h_post[0].sigma_mrad", "imager.display.magnification"]
    prob = design.Problem(cfg, "range@0.5", params, grid=make_grid(FINE))
    _check_gradients(prob, "range@0.5", _random_points(prob.start, 2, 2), 1e-5)


# --------------------------------------------------------------------------- solvers


@pytest.mark.slow
def test_lbfgsb_and_bfgs_agree_and_multistart():
    """LBFGSB (box) and optimistix BFGS (logit space) reach the same optimum of P(2 km).

    Measured: 0.7274036 (LBFGSB) and 0.7274030 (BFGS), luminance 20.0 and 19.988 fL (the
    upper bound, which BFGS approaches only asymptotically in logit space).
    """
    opt = opt_module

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
    growing, capped step (``_TrustRegionBFGS``) measured: gain 3.0681474 vs LBFGSB's
    3.0681479, R50 2.9697614 km both, 21 BFGS steps (24 evaluations, projected gradient
    4e-9; LBFGSB 9 iterations, 12 evaluations); L-BFGS the same.
    """
    opt = opt_module
    cfg = load_config("report-4.5")
    cfg = design.set_value(cfg, "imager.h_post", cfg["imager"]["h_post"] + [
        {"kind": "boost", "gain": 1.0, "pitch_mrad": 1.0 / 15.0}])
    params = ["imager.h_post[1].gain"]
    bounds = {params[0]: (1.0, 6.0)}
    a = opt.optimize(cfg, "range@0.5", params, solver="lbfgsb", bounds=bounds)
    assert a.converged and a.optimal[params[0]] == pytest.approx(3.068, rel=1e-3)
    for solver in ("bfgs", "lbfgs"):
        b = opt.optimize(cfg, "range@0.5", params, solver=solver, bounds=bounds)
        assert b.converged, (solver, b.status)
        assert b.iterations <= 50, (solver, b.iterations)
        assert b.optimal[params[0]] == pytest.approx(a.optimal[params[0]], rel=1e-4), solver
        assert b.value_optimal == pytest.approx(a.value_optimal, rel=1e-7), solver


@pytest.mark.slow
def test_brute_force_agreement():
    """Gradient search vs a dense vmap grid (2 parameters, 41 x 41 = 1681 evaluations)."""
    opt = opt_module

    cfg = load_config("report-4.5")
    cfg = design.set_value(cfg, "imager.h_post", cfg["imager"]["h_post"] + [
        {"kind": "boost", "gain": 1.0, "pitch_mrad": 1.0 / 15.0}])
    params = ["imager.h_post[1].gain", "imager.display.magnification"]
    bounds = {params[0]: (1.0, 6.0), params[1]: (4.0, 30.0)}
    gs = opt.grid_search(cfg, "range@0.5", params, points=41, bounds=bounds)
    r = opt.optimize(cfg, "range@0.5", params, solver="lbfgsb", bounds=bounds)
    assert r.value_optimal >= gs["value"] - 1e-6
    assert gs["evaluations"] >= 10 * r.evaluations


# --------------------------------------------------------------------------- entry point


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

    monkeypatch.setattr(opt_module, "_host_value_and_grad", _toy_host)
    run = jax.jit(lambda w0: opt_module._run_one(w0, None, solver, 100, 1e-6, None))
    w, f, k, reason, hist = run(jnp.zeros(1))
    assert int(reason) > 0, opt_module.STATUS[int(reason)]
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

    monkeypatch.setattr(opt_module, "Problem", no_problem)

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
        (dict(out=tmp_path / "a-file"), ["not a folder"]),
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

    by_name = opt_module.load_scenario("report-4.5", ["imager.display.magnification=12.0"])
    toml = tmp_path / "mine.toml"
    toml.write_text((S.SCENARIO_DIR / "report-4.5.toml").read_text())
    by_path = opt_module.load_scenario(toml, [("imager.display.magnification", 12.0)])
    by_str = opt_module.load_scenario(str(toml), ["imager.display.magnification=12.0"])
    by_dict = opt_module.load_scenario(S.read("report-4.5"),
                                       ["imager.display.magnification=12.0"])
    again = opt_module.load_scenario(by_dict)
    assert by_name == by_path == by_str == by_dict == again
    assert by_name["imager"]["display"]["magnification"] == 12.0


def _synthetic_result():
    """An OptimizeResult with a summary, as optimize() makes it (no model run)."""
    r = np.linspace(0.1, 6.0, 8)
    return opt_module.OptimizeResult(
        initial={"imager.display.magnification": 10.0, "imager.pitch_um": 30.0},
        optimal={"imager.display.magnification": 16.25, "imager.pitch_um": 30.0},
        value_initial=2.7464, value_optimal=3.1234, iterations=7, converged=True,
        solver="lbfgsb", grad_norm=3.2e-8, history=np.array([2.7464, 3.0, 3.12, 3.1234]),
        objective="range@0.5", unit="km",
        units={"imager.display.magnification": "", "imager.pitch_um": "um"},
        bounds={"imager.display.magnification": (2.0, 40.0), "imager.pitch_um": (30.0, 60.0)},
        evaluations=9, scenario="report-4.5", status=opt_module.STATUS[1],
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
    assert isinstance(res, opt_module.OptimizeResult) and res.converged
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
