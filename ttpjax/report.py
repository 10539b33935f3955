"""Output formatting: JSON conversion, text tables, generated docs (no model evaluations).

* :func:`to_jsonable` / :func:`dumps`: arrays -> lists, non-finite numbers -> ``null``
  (strict JSON, no NaN).
* :func:`format_table`: a plain fixed-width text table.
* :func:`optimize_table`, :func:`sensitivity_table`: the design search's before/after table
  and a sensitivity table, from numbers computed by :mod:`ttpjax.design`.
* :data:`OUTPUT_KEYS`: the stable, documented JSON keys of each ``ttpjax`` command (the CLI
  builds its objects against it and the tests check it).
* :func:`scenarios_markdown`: the text of ``docs/scenarios.md``, generated from the same
  parameter tables that validate scenario files, so documentation and checks cannot drift
  (``python docs/make_scenarios_md.py`` rewrites the file; a test compares it).
"""

from __future__ import annotations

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
        "netd_mK": "thermal imagers: per-pixel, per-frame NETD in mK at the imager's frame "
                   "rate (the one its D* gives, or imager.netd_mK as given); null for other "
                   "front ends",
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
        "scenario": "the embedded scenario the demo runs",
        "objective": "the optimised objective",
        "initial": "object: parameter path -> starting value",
        "optimal": "object: parameter path -> optimised value",
        "value_initial": "objective at the start",
        "value_optimal": "objective at the optimum",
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
    return [("NETD", f"{netd_mK:.4g} mK (per pixel, per frame)")]


def format_pairs(pairs) -> str:
    """'key: value' lines, keys padded."""
    width = max(len(k) for k, _ in pairs)
    return "\n".join(f"{k.ljust(width)}  {fmt(v) if not isinstance(v, str) else v}"
                     for k, v in pairs)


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
                 "`--max-aperture-mm`, `--max-f-number` and `--max-pixels` add to the table.\n")
    parts.append(_embedded_scenarios())
    parts.append(_TAIL)
    for command, keys in OUTPUT_KEYS.items():
        rows = [f"### `ttpjax {command} --json`", "", "| key | meaning |", "|---|---|"]
        rows += [f"| `{k}` | {v} |" for k, v in keys.items()]
        parts.append("\n".join(rows) + "\n")
    return "\n".join(parts)
