"""Pareto fronts: the optimum of an objective against the limit of one constraint.

``ttpjax.pareto(scenario, objective, params, versus="min_fov_deg", values=[...])``
(:func:`pareto`) maximises the objective over the free parameters once per limit of the
``versus`` constraint (a key of the ``[constraints]`` table, by the name of its command
line option: :data:`VERSUS`), in the key's unit (degrees of field of view, mm of
aperture). All the searches of the front run as one batch
(:func:`ttpjax.design.search.solve_batch`): the limit is a number of each problem, so the
whole front is one compiled, vmapped search whose augmented Lagrangian rounds run on
every point at once. A second batch then starts each point from the best feasible optimum
among itself and its neighbours (moved back into its own feasible set along the segment
to its own feasible point where needed, :func:`_into_feasible`) and each point keeps the
better of its two results.

Per point, :class:`ParetoResult` reports the limit, the optimal objective and design,
whether the swept constraint is active at the optimum (g <= :data:`ACTIVE_G`), its shadow
price d objective* / d limit (the multiplier times dg/d(limit), the envelope theorem;
none for a fixed aperture, which is a coupling, not an inequality), the front's own slope
(finite differences between neighbouring points) and the search's status. Where the
constraint is active the front is monotone: a tighter limit (:data:`TIGHTER`) cannot
give a higher optimum.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from .. import plots
from .._files import atomic_write, check_dir, check_file, make_dir
from ..params import ParameterError, check_value
from ..report import csv_text, dumps, pareto_rows, pareto_table, to_jsonable
from ..scenarios import CONSTRAINTS
from .arrays import plain_config
from .constraints import config_constraints
from .objectives import objective_label, parse_objective
from .parameters import check_params, param_label
from .problem import Problem, constraint_values, load_scenario
from .search import FEASIBLE_G, OptimizeResult, check_options, solve_batch

__all__ = ["ACTIVE_G", "MAX_POINTS", "TIGHTER", "VERSUS", "ParetoResult", "check_versus",
           "pareto", "parse_versus"]

#: ``versus`` names: the command line's constraint options without their dashes (and the
#: ``[constraints]`` keys themselves) -> the ``[constraints]`` key swept.
VERSUS = {
    "min_fov_deg": "min_fov_h_deg",
    "min_fov_h_deg": "min_fov_h_deg",
    "min_fov_v_deg": "min_fov_v_deg",
    "fixed_aperture_mm": "fixed_aperture_mm",
    "max_aperture_mm": "max_aperture_mm",
    "max_f_number": "max_f_number",
    "max_pixels": "max_pixels",
}
#: Which way a limit tightens the problem: +1 a larger limit shrinks the feasible set
#: (minimum field of view), -1 a smaller one does (maximum aperture, F#, pixels), 0 the
#: feasible sets are not nested (a fixed aperture).
TIGHTER = {"min_fov_h_deg": 1, "min_fov_v_deg": 1, "fixed_aperture_mm": 0,
           "max_aperture_mm": -1, "max_f_number": -1, "max_pixels": -1}
_WORDS = {"min_fov_h_deg": "minimum horizontal field of view",
          "min_fov_v_deg": "minimum vertical field of view",
          "fixed_aperture_mm": "aperture diameter (fixed)",
          "max_aperture_mm": "maximum aperture diameter",
          "max_f_number": "maximum F-number", "max_pixels": "maximum pixel count"}
#: The swept constraint is active at an optimum with g <= ACTIVE_G (the augmented
#: Lagrangian ends within ~3e-4 of an active constraint; g is relative to the limit).
ACTIVE_G = 1e-3
#: Points of a front at most.
MAX_POINTS = 200
_PARAMS = {p.name: p for p in CONSTRAINTS}


def check_versus(name) -> str:
    """The ``[constraints]`` key of a ``versus`` name (:data:`VERSUS`), or ParameterError
    listing the names."""
    if name not in VERSUS:
        close = difflib.get_close_matches(str(name), list(VERSUS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ParameterError(f"versus {name!r}: unknown{hint}; use one of "
                             f"{', '.join(VERSUS)}")
    return VERSUS[name]


def parse_versus(text: str) -> tuple[str, list[float]]:
    """``"min_fov_deg:10:40:16"`` -> ``("min_fov_deg", [10.0, 12.0, ..., 40.0])``: NAME
    (:data:`VERSUS`), then START:STOP:NUM, NUM limits evenly spaced from START to STOP (an
    integer from 2 to :data:`MAX_POINTS`); ParameterError naming the text otherwise."""
    name, *parts = str(text).split(":")
    allowed = (f"expected NAME:START:STOP:NUM, NAME one of {', '.join(VERSUS)} and NUM an "
               f"integer from 2 to {MAX_POINTS}")
    check_versus(name.strip())
    try:
        start, stop, num = (float(p) for p in parts)
    except ValueError:
        raise ParameterError(f"--versus {text!r}: {allowed}") from None
    if not (math.isfinite(start) and math.isfinite(stop)) or num != int(num) or \
            not 2 <= num <= MAX_POINTS or start == stop:
        raise ParameterError(f"--versus {text!r}: {allowed}, START != STOP")
    return name.strip(), np.linspace(start, stop, int(num)).tolist()


def _check_values(key, values) -> np.ndarray:
    """The limits as a sorted float array, each checked against its ``[constraints]`` key's
    domain (ParameterError naming the value and the range)."""
    try:
        arr = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ParameterError(f"values {values!r}: expected a list of numbers") from None
    if arr.size < 2 or arr.size > MAX_POINTS:
        raise ParameterError(f"values: a front needs 2 to {MAX_POINTS} limits, got {arr.size}")
    if np.unique(arr).size != arr.size:
        raise ParameterError(f"values {arr.tolist()}: a limit is repeated")
    par = _PARAMS[key]
    for v in arr:
        value = int(v) if par.kind == "int" and float(v).is_integer() else float(v)
        check_value(f"constraints.{key}", value, par)
    return np.sort(arr)


@dataclass
class ParetoResult:
    """The front of :func:`pareto` (physical values and units throughout).

    versus: the name given; key / unit / label: the swept ``[constraints]`` key, its unit
    and words for a figure; tighter: :data:`TIGHTER` of the key; objective / unit: the
    objective and its unit; limits [m]: the limits, ascending; points: one
    :class:`OptimizeResult` per limit (its ``evaluations`` count its whole batch); value
    [m]: the optimal objective; feasible / active / converged [m] bool: the optimum meets
    every constraint, the swept one is active there, the search converged; g [m]: the
    swept constraint's g at the optimum (NaN for a fixed aperture); shadow_price [m]: d
    objective* / d limit, objective units per limit unit (NaN for a fixed aperture);
    slope [m]: the front's own d value / d limit (second-order finite differences,
    :func:`numpy.gradient`); warm [m] int: the neighbour (index) whose optimum started the
    kept result's second search, -1 where the first search was kept; evaluations: model
    evaluations of both batches; scenario: its name; param_labels: {path: words with
    unit} for the figure; files: what :meth:`save` wrote.
    """

    versus: str
    key: str
    unit: str
    label: str
    tighter: int
    objective: str
    objective_unit: str
    solver: str
    limits: np.ndarray
    points: list
    value: np.ndarray
    feasible: np.ndarray
    active: np.ndarray
    converged: np.ndarray
    g: np.ndarray
    shadow_price: np.ndarray
    slope: np.ndarray
    warm: np.ndarray
    evaluations: int = 0
    scenario: str = ""
    param_labels: dict = field(default_factory=dict)
    files: list = field(default_factory=list)

    @property
    def params(self) -> list:
        return list(self.points[0].optimal)

    def designs(self) -> dict:
        """{path: optimal value at each limit}."""
        return {p: np.array([r.optimal[p] for r in self.points]) for p in self.params}

    def rows(self) -> list[dict]:
        """One dict per point (the CSV's rows, :func:`ttpjax.report.pareto_rows`)."""
        return pareto_rows(self)

    def table(self) -> str:
        """The front as a text table (:func:`ttpjax.report.pareto_table`)."""
        return pareto_table(self)

    def to_dict(self) -> dict:
        """Plain JSON-able dict (NaN/inf as None)."""
        return to_jsonable({
            "scenario": self.scenario, "objective": self.objective,
            "unit": self.objective_unit, "versus": self.versus, "key": self.key,
            "limit_unit": self.unit, "solver": self.solver, "points": self.rows(),
            "units": self.points[0].units, "bounds": self.points[0].bounds,
            "evaluations": self.evaluations, "files": [str(f) for f in self.files]})

    def figure(self, title=""):
        """The front's figure (:func:`ttpjax.plots.pareto_figure`)."""
        return plots.pareto_figure(
            self.limits, self.value, active=self.active, feasible=self.feasible,
            designs=self.designs(), bounds=self.points[0].bounds,
            xlabel=self.label, ylabel=objective_label(self.objective, self.objective_unit),
            labels=self.param_labels, units=self.points[0].units,
            title=title or self.scenario)

    def plot(self, path, title=""):
        """Write the figure to ``path`` (.png or .pdf); returns the path."""
        path = check_file(path, (".png", ".pdf"), key="plot")
        plots.save(self.figure(title), path)
        return path

    def write_csv(self, path):
        """Write the front's rows to ``path`` (.csv), whole or not at all; returns it."""
        path = check_file(path, (".csv",), key="csv")
        text = csv_text(self.rows())
        atomic_write(path, lambda tmp: Path(tmp).write_text(text))
        return path

    def save(self, out, stem="pareto") -> list:
        """Write ``{stem}-front.csv``, ``{stem}-front.png`` and ``{stem}-front.json`` to the
        folder ``out`` (created); returns the paths (also kept in ``files``)."""
        out = check_dir(out, key="out")
        make_dir(out)
        csv = self.write_csv(out / f"{stem}-front.csv")
        png = self.plot(out / f"{stem}-front.png")
        js = out / f"{stem}-front.json"
        self.files = [csv, png, js]
        text = dumps(self.to_dict(), indent=1) + "\n"
        atomic_write(js, lambda tmp: Path(tmp).write_text(text))
        return list(self.files)


def _problems(config, key, limits, objective, params, bounds, constraints, grid):
    """One :class:`Problem` per limit (the config's ``[constraints]`` key set to it), all
    with the same search bounds: the intersection of their own where those differ (a
    fixed aperture moves the focal length, so the valid F# range)."""

    def build(b):
        out = []
        for v in limits:
            v = int(v) if _PARAMS[key].kind == "int" else float(v)
            cfg = load_scenario(config, [(f"constraints.{key}", v)])
            out.append(Problem(cfg, objective, params, bounds=b, constraints=constraints,
                               grid=grid, check=False))
        return out

    problems = build(bounds)
    boxes = {tuple((p.low, p.high) for p in q.params) for q in problems}
    if len(boxes) > 1:
        lows = np.max([[lo for lo, _ in b] for b in boxes], axis=0)
        highs = np.min([[hi for _, hi in b] for b in boxes], axis=0)
        common = {}
        for i, path in enumerate(problems[0].paths):
            if not lows[i] < highs[i]:
                raise ParameterError(f"{path}: no search bounds are valid at every limit of "
                                     f"{key} ({limits[0]:g} to {limits[-1]:g}); narrow the "
                                     "limits or give --bound")
            common[path] = (float(lows[i]), float(highs[i]))
        problems = build(common)
    return problems


def _swept(problem, key):
    """(index among the problem's constraints or None, its name) of the swept key."""
    name = config_constraints({"constraints": {key: 1.0}})[0].name
    for i, c in enumerate(problem.spec.constraints):
        if c.name == name:
            return i, name
    return None, name


def _g(problem, theta):
    return np.asarray(constraint_values(jnp.asarray(theta, float), problem._cfg, problem.spec))


def _into_feasible(problem, w, anchor, steps=40):
    """The unit-box point ``w`` if it meets the problem's constraints, else the point
    nearest to it on the segment from ``anchor`` (a feasible point, or None: ``w`` as it
    is) that does (bisection)."""
    if _g(problem, problem.from_unit(jnp.asarray(w))).min(initial=0.0) >= 0.0 or \
            anchor is None:
        return np.asarray(w)
    good, bad = 0.0, 1.0
    for _ in range(steps):
        mid = 0.5 * (good + bad)
        x = anchor + mid * (w - anchor)
        if _g(problem, problem.from_unit(jnp.asarray(x))).min(initial=0.0) >= 0.0:
            good = mid
        else:
            bad = mid
    return np.asarray(anchor + good * (w - anchor))


def _feasible(res: OptimizeResult) -> bool:
    return all(g >= -FEASIBLE_G for g in res.constraints.values()) and \
        math.isfinite(res.value_optimal)


def _warm_starts(problems, results, start_ok):
    """Per point: the start of its second search (unit box), the multipliers to start it
    with and the index of the neighbour it comes from."""
    names = [c.name for c in problems[0].spec.constraints]
    starts, mults, source = [], [], []
    for j, problem in enumerate(problems):
        near = [i for i in (j - 1, j, j + 1) if 0 <= i < len(results) and _feasible(results[i])]
        i = max(near, key=lambda i: results[i].value_optimal) if near else j
        res = results[i]
        w = np.asarray(problem.to_unit(jnp.asarray([res.optimal[p] for p in problem.paths])))
        own = results[j]
        if _feasible(own):
            anchor = np.asarray(problem.to_unit(jnp.asarray([own.optimal[p]
                                                             for p in problem.paths])))
        elif start_ok[j]:
            anchor = np.asarray(problem.to_unit(jnp.asarray(problem.start, float)))
        else:
            anchor = None
        starts.append(_into_feasible(problem, w, anchor))
        mults.append([res.multipliers.get(n, 0.0) for n in names])
        source.append(i)
    return np.stack(starts)[:, None, :], np.asarray(mults, float)[:, None, :], source


def pareto(scenario, objective, params, versus, values, *, solver="lbfgsb", bounds=None,
           constraints=None, multistart=0, max_steps=100, tol=1e-6, seed=0, grid=None,
           outer_rounds=None, rho=100.0, overrides=None, warm_start=True, out=None,
           stem="pareto", verbose=False) -> ParetoResult:
    """The front of the optimal ``objective`` against the limit of one constraint
    (``ttpjax.pareto``).

    scenario, objective, params: as for :func:`ttpjax.optimize`. versus: the swept
    constraint, a name of :data:`VERSUS` (``"min_fov_deg"``: minimum horizontal field of
    view, deg; ``"fixed_aperture_mm"``, ``"max_aperture_mm"``: mm; ``"max_f_number"``;
    ``"max_pixels"``). values: its limits (2 to :data:`MAX_POINTS`, in the key's unit,
    each inside the key's domain, see docs/scenarios.md; the front lists them ascending);
    the scenario's own value of that key, if any, is replaced. solver, bounds,
    constraints, multistart, max_steps, tol, seed, grid, outer_rounds, rho, overrides: as
    for :func:`ttpjax.optimize`, applied at every point.
    warm_start: run the second batch from the neighbours' optima. out: a folder for the
    CSV, the figure and the JSON (:meth:`ParetoResult.save`, names ``{stem}-front.*``).
    verbose: print the front's table and the files written.

    Every input is checked before anything is compiled (ParameterError naming it); a
    starting design that violates the constraints at every limit raises ValueError.
    Returns a :class:`ParetoResult`.
    """
    key = check_versus(versus)
    check_options(solver, max_steps, multistart, tol, bounds)
    limits = _check_values(key, values)
    parse_objective(objective)
    if out is not None:
        out = check_dir(out, key="out")
    config = load_scenario(scenario, overrides)
    params = check_params(config, params)
    problems = _problems(config, key, limits, objective, params, bounds, constraints, grid)
    index, name = _swept(problems[0], key)
    start_g = [_g(p, p.start) for p in problems]
    start_ok = [g.min(initial=0.0) >= 0.0 for g in start_g]
    if not any(start_ok):
        worst = int(np.argmax([g.min(initial=0.0) for g in start_g]))
        bad = [f"{c.name} ({c.describe}): g = {v:.4g}" for c, v in
               zip(problems[worst].spec.constraints, start_g[worst]) if v < 0.0]
        raise ValueError(f"the starting design violates the constraints at every limit of "
                         f"{versus} ({limits[0]:g} to {limits[-1]:g} {_PARAMS[key].unit}), "
                         f"e.g. at {limits[worst]:g}: {'; '.join(bad)}; start from a design "
                         "that meets them at one limit at least (--set)")
    kw = dict(multistart=int(multistart), seed=seed, outer_rounds=outer_rounds, rho=rho,
              verbose=verbose)
    results = solve_batch(problems, solver, int(max_steps), float(tol), **kw)
    evaluations = results[0].evaluations
    warm = np.full(len(problems), -1)
    if warm_start:
        starts, mults, source = _warm_starts(problems, results, start_ok)
        kw["multistart"] = 0
        second = solve_batch(problems, solver, int(max_steps), float(tol), starts=starts,
                             multipliers=mults, **kw)
        evaluations += second[0].evaluations
        for j, res in enumerate(second):
            first_ok, ok = _feasible(results[j]), _feasible(res)
            if ok and (not first_ok or res.value_optimal > results[j].value_optimal):
                results[j] = res  # its initial design is the problem's start, as before
                warm[j] = source[j]
    value = np.array([r.value_optimal for r in results])
    g = np.array([r.constraints[name] if index is not None else math.nan for r in results])
    active = (g <= ACTIVE_G) if index is not None else np.ones(len(results), bool)
    price = np.array([r.shadow_prices[name]["value"] if index is not None and
                      r.shadow_prices.get(name) else math.nan for r in results])
    unit = _PARAMS[key].unit
    cfg = plain_config(config)
    res = ParetoResult(
        versus=versus, key=key, unit=unit,
        label=f"{_WORDS[key]} ({unit})" if unit else _WORDS[key], tighter=TIGHTER[key],
        objective=problems[0].objective.text, objective_unit=problems[0].objective.unit,
        solver=solver, limits=limits, points=results, value=value,
        feasible=np.array([_feasible(r) for r in results]), active=active,
        converged=np.array([r.converged for r in results]), g=g, shadow_price=price,
        slope=np.gradient(value, limits), warm=warm, evaluations=int(evaluations),
        scenario=config.get("name", ""),
        param_labels={p: param_label(cfg, p) for p in problems[0].paths})
    for r in results:
        r.scenario = res.scenario
    if out is not None:
        res.save(out, stem)
    if verbose:
        print(res.table())
        for f in res.files:
            print(f"wrote {f}")
    return res

