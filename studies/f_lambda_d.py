"""The F lambda / d trade at fixed aperture (design issue; Holst, Opt. Eng. 46, 103204, 2007).

MWIR staring imager of Experiment 25 (``exp25-mwir``: F/2, 22 cm, 30 um pitch, 3-5 um;
lambda = 4 um, the band's response-weighted mean, the diffraction wavelength of the model)
given by its field: the Exp 25 field (256 x 30 um / 22 cm = 34.91 mrad), both axes
(``imager.fov_h_deg``, ``imager.fov_v_deg``; the design of ``ttpjax.design.demo``, whose
config, constraints and F lambda / d this study uses). Held fixed: the aperture
D = 11 cm (focal length = F# x D, a coupling), the linear fill factor 28/30 (the detector
scales with the pitch), the display magnification (SMAG 9) and e-zoom chain, the frame
rate. Free: F# in [0.7, 8], pitch in [5, 60] um (5 um is the technology floor). The pixels
that cover the field, N = 2 Fo tan(FOV/2) / pitch, are limited to N <= N_MAX = 1280
(``design.max_array_for_field``). Objective: R50 (range at P = 0.5, chance removed) for
the 12-target ID task, maximised by ``ttpjax.optimize`` (L-BFGS-B on the log-scaled unit
box, augmented Lagrangian for the array limit, one extra random start). Two detector
cases:

* noise-limited: D* = 2e9 cm sqrt(Hz)/W (per-pixel datasheet NETD about 0.9 K at the start);
* blur-limited: D* = 1e12 (NETD about 2 mK): optics and detector blur set the range.

Why the pixel count matters: TR-230's detector noise is a density per mrad^2 (Eq 9.10:
SN_det ~ Fo eta D* / F#^2 = D eta D* / F#), independent of the pitch, so without a
field-of-view requirement small pixels cost nothing and the search runs to the bounds. At
fixed aperture with the field given, F lambda/d = lambda N / (2 D tan(FOV/2)): the
array-size limit is a limit on F lambda/d. Besides the two optimisations the script
evaluates R50 along the best-design path (pitch at its 5 um floor, or F# at its 0.7
floor below F lambda/d = 0.56), a 21 x 21 (F#, pitch) grid that checks that path, and
the constrained optimum for a sweep of N_MAX. Writes studies/results/f_lambda_d.{md,json}
and PNGs (f_lambda_d.png, f_lambda_d-maps.png, f_lambda_d-nmax.png, per-case convergence
and P-vs-range plots).
"""

import sys
import time
from pathlib import Path

import numpy as np

import ttpjax  # noqa: F401
from ttpjax import design
from ttpjax.design.demo import (
    CM_PER_MM,
    SCENARIO,
    demo_config,
    demo_constraints,
    f_lambda_d_of_array,
    f_lambda_over_d,
)
from ttpjax.scenarios import build, load_config

sys.path.insert(0, str(Path(__file__).parent))
from _common import (  # noqa: E402
    active_bounds,
    active_constraints,
    first_reach,
    md_table,
    peak,
    write_results,
)

OUT = Path(__file__).parent / "results"
F, PITCH = "imager.f_number", "imager.pitch_um"
BOUNDS = {F: (0.7, 8.0), PITCH: (5.0, 60.0)}
CASES = {"noise-limited": 2e9, "blur-limited": 1e12}
N_MAX = 1280
N_MAX_SWEEP = [256, 384, 512, 640, 800, 960, 1024, 1280, 1600, 2048, 3072, 4096, 6144]
FOV_DEG = float(np.degrees(2.0 * np.arctan(256 * 30e-4 / (2.0 * 22.0))))  # the Exp 25 field
FOV_MRAD = 2e3 * np.tan(np.radians(FOV_DEG) / 2.0)  # N pitch / Fo of the Exp 25 array
D_CM = 22.0 / 2.0  # aperture held fixed
#: The display magnification held (Exp 25's SMAG 9, Table A3), not derived from the field.
SMAG = float(load_config(SCENARIO)["imager"]["display"]["magnification"])

# One set of constraint objects for every search, so that both cases share one compile.
APERTURE, MAX_N = demo_constraints(D_CM / CM_PER_MM, N_MAX)
CONSTRAINTS = [APERTURE, MAX_N]


