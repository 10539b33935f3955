"""Gradient cost: value_and_grad of P(ID at R) w.r.t. 5 design parameters vs the forward call.

Per design, P at one range R (the scenario's middle range) as a function of 5 swept keys
(built inside the traced function with config_paths.set_value + build, as ttpjax.sweep does), over a
batch. Ratio = min time of value_and_grad / min time of vmap(forward), same batch size,
both compiled first, their repeats taken in turn. The gradient is timed two ways: vmapped
over the whole batch ("vmap"), and as ttpjax.design.Problem.value_and_grad_batch runs it,
jax.lax.map over equal passes of at most design.GRADIENT_VMAP_WIDTH designs ("passes";
reverse mode's residuals then stay in cache). The forward pass is vmapped over the whole batch (its
fastest form).
"""

from __future__ import annotations

import _common as C


def main():
    p = C.parser(__doc__.splitlines()[0])
    p.add_argument("--sizes", default="1,100,1000")
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()
    import jax
    import jax.numpy as jnp
    import numpy as np

    import ttpjax
    from ttpjax.config_paths import set_value
    from ttpjax.design import gradient_pass_width, in_gradient_passes
    from ttpjax.scenarios import build, load_config

    sizes = [int(s) for s in args.sizes.split(",")]
    if args.quick:
        sizes, args.repeats = sizes[:2], 2
    notes = {}
    rows = []
    for name in C.available_scenarios(notes):
        cfg = load_config(name)
        paths, nominal = C.design_params(name, cfg)
        r = C.ranges_32(name)
        r = np.asarray(build(cfg).range_km) if r is None else r
        r_mid = float(r[len(r) // 2])

        def p_at(theta, cfg=cfg, paths=paths, r_mid=r_mid):
            c = cfg
            for i, path in enumerate(paths):
                c = set_value(c, path, theta[i])
            sc = build(c)
            perf = ttpjax.evaluate(sc.imager, sc.target, sc.task, jnp.asarray([r_mid]),
                                   atmosphere=sc.atmosphere, enhancement=sc.enhancement)
            return perf.probability[0]

        fwd = jax.jit(jax.vmap(p_at))
        one = jax.value_and_grad(p_at)
        vag = jax.jit(jax.vmap(one))
        for n in sizes:
            x = jnp.asarray(C.design_batch(nominal, n))
            passes = jax.jit(in_gradient_passes(one))
            (c_f, f_min, f_med, _), (c_g, g_min, g_med, _), (c_p, p_min, p_med, _) = (
                C.timeit_interleaved([fwd, vag, passes], x, repeats=args.repeats))
            g, gp = vag(x)[1], passes(x)[1]
            rows.append({"scenario": name, "batch": n, "params": len(paths), "range_km": r_mid,
                         "forward_min_s": f_min, "forward_median_s": f_med,
                         "grad_min_s": g_min, "grad_median_s": g_med,
                         "ratio_min": g_min / f_min, "ratio_median": g_med / f_med,
                         "grad_passes_min_s": p_min, "grad_passes_median_s": p_med,
                         "ratio_passes_min": p_min / f_min, "ratio_passes_median": p_med / f_med,
                         "pass_width": gradient_pass_width(n),
                         "first_call_forward_s": c_f, "first_call_grad_s": c_g,
                         "first_call_grad_passes_s": c_p,
                         "passes_equal_vmap": float(np.max(np.abs(np.asarray(gp) - np.asarray(g))
                                                           / (np.abs(np.asarray(g)) + 1e-300))),
                         "grad_finite": bool(np.all(np.isfinite(np.asarray(g)))
                                             and np.all(np.isfinite(np.asarray(gp))))})
            print(f"{name} batch {n}: grad/forward = {g_min / f_min:.2f} vmap, "
                  f"{p_min / f_min:.2f} in passes of {gradient_pass_width(n)} (min); "
                  f"medians {g_med / f_med:.2f}, {p_med / f_med:.2f}", flush=True)
    C.table(rows, ["scenario", "batch", "params", "forward_min_s", "grad_min_s", "ratio_min",
                   "grad_passes_min_s", "ratio_passes_min", "ratio_passes_median",
                   "grad_finite"])
    C.finish("gradient", args, {"rows": rows, "notes": notes})


if __name__ == "__main__":
    main()
