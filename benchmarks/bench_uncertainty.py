"""Uncertainty bands: seconds for 10 000 Monte Carlo samples of one design after compile.

``ttpjax.uncertainty`` on a scenario with four uncertain inputs (V50 lognormal, target size
normal, contrast or Delta T uniform, extinction normal): its first call (compile of the
vmapped model and of the delta method's Jacobian, then the run) is timed separately; then
``repeats`` calls with the same structure (the compiled model is reused) give the minimum
and median of the whole call: drawing the samples, the chunked vmapped model (P at the
scenario's ranges and R at P = 0.5 per sample), the delta method and the percentiles.
Reported with and without the delta method; ``first_call_cpu_s`` and ``min_cpu_s`` are the
process CPU times of the first and of the fastest call (on a shared machine less inflated
by other jobs than the wall time).
"""

from __future__ import annotations

import time

import _common as C

INPUTS = {
    "report-4.5": {"v50": {"dist": "lognormal", "sigma": 0.1},
                   "size_m": {"dist": "normal", "rel_sd": 0.05},
                   "contrast": {"dist": "uniform", "rel_half_width": 0.2},
                   "extinction_per_km": {"dist": "normal", "rel_sd": 0.2}},
    "exp25-mwir": {"v50": {"dist": "lognormal", "sigma": 0.1},
                   "size_m": {"dist": "normal", "rel_sd": 0.05},
                   "delta_t_K": {"dist": "uniform", "rel_half_width": 0.2},
                   "extinction_per_km": {"dist": "uniform", "low": 0.0, "high": 0.2}},
}


def main():
    p = C.parser(__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=10_000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--scenarios", default="report-4.5,exp25-mwir")
    args = p.parse_args()

    import ttpjax

    if args.quick:
        args.repeats = 1
    rows = []
    for name in args.scenarios.split(","):
        for delta in (True, False):
            def call(seed, name=name, delta=delta):
                return ttpjax.uncertainty(name, args.samples, seed=seed, inputs=INPUTS[name],
                                          delta_method=delta)

            t0, c0 = time.perf_counter(), time.process_time()
            call(0)
            first, first_cpu = time.perf_counter() - t0, time.process_time() - c0
            runs, cpu = [], []
            for seed in range(1, args.repeats + 1):
                t0, c0 = time.perf_counter(), time.process_time()
                call(seed)
                runs.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
            rows.append({"scenario": name, "samples": args.samples, "delta_method": delta,
                         "first_call_s": first, "first_call_cpu_s": first_cpu, "min_s": min(runs),
                         "median_s": sorted(runs)[len(runs) // 2], "min_cpu_s": min(cpu)})
    C.table(rows, ["scenario", "samples", "delta_method", "first_call_s", "first_call_cpu_s",
                   "min_s", "median_s", "min_cpu_s"])
    C.finish("uncertainty", args, rows)


if __name__ == "__main__":
    main()
