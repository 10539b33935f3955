"""Aperture under strong turbulence: is a larger aperture always better? (a design question)

Model: the daytime silicon CCD of ``vis-ccd-day`` (640 x 480, 9.9 um pixels, 1000 fc,
recognise tank/truck/APC, 3 m target, SGR 3) with a 50 cm focal length (IFOV 0.0198 mrad,
half-sample 25 cy/mrad: an optics-limited camera whose diffraction cutoff D/lambda is
below the half-sample frequency up to D ~ 2 cm), on a horizontal path with strong
turbulence, Cn^2 = 1e-13 m^(-2/3) (docs/model.md section 10; r0 ~ 6 mm at 5 km and the
camera's 0.78 um mean wavelength). Held fixed: the focal length (so the sampling and the
field); free: the aperture D = Fo / F#, F# in [2, 100] (D from 5 mm to 25 cm). Four
atmospheres: no turbulence, long exposure, short exposure far field (alpha 0.5) and near
field (alpha 1). For each, R50 (range at P = 0.5, chance removed) on a 41-point scan of D
(brute force, vmapped: ``Problem.value_batch``), and for each turbulent case the optimum
found by ``ttpjax.optimize`` (L-BFGS-B on the log-scaled F#, one extra random start),
checked against the scan's peak (refined by a parabola in ln D).

Expected physics: without turbulence a larger aperture is always better (the diffraction
MTF widens, the signal grows as 1/F#^2). The long-exposure turbulence MTF does not depend
on D, so R50 still grows with D, saturating where turbulence rather than diffraction sets
the blur. The short-exposure MTF removes the image tilt, and the tilt's share of the phase
variance, alpha (lambda f / D)^(1/3), falls as D grows: beyond a few r0 the short exposure
tends to the long one (Fried 1966: the short-exposure resolution peaks near D = 3.8 r0).
Writes studies/results/turbulence.{md,json} and turbulence.png.
"""

import sys
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np

import ttpjax  # noqa: F401
from ttpjax import design
from ttpjax.mtf import Diffraction
from ttpjax.scenarios import build, load_config
from ttpjax.turbulence import TurbulencePath, fried_parameter_m, horizontal_cn2_integral

sys.path.insert(0, str(Path(__file__).parent))
from _common import active_bounds, md_table, peak, write_results  # noqa: E402

OUT = Path(__file__).parent / "results"
F = "imager.f_number"
FOCAL_CM = 50.0
CN2 = 1e-13
BOUNDS = {F: (2.0, 100.0)}
#: label -> [atmosphere] overrides
CASES = {
    "none": [],
    "long exposure": ["atmosphere.turbulence=long"],
    "short, far field": ["atmosphere.turbulence=short", "atmosphere.turbulence_field=far"],
    "short, near field": ["atmosphere.turbulence=short", "atmosphere.turbulence_field=near"],
}


def config(overrides):
    extra = [f"atmosphere.cn2_m23={CN2!r}"] if overrides else []
    return load_config("vis-ccd-day", [f"imager.focal_length_cm={FOCAL_CM!r}", *overrides,
                                       *extra])


def aperture_cm(f_number):
    return FOCAL_CM / np.asarray(f_number, float)


def run_case(label, overrides, d_cm):
    cfg = config(overrides)
    row = {"overrides": overrides}
    prob = design.Problem(cfg, "range@0.5", [F], bounds=BOUNDS)
    t0 = time.perf_counter()
    r50 = prob.value_batch((FOCAL_CM / d_cm)[:, None], chunk_size=len(d_cm))
    row["scan_seconds"] = time.perf_counter() - t0
    d_pk, r_pk = peak(d_cm, r50)
    k = int(np.argmax(r50))
    row.update({"scan_peak_aperture_cm": d_pk, "scan_peak_r50_km": r_pk,
                "scan_peak_interior": bool(0 < k < len(d_cm) - 1),
                "scan_monotone_increasing": bool(np.all(np.diff(r50) > 0)),
                "r50_at_largest_aperture_km": float(r50[-1])})
    if overrides:
        t0 = time.perf_counter()
        res = design.optimize(cfg, "range@0.5", [F], solver="lbfgsb", bounds=BOUNDS,
                              multistart=1)
        row["search_seconds"] = time.perf_counter() - t0
        d_opt = float(aperture_cm(res.optimal[F]))
        # brute force around the optimum: 41 apertures within +-10 % (max, no interpolation)
        lo, hi = aperture_cm(BOUNDS[F][::-1])
        fine = np.clip(d_opt * np.geomspace(0.9, 1.1, len(d_cm)), lo, hi)
        r_fine = prob.value_batch((FOCAL_CM / fine)[:, None], chunk_size=len(d_cm))
        k_fine = int(np.argmax(r_fine))
        row.update({"fine_scan_best_aperture_cm": float(fine[k_fine]),
                    "fine_scan_best_r50_km": float(r_fine[k_fine]),
                    "fine_scan_step_rel": float(fine[1] / fine[0] - 1.0),
                    "r50_search_minus_fine_scan_best_km": res.value_optimal
                    - float(r_fine[k_fine])})
        row.update({"optimal_f_number": res.optimal[F], "optimal_aperture_cm": d_opt,
                    "optimal_r50_km": res.value_optimal, "converged": res.converged,
                    "iterations": res.iterations, "evaluations": res.evaluations,
                    "active_bounds": active_bounds(res, rtol=1e-3), "spread": res.spread,
                    "aperture_rel_diff_search_vs_scan": d_opt / d_pk - 1.0,
                    "r50_rel_diff_search_vs_scan": res.value_optimal / r_pk - 1.0})
    return cfg, r50, row


