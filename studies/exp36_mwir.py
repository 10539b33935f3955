"""Experiment 36 (TR-230 Appendix A/C, Table A3 lines 1-4): in-band and out-of-band aliasing.

Loads ``exp36-mwir`` and overrides the detector fill factor (1.0: 25 um active; 0.04: 1 um)
and the display reconstruction (bicubic / replicate e-zoom by 11), then reports SRR_H,
SRR_V and the sampling factor of Eq 7.5 next to Table A3's printed factor, plus P(ID)
versus range. docs/model.md section 9 says the printed recipe does not reproduce the small
fill-factor factors; this study reports what the implementation gives, untuned.
Writes studies/results/exp36_mwir.{png,md,json}.

Run: .venv/bin/python studies/exp36_mwir.py
"""

from __future__ import annotations

import json
import pathlib

import numpy as np
from _common import plot_p_vs_range

import ttpjax
from ttpjax import scenarios

OUT = pathlib.Path(__file__).resolve().parent / "results"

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
        rows.append({"line": line, "fill_factor": fill, "reconstruction": recon,
                     "srr_h": float(perf.srr_h[0]), "srr_v": float(perf.srr_v[0]),
                     "sampling_factor": factor, "table_a3": table,
                     "p_model": [float(v) for v in perf.probability],
                     "p_model_half_sample_cut": [float(v) for v in cut.probability],
                     "n_resolved": [float(v) for v in perf.n_resolved]})
        curves.append((line, fill, recon, np.asarray(sc.range_km), np.asarray(perf.probability)))
    ranges = [float(r) for r in curves[0][3]]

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
    (OUT / "exp36_mwir.json").write_text(json.dumps({"ranges_km": ranges, "lines": rows},
                                                    indent=1))
    print("\n".join(md))


if __name__ == "__main__":
    main()