def config(dstar):
    """The demo's design (``demo_config``) at D* ``dstar`` and the Exp 25 field, SMAG held."""
    cfg = demo_config(dstar, FOV_DEG)
    imager = cfg["imager"]
    display = {**imager["display"], "magnification": SMAG}
    return {**cfg, "imager": {**imager, "display": display},
            "description": "Exp 25 MWIR at a fixed aperture and field, SMAG 9"}


#: Diffraction wavelength of the model (um): the flat 3-5 um band's centroid.
LAMBDA_UM = f_lambda_over_d(config(CASES["noise-limited"]))["wavelength_um"]


def x_max(n):
    """Largest F lambda/d an N-pixel array allows at the required FOV (fixed aperture)."""
    return f_lambda_d_of_array(n, aperture_cm=D_CM, fov_deg=FOV_DEG, wavelength_um=LAMBDA_UM)


def n_of_x(x):
    """Pixel count that covers the FOV at F lambda/d = x (fixed aperture)."""
    return x / x_max(1.0)


def path_design(x):
    """Best design at F lambda/d = x: pitch at its floor, or F# at its floor (x < 0.56)."""
    f_num = max(BOUNDS[F][0], x * BOUNDS[PITCH][0] / LAMBDA_UM)
    return f_num, f_num * LAMBDA_UM / x


def r50_at(cfg, designs, batch=64):
    """R50 (km) at (F#, pitch) designs, focal length = F# x D (vmapped, padded batches)."""
    prob = design.Problem(cfg, "range@0.5", [F, PITCH], bounds={F: BOUNDS[F],
                          PITCH: BOUNDS[PITCH]}, constraints=[APERTURE])
    return prob.value_batch(np.asarray(designs, float), chunk_size=batch)


def netd_mK(cfg):
    return 1e3 * float(build(cfg).imager.netd_K())


def run_case(name, dstar):
    cfg = config(dstar)
    t0 = time.perf_counter()
    r = design.optimize(cfg, "range@0.5", list(BOUNDS), solver="lbfgsb", bounds=BOUNDS,
                     constraints=CONSTRAINTS, multistart=1)
    t_opt = time.perf_counter() - t0
    r.report(OUT, f"f_lambda_d-{name}", ranges_km=np.linspace(0.3, 8, 40),
               start_config=cfg)
    fn, d = r.optimal[F], r.optimal[PITCH]
    fo = r.config["imager"]["focal_length_cm"]
    n = N_MAX * (1.0 - r.constraints[MAX_N.name])  # pixels covering the field at (F#, pitch)
    return cfg, r, {
        "dstar_cm_sqrtHz_per_W": dstar, "netd_start_mK": netd_mK(cfg),
        "netd_optimal_mK": netd_mK(r.config), "optimal_f_number": fn, "optimal_pitch_um": d,
        "optimal_pixels": n, "focal_length_cm": fo,
        "fov_mrad": float(build(r.config).imager.fov_h_mrad),
        "sample_pitch_mrad": 0.1 * d / fo,
        "F_lambda_over_d": f_lambda_over_d(r.config)["value"],
        "start_F_lambda_over_d": f_lambda_over_d(cfg)["value"],
        "r50_start_km": r.value_initial, "r50_optimal_km": r.value_optimal,
        "converged": r.converged, "iterations": r.iterations, "evaluations": r.evaluations,
        "grad_norm": r.grad_norm, "constraints_g": r.constraints,
        "active_constraints": active_constraints(r),
        "active_bounds": active_bounds(r, rtol=1e-3),
        "spread": r.spread, "starts": r.starts, "search_seconds": t_opt}


