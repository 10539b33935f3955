"""Appendix D laser range-gated imager: TTP metric per (condition x range) and predicted PID.

Conditions of Table D.2: incoherent, 1-, 2- and 8-shot speckle averages; ranges 1-15 km.
The metric is Eq D.23's "TTP" (critical dimension 31 mrad at the eye times the TTP
integral), i.e. N = size sqrt(TTP_H TTP_V) / R with the core's two-direction form, and
also the horizontal-only N_H = size TTP_H / R that Eq D.23 writes. PID from Eq D.24
(V50 28, chance and mistakes removed, as Table D.3 reports). Table D.4 is withheld from our
copy of the report: nothing here is compared with it. Writes
studies/results/lrg_speckle.{png,md,json}.

Run: .venv/bin/python studies/lrg_speckle.py
"""

from __future__ import annotations

import json
import pathlib

import numpy as np
from _common import plot_p_vs_range

from ttpjax import metric, scenarios

OUT = pathlib.Path(__file__).resolve().parent / "results"
CONDITIONS = [("incoherent", [("imager.mode", "incoherent")]),
              ("1 shot", [("imager.shots", 1)]),
              ("2 shots", [("imager.shots", 2)]),
              ("8 shots", [("imager.shots", 8)])]


def main():
    OUT.mkdir(exist_ok=True)
    rows = []
    for name, over in CONDITIONS:
        sc = scenarios.load("lrg-speckle", over)
        perf = scenarios.evaluate(sc)
        r = np.asarray(sc.range_km)
        n_h = float(sc.target.size_m) * np.asarray(perf.ttp_h) / r
        rows.append({"condition": name, "ranges_km": r.tolist(),
                     "ttp_metric": np.asarray(perf.n_resolved).tolist(),
                     "ttp_metric_horizontal": n_h.tolist(),
                     "pid": np.asarray(perf.probability).tolist(),
                     "pid_horizontal": np.asarray(metric.ttpf(n_h, 28.0, "appendix-d")).tolist(),
                     "pid_with_chance_and_mistakes":
                         np.asarray(perf.probability_measured).tolist()})
    ranges = rows[0]["ranges_km"]

    plot_p_vs_range({row["condition"]: (ranges, row["pid"]) for row in rows},
                    "Appendix D LRG imager with speckle (model, contrast 0.37 assumed)",
                    OUT / "lrg_speckle.png",
                    ylabel="predicted PID (chance and mistakes removed)", style="o-")

    head = "| condition | " + " | ".join(f"{x:g} km" for x in ranges) + " |"
    rule = "|---|" + "---|" * len(ranges)

    def table(key, fmt):
        return [head, rule] + [f"| {row['condition']} | "
                               + " | ".join(fmt.format(v) for v in row[key]) + " |"
                               for row in rows]

    md = ["# Appendix D: laser range-gated imager with speckle", "",
          "Scenario `lrg-speckle` (target contrast 0.37 assumed; see the TOML). Table D.4 of "
          "the report is withheld from our copy; these are this model's values only.", "",
          "TTP metric (Eq D.23: 31 mrad x TTP at the eye; two-direction sqrt(TTP_H TTP_V)):",
          ""] + table("ttp_metric", "{:.1f}") + [
          "", "Predicted PID (Eq D.24, V50 28):", ""] + table("pid", "{:.3f}") + [
          "", "Horizontal-only metric (Eq D.23 as written, bandpass in H only):", ""] + \
        table("ttp_metric_horizontal", "{:.1f}") + [
          "", "PID from the horizontal-only metric:", ""] + table("pid_horizontal", "{:.3f}")
    (OUT / "lrg_speckle.md").write_text("\n".join(md) + "\n")
    (OUT / "lrg_speckle.json").write_text(json.dumps({"conditions": rows}, indent=1))
    print("\n".join(md))


if __name__ == "__main__":
    main()
