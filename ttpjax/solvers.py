"""Gradient-based sensor design searches (issue 4): one entry point, several solvers.

``ttpjax.optimize(scenario, objective, params, solver=...)`` (:func:`optimize`) maximises
an objective of :mod:`ttpjax.design` over free physical parameters of a scenario (an
embedded name, a TOML path or a config dict) and returns an :class:`OptimizeResult`: the
optimal physical design, the objective before/after, the projected-gradient norm,
iterations, convergence status and history. ``verbose=True`` prints the before/after
table, ``out=DIR`` writes the convergence and P-vs-range plots and a JSON of the result.

Solvers (``SOLVERS``):

* ``"lbfgsb"``: jaxopt LBFGSB with box bounds, on the unit box w in [0, 1]^n (log-scaled
  for positive parameters);
* ``"projected-gradient"``: jaxopt ProjectedGradient (accelerated, backtracking) with
  ``projection_box`` on the same unit box;
* ``"bfgs"``: optimistix BFGS on the unconstrained u = logit(w) (the bounds can never be
  crossed, the user never sees u), with a step length that can grow
  (:class:`_GrowingStep`) and steps capped in u: plain optimistix BFGS (backtracking
  Armijo) crawls from a start on a bound, see :class:`_TrustRegionBFGS`;
* ``"lbfgs"``: optimistix L-BFGS on u, the same step control.

A start on (or within :data:`BOUND_MARGIN` of) a bound is moved that far inside for the
logit-space solvers. Every solver stops on the same tests (:data:`STATUS`): projected
gradient on the unit box <= tol, or an objective that improved by less than tol over
:data:`STALL_STEPS` steps (an optimum on a kink, where no gradient test passes).

Each solver is driven step by step inside one ``lax.while_loop`` so that the objective
history is recorded in a fixed-size buffer; the whole search (all starts, vmapped) is one
``eqx.filter_jit`` call, compiled once per problem *structure*: the config's numbers,
the numbers of the couplings, constraints and penalties (``min_field_of_view(30)`` and
``min_field_of_view(35)`` are one structure, see :class:`ttpjax.design.Spec`), the
augmented Lagrangian weights and the starting points are traced arguments. The model is
reached through ``jax.pure_callback`` to its ahead-of-time compiled value-and-gradient
(kept in :data:`_EXECUTABLES` by structure), so the model, too, compiles once per
structure: a second search that differs only in such numbers compiles nothing.

Batches: :func:`objective_batch` (``ttpjax.objective_batch``) evaluates the objective at
many physical designs, vmapped in chunks (:meth:`ttpjax.design.Problem.value_batch`);
:func:`grid_search` is a dense unit-box grid through it.

Inequality constraints g(design) >= 0 (:class:`ttpjax.design.Constraint`) are handled by
an augmented Lagrangian: a few outer rounds, each a warm-started inner solve of
f(w) + sum_k (max(0, lambda_k - rho g_k)^2 - lambda_k^2) / (2 rho), multipliers updated
lambda <- max(0, lambda - rho g). The starting design must satisfy every constraint
(ValueError naming the violated one otherwise).

The minimised function is -objective / |objective(start)| (+ penalties in the same units),
so tolerances are relative.
"""

from __future__ import annotations

import difflib
import math
import numbers
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import jaxopt
import numpy as np
import optimistix as optx

from .design import (
    BATCH_CHUNK,
    Problem,
    _build,
    _normalise_for,
    _plain_config,
    constraint_values,
    design_config,
    get_value,
    numeric_paths,
    objective_value,
    parse_objective,
    parse_path,
)
from .params import ParameterError

SOLVERS = ("lbfgsb", "projected-gradient", "bfgs", "lbfgs")
U_CLIP = 12.0  # |u| <= 12 for logit-space starts: w within 6e-6 of a bound
BOUND_MARGIN = 0.02  # logit-space solvers start at least this far inside the unit box
MAX_LOGIT_STEP = 3.0  # largest step of the logit-space solvers in u per iteration
STALL_STEPS = 5  # stop when the objective improved by < tol (relative) over this many steps
MAX_LINESEARCH = 10  # jaxopt LBFGSB line-search trials per iteration (jaxopt's default: 30)
LBFGS_HISTORY = 10  # curvature pairs kept by the "lbfgs" solver
#: Why a search stopped (OptimizeResult.status), by the reason code of _run_one.
STATUS = ("max_steps reached (not converged)",
          "converged: gradient test (projected gradient on the unit box <= tol)",
          f"converged: objective improved by < tol over {STALL_STEPS} steps (a kink or the "
          "grid's noise floor)")

_EVALS = {"n": 0}


def _tick(*_):
    _EVALS["n"] += 1


def evaluation_count() -> int:
    """Objective evaluations (value + gradient) run so far, counted at run time."""
    return _EVALS["n"]


def reset_evaluation_count():
    _EVALS["n"] = 0


