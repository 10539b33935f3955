"""Sweep with the range at P against the P-only sweep: designs per second on the same designs.

For each scenario: the P-only library sweep (``ttpjax.sweep.compile_sweep``, P at 32
ranges) and what ``ttpjax sweep`` computes (P at the scenario's ranges and the range at
P = 0.5, 0.8, 0.9 from ``ttpjax.range_at_probability``, in the same compiled call), on the
same designs, in two sets:

- "near nominal": five of the scenario's parameters, each uniform in 0.8-1 times its
  value (one chunk);
- "sweep grid" (exp25-mwir): the grid of the README's ``ttpjax sweep`` example, F#
  1.4-3 x pitch 28.5-45 um (100 x 100), in the chunks that command computes (four of its
  79 chunks, spread over the grid, timed one after the other). Its pitches above about
  41 um give CTF_sys curves of two valleys near the task's contrasts (the detector MTF's
  zero inside the band), which every chunk of this grid holds, so its band rule runs two
  valleys per curve (``ttpjax.metric._band_batch``) where near-nominal designs have one.

Chunks of 128 designs, the calls of the two sweeps taken in turn (so a drift in the
machine's speed moves both alike), the minimum of the repeats. The ratio (with R / P-only)
is what is read.
"""

from __future__ import annotations

import _common as C
import numpy as np

#: The README's ``ttpjax sweep`` example: --grid imager.f_number=1.4:3:100
#: --grid imager.pitch_um=28.5:45:100.
SWEEP_GRID = {"imager.f_number": (1.4, 3.0, 100), "imager.pitch_um": (28.5, 45.0, 100)}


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
    sets = [(name, "near nominal") for name in names]
    if C.MWIR in names:
        sets.append((C.MWIR, "sweep grid"))
    rows = []
    for name, designs in sets:
        cfg = load_config(name)
        if designs == "sweep grid":
            paths = list(SWEEP_GRID)
            grid = np.stack(np.meshgrid(*(np.linspace(*v) for v in SWEEP_GRID.values()),
                                        indexing="ij"), -1).reshape(-1, len(paths))
            n_chunks = -(-len(grid) // args.chunk)
            picked = np.linspace(0, n_chunks - 2, 4).round().astype(int)
            chunks = [grid[i * args.chunk:(i + 1) * args.chunk] for i in picked]
        else:
            paths, nominal = C.design_params(name, cfg)
            chunks = [C.design_batch(nominal, args.chunk)]
        p_only = compile_sweep(cfg, paths, ranges_km=C.ranges_32(name), chunk_size=args.chunk,
                               outputs=("probability",))
        with_r = compile_sweep(cfg, paths, chunk_size=args.chunk, outputs=("probability",),
                               probabilities=(0.5, 0.8, 0.9))
        xs = [p_only.put(theta) for theta in chunks]

        def run(sweep, key):
            return lambda _: [sweep(x)[key] for x in xs]

        (_, t_p, med_p, _), (_, t_r, med_r, _) = C.timeit_interleaved(
            [run(p_only, "probability"), run(with_r, "range_at_probability")], None,
            repeats=args.repeats)
        n = args.chunk * len(xs)
        row = {"scenario": name, "designs": designs, "chunk": args.chunk, "params": len(paths),
               "p_only_per_s": n / t_p, "with_r_per_s": n / t_r,
               "ratio": t_p / t_r, "p_only_median_s": med_p, "with_r_median_s": med_r,
               "compile_p_only_s": p_only.compile_seconds,
               "compile_with_r_s": with_r.compile_seconds}
        rows.append(row)
        print(f"{name} ({designs}): P-only {row['p_only_per_s']:,.0f} designs/s, with R at "
              f"3 p {row['with_r_per_s']:,.0f} designs/s (ratio {row['ratio']:.2f})",
              flush=True)
    C.table(rows, ["scenario", "designs", "chunk", "params", "p_only_per_s", "with_r_per_s",
                   "ratio", "compile_p_only_s", "compile_with_r_s"])
    C.finish("sweep_ranges", args, {"rows": rows})


if __name__ == "__main__":
    main()
