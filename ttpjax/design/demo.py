"""The demo's design problem: a thermal imager whose best design is set by trades, not bounds.

The design (:func:`demo_config`): the Experiment 25 MWIR imager (``exp25-mwir``) with a
noisy detector (D* :data:`DSTAR`), held to a fixed aperture (cost: focal length = F# x D,
:func:`~ttpjax.design.fixed_aperture`), a field of view given as the requirement (the
square field the display shows whole: SMAG = display angle / field, Eq 4.2, so a wider
field costs magnification) and an array-size limit on the pixels that cover it
(:func:`~ttpjax.design.max_array_for_field`). Free: F#, pitch, linear fill factor (the
detector size, <= its pitch) and boost gain; the pitch has a technology floor, its lower
search bound. The range at P = 0.5 (R50, km) is maximised.

Why it has a binding trade: TR-230's detector noise is a density per mrad^2 (Eq 9.10,
SN_det ~ Fo eta D* / F#^2 = D eta D* / F# at fixed D), independent of the pitch, so at a
fixed aperture R50 depends on the angular sample pitch pitch / Fo and on F#: the pitch
goes to its floor (the smallest F# for a given angular pitch), and F# trades finer
sampling (F lambda / d up) against noise (~ F#). Boost trades sharpness against noise
(:class:`ttpjax.mtf.Boost`); the fill factor signal (eta_stare ~ linear fill, Eq 9.17)
against detector blur.

:func:`run` searches (:func:`~ttpjax.design.search.optimize`), prices every limit (:func:`prices`:
the shadow price d R50* / d limit of the aperture, the field, the array limit and each
search bound the optimum sits on), places F lambda / d against Holst's 0.41-1.0 band
(Opt. Eng. 46(10) 103204, 2007), takes the elasticities and checks the optimum by a
coarse brute-force grid of feasible designs (:func:`brute_force`, computed while the search
runs, as are the start design's task ranges); :func:`figures` draws it. The command
``ttpjax demo`` prints what :func:`run` returns.
"""

from __future__ import annotations

import concurrent.futures
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from .. import plots
from ..config_paths import get_value, set_value
from ..curves import ctf_at_range, half_sample_frequencies, mtf_budget
from ..report import format_table, to_jsonable
from ..scenarios import build, load_config
from .constraints import Constraint, feasibility, fixed_aperture, max_array_for_field
from .parameters import param_label
from .problem import Problem
from .search import optimize
from .summary import ranges_at

__all__ = ["APERTURE_MM", "BOUNDS", "DSTAR", "FOV_DEG", "HOLST_BAND", "N_MAX", "OBJECTIVE",
           "SCENARIO", "DemoResult", "GridCheck", "array_limit_f_lambda_d", "brute_force",
           "demo_config", "demo_constraints", "evaluate", "f_lambda_d_of_array", "f_lambda_over_d",
           "figures", "grid_values", "optimum", "prices", "run", "start_config"]

SCENARIO = "exp25-mwir"
OBJECTIVE = "range@0.5"
F, PITCH, FILL, BOOST = ("imager.f_number", "imager.pitch_um", "imager.fill_factor",
                         "imager.boost_gain")
FOCAL, FOV_H, FOV_V = "imager.focal_length_cm", "imager.fov_h_deg", "imager.fov_v_deg"
#: Peak D*, cm sqrt(Hz)/W: a noisy detector, so that noise and resolution trade.
DSTAR = 2.0e9
#: Aperture diameter held, mm (Exp 25's 22 cm at F/2).
APERTURE_MM = 110.0
#: Full field of view required, degrees, both axes (Exp 25's 256 x 30 um / 22 cm).
FOV_DEG = 2.0
#: Array-size limit: pixels across the field.
N_MAX = 1280.0
#: Free parameters and their search bounds; the pitch's lower bound is its technology floor.
BOUNDS = {F: (0.7, 6.0), PITCH: (5.0, 40.0), FILL: (0.3, 1.0), BOOST: (1.0, 12.0)}
#: Holst's F lambda / d transition band (Opt. Eng. 46(10) 103204, 2007).
HOLST_BAND = (0.41, 1.0)
#: The parameters of the tornado chart besides the free ones.
TORNADO = [FOCAL, FOV_H, FOV_V, "imager.dstar_cm_sqrtHz_per_W", "imager.optics_transmission",
           "target.size_m", "target.delta_t_K"]
