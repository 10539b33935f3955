"""The performance summary of an initial and an optimal design: the ranges and P of each
design, from one compiled model for both."""

import numpy as np

from ttpjax.design.summary import performance_summary
from ttpjax.performance import range_at_probability
from ttpjax.scenarios import build, load_config


def test_initial_and_optimal_designs_share_one_model_and_keep_their_own_ranges(
        monkeypatch):
    """A start at boost gain 1 (its own structure drops the boost and the peak search) and
    an optimum at gain 3 are evaluated with one structure: the range-independent terms are
    traced once, and each design's R50, R80, R90 equal its own eager range search's."""
    import ttpjax.performance as performance
    from ttpjax._dispatch import flat_jit

    traced = []
    terms = performance._range_independent_terms.__wrapped__

    def counted(*a):
        traced.append(1)
        return terms(*a)

    c0 = load_config("exp25-mwir")
    assert c0["imager"]["boost_gain"] == 1.0
    c1 = {**c0, "imager": {**c0["imager"], "boost_gain": 3.0}}
    # a jit of its own: no program of another test is found
    monkeypatch.setattr(performance, "_range_independent_terms", flat_jit(counted))
    out = performance_summary(c0, c1, "range@0.5", ranges_km=np.linspace(0.5, 8.0, 16))
    assert len(traced) == 1
    for config, key in ((c0, "range_km_initial"), (c1, "range_km_optimal")):
        sc = build(config)
        for p in (0.5, 0.8, 0.9):
            r, ok = range_at_probability(sc.imager, sc.target, sc.task, p,
                                         atmosphere=sc.atmosphere, enhancement=sc.enhancement)
            assert bool(ok)
            np.testing.assert_allclose(out[key][f"{p:g}"], float(r), rtol=1e-12)
    curve = out["curve"]
    assert np.all(np.diff(curve["initial"]) < 0) and np.all(np.diff(curve["optimal"]) < 0)


def test_a_problems_structure_serves_designs_not_yet_known(monkeypatch):
    """With the structure of a design problem whose boost gain is free (a superset of
    each design's), the start's task ranges computed first and the summary of start and
    optimum after it share their compiled model: one trace in all, and the same ranges."""
    import ttpjax.performance as performance
    from ttpjax._dispatch import flat_jit
    from ttpjax.design import Problem
    from ttpjax.design.summary import ranges_at

    c0 = load_config("exp25-mwir")
    c1 = {**c0, "imager": {**c0["imager"], "boost_gain": 3.0}}
    structure = Problem(c0, "range@0.5", ["imager.boost_gain"]).spec.structure
    traced = []
    terms = performance._range_independent_terms.__wrapped__

    def counted(*a):
        traced.append(1)
        return terms(*a)

    monkeypatch.setattr(performance, "_range_independent_terms", flat_jit(counted))
    early = ranges_at(c0, structure=structure)
    out = performance_summary(c0, c1, "range@0.5", ranges_km=np.linspace(0.5, 8.0, 16),
                              structure=structure)
    assert len(traced) == 1
    assert out["range_km_initial"] == early
    sc = build(c1)
    r, ok = range_at_probability(sc.imager, sc.target, sc.task, 0.5,
                                 atmosphere=sc.atmosphere, enhancement=sc.enhancement)
    np.testing.assert_allclose(out["range_km_optimal"]["0.5"], float(r), rtol=1e-12)