@dataclass
class OptimizeResult:
    """Result of :func:`optimize` (physical values and units throughout).

    initial / optimal: {path: value} (the optimal physical design); value_initial /
    value_optimal: the objective (P, or km for range objectives); iterations; converged
    (a convergence test passed) and status (which one, or "max_steps reached", see
    :data:`STATUS`); solver; grad_norm: norm of the projected gradient of the normalised
    objective on the unit box at the optimum; history: objective (physical units) per iteration;
    evaluations: objective+gradient evaluations; starts: per-start optimal values and
    designs (multistart); spread: min/max/std of the optimal objective over starts;
    constraints: {name: g} at the optimum (>= 0 feasible); config_initial / config: the
    whole validated scenario config at the start and at the optimum; summary: the task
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
    objective: str = ""
    unit: str = ""
    units: dict = field(default_factory=dict)
    bounds: dict = field(default_factory=dict)
    evaluations: int = 0
    starts: list = field(default_factory=list)
    spread: dict = field(default_factory=dict)
    constraints: dict = field(default_factory=dict)
    config: dict = field(default_factory=dict)
    config_initial: dict = field(default_factory=dict)
    status: str = ""
    scenario: str = ""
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
        probability (chance removed), as in the objectives.
        """
        if not self.summary or ranges_km is not None:
            self.summary = _summary(self.config_initial or self.config, self.config,
                                    self.objective, ranges_km)
        return self.summary

    def table(self) -> str:
        """Before/after table: parameters (units, bounds), objective, task performance."""
        status = self.status or ("converged" if self.converged else "NOT converged")
        head = f"{self.scenario}: " if self.scenario else ""
        lines = [f"{head}solver {self.solver}: {self.iterations} iterations, "
                 f"{self.evaluations} evaluations, |projected grad| = {self.grad_norm:.3g}",
                 status,
                 "", f"{'':48s} {'unit':>8s} {'initial':>12s} {'optimal':>12s} "
                 f"{'bounds':>20s}"]
        for p in self.initial:
            lo, hi = self.bounds.get(p, (math.nan, math.nan))
            lines.append(f"{p:48s} {self.units.get(p, '') or '-':>8s} "
                         f"{self.initial[p]:12.6g} {self.optimal[p]:12.6g} "
                         f"{f'[{lo:.4g}, {hi:.4g}]':>20s}")
        lines.append(f"{'objective ' + self.objective:48s} {self.unit or '-':>8s} "
                     f"{self.value_initial:12.6g} {self.value_optimal:12.6g}")
        s = self.summary
        if s:
            lines.append(f"task {s['task']}:")

            def fmt(v, spec="12.6g"):
                return f"{v:{spec}}" if v is not None else f"{'not crossed':>12s}"

            for k in s["range_km_initial"]:
                lines.append(f"{'  range at P = ' + k:48s} {'km':>8s} "
                             f"{fmt(s['range_km_initial'][k])} {fmt(s['range_km_optimal'][k])}")
            if s.get("r_star_km") is not None:
                p0, p1 = s["p_at_r_star"]
                label = f"  P at R* = {s['r_star_km']:.4g} km ({s['r_star']})"
                lines.append(f"{label:48s} {'-':>8s} {p0:12.6g} {p1:12.6g}")
        for name, g in self.constraints.items():
            lines.append(f"constraint {name}: g = {g:.4g} ({'ok' if g >= -1e-6 else 'VIOLATED'})")
        if self.spread:
            sp = self.spread
            lines.append(f"multistart ({sp['n']} starts): best {sp['max']:.6g}, worst "
                         f"{sp['min']:.6g}, std {sp['std']:.3g}; {sp['converged']} converged")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Plain JSON-able dict (NaN/inf as None); the full configs are left out."""
        from .report import to_jsonable

        keys = ("scenario", "objective", "unit", "solver", "initial", "optimal",
                "value_initial", "value_optimal", "iterations", "converged", "status",
                "grad_norm",
                "evaluations", "history", "units", "bounds", "constraints", "spread",
                "starts", "summary", "files")
        return to_jsonable({k: getattr(self, k) for k in keys})

    def save(self, out, stem="optimize", ranges_km=None) -> list:
        """Write ``{stem}-convergence.png``, ``{stem}-p-vs-range.png`` and
        ``{stem}-result.json`` to the folder ``out`` (created); returns the paths (also
        kept in ``files``)."""
        return _save(self, out, stem, ranges_km)

    def __str__(self):
        return self.table()


# --------------------------------------------------------------------------- internals


def _split(problem):
    """(dyn, static) of a problem's (config, spec): the array leaves (the config's numbers
    and the constraint numbers: traced arguments) and the rest (strings, ints, the
    problem's structure: hashed into the compile cache key)."""
    return eqx.partition((problem._cfg, problem.spec), eqx.is_array)


def _unit_objective(w, args, static):
    """Minimised function on the unit box: -objective/scale + penalties + AL terms.

    args = (array part of (config, spec), scale, rho, lambda); ``static`` is the non-array
    part (:func:`_split`), closed over so that solvers may pass args through lax control
    flow.
    """
    dyn, scale, rho, lam = args
    config, spec = eqx.combine(dyn, static)
    params = spec.params
    theta = jnp.stack([p.from_unit(w[i]) for i, p in enumerate(params)])
    cfg = design_config(theta, config, spec)
    obj = objective_value(_build(cfg), spec.objective, spec.grid)
    f = -obj / scale
    if spec.penalties:
        f = f + sum(jnp.asarray(p.value(cfg), float) for p in spec.penalties) / scale
    if spec.constraints:
        g = jnp.stack([jnp.asarray(c.value(cfg), float) for c in spec.constraints])
        f = f + jnp.sum(jnp.maximum(0.0, lam - rho * g) ** 2 - lam**2) / (2.0 * rho)
    return f, obj


@eqx.filter_jit
def _unit_value_and_grad(w, args, static):
    """The one compiled model evaluation of a problem: ((f, objective), df/dw)."""
    return jax.value_and_grad(_unit_objective, has_aux=True)(w, args, static)


#: Compiled (ahead-of-time) model executables of the latest problems, keyed by
#: :func:`_model_key`. A jitted function called from inside a ``pure_callback`` misses the
#: jit cache of the calling thread and compiles the whole model again (measured: +20 s per
#: search); the host function calls this executable instead.
_EXECUTABLES: dict = {}
_MAX_EXECUTABLES = 8


def _model_key(static, w=None, args=None):
    """Cache key of a problem's compiled model: its static part (structure) and, when
    given, the shapes and dtypes of the traced arguments."""
    leaves, treedef = jax.tree_util.tree_flatten(static)
    # a.dtype, not np.result_type(a): numpy >= 2.4 deprecates reading a jax array's dtype
    types = () if w is None else tuple((np.shape(a), np.dtype(getattr(a, "dtype", type(a))))
                                       for a in jax.tree_util.tree_leaves((w, args)))
    return (tuple(leaves), treedef, types)


def _compile_model(w, args, static):
    """AOT-compile :func:`_unit_value_and_grad` for these argument types and register it
    for the callback; a problem of the same structure (other config or constraint numbers)
    reuses the registered executable. Returns whether it compiled."""
    key = _model_key(static)
    full = _model_key(static, w, args)
    hit = _EXECUTABLES.pop(key, None)
    if hit is not None and hit[0] == full:
        _EXECUTABLES[key] = hit  # most recently used last
        return False
    _EXECUTABLES[key] = (full, _unit_value_and_grad.lower(w, args, static).compile())
    while len(_EXECUTABLES) > _MAX_EXECUTABLES:
        _EXECUTABLES.pop(next(iter(_EXECUTABLES)))
    return True


def _host_value_and_grad(static):
    """Host function for pure_callback: runs the compiled model, counts evaluations."""
    key = _model_key(static)

    def host(w, args):
        _tick()
        w, args = jax.tree.map(lambda a: jnp.asarray(np.asarray(a)), (w, args))
        entry = _EXECUTABLES.get(key)
        if entry is None:  # not registered (a direct call of the search)
            (f, _), g = _unit_value_and_grad(w, args, static)
        else:
            try:
                (f, _), g = entry[1](w, args, static)
            except TypeError:  # argument types differ from the compiled ones
                (f, _), g = _unit_value_and_grad(w, args, static)
        return np.asarray(f, np.float64), np.asarray(g, np.float64)

    return host


def _callback_objective(static):
    """f(w, args) and its value_and_grad, evaluated through ``jax.pure_callback``.

    The solver loops are compiled around an opaque call to the once-compiled model
    (:func:`_unit_value_and_grad`); inlining the model into every call site of a solver's
    line search instead multiplies XLA compile time (measured: 187 s for jaxopt LBFGSB on a
    probability objective, against 25 s for the model's value_and_grad alone). A custom JVP
    supplies the exact gradient to solvers that linearise (optimistix).
    """
    return _through_callback(_host_value_and_grad(static))


def _through_callback(host):
    """(f, call) for a host function w, args -> (value, gradient) as numpy arrays."""

    def call(w, args):
        shapes = (jax.ShapeDtypeStruct((), jnp.float64), jax.ShapeDtypeStruct(w.shape, w.dtype))
        return jax.pure_callback(host, shapes, w, args, vmap_method="sequential")

    @jax.custom_jvp
    def f(w, args):
        return call(w, args)[0]

    @f.defjvp
    def f_jvp(primals, tangents):
        w, args = primals
        tw = tangents[0]
        v, g = call(w, args)
        return v, jnp.dot(g, tw)

    return f, call


def _sigmoid(u):
    return jax.nn.sigmoid(u)


def _logit(w):
    w = jnp.clip(w, _sigmoid(-U_CLIP), _sigmoid(U_CLIP))
    return jnp.log(w) - jnp.log1p(-w)


def _optx_start(w0):
    """Unit-box start for the logit-space solvers: at least BOUND_MARGIN from each bound.

    u = logit(w) puts a bound at u = -+inf, where df/du = w (1 - w) df/dw vanishes: a start
    on the bound (a boost gain of 1, a fill factor of 1) would never move. The margin is
    2% of the unit box, i.e. 2% of ln(high/low) for a log-scaled parameter (boost gain on
    [1, 6]: 1 -> 1.0365); an interior start further inside is used as given.
    """
    return jnp.clip(w0, BOUND_MARGIN, 1.0 - BOUND_MARGIN)


class _CappedNewtonDescent(optx.AbstractDescent):
    """optimistix's Newton descent with each step clipped to |du|_inf <= MAX_LOGIT_STEP.

    A growing step (:class:`_GrowingStep`) could otherwise take one huge step in u into the
    saturated region of the sigmoid near the *other* bound, where df/du vanishes and no
    gradient method comes back (seen on a test function: a start at w = 0 ended at w = 1,
    optimum 2/3). The search judges the clipped step.
    """

    inner: optx.NewtonDescent
    max_step: float

    def init(self, y, f_info_struct):
        return self.inner.init(y, f_info_struct)

    def query(self, y, f_info, state):
        return self.inner.query(y, f_info, state)

    def step(self, step_size, state):
        y_diff, result = self.inner.step(step_size, state)
        size = jnp.max(jnp.abs(y_diff))
        return y_diff * jnp.minimum(1.0, self.max_step / jnp.maximum(size, 1e-300)), result


class _StepState(eqx.Module):
    step_size: jax.Array


class _GrowingStep(optx.AbstractSearch):
    """A step-length search for the logit-space quasi-Newton solvers that remembers its
    step size and can grow it (optimistix's BacktrackingArmijo restarts at 1 and only
    shrinks; LinearTrustRegion grows but, once shrunk below 1, stays there on a
    well-modelled function, so a quasi-Newton method converges only linearly).

    With the linear prediction g.s of the step s = t * (Newton step) and the actual change
    df: reject (and quarter t) unless df <= 0.01 g.s (Armijo); on acceptance multiply t by
    3.5 when df < 0.99 g.s (the function falls at least as fast as the linear model: a
    concave or very flat region, where BFGS skips its updates and the Newton step is just
    -df/du), else return t towards 1 (the quasi-Newton step; a Newton step on a quadratic
    has df = 0.5 g.s).
    """

    accept_ratio: float = 0.01
    grow_ratio: float = 0.99
    grow: float = 3.5
    shrink: float = 0.25

    def init(self, y, f_info_struct):
        del y, f_info_struct
        return _StepState(jnp.array(1.0))

    def step(self, first_step, y, y_eval, f_info, f_eval_info, state):
        predicted = f_info.compute_grad_dot(y_eval - y)
        actual = f_eval_info.as_min() - f_info.as_min()
        accept = first_step | (actual <= self.accept_ratio * predicted)
        steep = ~first_step & (predicted < 0) & (actual < self.grow_ratio * predicted)
        t = state.step_size
        back = jnp.where(t < 1.0, jnp.minimum(1.0, self.grow * t), t)
        t_ok = jnp.where(steep, self.grow * t, back)
        t_new = jnp.where(accept, t_ok, self.shrink * t)
        return t_new, accept, optx.RESULTS.successful, _StepState(t_new)


class _GrowingStepQuasiNewton(eqx.Module):
    """The fields and constructor that :class:`_TrustRegionBFGS` and
    :class:`_TrustRegionLBFGS` share: optimistix's max-norm termination on (rtol, atol),
    the inverse-Hessian form, the capped Newton descent and the growing step."""

    rtol: float
    atol: float
    norm: Callable
    use_inverse: bool
    descent: _CappedNewtonDescent
    search: _GrowingStep
    verbose: Callable

    def __init__(self, rtol, atol):
        self.rtol = rtol
        self.atol = atol
        self.norm = optx.max_norm
        self.use_inverse = True
        self.descent = _CappedNewtonDescent(optx.NewtonDescent(), MAX_LOGIT_STEP)
        self.search = _GrowingStep()
        self.verbose = lambda **_: None


class _TrustRegionBFGS(_GrowingStepQuasiNewton, optx.AbstractBFGS):
    """optimistix BFGS (inverse-Hessian form) whose step length comes from
    :class:`_GrowingStep` instead of ``optx.BacktrackingArmijo``, with Newton steps capped
    in u (:class:`_CappedNewtonDescent`).

    Why: near a bound, f(u) = -objective(sigmoid(u)) is exponentially flat and *concave*
    in u (sigmoid is convex for w < 1/2). There the curvature pair has s.y < 0, so BFGS
    skips every Hessian update, the inverse Hessian stays the identity and the step is
    -step_size df/du with df/du ~ w df/dw ~ 2e-2 df/dw. Backtracking Armijo starts every
    line search at step_size 1 and can only shrink it: optimistix BFGS crawled from the
    boost-gain bound (100 iterations, gain 1.000 -> 1.047; LBFGSB: 3.068). The growing step
    crosses the flat region in a few steps; the BFGS update itself is optimistix's.
    """


class _TrustRegionLBFGS(_GrowingStepQuasiNewton, optx.AbstractLBFGS):
    """optimistix L-BFGS (:data:`LBFGS_HISTORY` pairs) with the same growing, capped step."""

    history_length: int = LBFGS_HISTORY


def _optx_solver(solver, tol):
    cls = _TrustRegionBFGS if solver == "bfgs" else _TrustRegionLBFGS
    return cls(rtol=tol, atol=tol * 1e-2)


def _proj_grad_norm(w, g):
    """Norm of the projected gradient on [0, 1]^n (zero components pushing out of the box)."""
    step = jnp.clip(w - g, 0.0, 1.0) - w
    return jnp.linalg.norm(step)


def _stall(f, ref, count, tol):
    """Objective-stall test: (ref, count) after a step to f (minimised, normalised ~ -1).

    ``ref`` is the objective at the last step that improved on it by more than
    tol |ref|; ``count`` the steps since. After :data:`STALL_STEPS` such steps the objective
    has improved by less than tol (relative) over that many steps: an optimum on a kink
    (a TTP band edge, the peak normalisation of a boost, see :mod:`ttpjax.design`) or the
    frequency grid's noise floor (~1e-6 relative), where the gradient test cannot pass.
    """
    better = f < ref - tol * jnp.maximum(jnp.abs(ref), 1e-300)
    return jnp.where(better, f, ref), jnp.where(better, 0, count + 1)


def _run_one(w0, args, solver, max_steps, tol, static):
    """One search from unit-box start w0: (w_opt, f_opt, iterations, reason, history).

    reason: an index of :data:`STATUS` (0: max_steps reached).
    """
    fun, vg = _callback_objective(static)
    hist0 = jnp.full((max_steps + 1,), jnp.nan)
    zero = jnp.array(0)

    if solver in ("lbfgsb", "projected-gradient"):
        bounds = (jnp.zeros_like(w0), jnp.ones_like(w0))
        if solver == "lbfgsb":
            s = jaxopt.LBFGSB(fun=vg, value_and_grad=True, maxiter=max_steps, tol=tol,
                              history_size=10, maxls=MAX_LINESEARCH)
            state = s.init_state(w0, bounds, args)
            f0 = state.value
        else:
            s = jaxopt.ProjectedGradient(fun=vg, value_and_grad=True,
                                         projection=jaxopt.projection.projection_box,
                                         maxiter=max_steps, tol=tol)
            state = s.init_state(w0, bounds, args)
            f0 = fun(w0, args)
        hist0 = hist0.at[0].set(f0)

        def cond(c):
            k, w, st, hist, reason, ref, count = c
            return (k < max_steps) & (reason == 0)

        def body(c):
            k, w, st, hist, reason, ref, count = c
            w, st = s.update(w, st, bounds, args)
            fv = st.value if solver == "lbfgsb" else fun(w, args)
            ref, count = _stall(fv, ref, count, tol)
            reason = jnp.where(st.error <= tol, 1, jnp.where(count >= STALL_STEPS, 2, 0))
            return k + 1, w, st, hist.at[k + 1].set(fv), reason, ref, count

        k, w, st, hist, reason, _, _ = jax.lax.while_loop(
            cond, body, (zero, w0, state, hist0, zero, f0, zero))
        f = hist[k]
        return w, f, k, reason, hist

    # optimistix quasi-Newton on u = logit(w); a start within BOUND_MARGIN of a bound is
    # moved to that margin (see _optx_start), and the step length is set by a search that
    # can grow it (see _TrustRegionBFGS).
    u0 = _logit(_optx_start(w0))
    ofun = lambda u, a: (fun(_sigmoid(u), a), None)  # noqa: E731
    s = _optx_solver(solver, tol)
    tags = frozenset()
    f_struct = jax.ShapeDtypeStruct((), u0.dtype)
    state = s.init(ofun, u0, args, {}, f_struct, None, tags)
    # the state may hold non-array leaves (L-BFGS keeps a jaxpr in its Hessian operator):
    # carry only its arrays through the loop, as optimistix's own iterate does
    dyn0, static_state = eqx.partition(state, eqx.is_array)

    def cond(c):
        k, u, st, hist, reason, ref, count = c
        return (k < max_steps) & (reason == 0)

    def body(c):
        k, u, dyn, hist, reason, ref, count = c
        st = eqx.combine(dyn, static_state)
        f_before = st.f_info.f
        u, st, _ = s.step(ofun, u, args, {}, st, tags)
        # the stall test counts accepted steps only (a rejected step leaves f)
        f = st.f_info.f
        ref = jnp.where(k == 0, f, ref)  # step 0 only evaluates the start
        ref2, count2 = _stall(f, ref, count, tol)
        moved = (k > 0) & (f != f_before)
        ref, count = jnp.where(moved, ref2, ref), jnp.where(moved, count2, count)
        # the gradient test of the box solvers, on w = sigmoid(u): df/du = w (1 - w) df/dw
        # vanishes near either bound whether or not the optimum is there, so neither a
        # small df/du nor optimistix's Cauchy test (tiny steps) shows convergence
        w = _sigmoid(u)
        g_w = st.f_info.grad / jnp.maximum(w * (1.0 - w), 1e-300)
        grad_ok = (k > 0) & (_proj_grad_norm(w, g_w) <= tol)
        reason = jnp.where(grad_ok, 1, jnp.where(count >= STALL_STEPS, 2, 0))
        dyn, _ = eqx.partition(st, eqx.is_array)
        return k + 1, u, dyn, hist.at[k].set(f), reason, ref, count

    k, u, _, hist, reason, _, _ = jax.lax.while_loop(
        cond, body, (zero, u0, dyn0, hist0, zero, jnp.asarray(0.0, u0.dtype), zero))
    w = _sigmoid(u)
    f = fun(w, args)
    # history[0] is f at the (nudged) start, history[k] f at the result
    hist = jnp.where(jnp.arange(max_steps + 1) <= k, hist, jnp.nan)
    hist = hist.at[k].set(f)
    return w, f, k, reason, hist


@eqx.filter_jit
def _feasibility(w, dyn, static):
    config, spec = eqx.combine(dyn, static)
    theta = jnp.stack([p.from_unit(w[i]) for i, p in enumerate(spec.params)])
    return constraint_values(theta, config, spec)


# --------------------------------------------------------------------------- inputs

_UNIT_SUFFIXES = (("_mrad2", "mrad^2"), ("_mrad", "mrad"), ("_um", "um"), ("_cm", "cm"),
                  ("_km", "km"), ("_m", "m"), ("_fL", "fL"), ("_K", "K"), ("_s", "s"),
                  ("_hz", "Hz"), ("_deg", "deg"))


def _unit_of(path: str, unit: str = "") -> str:
    """A parameter's unit: its Param table's, else the one its key name carries."""
    if unit:
        return unit
    leaf = parse_path(path)[-1]
    for suffix, u in _UNIT_SUFFIXES:
        if isinstance(leaf, str) and leaf.endswith(suffix):
            return u
    return ""


def load_scenario(scenario, overrides=None) -> dict:
    """Validated config from an embedded scenario name, a TOML file path or a config dict.

    ``overrides``: ``["imager.f_number=2.5", ...]`` or ``[(path, value), ...]``, applied
    before validation. A dict is validated too (a validated config passes unchanged).
    """
    from .scenarios import load_config, set_path, validate_config

    if isinstance(scenario, (str, os.PathLike)):
        return load_config(scenario, overrides)
    if isinstance(scenario, dict):
        cfg = _plain_config(scenario)
        for item in overrides or ():
            from .scenarios import parse_override

            key, value = parse_override(item) if isinstance(item, str) else item
            cfg = set_path(cfg, key, value)
        return validate_config(cfg)
    raise ParameterError(f"scenario {type(scenario).__name__} {scenario!r:.60}: expected an "
                         "embedded scenario name (ttpjax.scenarios.available()), a path to a "
                         "TOML file, or a config dict (ttpjax.scenarios.load_config)")


def check_solver(solver) -> str:
    """The solver name, or ParameterError listing :data:`SOLVERS`."""
    if solver not in SOLVERS:
        close = difflib.get_close_matches(str(solver), SOLVERS, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ParameterError(f"solver {solver!r}: unknown{hint}; use one of "
                             f"{', '.join(SOLVERS)}")
    return solver


def check_params(config, params) -> list:
    """Free-parameter paths (a list, or one comma-separated string), checked against
    ``config``: every path must name a number in the scenario; ParameterError naming the
    bad path, with the closest numeric keys, otherwise."""
    if isinstance(params, str):
        params = [p.strip() for p in params.split(",") if p.strip()]
    params = list(params or ())
    if not params:
        raise ParameterError("params: give one or more scenario key paths, e.g. "
                             "['imager.f_number']")
    if len(set(params)) != len(params):
        raise ParameterError(f"params {params}: a parameter is repeated")
    cfg = _normalise_for(_plain_config(config), [p for p in params if isinstance(p, str)])
    for p in params:
        try:
            value = get_value(cfg, p)
        except ParameterError as err:
            close = difflib.get_close_matches(str(p), numeric_paths(cfg, None), n=3,
                                              cutoff=0.6)
            hint = (f"; did you mean {', '.join(close)}?" if close else
                    "; a free parameter is a numeric key of the scenario, e.g. "
                    "imager.display.magnification or imager.h_pre[0].sigma_mrad")
            raise ParameterError(f"params: {err}{hint}") from None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"params: {p} = {value!r}: not a continuous (numeric) "
                                 "parameter")
    return params


# --------------------------------------------------------------------------- batches


def objective_batch(scenario, objective, params, designs, *, constraints=None, grid=None,
                    overrides=None, chunk_size=BATCH_CHUNK) -> np.ndarray:
    """The objective at many designs (``ttpjax.objective_batch``): physical values in,
    physical values (P, or km for range objectives) out, one per design.

    scenario: an embedded scenario name, a TOML path or a config dict (``overrides`` as
    for :func:`load_scenario`). objective: a :func:`ttpjax.design.parse_objective` string.
    params: the free config paths (a list, or one comma-separated string). designs: an
    array (n, len(params)) in the order of ``params``, a 1-D array when there is one
    parameter, or a dict {path: n values}. constraints: couplings (derived parameters)
    applied at every design; inequality constraints and penalties are accepted but not
    applied (they are not part of the objective). Evaluated vmapped, in compiled chunks
    of ``chunk_size`` designs (the last padded; device memory bounded by one chunk).

    Every input (scenario, params, objective, the designs' shape, numbers and physical
    limits, chunk_size) is checked before anything is compiled; ParameterError naming it
    otherwise. For repeated batches on one problem, set up a
    :class:`ttpjax.design.Problem` and call its ``value_batch``: problems of the same
    structure (other config values, other constraint numbers) share one compile.
    """
    from .design import _check_chunk

    _check_chunk(chunk_size)
    parse_objective(objective)
    config = load_scenario(scenario, overrides)
    params = check_params(config, params)
    problem = Problem(config, objective, params, constraints=constraints, grid=grid,
                      check=False, bounds={p: (-math.inf, math.inf) for p in params})
    return problem.value_batch(designs, chunk_size=chunk_size)


# --------------------------------------------------------------------------- entry point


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
    bound or objective raises :class:`ttpjax.params.ParameterError` (a ValueError) naming it
    and what is allowed; a starting design violating a constraint raises ValueError.
    """
    check_solver(solver)
    def integer(x):
        return isinstance(x, numbers.Integral) and not isinstance(x, bool)

    if not integer(max_steps) or max_steps < 1:
        raise ParameterError(f"max_steps={max_steps!r}: must be an integer >= 1")
    if not integer(multistart) or multistart < 0:
        raise ParameterError(f"multistart={multistart!r}: must be an integer >= 0")
    if not (isinstance(tol, numbers.Real) and math.isfinite(tol) and tol > 0):
        raise ParameterError(f"tol={tol!r}: must be a number > 0")
    parse_objective(objective)
    if out is not None:
        out = Path(out)
        if out.exists() and not out.is_dir():
            raise ParameterError(f"out = {str(out)!r}: exists and is not a folder")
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
    spec = problem.spec
    n = len(spec.params)
    n_c = len(spec.constraints)
    dyn, static = _split(problem)
    reset_evaluation_count()

    def model_args(w, scale, rho, lam):
        return jnp.asarray(w), (dyn, jnp.asarray(scale, float), jnp.asarray(rho, float),
                                jnp.asarray(lam, float))

    def model(w, scale, rho, lam):
        (f, obj), g = _unit_value_and_grad(*model_args(w, scale, rho, lam), static)
        return float(f), float(obj), np.asarray(g)

    w_start = np.asarray(problem.to_unit(jnp.asarray(problem.start, float)))
    _, v0, _ = model(w_start, 1.0, 1.0, np.zeros(n_c))
    if not math.isfinite(v0):
        raise ValueError(f"objective {problem.objective.text} is not finite at the start")
    scale = abs(v0) if v0 != 0.0 else 1.0
    _compile_model(*model_args(w_start, scale, rho, np.zeros(n_c)), static)
    w0s = [w_start]
    if multistart:
        key = jax.random.PRNGKey(seed)
        w0s += list(np.asarray(jax.random.uniform(key, (int(multistart), n),
                                                  minval=BOUND_MARGIN,
                                                  maxval=1.0 - BOUND_MARGIN)))
    w = jnp.asarray(np.stack(w0s))
    lam = jnp.zeros((w.shape[0], n_c))
    rounds = outer_rounds or (6 if n_c else 1)
    hist_all, iters = [], np.zeros(w.shape[0], int)
    rho_k = float(rho)
    for r in range(rounds):
        w, f, k, reason, hist = _search_lam(w, (dyn, jnp.asarray(scale), jnp.asarray(rho_k)),
                                            lam, solver, int(max_steps), float(tol), static)
        iters += np.asarray(k)
        hist_all.append(np.asarray(hist))
        if not n_c:
            break
        g = np.stack([np.asarray(_feasibility(w[i], dyn, static))
                      for i in range(w.shape[0])])
        lam = jnp.maximum(0.0, lam - rho_k * jnp.asarray(g))
        if verbose:
            print(f"AL round {r}: min g = {g.min():.3g}, lambda = {np.asarray(lam)[0]}")
        if np.all(g >= -1e-6) and r >= 1:
            break
    reason = np.asarray(reason)
    done = reason > 0
    outs = [model(np.asarray(w[i]), scale, rho_k, np.asarray(lam[i])) for i in range(w.shape[0])]
    evals = evaluation_count() + len(outs) + 1
    vals = np.array([o[1] for o in outs])
    gnorm = np.array([float(_proj_grad_norm(jnp.asarray(w[i]), jnp.asarray(o[2])))
                      for i, o in enumerate(outs)])
    feas = np.ones(w.shape[0], bool)
    g_end = None
    if n_c:
        g_end = np.stack([np.asarray(_feasibility(w[i], dyn, static))
                          for i in range(w.shape[0])])
        feas = np.all(g_end >= -1e-4, axis=1)
    score = np.where(feas & np.isfinite(vals), vals, -np.inf)
    best = int(np.argmax(score)) if np.any(np.isfinite(score)) else 0
    theta_best = np.asarray(problem.from_unit(w[best]))
    paths = problem.paths
    hist = np.concatenate([h[best][np.isfinite(h[best])] for h in hist_all])
    history = -hist * scale  # back to physical objective units (penalties included)
    res = OptimizeResult(
        initial={p: float(problem.start[i]) for i, p in enumerate(paths)},
        optimal={p: float(theta_best[i]) for i, p in enumerate(paths)},
        value_initial=float(v0),
        value_optimal=float(vals[best]),
        iterations=int(iters[best]),
        converged=bool(done[best]),
        status=STATUS[int(reason[best])],
        solver=solver,
        grad_norm=float(gnorm[best]),
        history=history,
        objective=problem.objective.text,
        unit=problem.objective.unit,
        units={p.path: _unit_of(p.path, p.unit) for p in spec.params},
        bounds={p.path: (p.low, p.high) for p in spec.params},
        evaluations=int(evals),
        config=problem.config_at(theta_best),
        config_initial=problem.config_at(problem.start),
    )
    if n_c:
        res.constraints = {c.name: float(g_end[best][j]) for j, c in enumerate(spec.constraints)}
    if w.shape[0] > 1:
        res.starts = [{"value": float(vals[i]), "converged": bool(done[i]),
                       "design": {p: float(np.asarray(problem.from_unit(w[i]))[j])
                                  for j, p in enumerate(paths)}}
                      for i in range(w.shape[0])]
        fin = vals[np.isfinite(vals)]
        res.spread = {"n": int(w.shape[0]), "max": float(fin.max()), "min": float(fin.min()),
                      "std": float(fin.std()), "converged": int(np.sum(done)),
                      "design_std": {p: float(np.std([s["design"][p] for s in res.starts]))
                                     for p in paths}}
    return res


@eqx.filter_jit
def _search_lam(w0s, args3, lam, solver, max_steps, tol, static):
    dyn, scale, rho = args3

    def run(w0, l0):
        return _run_one(w0, (dyn, scale, rho, l0), solver, max_steps, tol, static)

    return jax.vmap(run)(w0s, lam)


# --------------------------------------------------------------------------- brute force


def grid_search(config, objective, params, points=21, bounds=None, grid=None,
                batch=BATCH_CHUNK, constraints=None):
    """Dense grid search (vmap over designs) on the unit box: points per axis.

    Returns dict(best={path: value}, value=float, evaluations=int, values=array
    (points,)*n, axes={path: array of physical values}). ``batch``: designs per compiled
    call (:meth:`ttpjax.design.Problem.value_batch`); ``constraints``: couplings applied at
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


# --------------------------------------------------------------------------- performance

PROBABILITIES = (0.5, 0.8, 0.9)  # the task ranges reported by :meth:`OptimizeResult.summarize`
CURVE_POINTS = 64  # default P-vs-range ranges
CHUNK = 128  # ranges per call of the one compiled P(ranges) (longer lists are chunked)
SCAN_KM = np.geomspace(0.01, 100.0, 256)  # log scan inverted for the range at P


@eqx.filter_jit
def _probability_at(sc, ranges):
    """P (model probability, chance removed) of a built, arrayified scenario at ``ranges``."""
    from .scenarios import evaluate

    return evaluate(eqx.tree_at(lambda s: s.range_km, sc, ranges)).probability


def _scenario_arrays(config, task=None):
    from .performance import arrayify

    sc = _build(_plain_config(config))
    if task is not None:
        sc = eqx.tree_at(lambda s: s.task, sc, task)
    return arrayify(sc)


def _evaluate_config(config, ranges, task=None, scan=True):
    """(P at ``ranges``, {"0.5": range km at P or None, ...} or None) of a config.

    One compiled forward model for every config of the same structure, called on chunks of
    :data:`CHUNK` ranges. With ``scan`` P is also evaluated on :data:`SCAN_KM` and the
    range at P found by the sweep's cubic inverse interpolation of that scan (relative
    error ~1e-6; :func:`ttpjax.cli.invert_scan`), None when P does not cross p within
    0.01-100 km.
    """
    from .cli import invert_scan

    sc = _scenario_arrays(config, task)
    ranges = np.atleast_1d(np.asarray(ranges, float))
    both = np.concatenate([ranges, SCAN_KM]) if scan else ranges
    out = []
    for i in range(0, both.size, CHUNK):
        chunk = both[i:i + CHUNK]
        pad = np.full(CHUNK, chunk[-1])
        pad[:chunk.size] = chunk
        out.append(np.asarray(_probability_at(sc, jnp.asarray(pad)))[:chunk.size])
    p = np.concatenate(out) if out else np.zeros(0)
    if not scan:
        return p, None
    r, ok = invert_scan(SCAN_KM, p[ranges.size:][None, :], PROBABILITIES)
    r_at = {f"{q:g}": (float(r[0, j]) if bool(ok[0, j]) else None)
            for j, q in enumerate(PROBABILITIES)}
    return p[:ranges.size], r_at


def _task_label(config) -> str:
    t = config.get("task", {})
    if "preset" in t:
        return f"{t['preset']} (V50 {_build(_plain_config(config)).task.v50:g} cycles)"
    return f"V50 {t.get('v50', float('nan')):g} cycles"


def _summary(config0, config1, objective, ranges_km=None) -> dict:
    """See :meth:`OptimizeResult.summarize`."""
    _, r0 = _evaluate_config(config0, [])
    _, r1 = _evaluate_config(config1, [])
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
    p0, _ = _evaluate_config(config0, np.concatenate([extra, ranges_km]), scan=False)
    p1, _ = _evaluate_config(config1, np.concatenate([extra, ranges_km]), scan=False)
    k = len(extra)
    return {"task": _task_label(config0), "probabilities": list(PROBABILITIES),
            "range_km_initial": r0, "range_km_optimal": r1,
            "r_star_km": r_star, "r_star": what,
            "p_at_r_star": [float(p0[0]), float(p1[0])] if k else None,
            "curve": {"range_km": ranges_km.tolist(), "initial": p0[k:].tolist(),
                      "optimal": p1[k:].tolist()}}


# --------------------------------------------------------------------------- plots


def _objective_label(result) -> str:
    terms = parse_objective(result.objective).terms if result.objective else ()
    if len(terms) == 1 and terms[0].weight == 1.0 and terms[0].task is None:
        t = terms[0]
        band = "" if t.band is None else (
            f", band <= {t.band}" if isinstance(t.band, str) else f", band <= {t.band:g}")
        if t.kind == "range":
            return f"range at P = {t.a:g} (km{band})"
        if t.kind == "probability":
            return f"P at {t.a:g} km{band}"
        return f"mean P over {t.a:g}-{t.b:g} km{band}"
    return f"{result.objective} {result.unit}".strip()


def plot_convergence(results, path, title=""):
    """Objective versus iteration for one or several results (dict label -> result)."""
    from . import plots

    if isinstance(results, OptimizeResult):
        fig = plots.convergence_figure(results.history, title=title or results.scenario,
                                       ylabel=_objective_label(results))
        fig.axes[0].set_xlabel(f"iteration ({results.solver})")
        plots.save(fig, path)
        return path
    fig = plots.convergence_figure([], title=title)
    ax = fig.axes[0]
    with plots._style():
        for i, (label, r) in enumerate(results.items()):
            ax.plot(np.arange(len(r.history)), r.history, marker=".",
                    color=plots.COLORS[i % len(plots.COLORS)], label=label)
        first = next(iter(results.values()))
        ax.set_xlabel("iteration")
        ax.set_ylabel(_objective_label(first))
        ax.legend()
    plots.save(fig, path)
    return path


def plot_probability_vs_range(configs, path, ranges_km=None, title="", task=None):
    """P(range) for several configs (dict label -> validated config), one compiled model."""
    from . import plots

    first = next(iter(configs.values()))
    if ranges_km is None:
        ranges_km = _build(_plain_config(first)).range_km
    r = np.asarray(ranges_km, float)
    curves = {label: (r, _evaluate_config(cfg, r, task, scan=False)[0])
              for label, cfg in configs.items()}
    fig = plots.probability_figure(curves, task=_task_label(first) if task is None else "",
                                   title=title)
    fig.axes[0].set_ylabel("P (chance removed)")
    plots.save(fig, path)
    return path


def _probability_figure(result):
    from . import plots

    s = result.summary
    c = s["curve"]
    r = np.asarray(c["range_km"])
    fig = plots.probability_figure({"initial": (r, np.asarray(c["initial"])),
                                    "optimal": (r, np.asarray(c["optimal"]))},
                                   task=s["task"], title=result.scenario)
    ax = fig.axes[0]
    with plots._style():
        for key, color, ls in (("range_km_initial", plots.COLORS[0], ":"),
                               ("range_km_optimal", plots.COLORS[1], ":")):
            r50 = s[key].get("0.5")
            if r50 is not None:
                ax.axvline(r50, color=color, lw=0.8, ls=ls)
        ax.set_ylabel("P (chance removed)")
    return fig


def _save(result, out, stem="optimize", ranges_km=None) -> list:
    import json

    from . import plots

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"out = {str(out)!r}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    if not result.summary or ranges_km is not None:
        result.summarize(ranges_km)
    conv = plot_convergence(result, out / f"{stem}-convergence.png",
                            f"{result.scenario}: {result.objective}".strip(": "))
    pvr = out / f"{stem}-p-vs-range.png"
    plots.save(_probability_figure(result), pvr)
    js = out / f"{stem}-result.json"
    result.files = [conv, pvr, js]
    js.write_text(json.dumps(result.to_dict(), indent=1) + "\n")
    return list(result.files)


def report(result: OptimizeResult, outdir, stem="optimize", ranges_km=None, start_config=None):
    """Print the before/after table and save the convergence and P-vs-range plots and the
    JSON (:meth:`OptimizeResult.save`). Returns the files written.

    ``start_config``: the starting config, for results made without one (``optimize``
    keeps it in ``config_initial``).
    """
    if start_config is not None and not result.config_initial:
        result.config_initial = _plain_config(start_config)
    files = result.save(outdir, stem, ranges_km)
    print(result.table())
    return files


__all__ = [
    "CHUNK",
    "CURVE_POINTS",
    "OptimizeResult",
    "PROBABILITIES",
    "SOLVERS",
    "STATUS",
    "check_params",
    "check_solver",
    "evaluation_count",
    "grid_search",
    "load_scenario",
    "objective_batch",
    "optimize",
    "plot_convergence",
    "plot_probability_vs_range",
    "report",
]