#: A free parameter within this relative distance of a search bound is on it.
ON_BOUND = 1e-3
#: Cm of focal length per mm of aperture.
CM_PER_MM = 0.1


def demo_config(dstar=DSTAR, fov_deg=FOV_DEG) -> dict:
    """The demo's starting design: ``exp25-mwir`` with D* ``dstar`` (cm sqrt(Hz)/W), the
    detector given by its linear fill factor (28/30, Exp 25's), the field of view given
    (``fov_deg`` degrees, both axes) and the system magnification from the display's
    geometry (Exp 25's 14.3 cm display at 45.72 cm: SMAG 9 at the 2-degree field)."""
    cfg = load_config(SCENARIO)
    imager = {k: v for k, v in cfg["imager"].items() if k != "detector_um"}
    imager.update(fill_factor=28.0 / 30.0, dstar_cm_sqrtHz_per_W=float(dstar),
                  fov_h_deg=float(fov_deg), fov_v_deg=float(fov_deg),
                  display={**imager["display"], "magnification": 0.0})
    return {**cfg, "imager": imager, "description": "Exp 25 MWIR at a fixed aperture, a "
            "required field and an array limit, with a noisy detector"}


def demo_constraints(aperture_mm=APERTURE_MM, n_max=N_MAX) -> list:
    """The couplings and constraints of the demo: the fixed aperture (focal length = F# x
    D, D = ``aperture_mm``) and the array-size limit (``n_max`` pixels across the field)."""
    return [fixed_aperture(aperture_mm * CM_PER_MM),
            max_array_for_field(n_max, fov=FOV_H)]


def optimum(*, aperture_mm=APERTURE_MM, fov_deg=FOV_DEG, n_max=N_MAX, bounds=None,
            dstar=DSTAR):
    """The demo's search (:func:`~ttpjax.design.search.optimize`, L-BFGS-B) at these
    limits: an :class:`~ttpjax.design.search.result.OptimizeResult`. Searches at other
    limits of the same kind share one compiled model (the limits are traced numbers), other
    search bounds do not."""
    config, kw = _search_setup(aperture_mm, fov_deg, n_max, bounds, dstar)
    return optimize(config, OBJECTIVE, list(BOUNDS), solver="lbfgsb", **kw)


def _search_setup(aperture_mm=APERTURE_MM, fov_deg=FOV_DEG, n_max=N_MAX, bounds=None,
                  dstar=DSTAR):
    """(starting config, {bounds, constraints}) of the demo's search at these limits."""
    return demo_config(dstar, fov_deg), {"bounds": {**BOUNDS, **(bounds or {})},
                                         "constraints": demo_constraints(aperture_mm, n_max)}


def f_lambda_over_d(config) -> dict:
    """F lambda / d of a design (d the pitch, lambda the diffraction wavelength the model
    uses: the band's response-weighted mean) and where it sits against
    :data:`HOLST_BAND`."""
    imager = build(config).imager
    lam = float(imager.diffraction_wavelength())
    x = float(imager.f_number) * lam / float(imager.pitch_h_um)
    lo, hi = HOLST_BAND
    where = "inside" if lo <= x <= hi else ("below" if x < lo else "above")
    return {"value": x, "wavelength_um": lam, "holst_band": list(HOLST_BAND), "where": where}


def _constraint_gradient(c: Constraint, config, paths) -> dict:
    """dg/dx of a constraint at ``config`` for each config path x (exact; no model)."""
    out = {}
    for p in paths:
        v0 = jnp.asarray(float(get_value(config, p)), float)
        out[p] = float(jax.grad(lambda v, p=p: jnp.asarray(
            c.value(set_value(config, p, v)), float))(v0))
    return out


#: Points per axis of the brute-force grid (geometric between the search bounds).
GRID_POINTS = {F: 13, PITCH: 4, FILL: 4, BOOST: 8}
#: Relative step of the central differences that give the prices and elasticities.
STEP = 1e-4
#: Columns of the one batch of designs (grid and differences): the free parameters, the
#: focal length (set from F# x D, so that the aperture can be stepped), the field and the
#: tornado's other parameters.
COLUMNS = list(BOUNDS) + [p for p in TORNADO if p not in BOUNDS]
#: The limits priced by a difference: name -> (the columns stepped together, unit, words).
HELD = {"fixed aperture": ((FOCAL,), "mm", "aperture diameter (mm)"),
        "field of view": ((FOV_H, FOV_V), "deg", "full field of view, both axes (deg)")}


