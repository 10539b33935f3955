"""Gradient-based design searches: one entry point, two solver families, a grid search.

``ttpjax.optimize(scenario, objective, params, solver=...)`` (:func:`optimize`) maximises
an objective of :mod:`ttpjax.design` over free physical parameters of a scenario (an
embedded name, a TOML path or a config dict) and returns an :class:`OptimizeResult`: the
optimal physical design, the objective before/after (P, or km for range objectives), the
projected-gradient norm, iterations, convergence status and history. ``verbose=True``
prints the before/after table, ``out=DIR`` writes the convergence and P-vs-range plots and
a JSON of the result.

Solvers (:data:`SOLVERS`), one module per family:

* :mod:`~ttpjax.design.search._jaxopt`: ``"lbfgsb"`` (jaxopt LBFGSB) and
  ``"projected-gradient"`` (jaxopt ProjectedGradient) on the unit box w in [0, 1]^n
  (log-scaled for positive parameters);
* :mod:`~ttpjax.design.search._optimistix`: ``"bfgs"`` and ``"lbfgs"`` (optimistix) on
  u = logit(w), with a step length that can grow and steps capped in u.

Every solver stops on the same tests (:data:`STATUS`, :mod:`~ttpjax.design.search._common`).
The whole search (all starts, vmapped) is one ``eqx.filter_jit`` call, compiled once per
problem *structure*: the config's numbers, the numbers of the couplings, constraints and
penalties (``min_field_of_view(30)`` and ``min_field_of_view(35)`` are one structure, see
:class:`ttpjax.design.Spec`), the augmented Lagrangian weights and the starting points are
traced arguments. The model is reached through a host callback
(:mod:`~ttpjax.design.search._host_model`), compiled once per structure too.

Inequality constraints g(design) >= 0 (:class:`ttpjax.design.Constraint`) are handled by
an augmented Lagrangian (:mod:`~ttpjax.design.search._lagrangian`). The starting design
must satisfy every constraint (ValueError naming the violated one otherwise).

:func:`grid_search` is a dense unit-box grid through
:meth:`ttpjax.design.problem.Problem.value_batch`.
"""

from __future__ import annotations

import difflib
import math
import numbers

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..._files import check_dir
from ...params import ParameterError
from ..objectives import parse_objective
from ..parameters import check_params, unit_of
from ..problem import BATCH_CHUNK, Problem, load_scenario
from . import _host_model, _jaxopt, _lagrangian, _optimistix
from ._common import BOUND_MARGIN, STATUS, feasibility, proj_grad_norm, split, unit_value_and_grad
from ._host_model import evaluation_count
from .result import OptimizeResult

__all__ = ["FEASIBLE_G", "SOLVERS", "STATUS", "OptimizeResult", "check_options",
           "check_solver", "evaluation_count", "grid_search", "optimize", "solve_batch"]

SOLVERS = _jaxopt.SOLVERS + _optimistix.SOLVERS
#: A search's end point meets a constraint when its g >= -FEASIBLE_G (the augmented
#: Lagrangian approaches an active constraint from either side, to within ~3e-4).
FEASIBLE_G = 1e-4


