"""Output formatting: JSON conversion, text tables, generated docs (no model evaluations).

* :func:`to_jsonable` / :func:`dumps`: arrays -> lists, non-finite numbers -> ``null``
  (strict JSON, no NaN).
* :func:`format_table`: a plain fixed-width text table.
* :func:`optimize_table`, :func:`sensitivity_table`: the design search's before/after table
  and a sensitivity table, from numbers computed by :mod:`ttpjax.design`.
* :func:`uncertainty_table`, :func:`uncertainty_json`: the bands of
  :func:`ttpjax.uncertainty` as a text table and a JSON object.
* :func:`pareto_rows`, :func:`pareto_table`, :func:`csv_text`: a Pareto front's rows, its
  text table and CSV.
* :data:`OUTPUT_KEYS`: the stable, documented JSON keys of each ``ttpjax`` command (the CLI
  builds its objects against it and the tests check it).
* :func:`scenarios_markdown`: the text of ``docs/scenarios.md``, generated from the same
  parameter tables that validate scenario files, so documentation and checks cannot drift
  (``python docs/make_scenarios_md.py`` rewrites the file; a test compares it).
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from .atmosphere import SKY_TO_GROUND
from .display import DISPLAY_DOMAIN
from .imagers import REGISTRY
from .metric import TASK_PRESETS
from .mtf import KINDS as MTF_KINDS
from .scenarios import (
    ATMOSPHERE,
    CONSTRAINTS,
    ENHANCEMENT,
    RANGES,
    SCENARIO_DIR,
    TARGET,
    TASK,
    TOP,
    available,
)
from .scenarios.uncertainty import DISTRIBUTION, MAX_TRUNCATED, UNCERTAINTY
from .system import OBSERVER_DOMAIN

#: JSON keys of each command's ``--json`` object, with their meaning (documented in
#: docs/scenarios.md). Commands may add keys; these never change meaning.
OUTPUT_KEYS = {
    "evaluate": {
        "scenario": "scenario name",
        "task": "Table 6.2 task preset name, or \"custom\" when V50 is given directly",
        "v50": "V50 in cycles (chance removed)",
        "ranges_km": "the scenario's ranges, km",
        "probability": "model probability of task performance at each range (chance removed, "
                       "Eq 6.6)",
        "probability_measured": "the same with chance (and mistakes) put back (Eqs 6.12-6.13)",
        "n_resolved": "resolvable cycles on target N_resolved at each range",
        "n_sampled": "N_resolved reduced for sampling artifacts (Eq 7.5)",
        "ttp_h": "horizontal TTP metric, cy/mrad, at each range",
        "ttp_v": "vertical TTP metric, cy/mrad, at each range",
        "target_contrast": "apparent target contrast at each range (after atmosphere)",
        "srr_h": "horizontal spurious response ratio",
        "srr_v": "vertical spurious response ratio",
        "range_km_at_probability": "object keyed by \"0.5\", \"0.8\", \"0.9\": range in km "
                                   "where the model probability falls to that value, null "
                                   "when it is not crossed within 0.01-100 km",
        "netd_mK": "thermal imagers: per-pixel, per-frame NETD in mK, datasheet definition "
                   "(NEP/(dP/dT), noise bandwidth 1/(2 t_int); half the NETD of the model's "
                   "2 Hz convention, docs/model.md section 7): the one its D* gives, or "
                   "imager.netd_mK as given; null for other front ends",
        "uncertainty": "with --uncertainty N: the Monte Carlo and delta-method bands "
                       "(ttpjax.report.uncertainty_json: inputs, percentiles of P at each "
                       "range and of the range at P = 0.5); null without it",
    },
    "curves": {
        "scenario": "scenario name",
        "range_km": "range at which the range-dependent terms were evaluated, km",
        "frequency_cy_per_mrad": "object-space spatial frequency of each node, cy/mrad",
        "ctf_eye": "naked-eye CTF at frequency / SMAG",
        "ctf_sys_h": "horizontal system CTF (with the contrast-enhancement state at that "
                     "range)",
        "ctf_sys_v": "vertical system CTF",
        "mtf_sys_h": "horizontal system MTF, pre x post (un-normalised)",
        "mtf_sys_v": "vertical system MTF",
        "noise_bandwidth_h": "QH of the first noise source at each frequency, cy/mrad",
        "noise_bandwidth_v": "QV of the first noise source at each frequency, cy/mrad",
        "target_contrast": "apparent target contrast at range_km",
    },
    "gradient": {
        "scenario": "scenario name",
        "objective": "the objective as given (probability@RANGE_KM or range@PROBABILITY)",
        "value": "objective value (probability, or range in km)",
        "gradient": "object keyed by the parameter paths as given: d value / d parameter",
        "elasticity": "object keyed by the parameter paths: (d value / value) / "
                      "(d parameter / parameter)",
    },
    "optimize": {
        "scenario": "scenario name",
        "objective": "the objective as given",
        "initial": "object: parameter path -> starting value",
        "optimal": "object: parameter path -> optimised value",
        "value_initial": "objective at the start",
        "value_optimal": "objective at the optimum",
        "iterations": "solver iterations",
        "converged": "whether the solver reports convergence",
        "status": "why the search stopped: a convergence test passed (which one) or "
                  "\"max_steps reached (not converged)\" (ttpjax.design.STATUS)",
        "solver": "solver name",
        "grad_norm": "norm of the projected gradient of the normalised objective on the "
                     "unit box at the optimum",
        "evaluations": "objective + gradient evaluations",
        "history": "objective (physical units) at each iteration",
        "range_km_initial": "object keyed by \"0.5\", \"0.8\", \"0.9\": range in km where "
                            "the starting design's model probability falls to that value, "
                            "null when not crossed within 0.01-100 km",
        "range_km_optimal": "the same for the optimised design",
        "constraints": "object: constraint name -> g at the optimum (>= 0 met; empty without "
                       "constraints)",
        "shadow_prices": "object: constraint name -> {value, unit}: d objective* / d limit "
                         "at the optimum (km of R50 per degree of minimum field of view...; "
                         "0 when not active), null for a constraint without a limit",
        "files": "list of the files written (--out: convergence and P-vs-range plots and "
                 "the result JSON; --plot)",
        "spread": "with --multistart only: object with the number of starts n, the best "
                  "(max), worst (min) and std of the optimal objective over the starts, how "
                  "many converged, and design_std (per parameter)",
    },
    "pareto": {
        "scenario": "scenario name",
        "objective": "the objective as given",
        "unit": "the objective's unit (km for range objectives, empty for P)",
        "versus": "the swept constraint as given (--versus NAME)",
        "key": "its [constraints] key",
        "limit_unit": "the unit of its limits (deg, mm; empty for F# and pixels)",
        "solver": "solver name",
        "points": "list, one object per limit (ascending): limit, value (optimal "
                  "objective), the optimal value of each parameter path, feasible, active "
                  "(the swept constraint is active at the optimum), g (its g there), "
                  "shadow_price (d objective* / d limit from the multiplier, null for a "
                  "fixed aperture), slope (the front's own finite-difference d value / d "
                  "limit), converged, status, warm_start_from (index of the neighbour "
                  "whose optimum started the kept search, null for the first batch's)",
        "units": "object: parameter path -> unit",
        "bounds": "object: parameter path -> [low, high] of the search",
        "evaluations": "objective + gradient evaluations of the whole front",
        "files": "list of the files written (--out: the front's CSV, figure and JSON; "
                 "--csv)",
    },
    "sweep": {
        "scenario": "scenario name",
        "grid": "object: swept key -> list of its values",
        "n_points": "number of designs (product of the grid sizes)",
        "out": "file written (null if none)",
        "best": "object: the feasible grid point with the longest range at P = 0.5 (keys: "
                "the swept keys, the keys its couplings derive, range_km_at_0.5); null when "
                "no design is feasible and in range",
        "elapsed_s": "wall time of the sweep, s",
        "cpu_devices": "JAX CPU devices the sweep was sharded over (--cpu-devices; default one "
                       "per core, or what JAX has when main() is called from Python)",
        "chunks_resumed": "chunks of designs taken from an interrupted run's FILE.partial/ "
                          "folder (--resume), not computed again (0 otherwise)",
        "n_feasible": "designs that meet every constraint (all of them without constraints)",
        "constraints": "names of the constraints applied ([constraints] and the options)",
    },
    "demo": {
        "scenario": "the embedded scenario the demo design starts from (ttpjax.design.demo)",
        "objective": "the optimised objective (range@0.5: R50, km)",
        "initial": "object: free parameter path -> starting value",
        "optimal": "object: free parameter path -> optimised value",
        "value_initial": "R50 at the start, km",
        "value_optimal": "R50 at the optimum, km",
        "iterations": "search iterations",
        "converged": "whether a convergence test passed",
        "status": "which convergence test passed (or why the search stopped)",
        "solver": "the search's solver",
        "grad_norm": "projected-gradient norm of the normalised objective at the optimum",
        "constraints": "object: constraint name -> g at the optimum (>= 0 feasible)",
        "held": "object: the limits held: aperture_mm, fov_deg (both axes), n_max (pixels "
                "across the field), dstar_cm_sqrtHz_per_W",
        "shadow_prices": "list of objects, one per limit (aperture, field, array, each search "
                         "bound the optimum sits on): name, limit, unit, value (at the "
                         "optimum), price (d R50* / d limit), price_unit (km per mm, per "
                         "deg, per pixel, per um...), active",
        "f_lambda_d": "object: value (F lambda / d at the optimum), wavelength_um (the "
                      "band's response-weighted mean), holst_band ([0.41, 1.0]), where "
                      "(inside/below/above), initial (at the start)",
        "elasticity": "object: parameter or limit -> d ln R50 / d ln x at the optimum",
        "grid_check": "object: the brute-force grid's best against the optimum: best "
                      "(design), value, optimum (km), difference_km, resolution_km (the "
                      "grid's R50 step at its best), agrees, step_ratio, "
                      "distance_in_steps, designs, feasible",
        "files": "list of the figure files written",
        "elapsed_s": "wall time, s",
    },
    "scenarios": {
        "<name>": "object keyed by embedded scenario name: its one-line description",
    },
    "scenarios show": {
        "scenario": "the scenario name or file",
        "toml": "the scenario as TOML text (as printed)",
    },
    "init": {
        "scenario": "the scenario copied",
        "file": "the file written",
    },
}


def to_jsonable(obj):
    """Plain JSON types: arrays -> (nested) lists, numpy scalars -> float/int/bool,
    NaN/inf -> None."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, (str, type(None))):
        return obj
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "shape") and hasattr(obj, "dtype"):  # numpy or jax array
        arr = np.asarray(obj)
        if arr.ndim == 0:
            return to_jsonable(arr.item())
        return [to_jsonable(v) for v in arr.tolist()]
    raise TypeError(f"cannot convert {type(obj).__name__} to JSON")


