"""Experiment 36 (TR-230 Appendix A/C, Table A3 lines 1-4): in-band and out-of-band aliasing.

Loads ``exp36-mwir`` and overrides the detector fill factor (1.0: 25 um active; 0.04: 1 um)
and the display reconstruction (bicubic / replicate e-zoom by 11), then reports SRR_H,
SRR_V and the sampling factor of Eq 7.5 next to Table A3's printed factor, plus P(ID)
versus range, for each reading of Table A1's axis (docs/model.md section 9; at this
scenario's 15 in the first two coincide). It then derives the bound that Eq 7.3 puts on
the factor: for a pre-sample MTF whose magnitude is <= 1 and non-increasing, the ratio
(a norm of |Hpre| over a linear function of it: quasiconvex) is largest at an extreme
point of that convex set, an ideal low-pass 1[0, a]; the scan over a finds the flat
pre-sample MTF, so sup SRR = 2 int_{1/2}^{5/2} |P| dt / int_0^{5/2} |P| dt for the
reconstruction P alone (t = xi / nu), and the factor of Eq 7.5 is >= 1 - 0.58 sup SRR.
The small fill-factor lines of Table A3 are compared with it; nothing is tuned.
Writes studies/results/exp36_mwir.{png,md,json}.

Run: .venv/bin/python studies/exp36_mwir.py
"""

from __future__ import annotations

import json
import pathlib

import jax.numpy as jnp
import numpy as np
from _common import (
    TABLE_A1_READINGS,
    plot_p_vs_range,
    sampling_factor_of,
    table_a1_overrides,
    table_a1_reading_rows,
)

import ttpjax
from ttpjax import scenarios
from ttpjax.eye import observer_mtf
from ttpjax.mtf import Reconstruction
from ttpjax.system import chain_mtf

OUT = pathlib.Path(__file__).resolve().parent / "results"

T_SPUR = np.linspace(0.5, 2.5, 20001)      # t = xi / nu, spurious integral of Eq 7.3
T_TRANSFER = np.linspace(0.0, 2.5, 25001)  # transfer integral


def srr_of(h, post):
    """Eq 7.3 in t for |Hpre| = h (callable on t >= 0) and |Hpost| on (T_SPUR, T_TRANSFER)."""
    spur = np.sqrt(sum(h(np.abs(T_SPUR - k)) ** 2 for k in (-2, -1, 1, 2))) * post[0]
    return (np.trapezoid(spur, T_SPUR)
            / np.trapezoid(np.abs(h(T_TRANSFER)) * post[1], T_TRANSFER))


def bound(post):
    """(sup over monotone |Hpre| <= 1 of Eq 7.3, its low-pass cutoff a, the flat value):
    the scan over ideal low-pass cutoffs a in t, and the closed form for a flat Hpre."""
    cuts = np.linspace(0.02, 5.0, 250)
    values = [srr_of(lambda x, a=a: (x <= a).astype(float), post) for a in cuts]
    i = int(np.argmax(values))
    flat = (2 * np.trapezoid(post[0], T_SPUR) / np.trapezoid(post[1], T_TRANSFER))
    return values[i], float(cuts[i]), flat


def comb_srr(post, teeth=30):
    """Largest Eq 7.3 ratio of a comb PSF (teeth points, spacing 1/(c nu)), over c: a
    physical MTF whose magnitude is not monotone, outside the bound's class."""
    def h(x, c):
        y = np.pi * c * x
        den = teeth * np.sin(y)
        small = np.abs(den) < 1e-12
        return np.abs(np.where(small, 1.0, np.sin(teeth * y) / np.where(small, 1.0, den)))
    return max(srr_of(lambda x, c=c: h(x, c), post) for c in np.linspace(0.05, 3.0, 300))


