"""In-line trace against a nested jit: why evaluate is traced in line inside a transformation.

``ttpjax.evaluate`` called inside another transformation (a sweep's vmap, a gradient, a
design search) traces its model in line: the numbers that are not traced stay concrete,
so the components they make identically 1 (a boost of gain 1, a Gaussian of zero width)
are left out and XLA folds everything that depends on them alone. Behind a jit boundary of
its own, as ``optimistix.minimise`` has, every array leaf would become an argument of the
inner function, traced or not. This times the same vmapped model both ways: P for a chunk
of designs at the ranges the P-only sweep benchmarks use, five parameters varying per
design, the inner jit being ``equinox.filter_jit(ttpjax.evaluate)``. Reported: compile
seconds, min ms per chunk, designs/s, and the largest difference in P between the two (the
same arithmetic, so rounding only).
"""

from __future__ import annotations

import time

import _common as C


def main():
    p = C.parser(__doc__.splitlines()[0])
    p.add_argument("--chunk", type=int, default=128)
    p.add_argument("--repeats", type=int, default=10)
    p.add_argument("--scenarios", default="")
    args = p.parse_args()

    from ttpjax.sweep import use_cpu_devices

    use_cpu_devices(1)

    import equinox as eqx
    import jax
    import jax.numpy as jnp
    import numpy as np

    from ttpjax import evaluate
    from ttpjax.config_paths import set_value
    from ttpjax.scenarios import build, load_config

    if args.quick:
        args.repeats = 3
    names = args.scenarios.split(",") if args.scenarios else C.available_scenarios()
    rows = []
    for name in names:
        cfg = load_config(name)
        paths, nominal = C.design_params(name, cfg)
        theta = jnp.asarray(C.design_batch(nominal, args.chunk))
        r32 = C.ranges_32(name)
        ranges = jnp.asarray(build(cfg).range_km if r32 is None else r32)
        out = {}
        for how, fn in (("in line", evaluate), ("nested jit", eqx.filter_jit(evaluate))):
            def one(t, fn=fn):
                c = cfg
                for i, path in enumerate(paths):
                    c = set_value(c, path, t[i])
                sc = build(c)
                return fn(sc.imager, sc.target, sc.task, ranges, atmosphere=sc.atmosphere,
                          enhancement=sc.enhancement).probability

            chunk = jax.jit(jax.vmap(one))
            t0 = time.perf_counter()
            compiled = chunk.lower(theta).compile()
            t_compile = time.perf_counter() - t0
            out[how] = C.block(compiled(theta))
            _, t_min, _, _ = C.timeit(compiled, theta, repeats=args.repeats, first=False)
            rows.append({"scenario": name, "trace": how, "chunk": args.chunk,
                         "compile_s": t_compile, "min_ms": 1e3 * t_min,
                         "designs_per_s": args.chunk / t_min})
            print(f"{name} {how}: {args.chunk / t_min:,.0f} designs/s (min {1e3 * t_min:.2f} ms "
                  f"per chunk, compile {t_compile:.1f} s)", flush=True)
        diff = float(np.max(np.abs(np.asarray(out["in line"]) - np.asarray(out["nested jit"]))))
        for row in rows[-2:]:
            row["max_abs_dP"] = diff
    C.table(rows, ["scenario", "trace", "chunk", "compile_s", "min_ms", "designs_per_s",
                   "max_abs_dP"])
    C.finish("inline", args, {"rows": rows})


if __name__ == "__main__":
    main()