def dumps(obj, indent=None) -> str:
    """Strict JSON text (no NaN/Infinity); ``indent`` as for :func:`json.dumps`."""
    return json.dumps(to_jsonable(obj), allow_nan=False, indent=indent)


def fmt(value, digits=4) -> str:
    """A number for a text table: general format, '-' for None/NaN."""
    if value is None:
        return "-"
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    v = float(value)
    if not math.isfinite(v):
        return "-"
    return f"{v:.{digits}g}"


def format_table(headers, rows, digits=4) -> str:
    """A fixed-width text table; numbers right-aligned in general format."""
    rows = [list(r) for r in rows]
    cells = [[fmt(c, digits) for c in row] for row in rows]
    widths = [max(len(str(h)), *(len(r[i]) for r in cells)) if cells else len(str(h))
              for i, h in enumerate(headers)]
    left = [bool(rows) and all(isinstance(r[i], str) for r in rows) for i in range(len(headers))]

    def align(text, i):
        return text.ljust(widths[i]) if left[i] else text.rjust(widths[i])

    out = ["  ".join(align(str(h), i) for i, h in enumerate(headers)).rstrip(),
           "  ".join("-" * w for w in widths)]
    out += ["  ".join(align(c, i) for i, c in enumerate(r)).rstrip() for r in cells]
    return "\n".join(out)


