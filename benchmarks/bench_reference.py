"""JAX path vs the numpy reference path on the same designs; and pyBSM as a user's baseline.

1. The same designs (nominal +- 20 % in 5 parameters) through ``ttpjax.reference``
   (adaptive quadrature, one design at a time, 32 ranges) and through the compiled,
   vmapped JAX model (batch of 1024): seconds per design each, and the ratio. The
   max |P_jax - P_ref| over the designs is printed as a sanity check.
2. pyBSM (optional, ``pip install pybsm``): designs/s of ``pybsm.metrics.niirs`` on a
   comparable MWIR staring sensor (3-5 um, F/2-ish 10 cm aperture, 30 cm focal length,
   20 um pitch), one design per call. THE MODELS DIFFER: pyBSM predicts a NIIRS (GIQE)
   image-quality rating at one slant range with its own radiometry and atmosphere
   database; ttpjax predicts P(ID) over 32 ranges with the TTP metric. What is compared is
   the cost of one design evaluation in the Python tool a user would otherwise sweep with.
"""

from __future__ import annotations

import time

import _common as C


def pybsm_rate(n_designs=3):
    try:
        import numpy as np
        import pybsm
        from pybsm.metrics import niirs
        from pybsm.simulation import Scenario, Sensor
    except Exception as err:
        return {"available": False, "why": f"{type(err).__name__}: {err}"}
    wl = np.linspace(3.0e-6, 5.0e-6, 21)
    times, values = [], []
    for i in range(n_designs):
        f = 0.3 * (1.0 + 0.1 * i)
        sensor = Sensor(name="mwir", D=0.1, f=f, p_x=20e-6, opt_trans_wavelengths=wl,
                        w_x=20e-6, w_y=20e-6, int_time=5e-3, qe=0.7 * np.ones(21),
                        qe_wavelengths=wl, read_noise=100, max_n=int(5e6), bit_depth=14)
        scen = Scenario(name="s", ihaze=1, altitude=1000.0, ground_range=2000.0)
        t0 = time.perf_counter()
        m = niirs(sensor=sensor, scenario=scen)
        times.append(time.perf_counter() - t0)
        values.append(float(m.niirs))
    return {"available": True, "version": getattr(pybsm, "__version__", "?"),
            "seconds_per_design_min": min(times), "seconds_per_design_median":
            float(np.median(times)), "designs_per_s": 1.0 / min(times), "niirs": values,
            "what": "pybsm.metrics.niirs, one slant range (1 km altitude, 2 km ground range)"}


def main():
    p = C.parser(__doc__.splitlines()[0])
    p.add_argument("--designs", type=int, default=4, help="designs through the reference")
    p.add_argument("--batch", type=int, default=1024)
    args = p.parse_args()
    import numpy as np
    from bench_grid import reference_inputs

    from ttpjax.reference import model as ref
    from ttpjax.scenarios import build, load_config
    from ttpjax.sweep import _set, compile_sweep

    notes = {}
    rows = []
    for name in C.available_scenarios(notes):
        cfg = load_config(name)
        paths, nominal = C.design_params(name, cfg)
        ranges = C.ranges_32(name)
        ranges = np.asarray(build(cfg).range_km) if ranges is None else ranges
        theta = C.design_batch(nominal, args.batch)
        fn = compile_sweep(cfg, paths, ranges_km=ranges, chunk_size=args.batch,
                           outputs=("probability_measured",))
        x = fn.put(theta)
        _, t_min, t_med, _ = C.timeit(lambda: fn(x)["probability_measured"], repeats=3)
        p_jax = np.asarray(fn(x)["probability_measured"])
        t_ref, diffs = [], []
        for i in range(args.designs):
            c = cfg
            for j, path in enumerate(paths):
                c = _set(c, path, float(theta[i, j]))
            spec, target, atm, enh, task = reference_inputs(build(c))
            t0 = time.perf_counter()
            out = ref.performance(spec, target, atm, enh, task, ranges)
            t_ref.append(time.perf_counter() - t0)
            diffs.append(float(np.max(np.abs(out["probability"] - p_jax[i]))))
        row = {"scenario": name, "ranges": len(ranges), "jax_batch": args.batch,
               "jax_s_per_design": t_min / args.batch,
               "jax_designs_per_s": args.batch / t_min,
               "ref_designs": args.designs, "ref_s_per_design_min": min(t_ref),
               "ref_s_per_design_median": float(np.median(t_ref)),
               "speedup_jax_over_ref": min(t_ref) / (t_min / args.batch),
               "max_abs_p_diff": max(diffs)}
        rows.append(row)
        print(row, flush=True)
    pyb = pybsm_rate()
    print("pybsm:", pyb)
    if pyb.get("available") and rows:
        for row in rows:
            row["speedup_jax_over_pybsm"] = row["jax_designs_per_s"] / pyb["designs_per_s"]
    C.table(rows, ["scenario", "jax_designs_per_s", "ref_s_per_design_min",
                   "speedup_jax_over_ref", "max_abs_p_diff"])
    C.finish("reference", args, {"rows": rows, "pybsm": pyb, "notes": notes})


if __name__ == "__main__":
    main()
