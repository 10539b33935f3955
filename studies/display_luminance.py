"""Display luminance for an eye-limited night scene (design issue; TR-230 Part 1, Section 4.4).

What TR-230 argues (Part 1): at low display luminance the eye's contrast threshold limits
what the observer sees through the imager ("our inability to see the noise infers an
equivalent inability to see contrast gradations within the scene itself"); low luminance
comes from imager limits (early I2: < 0.01 fL) or from the operator's choice to keep dark
adaptation (pilots without goggles: 0.1-0.3 fL; with a pilotage aid, 1-10 fL, Section
4.4), and "regardless of the reason for a non-optimized display, the result is degraded
human performance". The report gives no cost for luminance, only these operating levels.

Model: the report-4.5 imager with the Barten eye (Appendix E: CTF with luminance, pupil
and eye MTF; binocular, 10 deg field), starting at 0.1 fL. The sensor SNR is held fixed
while the luminance changes (display noise PSD ~ L^2, a coupling), so only the eye sees
the change. Two sensor-noise levels: the report's (SNR 8 per pixel at 5 fL: eye-limited)
and 16 x that PSD (SNR 2). For each, ``ttpjax.optimize`` (L-BFGS-B, 2 extra
starts) maximises R50 over L in [0.001, 1000] fL, the eye model's validity range
(ttpjax.performance.LUMINANCE_VALID_FL); a 61-point scan gives R50(L), its elasticity, and
the luminance at which 90 / 95 / 99 % of the best R50 is reached. Writes
studies/results/display_luminance.{md,json} and PNGs.
"""

import sys
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np

import ttpjax  # noqa: F401
from ttpjax import design
from ttpjax.eye import pupil_diameter_mm
from ttpjax.performance import LUMINANCE_VALID_FL
from ttpjax.scenarios import build, load_config

sys.path.insert(0, str(Path(__file__).parent))
from _common import active_bounds, first_reach, md_table, peak, write_results  # noqa: E402

OUT = Path(__file__).parent / "results"
L0 = 0.1  # fL: night-flight instrument level (Part 1: 0.1-0.3 fL), the start
LUM = "imager.display.luminance_fL"
PSD = "imager.noise_psd_fL2_s_mrad2"
BOUNDS = {LUM: tuple(float(v) for v in LUMINANCE_VALID_FL)}
CASES = {"eye-limited (SNR 8 at 5 fL)": 1.0, "noisier sensor (SNR 2 at 5 fL)": 16.0}
#: TR-230's operating levels (Part 1 and Section 4.4)
LEVELS = {0.01: "early I2 eyepiece, starlight (< 0.01 fL)",
          0.1: "pilot without goggles, dark adaptation (0.1-0.3 fL)",
          0.3: "pilot without goggles, upper end",
          1.0: "pilotage aid, lower end (1-10 fL)",
          5.0: "Appendix A/B experiments",
          10.0: "pilotage aid, upper end; 'low photopic'"}


def config(noise=1.0):
    cfg = load_config("report-4.5")
    cfg = design.set_value(cfg, "imager.observer", {"field_deg": 10.0, "eyes": 2,
                                                    "ctf_model": "barten",
                                                    "mtf_model": "appendix-e"})
    psd5 = design.get_value(cfg, PSD)  # SNR 8 per pixel at 5 fL (Eq 4.22)
    cfg = design.set_value(cfg, PSD, noise * psd5 * (L0 / 5.0) ** 2)
    return design.set_value(cfg, LUM, L0)


def _snr_psd(get, psd0):
    return psd0 * (get(LUM) / L0) ** 2


def fixed_snr(cfg):
    """PSD = PSD(L0) x (L / L0)^2; PSD(L0) is the coupling's number, so both noise cases
    share one compiled model."""
    return design.Coupling("fixed sensor SNR", PSD, _snr_psd, (LUM,),
                           (design.get_value(cfg, PSD),))


def scan(cfg, coupling, lums):
    prob = design.Problem(cfg, "range@0.5", [LUM], bounds=BOUNDS, constraints=[coupling])
    return prob.value_batch(lums, chunk_size=len(lums))