def netd_pairs(netd_mK) -> list:
    """The ``ttpjax evaluate`` text line of a thermal imager's NETD (mK); none for None."""
    if netd_mK is None:
        return []
    return [("NETD", f"{netd_mK:.4g} mK (per pixel, per frame, datasheet definition)")]


def format_pairs(pairs) -> str:
    """'key: value' lines, keys padded."""
    width = max(len(k) for k, _ in pairs)
    return "\n".join(f"{k.ljust(width)}  {fmt(v) if not isinstance(v, str) else v}"
                     for k, v in pairs)


def _by_percentile(percentiles, rows) -> dict:
    """``{"5": row, "50": row, ...}``: one entry per percentile (rows: [q, ...] or None)."""
    if rows is None:
        return None
    return {f"{q:g}": to_jsonable(r) for q, r in zip(percentiles, rows)}


def uncertainty_json(res) -> dict:
    """The bands of a :class:`ttpjax.uncertainty.UncertaintyResult` as a JSON object.

    Keys: ``n_samples``, ``seed``, ``percentiles``; ``inputs`` (config path -> the law in
    words, its mean and sd in the key's unit, the probability its truncation cuts off);
    ``ranges_km``; ``probability`` (at the scenario's values); ``probability_mean``,
    ``probability_sd`` and ``probability_percentiles`` ({"5": [one per range], ...}) of the
    Monte Carlo; ``delta_sd`` and ``delta_percentiles`` of the delta method (null without
    it); ``range_km_at_probability`` ({"0.5": {nominal, bracketed, percentiles,
    bracketed_fraction, delta_sd, delta_percentiles}}, km).
    """
    q = res.percentiles
    ranges = {}
    for j, p in enumerate(res.probabilities):
        def col(a, j=j):
            return None if a is None else a[:, j]

        ranges[f"{p:g}"] = {
            "nominal": float(res.range_at_probability[j]),
            "bracketed": bool(res.range_bracketed[j]),
            "percentiles": _by_percentile(q, col(res.range_percentiles)),
            "bracketed_fraction": float(res.range_bracketed_fraction[j]),
            "delta_sd": None if res.range_delta_sd is None else float(res.range_delta_sd[j]),
            "delta_percentiles": _by_percentile(q, col(res.range_delta_percentiles)),
        }
    return to_jsonable({
        "n_samples": res.n_samples,
        "seed": res.seed,
        "percentiles": q,
        "inputs": {path: {"law": law.describe(), "mean": law.mean(), "sd": law.sd(),
                          "truncated": law.truncated} for path, law in res.inputs.items()},
        "ranges_km": res.range_km,
        "probability": res.probability,
        "probability_mean": res.probability_mean,
        "probability_sd": res.probability_sd,
        "probability_percentiles": _by_percentile(q, res.probability_percentiles),
        "delta_sd": res.delta_sd,
        "delta_percentiles": _by_percentile(q, res.delta_percentiles),
        "range_km_at_probability": ranges,
    })


