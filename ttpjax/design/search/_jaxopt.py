"""The jaxopt solver family of the design search: box-constrained, on the unit box w in [0, 1]^n.

* ``"lbfgsb"``: jaxopt LBFGSB with box bounds (:data:`MAX_LINESEARCH` line-search trials
  per iteration, 10 curvature pairs);
* ``"projected-gradient"``: jaxopt ProjectedGradient (accelerated, backtracking) with
  ``projection_box``.

Each is driven step by step inside one ``lax.while_loop`` so that the objective and the
iterates are recorded in fixed-size buffers; the stopping tests are those of
:mod:`~ttpjax.design.search._common`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import jaxopt

from ._common import STALL_STEPS, stall

__all__ = ["MAX_LINESEARCH", "SOLVERS", "run"]

SOLVERS = ("lbfgsb", "projected-gradient")
MAX_LINESEARCH = 10  # jaxopt LBFGSB line-search trials per iteration (jaxopt's default: 30)


def run(fun, vg, w0, args, solver, max_steps, tol):
    """One search from the unit-box start ``w0``: (w_opt, f_opt, iterations, reason,
    history, iterates); ``fun``/``vg`` the minimised function and its value_and_grad, reason
    an index of :data:`~ttpjax.design.search._common.STATUS`, history [max_steps + 1] the
    minimised function and iterates [max_steps + 1, n] the unit-box point at each iteration
    (NaN after the last)."""
    hist0 = jnp.full((max_steps + 1,), jnp.nan)
    path0 = jnp.full((max_steps + 1, w0.shape[0]), jnp.nan).at[0].set(w0)
    zero = jnp.array(0)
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
        k, w, st, hist, path, reason, ref, count = c
        return (k < max_steps) & (reason == 0)

    def body(c):
        k, w, st, hist, path, reason, ref, count = c
        w, st = s.update(w, st, bounds, args)
        fv = st.value if solver == "lbfgsb" else fun(w, args)
        ref, count = stall(fv, ref, count, tol)
        reason = jnp.where(st.error <= tol, 1, jnp.where(count >= STALL_STEPS, 2, 0))
        return (k + 1, w, st, hist.at[k + 1].set(fv), path.at[k + 1].set(w), reason, ref,
                count)

    k, w, st, hist, path, reason, _, _ = jax.lax.while_loop(
        cond, body, (zero, w0, state, hist0, path0, zero, f0, zero))
    f = hist[k]
    return w, f, k, reason, hist, path
