"""Every embedded scenario's P, TTP, SRR, N and R(P) against a stored table.

``tests/data/golden_values.json`` was made once by ``tests/data/make_golden_values.py`` at
the commit it names; the layers above the physics (entry points, sweeps, searches, CLI)
must not move these numbers. A change that is meant to move them regenerates the table
and says why in its commit.
"""

import json
from pathlib import Path

import numpy as np
import pytest

import ttpjax
from tests.data.make_golden_values import AS_STORED  # lrg-speckle: the geometric metric
from ttpjax import scenarios

GOLDEN = json.loads((Path(__file__).parent / "data" / "golden_values.json").read_text())
RTOL = 1e-10


# the generic front end and two thermal scenarios by default; every scenario with
# make test-slow
DEFAULT = {"report-4.5", "exp25-mwir", "lwir-staring"}
NAMES = [n if n in DEFAULT else pytest.param(n, marks=pytest.mark.slow)
         for n in sorted(GOLDEN["scenarios"])]


@pytest.mark.parametrize("name", NAMES)
def test_scenario_matches_golden_table(name):
    row = GOLDEN["scenarios"][name]
    sc = scenarios.load(name, AS_STORED.get(name, []))
    np.testing.assert_allclose(np.asarray(sc.range_km), row["range_km"], rtol=0, atol=0)
    perf = scenarios.evaluate(sc)
    for key in GOLDEN["outputs"]:
        np.testing.assert_allclose(np.asarray(getattr(perf, key)), row[key], rtol=RTOL,
                                   atol=1e-300, err_msg=f"{name}: {key}")
    for p, expected in row["range_at_probability_km"].items():
        r, ok = ttpjax.range_at_probability(sc.imager, sc.target, sc.task, float(p),
                                            atmosphere=sc.atmosphere,
                                            enhancement=sc.enhancement)
        assert bool(ok) == (expected is not None), f"{name}: R({p}) bracketed"
        if expected is not None:
            np.testing.assert_allclose(float(r), expected, rtol=RTOL, err_msg=f"{name}: R({p})")