@dataclass
class GridCheck:
    """The brute-force grid (:func:`brute_force`): axes, R50 of every design (NaN where
    infeasible), the feasible mask, the best feasible design and its R50, each axis' step
    ratio, and the grid's R50 resolution at its best: along each axis on which the best
    lies inside the grid, the drop of R50 to the better of its two neighbours, the largest
    of these (how far the grid's best can sit below a maximum between its points)."""

    axes: dict
    values: np.ndarray
    feasible: np.ndarray
    best: dict
    value: float
    step: dict
    resolution: float


def _grid(config, constraints, points):
    """(axes, designs [n, 4], feasible [n], focal lengths [n]) of the grid."""
    axes = {p: np.geomspace(lo, hi, points[p]) for p, (lo, hi) in BOUNDS.items()}
    mesh = np.stack(np.meshgrid(*axes.values(), indexing="ij"), -1).reshape(-1, len(axes))
    feas = feasibility(config, {p: mesh[:, i] for i, p in enumerate(axes)}, constraints)
    return axes, mesh, feas["feasible"], feas["derived"][FOCAL]


def _difference_rows(center: dict):
    """Designs (column dicts) stepping each priced quantity by exp(+-STEP) (backward
    steps, 1 and 2, for a parameter on its physical upper limit, the fill factor at 1),
    and their keys."""
    rows, keys = [], []
    steps = {**{p: (p,) for p in COLUMNS if p not in (FOCAL, FOV_H, FOV_V)},
             F: (F, FOCAL), **{k: v[0] for k, v in HELD.items()}}
    for key, cols in steps.items():
        one_sided = key == FILL and center[FILL] * math.exp(STEP) > 1.0
        for j in ((-1, -2) if one_sided else (1, -1)):
            rows.append({p: v * (math.exp(j * STEP) if p in cols else 1.0)
                         for p, v in center.items()})
            keys.append((key, j))
    return rows, keys


def _log_derivative(r0, values, key):
    """d R50 / d ln x from the difference rows of ``key`` (central, or one-sided second
    order backward)."""
    if (key, 1) in values:
        return (values[(key, 1)] - values[(key, -1)]) / (2.0 * STEP)
    return (3.0 * r0 - 4.0 * values[(key, -1)] + values[(key, -2)]) / (2.0 * STEP)


def _value_problem(start) -> Problem:
    """The problem whose batch of R50 values the grid and the difference rows take: every
    column of :data:`COLUMNS` free and unbounded at the start design ``start``."""
    return Problem(start, OBJECTIVE, COLUMNS, check=False,
                   bounds={p: (-math.inf, math.inf) for p in COLUMNS})


def grid_values(start, points=None):
    """(axes, R50 of every grid design (NaN where infeasible), feasible mask) of the
    brute-force grid at the start design ``start`` (a validated config): geometric,
    :data:`GRID_POINTS` per axis inside :data:`BOUNDS`, the designs checked against the
    demo's own constraint objects (:func:`~ttpjax.design.feasibility`: the couplings set
    the focal length, the array limit excludes designs), evaluated by one compiled,
    vmapped model (:meth:`~ttpjax.design.problem.Problem.value_batch`). The grid does not
    depend on a search's result."""
    points = {**GRID_POINTS, **(points or {})}
    axes, mesh, feas, focal = _grid(start, demo_constraints(), points)
    fixed = {p: float(get_value(start, p)) for p in COLUMNS if p not in BOUNDS}
    grid = np.column_stack([mesh, focal] + [np.full(len(mesh), fixed[p])
                                            for p in COLUMNS[len(BOUNDS) + 1:]])
    values = np.full(len(mesh), np.nan)
    values[feas] = _value_problem(start).value_batch(grid[feas])
    return axes, values, feas