def main():
    t_start = time.perf_counter()
    OUT.mkdir(parents=True, exist_ok=True)
    xs = np.geomspace(0.1, 6.4, 61)
    corners = [x_max(n) for n in N_MAX_SWEEP if x_max(n) <= xs[-1]]
    grid_f = np.geomspace(*BOUNDS[F], 21)
    grid_d = np.geomspace(*BOUNDS[PITCH], 21)
    grid = [(a, b) for a in grid_f for b in grid_d]
    grid_cols = {F: np.array([a for a, _ in grid]), PITCH: np.array([b for _, b in grid])}
    res, scans = {}, {}
    for name, dstar in CASES.items():
        cfg, r, row = run_case(name, dstar)
        t0 = time.perf_counter()
        path = r50_at(cfg, [path_design(x) for x in xs] + [path_design(x) for x in corners])
        r_path, r_corner = path[:len(xs)], path[len(xs):]
        r_grid = r50_at(cfg, grid).reshape(len(grid_f), len(grid_d))
        row["scan_seconds"] = time.perf_counter() - t0
        x_pk, r_pk = peak(xs, r_path)
        interior = 0 < int(np.argmax(r_path)) < len(xs) - 1
        # constrained optimum for each array-size limit: the unconstrained path optimum if
        # the array allows it, else the corner (N = N_MAX, pitch or F# at its floor)
        sweep = []
        for n in N_MAX_SWEEP:
            xm = x_max(n)
            if xm > xs[-1] or (interior and x_pk <= xm):
                x_opt, r_opt, active = x_pk, r_pk, "none (interior)" if interior else "F# = 8"
            else:
                x_opt, r_opt = xm, float(r_corner[corners.index(xm)])
                active = "N = N_max"
            f_num, d = path_design(x_opt)
            # check: the best 21 x 21 grid design meeting the same constraints
            ok = design.feasibility(cfg, grid_cols, [APERTURE, design.max_array_for_field(
                n * (1 + 1e-9))])["feasible"].reshape(r_grid.shape)
            g_best = float(np.max(np.where(ok, r_grid, -np.inf))) if ok.any() else np.nan
            sweep.append({"n_max": n, "x_max": xm, "optimal_F_lambda_over_d": x_opt,
                          "f_number": f_num, "pitch_um": d, "pixels": n_of_x(x_opt),
                          "r50_km": r_opt, "active": active, "grid_best_r50_km": g_best})
        rmax = float(np.max(r_path))
        reach = {f"{int(100 * q)}%": first_reach(xs, r_path, q * rmax) for q in (0.9, 0.95, 0.99)}
        el = np.gradient(np.log(r_path), np.log(xs))
        row.update({"path_peak_F_lambda_over_d": x_pk, "path_peak_r50_km": r_pk,
                    "path_monotone": bool(np.all(np.diff(r_path) > 0)),
                    "path_peak_interior": interior, "path_max_r50_km": rmax,
                    "F_lambda_over_d_reaching_fraction_of_max": reach,
                    "elasticity_at": {f"{v:g}": float(np.interp(np.log(v), np.log(xs), el))
                                      for v in (0.41, 1.0, 2.0)},
                    "n_max_sweep": sweep,
                    "grid_check_max_excess": float(max(
                        (s["grid_best_r50_km"] - s["r50_km"]) / s["r50_km"] for s in sweep))})
        res[name] = row
        scans[name] = {"F_lambda_over_d": xs, "r50_km": r_path, "elasticity": el,
                       "grid_f_number": grid_f, "grid_pitch_um": grid_d, "grid_r50_km": r_grid}
        print(name, {k: v for k, v in row.items() if k not in ("starts", "n_max_sweep")},
              flush=True)
    total = time.perf_counter() - t_start
    plots(res, scans)
    write_results(OUT, "f_lambda_d", markdown(res, total),
                  {"n_max": N_MAX, "fov_mrad": FOV_MRAD, "aperture_cm": D_CM,
                   "lambda_um": LAMBDA_UM, "bounds": BOUNDS, "cases": res, "scans": scans,
                   "runtime_s": total})


def _where(x, lo=0.41, hi=1.0):
    if x is None:
        return "not reached on the scan"
    return f"{x:.2f} ({'inside' if lo <= x <= hi else 'below' if x < lo else 'above'} 0.41-1.0)"


