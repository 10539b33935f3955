"""Task performance of designs for reports: ranges at P, P against range, the task's label.

What :meth:`ttpjax.design.search.result.OptimizeResult.summarize` reports of the initial and optimal
designs, computed from validated configs: the range (km) at P = 0.5, 0.8, 0.9 by
:func:`ttpjax.performance.range_at_probability` (the same root finder as the ``range@p``
objectives, so the initial R50 equals a ``range@0.5`` objective's initial value), and P
(model probability, chance removed) on a list of ranges, evaluated by the eager
:func:`ttpjax.evaluate` in chunks of :data:`RANGE_CHUNK` ranges, the width of the range
search's scan, so that the curve reuses the executable the range search has compiled for
the same design structure; the designs of one report (initial and optimal) are given one
structure (:func:`ttpjax.performance.with_common_structure`), so that they share their
executables (the problem's structure when the search gives it). The tables and figures are
made from these numbers by :mod:`ttpjax.report` and :mod:`ttpjax.plots`.
"""

from __future__ import annotations

import equinox as eqx
import numpy as np

from .._batching import map_chunks
from ..performance import RANGE_SCAN, arrayify, range_at_probability, with_common_structure
from ..scenarios import build, evaluate
from .arrays import plain_config
from .objectives import parse_objective

__all__ = ["CURVE_POINTS", "PROBABILITIES", "RANGE_CHUNK", "performance_summary",
           "probability_at", "probability_curves", "ranges_at", "task_label"]

PROBABILITIES = (0.5, 0.8, 0.9)  # the task ranges reported by OptimizeResult.summarize
CURVE_POINTS = 64  # default P-vs-range ranges
RANGE_CHUNK = RANGE_SCAN  # ranges per eager evaluate (the range search's scan width)


def _probability_at(sc, ranges):
    """P (model probability, chance removed) of a built, arrayified scenario at ``ranges``
    (eager: one executable per design structure and number of ranges, shared with the
    range search's scan)."""
    return evaluate(eqx.tree_at(lambda s: s.range_km, sc, ranges)).probability


def _scenarios(configs, task=None, structure=None) -> list:
    """The scenarios of configs, built and arrayified, for ``task`` (a :class:`ttpjax.Task`)
    or their own, their imagers given one structure (``structure``, or theirs in common:
    :func:`ttpjax.performance.with_common_structure`): the eager models of all of them
    compile once."""
    scs = [build(plain_config(c)) for c in configs]
    if task is not None:
        scs = [eqx.tree_at(lambda s: s.task, sc, task) for sc in scs]
    imagers = with_common_structure([sc.imager for sc in scs], structure)
    return [arrayify(eqx.tree_at(lambda s: s.imager, sc, im)) for sc, im in zip(scs, imagers)]


def _probabilities(sc, ranges_km) -> np.ndarray:
    ranges = np.atleast_1d(np.asarray(ranges_km, float))
    if ranges.size == 0:
        return np.zeros(0)
    return map_chunks(lambda r: _probability_at(sc, r), [ranges], RANGE_CHUNK)


def _ranges(sc, probabilities) -> dict:
    kw = dict(atmosphere=sc.atmosphere, enhancement=sc.enhancement)
    out = {}
    for p in probabilities:
        r, ok = range_at_probability(sc.imager, sc.target, sc.task, p, **kw)
        out[f"{p:g}"] = float(r) if bool(ok) else None
    return out


def probability_at(config, ranges_km, task=None) -> np.ndarray:
    """P (chance removed) of a config's design at ``ranges_km`` (km), for its task or
    ``task`` (a :class:`ttpjax.Task`); a float array like ``ranges_km`` (1-D)."""
    return _probabilities(_scenarios([config], task)[0], ranges_km)


def ranges_at(config, probabilities=PROBABILITIES, structure=None) -> dict:
    """{"0.5": range km at P = 0.5 or None, ...}: None where P does not fall to p within
    0.01-100 km (:func:`ttpjax.performance.range_at_probability`, chance removed);
    ``structure``: the System structure to evaluate with (default the design's own; see
    :func:`ttpjax.performance.with_common_structure`)."""
    return _ranges(_scenarios([config], structure=structure)[0], probabilities)


def task_label(config) -> str:
    """The task of a config as text: "identify-12-target (V50 23.3 cycles)"."""
    t = config.get("task", {})
    if "preset" in t:
        return f"{t['preset']} (V50 {build(plain_config(config)).task.v50:g} cycles)"
    return f"V50 {t.get('v50', float('nan')):g} cycles"


def probability_curves(configs: dict, ranges_km=None, task=None) -> dict:
    """{label: (ranges km, P)} for configs {label: validated config}, on ``ranges_km``
    (default: the first config's ranges), one compiled model for configs of one structure:
    the curves :func:`ttpjax.plots.probability_figure` draws."""
    first = next(iter(configs.values()))
    if ranges_km is None:
        ranges_km = build(plain_config(first)).range_km
    r = np.asarray(ranges_km, float)
    scs = _scenarios(configs.values(), task)
    return {label: (r, _probabilities(sc, r)) for label, sc in zip(configs, scs)}


def performance_summary(config0, config1, objective, ranges_km=None, structure=None) -> dict:
    """Task performance of an initial and an optimal design (see
    :meth:`ttpjax.design.search.result.OptimizeResult.summarize` for the keys), both
    evaluated with ``structure`` (their design problem's, so that the start's models can
    be compiled before the optimum is known) or, by default, the structure they have in
    common (:func:`ttpjax.performance.with_common_structure`)."""
    sc0, sc1 = _scenarios([config0, config1], structure=structure)
    r0, r1 = _ranges(sc0, PROBABILITIES), _ranges(sc1, PROBABILITIES)
    terms = parse_objective(objective).terms if objective else ()
    if len(terms) == 1 and terms[0].kind == "probability" and terms[0].task is None:
        r_star, what = terms[0].a, "the objective's range"
    elif r0["0.5"] is not None:
        r_star, what = r0["0.5"], "initial range at P = 0.5"
    else:
        r_star, what = None, ""
    if ranges_km is None:
        reach = [r for r in (r0["0.5"], r1["0.5"], r_star) if r is not None]
        top = 2.0 * max(reach) if reach else 10.0
        ranges_km = np.linspace(top / CURVE_POINTS, top, CURVE_POINTS)
    ranges_km = np.asarray(ranges_km, float)
    extra = [] if r_star is None else [r_star]
    p0 = _probabilities(sc0, np.concatenate([extra, ranges_km]))
    p1 = _probabilities(sc1, np.concatenate([extra, ranges_km]))
    k = len(extra)
    return {"task": task_label(config0), "probabilities": list(PROBABILITIES),
            "range_km_initial": r0, "range_km_optimal": r1,
            "r_star_km": r_star, "r_star": what,
            "p_at_r_star": [float(p0[0]), float(p1[0])] if k else None,
            "curve": {"range_km": ranges_km.tolist(), "initial": p0[k:].tolist(),
                      "optimal": p1[k:].tolist()}}
