"""Sweep with the range at P against the P-only sweep: designs per second on the same grid.

For each scenario: the P-only library sweep (``ttpjax.sweep.compile_sweep``, P at 32
ranges) and what ``ttpjax sweep`` computes (P at the scenario's ranges and the range at
P = 0.5, 0.8, 0.9 from ``ttpjax.range_at_probability``, in the same compiled call), on the
same designs (the ``ttpjax sweep`` grid of F# x pitch for the MWIR scenario, five
parameters for the generic one). One chunk of 128 designs, calls of the two taken in turn
(so a drift in the machine's speed moves both alike), the minimum of the repeats. The
ratio (with R / P-only) is what is read.
"""

from __future__ import annotations

import _common as C


def main():
    p = C.parser(__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=10)
    p.add_argument("--chunk", type=int, default=128)
    p.add_argument("--scenarios", default="")
    p.add_argument("--cpu-devices", type=int, default=1,
                   help="JAX CPU devices (default 1: the ratio, not the core count, is read)")
    args = p.parse_args()

    from ttpjax.sweep import use_cpu_devices

    use_cpu_devices(args.cpu_devices)

    from ttpjax.scenarios import load_config
    from ttpjax.sweep import compile_sweep

    if args.quick:
        args.repeats = 3
    names = args.scenarios.split(",") if args.scenarios else C.available_scenarios()
    rows = []
    for name in names:
        cfg = load_config(name)
        paths, nominal = C.design_params(name, cfg)
        theta = C.design_batch(nominal, args.chunk)
        p_only = compile_sweep(cfg, paths, ranges_km=C.ranges_32(name), chunk_size=args.chunk,
                               outputs=("probability",))
        with_r = compile_sweep(cfg, paths, chunk_size=args.chunk, outputs=("probability",),
                               probabilities=(0.5, 0.8, 0.9))
        x = p_only.put(theta)
        (_, t_p, med_p, _), (_, t_r, med_r, _) = C.timeit_interleaved(
            [lambda a: p_only(a)["probability"], lambda a: with_r(a)["range_at_probability"]],
            x, repeats=args.repeats)
        row = {"scenario": name, "chunk": args.chunk, "params": len(paths),
               "p_only_per_s": args.chunk / t_p, "with_r_per_s": args.chunk / t_r,
               "ratio": t_p / t_r, "p_only_median_s": med_p, "with_r_median_s": med_r,
               "compile_p_only_s": p_only.compile_seconds,
               "compile_with_r_s": with_r.compile_seconds}
        rows.append(row)
        print(f"{name}: P-only {row['p_only_per_s']:,.0f} designs/s, with R at 3 p "
              f"{row['with_r_per_s']:,.0f} designs/s (ratio {row['ratio']:.2f})", flush=True)
    C.table(rows, ["scenario", "chunk", "params", "p_only_per_s", "with_r_per_s", "ratio",
                   "compile_p_only_s", "compile_with_r_s"])
    C.finish("sweep_ranges", args, {"rows": rows})


if __name__ == "__main__":
    main()