def markdown(res, total):
    nl, bl = res["noise-limited"], res["blur-limited"]
    rows = []
    for name, r in res.items():
        act = r["active_constraints"] + r["active_bounds"]
        rows.append([name, f"{r['dstar_cm_sqrtHz_per_W']:.0e}",
                     f"{r['netd_start_mK']:.0f} / {r['netd_optimal_mK']:.0f}",
                     r["optimal_f_number"], r["optimal_pitch_um"], r["optimal_pixels"],
                     r["focal_length_cm"], r["F_lambda_over_d"],
                     r["r50_start_km"], r["r50_optimal_km"], "; ".join(act) or "none",
                     f"{r['iterations']} / {r['evaluations']}",
                     "yes" if r["converged"] else "NO"])
    tab = md_table(["case", "D*", "NETD start / opt (mK)", "F#", "pitch (um)",
                    "N across the field", "focal length (cm)", "F lambda/d", "R50 start (km)",
                    "R50 opt (km)", "active constraints / bounds", "iterations / evaluations",
                    "converged"], rows)
    gtab = md_table(["case", "constraint", "g at optimum (>= 0 feasible)"],
                    [[n, c, g] for n, r in res.items() for c, g in r["constraints_g"].items()],
                    fmt="{:.2e}")
    srows = []
    for i, n in enumerate(N_MAX_SWEEP):
        a, b = nl["n_max_sweep"][i], bl["n_max_sweep"][i]
        srows.append([n, a["x_max"], a["optimal_F_lambda_over_d"], a["r50_km"], a["active"],
                      b["optimal_F_lambda_over_d"], b["r50_km"], b["active"]])
    stab = md_table(["N_max", "F lambda/d allowed", "noise-limited: optimum F lambda/d",
                     "R50 (km)", "binding", "blur-limited: optimum F lambda/d", "R50 (km)",
                     "binding"], srows, fmt="{:.3g}")
    spread = "; ".join(f"{n}: {r['spread']['n']} starts, best {r['spread']['max']:.5g} km, "
                       f"worst {r['spread']['min']:.5g} km, {r['spread']['converged']} "
                       "converged" for n, r in res.items() if r["spread"])
    formulation = (f"Free: F# in {list(BOUNDS[F])} and pitch in {list(BOUNDS[PITCH])} um. "
                   f"The imager is given by its field, the Exp 25 field of {FOV_MRAD:.2f} mrad "
                   "(256 x 30 um / 22 cm) on both axes (`imager.fov_h_deg`, "
                   "`imager.fov_v_deg`), so the field requirement holds by construction; "
                   "the pixels that cover it, N = 2 Fo tan(FOV/2) / pitch, are limited to "
                   "N <= N_max (`design.max_array_for_field`). The config, the aperture "
                   "coupling, the array limit and F lambda/d are those of "
                   "`ttpjax.design.demo`, with SMAG held at 9.")
    starts = "; ".join(f"{n}: " + ", ".join(
        f"({s['design'][F]:.3f}, {s['design'][PITCH]:.3f}, {s['value']:.6f})"
        for s in r["starts"]) for n, r in res.items() if r["starts"])
    degenerate = ""
    for n, r in res.items():
        fs = [s["design"][F] for s in r["starts"]]
        if fs and max(fs) > 1.05 * min(fs):
            vs = [s["value"] for s in r["starts"]]
            degenerate += (f"In the {n} case the starts end at different F# ({min(fs):.2f} to "
                           f"{max(fs):.2f}) with R50 within {max(vs) - min(vs):.1e} km: on the "
                           "array limit the angular pitch is fixed and F# only sets the "
                           "(here negligible) noise, so R50 is almost flat along the N = "
                           "N_max line (map `f_lambda_d-maps.png`)")
            best = max(r["starts"], key=lambda s: s["value"])["design"]
            floor = best[PITCH] <= BOUNDS[PITCH][0] * (1 + 1e-3)
            degenerate += ("; the smallest F#, with the pitch on its floor, is marginally "
                           "best. " if floor else ". ")
    x_nl, x_bl = nl["path_peak_F_lambda_over_d"], bl["path_peak_F_lambda_over_d"]
    f_deg, d_deg = path_design(x_bl)
    fov_deg = 256 * 0.1 * d_deg / (f_deg * D_CM)
    grid_excess = max(nl["grid_check_max_excess"], bl["grid_check_max_excess"])
    x_floor = BOUNDS[F][0] * LAMBDA_UM / BOUNDS[PITCH][0]
    reach, el = bl["F_lambda_over_d_reaching_fraction_of_max"], bl["elasticity_at"]
    nreach = nl["F_lambda_over_d_reaching_fraction_of_max"]
    nl_txt = (f"a genuine interior optimum at F lambda/d = {_where(x_nl)} whenever the array "
              f"allows it (N >= {n_of_x(x_nl):.0f} at this aperture and field); below that "
              "the array limit binds" if nl["path_peak_interior"] else
              f"no interior optimum on the scan (maximum at {x_nl:.2f})")
    mono = "monotonically " if bl["path_monotone"] else ""
    bl_txt = (f"R50 rises {mono}with F lambda/d up to the F# = {BOUNDS[F][1]:g} end of the "
              "scan, so the optimum is always the largest array allowed: the optimum "
              "F lambda/d is set by the array-size limit (or a pixel cost), not by an interior "
              "trade-off" if not bl["path_peak_interior"] else
              f"an interior optimum at F lambda/d = {_where(bl['path_peak_F_lambda_over_d'])}")
    return f"""# F lambda / d trade at fixed aperture (Exp 25 MWIR)

Question (design issue): at fixed aperture, optimise F# and pitch for a noise-limited and a
blur-limited MWIR case and compare the optimum F lambda/d with Holst (Opt. Eng. 46(10)
103204, 2007), whose abstract reports that Schade's equivalent resolution, Snyder's MTFA and
NVThermIP range curves all "exhibit a transition in the region 0.41 < F lambda/d < 1.0,
representing a change from detector-limited to optics-limited performance".

## Set-up

`exp25-mwir` (F/2, 22 cm, 30 um: 256 pixels across its field; lambda = {LAMBDA_UM:g} um, the
band's centroid). Held: aperture
D = {D_CM:g} cm (focal length = F# x D), linear fill 28/30, SMAG 9 and the e-zoom/display
chain, 60 Hz. {formulation} N_max = {N_MAX}. Objective: maximise R50 (km; 12-target ID,
V50 = 23.3, chance removed). Solver: `ttpjax.optimize`, L-BFGS-B on the log-scaled
unit box, augmented Lagrangian for the inequality constraint(s), the Exp 25 design as the
start plus random starts. Cases: noise-limited D* = {CASES['noise-limited']:.0e}, blur-limited
D* = {CASES['blur-limited']:.0e} cm sqrt(Hz)/W (datasheet NETDs in the table).

The identity that organises the result: TR-230's detector noise is a density per mrad^2
(Eq 9.10, SN_det ~ Fo eta D* / F#^2 = D eta D* / F# at fixed D), independent of the pitch.
At fixed aperture R50 therefore depends only on the angular sample pitch a = pitch / Fo
(detector blur, sampling, e-zoom) and on F# (noise ~ F#). With the field covered,
F lambda/d = (lambda/D) / a = lambda N / (D FOV) = N / {n_of_x(1.0):.0f}: at fixed aperture
and field, F lambda/d is the pixel count across the field in units of diffraction-limited
resolution elements, and the array-size limit is a ceiling on it. At any F lambda/d the
best design puts the pitch on its 5 um floor (the smallest F#, hence the least noise, the
angular pitch allows), or F# on its {BOUNDS[F][0]:g} floor below F lambda/d = {x_floor:.2f}
(the "path" below).
A 21 x 21 (F#, pitch) grid checks this: the best grid design meeting the same constraints
beats the path optimum by at most {100 * grid_excess:+.2f} % (over every N_max below).

## Optimisations (N_max = {N_MAX})

{tab}

Constraint values at the optimum:

{gtab}

Multistart: {spread or 'single start'}. Per start (F#, pitch um, R50 km): {starts}.
{degenerate}

## Optimum against the array-size limit

R50 along the path (figure `f_lambda_d.png`): noise-limited maximum
{nl['path_peak_r50_km']:.3f} km at F lambda/d = {x_nl:.3f}; blur-limited maximum
{bl['path_max_r50_km']:.3f} km at F lambda/d = {x_bl:.3g}. The constrained
optimum for each array-size limit (`f_lambda_d-nmax.png`):

{stab}

## Comparison with Holst (0.41 < F lambda/d < 1.0)

* Blur-limited (the regime of Holst's noise-free metrics): {bl_txt}. The curve's shape is
  Holst's transition: the elasticity d ln R50 / d ln(F lambda/d) is {el['0.41']:.3f} at 0.41,
  {el['1']:.3f} at 1.0 and {el['2']:.3f} at 2.0 (steep, detector-limited, below the band;
  nearly flat, optics-limited, above it); R50 reaches 90 % of its maximum at F lambda/d =
  {_where(reach['90%'])}, 95 % at {_where(reach['95%'])} and 99 % at {_where(reach['99%'])}.
* Noise-limited (D* {CASES['noise-limited']:.0e}): {nl_txt}. Past it, finer angular
  sampling at fixed D means a longer focal length, i.e. a larger F# and proportionally more
  noise (SN_det ~ D/F#), and the noise cost outgrows the resolution gain. (R50 reaches 90 /
  95 / 99 % of this case's maximum at F lambda/d = {nreach['90%']:.2f} / {nreach['95%']:.2f} /
  {nreach['99%']:.2f}.)
* Agreement and differences: Holst's 0.41-1.0 is a transition band (where performance
  curves turn from detector-limited to optics-limited), not an optimum. The TTP model puts
  its knee there too (blur-limited case), and its noise-limited optimum where that curve has
  flattened enough for the noise cost to win. In the TR-230 model the pitch itself carries
  no noise cost (noise density per mrad^2), so at fixed aperture the trade is F# against
  pixel count, and without a field-of-view requirement it degenerates to the smallest
  pixel and the largest F# (with the 256 x 256 array kept: F/{f_deg:.3g}, {d_deg:.3g} um,
  F lambda/d {x_bl:.3g}, a {fov_deg:.2f} mrad field instead of {FOV_MRAD:.1f}).
  With an array-size limit below the noise-limited optimum (e.g. 640 x 640: F lambda/d <=
  {x_max(640):.2f}) both cases sit on the array limit with the same F lambda/d: the detector
  changes the range, not the design.

Runtime {total:.0f} s on this 2-core machine shared with other jobs (the constrained search
compiles once for both cases; the batched R50 evaluation once).
"""