def uncertainty_table(res) -> str:
    """The bands of a :class:`ttpjax.uncertainty.UncertaintyResult` as text: the inputs'
    laws, P per range (the scenario's value, Monte Carlo percentiles, delta-method
    percentiles and sigma) and the range at each probability."""
    q = [f"{x:g}%" for x in res.percentiles]
    lines = [f"uncertainty: {res.n_samples} Monte Carlo samples (seed {res.seed}) of"]
    law_rows = []
    for path, law in res.inputs.items():
        cut = law.truncated
        law_rows.append([path, law.describe(), law.mean(), law.sd(),
                         f"{cut:.2g}" if cut >= 1e-12 else "0"])
    lines.append(format_table(["input", "law", "mean", "sd", "truncated"], law_rows))
    delta = res.delta_percentiles is not None
    heads = ["R km", "P"] + [f"MC {x}" for x in q] + (
        [f"delta {x}" for x in q] + ["delta sd"] if delta else [])
    rows = []
    for i, r in enumerate(res.range_km):
        row = [r, res.probability[i], *res.probability_percentiles[:, i]]
        if delta:
            row += [*res.delta_percentiles[:, i], res.delta_sd[i]]
        rows.append(row)
    lines += ["", "P (chance removed) at each range: Monte Carlo (MC) and delta-method "
              "percentiles", format_table(heads, rows)]
    for j, p in enumerate(res.probabilities):
        mc = " / ".join(fmt(x) for x in res.range_percentiles[:, j])
        text = (f"range at P = {p:g}: {fmt(res.range_at_probability[j])} km; MC "
                f"{'/'.join(q)}: {mc} km")
        if delta:
            dp = " / ".join(fmt(x) for x in res.range_delta_percentiles[:, j])
            text += f"; delta: {dp} km (sd {fmt(res.range_delta_sd[j])} km)"
        frac = res.range_bracketed_fraction[j]
        if frac < 1.0:
            text += (f"; {100.0 * (1.0 - frac):.3g} % of samples do not cross it in "
                     "0.01-100 km (counted at the nearer end)")
        lines += ["", text]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- docs

