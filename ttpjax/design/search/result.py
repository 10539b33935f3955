"""The result of a design search: the optimal design, the objective before and after, the
convergence record, and the task performance of both designs (physical units throughout).

Tables and JSON are made by :mod:`ttpjax.report`, figures by :mod:`ttpjax.plots`, from the
numbers the result holds; :meth:`OptimizeResult.summarize` computes the task performance
(:mod:`ttpjax.design.summary`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ... import plots
from ..._files import atomic_write, check_dir, make_dir
from ...report import dumps, optimize_table, to_jsonable
from ..arrays import plain_config
from ..objectives import objective_label
from ..parameters import param_label
from ..summary import performance_summary

__all__ = ["OptimizeResult"]


@dataclass
class OptimizeResult:
    """Result of :func:`optimize` (physical values and units throughout).

    initial / optimal: {path: value} (the optimal physical design); value_initial /
    value_optimal: the objective (P, or km for range objectives); iterations; converged
    (a convergence test passed) and status (which one, or "max_steps reached", see
    :data:`ttpjax.design.search.STATUS`); solver; grad_norm: norm of the projected gradient of
    the normalised objective on the unit box at the optimum; history: objective (physical
    units) per iteration; iterates: {path: physical value per iteration}, the design at
    each entry of ``history`` (the last one is ``optimal``);
    evaluations: objective+gradient evaluations; starts: per-start optimal values and
    designs (multistart); spread: min/max/std of the optimal objective over starts;
    constraints: {name: g} at the optimum (>= 0 feasible); multipliers: {name: the
    augmented Lagrangian's multiplier, objective units per unit of g}; shadow_prices:
    {name: {"value", "unit"}}, d objective* / d limit (e.g. km of R50 per degree of
    minimum field of view; 0 when not active, None without a limit); config_initial /
    config: the whole validated scenario config at the start and at the optimum;
    structure: the problem's System structure (:func:`ttpjax.design.design_structure`, or
    None), which :meth:`summarize` evaluates both designs with; summary: the task
    performance before/after (:meth:`summarize`); files: what ``out=`` wrote.
    """

    initial: dict
    optimal: dict
    value_initial: float
    value_optimal: float
    iterations: int
    converged: bool
    solver: str
    grad_norm: float
    history: np.ndarray
    iterates: dict = field(default_factory=dict)
    objective: str = ""
    unit: str = ""
    units: dict = field(default_factory=dict)
    bounds: dict = field(default_factory=dict)
    evaluations: int = 0
    starts: list = field(default_factory=list)
    spread: dict = field(default_factory=dict)
    constraints: dict = field(default_factory=dict)
    multipliers: dict = field(default_factory=dict)
    shadow_prices: dict = field(default_factory=dict)
    config: dict = field(default_factory=dict)
    config_initial: dict = field(default_factory=dict)
    status: str = ""
    scenario: str = ""
    structure: tuple | None = None
    summary: dict = field(default_factory=dict)
    files: list = field(default_factory=list)

    def summarize(self, ranges_km=None) -> dict:
        """Task performance of the initial and optimal designs (cached in ``summary``).

        Keys: ``task`` (label), ``probabilities`` (0.5, 0.8, 0.9), ``range_km_initial`` /
        ``range_km_optimal`` ({"0.5": km or None when not crossed in 0.01-100 km}),
        ``r_star_km`` and ``r_star`` (what it is: the objective's range for a
        ``probability@R`` objective, else the initial range at P = 0.5), ``p_at_r_star``
        ([initial, optimal]), ``curve`` ({"range_km", "initial", "optimal"}: P vs range,
        ``ranges_km`` or 64 ranges up to twice the longer R50). P is the model
        probability (chance removed), as in the objectives; the ranges come from
        :func:`ttpjax.performance.range_at_probability`, as ``range@p`` objectives do.
        """
        if not self.summary or ranges_km is not None:
            self.summary = performance_summary(self.config_initial or self.config, self.config,
                                               self.objective, ranges_km,
                                               structure=self.structure)
        return self.summary

    def table(self) -> str:
        """Before/after table: parameters (units, bounds), objective, task performance
        (:func:`ttpjax.report.optimize_table`)."""
        return optimize_table(self)

    def to_dict(self) -> dict:
        """Plain JSON-able dict (NaN/inf as None); the full configs are left out."""
        keys = ("scenario", "objective", "unit", "solver", "initial", "optimal",
                "value_initial", "value_optimal", "iterations", "converged", "status",
                "grad_norm", "evaluations", "history", "iterates", "units", "bounds",
                "constraints", "multipliers", "shadow_prices", "spread",
                "starts", "summary", "files")
        return to_jsonable({k: getattr(self, k) for k in keys})

    def save(self, out, stem="optimize", ranges_km=None) -> list:
        """Write ``{stem}-convergence.png``, ``{stem}-p-vs-range.png`` and
        ``{stem}-result.json`` to the folder ``out`` (created), each file whole or not at
        all (:func:`ttpjax._files.atomic_write`); returns the paths (also kept in
        ``files``). An unwritable ``out`` raises ParameterError before anything is
        computed."""
        out = check_dir(out, key="out")
        if not self.summary or ranges_km is not None:
            self.summarize(ranges_km)
        make_dir(out)
        conv = self.plot_convergence(out / f"{stem}-convergence.png",
                                     f"{self.scenario}: {self.objective}".strip(": "))
        pvr = out / f"{stem}-p-vs-range.png"
        plots.save(self.probability_figure(), pvr)
        js = out / f"{stem}-result.json"
        self.files = [conv, pvr, js]
        text = dumps(self.to_dict(), indent=1) + "\n"
        atomic_write(js, lambda tmp: Path(tmp).write_text(text))
        return list(self.files)

    def probability_figure(self, labels=("initial", "optimal")):
        """P (chance removed) against range of the initial and optimal designs (the
        :meth:`summarize` curves, made if needed), each R50 marked by a dotted line;
        ``labels``: the two curves' legend labels."""
        s = self.summarize()
        c = s["curve"]
        r = np.asarray(c["range_km"])
        first, last = labels
        return plots.probability_figure(
            {first: (r, np.asarray(c["initial"])), last: (r, np.asarray(c["optimal"]))},
            task=s["task"], title=self.scenario, ylabel="P (chance removed)",
            marks={first: s["range_km_initial"].get("0.5"),
                   last: s["range_km_optimal"].get("0.5")})

    def convergence_figure(self, title=""):
        """The objective (physical units) against the iteration, and each parameter
        (normalised to its bounds) in a second panel."""
        cfg = self.config or self.config_initial
        labels = {p: param_label(cfg, p) if cfg else p for p in self.iterates}
        return plots.convergence_figure(
            self.history, title=title or self.scenario,
            ylabel=objective_label(self.objective, self.unit),
            xlabel=f"iteration ({self.solver})", iterates=self.iterates or None,
            bounds=self.bounds, labels=labels)

    def plot_convergence(self, path, title=""):
        """Write :meth:`convergence_figure` to ``path`` (.png or .pdf); returns the path."""
        plots.save(self.convergence_figure(title), path)
        return path

    def report(self, out, stem="optimize", ranges_km=None, start_config=None) -> list:
        """Save the plots and the JSON (:meth:`save`) and print the before/after table.
        Returns the files written.

        ``start_config``: the starting config, for a result made without one
        (:func:`~ttpjax.design.search.optimize` keeps it in ``config_initial``).
        """
        if start_config is not None and not self.config_initial:
            self.config_initial = plain_config(start_config)
        files = self.save(out, stem, ranges_km)
        print(self.table())
        return files

    def __str__(self):
        return self.table()
