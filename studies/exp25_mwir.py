"""Experiment 25 (TR-230 Appendix A, Table A3 lines 1-6): MWIR staring imager, display e-zoom.

Loads the embedded scenario ``exp25-mwir`` and overrides the e-zoom chain per Table A3 line,
then reports the out-of-band spurious response (SRR_H, SRR_V, Eq 7.3), the sampling factor
sqrt(1 - 0.58 SRR_H) sqrt(1 - 0.58 SRR_V) (Eq 7.5) against Table A3's printed factor, and
P(ID) versus range. The factor is shown for each reading of Table A1's frequency axis
(docs/model.md section 9): at the controlled 18 in (the scenario's default), at the 15 in
from which the black/white display was typically viewed, and without Table A1.
Writes studies/results/exp25_mwir.{png,md,json}.

Run: .venv/bin/python studies/exp25_mwir.py
"""

from __future__ import annotations

import json
import pathlib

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

OUT = pathlib.Path(__file__).resolve().parent / "results"

# Table A3: (line, interpolation of the first stages, 2x stages, SMAG, printed sampling factor)
LINES = [
    (1, "replicate", 2, 9.0, 0.90),
    (2, "bilinear", 2, 9.0, 0.94),
    (3, "eq-a1", 2, 9.0, 0.97),
    (4, "replicate", 3, 18.0, 0.82),
    (5, "bilinear", 3, 18.0, 0.93),
    (6, "eq-a1", 3, 18.0, 0.97),
]


def main():
    OUT.mkdir(exist_ok=True)
    rows, curves = [], {}
    for line, interp, stages, smag, table in LINES:
        over = [("imager.ezoom_interpolation", interp), ("imager.ezoom_stages", stages),
                ("imager.display.magnification", smag),
                ("imager.display.height_cm", 14.3 * smag / 9.0)]
        sc = scenarios.load("exp25-mwir", over)
        perf = scenarios.evaluate(sc)
        factor = float(ttpjax.sampling.sampling_factor(perf.srr_h[0], perf.srr_v[0]))
        cfg = scenarios.load_config("exp25-mwir", over)
        by_reading = {key: sampling_factor_of(scenarios.load(
            "exp25-mwir", over + table_a1_overrides(cfg, key)))[2]
            for key, _ in TABLE_A1_READINGS}
        rows.append({"line": line, "interpolation": interp, "zoom": 2**stages,
                     "magnification": smag, "srr_h": float(perf.srr_h[0]),
                     "srr_v": float(perf.srr_v[0]), "sampling_factor": factor,
                     "table_a3": table, "sampling_factor_by_table_a1_reading": by_reading,
                     "p_model": [float(v) for v in perf.probability],
                     "p_measured": [float(v) for v in perf.probability_measured],
                     "n_resolved": [float(v) for v in perf.n_resolved]})
        curves[line] = (np.asarray(sc.range_km), np.asarray(perf.probability))
        netd = float(sc.imager.netd_K())
    ranges = [float(r) for r in curves[1][0]]

    plot_p_vs_range({f"line {line}: {interp} x{2**stages}": rp
                     for (line, interp, stages, _, _), rp in zip(LINES, curves.values())},
                    "Exp 25 MWIR staring (model): Table A3 e-zoom lines",
                    OUT / "exp25_mwir.png", ylabel="P(ID), chance removed", style="o-")

    lines = ["# Experiment 25 (MWIR staring, display interpolation)", "",
             "Scenario `exp25-mwir` (assumptions in the TOML header); per-pixel datasheet NETD "
             f"{netd * 1000:.1f} mK at 60 Hz.", "",
             "| line | interpolation | zoom | SMAG | SRR_H | SRR_V | sampling factor | "
             "Table A3 |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['line']} | {r['interpolation']} | {r['zoom']} | "
                     f"{r['magnification']:g} | {r['srr_h']:.3f} | {r['srr_v']:.3f} | "
                     f"{r['sampling_factor']:.3f} | {r['table_a3']:.2f} |")
    lines += ["", "Sampling factor by reading of Table A1's axis (cy/mrad at the eye; "
              "docs/model.md section 9; the first is the scenario's default):", ""]
    lines += table_a1_reading_rows(rows)
    for key, lab in TABLE_A1_READINGS:
        dev = max(abs(r["sampling_factor_by_table_a1_reading"][key] - r["table_a3"])
                  for r in rows)
        lines.append(f"\n{lab}: largest |model - Table A3| {dev:.3f}.")
    lines += ["", "P(ID) (model, chance removed) vs range (km):", "",
              "| line | " + " | ".join(f"{x:g}" for x in ranges) + " |",
              "|---|" + "---|" * len(ranges)]
    for r in rows:
        lines.append(f"| {r['line']} | " + " | ".join(f"{v:.3f}" for v in r["p_model"]) + " |")
    (OUT / "exp25_mwir.md").write_text("\n".join(lines) + "\n")
    (OUT / "exp25_mwir.json").write_text(json.dumps({"ranges_km": ranges, "netd_K": netd,
                                                     "lines": rows}, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