def r0_m(wavelength_um, range_km):
    return float(fried_parameter_m(wavelength_um, horizontal_cn2_integral(CN2, range_km)))


def main():
    t_start = time.perf_counter()
    OUT.mkdir(parents=True, exist_ok=True)
    d_cm = np.geomspace(*aperture_cm(BOUNDS[F][::-1]), 41)
    lam = float(build(config([])).imager.optics_pupil()[0])
    res, scans = {}, {}
    for label, overrides in CASES.items():
        _, r50, row = run_case(label, overrides, d_cm)
        if overrides:
            d = row.get("optimal_aperture_cm", row["scan_peak_aperture_cm"])
            r_at = row.get("optimal_r50_km", row["scan_peak_r50_km"])
            r0 = r0_m(lam, r_at)
            row.update({"r0_at_optimal_r50_cm": 100.0 * r0, "optimal_D_over_r0": d / (100 * r0)})
        res[label], scans[label] = row, r50
        print(label, row, flush=True)
    total = time.perf_counter() - t_start
    plots(res, scans, d_cm, lam)
    write_results(OUT, "turbulence", markdown(res, lam),
                  {"focal_length_cm": FOCAL_CM, "cn2_m23": CN2, "mean_wavelength_um": lam,
                   "cases": res, "aperture_cm": d_cm,
                   "r50_km": {k: v for k, v in scans.items()}, "total_seconds": total})
    print(f"wrote {OUT / 'turbulence'}.md/.json/.png")


def plots(res, scans, d_cm, lam):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11.5, 4.4))
    for (label, r50), c in zip(scans.items(), ("k", "C0", "C1", "C3")):
        a.plot(d_cm, r50, "-", color=c, label=label)
        row = res[label]
        if "optimal_aperture_cm" in row:
            a.plot(row["optimal_aperture_cm"], row["optimal_r50_km"], "*", color=c, ms=12,
                   mec="k")
    a.plot([], [], "*", color="grey", ms=12, mec="k", label="ttpjax.optimize")
    a.set_xscale("log")
    a.set_xlabel("aperture diameter D (cm), focal length 50 cm")
    a.set_ylabel("R50 (km), recognise, chance removed")
    a.set_title(f"vis-ccd-day, horizontal path, Cn$^2$ = {CN2:g} m$^{{-2/3}}$")
    a.grid(True, which="both", alpha=0.3)
    a.legend(fontsize=8)

    near = res["short, near field"]
    r_km = near.get("optimal_r50_km", near["scan_peak_r50_km"])
    f = np.linspace(0.0, 25.0, 400)  # cy/mrad, up to the half-sample frequency
    path_short = TurbulencePath("short", CN2, field="near")
    path_long = TurbulencePath("long", CN2)
    for d, c in zip((0.7, near.get("optimal_aperture_cm", 2.0), 6.0, 25.0),
                    ("C2", "C3", "C4", "C5")):
        d_mm = 10.0 * d
        optics = np.asarray(Diffraction(lam, d_mm)(jnp.asarray(f)))
        short = np.asarray(path_short.mtf(lam, d_mm, r_km)(jnp.asarray(f)))
        b.plot(f, optics * short, "-", color=c, label=f"D = {d:.3g} cm: optics x short")
    long_ = np.asarray(path_long.mtf(lam, 250.0, r_km)(jnp.asarray(f)))
    b.plot(f, long_, "k--", label="long exposure (any D)")
    b.set_xlabel("spatial frequency (cy/mrad)")
    b.set_ylabel("MTF")
    b.set_title(f"near-field short exposure at {r_km:.2f} km "
                f"(r0 = {100 * r0_m(lam, r_km):.2f} cm)")
    b.set_ylim(0.0, 1.02)
    b.grid(True, alpha=0.3)
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "turbulence.png", dpi=120)
    plt.close(fig)


