"""Throughput: designs per second for P(task) at 32 ranges (H and V), default grid.

For each scenario (MWIR staring ``exp25-mwir`` and the generic ``report-4.5``) and batch
size (1, 100, 10 000, 100 000): one compiled, vmapped call over ``min(batch, chunk)``
designs (``ttpjax.sweep.compile_sweep``), chunked for the larger batches exactly as
``ttpjax.sweep`` runs them (last chunk padded, one chunk in flight ahead). Five design
parameters vary per design. Reported: compile time, min and median seconds per batch,
designs/s from the minimum.

``--turbulence both`` times each case without turbulence and with a short-exposure
turbulence MTF (``[atmosphere] turbulence = "short"``, ``cn2_m23`` from ``--cn2``), which
makes the chain range dependent: CTF_sys, the peak normalisation and the SRR are evaluated
at each of the 32 ranges (``none``, ``long`` or ``short`` time one of them).
"""

from __future__ import annotations

import time

import _common as C


def main():
    p = C.parser(__doc__.splitlines()[0])
    p.add_argument("--sizes", default="1,100,10000,100000")
    p.add_argument("--chunk", type=int, default=128, help="chunk size for large batches")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--scenarios", default="")
    p.add_argument("--cpu-devices", type=int, default=None,
                   help="JAX CPU devices (default: one per core)")
    p.add_argument("--turbulence", default="none", choices=("none", "long", "short", "both"),
                   help="atmospheric turbulence of the scenarios (both: none and short)")
    p.add_argument("--cn2", type=float, default=1e-14, help="Cn^2 (m^-2/3) with turbulence")
    args = p.parse_args()

    from ttpjax.sweep import use_cpu_devices

    use_cpu_devices(args.cpu_devices)  # before anything starts JAX

    import jax

    from ttpjax.scenarios import load_config
    from ttpjax.sweep import compile_sweep

    sizes = [int(s) for s in args.sizes.split(",")]
    if args.quick:
        sizes, args.repeats = [s for s in sizes if s <= 10000], 2
    notes = {}
    names = args.scenarios.split(",") if args.scenarios else C.available_scenarios(notes)
    rows = []
    modes = ("none", "short") if args.turbulence == "both" else (args.turbulence,)
    cases = [(name, mode) for name in names for mode in modes]
    for name, mode in cases:
        extra = [] if mode == "none" else [f"atmosphere.turbulence={mode}",
                                           f"atmosphere.cn2_m23={args.cn2!r}"]
        cfg = load_config(name, extra)
        paths, nominal = C.design_params(name, cfg)
        device_sets = [jax.devices()[:1]] + ([jax.devices()] if len(jax.devices()) > 1 else [])
        for n, devices in ((n, d) for n in sizes for d in device_sets):
            chunk = min(n, args.chunk)
            t0 = time.perf_counter()
            fn = compile_sweep(cfg, paths, ranges_km=C.ranges_32(name), chunk_size=chunk,
                               outputs=("probability",), devices=devices)
            t_compile = time.perf_counter() - t0
            theta = C.design_batch(nominal, n)
            if n <= chunk:
                # the chunk is rounded up to a multiple of the device count: pad like run()
                pad = fn.chunk_size - n
                x = fn.put(theta if not pad else C.np_pad_rows(theta, pad))
                _, t_min, t_med, runs = C.timeit(lambda: fn(x)["probability"],
                                                 repeats=args.repeats)
            else:
                reps = 1 if n >= 100_000 else args.repeats
                _, t_min, t_med, runs = C.timeit(lambda: fn.run(theta)["probability"],
                                                 repeats=reps, first=False)
            rows.append({"scenario": name, "turbulence": mode, "batch": n,
                         "devices": len(devices),
                         "chunk": fn.chunk_size,
                         "ranges": int(fn.range_km.size), "params": len(paths),
                         "grid": fn.grid.size, "compile_s": t_compile, "min_s": t_min,
                         "median_s": t_med, "repeats": len(runs),
                         "designs_per_s": n / t_min})
            print(f"{name} (turbulence {mode}) batch {n}, {len(devices)} device(s): "
                  f"{n / t_min:,.0f} designs/s "
                  f"(min {t_min:.4g} s, median {t_med:.4g} s, compile {t_compile:.2f} s)",
                  flush=True)
    C.table(rows, ["scenario", "turbulence", "batch", "devices", "chunk", "ranges", "grid",
                   "compile_s", "min_s", "median_s", "designs_per_s"])
    C.finish("throughput", args, {"rows": rows, "notes": notes})


if __name__ == "__main__":
    main()
