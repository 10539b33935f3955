"""``ttpjax pareto``: input errors before any search (one ``error:`` line, status 2), and the
CLI's plumbing with ttpjax.pareto replaced by a fake (the table, --json keys, --csv and
--out files)."""

import csv
import json

import numpy as np
import pytest

from ttpjax import cli
from ttpjax.report import OUTPUT_KEYS

ARGS = ["pareto", "exp25-mwir", "--objective", "range@0.5", "--params", "imager.f_number"]


@pytest.fixture
def no_search(monkeypatch):
    """Any search (or the problem set-up) fails the test."""
    import ttpjax.design.pareto as P

    def refuse(*a, **k):
        raise AssertionError("reached a search")

    monkeypatch.setattr(P, "solve_batch", refuse)


@pytest.mark.parametrize("extra, words", [
    (["--versus", "min_fov:1:3:4"], ["'min_fov'", "did you mean 'min_fov_deg'"]),
    (["--versus", "min_fov_deg:1:3:1"], ["min_fov_deg:1:3:1", "NUM an integer from 2"]),
    (["--versus", "min_fov_deg:1:3"], ["NAME:START:STOP:NUM"]),
    (["--versus", "min_fov_deg:10:190:3"], ["constraints.min_fov_h_deg", "190"]),
    (["--versus", "max_aperture_mm:0:50:3"], ["constraints.max_aperture_mm", "0"]),
    (["--versus", "min_fov_deg:1:3:3", "--min-fov-deg", "2"], ["cannot also be given"]),
    (["--versus", "min_fov_deg:1:3:3", "--csv", "front.txt"], ["--csv", ".csv"]),
    (["--versus", "min_fov_deg:10:20:2"], ["every limit", "minimum field of view"]),
])
def test_pareto_errors(extra, words, no_search, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(ARGS + extra) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1, err
    for w in words:
        assert w in err, err
    assert list(tmp_path.iterdir()) == []


def _fake_front():
    """A real ParetoResult of two hand-made points (nothing to compute)."""
    from ttpjax.design import STATUS, OptimizeResult
    from ttpjax.design.pareto import ParetoResult

    def point(f_number, value):
        return OptimizeResult(
            initial={"imager.f_number": 2.0}, optimal={"imager.f_number": f_number},
            value_initial=5.0, value_optimal=value, iterations=7, converged=True,
            solver="lbfgsb", grad_norm=1e-8, history=np.array([5.0, value]),
            iterates={"imager.f_number": np.array([2.0, f_number])}, objective="range@0.5",
            unit="km", units={"imager.f_number": ""}, bounds={"imager.f_number": (1.0, 6.0)},
            status=STATUS[1], constraints={"minimum field of view (h)": 0.0})

    return ParetoResult(
        versus="min_fov_deg", key="min_fov_h_deg", unit="deg",
        label="minimum horizontal field of view (deg)", tighter=1, objective="range@0.5",
        objective_unit="km", solver="lbfgsb", limits=np.array([1.0, 3.0]),
        points=[point(2.5, 6.0), point(1.5, 4.0)], value=np.array([6.0, 4.0]),
        feasible=np.array([True, True]), active=np.array([False, True]),
        converged=np.array([True, True]), g=np.array([0.2, 0.0]),
        shadow_price=np.array([0.0, -1.1]), slope=np.array([-1.0, -1.0]),
        warm=np.array([-1, 0]), evaluations=40, scenario="exp25-mwir",
        param_labels={"imager.f_number": "F-number"})


def test_pareto_plumbing(monkeypatch, capsys, tmp_path):
    """Arguments reach ttpjax.pareto; --json prints the documented keys; --out gets the
    CSV, the figure and the JSON; --csv a CSV with one row per limit."""
    import ttpjax.design.pareto as P

    calls = []

    def fake(cfg, objective, params, versus, values, *, out=None, stem="pareto", **kw):
        calls.append((cfg["name"], objective, list(params), versus, values, kw["max_steps"]))
        front = _fake_front()
        if out is not None:
            front.save(out, stem)
        return front

    monkeypatch.setattr(P, "pareto", fake)
    monkeypatch.chdir(tmp_path)
    argv = ARGS + ["--versus", "min_fov_deg:1:3:2", "--max-steps", "30", "--out", "res",
                   "--csv", "f.csv", "--json"]
    assert cli.main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert calls == [("exp25-mwir", "range@0.5", ["imager.f_number"], "min_fov_deg",
                      [1.0, 3.0], 30)]
    assert set(out) == set(OUTPUT_KEYS["pareto"])
    assert [p["limit"] for p in out["points"]] == [1.0, 3.0]
    assert out["points"][1]["warm_start_from"] == 0 and out["points"][0]["warm_start_from"] \
        is None
    assert sorted(p.name for p in (tmp_path / "res").iterdir()) == [
        "exp25-mwir-front.csv", "exp25-mwir-front.json", "exp25-mwir-front.png"]
    with (tmp_path / "f.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["limit"]) for r in rows] == [1.0, 3.0]
    assert rows[1]["active"] == "True" and float(rows[1]["imager.f_number"]) == 1.5
    assert cli.main(ARGS + ["--versus", "min_fov_deg:1:3:2", "--csv", "f.csv"]) == 0
    text = capsys.readouterr().out
    assert "Pareto front of range@0.5" in text and "wrote f.csv" in text