def bound_rows(sc_small):
    """The bound per reconstruction: with the reconstruction alone as Hpost, and with the
    Exp 36 Hpost as implemented (reconstruction, Table A1, eye at SMAG; horizontal)."""
    system = sc_small.imager.system()
    pitch = float(sc_small.imager.sample_pitch_mrad()[0])
    nu = 1.0 / pitch
    f = nu * np.linspace(0.0, 4.5, 4501)
    pre = np.abs(np.asarray(chain_mtf(system.h_pre, jnp.asarray(f))))
    monotone = bool(np.all(np.diff(pre) <= 1e-12))
    rows = []
    for recon in ("bicubic", "replicate"):
        alone = tuple(np.abs(np.asarray(Reconstruction(pitch, recon)(jnp.asarray(nu * t))))
                      for t in (T_SPUR, T_TRANSFER))
        sc = scenarios.load("exp36-mwir", [("imager.fill_factor", 0.04),
                                           ("imager.display.reconstruction", recon)])
        s = sc.imager.system()
        chain = tuple(np.abs(np.asarray(
            chain_mtf(s.h_post, jnp.asarray(nu * t))
            * observer_mtf(s.observer, jnp.asarray(nu * t / s.magnification), s.luminance_fL)))
            for t in (T_SPUR, T_TRANSFER))
        sup, cut, flat = bound(alone)
        sup_chain, _, _ = bound(chain)
        rows.append({"reconstruction": recon, "sup_srr": sup, "best_cutoff_t": cut,
                     "flat_srr": flat, "factor_lower_bound": 1.0 - 0.58 * sup,
                     "sup_srr_exp36_post": sup_chain,
                     "factor_lower_bound_exp36_post": 1.0 - 0.58 * sup_chain,
                     "comb30_srr": comb_srr(alone)})
    return rows, monotone

# Table A3 lines: (line, fill factor, reconstruction, printed sampling factor)
LINES = [(1, 1.0, "bicubic", 0.96), (2, 1.0, "replicate", 0.80),
         (3, 0.04, "bicubic", 0.73), (4, 0.04, "replicate", 0.62)]