def optimize_table(result) -> str:
    """The before/after table of a design search (a :class:`ttpjax.design.search.OptimizeResult`):
    parameters (units, bounds), objective, task performance (its ``summary``, when made),
    constraints and the multistart spread."""
    status = result.status or ("converged" if result.converged else "NOT converged")
    head = f"{result.scenario}: " if result.scenario else ""
    lines = [f"{head}solver {result.solver}: {result.iterations} iterations, "
             f"{result.evaluations} evaluations, |projected grad| = {result.grad_norm:.3g}",
             status,
             "", f"{'':48s} {'unit':>8s} {'initial':>12s} {'optimal':>12s} "
             f"{'bounds':>20s}"]
    for p in result.initial:
        lo, hi = result.bounds.get(p, (math.nan, math.nan))
        lines.append(f"{p:48s} {result.units.get(p, '') or '-':>8s} "
                     f"{result.initial[p]:12.6g} {result.optimal[p]:12.6g} "
                     f"{f'[{lo:.4g}, {hi:.4g}]':>20s}")
    lines.append(f"{'objective ' + result.objective:48s} {result.unit or '-':>8s} "
                 f"{result.value_initial:12.6g} {result.value_optimal:12.6g}")
    s = result.summary
    if s:
        lines.append(f"task {s['task']}:")

        def fmt(v, spec="12.6g"):
            return f"{v:{spec}}" if v is not None else f"{'not crossed':>12s}"

        for k in s["range_km_initial"]:
            lines.append(f"{'  range at P = ' + k:48s} {'km':>8s} "
                         f"{fmt(s['range_km_initial'][k])} {fmt(s['range_km_optimal'][k])}")
        if s.get("r_star_km") is not None:
            p0, p1 = s["p_at_r_star"]
            label = f"  P at R* = {s['r_star_km']:.4g} km ({s['r_star']})"
            lines.append(f"{label:48s} {'-':>8s} {p0:12.6g} {p1:12.6g}")
    for name, g in result.constraints.items():
        state = "VIOLATED" if g < -1e-6 else ("active" if g < 1e-4 else "ok")
        line = f"constraint {name}: g = {g:.4g} ({state})"
        price = (result.shadow_prices or {}).get(name)
        if price is not None:
            line += f"; shadow price {price['value']:.4g} {price['unit']}".rstrip()
        lines.append(line)
    if result.spread:
        sp = result.spread
        lines.append(f"multistart ({sp['n']} starts): best {sp['max']:.6g}, worst "
                     f"{sp['min']:.6g}, std {sp['std']:.3g}; {sp['converged']} converged")
    return "\n".join(lines)


def pareto_rows(front) -> list[dict]:
    """One dict per point of a front (a :class:`ttpjax.design.pareto.ParetoResult`): the
    limit, the optimal objective, the design, feasibility, whether the swept constraint is
    active, its g and shadow price, the front's slope, convergence, and the neighbour
    whose optimum started the kept search (None: the first batch's result)."""
    rows = []
    for j, res in enumerate(front.points):
        row = {"limit": float(front.limits[j]), "value": float(front.value[j])}
        row.update({p: float(v) for p, v in res.optimal.items()})
        row.update({"feasible": bool(front.feasible[j]), "active": bool(front.active[j]),
                    "g": float(front.g[j]), "shadow_price": float(front.shadow_price[j]),
                    "slope": float(front.slope[j]), "converged": bool(front.converged[j]),
                    "status": res.status,
                    "warm_start_from": int(front.warm[j]) if front.warm[j] >= 0 else None})
        rows.append(row)
    return rows


def csv_text(rows) -> str:
    """Rows of dicts (one set of keys) as CSV text with a header line; None and non-finite
    numbers as empty fields."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: "" if v is None or (isinstance(v, float) and not math.isfinite(v))
                         else v for k, v in row.items()})
    return buf.getvalue()


def pareto_table(front) -> str:
    """A Pareto front as a text table: limit, optimal objective, design, whether the swept
    constraint is active, its shadow price and the front's slope, convergence."""
    unit = front.unit or "-"
    obj_unit = front.objective_unit or "-"
    params = front.params
    price_unit = f"{obj_unit}/{unit}"
    headers = [f"{front.key} ({unit})", f"{front.objective} ({obj_unit})",
               *[f"{p} ({front.points[0].units.get(p) or '-'})" for p in params],
               "active", f"shadow price ({price_unit})", f"slope ({price_unit})",
               "converged"]
    rows = []
    for j, res in enumerate(front.points):
        state = "yes" if front.active[j] else "no"
        if not front.feasible[j]:
            state = "INFEASIBLE"
        rows.append([float(front.limits[j]), float(front.value[j]),
                     *[float(res.optimal[p]) for p in params], state,
                     float(front.shadow_price[j]), float(front.slope[j]),
                     bool(front.converged[j])])
    head = f"{front.scenario}: " if front.scenario else ""
    return (f"{head}Pareto front of {front.objective} against {front.label} "
            f"({front.solver}, {len(rows)} points, {front.evaluations} evaluations)\n"
            + format_table(headers, rows))