def plots(res, scans):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.8, 4.4))
    for name, s in scans.items():
        r = res[name]
        (ln,) = ax.semilogx(s["F_lambda_over_d"], s["r50_km"], label=f"{name} (path)")
        ax.plot(r["F_lambda_over_d"], r["r50_optimal_km"], "o", color=ln.get_color(),
                label=f"{name}: optimum, N_max {N_MAX}")
    ax.axvspan(0.41, 1.0, color="0.9", label="Holst 0.41-1.0")
    ax.axvline(x_max(N_MAX), color="k", ls=":",
               label=f"N = {N_MAX} (F lambda/d {x_max(N_MAX):.2f})")
    ax.set_xlabel(f"F lambda / d  (= N / {n_of_x(1.0):.0f} at this aperture and field)")
    ax.set_ylabel("R50 (km)")
    ax.grid(alpha=0.3, which="both")
    top = ax.secondary_xaxis("top", functions=(n_of_x, lambda n: n / n_of_x(1.0)))
    top.set_xlabel("pixels across the 34.9 mrad field")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "f_lambda_d.png", dpi=120)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), sharey=True)
    for ax, (name, s) in zip(axes, scans.items()):
        ff, dd = np.meshgrid(s["grid_f_number"], s["grid_pitch_um"], indexing="ij")
        cs = ax.contourf(ff, dd, s["grid_r50_km"], levels=15, cmap="viridis")
        fig.colorbar(cs, ax=ax, label="R50 (km)")
        for n in (320, 640, 1280, 2560):
            f_line = np.geomspace(*BOUNDS[F], 40)
            d_line = f_line * LAMBDA_UM / x_max(n)
            keep = (d_line >= BOUNDS[PITCH][0]) & (d_line <= BOUNDS[PITCH][1])
            ax.plot(f_line[keep], d_line[keep], "w--", lw=0.8)
            k = int(np.nonzero(keep)[0][len(np.nonzero(keep)[0]) // 2])
            ax.text(f_line[k], d_line[k], f"N={n}", color="w", fontsize=7, rotation=30)
        p = np.array([path_design(x) for x in s["F_lambda_over_d"]])
        ax.plot(p[:, 0], p[:, 1], "r-", lw=1.2, label="best-design path")
        r = res[name]
        ax.plot(r["optimal_f_number"], r["optimal_pitch_um"], "r*", ms=12, label="optimum")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(*BOUNDS[F])
        ax.set_ylim(*BOUNDS[PITCH])
        ax.set_xlabel("F#  (dashed: iso-N = iso-F lambda/d lines)")
        ax.set_title(name)
        ax.legend(fontsize=7, loc="upper left")
    axes[0].set_ylabel("pitch (um)")
    fig.tight_layout()
    fig.savefig(OUT / "f_lambda_d-maps.png", dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    for name, r in res.items():
        sw = r["n_max_sweep"]
        ax.semilogx([s["n_max"] for s in sw], [s["optimal_F_lambda_over_d"] for s in sw],
                    "o-", label=name)
    ax.axhspan(0.41, 1.0, color="0.9", label="Holst 0.41-1.0")
    ax.set_xlabel("array-size limit N_max (pixels across the field)")
    ax.set_ylabel("optimum F lambda / d")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "f_lambda_d-nmax.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