def main():
    OUT.mkdir(exist_ok=True)
    rows, curves = [], []
    for line, fill, recon, table in LINES:
        sc = scenarios.load("exp36-mwir", [("imager.fill_factor", fill),
                                           ("imager.display.reconstruction", recon)])
        perf = scenarios.evaluate(sc)
        # and with the TTP integral cut at the half-sample frequency (Appendix A.2.2)
        nyq = 0.5 / float(sc.imager.sample_pitch_mrad()[0])
        cut = scenarios.evaluate(sc, band_limit_h=nyq, band_limit_v=nyq)
        factor = float(ttpjax.sampling.sampling_factor(perf.srr_h[0], perf.srr_v[0]))
        over = [("imager.fill_factor", fill), ("imager.display.reconstruction", recon)]
        cfg = scenarios.load_config("exp36-mwir", over)
        by_reading = {key: sampling_factor_of(scenarios.load(
            "exp36-mwir", over + table_a1_overrides(cfg, key)))[2]
            for key, _ in TABLE_A1_READINGS}
        rows.append({"line": line, "fill_factor": fill, "reconstruction": recon,
                     "srr_h": float(perf.srr_h[0]), "srr_v": float(perf.srr_v[0]),
                     "sampling_factor": factor, "table_a3": table,
                     "sampling_factor_by_table_a1_reading": by_reading,
                     "p_model": [float(v) for v in perf.probability],
                     "p_model_half_sample_cut": [float(v) for v in cut.probability],
                     "n_resolved": [float(v) for v in perf.n_resolved]})
        curves.append((line, fill, recon, np.asarray(sc.range_km), np.asarray(perf.probability)))
    ranges = [float(r) for r in curves[0][3]]
    bounds, monotone = bound_rows(scenarios.load("exp36-mwir", [("imager.fill_factor", 0.04)]))

    plot_p_vs_range({f"line {line}: fill {fill:g}, {recon}": (r, p)
                     for line, fill, recon, r, p in curves},
                    "Exp 36 MWIR staring (model): fill factor x reconstruction",
                    OUT / "exp36_mwir.png", ylabel="P(ID), chance removed", style="o-")

    md = ["# Experiment 36 (MWIR staring, in-band / out-of-band aliasing)", "",
          "Scenario `exp36-mwir` (assumptions in the TOML header). Sampling factor = "
          "sqrt(1 - 0.58 SRR_H) sqrt(1 - 0.58 SRR_V) (Eq 7.5) with SRR from Eq 7.3 as "
          "implemented (eye MTF in Hpost). Not tuned to Table A3.", "",
          "| line | fill factor | reconstruction | SRR_H | SRR_V | sampling factor | "
          "Table A3 |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['line']} | {r['fill_factor']:g} | {r['reconstruction']} | "
                  f"{r['srr_h']:.3f} | {r['srr_v']:.3f} | {r['sampling_factor']:.3f} | "
                  f"{r['table_a3']:.2f} |")
    md += ["", "Sampling factor by reading of Table A1's axis (docs/model.md section 9):", ""]
    md += table_a1_reading_rows(rows)
    small = {r["reconstruction"]: r for r in rows if r["fill_factor"] < 1}
    large = {r["reconstruction"]: r for r in rows if r["fill_factor"] == 1}
    md += ["", "## The bound Eq 7.3 puts on the sampling factor", "",
           "Supremum of SRR (one axis) over pre-sample MTFs whose magnitude is <= 1 and does "
           "not increase with frequency: the maximum over ideal low-pass cutoffs a (t = xi/nu) "
           "by quasiconvexity; it sits at a >= 4.5 (flat Hpre), where SRR = 2 int_{1/2}^{5/2} "
           "|P| / int_0^{5/2} |P|. Factor bound: 1 - 0.58 sup SRR (both axes at the "
           "supremum). The Exp 36 small-fill pre-sample MTF (diffraction, 1 um detector, "
           f"Eq A-2) is monotone on [0, 4.5 nu]: {monotone}.", "",
           "| reconstruction | sup SRR, Hpost = P | at cutoff a | flat Hpre | factor >= | "
           "sup SRR, Exp 36 Hpost | factor >= | small fill, model | Table A3 small | "
           "Table A3 small / large |", "|---|---|---|---|---|---|---|---|---|---|"]
    for b in bounds:
        sm, lg = small[b["reconstruction"]], large[b["reconstruction"]]
        md.append(f"| {b['reconstruction']} | {b['sup_srr']:.4f} | {b['best_cutoff_t']:.2f} | "
                  f"{b['flat_srr']:.4f} | {b['factor_lower_bound']:.3f} | "
                  f"{b['sup_srr_exp36_post']:.4f} | {b['factor_lower_bound_exp36_post']:.3f} | "
                  f"{sm['sampling_factor']:.3f} | {sm['table_a3']:.2f} | "
                  f"{sm['table_a3'] / lg['table_a3']:.3f} |")
    md += ["", "Outside the class: a 30-point comb PSF (a physical MTF with a non-monotone "
           "magnitude) reaches SRR " + " / ".join(f"{b['comb30_srr']:.3f} ({b['reconstruction']})"
                                                  for b in bounds)
           + " with Hpost = P; the bound needs a monotone pre-sample magnitude.", ""]
    md += ["", "P(ID) (model, chance removed) vs range (km):", "",
           "| line | " + " | ".join(f"{x:g}" for x in ranges) + " |",
           "|---|" + "---|" * len(ranges)]
    for r in rows:
        md.append(f"| {r['line']} | " + " | ".join(f"{v:.3f}" for v in r["p_model"]) + " |")
    md += ["", "Same, TTP integral cut at the half-sample frequency:", "",
           "| line | " + " | ".join(f"{x:g}" for x in ranges) + " |",
           "|---|" + "---|" * len(ranges)]
    for r in rows:
        md.append(f"| {r['line']} | "
                  + " | ".join(f"{v:.3f}" for v in r["p_model_half_sample_cut"]) + " |")
    (OUT / "exp36_mwir.md").write_text("\n".join(md) + "\n")
    (OUT / "exp36_mwir.json").write_text(json.dumps({"ranges_km": ranges, "lines": rows,
                                                     "bound": bounds,
                                                     "small_fill_pre_monotone": monotone},
                                                    indent=1))
    print("\n".join(md))


if __name__ == "__main__":
    main()