def sensitivity_table(rows, objective_text: str, unit: str = "") -> str:
    """A text table of :func:`ttpjax.design.sensitivity` rows (path, value, unit, gradient
    in objective units per parameter unit, elasticity), for the objective ``objective_text``
    in ``unit``."""
    lines = [f"objective {objective_text} = {rows[0]['objective']:.6g} {unit}".rstrip(), "",
             f"{'parameter':44s} {'value':>12s} {'unit':>14s} {'d obj/d theta':>14s} "
             f"{'d ln obj/d ln theta':>20s}"]
    for r in rows:
        lines.append(f"{r['path']:44s} {r['value']:12.5g} {r['unit']:>14s} "
                     f"{r['gradient']:14.5g} {r['elasticity']:20.5f}")
    return "\n".join(lines)


_PROSE_HEAD = """\
# Scenario files

<!-- Generated by `python docs/make_scenarios_md.py` from the parameter tables in the
code (ttpjax.report.scenarios_markdown). Do not edit by hand: tests/test_cli.py checks that
this file equals the generated text. -->

A scenario is a TOML file that describes one imager, a target, a task, the atmosphere,
the contrast-enhancement mode and the ranges to evaluate. The `ttpjax` command reads it by
embedded name (`ttpjax scenarios` lists them) or by path:

    ttpjax evaluate report-4.5
    ttpjax evaluate ./my-sensor.toml --set imager.display.magnification=8 --json

Units are part of the key names (`size_m`, `luminance_fL`, `pitch_um`, `start_km`) or are
given in the tables below. Spatial frequencies are object-space cy/mrad, ranges km,
luminance fL, angles mrad or deg as named.

## Validation

Every value is checked against the tables below *before any computation*: an unknown key
(with a "did you mean"), a missing required key, a wrong type or a value out of range
stops the program with one message naming the key, the value and what is allowed, e.g.

    error: imager.display.luminance_fL = -5.0 fL: out of range; allowed: 0 < value <= 10000 (in fL)

and exit status 2. Nothing is written when the input is bad.

The Python objects check their concrete field values against the same tables when they
are constructed (`ttpjax.Target`, `Task`, `Atmosphere`, `ContrastEnhancement`, the
`Display`, the `Observer` and every front end), with the same message naming
`Class.field`:

    Target.size_m = -3.0 m: out of range; allowed: 0 < value <= 1000 (in m)

Arrays (a batch of designs) are checked elementwise; JAX tracers (values under `jit`,
`grad` or `vmap`) are not. Values that a file's keys imply are held to their tables too
(the observer's field from the display geometry, a thermal target's contrast
Delta T / (2 SCN_TMP)): a file whose objects would be rejected is rejected.

## Output files

Output paths are part of the input and are checked with it, before any computation: a file
(`sweep --out`, every `--plot`) must have a known suffix and a folder that exists and
takes a new file, and a folder (`optimize --out`, `demo --out`) must be one that takes a
new file or be creatable there. Otherwise, e.g.

    error: --out = '/proc/s.csv': cannot write in '/proc' (No such file or directory)

and exit status 2, with nothing computed and nothing created. Every file is written under
a temporary name in its folder and renamed when it is complete, so a failed or
interrupted run leaves no partial file: a write that fails anyway (a full disk) prints
one line, `error: cannot write 'FILE' (reason)`, and exits with status 2; Ctrl-C exits
with status 130.

`ttpjax sweep --out FILE` keeps each finished chunk of designs (`--chunk-size`, default
128) in a folder `FILE.partial/` (`chunk-000003.npz` files and a `manifest.json` that
records the scenario after `--set`, the grid, the ranges, the chunk size and the ttpjax
version) until FILE is written, whole, at the end (CSV, NPZ and NetCDF alike); the folder
is then removed. After an interrupt, which keeps all the chunks finished so far, run the
same command again with `--resume`: the kept chunks are not computed again and the
results are those of an uninterrupted run. A `--resume` whose sweep differs from the
folder's manifest, or a new run (without `--resume`) that finds the folder, is an error
(status 2) that names the folder.

`ttpjax evaluate SCENARIO --dump FILE.toml` writes the scenario as it was evaluated, with
the `--set` overrides applied and every default filled in
(`ttpjax.scenarios.to_toml`); numbers are written exactly, so evaluating FILE.toml gives
bit-identical results.

## Overrides: `--set KEY.PATH=VALUE`

Any value can be overridden from the command line, repeatably. The value is read as TOML
(`2.5`, `true`, `"barten"`, `[1.0, 2.0]`; a bare word is taken as a string), the key path
is the dotted path of the table below (`imager.f_number`, `target.size_m`,
`atmosphere.transmission_per_km`), and the result is validated like the file:

    ttpjax evaluate report-4.5 --set target.contrast=0.1 --set task.preset=identify-12-target

A key that the file does not set but the table allows may be added by `--set`; to replace
a `task.v50` by a `task.preset` (or `ranges.km` by `start_km/stop_km/num`), edit the file.
"""