def evaluate(result, points=None, grid=None):
    """The R50 evaluations after a search: the brute-force grid over the free parameters
    (:func:`grid_values` at the search's start, or ``grid``, what it returned) and the
    difference rows at the optimum (the same compiled, vmapped model). Returns
    (:class:`GridCheck`, prices, elasticities), as :func:`brute_force` and :func:`prices`
    describe."""
    start = result.config_initial
    axes, values, feas = grid if grid is not None else grid_values(start, points)
    center = {p: float(get_value(result.config, p)) for p in COLUMNS}
    rows, keys = _difference_rows(center)
    diff = np.array([[r[p] for p in COLUMNS] for r in [center] + rows])
    vals = _value_problem(start).value_batch(diff)
    r0 = float(vals[0])
    fd = dict(zip(keys, vals[1:].tolist()))
    dlog = {key: _log_derivative(r0, fd, key) for key in dict.fromkeys(k for k, _ in keys)}
    return (_grid_check(axes, values, feas), _prices(result, center, r0, dlog),
            {k: v / r0 for k, v in dlog.items()})


def _grid_check(axes, values, feas) -> GridCheck:
    shape = tuple(len(a) for a in axes.values())
    vals = values.reshape(shape)
    k = np.unravel_index(int(np.nanargmax(values)), shape)
    best = float(vals[k])
    drops = [0.0]
    for axis in range(len(shape)):
        if not 0 < k[axis] < shape[axis] - 1:
            continue  # the best sits on a search bound, itself a grid point
        near = [vals[tuple(k[a] + (j if a == axis else 0) for a in range(len(shape)))]
                for j in (-1, 1)]
        if np.any(np.isfinite(near)):
            drops.append(best - float(np.nanmax(near)))
    return GridCheck(axes=axes, values=vals, feasible=feas.reshape(shape),
                     best={p: float(a[k[i]]) for i, (p, a) in enumerate(axes.items())},
                     value=best, step={p: float(a[1] / a[0]) for p, a in axes.items()},
                     resolution=max(drops))


def brute_force(result, points=None) -> GridCheck:
    """R50 on a coarse grid over the free parameters (geometric, :data:`GRID_POINTS` per
    axis inside :data:`BOUNDS`), vmapped, the designs checked against the demo's own
    constraint objects (:func:`~ttpjax.design.feasibility`: the couplings set the focal
    length, the array limit excludes designs); the best feasible one (:func:`evaluate`)."""
    return evaluate(result, points)[0]


def _prices(result, center, r0, dlog) -> list:
    cfg = result.config
    f_num = center[F]
    d_mm = center[FOCAL] / f_num / CM_PER_MM
    constraints = [c for c in demo_constraints() if isinstance(c, Constraint)]
    # d L / d ln x: L = R50 + sum mu g (mu: the search's multipliers, 0 when slack)
    dl = dict(dlog)
    for c in constraints:
        mu = result.multipliers.get(c.name, 0.0)
        if mu:
            grad = _constraint_gradient(c, cfg, [F, PITCH, FILL, BOOST, FOCAL, FOV_H, FOV_V])
            x = {p: float(get_value(cfg, p)) for p in grad}
            dl[F] += mu * (grad[F] * x[F] + grad[FOCAL] * x[FOCAL])
            dl["fixed aperture"] += mu * grad[FOCAL] * x[FOCAL]
            dl["field of view"] += mu * (grad[FOV_H] * x[FOV_H] + grad[FOV_V] * x[FOV_V])
            for p in (PITCH, FILL, BOOST):
                dl[p] += mu * grad[p] * x[p]
    fov = center[FOV_H]
    rows = [{"name": "fixed aperture", "limit": d_mm, "unit": "mm", "value": d_mm,
             "price": dl["fixed aperture"] / d_mm, "price_unit": "km per mm",
             "active": True},
            {"name": "field of view", "limit": fov, "unit": "deg", "value": fov,
             "price": dl["field of view"] / fov, "price_unit": "km per deg",
             "active": True}]
    for c in constraints:
        g = result.constraints[c.name]
        sp = (result.shadow_prices or {}).get(c.name) or {"value": 0.0}
        rows.append({"name": c.name, "limit": float(c.values[0]), "unit": c.unit,
                     "value": float(c.values[0]) * (1.0 - g), "price": sp["value"],
                     "price_unit": f"km per {c.unit}", "active": g < 1e-4})
    for p in BOUNDS:
        lo, hi = result.bounds[p]
        x = result.optimal[p]
        for side, b in (("lower", lo), ("upper", hi)):
            if abs(x - b) <= ON_BOUND * abs(b):
                unit = result.units.get(p, "")
                rows.append({"name": f"{param_label(cfg, p)}: {side} bound", "path": p,
                             "limit": b, "unit": unit, "value": x, "price": dl[p] / x,
                             "price_unit": f"km per {unit or 'unit'}", "active": True})
    return rows


