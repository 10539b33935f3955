"""Brute force vs gradient search: on a 2-parameter problem, LBFGSB must find the
optimum of a dense vmap grid search (to grid resolution) with >= 100x fewer evaluations.

Problem: report-4.5 with a boost filter in both post-noise chains (gain shared, a
coupling) and a free system magnification
objective R50 (range at P = 0.5, km).
Writes studies/results/brute_force.{json,png}.
"""

import json
import time
from pathlib import Path

import numpy as np

import ttpjax  # noqa: F401
from ttpjax import design
from ttpjax.scenarios import load_config

OUT = Path(__file__).parent / "results"
POINTS = 81  # per axis: 6561 designs


def problem():
    cfg = load_config("report-4.5")
    boost = {"kind": "boost", "gain": 1.0, "pitch_mrad": 1.0 / 15.0}
    cfg = design.set_value(cfg, "imager.h_post", cfg["imager"]["h_post"] + [dict(boost)])
    cfg = design.set_value(cfg, "imager.v_post", cfg["imager"]["v_post"] + [dict(boost)])
    same = design.Coupling("same boost V", "imager.v_post[1].gain",
                           lambda get: get("imager.h_post[1].gain"))
    params = ["imager.h_post[1].gain", "imager.display.magnification"]
    bounds = {params[0]: (1.0, 6.0), params[1]: (4.0, 30.0)}
    return cfg, params, bounds, [same]


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    cfg, params, bounds, cons = problem()
    t = time.time()
    r = design.optimize(cfg, "range@0.5", params, solver="lbfgsb", bounds=bounds,
                     constraints=cons)
    t_opt = time.time() - t
    print(r.table())
    t = time.time()
    gs = design.grid_search(cfg, "range@0.5", params, points=POINTS, bounds=bounds,
                         constraints=cons, batch=POINTS)
    t_grid = time.time() - t
    vals = gs["values"].ravel()
    k = int(np.argmax(vals))
    best = np.asarray([gs["best"][p] for p in params])
    axes = [gs["axes"][p] for p in params]
    cell = {p: float(a[1]) / float(a[0]) for p, a in zip(params, axes)}
    mesh_size = vals.size
    res = {
        "grid_points": int(mesh_size), "grid_best": dict(zip(params, best.tolist())),
        "grid_value_km": float(vals[k]), "grid_seconds": t_grid,
        "gradient_optimum": r.optimal, "gradient_value_km": r.value_optimal,
        "gradient_evaluations": r.evaluations, "gradient_iterations": r.iterations,
        "gradient_seconds_incl_compile": t_opt,
        "evaluation_ratio": mesh_size / r.evaluations,
        "grid_cell_ratio_per_axis": cell,
        "gradient_minus_grid_km": r.value_optimal - float(vals[k]),
    }
    print(json.dumps(res, indent=1))
    (OUT / "brute_force.json").write_text(json.dumps(res, indent=1))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g, m = axes
    fig, axp = plt.subplots(figsize=(6, 4.5))
    cs = axp.contourf(m, g, vals.reshape(POINTS, POINTS), 30)
    fig.colorbar(cs, label="R50 (km)")
    axp.plot(best[1], best[0], "w+", ms=12, label="grid best")
    axp.plot(r.optimal[params[1]], r.optimal[params[0]], "rx", ms=10, label="LBFGSB")
    axp.set_xscale("log")
    axp.set_yscale("log")
    axp.set_xlabel("magnification")
    axp.set_ylabel("boost gain")
    axp.legend()
    fig.tight_layout()
    fig.savefig(OUT / "brute_force.png", dpi=120)
    r.plot_convergence(OUT / "brute_force-convergence.png", "R50, LBFGSB")


if __name__ == "__main__":
    main()