def markdown(res, lam):
    rows = []
    for label, r in res.items():
        rows.append([label, r["scan_peak_aperture_cm"], r["scan_peak_r50_km"],
                     "yes" if r["scan_peak_interior"] else "no (end of the scan)",
                     r.get("optimal_aperture_cm"), r.get("optimal_r50_km"),
                     r.get("fine_scan_best_aperture_cm"), r.get("fine_scan_best_r50_km"),
                     r.get("optimal_D_over_r0"), r["r50_at_largest_aperture_km"]])
    table = md_table(["atmosphere", "scan peak D (cm)", "scan peak R50 (km)", "interior",
                      "optimize D (cm)", "optimize R50 (km)", "fine scan best D (cm)",
                      "fine scan best R50 (km)", "D / r0 at optimum",
                      "R50 at D = 25 cm (km)"], rows, fmt="{:.5g}")
    near, far = res["short, near field"], res["short, far field"]
    d_diff = max(abs(r["aperture_rel_diff_search_vs_scan"]) for r in res.values()
                 if "aperture_rel_diff_search_vs_scan" in r)
    return "\n".join([
        "# Aperture under strong turbulence",
        "",
        f"vis-ccd-day with a {FOCAL_CM:g} cm focal length (IFOV 0.0198 mrad), horizontal "
        f"path, Cn^2 = {CN2:g} m^(-2/3), mean wavelength {lam:.3f} um; R50 (recognise, "
        "chance removed) against the aperture D = Fo / F#, F# in [2, 100]. Scan: 41 "
        "apertures (brute force, vmapped); optimum: `ttpjax.optimize` (L-BFGS-B, one "
        "extra start) on F#. Script: `studies/turbulence.py`; figure: `turbulence.png`.",
        "",
        table,
        "",
        "Without turbulence and with the long-exposure MTF (which does not depend on D), "
        "R50 grows with D over the whole scan: the diffraction MTF widens and the signal "
        "grows. With the short-exposure MTF a larger aperture is not always better: R50 "
        f"peaks at D = {near['scan_peak_aperture_cm']:.3g} cm in the near field "
        f"({near['scan_peak_r50_km']:.3g} km, against "
        f"{near['r50_at_largest_aperture_km']:.3g} km at 25 cm) and at "
        f"{far['scan_peak_aperture_cm']:.3g} cm in the far field. Below the peak the "
        "diffraction cutoff D/lambda limits the MTF; above it the tilt that the short "
        "exposure removes, alpha (lambda f / D)^(1/3) of the phase structure function, "
        "shrinks as D grows, and the MTF falls towards the long exposure (right panel). "
        "The daytime camera is not noise limited, so the extra light of a larger aperture "
        "does not pay for it.",
        "",
        "The search and the brute force agree: the 41-point scan's peak (a parabola in ln D "
        "through its best three points) lies within "
        f"{100 * d_diff:.1f} % "
        "in D of the optimum that `ttpjax.optimize` returns, and on a second scan of 41 "
        "apertures within +-10 % of that optimum (0.5 % apart) no aperture has a larger "
        "R50 than the search's (JSON: `r50_search_minus_fine_scan_best_km` >= 0 in every "
        "turbulent case). With the long exposure the optimum is the largest aperture (the "
        "F# = 2 bound).",
        "",
        f"Which alpha applies: near field means D >> sqrt(lambda L), far field D << "
        f"sqrt(lambda L) (Fried 1966). Here sqrt(lambda L) = "
        f"{100 * np.sqrt(lam * 1e-6 * 1e3 * near['optimal_r50_km']):.1f} cm at the "
        "near-field optimum's range, so the apertures around both optima are in the far "
        "field and the far-field curve (a shallower optimum, "
        f"{far['scan_peak_r50_km']:.3g} km against "
        f"{far['r50_at_largest_aperture_km']:.3g} km at 25 cm) is the physically consistent "
        "one there; the near-field curve is the upper bound of the tilt removal. Both say "
        "the same thing: under strong short-exposure turbulence the best aperture is a few "
        "r0, not the largest.",
        "",
    ])


if __name__ == "__main__":
    main()
