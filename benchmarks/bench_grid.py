"""Accuracy vs grid size: TTP and R50 against the numpy reference path, with time per design.

For each shipped benchmark scenario and grid size (log-frequency nodes, ttpjax.make_grid):
max relative error over the scenario's ranges of TTP_H, TTP_V and TTP, and the relative
error of R50 (range at P = 0.5, chance included on both sides), against
``ttpjax.reference`` (adaptive quadrature, brentq band edges) on the nominal design; and
the time per design of the 32-range P curve in a compiled batch of 256 designs. The
requirement: 1e-4 relative in TTP and in R50. The smallest size meeting it is reported.
"""

from __future__ import annotations

import time

import _common as C

TOL = 1e-4


def reference_inputs(sc):
    """Plain dicts of a built scenario for ttpjax.reference (system via system_spec)."""
    import numpy as np

    from ttpjax.performance import as_system
    from ttpjax.system import system_spec

    f = lambda x: float(np.asarray(x))  # noqa: E731
    spec = system_spec(as_system(sc.imager))
    target = {"size_m": f(sc.target.size_m), "contrast": f(sc.target.contrast)}
    atm = {"extinction_per_km": f(sc.atmosphere.extinction_per_km),
           "sky_to_ground": f(sc.atmosphere.sky_to_ground)}
    enh = {"mode": sc.enhancement.mode, "display_contrast": f(sc.enhancement.display_contrast)}
    task = {"v50": f(sc.task.v50), "ttpf": sc.task.ttpf, "p_chance": f(sc.task.p_chance),
            "mistakes": bool(sc.task.mistakes), "direction": sc.task.direction}
    return spec, target, atm, enh, task


def main():
    p = C.parser(__doc__.splitlines()[0])
    p.add_argument("--sizes", default="48,64,96,128,192,256,384,512,768,1024")
    p.add_argument("--batch", type=int, default=256)
    args = p.parse_args()
    import jax
    import numpy as np

    import ttpjax
    from ttpjax import reference as ref_pkg  # noqa: F401
    from ttpjax.reference import model as ref
    from ttpjax.scenarios import build, load_config
    from ttpjax.sweep import compile_sweep

    sizes = [int(s) for s in args.sizes.split(",")]
    if args.quick:
        sizes = [64, 128, 384]
    notes = {}
    rows, best = [], {}
    for name in C.available_scenarios(notes):
        cfg = load_config(name)
        sc = build(cfg)
        r = np.asarray(sc.range_km)
        spec, target, atm, enh, task = reference_inputs(sc)
        t0 = time.perf_counter()
        rsys = ref.ReferenceSystem(spec)
        want = ref.performance(rsys, target, atm, enh, task, r)
        t_ref = time.perf_counter() - t0
        t0 = time.perf_counter()
        r50_ref = ref.range_at_probability(rsys, target, atm, enh, task, 0.5)
        t_ref_r50 = time.perf_counter() - t0
        print(f"{name}: reference P curve {t_ref:.2f} s, R50 {r50_ref:.6g} km in "
              f"{t_ref_r50:.2f} s", flush=True)
        paths, nominal = C.design_params(name, cfg)
        kw = dict(atmosphere=sc.atmosphere, enhancement=sc.enhancement)
        for n in sizes:
            grid = ttpjax.make_grid(n)
            perf = ttpjax.evaluate(sc.imager, sc.target, sc.task, sc.range_km, grid=grid, **kw)
            r50, ok = ttpjax.range_at_probability(sc.imager, sc.target, sc.task, 0.5, grid=grid,
                                                  measured=True, **kw)
            err = {}
            for key in ("ttp_h", "ttp_v", "ttp"):
                got, exp = np.asarray(getattr(perf, key)), np.asarray(want[key])
                m = exp > 0
                err[key] = float(np.max(np.abs(got[m] / exp[m] - 1.0))) if m.any() else 0.0
            r50_err = abs(float(r50) / r50_ref - 1.0) if np.isfinite(r50_ref) else float("nan")
            fn = compile_sweep(cfg, paths, ranges_km=C.ranges_32(name), chunk_size=args.batch,
                               grid=grid, outputs=("probability",))
            x = fn.put(C.design_batch(nominal, fn.chunk_size))
            _, t_min, t_med, _ = C.timeit(lambda: fn(x)["probability"], repeats=3)
            row = {"scenario": name, "grid": n, "ttp_h_err": err["ttp_h"],
                   "ttp_v_err": err["ttp_v"], "ttp_err": err["ttp"], "r50_km": float(r50),
                   "r50_ref_km": r50_ref, "r50_err": r50_err, "bracketed": bool(ok),
                   "us_per_design": 1e6 * t_min / fn.chunk_size,
                   "designs_per_s": fn.chunk_size / t_min,
                   "meets_1e-4": bool(max(err.values()) <= TOL and r50_err <= TOL)}
            rows.append(row)
            print({k: row[k] for k in ("grid", "ttp_err", "r50_err", "us_per_design")},
                  flush=True)
            jax.clear_caches()
        ok_sizes = [r_["grid"] for r_ in rows if r_["scenario"] == name and r_["meets_1e-4"]]
        # smallest size from which every larger size tested also meets the tolerance
        mine = sorted(r_["grid"] for r_ in rows if r_["scenario"] == name)
        smallest = None
        for s in mine:
            if all(t in ok_sizes for t in mine if t >= s):
                smallest = s
                break
        best[name] = {"smallest_size_meeting_1e-4": smallest, "reference_curve_s": t_ref,
                      "reference_r50_s": t_ref_r50}
    C.table(rows, ["scenario", "grid", "ttp_h_err", "ttp_v_err", "ttp_err", "r50_err",
                   "us_per_design", "designs_per_s", "meets_1e-4"])
    for name, b in best.items():
        print(f"# {name}: smallest grid meeting {TOL:g} (and every larger size tested): "
              f"{b['smallest_size_meeting_1e-4']}")
    C.finish("grid", args, {"rows": rows, "summary": best, "tolerance": TOL, "notes": notes})


if __name__ == "__main__":
    main()
