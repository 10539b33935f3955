"""Write ``golden_values.json``: every embedded scenario's model outputs, made once.

The table pins the numbers of the model as it stood at the commit named in the file
(``commit``), so that a change of the layers above the physics can be shown not to move
them (``tests/test_golden_values.py``). Regenerate only for a change that is meant to
move numbers, and say why in that commit.

    python tests/data/make_golden_values.py
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np

import ttpjax
from ttpjax import scenarios

#: Per-range outputs kept for every scenario (at its own ranges).
OUTPUTS = ("probability", "probability_measured", "ttp_h", "ttp_v", "n_resolved", "n_sampled",
           "srr_h", "srr_v")
#: Probabilities whose range (km) is kept (the root of P(R) = p, chance removed).
PROBABILITIES = (0.5, 0.8, 0.9)
#: Overrides that keep a scenario's row at the configuration the table was made with.
#: lrg-speckle takes Appendix D's horizontal metric (Eq D.23, task.direction =
#: "horizontal"); its row holds the geometric-mean metric of Eq 6.10, the tasks' default
#: direction, which the scenario still computes with this override.
AS_STORED = {"lrg-speckle": ["task.direction='geometric'"]}


def golden_values() -> dict:
    table = {}
    for name in scenarios.available():
        sc = scenarios.load(name, AS_STORED.get(name, []))
        perf = scenarios.evaluate(sc)
        row = {"range_km": np.asarray(sc.range_km).tolist()}
        row.update({k: np.asarray(getattr(perf, k)).tolist() for k in OUTPUTS})
        ranges = {}
        for p in PROBABILITIES:
            r, ok = ttpjax.range_at_probability(sc.imager, sc.target, sc.task, p,
                                                atmosphere=sc.atmosphere,
                                                enhancement=sc.enhancement)
            ranges[f"{p:g}"] = float(r) if bool(ok) else None
        row["range_at_probability_km"] = ranges
        table[name] = row
    return table


def main():
    here = Path(__file__).parent
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                            cwd=here, check=True).stdout.strip()
    out = {"commit": commit, "outputs": list(OUTPUTS), "scenarios": golden_values()}
    (here / "golden_values.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
