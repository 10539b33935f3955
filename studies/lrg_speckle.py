"""Appendix D laser range-gated imager: TTP metric per (condition x range) and predicted PID.

Conditions of Table D.2: incoherent, 1-, 2- and 8-shot speckle averages; ranges 1-15 km.
The metric is Eq D.23's (critical dimension 31 mrad at the eye times the TTP integral of
the one, horizontal, CTF of Eq D.6): the scenario's ``task.direction = "horizontal"``,
N = size TTP_H / R. For comparison, the geometric mean of the two directions (Eq 6.10,
N = size sqrt(TTP_H TTP_V) / R) with ``task.direction = "geometric"``. PID from Eq D.24
(V50 28, chance and mistakes removed, as Table D.3 reports) and the range at PID 0.5.
Table D.4 is withheld from our copy of the report: nothing here is compared with it. Writes
studies/results/lrg_speckle.{png,md,json}.

Run: .venv/bin/python studies/lrg_speckle.py
"""

from __future__ import annotations

import json
import pathlib

import numpy as np
from _common import plot_p_vs_range

import ttpjax
from ttpjax import scenarios

OUT = pathlib.Path(__file__).resolve().parent / "results"
CONDITIONS = [("incoherent", [("imager.mode", "incoherent")]),
              ("1 shot", [("imager.shots", 1)]),
              ("2 shots", [("imager.shots", 2)]),
              ("8 shots", [("imager.shots", 8)])]
DIRECTIONS = ("horizontal", "geometric")  # the scenario's (Eq D.23) first


def _run(over, direction):
    """(ranges, metric, PID, PID with chance and mistakes, R50 km) of one condition."""
    sc = scenarios.load("lrg-speckle", over + [("task.direction", direction)])
    perf = scenarios.evaluate(sc)
    r50, ok = ttpjax.range_at_probability(sc.imager, sc.target, sc.task, 0.5)
    return (np.asarray(sc.range_km).tolist(), np.asarray(perf.n_resolved).tolist(),
            np.asarray(perf.probability).tolist(),
            np.asarray(perf.probability_measured).tolist(), float(r50) if ok else None)


def main():
    OUT.mkdir(exist_ok=True)
    rows = []
    for name, over in CONDITIONS:
        row = {"condition": name}
        for d in DIRECTIONS:
            ranges, n, p, p_meas, r50 = _run(over, d)
            sfx = "" if d == "horizontal" else "_geometric"
            row.update({"ranges_km": ranges, f"ttp_metric{sfx}": n, f"pid{sfx}": p,
                        f"pid_with_chance_and_mistakes{sfx}": p_meas,
                        f"range_at_pid_0.5_km{sfx}": r50})
        rows.append(row)
    ranges = rows[0]["ranges_km"]

    plot_p_vs_range({row["condition"]: (ranges, row["pid"]) for row in rows},
                    "Appendix D LRG imager with speckle (model, contrast 0.37 assumed)",
                    OUT / "lrg_speckle.png",
                    ylabel="predicted PID (Eq D.23 metric, chance removed)",
                    style="o-")

    head = "| condition | " + " | ".join(f"{x:g} km" for x in ranges) + " | R(PID 0.5) |"
    rule = "|---|" + "---|" * (len(ranges) + 1)

    def table(key, fmt, r50_key):
        return [head, rule] + [f"| {row['condition']} | "
                               + " | ".join(fmt.format(v) for v in row[key])
                               + f" | {row[r50_key]:.3f} km |" for row in rows]

    md = ["# Appendix D: laser range-gated imager with speckle", "",
          "Scenario `lrg-speckle` (target contrast 0.37 assumed; see the TOML). Table D.4 of "
          "the report is withheld from our copy; these are this model's values only.", "",
          "TTP metric of Eq D.23 (the scenario's: 31 mrad x TTP_H at the eye, the one "
          "horizontal CTF of Eq D.6):", ""] + \
        table("ttp_metric", "{:.1f}", "range_at_pid_0.5_km") + [
          "", "Predicted PID (Eq D.24, V50 28):", ""] + \
        table("pid", "{:.3f}", "range_at_pid_0.5_km") + [
          "", "For comparison, the geometric mean of both directions (Eq 6.10, "
          "task.direction = \"geometric\"):", ""] + \
        table("ttp_metric_geometric", "{:.1f}", "range_at_pid_0.5_km_geometric") + [
          "", "PID from the geometric-mean metric:", ""] + \
        table("pid_geometric", "{:.3f}", "range_at_pid_0.5_km_geometric")
    (OUT / "lrg_speckle.md").write_text("\n".join(md) + "\n")
    (OUT / "lrg_speckle.json").write_text(json.dumps({"conditions": rows}, indent=1))
    print("\n".join(md))


if __name__ == "__main__":
    main()
