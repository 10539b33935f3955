"""The task's metric direction: geometric sqrt(TTP_H TTP_V) (Eq 6.10) or horizontal TTP_H
(Eq D.23), through every entry point, the numpy reference path and the scenario files."""

import numpy as np
import pytest

import ttpjax
import ttpjax.reference.model as ref
from ttpjax import scenarios
from ttpjax.design.numpy_reference import reference_inputs
from ttpjax.design.objectives import parse_objective, term_task
from ttpjax.params import ParameterError

RANGES = np.array([0.5, 1.0, 2.0, 4.0])


@pytest.fixture(scope="module")
def both():
    """report-4.5 evaluated with each direction (and its reference inputs)."""
    out = {}
    for d in ("geometric", "horizontal"):
        sc = scenarios.load("report-4.5", [f"task.direction='{d}'"])
        out[d] = sc, ttpjax.evaluate(sc.imager, sc.target, sc.task, RANGES,
                                     atmosphere=sc.atmosphere, enhancement=sc.enhancement)
    return out


def test_default_is_geometric():
    assert ttpjax.Task(20.0).direction == "geometric"
    assert ttpjax.Task.preset("identify-12-target").direction == "geometric"
    assert scenarios.load("report-4.5").task.direction == "geometric"
    assert scenarios.load("lrg-speckle").task.direction == "horizontal"  # Eq D.23


@pytest.mark.slow  # compiles the model once per direction
def test_direction_combines_the_same_two_metrics(both):
    (sc, geo), (_, hor) = both["geometric"], both["horizontal"]
    # the two directions' metrics do not depend on the choice
    np.testing.assert_array_equal(np.asarray(geo.ttp_h), np.asarray(hor.ttp_h))
    np.testing.assert_array_equal(np.asarray(geo.ttp_v), np.asarray(hor.ttp_v))
    np.testing.assert_allclose(np.asarray(geo.ttp),
                               np.sqrt(np.asarray(geo.ttp_h) * np.asarray(geo.ttp_v)), rtol=1e-15)
    np.testing.assert_array_equal(np.asarray(hor.ttp), np.asarray(hor.ttp_h))
    size = float(sc.target.size_m)
    np.testing.assert_allclose(np.asarray(hor.n_resolved), size * np.asarray(hor.ttp_h) / RANGES,
                               rtol=1e-15)


@pytest.mark.slow  # compiles the model once per direction
def test_horizontal_matches_reference_path(both):
    """N_resolved, N_J and P of the horizontal direction against ttpjax.reference (adaptive
    quadrature; tolerances of tests/reference/test_parity.py's registry)."""
    sc, perf = both["horizontal"]
    spec, target, atm, enh, task = reference_inputs(sc)
    assert task["direction"] == "horizontal"
    r = ref.performance(spec, target, atm, enh, task, RANGES)
    np.testing.assert_allclose(np.asarray(perf.n_resolved), r["n_resolved"], rtol=5e-5)
    np.testing.assert_allclose(np.asarray(perf.n_johnson), r["n_johnson"], rtol=1e-4)
    np.testing.assert_allclose(np.asarray(perf.probability), r["probability"], atol=2e-5)
    # the reference's Johnson metric follows the direction too: F_J,H alone
    sysm = ref.ReferenceSystem(spec)
    c = r["contrast"][1]
    assert r["n_johnson"][1] == pytest.approx(
        float(sc.target.size_m) * sysm.johnson_h(c) / RANGES[1], rel=1e-12)


@pytest.mark.slow  # compiles the model once per direction
def test_range_at_probability_follows_direction(both):
    for d in ("geometric", "horizontal"):
        sc, _ = both[d]
        kw = dict(atmosphere=sc.atmosphere, enhancement=sc.enhancement)
        r, ok = ttpjax.range_at_probability(sc.imager, sc.target, sc.task, 0.5, **kw)
        assert bool(ok)
        p = ttpjax.probability(sc.imager, sc.target, sc.task, np.array([float(r)]), **kw)
        assert float(p[0]) == pytest.approx(0.5, abs=1e-10), d


def test_objective_terms_keep_the_direction():
    default = ttpjax.Task(20.0, direction="horizontal")
    for text in ("probability@1[v50=12]", "probability@1[identify]", "probability@1"):
        assert term_task(parse_objective(text).terms[0], default).direction == "horizontal"


def test_unknown_direction_is_refused():
    with pytest.raises(ParameterError, match=r"Task\.direction.*'geometric', 'horizontal'"):
        ttpjax.Task(20.0, direction="vertical")
    with pytest.raises(ParameterError, match=r"task\.direction"):
        scenarios.load("report-4.5", ["task.direction='diagonal'"])
    with pytest.raises(ValueError, match="direction 'vertical'"):
        ref.directional(1.0, 2.0, "vertical")
    with pytest.raises(ValueError, match="direction 'vertical'"):
        ref.performance(ref.report_4_5_spec(), {"size_m": 2.0, "contrast": 0.5}, None, None,
                        {"v50": 20.0, "direction": "vertical"}, [1.0])
    with pytest.raises(ValueError, match="direction 'vertical'"):
        ttpjax.performance.directional(1.0, 2.0, "vertical")
    assert ref.directional(4.0, 9.0) == pytest.approx(6.0)
    assert ref.directional(4.0, 9.0, "horizontal") == 4.0