def prices(result) -> list:
    """Shadow prices d R50* / d limit at a demo optimum (``result``, an
    :class:`~ttpjax.design.search.result.OptimizeResult`), rows ``{"name", "limit", "unit", "value",
    "price", "price_unit", "active"}`` (:func:`evaluate`).

    By the envelope theorem the derivative of the optimal R50 with respect to a limit is
    the derivative of the Lagrangian L = R50 + sum mu_k g_k (mu_k the search's
    multipliers, g_k its constraints) at the optimal design, the design held: for the
    aperture, D dL/dD with the focal length F# x D; for the field, both axes together;
    for a free parameter on a search bound, dL/dx along it (the price of the floor or
    ceiling); for the array limit, the search's own mu dg / d limit. The derivatives of
    R50 are central differences (relative step :data:`STEP`, in ln x; one-sided where
    the parameter sits on its physical limit), those of the constraints exact.
    """
    return evaluate(result)[1]


@dataclass
class DemoResult:
    """What :func:`run` returns: the search (``result``), the prices and elasticities
    (:func:`prices`), F lambda / d at the optimum (:func:`f_lambda_over_d`) and the
    brute-force check (:func:`brute_force`)."""

    result: object
    prices: list
    elasticity: dict
    f_lambda_d: dict
    f_lambda_d_initial: dict
    grid: GridCheck

    def grid_check(self) -> dict:
        """The grid's best against the optimum: both R50 and their difference, the grid's
        R50 resolution at its best (:class:`GridCheck`), and each axis' distance from the
        grid's best to the optimum in grid steps."""
        opt = self.result.optimal
        steps = {p: abs(math.log(self.grid.best[p] / opt[p])) / math.log(s)
                 for p, s in self.grid.step.items()}
        diff = self.grid.value - self.result.value_optimal
        return {"best": self.grid.best, "value": self.grid.value,
                "optimum": self.result.value_optimal, "difference_km": diff,
                "resolution_km": self.grid.resolution,
                "agrees": bool(-self.grid.resolution <= diff <= 1e-6),
                "step_ratio": self.grid.step, "distance_in_steps": steps,
                "designs": int(self.grid.values.size),
                "feasible": int(self.grid.feasible.sum())}

    def to_dict(self) -> dict:
        """The demo's numbers as plain JSON types (keys: ``ttpjax.report.OUTPUT_KEYS``)."""
        r = self.result
        return to_jsonable({
            "scenario": SCENARIO, "objective": r.objective, "initial": r.initial,
            "optimal": r.optimal, "value_initial": r.value_initial,
            "value_optimal": r.value_optimal, "iterations": r.iterations,
            "converged": r.converged, "status": r.status, "solver": r.solver,
            "grad_norm": r.grad_norm, "constraints": r.constraints,
            "held": {"aperture_mm": APERTURE_MM, "fov_deg": FOV_DEG, "n_max": N_MAX,
                     "dstar_cm_sqrtHz_per_W": DSTAR},
            "shadow_prices": self.prices,
            "f_lambda_d": {**self.f_lambda_d, "initial": self.f_lambda_d_initial["value"]},
            "elasticity": self.elasticity, "grid_check": self.grid_check()})

    def text(self) -> str:
        """The readable report: the before/after table, the limits with their shadow prices,
        F lambda / d against Holst's band, the elasticities and the brute-force check."""
        r = self.result
        rows = [[p["name"], f"{p['value']:.4g} {p['unit']}".strip(),
                 f"{p['limit']:.4g} {p['unit']}".strip(), "active" if p["active"] else "slack",
                 p["price"], p["price_unit"]] for p in self.prices]
        fl = self.f_lambda_d
        gc = self.grid_check()
        best = ", ".join(f"{k.split('.')[-1]} {v:.4g}" for k, v in gc["best"].items())
        opt = ", ".join(f"{k.split('.')[-1]} {v:.4g}" for k, v in r.optimal.items())
        steps = ", ".join(f"{k.split('.')[-1]} x{v:.3g}" for k, v in gc["step_ratio"].items())
        dist = ", ".join(f"{k.split('.')[-1]} {v:.2f}"
                         for k, v in gc["distance_in_steps"].items())
        return "\n".join([
            r.table(), "",
            "limits at the optimum and their shadow prices (d R50* / d limit):",
            format_table(["limit", "at optimum", "limit", "state", "shadow price", "unit"],
                         rows),
            "(the pitch floor is a bound of the search, the technology's smallest pitch: at "
            "a fixed aperture the detector noise density, Eq 9.10, does not depend on the "
            "pitch, so the finest pitch allows the smallest F# for a given angular sample; "
            "the fill factor's ceiling of 1 is the detector filling its pitch)", "",
            f"F lambda/d at the optimum: {fl['value']:.3f} (lambda = {fl['wavelength_um']:.3g} "
            f"um, the band's response-weighted mean), {fl['where']} Holst's "
            f"{HOLST_BAND[0]:g}-{HOLST_BAND[1]:g} (Opt. Eng. 46(10) 103204, 2007); at the "
            f"start {self.f_lambda_d_initial['value']:.3f}", "",
            "elasticities of R50 at the optimum:",
            format_table(["parameter", "elasticity"],
                         sorted(self.elasticity.items(), key=lambda kv: -abs(kv[1]))), "",
            f"brute-force check: {gc['designs']} grid designs ({gc['feasible']} feasible), "
            f"steps {steps}",
            f"  grid best R50 {gc['value']:.4f} km at {best}",
            f"  optimum   R50 {gc['optimum']:.4f} km at {opt}",
            f"  difference {gc['difference_km']:+.4f} km (the grid's R50 resolution at its "
            f"best: {gc['resolution_km']:.4f} km): "
            f"{'agrees' if gc['agrees'] else 'DOES NOT AGREE'}; distance in grid steps: "
            f"{dist}",
        ])


