"""The optimistix solver family of the design search: quasi-Newton on u = logit(w).

* ``"bfgs"``: optimistix BFGS on the unconstrained u = logit(w) (the bounds can never be
  crossed, the user never sees u), with a step length that can grow
  (:class:`GrowingStep`) and steps capped in u: plain optimistix BFGS (backtracking
  Armijo) crawls from a start on a bound, see :class:`TrustRegionBFGS`;
* ``"lbfgs"``: optimistix L-BFGS on u, the same step control.

A start on (or within :data:`~ttpjax.design.search._common.BOUND_MARGIN` of) a bound is
moved that far inside (:func:`optx_start`). Each solver is driven step by step inside one
``lax.while_loop`` (fixed-size buffers of the objective and the iterates), with the
stopping tests of :mod:`~ttpjax.design.search._common` evaluated on w.
"""

from __future__ import annotations

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx

from ._common import BOUND_MARGIN, STALL_STEPS, proj_grad_norm, stall

__all__ = ["LBFGS_HISTORY", "MAX_LOGIT_STEP", "SOLVERS", "U_CLIP", "TrustRegionBFGS",
           "TrustRegionLBFGS", "run"]

SOLVERS = ("bfgs", "lbfgs")
U_CLIP = 12.0  # |u| <= 12 for logit-space starts: w within 6e-6 of a bound
MAX_LOGIT_STEP = 3.0  # largest step of the logit-space solvers in u per iteration
LBFGS_HISTORY = 10  # curvature pairs kept by the "lbfgs" solver


def _sigmoid(u):
    return jax.nn.sigmoid(u)


def _logit(w):
    w = jnp.clip(w, _sigmoid(-U_CLIP), _sigmoid(U_CLIP))
    return jnp.log(w) - jnp.log1p(-w)


def optx_start(w0):
    """Unit-box start for the logit-space solvers: at least BOUND_MARGIN from each bound.

    u = logit(w) puts a bound at u = -+inf, where df/du = w (1 - w) df/dw vanishes: a start
    on the bound (a boost gain of 1, a fill factor of 1) would never move. The margin is
    2% of the unit box, i.e. 2% of ln(high/low) for a log-scaled parameter (boost gain on
    [1, 6]: 1 -> 1.0365); an interior start further inside is used as given.
    """
    return jnp.clip(w0, BOUND_MARGIN, 1.0 - BOUND_MARGIN)