def eye_noise_diagnostic(cfg, coupling, l_a, l_b, xi=2.0):
    """CTF_sys ingredients at xi (cy/mrad) at two luminances (fixed sensor SNR)."""
    from ttpjax.ctf import system_curves
    from ttpjax.grids import default_grid

    out = {}
    for key, lum in (("a", l_a), ("b", l_b)):
        c = coupling.apply(design.set_value(cfg, LUM, lum))
        cv = system_curves(build(c).imager.system(), default_grid(),
                           frequency=jnp.asarray([xi]))
        out[key] = (float(cv.ctf_eye[0]), float(cv.noise_h[0]), float(cv.qh[0]),
                    float(cv.qv_for_h))
    (ea, na, qa, va), (eb, nb, qb, vb) = out["a"], out["b"]
    return {"luminances_fL": [l_a, l_b], "xi_cy_mrad": xi,
            "pupil_mm": [float(pupil_diameter_mm(l_a)), float(pupil_diameter_mm(l_b))],
            "ctf_eye_change_percent": 100 * (eb / ea - 1),
            "noise_term_change_percent": 100 * (np.sqrt(nb / na) - 1),
            "qh_change_percent": 100 * (qb / qa - 1), "qv_change_percent": 100 * (vb / va - 1),
            "noise_over_eye_term": float(np.sqrt(na))}


def main():
    t_start = time.perf_counter()
    OUT.mkdir(parents=True, exist_ok=True)
    lums = np.geomspace(*BOUNDS[LUM], 61)
    res, curves = {}, {}
    for i, (name, noise) in enumerate(CASES.items()):
        cfg = config(noise)
        cpl = fixed_snr(cfg)
        row = {"noise_factor": noise}
        t0 = time.perf_counter()
        r = design.optimize(cfg, "range@0.5", [LUM], bounds=BOUNDS, constraints=[cpl],
                         multistart=2)
        row["search_seconds"] = time.perf_counter() - t0
        if i == 0:
            r.report(OUT, "display_luminance", ranges_km=np.linspace(0.2, 5, 40),
                       start_config=cfg)
        g = design.gradient(cfg, "range@0.5", [LUM], constraints=[cpl])
        row.update({"optimal_fL": r.optimal[LUM], "r50_start_km": r.value_initial,
                    "r50_optimal_km": r.value_optimal, "converged": r.converged,
                    "iterations": r.iterations, "evaluations": r.evaluations,
                    "active_bounds": active_bounds(r), "spread": r.spread,
                    "elasticity_at_start": g["elasticity"][LUM]})
        r50 = scan(cfg, cpl, lums)
        el = np.gradient(np.log(r50), np.log(lums))
        best = float(np.max(r50))
        x_pk, r_pk = peak(lums, r50)
        interior = bool(0 < np.argmax(r50) < len(r50) - 1)
        row.update({
            "r50_at_1000fL_km": float(r50[-1]), "r50_best_km": best,
            "elasticity_at_1000fL": float(el[-1]), "scan_peak_fL": x_pk,
            "scan_peak_r50_km": r_pk, "scan_peak_interior": interior,
            "peak_over_1000fL_percent": 100 * (r_pk / float(r50[-1]) - 1),
            "monotone_increasing": bool(np.all(np.diff(r50) > 0)),
            "fL_reaching_fraction_of_best": {
                f"{int(100 * q)}%": first_reach(lums, r50, q * best) for q in (0.9, 0.95, 0.99)},
            "levels": {f"{v:g}": {"r50_km": float(np.exp(np.interp(np.log(v), np.log(lums),
                                                                   np.log(r50)))),
                                  "fraction_of_best": float(np.exp(np.interp(
                                      np.log(v), np.log(lums), np.log(r50)))) / best,
                                  "elasticity": float(np.interp(np.log(v), np.log(lums), el))}
                       for v in LEVELS}})
        if interior:
            row["diagnostic"] = eye_noise_diagnostic(cfg, cpl, x_pk, BOUNDS[LUM][1])
        res[name] = row
        curves[name] = (r50, el)
        print(name, {k: v for k, v in row.items() if k not in ("levels", "spread")}, flush=True)
    total = time.perf_counter() - t_start
    plots(lums, curves, res)
    write_results(OUT, "display_luminance", markdown(res, total),
                  {"bounds_fL": BOUNDS[LUM], "start_fL": L0, "cases": res,
                   "scan_luminance_fL": lums,
                   "scan_r50_km": {n: c[0] for n, c in curves.items()},
                   "scan_elasticity": {n: c[1] for n, c in curves.items()},
                   "runtime_s": total})