_STRUCTURE = """\
## Structure

    name = "my-sensor"                 # required
    description = "one line"           # shown by `ttpjax scenarios`
    [imager]                           # type + that front end's keys (tables below)
    type = "generic"
    [imager.display]                   # display keys
    [imager.observer]                  # observer keys (optional)
    [target]                           # size_m + contrast, or size_m + thermal Delta T
    [task]                             # preset = "..." or v50 = ...
    [atmosphere]                       # optional
    [enhancement]                      # optional
    [ranges]                           # km = [...] or start_km, stop_km, num

Rules that involve several keys:

* `[target]`: give `contrast`, or both `delta_t_K` and `scene_contrast_temperature_K`
  (thermal: C = Delta T / (2 SCN_TMP), Section 9.3), not both.
* `[task]`: exactly one of `preset` and `v50`.
* `[atmosphere]`: at most one of `transmission_per_km` / `extinction_per_km`, and at most
  one of `sky_to_ground` / `sky_to_ground_preset`. Nothing given: no atmosphere.
* `[ranges]`: `km = [...]`, or all three of `start_km`, `stop_km` (>= start) and `num`.
* `[imager.display]` of the generic imager needs `magnification > 0`; `glare_fL` must be
  below `luminance_fL`.
"""

_TAIL = """\
## Command-line output keys

Every command takes `--json` and then prints exactly one JSON object on stdout (progress
and messages go to stderr). Non-finite numbers are written as `null`. The keys below are
stable; new keys may be added.
"""


def _valid_text(p) -> str:
    """The valid values of a Param in words, with the physical reason of its limits."""
    if p.kind == "str" and not p.choices:
        return "a string"
    text = p.range_text() + (f" ({p.reason})" if p.reason else "")
    if p.kind == "float-array":
        return f"list of 1 to {p.max_length} numbers, each {text}"
    if p.kind == "int":
        return f"integer, {text}"
    return text


def param_table(params, title: str = "") -> str:
    """A Markdown table of a parameter table (key, type, unit, valid values and the reason
    of their limits, default)."""
    lines = [f"### {title}", ""] if title else []
    lines += ["| key | type | unit | valid | default | meaning |", "|---|---|---|---|---|---|"]
    for p in params:
        if p.required:
            default = "**required**"
        elif p.default is None:
            default = "optional"
        else:
            default = f"`{json.dumps(p.default)}`"
        unit = p.unit.replace("|", "\\|")
        lines.append(f"| `{p.name}` | {p.kind} | {unit} | {_valid_text(p)} | {default} | "
                     f"{p.doc} |")
    return "\n".join(lines) + "\n"


def _mtf_kinds_markdown() -> str:
    lines = ["### MTF components (`[[imager.h_pre]]`, `h_post`, `v_pre`, `v_post`)", "",
             "Each entry is a table with `kind` and that component's fields (object-space "
             "cy/mrad, mrad). `gaussian` also accepts `coef_mrad2` (MTF = exp(-coef f^2), "
             "Eq 4.16) instead of `sigma_mrad`.", "",
             "| kind | fields |", "|---|---|"]
    for kind, cls in MTF_KINDS.items():
        fields = [f for f in cls.__dataclass_fields__ if not f.startswith("_")]
        lines.append(f"| `{kind}` | {', '.join(f'`{f}`' for f in fields)} |")
    return "\n".join(lines) + "\n"


def _embedded_scenarios() -> str:
    """The table of embedded scenarios, then each one's file as written."""
    rows = ["| name | description |", "|---|---|"]
    rows += [f"| `{k}` | {v} |" for k, v in available().items()]
    parts = ["## Embedded scenarios\n\n`ttpjax scenarios show NAME` prints one (`--full`: "
             "every default filled in); `ttpjax init FILE.toml --from NAME` writes an "
             "editable copy.\n\n" + "\n".join(rows) + "\n"]
    for name in available():
        text = (SCENARIO_DIR / f"{name}.toml").read_text().rstrip("\n")
        parts.append(f"### `{name}`\n\n```toml\n{text}\n```\n")
    return "\n".join(parts)


