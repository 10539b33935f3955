"""The ``ttpjax`` command line: evaluate, curves, gradient, optimize, pareto, sweep, demo,
scenarios, init.

Every command reads a scenario by embedded name or path, applies ``--set KEY.PATH=VALUE``
overrides and validates everything *before* any computation, output paths included (a
file's folder must take a new file); bad input prints one ``error: ...`` line on stderr
(naming the key, the value and what is allowed) and exits with status 2, having written
nothing. Every file is written whole or not at all (:func:`ttpjax._files.atomic_write`); a
write that fails anyway is one ``error: cannot write ...`` line and status 2, an interrupt
(Ctrl-C) status 130. ``ttpjax sweep --out`` keeps each finished chunk of designs until the
output is complete, so ``--resume`` finishes an interrupted sweep. ``--json`` prints
exactly one JSON object on stdout (keys: :data:`ttpjax.report.OUTPUT_KEYS`, documented in
docs/scenarios.md).
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import time
from pathlib import Path

from . import __version__
from ._compile_cache import (
    COMPILE_CACHE_ENV,
    FAST_COMPILE_OPTIONS,
    SWEEP_COMPILE_OPTIONS,
    compile_cache_dir,
    compile_cache_settings,
    program_store_dir,
)
from ._files import ChunkStore, WriteError, atomic_write, check_dir, check_file, make_dir
from .config_paths import get_value, set_value
from .params import ParameterError

PROBABILITIES = (0.5, 0.8, 0.9)

# ----------------------------------------------------------------------------- helpers


def _err(msg: str) -> None:
    print(msg, file=sys.stderr)


def _emit(args, obj, text: str) -> None:
    """One JSON object (``--json``) or the readable text, on stdout."""
    from .report import dumps

    if getattr(args, "json", False):
        print(dumps(obj))
    else:
        print(text)


#: Constraint options of ``optimize`` and ``sweep``: option -> ``[constraints]`` key.
CONSTRAINT_OPTIONS = {
    "--min-fov-deg": "min_fov_h_deg",
    "--min-fov-v-deg": "min_fov_v_deg",
    "--fixed-aperture-mm": "fixed_aperture_mm",
    "--max-aperture-mm": "max_aperture_mm",
    "--max-f-number": "max_f_number",
    "--max-pixels": "max_pixels",
}


def _overrides(args) -> list:
    """--set, then the constraint options as ``constraints.KEY=VALUE`` overrides (each
    checked against its ``[constraints]`` key's range, the option named in the error)."""
    from .params import check_value
    from .scenarios import CONSTRAINTS

    params = {p.name: p for p in CONSTRAINTS}
    out = list(getattr(args, "set", None) or [])
    for option, key in CONSTRAINT_OPTIONS.items():
        value = getattr(args, key, None)
        if value is not None:
            check_value(option, value, params[key])
            out.append(f"constraints.{key}={value!r}")
    return out


def _load_config(args) -> dict:
    """The validated config of SCENARIO with --set (and the constraint options) applied
    (nothing built or computed)."""
    from . import scenarios as S

    return S.load_config(args.scenario, _overrides(args))


def _load(args):
    """(validated config, built scenario) from SCENARIO and --set."""
    from . import scenarios as S

    cfg = _load_config(args)
    return cfg, S.build(cfg)


def _float_path(cfg: dict, path: str, what="parameter") -> float:
    """The float at a dotted path of a validated config (ParameterError otherwise)."""

    if path.startswith("ranges.") or path in ("name", "description"):
        raise ParameterError(f"{path}: not a model parameter ({what}s must be numeric keys of "
                             "imager, target, task, atmosphere or enhancement)")
    try:
        value = get_value(cfg, path)
    except ParameterError:
        raise ParameterError(f"{path}: no such key in the scenario (a {what} must be a numeric "
                             "key that the scenario sets or fills by default, e.g. "
                             "imager.display.magnification)") from None
    if isinstance(value, int) and not isinstance(value, bool):
        raise ParameterError(f"{path} = {value!r}: an integer key; the model does not treat it "
                             f"as continuous, so it cannot be a {what} (set its value with "
                             "--set)")
    if isinstance(value, bool) or not isinstance(value, float):
        raise ParameterError(f"{path} = {value!r}: not a continuous (float) parameter; "
                             f"a {what} must be a float key")
    return value


def _design_inputs(args, cfg) -> list:
    """Validate --objective and --params against the scenario, before any computation.

    Returns the parameter paths. The objective grammar is
    :func:`ttpjax.design.parse_objective` (``range@0.5``, ``probability@2``,
    ``mean-probability@1:3``, weighted multi-task sums).
    """
    from . import design

    try:
        design.parse_objective(args.objective)
    except ParameterError as err:
        raise ParameterError(f"--objective = {args.objective!r}: {err}") from None
    if not [p for p in args.params.split(",") if p.strip()]:
        raise ParameterError(f"--params = {args.params!r}: give one or more KEY.PATHs, "
                             "comma-separated")
    try:
        return design.check_params(cfg, args.params)
    except ParameterError as err:
        msg = str(err).removeprefix("params: ")
        raise ParameterError(f"--params = {args.params!r}: {msg}") from None


FIGURE_SUFFIXES = (".png", ".pdf")


def _check_out_path(path: str | None, suffixes: tuple, key: str = "--out") -> Path | None:
    """An output file option checked before any computation (nothing is created): known
    suffix, not a folder, its folder takes a new file (:func:`ttpjax._files.check_file`)."""
    return None if path is None else check_file(path, suffixes, key=key)


def _check_out_dir(path: str | None, key: str = "--out") -> Path | None:
    """An output folder option checked before any computation (created only when writing;
    :func:`ttpjax._files.check_dir`)."""
    return None if path is None else check_dir(path, key=key)


# ----------------------------------------------------------------------------- model glue


def _model_kwargs(sc) -> dict:
    """The scenario's atmosphere and enhancement, as keywords of the model's entry points."""
    return {"atmosphere": sc.atmosphere, "enhancement": sc.enhancement}


def _ranges_at(sc, probs=PROBABILITIES):
    """Ranges (km) at which P falls to each of ``probs`` (:func:`ttpjax.range_at_probability`)
    and whether 0.01-100 km brackets each."""
    import numpy as np

    from .performance import range_at_probability

    return range_at_probability(sc.imager, sc.target, sc.task, np.asarray(probs, float),
                                **_model_kwargs(sc))


def _task_name(cfg) -> str:
    return cfg["task"].get("preset", "custom")


def _range_dict(r, ok, probs=PROBABILITIES):
    import numpy as np

    r, ok = np.asarray(r), np.asarray(ok)
    return {f"{p:g}": (float(r[i]) if bool(ok[i]) else None) for i, p in enumerate(probs)}


# ----------------------------------------------------------------------------- commands


def cmd_scenarios(args) -> int:
    """``ttpjax scenarios [list]``: the embedded scenarios; ``scenarios show NAME``: one."""
    from . import scenarios as S
    from .report import format_table

    if getattr(args, "action", None) == "show":
        text = _scenario_text(args)
        _emit(args, {"scenario": args.scenario, "toml": text}, text.rstrip("\n"))
        return 0
    names = S.available()
    _emit(args, names, format_table(["scenario", "description"], list(names.items()))
          + "\n\nprint one: ttpjax scenarios show NAME; an editable copy: "
            "ttpjax init FILE.toml --from NAME")
    return 0


def _scenario_text(args, name=None) -> str:
    """SCENARIO as TOML: the text as written (comments kept), renamed to ``name`` if given;
    with --set or --full the validated config, every default filled in."""
    from . import scenarios as S

    cfg = _load_config(args)  # validates the scenario and --set first
    if args.set or args.full:
        if name is not None:
            cfg = {**cfg, "name": name}
        how = f" with --set {' --set '.join(args.set)}" if args.set else ""
        return (f"# scenario {args.scenario}{how}, every default filled in "
                "(docs/scenarios.md lists the keys)\n" + S.to_toml(cfg))
    text = S.source_text(args.scenario)
    return text if name is None else S.renamed_text(text, name)


def cmd_init(args) -> int:
    """``ttpjax init FILE --from SCENARIO``: an editable copy of a scenario."""
    path = Path(args.file)
    out = _check_out_path(str(path if path.suffix else path.with_suffix(".toml")), (".toml",),
                          key="FILE")
    if out.exists() and not args.force:
        raise ParameterError(f"FILE = {str(out)!r}: exists; choose another name or pass "
                             "--force to replace it")
    text = _scenario_text(args, name=out.stem)
    atomic_write(out, lambda tmp: tmp.write_text(text))
    _emit(args, {"scenario": args.scenario, "file": str(out)},
          f"wrote {out} (a copy of {args.scenario}); edit it, then: ttpjax evaluate {out}")
    return 0


def cmd_evaluate(args) -> int:
    import numpy as np

    from .imagers.thermal import netd_mK
    from .performance import evaluate
    from .report import format_pairs, format_table, netd_pairs

    dump = _check_out_path(args.dump, (".toml",), key="--dump")
    plot = _check_out_path(args.plot, FIGURE_SUFFIXES, "--plot")
    if args.seed is not None and args.uncertainty is None:
        raise ParameterError("--seed: only with --uncertainty N")
    cfg, sc = _load(args)
    unc = None
    if args.uncertainty is not None:  # validates the [uncertainty] section first
        from .uncertainty import uncertainty

        unc = uncertainty(cfg, args.uncertainty, seed=args.seed or 0)
    if dump is not None:
        from .scenarios import to_toml

        atomic_write(dump, lambda tmp: Path(tmp).write_text(to_toml(cfg)))
    perf = evaluate(sc.imager, sc.target, sc.task, sc.range_km, **_model_kwargs(sc),
                    probabilities=PROBABILITIES)
    at_p = _range_dict(perf.range_at_probability, perf.bracketed)
    obj = {
        "scenario": sc.name,
        "description": sc.description,
        "task": _task_name(cfg),
        "v50": float(sc.task.v50),
        "metric_direction": sc.task.direction,
        "ranges_km": perf.range_km,
        "probability": perf.probability,
        "probability_measured": perf.probability_measured,
        "n_resolved": perf.n_resolved,
        "n_sampled": perf.n_sampled,
        "ttp_h": perf.ttp_h,
        "ttp_v": perf.ttp_v,
        "target_contrast": perf.contrast,
        "srr_h": perf.srr_h,
        "srr_v": perf.srr_v,
        "range_km_at_probability": at_p,
        "netd_mK": netd_mK(sc.imager),
        "uncertainty": None,
    }
    head = format_pairs([
        ("scenario", f"{sc.name}: {sc.description}"),
        ("task", f"{_task_name(cfg)} (V50 {float(sc.task.v50):g} cycles, TTPF "
                 f"{sc.task.ttpf}, {sc.task.direction} metric)"),
        *[(f"range at P = {k}", "not crossed in 0.01-100 km" if v is None else f"{v:.4g} km")
          for k, v in at_p.items()],
        *netd_pairs(obj["netd_mK"]),
    ])
    cols = [perf.range_km, perf.contrast, perf.ttp_h, perf.ttp_v, perf.n_resolved,
            perf.n_sampled, perf.srr_h, perf.srr_v, perf.probability, perf.probability_measured]
    rows = np.stack([np.asarray(c, float) for c in cols], axis=1).tolist()
    table = format_table(["R km", "C_tgt", "TTP_H", "TTP_V", "N_res", "N_samp", "SRR_H",
                          "SRR_V", "P", "P_meas"], rows)
    text = head + "\n\n" + table
    if unc is not None:
        from .report import uncertainty_json, uncertainty_table

        obj["uncertainty"] = uncertainty_json(unc)
        text += "\n\n" + uncertainty_table(unc)
    if plot is not None:
        from . import plots

        task = f"{_task_name(cfg)}, V50 {float(sc.task.v50):g} cycles"
        fig = (plots.uncertainty_figure(unc, title=sc.name, task=task) if unc is not None
               else plots.probability_figure({sc.name: (perf.range_km, perf.probability)},
                                             task=task))
        plots.save(fig, plot)
        text += f"\n\nwrote {plot}"
    _emit(args, obj, text)
    return 0


def _default_curve_range(sc) -> float:
    """Range at P = 0.5, or the middle scenario range when P = 0.5 is not crossed."""
    import numpy as np

    r, ok = _ranges_at(sc, (0.5,))
    if bool(np.asarray(ok)[0]):
        return float(np.asarray(r)[0])
    ranges = np.asarray(sc.range_km)
    return float(ranges[len(ranges) // 2])


def cmd_curves(args) -> int:
    import numpy as np

    from .curves import ctf_at_range, half_sample_frequencies
    from .report import format_table

    if args.range_km is not None and not (math.isfinite(args.range_km) and args.range_km > 0):
        raise ParameterError(f"--range-km = {args.range_km!r}: out of range; allowed: "
                             "0 < value (in km)")
    out = _check_out_path(args.plot, FIGURE_SUFFIXES, "--plot")
    cfg, sc = _load(args)
    r = args.range_km if args.range_km is not None else _default_curve_range(sc)
    at_r = ctf_at_range(sc.imager, sc.target, r, **_model_kwargs(sc))
    curves, ctf_h, ctf_v, c = at_r.curves, at_r.ctf_sys_h, at_r.ctf_sys_v, at_r.contrast
    f = np.asarray(curves.frequency)
    obj = {
        "scenario": sc.name,
        "range_km": r,
        "frequency_cy_per_mrad": f,
        "ctf_eye": curves.ctf_eye,
        "ctf_sys_h": ctf_h,
        "ctf_sys_v": ctf_v,
        "mtf_sys_h": curves.mtf_h,
        "mtf_sys_v": curves.mtf_v,
        "noise_bandwidth_h": curves.qh,
        "noise_bandwidth_v": curves.qv,
        "target_contrast": float(c),
    }
    if out is not None:
        from . import plots

        plots.save(plots.ctf_figure(f, np.asarray(ctf_h), np.asarray(ctf_v), float(c),
                                    ctf_eye=np.asarray(curves.ctf_eye),
                                    title=f"{sc.name}, R = {r:.3g} km",
                                    half_sample=half_sample_frequencies(sc.imager, r)), out)
    # the readable table: ~24 log-spaced rows where the system still responds
    visible = np.nonzero(np.minimum(np.asarray(ctf_h), np.asarray(ctf_v)) < 1.0)[0]
    lo, hi = (visible[0], visible[-1]) if visible.size else (0, f.size - 1)
    idx = np.unique(np.linspace(lo, hi, 24).round().astype(int))
    cols = [f, curves.ctf_eye, ctf_h, ctf_v, curves.mtf_h, curves.mtf_v, curves.qh, curves.qv]
    rows = np.stack([np.asarray(x, float)[idx] for x in cols], axis=1).tolist()
    text = (f"scenario {sc.name}; range {r:.4g} km; target contrast {float(c):.4g}\n\n"
            + format_table(["f cy/mrad", "CTF_eye", "CTF_sys_H", "CTF_sys_V", "MTF_H", "MTF_V",
                            "QH", "QV"], rows))
    if out is not None:
        text += f"\n\nwrote {out}"
    _emit(args, obj, text)
    return 0


def cmd_gradient(args) -> int:
    from . import design
    from .report import format_table

    cfg = _load_config(args)
    params = _design_inputs(args, cfg)
    res = design.gradient(cfg, args.objective, params)
    grad, ela = dict(res["gradient"]), dict(res["elasticity"])
    obj = {"scenario": cfg["name"], "objective": args.objective, "value": float(res["value"]),
           "gradient": {p: float(grad[p]) for p in params},
           "elasticity": {p: float(ela[p]) for p in params}}
    if res.get("unit"):
        obj["unit"] = res["unit"]
    rows = [(p, design.get_value(cfg, p), grad[p], ela[p]) for p in params]
    text = (f"{cfg['name']}: {args.objective} = {float(res['value']):.6g} "
            f"{res.get('unit', '')}\n\n"
            + format_table(["parameter", "value", "d objective / d p", "elasticity"], rows))
    _emit(args, obj, text)
    return 0


def _parse_bounds(cfg, items, params) -> dict | None:
    if not items:
        return None
    bounds = {}
    for item in items:
        key, sep, rng = item.partition("=")
        lo, sep2, hi = rng.partition(":")
        try:
            lo_v, hi_v = float(lo), float(hi)
        except ValueError:
            lo_v = hi_v = float("nan")
        if not sep or not sep2 or not (lo_v < hi_v):
            raise ParameterError(f"--bound {item!r}: expected KEY.PATH=LOW:HIGH with LOW < HIGH")
        if key not in params:
            raise ParameterError(f"--bound {item!r}: {key} is not one of --params "
                                 f"({', '.join(params)})")
        bounds[key] = (lo_v, hi_v)
    return bounds


def cmd_optimize(args) -> int:
    """``ttpjax optimize``: :func:`ttpjax.optimize` on a scenario, table and files."""
    from . import design

    plot = _check_out_path(args.plot, FIGURE_SUFFIXES, "--plot")
    outdir = None if args.no_save else _check_out_dir(args.out)
    try:
        design.check_solver(args.solver)
    except ParameterError as err:
        raise ParameterError(f"--solver = {args.solver!r}: {err}") from None
    if args.max_steps < 1:
        raise ParameterError(f"--max-steps = {args.max_steps}: allowed: an integer >= 1")
    if args.multistart < 0:
        raise ParameterError(f"--multistart = {args.multistart}: allowed: an integer >= 0")
    cfg = _load_config(args)
    params = _design_inputs(args, cfg)
    bounds = _parse_bounds(cfg, args.bound, params)
    res = design.optimize(cfg, args.objective, params, solver=args.solver, bounds=bounds,
                          multistart=args.multistart, max_steps=args.max_steps,
                          out=outdir, stem=cfg["name"])
    summary = res.summarize()
    files = [Path(f) for f in res.files]
    if plot is not None:
        res.plot_convergence(plot)
        files.append(plot)
    obj = {"scenario": cfg["name"], "objective": args.objective,
           "initial": {p: float(res.initial[p]) for p in params},
           "optimal": {p: float(res.optimal[p]) for p in params},
           "value_initial": float(res.value_initial), "value_optimal": float(res.value_optimal),
           "iterations": int(res.iterations), "converged": bool(res.converged),
           "status": res.status, "solver": str(res.solver), "grad_norm": float(res.grad_norm),
           "evaluations": int(res.evaluations), "history": res.history,
           "range_km_initial": summary["range_km_initial"],
           "range_km_optimal": summary["range_km_optimal"],
           "constraints": res.constraints, "shadow_prices": res.shadow_prices,
           "files": [str(f) for f in files]}
    if res.spread:
        obj["spread"] = res.spread
    text = res.table() + "".join(f"\nwrote {f}" for f in files)
    _emit(args, obj, text)
    return 0


def cmd_pareto(args) -> int:
    """``ttpjax pareto``: :func:`ttpjax.pareto`, the front's table and files."""
    from .design import pareto as P

    csv = _check_out_path(args.csv, (".csv",), "--csv")
    outdir = _check_out_dir(args.out)
    versus, values = P.parse_versus(args.versus)
    if getattr(args, P.VERSUS[versus], None) is not None:
        raise ParameterError(f"--versus {versus}: the swept constraint cannot also be given "
                             "as an option")
    cfg = _load_config(args)
    params = _design_inputs(args, cfg)
    bounds = _parse_bounds(cfg, args.bound, params)
    front = P.pareto(cfg, args.objective, params, versus, values, solver=args.solver,
                     bounds=bounds, multistart=args.multistart, max_steps=args.max_steps,
                     out=outdir, stem=cfg["name"])
    files = list(front.files)
    if csv is not None:
        files.append(front.write_csv(csv))
    obj = {**front.to_dict(), "files": [str(f) for f in files]}
    _emit(args, obj, front.table() + "".join(f"\nwrote {f}" for f in files))
    return 0


# ------------------------------------------------------------------ sweep


def parse_grid(text: str) -> tuple[str, list[float]]:
    """'imager.f_number=1:4:7' -> ('imager.f_number', [1.0, 1.5, ..., 4.0])."""
    import numpy as np

    key, sep, spec = text.partition("=")
    parts = spec.split(":")
    allowed = "expected KEY.PATH=START:STOP:NUM (NUM an integer from 1 to 10000)"
    if not sep or not key.strip() or len(parts) != 3:
        raise ParameterError(f"--grid {text!r}: {allowed}")
    try:
        start, stop = float(parts[0]), float(parts[1])
        num_f = float(parts[2])
    except ValueError:
        raise ParameterError(f"--grid {text!r}: {allowed}") from None
    if not (math.isfinite(start) and math.isfinite(stop)) or num_f != int(num_f) or not (
        1 <= num_f <= 10_000
    ):
        raise ParameterError(f"--grid {text!r}: {allowed}")
    return key.strip(), np.linspace(start, stop, int(num_f)).tolist()


MAX_SWEEP_POINTS = 2_000_000


def _validate_sweep(args):
    """Read, override and validate the scenario and every grid value (no computation)."""
    from . import scenarios as S

    raw = S.read(args.scenario)
    for item in _overrides(args):
        key, value = S.parse_override(item)
        raw = set_value(raw, key, value, create=True)
    cfg = S.validate_config(raw)
    grid = [parse_grid(g) for g in args.grid]
    keys = [k for k, _ in grid]
    if len(set(keys)) != len(keys):
        raise ParameterError("--grid: a key is swept twice")
    n = math.prod(len(v) for _, v in grid)
    if n > MAX_SWEEP_POINTS:
        raise ParameterError(f"--grid: {n} points; allowed: at most {MAX_SWEEP_POINTS}")
    for key, values in grid:
        for v in sorted(set(values)):
            S.validate_config(set_value(raw, key, v, create=True))
        checked = S.validate_config(set_value(raw, key, values[0], create=True))
        _float_path(checked, key, "swept key")
    if len(grid) <= 8:  # cross-key checks at the corners of the grid
        for corner in itertools.product(*[(v[0], v[-1]) for _, v in grid]):
            c = raw
            for key, v in zip(keys, corner):
                c = set_value(c, key, v, create=True)
            S.validate_config(c)
    return cfg, grid


def _run_sweep(cfg, grid, feas, progress=True, chunk_size=None, store=None):
    """Full-factorial sweep through :func:`ttpjax.sweep.sweep` (vmapped, chunked, sharded):
    P at the scenario's ranges and the range at each of PROBABILITIES, in one compiled call
    per chunk of ``chunk_size`` designs. With a :class:`ttpjax._files.ChunkStore`, the
    chunks it holds are taken from it and every chunk computed is saved into it as soon as
    it is done. Returns (points [n, k], probability [n, n_ranges], range at P [n, 3],
    bracketed [n, 3])."""
    from .sweep import sweep

    keys = [k for k, _ in grid]
    points = _sweep_points(grid)
    columns = {k: points[:, j] for j, k in enumerate(keys)}
    out = sweep(cfg, {**columns, **feas["derived"]},
                ranges_km=_sweep_ranges(cfg), progress=progress, outputs=("probability",),
                probabilities=PROBABILITIES, chunk_size=chunk_size,
                done=None if store is None else store.load(),
                on_chunk=None if store is None else store.save)
    return points, out["probability"], out["range_at_probability"], out["bracketed"]


def _sweep_feasibility(cfg, grid) -> dict:
    """The scenario's [constraints] at every design of the grid
    (:func:`ttpjax.design.feasibility`): the values its couplings derive (swept with the
    design), each constraint's g and whether the design is feasible."""
    from .design import feasibility

    points = _sweep_points(grid)
    return feasibility(cfg, {k: points[:, j] for j, (k, _) in enumerate(grid)})


def _sweep_points(grid):
    """The full-factorial designs [n, k] of the grid, the first key varying slowest."""
    import numpy as np

    mesh = np.meshgrid(*[np.asarray(v, float) for _, v in grid], indexing="ij")
    return np.stack([m.reshape(-1) for m in mesh], axis=1)


def _sweep_store(out: Path, cfg, grid, chunk_size) -> ChunkStore:
    """Where ``ttpjax sweep --out FILE`` keeps its finished chunks: ``FILE.partial/``, with a
    manifest of everything that decides the results (scenario after --set, grid, ranges,
    probabilities, chunk width, version), so that --resume only continues the same sweep."""
    import jax

    from .report import to_jsonable
    from .sweep import chunk_width

    n = math.prod(len(v) for _, v in grid)
    manifest = {"ttpjax": __version__, "command": "sweep", "scenario": cfg,
                "grid": [[k, v] for k, v in grid], "ranges_km": _sweep_ranges(cfg),
                "probabilities": list(PROBABILITIES), "n_designs": n,
                "chunk_size": chunk_width(n, chunk_size, len(jax.devices()))}
    return ChunkStore(out.with_name(out.name + ".partial"), to_jsonable(manifest))


def _sweep_ranges(cfg):
    import numpy as np

    r = cfg["ranges"]
    return np.asarray(r["km"], float) if "km" in r else np.linspace(
        r["start_km"], r["stop_km"], int(r["num"]))


def _write_sweep(out: Path, cfg, grid, points, prob, r_at, ok, feas):
    import numpy as np

    keys = [k for k, _ in grid]
    g_names = list(feas["g"])
    ranges = _sweep_ranges(cfg)
    r_at = np.where(ok, r_at, np.nan)
    suffix = out.suffix.lower()

    def write_csv(tmp):
        import csv

        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(keys + list(feas["derived"]) + [f"range_km_at_{p:g}" for p in PROBABILITIES]
                       + [f"p_at_{x:.6g}_km" for x in ranges]
                       + (["feasible"] + [f"g: {n}" for n in g_names] if g_names else []))
            for i in range(points.shape[0]):
                w.writerow([f"{v:.10g}" for v in points[i]]
                           + [f"{v[i]:.10g}" for v in feas["derived"].values()]
                           + ["" if not np.isfinite(v) else f"{v:.10g}" for v in r_at[i]]
                           + [f"{v:.10g}" for v in prob[i]]
                           + ([str(bool(feas["feasible"][i])).lower()]
                              + [f"{feas['g'][n][i]:.10g}" for n in g_names]
                              if g_names else []))

    shape = tuple(len(v) for _, v in grid)

    def write_npz(tmp):
        with open(tmp, "wb") as fh:
            np.savez(fh, keys=np.asarray(keys), points=points, ranges_km=ranges,
                     probabilities=np.asarray(PROBABILITIES),
                     probability=prob.reshape(shape + (ranges.size,)),
                     range_km_at_probability=r_at.reshape(shape + (len(PROBABILITIES),)),
                     feasible=feas["feasible"].reshape(shape),
                     constraint_names=np.asarray(g_names, dtype=str),
                     constraint_g=np.stack([feas["g"][n].reshape(shape) for n in g_names])
                     if g_names else np.zeros((0,) + shape),
                     **{f"derived:{k}": v.reshape(shape) for k, v in feas["derived"].items()},
                     **{f"axis_{i}": np.asarray(v) for i, (_, v) in enumerate(grid)})

    def write_nc(tmp):
        import xarray as xr

        dims = [f"d{i}" for i in range(len(keys))]
        coords = {d: np.asarray(v) for d, (_, v) in zip(dims, grid)}
        coords.update(range_km=ranges, p=np.asarray(PROBABILITIES))
        ds = xr.Dataset(
            {"probability": (dims + ["range_km"], prob.reshape(shape + (ranges.size,))),
             "range_km_at_probability": (dims + ["p"],
                                         r_at.reshape(shape + (len(PROBABILITIES),))),
             "feasible": (dims, feas["feasible"].reshape(shape)),
             **{f"g: {n}": (dims, feas["g"][n].reshape(shape)) for n in g_names},
             **{k: (dims, v.reshape(shape)) for k, v in feas["derived"].items()}},
            coords=coords, attrs={"scenario": cfg["name"], "keys": ",".join(keys)})
        ds.to_netcdf(tmp)

    atomic_write(out, {".csv": write_csv, ".npz": write_npz, ".nc": write_nc}[suffix])


def _split_cpu(n, program):
    """--cpu-devices: split the host CPU into JAX devices before JAX starts, so the sweep
    shards over the cores (:func:`ttpjax.sweep.use_cpu_devices`). By default only the
    program itself (``ttpjax ...``, ``python -m ttpjax``) splits, one device per core, and
    keeps what JAX has where it has started; ``main([...])`` called from Python leaves the
    caller's JAX alone. An explicit ``n`` that cannot be had (or is invalid) is an error.
    Returns the number of CPU devices."""
    import jax

    from .sweep import use_cpu_devices

    if n is None and not program:
        return len(jax.devices("cpu"))
    try:
        return use_cpu_devices(n)
    except (ParameterError, RuntimeError) as err:
        if n is not None:
            raise ParameterError(f"--cpu-devices={n}: {err}") from None
        return len(jax.devices("cpu"))


def cmd_sweep(args) -> int:
    import numpy as np

    from .report import format_table

    suffixes = (".csv", ".npz")
    try:
        import xarray  # noqa: F401

        suffixes += (".nc",)
    except ImportError:
        pass
    out = _check_out_path(args.out, suffixes)
    plot = _check_out_path(args.plot, FIGURE_SUFFIXES, "--plot")
    if args.resume and out is None:
        raise ParameterError("--resume: needs --out FILE (the finished chunks of a sweep are "
                             "kept in FILE.partial/)")
    if args.chunk_size is not None and args.chunk_size < 1:
        raise ParameterError(f"--chunk-size = {args.chunk_size}: allowed: an integer >= 1")
    cpu_devices = _split_cpu(args.cpu_devices, args.program)
    cfg, grid = _validate_sweep(args)
    feas = _sweep_feasibility(cfg, grid)  # the constraints' keys checked before computing
    if plot is not None and len(grid) > 2:
        raise ParameterError("--plot: only for sweeps of one or two keys")
    keys = [k for k, _ in grid]
    store = None if out is None else _sweep_store(out, cfg, grid, args.chunk_size)
    resumed = 0 if store is None else store.check(args.resume, key=f"--out = {str(out)!r}")
    t0 = time.perf_counter()
    try:
        points, prob, r_at, ok = _run_sweep(cfg, grid, feas, progress=not args.no_progress,
                                            chunk_size=args.chunk_size, store=store)
        elapsed = time.perf_counter() - t0
        if out is not None:
            _write_sweep(out, cfg, grid, points, prob, r_at, ok, feas)
    except KeyboardInterrupt:
        if store is None:
            raise
        _err(("\n" if not args.no_progress else "") + _sweep_interrupted(store))
        return 130
    if store is not None:
        store.remove()  # the output is complete
    feasible = feas["feasible"]
    r50 = np.where(ok[:, 0] & feasible, r_at[:, 0], -np.inf)
    best_i = int(np.argmax(r50))
    best = None
    if np.isfinite(r50[best_i]):
        best = {k: float(points[best_i, j]) for j, k in enumerate(keys)}
        best.update({k: float(v[best_i]) for k, v in feas["derived"].items()})
        best["range_km_at_0.5"] = float(r50[best_i])
    if plot is not None:
        from . import plots

        shape = tuple(len(v) for _, v in grid)
        z = np.where(ok[:, 0], r_at[:, 0], np.nan).reshape(shape)
        from .design import param_label

        fig = plots.sweep_figure([k for k, _ in grid], [np.asarray(v) for _, v in grid], z,
                                 zlabel="range at P = 0.5 (km)", title=cfg["name"],
                                 feasible=feasible.reshape(shape),
                                 labels=[f"{param_label(cfg, k)} [{k}]" for k, _ in grid])
        plots.save(fig, plot)
    obj = {"scenario": cfg["name"], "grid": {k: v for k, v in grid},
           "n_points": int(points.shape[0]), "out": str(out) if out else None,
           "best": best, "elapsed_s": elapsed, "cpu_devices": cpu_devices,
           "chunks_resumed": resumed, "n_feasible": int(feasible.sum()),
           "constraints": [c for c in feas["g"]]}
    if plot is not None:
        obj["plot"] = str(plot)
    shown = [i for i in np.argsort(-r50)[:10] if np.isfinite(r50[i])]
    rows = [[*points[i], *np.where(ok[i], r_at[i], np.nan)] for i in shown]
    again = f" ({resumed} chunk(s) taken from {str(store.folder)!r})" if resumed else ""
    limits = ""
    if feas["g"]:
        limits = (f"; {int(feasible.sum())} feasible under {', '.join(feas['g'])}"
                  + (f" (swept with {', '.join(feas['derived'])})" if feas["derived"] else ""))
    text = (f"{cfg['name']}: {points.shape[0]} designs in {elapsed:.2f} s{again}{limits}\n\n"
            + ("best feasible designs (longest range at P = 0.5):\n"
               + format_table(keys + [f"R@{p:g} km" for p in PROBABILITIES], rows)
               if rows else "no feasible design with a range at P = 0.5 in 0.01-100 km"))
    for f in (out, plot):
        if f is not None:
            text += f"\nwrote {f}"
    _emit(args, obj, text)
    return 0


def _sweep_interrupted(store: ChunkStore) -> str:
    """The one line after Ctrl-C: how many chunks are kept and how to finish. A folder
    with no finished chunk is removed."""
    kept, total = len(store.indices()), -(-store.manifest["n_designs"]
                                         // store.manifest["chunk_size"])
    if not kept:
        store.remove()
        return "interrupted: no chunk of designs was finished; nothing kept"
    return (f"interrupted: {kept} of {total} chunks of designs kept in "
            f"{str(store.folder)!r}; rerun the same command with --resume to finish")


# ------------------------------------------------------------------ demo


def cmd_demo(args) -> int:
    from . import plots
    from .design import demo

    t0 = time.perf_counter()
    outdir = _check_out_dir(args.out)

    def log(msg):
        print(msg, file=sys.stderr if args.json else sys.stdout, flush=True)

    log(f"ttpjax demo: {demo.SCENARIO} at a {demo.APERTURE_MM:g} mm aperture, a "
        f"{demo.FOV_DEG:g} deg field and at most {demo.N_MAX:.0f} pixels across it, "
        f"D* {demo.DSTAR:.3g} cm sqrt(Hz)/W")
    log(f"  maximising R50 over {', '.join(demo.BOUNDS)} (ttpjax.optimize, L-BFGS-B) ...")
    res = demo.run(log)
    figs = demo.figures(res)
    make_dir(outdir)
    files = []
    for stem, fig in figs.items():
        files += plots.save(fig, outdir / stem, formats=("png", "pdf"))
    elapsed = time.perf_counter() - t0
    obj = {**res.to_dict(), "files": [str(p) for p in files], "elapsed_s": elapsed}
    text = ("\n" + res.text() + f"\n\nwrote {len(files)} figure files to {outdir}/:\n"
            + "\n".join(f"  {p}" for p in files) + f"\n\ndone in {elapsed:.1f} s")
    _emit(args, obj, text)
    return 0


# ----------------------------------------------------------------------------- parser


def _add_objective(p):
    """--objective and --params, shared by `gradient` and `optimize`."""
    p.add_argument("--objective", required=True, metavar="OBJ",
                   help="probability@RANGE_KM, range@PROBABILITY, mean-probability@R1:R2 "
                        "or a weighted sum such as '0.5*range@0.5[detect] + "
                        "0.5*range@0.5[identify]'; a term may cut the TTP band: "
                        "'range@0.5[band<=half-sample]', 'probability@2[identify, "
                        "band<=3.5]' (cy/mrad)")
    p.add_argument("--params", required=True, metavar="KEY[,KEY...]",
                   help="comma-separated scenario key paths (float values)")


def _add_constraints(p, what):
    """The constraint options (:data:`CONSTRAINT_OPTIONS`); ``what`` the command's verb."""
    g = p.add_argument_group("constraints", f"limits the {what} respects (added to the "
                             "scenario's [constraints] table; docs/scenarios.md)")
    g.add_argument("--min-fov-deg", dest="min_fov_h_deg", type=float, metavar="DEG",
                   help="horizontal full field of view at least DEG, 2 atan(pixels_h pitch "
                        "/ 2 focal length)")
    g.add_argument("--min-fov-v-deg", dest="min_fov_v_deg", type=float, metavar="DEG",
                   help="vertical full field of view at least DEG (pixels_v)")
    g.add_argument("--fixed-aperture-mm", dest="fixed_aperture_mm", type=float, metavar="D",
                   help="aperture diameter held at D mm: the focal length follows F# x D")
    g.add_argument("--max-aperture-mm", dest="max_aperture_mm", type=float, metavar="D",
                   help="aperture diameter (focal length / F#) at most D mm")
    g.add_argument("--max-f-number", dest="max_f_number", type=float, metavar="F",
                   help="F-number at most F")
    g.add_argument("--max-pixels", dest="max_pixels", type=int, metavar="N",
                   help="pixels_h x pixels_v at most N")


def _add_full(p):
    p.add_argument("--full", action="store_true",
                   help="write every key, defaults filled in (comments are not kept)")


def _add_common(p, scenario=True):
    if scenario:
        p.add_argument("scenario", metavar="SCENARIO",
                       help="embedded scenario name (see `ttpjax scenarios`) or a TOML file")
        p.add_argument("--set", action="append", metavar="KEY.PATH=VALUE", default=[],
                       help="override a scenario value (repeatable; VALUE read as TOML)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object on stdout (keys: docs/scenarios.md)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ttpjax",
        description="Differentiable NVESD Targeting Task Performance (TTP) model (TR-230).",
        epilog="Scenario keys, units and JSON output keys: docs/scenarios.md. Compiled "
               "programs are kept in a cache ($XDG_CACHE_HOME/ttpjax/jax, by default "
               "~/.cache/ttpjax/jax), so a command runs faster the second time; "
               f"{COMPILE_CACHE_ENV}=DIR moves it, {COMPILE_CACHE_ENV}=off turns it off.",
    )
    parser.add_argument("--version", action="version", version=f"ttpjax {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("evaluate", help="P(task) vs range and range at P = 0.5/0.8/0.9",
                       description="Evaluate a scenario: probability, N, TTP, contrast and "
                                   "SRR at each range, and the range at P = 0.5, 0.8, 0.9.")
    _add_common(p)
    p.add_argument("--dump", metavar="FILE.toml",
                   help="also write the scenario as evaluated (--set applied, every default "
                        "filled in) to FILE.toml; read back, it gives bit-identical results")
    p.add_argument("--uncertainty", type=int, metavar="N",
                   help="also the uncertainty bands of P and of the range at P = 0.5 from "
                        "the scenario's [uncertainty] section: N Monte Carlo samples and the "
                        "delta method (ttpjax.uncertainty)")
    p.add_argument("--seed", type=int, metavar="S",
                   help="the seed of the --uncertainty samples (default 0)")
    p.add_argument("--plot", metavar="FILE",
                   help="also save P vs range (.png or .pdf), with the bands under "
                        "--uncertainty")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("curves", help="CTF_sys, MTF and noise bandwidth vs frequency",
                       description="Model curves on the frequency grid at one range.")
    _add_common(p)
    p.add_argument("--range-km", type=float, default=None, metavar="R",
                   help="range for the target contrast and enhancement state (default: the "
                        "range at P = 0.5)")
    p.add_argument("--plot", metavar="FILE", help="also save the CTF figure (.png or .pdf)")
    p.set_defaults(func=cmd_curves)

    p = sub.add_parser("gradient", help="gradient and elasticity of an objective",
                       description="Gradient of probability@RANGE_KM or range@PROBABILITY "
                                   "with respect to scenario parameters (ttpjax.design).")
    _add_common(p)
    _add_objective(p)
    p.set_defaults(func=cmd_gradient)

    p = sub.add_parser("optimize", help="optimise parameters for an objective",
                       description="Maximise an objective over scenario parameters with "
                                   "ttpjax.optimize: print the before/after table and save "
                                   "the convergence and P-vs-range plots and a JSON of the "
                                   "result to --out.")
    _add_common(p)
    _add_objective(p)
    p.add_argument("--solver", default="lbfgsb", metavar="NAME",
                   help="lbfgsb (default), projected-gradient, bfgs or lbfgs")
    p.add_argument("--bound", action="append", default=[], metavar="KEY.PATH=LOW:HIGH",
                   help="bounds of a parameter (repeatable; default start/10 .. 10 start "
                        "inside the key's allowed range)")
    p.add_argument("--multistart", type=int, default=0, metavar="N",
                   help="N extra random starts (vmapped); the best is kept")
    p.add_argument("--max-steps", type=int, default=100, metavar="N",
                   help="solver iterations at most (default 100)")
    p.add_argument("--out", default="ttpjax-optimize", metavar="DIR",
                   help="folder for SCENARIO-convergence.png, SCENARIO-p-vs-range.png and "
                        "SCENARIO-result.json (default ./ttpjax-optimize/)")
    p.add_argument("--no-save", action="store_true", help="write no files to --out")
    p.add_argument("--plot", metavar="FILE",
                   help="also save the convergence history to FILE (.png/.pdf)")
    _add_constraints(p, "search")
    p.set_defaults(func=cmd_optimize)

    p = sub.add_parser("pareto", help="optimum of an objective against a constraint's limit",
                       description="The Pareto front of an objective against the limit of "
                                   "one constraint (ttpjax.pareto): one constrained search "
                                   "per limit, all run as one batch, then warm-started "
                                   "from the neighbours' optima; prints the front and "
                                   "writes its CSV, figure and JSON to --out.")
    _add_common(p)
    _add_objective(p)
    p.add_argument("--versus", required=True, metavar="NAME:START:STOP:NUM",
                   help="the swept limit and NUM (>= 2) values from START to STOP; NAME: "
                        "min_fov_deg, min_fov_v_deg (deg), fixed_aperture_mm, "
                        "max_aperture_mm (mm), max_f_number, max_pixels (the constraint "
                        "options' names)")
    p.add_argument("--solver", default="lbfgsb", metavar="NAME",
                   help="lbfgsb (default), projected-gradient, bfgs or lbfgs")
    p.add_argument("--bound", action="append", default=[], metavar="KEY.PATH=LOW:HIGH",
                   help="bounds of a parameter (repeatable)")
    p.add_argument("--multistart", type=int, default=0, metavar="N",
                   help="N extra random starts per limit (vmapped); the best is kept")
    p.add_argument("--max-steps", type=int, default=100, metavar="N",
                   help="solver iterations at most (default 100)")
    p.add_argument("--out", metavar="DIR",
                   help="folder for SCENARIO-front.csv, SCENARIO-front.png and "
                        "SCENARIO-front.json")
    p.add_argument("--csv", metavar="FILE", help="also write the front to FILE (.csv)")
    _add_constraints(p, "search (at every limit)")
    p.set_defaults(func=cmd_pareto)

    p = sub.add_parser("sweep", help="full-factorial parameter sweep (vmap)",
                       description="Evaluate every combination of the --grid values in "
                                   "batches of one compiled, vmapped function.")
    _add_common(p)
    p.add_argument("--grid", action="append", required=True, metavar="KEY=START:STOP:NUM",
                   help="a swept key and its linspace (repeatable: full factorial)")
    p.add_argument("--out", metavar="FILE",
                   help="results: .csv, .npz (or .nc with xarray installed), written whole "
                        "once the sweep is complete; meanwhile each finished chunk of "
                        "designs is kept in FILE.partial/ (removed at the end), so an "
                        "interrupted sweep loses at most the chunks in flight")
    p.add_argument("--resume", action="store_true",
                   help="finish an interrupted sweep into --out FILE: the chunks kept in "
                        "FILE.partial/ are not computed again (the same scenario, --set, "
                        "--grid and --chunk-size are required); with no such folder the "
                        "sweep starts afresh")
    p.add_argument("--chunk-size", type=int, metavar="N",
                   help="designs per compiled call and per kept chunk (default 128)")
    p.add_argument("--plot", metavar="FILE",
                   help="range at P = 0.5 over the grid, optimum marked (.png/.pdf; 1-2 keys)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--cpu-devices", type=int, metavar="N",
                   help="JAX CPU devices to shard the sweep over (default: one per core)")
    _add_constraints(p, "sweep (infeasible designs marked, the best feasible one starred)")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("demo", help="optimise an MWIR design under binding limits and save "
                       "figures", description="Maximise R50 of the Exp 25 MWIR imager over "
                       "F#, pitch, fill factor and boost at a fixed aperture, a required "
                       "field and an array limit (ttpjax.design.demo); print the before/after "
                       "table, the shadow prices of the limits, F lambda/d against Holst's "
                       "band, the elasticities and a brute-force check; save the figures.")
    _add_common(p, scenario=False)
    p.add_argument("--out", default="ttpjax-demo", metavar="DIR",
                   help="folder for the figures (default ./ttpjax-demo/)")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("scenarios", help="list the embedded scenarios, or print one",
                       description="The embedded scenario names and descriptions; `show "
                                   "NAME` prints one as TOML.")
    _add_common(p, scenario=False)
    p.set_defaults(func=cmd_scenarios, action="list")
    actions = p.add_subparsers(dest="action", metavar="ACTION")
    q = actions.add_parser("list", help="the embedded scenarios (the default)")
    _add_common(q, scenario=False)
    q = actions.add_parser("show", help="print a scenario as TOML",
                           description="Print SCENARIO as TOML: the file as written, "
                                       "comments included, or with --set / --full the "
                                       "validated config with every default filled in.")
    _add_common(q)
    _add_full(q)

    p = sub.add_parser("init", help="write an editable copy of a scenario",
                       description="Write FILE.toml, a copy of SCENARIO (comments kept) "
                                   "named after FILE, to edit and run with `ttpjax "
                                   "evaluate FILE.toml`.")
    p.add_argument("file", metavar="FILE", help="the new scenario file (.toml added when it "
                                                "has no suffix)")
    p.add_argument("--from", dest="scenario", required=True, metavar="SCENARIO",
                   help="embedded scenario name (see `ttpjax scenarios`) or a TOML file")
    p.add_argument("--set", action="append", metavar="KEY.PATH=VALUE", default=[],
                   help="override a value in the copy (repeatable; VALUE read as TOML)")
    _add_full(p)
    p.add_argument("--force", action="store_true", help="replace FILE if it exists")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_init)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.program = argv is None  # run as the program (sys.argv), not called from Python
    if getattr(args, "func", None) is None:
        parser.print_help(sys.stderr)
        return 2
    cache = compile_cache_dir() if args.program else None
    if cache is not None:  # before any JAX work; only the program, not a call from Python
        import jax

        from . import _program_store

        for key, value in compile_cache_settings(cache).items():
            jax.config.update(key, value)
        _program_store.enable(program_store_dir(cache), FAST_COMPILE_OPTIONS,
                              SWEEP_COMPILE_OPTIONS)
    try:
        return int(args.func(args) or 0)
    except (ParameterError, ValueError) as err:
        _err(f"error: {err}")
        return 2
    except KeyboardInterrupt:
        _err("interrupted")
        return 130
    except BrokenPipeError:
        return 0
    except OSError as err:  # a write that failed after the checks (disk full, ...)
        _err(f"error: {_os_error_text(err)}")
        return 2


def _os_error_text(err: OSError) -> str:
    """One line for an OSError: ttpjax._files.WriteError says it already; others name the
    file and the reason."""
    if isinstance(err, WriteError) or err.filename is None:
        return str(err)
    return f"{str(err.filename)!r}: {err.strerror}"


if __name__ == "__main__":
    sys.exit(main())