def check_solver(solver) -> str:
    """The solver name, or ParameterError listing :data:`SOLVERS`."""
    if solver not in SOLVERS:
        close = difflib.get_close_matches(str(solver), SOLVERS, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ParameterError(f"solver {solver!r}: unknown{hint}; use one of "
                             f"{', '.join(SOLVERS)}")
    return solver


def check_options(solver, max_steps, multistart, tol, bounds) -> None:
    """The search options of :func:`optimize` checked (ParameterError naming the bad one)."""
    check_solver(solver)

    def integer(x):
        return isinstance(x, numbers.Integral) and not isinstance(x, bool)

    if not integer(max_steps) or max_steps < 1:
        raise ParameterError(f"max_steps={max_steps!r}: must be an integer >= 1")
    if not integer(multistart) or multistart < 0:
        raise ParameterError(f"multistart={multistart!r}: must be an integer >= 0")
    if not (isinstance(tol, numbers.Real) and math.isfinite(tol) and tol > 0):
        raise ParameterError(f"tol={tol!r}: must be a number > 0")
    for path, pair in (bounds or {}).items():
        if not (isinstance(pair, (tuple, list)) and len(pair) == 2 and all(
                isinstance(b, numbers.Real) and math.isfinite(b) for b in pair)):
            raise ParameterError(f"bounds[{path!r}] = {pair!r}: a search needs a pair of "
                                 "finite numbers (low, high)")


def optimize(scenario, objective, params, solver="lbfgsb", *, bounds=None, constraints=None,
             multistart=0, max_steps=100, tol=1e-6, seed=0, grid=None, outer_rounds=None,
             rho=100.0, overrides=None, out=None, stem="optimize", ranges_km=None,
             verbose=False) -> OptimizeResult:
    """Maximise ``objective`` over the free ``params`` of a scenario (``ttpjax.optimize``).

    scenario: an embedded scenario name (``"exp25-mwir"``), a path to a TOML file, or a
    config dict (validated here; ``overrides`` as for ``ttpjax.scenarios.load_config``).
    objective: a :func:`ttpjax.design.parse_objective` string (``"range@0.5"``,
    ``"probability@2"``, ``"mean-probability@1:3"``, weighted multi-task sums).
    params: config paths (``"imager.f_number"``, ``"imager.h_post[1].gain"``), a list or
    one comma-separated string.
    solver: one of :data:`SOLVERS` (``"lbfgsb"``, ``"projected-gradient"``, ``"bfgs"``,
    ``"lbfgs"``). bounds: {path: (low, high)} in physical units (default: start/10 ..
    10 x start inside the Param-table limits; see :func:`ttpjax.design.default_bounds`).
    constraints: couplings, inequality constraints and penalties from :mod:`ttpjax.design`
    (``fixed_aperture()``, ``min_field_of_view(...)``, ``detector_within_pitch()``,
    ``aperture_penalty(...)``).
    multistart: number of extra random starts (uniform on the unit box, ``seed``), run
    vmapped with the given start; the best feasible one is returned, the spread reported.
    max_steps: iterations per (inner) solve. tol: convergence tolerance on the normalised
    objective -objective/|objective(start)|, for every solver: the norm of its projected
    gradient on the unit box <= tol, or a relative improvement < tol over
    :data:`STALL_STEPS` steps (an optimum on a kink, or the grid's noise floor); which one
    is in ``status``.
    out: a folder; when given, the convergence and P-vs-range plots and a JSON of the
    result are written there as ``{stem}-convergence.png``, ``{stem}-p-vs-range.png``,
    ``{stem}-result.json`` (P vs range on ``ranges_km``, default 64 ranges up to twice
    the longer R50). verbose: print the before/after table (parameters with units and bounds, the
    objective, the task's range at P = 0.5/0.8/0.9 and P at R*) and the files written.

    Every input is checked before anything is compiled: an unknown solver, parameter path,
    bound, objective or an ``out`` folder that cannot be written raises
    :class:`ttpjax.params.ParameterError` (a ValueError) naming it
    and what is allowed; a starting design violating a constraint raises ValueError.
    """
    check_options(solver, max_steps, multistart, tol, bounds)
    parse_objective(objective)
    if out is not None:
        out = check_dir(out, key="out")
    config = load_scenario(scenario, overrides)
    params = check_params(config, params)
    problem = Problem(config, objective, params, bounds=bounds, constraints=constraints,
                      grid=grid)
    res = _solve(problem, solver, int(multistart), int(max_steps), float(tol), seed,
                 outer_rounds, rho, verbose)
    res.scenario = config.get("name", "")
    if verbose or out is not None:
        res.summarize(ranges_km)
    if out is not None:
        res.save(out, stem, ranges_km)
    if verbose:
        print(res.table())
        for f in res.files:
            print(f"wrote {f}")
    return res


def _solve(problem, solver, multistart, max_steps, tol, seed, outer_rounds, rho,
           verbose) -> OptimizeResult:
    """The search itself, on a set-up :class:`ttpjax.design.Problem`."""
    return solve_batch([problem], solver, max_steps, tol, multistart=multistart, seed=seed,
                       outer_rounds=outer_rounds, rho=rho, verbose=verbose)[0]


def _stack(trees):
    """The pytrees ``trees`` (one structure) as one, each leaf stacked on a new first axis."""
    return jax.tree.map(lambda *a: jnp.stack([jnp.asarray(x) for x in a]), *trees)


def solve_batch(problems, solver, max_steps, tol, *, starts=None, multipliers=None,
                multistart=0, seed=0, outer_rounds=None, rho=100.0,
                verbose=False) -> list[OptimizeResult]:
    """Searches on several problems of one structure, run as one batch: one compiled,
    vmapped search whose augmented Lagrangian rounds run on every start of every problem.

    Args:
        problems: set-up :class:`ttpjax.design.Problem` s that differ only in numbers (the
            config's values, constraint and coupling numbers: their *structure*, free
            parameters and bounds included, is one); ValueError otherwise.
        solver: as for :func:`optimize`.
        max_steps: as for :func:`optimize`.
        tol: as for :func:`optimize`.
        starts: unit-box starting points [len(problems), k, n] (default: each problem's
            starting design, then ``multistart`` uniform random ones from ``seed``, the same
            for every problem).
        multipliers: the constraints' starting multipliers [len(problems), k, n_c], in
            objective units per unit of g (default 0).
        outer_rounds: as for :func:`optimize`.
        rho: as for :func:`optimize`.
        verbose: as for :func:`optimize`.
        multistart: as for :func:`optimize` (with ``starts`` not given).
        seed: the random starts' seed.

    Returns:
        One :class:`OptimizeResult` per problem: its best feasible start (``evaluations``
        counts the whole batch's model evaluations).
    """
    problems = list(problems)
    first = problems[0]
    spec = first.spec
    n = len(spec.params)
    n_c = len(spec.constraints)
    dyn0, static = split(first)
    key = _host_model.Signature.structure(static)
    dyns = [dyn0]
    for p in problems[1:]:
        d, s = split(p)
        if _host_model.Signature.structure(s) != key:
            raise ValueError("solve_batch: the problems differ in structure (free parameters, "
                             "bounds, objective or constraint kinds); only numbers may differ")
        dyns.append(d)
    _host_model.reset_evaluation_count()

    def model_args(w, scale, rho, lam, dyn):
        return jnp.asarray(w), (dyn, jnp.asarray(scale, float), jnp.asarray(rho, float),
                                jnp.asarray(lam, float))

    def model(w, scale, rho, lam, dyn):
        (f, obj), g = unit_value_and_grad(*model_args(w, scale, rho, lam, dyn), static)
        return float(f), float(obj), np.asarray(g)

    w_starts = [np.asarray(p.to_unit(jnp.asarray(p.start, float))) for p in problems]
    v0s = []
    for p, w0, d in zip(problems, w_starts, dyns):
        _, v0, _ = model(w0, 1.0, 1.0, np.zeros(n_c), d)
        if not math.isfinite(v0):
            raise ValueError(f"objective {p.objective.text} is not finite at the start")
        v0s.append(v0)
    scales = np.array([abs(v) if v != 0.0 else 1.0 for v in v0s])
    _host_model.prepare(static, *model_args(w_starts[0], scales[0], rho, np.zeros(n_c), dyn0))
    if starts is None:
        extra = []
        if multistart:
            extra = list(np.asarray(jax.random.uniform(
                jax.random.PRNGKey(seed), (int(multistart), n), minval=BOUND_MARGIN,
                maxval=1.0 - BOUND_MARGIN)))
        starts = np.stack([np.stack([w0, *extra]) for w0 in w_starts])
    starts = np.asarray(starts, float)
    n_p, k = starts.shape[:2]
    owner = np.repeat(np.arange(n_p), k)  # the problem of each row of the batch
    w = jnp.asarray(starts.reshape(n_p * k, n))
    lam0 = np.zeros((n_p, k, n_c)) if multipliers is None else np.asarray(multipliers, float)
    lam = jnp.asarray((lam0 / scales[:, None, None]).reshape(n_p * k, n_c))
    rows = [dyns[i] for i in owner]
    batched = n_p > 1
    dyn_b = _stack(rows) if batched else dyn0
    scale_b = jnp.asarray(scales[owner]) if batched else jnp.asarray(scales[0])
    rounds = outer_rounds or (_lagrangian.ROUNDS if n_c else 1)
    rho_k = float(rho)

    def inner(w, lam):
        return _search_lam(w, (dyn_b, scale_b, jnp.asarray(rho_k)), lam, solver,
                           int(max_steps), float(tol), static, batched)

    def feasible(w):
        return np.stack([np.asarray(feasibility(w[i], rows[i], static))
                         for i in range(w.shape[0])])

    w, lam, reason, iters, hist_all, path_all = _lagrangian.run(inner, feasible, w, lam, rho_k,
                                                                rounds, verbose)
    reason = np.asarray(reason)
    done = reason > 0
    outs = [model(np.asarray(w[i]), scales[owner[i]], rho_k, np.asarray(lam[i]), rows[i])
            for i in range(w.shape[0])]
    evals = _host_model.evaluation_count() + len(outs) + n_p
    vals = np.array([o[1] for o in outs])
    gnorm = np.array([float(proj_grad_norm(jnp.asarray(w[i]), jnp.asarray(o[2])))
                      for i, o in enumerate(outs)])
    feas = np.ones(w.shape[0], bool)
    g_end = None
    if n_c:
        g_end = feasible(w)
        feas = np.all(g_end >= -FEASIBLE_G, axis=1)
    score = np.where(feas & np.isfinite(vals), vals, -np.inf)
    results = []
    for j, problem in enumerate(problems):
        sel = np.arange(j * k, (j + 1) * k)
        local = int(np.argmax(score[sel])) if np.any(np.isfinite(score[sel])) else 0
        best = int(sel[local])
        theta_best = np.asarray(problem.from_unit(w[best]))
        paths = problem.paths
        kept = [np.isfinite(h[best]) for h in hist_all]
        hist = np.concatenate([h[best][m] for h, m in zip(hist_all, kept)])
        w_path = np.concatenate([pa[best][m] for pa, m in zip(path_all, kept)])
        res = OptimizeResult(
            initial={p: float(problem.start[i]) for i, p in enumerate(paths)},
            optimal={p: float(theta_best[i]) for i, p in enumerate(paths)},
            value_initial=float(v0s[j]),
            value_optimal=float(vals[best]),
            iterations=int(iters[best]),
            converged=bool(done[best]),
            status=STATUS[int(reason[best])],
            solver=solver,
            grad_norm=float(gnorm[best]),
            # back to physical objective units (penalties included)
            history=-hist * scales[j],
            iterates={p.path: np.asarray(p.from_unit(jnp.asarray(w_path[:, i])))
                      for i, p in enumerate(problem.params)},
            objective=problem.objective.text,
            unit=problem.objective.unit,
            units={p.path: unit_of(p.path, p.unit) for p in problem.params},
            bounds={p.path: (p.low, p.high) for p in problem.params},
            evaluations=int(evals),
            config=problem.config_at(theta_best),
            config_initial=problem.config_at(problem.start),
            structure=problem.spec.structure,
        )
        if n_c:
            res.constraints = {c.name: float(g_end[best][i])
                               for i, c in enumerate(problem.spec.constraints)}
            res.multipliers, res.shadow_prices = _shadow_prices(
                problem.spec.constraints, np.asarray(lam[best]) * scales[j], res.config,
                res.unit)
        if k > 1:
            res.starts = [{"value": float(vals[i]), "converged": bool(done[i]),
                           "design": {p: float(np.asarray(problem.from_unit(w[i]))[q])
                                      for q, p in enumerate(paths)}}
                          for i in sel]
            fin = vals[sel][np.isfinite(vals[sel])]
            res.spread = {"n": int(k), "max": float(fin.max()), "min": float(fin.min()),
                          "std": float(fin.std()), "converged": int(np.sum(done[sel])),
                          "design_std": {p: float(np.std([s["design"][p] for s in res.starts]))
                                         for p in paths}}
        results.append(res)
    return results


def _shadow_prices(constraints, multipliers, config, unit):
    """Each constraint's multiplier (objective units per unit of g) and the shadow price of
    its limit, d objective* / d limit = multiplier x dg/d(limit) at the optimum (the
    envelope theorem; 0 for a constraint that is not active), in ``unit`` per the limit's
    unit; None when the constraint has no limit."""
    mult, prices = {}, {}
    for c, m in zip(constraints, multipliers):
        mult[c.name] = float(m)
        d = c.limit_derivative(config)
        prices[c.name] = None if not math.isfinite(d) else {
            "value": float(m) * d,
            "unit": f"{unit or 'objective'} per {c.unit}" if c.unit else (unit or "")}
    return mult, prices


@eqx.filter_jit
def _search_lam(w0s, args3, lam, solver, max_steps, tol, static, batched=False):
    """:func:`_run_one` vmapped over the starts ``w0s`` and their multipliers ``lam``, and,
    when ``batched``, over the problem's numbers and scale too (``args3 = (dyn, scale,
    rho)``, dyn and scale with one row per start: a batch of problems of one structure)."""
    dyn, scale, rho = args3

    def run(w0, l0, dyn, scale):
        return _run_one(w0, (dyn, scale, rho, l0), solver, max_steps, tol, static)

    axes = (0, 0, 0, 0) if batched else (0, 0, None, None)
    return jax.vmap(run, in_axes=axes)(w0s, lam, dyn, scale)


def _run_one(w0, args, solver, max_steps, tol, static):
    """One search from unit-box start w0: (w_opt, f_opt, iterations, reason, history,
    iterates).

    reason: an index of :data:`STATUS` (0: max_steps reached); history and iterates: the
    minimised function and the unit-box point per iteration, NaN after the last.
    """
    fun, vg = _host_model.callback_objective(static)
    if solver in _jaxopt.SOLVERS:
        return _jaxopt.run(fun, vg, w0, args, solver, max_steps, tol)
    return _optimistix.run(fun, w0, args, solver, max_steps, tol)


def grid_search(config, objective, params, points=21, bounds=None, grid=None,
                batch=BATCH_CHUNK, constraints=None):
    """Dense grid search (vmap over designs) on the unit box: points per axis.

    Returns dict(best={path: value}, value=float, evaluations=int, values=array
    (points,)*n, axes={path: array of physical values}). ``batch``: designs per compiled
    call (:meth:`ttpjax.design.problem.Problem.value_batch`); ``constraints``: couplings applied at
    every grid point (inequality constraints are not applied: every point is evaluated).
    """
    problem = Problem(config, objective, params, bounds=bounds, grid=grid,
                      constraints=constraints)
    n = len(problem.params)
    ax = jnp.asarray(np.linspace(0.0, 1.0, points))
    axes = {p.path: np.asarray(p.from_unit(ax)) for p in problem.params}
    thetas = np.stack(np.meshgrid(*axes.values(), indexing="ij"), -1).reshape(-1, n)
    vals = problem.value_batch(thetas, chunk_size=batch)
    k = int(np.nanargmax(vals))
    return dict(best={p: float(thetas[k, i]) for i, p in enumerate(problem.paths)},
                value=float(vals[k]), evaluations=int(thetas.shape[0]),
                values=vals.reshape((points,) * n), axes=axes)