def _uncertainty_markdown() -> str:
    """The ``[uncertainty]`` part of docs/scenarios.md: its keys and the law tables."""
    return (param_table(UNCERTAINTY, "`[uncertainty]`")
            + "\nEach key holds one law, an inline table, e.g. `v50 = {dist = \"lognormal\", "
            "sigma = 0.2}`, centred on the scenario's value (a normal's mean, a lognormal's "
            "median; a uniform interval must contain it). A preset task is read as its V50, "
            "a transmission as its extinction -ln(transmission_per_km). Used by "
            "`ttpjax evaluate --uncertainty N` and `ttpjax.uncertainty`; other commands "
            "ignore the section.\n\n"
            + param_table(DISTRIBUTION, "A law").replace("| float | key |",
                                                        "| float | the key's unit |")
            + f"\n`normal` takes `sd` or `rel_sd`, `lognormal` takes `sigma`, `uniform` "
            "takes `low` and `high` or `rel_half_width`. `sd`, `low` and `high` are "
            "absolute, in the unit of the uncertain key; `rel_` keys are fractions of the "
            "scenario's value. Each law is truncated to its key's domain (above): one that "
            f"puts more than {MAX_TRUNCATED:g} of its probability outside it is refused, "
            "a uniform must lie inside it.\n")


def scenarios_markdown() -> str:
    """The full text of docs/scenarios.md, from the parameter tables of the code."""
    parts = [_PROSE_HEAD, _STRUCTURE, "## Keys\n", param_table(TOP, "Top level")]
    parts.append("## `[imager]`\n\n`type` selects the front end: one of "
                 + ", ".join(f"`{k}`" for k in REGISTRY) + ". Its other keys:\n")
    for kind, cls in REGISTRY.items():
        doc = (cls.__doc__ or "").strip().split("\n")[0]
        parts.append(param_table(cls.DOMAIN.params, f"`type = \"{kind}\"`")
                     + (f"\n{doc}\n" if doc else ""))
    parts.append(_mtf_kinds_markdown())
    parts.append(param_table(DISPLAY_DOMAIN.params, "`[imager.display]`"))
    parts.append(param_table(OBSERVER_DOMAIN.params, "`[imager.observer]`"))
    parts.append(param_table(TARGET, "`[target]`"))
    parts.append(param_table(TASK, "`[task]`"))
    rows = ["| preset | V50 (cycles) | P chance | meaning |", "|---|---|---|---|"]
    rows += [f"| `{k}` | {v['v50']:g} | {v['p_chance']:.4g} | {v.get('description', '')} |"
             for k, v in TASK_PRESETS.items()]
    parts.append("Task presets (Table 6.2):\n\n" + "\n".join(rows) + "\n")
    parts.append(param_table(ATMOSPHERE, "`[atmosphere]`"))
    rows = ["| preset | SGR |", "|---|---|"]
    rows += [f"| `{k}` | {v:g} |" for k, v in SKY_TO_GROUND.items()]
    parts.append("Sky-to-ground presets (Table 8.1):\n\n" + "\n".join(rows) + "\n")
    parts.append(param_table(ENHANCEMENT, "`[enhancement]`")
                 + "\nModes: `none` (contrast gain kappa of the imager), `display` (the display "
                 "contrast is held at `display_contrast`: kappa = C_dsp / C(R), Eq 8.45), "
                 "`thermal-gain` (gain follows the atmospheric loss: C = C0 at every range, "
                 "noise scaled by exp(2 beta R)).\n")
    parts.append(param_table(RANGES, "`[ranges]`"))
    parts.append(param_table(CONSTRAINTS, "`[constraints]`")
                 + "\nRespected by `ttpjax optimize` and `ttpjax.optimize` (a design search), and "
                 "by `ttpjax sweep`, which marks infeasible designs (a `feasible` column and "
                 "each constraint's g, >= 0 when met) and stars the best feasible one; "
                 "`fixed_aperture_mm` makes the focal length follow F# (swept with it). The "
                 "options `--min-fov-deg`, `--min-fov-v-deg`, `--fixed-aperture-mm`, "
                 "`--max-aperture-mm`, `--max-f-number` and `--max-pixels` add to the table. "
                 "`ttpjax pareto --versus NAME:START:STOP:NUM` (`ttpjax.pareto`) sweeps one "
                 "key's limit, NAME the option without its dashes (`min_fov_deg`, "
                 "`fixed_aperture_mm`...), and draws the optimum against it.\n")
    parts.append(_uncertainty_markdown())
    parts.append(_embedded_scenarios())
    parts.append(_TAIL)
    for command, keys in OUTPUT_KEYS.items():
        rows = [f"### `ttpjax {command} --json`", "", "| key | meaning |", "|---|---|"]
        rows += [f"| `{k}` | {v} |" for k, v in keys.items()]
        parts.append("\n".join(rows) + "\n")
    return "\n".join(parts)