def _start() -> tuple[dict, tuple | None]:
    """(the validated starting config, couplings applied; the problem's System structure)
    of the design problem that :func:`optimum` sets up."""
    config, kw = _search_setup()
    problem = Problem(config, OBJECTIVE, list(BOUNDS), **kw)
    return problem.config_at(problem.start), problem.spec.structure


def start_config() -> dict:
    """The validated config of the demo's starting design, its couplings applied (the
    ``config_initial`` of :func:`optimum`'s result)."""
    return _start()[0]


def _before_search():
    """What does not depend on the search: the grid (:func:`grid_values`) and the start
    design's task ranges with the problem's structure, which the search's report
    (:meth:`~ttpjax.design.search.result.OptimizeResult.summarize`) evaluates both designs
    with: computed here, their models are compiled by the time the report needs them."""
    start, structure = _start()
    grid = grid_values(start)
    ranges_at(start, structure=structure)
    return grid


def run(log=None) -> DemoResult:
    """Search the demo design, price its limits, check it on a grid (see the module).

    The grid and the start design's report (:func:`_before_search`) do not depend on the
    search: they run in a second thread while the search runs, so that on a machine with
    more than one core their compiles overlap the search's."""
    log = log or (lambda msg: None)
    with concurrent.futures.ThreadPoolExecutor(max_workers=1) as pool:
        grid = pool.submit(_before_search)
        res = optimum()
        log(f"  optimised: {res.iterations} iterations, {res.evaluations} model evaluations")
        grid = grid.result()
    grid, rows, ela = evaluate(res, grid=grid)
    log(f"  brute-force grid ({grid.values.size} designs) and the prices at the optimum")
    return DemoResult(result=res, prices=rows, elasticity=ela,
                      f_lambda_d=f_lambda_over_d(res.config),
                      f_lambda_d_initial=f_lambda_over_d(res.config_initial), grid=grid)