def _case_verdict(name, r):
    if not r["scan_peak_interior"]:
        mono = "monotonically " if r["monotone_increasing"] else ""
        return (f"* {name}: no interior optimum. R50 rises {mono}over the whole "
                f"{BOUNDS[LUM][0]:g}-{BOUNDS[LUM][1]:g} fL range; the search ends at "
                f"{r['optimal_fL']:.4g} fL ({'; '.join(r['active_bounds']) or 'interior'}), "
                f"where d ln R50 / d ln L is still {r['elasticity_at_1000fL']:.4f}.")
    d = r["diagnostic"]
    return (f"* {name}: a shallow interior maximum at {r['scan_peak_fL']:.3g} fL (search: "
            f"{r['optimal_fL']:.4g} fL, {'; '.join(r['active_bounds']) or 'interior'}), only "
            f"{r['peak_over_1000fL_percent']:.2f} % above R50(1000 fL). Its cause is in the "
            f"model: from {d['luminances_fL'][0]:.3g} to {d['luminances_fL'][1]:g} fL the "
            f"pupil shrinks from {d['pupil_mm'][0]:.2f} to {d['pupil_mm'][1]:.2f} mm and the "
            "sharper eye MTF passes more display noise into the eye filters (at "
            f"{d['xi_cy_mrad']:g} cy/mrad QH {d['qh_change_percent']:+.1f} %, QV "
            f"{d['qv_change_percent']:+.1f} %, noise term {d['noise_term_change_percent']:+.1f} "
            "%; Eqs 4.3-4.5 filter the noise by the eye MTF), while Barten's CTF, which "
            "already contains the eye's optics for the signal, has saturated "
            f"({d['ctf_eye_change_percent']:+.1f} %). With the noise term "
            f"{d['noise_over_eye_term']:.2f} x the eye term, the noise wins. It is a real "
            "feature of the equations but far too flat to be a design optimum: 95 % of the "
            f"best R50 is reached at {r['fL_reaching_fraction_of_best']['95%']:.3g} fL.")