class CappedNewtonDescent(optx.AbstractDescent):
    """optimistix's Newton descent with each step clipped to |du|_inf <= MAX_LOGIT_STEP.

    A growing step (:class:`GrowingStep`) could otherwise take one huge step in u into the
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


class StepState(eqx.Module):
    step_size: jax.Array


class GrowingStep(optx.AbstractSearch):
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
        return StepState(jnp.array(1.0))

    def step(self, first_step, y, y_eval, f_info, f_eval_info, state):
        predicted = f_info.compute_grad_dot(y_eval - y)
        actual = f_eval_info.as_min() - f_info.as_min()
        accept = first_step | (actual <= self.accept_ratio * predicted)
        steep = ~first_step & (predicted < 0) & (actual < self.grow_ratio * predicted)
        t = state.step_size
        back = jnp.where(t < 1.0, jnp.minimum(1.0, self.grow * t), t)
        t_ok = jnp.where(steep, self.grow * t, back)
        t_new = jnp.where(accept, t_ok, self.shrink * t)
        return t_new, accept, optx.RESULTS.successful, StepState(t_new)


class GrowingStepQuasiNewton(eqx.Module):
    """The fields and constructor that :class:`TrustRegionBFGS` and
    :class:`TrustRegionLBFGS` share: optimistix's max-norm termination on (rtol, atol),
    the inverse-Hessian form, the capped Newton descent and the growing step."""

    rtol: float
    atol: float
    norm: Callable
    use_inverse: bool
    descent: CappedNewtonDescent
    search: GrowingStep
    verbose: Callable

    def __init__(self, rtol, atol):
        self.rtol = rtol
        self.atol = atol
        self.norm = optx.max_norm
        self.use_inverse = True
        self.descent = CappedNewtonDescent(optx.NewtonDescent(), MAX_LOGIT_STEP)
        self.search = GrowingStep()
        self.verbose = lambda **_: None


class TrustRegionBFGS(GrowingStepQuasiNewton, optx.AbstractBFGS):
    """optimistix BFGS (inverse-Hessian form) whose step length comes from
    :class:`GrowingStep` instead of ``optx.BacktrackingArmijo``, with Newton steps capped
    in u (:class:`CappedNewtonDescent`).

    Why: near a bound, f(u) = -objective(sigmoid(u)) is exponentially flat and *concave*
    in u (sigmoid is convex for w < 1/2). There the curvature pair has s.y < 0, so BFGS
    skips every Hessian update, the inverse Hessian stays the identity and the step is
    -step_size df/du with df/du ~ w df/dw ~ 2e-2 df/dw. Backtracking Armijo starts every
    line search at step_size 1 and can only shrink it: optimistix BFGS crawled from the
    boost-gain bound (100 iterations, gain 1.000 -> 1.047; LBFGSB: 3.068). The growing step
    crosses the flat region in a few steps; the BFGS update itself is optimistix's.
    """


class TrustRegionLBFGS(GrowingStepQuasiNewton, optx.AbstractLBFGS):
    """optimistix L-BFGS (:data:`LBFGS_HISTORY` pairs) with the same growing, capped step."""

    history_length: int = LBFGS_HISTORY


def optx_solver(solver, tol):
    cls = TrustRegionBFGS if solver == "bfgs" else TrustRegionLBFGS
    return cls(rtol=tol, atol=tol * 1e-2)


def run(fun, w0, args, solver, max_steps, tol):
    """One search from the unit-box start ``w0``: (w_opt, f_opt, iterations, reason,
    history, iterates); ``fun`` the minimised function of w, reason an index of
    :data:`~ttpjax.design.search._common.STATUS`, history [max_steps + 1] the minimised
    function and iterates [max_steps + 1, n] the unit-box point at each iteration (NaN
    after the last)."""
    hist0 = jnp.full((max_steps + 1,), jnp.nan)
    path0 = jnp.full((max_steps + 1, w0.shape[0]), jnp.nan)
    zero = jnp.array(0)
    # optimistix quasi-Newton on u = logit(w); a start within BOUND_MARGIN of a bound is
    # moved to that margin (see optx_start), and the step length is set by a search that
    # can grow it (see TrustRegionBFGS).
    u0 = _logit(optx_start(w0))
    ofun = lambda u, a: (fun(_sigmoid(u), a), None)  # noqa: E731
    s = optx_solver(solver, tol)
    tags = frozenset()
    f_struct = jax.ShapeDtypeStruct((), u0.dtype)
    state = s.init(ofun, u0, args, {}, f_struct, None, tags)
    # the state may hold non-array leaves (L-BFGS keeps a jaxpr in its Hessian operator):
    # carry only its arrays through the loop, as optimistix's own iterate does
    dyn0, static_state = eqx.partition(state, eqx.is_array)

    def cond(c):
        k, u, st, hist, path, reason, ref, count = c
        return (k < max_steps) & (reason == 0)

    def body(c):
        k, u, dyn, hist, path, reason, ref, count = c
        st = eqx.combine(dyn, static_state)
        f_before = st.f_info.f
        u, st, _ = s.step(ofun, u, args, {}, st, tags)
        # the stall test counts accepted steps only (a rejected step leaves f)
        f = st.f_info.f
        ref = jnp.where(k == 0, f, ref)  # step 0 only evaluates the start
        ref2, count2 = stall(f, ref, count, tol)
        moved = (k > 0) & (f != f_before)
        ref, count = jnp.where(moved, ref2, ref), jnp.where(moved, count2, count)
        # the gradient test of the box solvers, on w = sigmoid(u): df/du = w (1 - w) df/dw
        # vanishes near either bound whether or not the optimum is there, so neither a
        # small df/du nor optimistix's Cauchy test (tiny steps) shows convergence
        w = _sigmoid(u)
        g_w = st.f_info.grad / jnp.maximum(w * (1.0 - w), 1e-300)
        grad_ok = (k > 0) & (proj_grad_norm(w, g_w) <= tol)
        reason = jnp.where(grad_ok, 1, jnp.where(count >= STALL_STEPS, 2, 0))
        dyn, _ = eqx.partition(st, eqx.is_array)
        return k + 1, u, dyn, hist.at[k].set(f), path.at[k].set(w), reason, ref, count

    k, u, _, hist, path, reason, _, _ = jax.lax.while_loop(
        cond, body, (zero, u0, dyn0, hist0, path0, zero, jnp.asarray(0.0, u0.dtype), zero))
    w = _sigmoid(u)
    f = fun(w, args)
    # history[0] is f at the (nudged) start, history[k] f at the result
    kept = jnp.arange(max_steps + 1) <= k
    hist = jnp.where(kept, hist, jnp.nan).at[k].set(f)
    path = jnp.where(kept[:, None], path, jnp.nan).at[k].set(w)
    return w, f, k, reason, hist, path