def _trade_curves(demo: DemoResult) -> dict:
    """{pitch label: (F lambda / d, best R50 over fill factor and boost)} of the grid, one
    curve per grid pitch (NaN where no design of that F# and pitch is feasible)."""
    g = demo.grid
    lam = demo.f_lambda_d["wavelength_um"]
    best = np.nanmax(np.where(g.feasible, g.values, -np.inf), axis=(2, 3))
    best = np.where(np.isfinite(best), best, np.nan)
    return {f"grid, pitch {d:.3g} um": (g.axes[F] * lam / d, best[:, j])
            for j, d in enumerate(g.axes[PITCH])}


def f_lambda_d_of_array(n, *, aperture_cm, fov_deg, wavelength_um):
    """F lambda / d of the design whose ``n`` pixels (a number or an array) just cover the
    field ``fov_deg`` (degrees) at the aperture ``aperture_cm``: F lambda / d = Fo lambda /
    (D pitch) = N lambda / (2 D tan(FOV / 2)) (the inverse of
    :func:`~ttpjax.design.max_array_for_field`'s N = 2 Fo tan(FOV / 2) / pitch)."""
    half = math.radians(fov_deg) / 2.0
    return n * wavelength_um * 1e-4 / (2.0 * aperture_cm * math.tan(half))


def array_limit_f_lambda_d(demo: DemoResult) -> float:
    """The largest F lambda / d the array limit allows at the held aperture and field
    (:func:`f_lambda_d_of_array` at N = :data:`N_MAX`)."""
    cfg = demo.result.config
    return f_lambda_d_of_array(
        N_MAX, aperture_cm=float(get_value(cfg, FOCAL)) / float(get_value(cfg, F)),
        fov_deg=float(get_value(cfg, FOV_H)), wavelength_um=demo.f_lambda_d["wavelength_um"])


def figures(demo: DemoResult) -> dict:
    """The demo's figures, {stem: Figure}: P against range before and after (R50 marked),
    CTF_sys against the target contrast at the optimum's R50, the MTF budget there, the
    elasticities (tornado), the convergence, and R50 against F lambda / d (the trade)."""
    res = demo.result
    cfg = res.config
    sc = build(cfg)
    r_star = res.value_optimal
    name = SCENARIO + " (demo design)"
    at_r = ctf_at_range(sc.imager, sc.target, r_star, atmosphere=sc.atmosphere,
                        enhancement=sc.enhancement)
    f = np.asarray(at_r.curves.frequency)
    budget = {d: mtf_budget(sc.imager, r_star, f, direction=d) for d in ("h", "v")}
    held = {k: v[2] for k, v in HELD.items()}
    labels = {p: held.get(p) or param_label(cfg, p) for p in demo.elasticity}
    labels[F] = "F-number (the focal length follows it at the fixed aperture)"
    values = {p: (float(get_value(cfg, p)) if p not in held else
                  next(r["value"] for r in demo.prices if r["name"] == p))
              for p in demo.elasticity}
    x = demo.f_lambda_d["value"]
    return {
        "p_vs_range": res.probability_figure(("before", "after (optimised)")),
        "ctf_vs_contrast": plots.ctf_figure(
            f, np.asarray(at_r.ctf_sys_h), np.asarray(at_r.ctf_sys_v),
            float(at_r.contrast), ctf_eye=np.asarray(at_r.curves.ctf_eye),
            title=f"{name}, optimised, at R50 = {r_star:.3g} km",
            half_sample=half_sample_frequencies(sc.imager, r_star)),
        "mtf_budget": plots.mtf_budget_figure(f, budget["h"], title=f"{name}, optimised",
                                              budget_v=budget["v"]),
        "tornado": plots.tornado_figure(
            demo.elasticity, title=f"{name}: elasticity of R50", labels=labels,
            design=values, objective=f"at the optimised design, R50 = {r_star:.3g} km"),
        "convergence": res.convergence_figure(name),
        "f_lambda_d": plots.f_lambda_d_figure(
            _trade_curves(demo), (x, r_star, f"optimum: F$\\lambda$/d {x:.2f}, "
                                             f"R50 {r_star:.3g} km"),
            band=HOLST_BAND, limit=array_limit_f_lambda_d(demo),
            limit_label=f"array limit ({N_MAX:.0f} pixels across the field)",
            title=f"{name}: R50 against F$\\lambda$/d at D = {APERTURE_MM:g} mm"),
    }