def markdown(res, total):
    names = list(res)
    first = res[names[0]]
    lv = []
    for v, what in LEVELS.items():
        lv.append([f"{v:g}", what] + [c for n in names for c in (
            res[n]["levels"][f"{v:g}"]["r50_km"],
            f"{100 * res[n]['levels'][f'{v:g}']['fraction_of_best']:.1f} %",
            res[n]["levels"][f"{v:g}"]["elasticity"])])
    hdr = ["L (fL)", "TR-230 context"] + [h for n in names for h in (
        f"{n}: R50 (km)", "of best R50", "d ln R50 / d ln L")]
    reach = md_table(["case", "90 %", "95 %", "99 %", "best R50 (km)", "R50(1000 fL) km",
                      "elasticity at 1000 fL", "interior maximum"],
                     [[n, *(r["fL_reaching_fraction_of_best"][k]
                            for k in ("90%", "95%", "99%")),
                       r["r50_best_km"], r["r50_at_1000fL_km"], r["elasticity_at_1000fL"],
                       f"{r['scan_peak_fL']:.3g} fL" if r["scan_peak_interior"] else "none"]
                      for n, r in res.items()], fmt="{:.3g}")
    opt_rows = md_table(["case", "optimum (fL)", "active bounds", "R50 at 0.1 fL (km)",
                         "R50 at optimum (km)", "d ln R50/d ln L at 0.1 fL (exact)",
                         "iterations / evaluations", "converged"],
                        [[n, r["optimal_fL"], "; ".join(r["active_bounds"]) or "none",
                          r["r50_start_km"], r["r50_optimal_km"], r["elasticity_at_start"],
                          f"{r['iterations']} / {r['evaluations']}", r["converged"]]
                         for n, r in res.items()], fmt="{:.4g}")
    verdicts = "\n".join(_case_verdict(n, r) for n, r in res.items())
    r95 = first["fL_reaching_fraction_of_best"]["95%"]
    r95_txt = "no luminance in range" if r95 is None else f"{r95:.3g} fL"

    def loss(level):
        return f"{100 * (1 - first['levels'][level]['fraction_of_best']):.0f}"

    pupils = (f"{float(pupil_diameter_mm(BOUNDS[LUM][0])):.1f} mm at {BOUNDS[LUM][0]:g} fL, "
              f"{float(pupil_diameter_mm(BOUNDS[LUM][1])):.1f} mm at {BOUNDS[LUM][1]:g} fL")
    return f"""# Display luminance for an eye-limited night scene

TR-230 Part 1: low display luminance degrades performance because the eye's contrast
threshold rises ("our inability to see the noise infers an equivalent inability to see
contrast gradations within the scene"); it is chosen low to keep dark adaptation (pilots
without goggles 0.1-0.3 fL; with a pilotage aid 1-10 fL, Section 4.4) or forced low by the
imager (early I2 < 0.01 fL). Part 1 argues that luminance matters, not that it has an
optimum, and the report names no cost of luminance, only these operating levels; so no
penalised optimum is constructed here.

## Set-up

report-4.5 imager with the Barten eye (Appendix E CTF, pupil and eye MTF; binocular, 10 deg
field), V50 20, 3 m target at contrast 0.2 through the scenario atmosphere. The sensor SNR
is held fixed as L changes (display noise PSD ~ L^2, a coupling): only the eye sees the
change. Optimised: L in [{BOUNDS[LUM][0]:g}, {BOUNDS[LUM][1]:g}] fL (the eye model's
validity range), objective R50 (km, chance removed), `ttpjax.optimize` L-BFGS-B
from {L0:g} fL plus 2 random starts; a 61-point log scan of the same range.

{opt_rows}

## Is there an optimum?

{verdicts}

Why R50 rises: at fixed sensor SNR both the eye term and the noise term of CTF_sys scale
with Barten's CTF, which falls with luminance (Appendix E) until it saturates in the
photopic range. The Appendix E pupil shrinks ({pupils}, binocular), which sharpens the
eye MTF; that enters only the noise bandwidths QH, QV (the signal's eye optics are inside
Barten's CTF) and works against the rise where the noise term dominates. Display glare
(Eq 4.12, not modelled here) would only steepen the rise: M_dsp = (L - Lg)/(L + Lg) grows
with L.

## Diminishing return (the design answer)

Luminance (fL) at which R50 reaches 90 / 95 / 99 % of the best R50 in the eye model's range:

{reach}

R50 at TR-230's operating levels:

{md_table(hdr, lv, fmt="{:.3g}")}

So for the eye-limited scene {r95_txt} buys 95 % of the range the model can deliver; a
pilot holding 0.1-0.3 fL for dark adaptation gives up {loss('0.3')}-{loss('0.1')} % of R50,
the price the report's operating rule accepts; with a pilotage aid at 1-10 fL the loss is
{loss('10')}-{loss('1')} %.

Runtime {total:.0f} s on the shared 2-core machine (compiles included).
"""


def plots(lums, curves, res):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for name, (r50, el) in curves.items():
        axes[0].semilogx(lums, r50 / r50.max(), label=name)
        axes[1].semilogx(lums, el, label=name)
        r95 = res[name]["fL_reaching_fraction_of_best"]["95%"]
        if r95:
            axes[0].plot(r95, 0.95, "o", color=axes[0].lines[-1].get_color())
    for ax in axes:
        ax.axvspan(0.1, 0.3, color="0.85", label="dark adaptation 0.1-0.3 fL")
        ax.axvspan(1.0, 10.0, color="0.93", label="pilotage aid 1-10 fL")
        ax.set_xlabel("display luminance (fL)")
        ax.grid(alpha=0.3, which="both")
    axes[0].axhline(0.95, color="k", lw=0.6, ls=":")
    axes[0].set_ylabel("R50 / best R50 (0.001-1000 fL)")
    axes[1].set_ylabel("d ln R50 / d ln L")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "display_luminance.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
