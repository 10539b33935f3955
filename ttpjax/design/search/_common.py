"""What every solver family of the design search shares: the minimised unit-box objective
and the stopping tests.

The minimised function is -objective / |objective(start)| (+ penalties in the same units,
+ the augmented Lagrangian term of the constraints) on the unit box w in [0, 1]^n
(:class:`ttpjax.design.FreeParam` maps w to physical values), so tolerances are relative.
Every solver stops on the same tests (:data:`STATUS`): projected gradient on the unit box
<= tol, or an objective that improved by less than tol over :data:`STALL_STEPS` steps (an
optimum on a kink, where no gradient test passes).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ..._dispatch import flat_jit
from ..objectives import objective_value
from ..problem import constraint_values, design_config, design_scenario
from . import _lagrangian

STALL_STEPS = 5  # stop when the objective improved by < tol (relative) over this many steps
BOUND_MARGIN = 0.02  # logit-space solvers (and random starts) keep this far inside the box
#: Why a search stopped (OptimizeResult.status), by the reason code of a solver loop.
STATUS = ("max_steps reached (not converged)",
          "converged: gradient test (projected gradient on the unit box <= tol)",
          f"converged: objective improved by < tol over {STALL_STEPS} steps (a kink or the "
          "grid's noise floor)")


def split(problem):
    """(dyn, static) of a problem's (config, spec): the array leaves (the config's numbers
    and the constraint numbers: traced arguments) and the rest (strings, ints, the
    problem's structure: hashed into the compile cache key)."""
    return eqx.partition((problem._cfg, problem.spec), eqx.is_array)


def unit_objective(w, args, static):
    """Minimised function on the unit box: -objective/scale + penalties + AL terms.

    args = (array part of (config, spec), scale, rho, lambda); ``static`` is the non-array
    part (:func:`split`), closed over so that solvers may pass args through lax control
    flow. Returns (f, objective in physical units).
    """
    dyn, scale, rho, lam = args
    config, spec = eqx.combine(dyn, static)
    params = spec.params
    theta = jnp.stack([p.from_unit(w[i]) for i, p in enumerate(params)])
    cfg = design_config(theta, config, spec)
    obj = objective_value(design_scenario(cfg, spec), spec.objective, spec.grid)
    f = -obj / scale
    if spec.penalties:
        f = f + sum(jnp.asarray(p.value(cfg), float) for p in spec.penalties) / scale
    if spec.constraints:
        g = jnp.stack([jnp.asarray(c.value(cfg), float) for c in spec.constraints])
        f = f + _lagrangian.penalty(g, lam, rho)
    return f, obj


@flat_jit
def unit_value_and_grad(w, args, static):
    """The one compiled model evaluation of a problem: ((f, objective), df/dw)."""
    return jax.value_and_grad(unit_objective, has_aux=True)(w, args, static)


@flat_jit
def feasibility(w, dyn, static):
    """g_k (>= 0 feasible) of every constraint at the unit-box point ``w``."""
    config, spec = eqx.combine(dyn, static)
    theta = jnp.stack([p.from_unit(w[i]) for i, p in enumerate(spec.params)])
    return constraint_values(theta, config, spec)


def proj_grad_norm(w, g):
    """Norm of the projected gradient on [0, 1]^n (zero components pushing out of the box)."""
    step = jnp.clip(w - g, 0.0, 1.0) - w
    return jnp.linalg.norm(step)


def stall(f, ref, count, tol):
    """Objective-stall test: (ref, count) after a step to f (minimised, normalised ~ -1).

    ``ref`` is the objective at the last step that improved on it by more than
    tol |ref|; ``count`` the steps since. After :data:`STALL_STEPS` such steps the objective
    has improved by less than tol (relative) over that many steps: an optimum on a kink
    (a TTP band edge, the peak normalisation of a boost, see
    :mod:`ttpjax.design.objectives`) or the frequency grid's noise floor, where the
    gradient test cannot pass.
    """
    better = f < ref - tol * jnp.maximum(jnp.abs(ref), 1e-300)
    return jnp.where(better, f, ref), jnp.where(better, 0, count + 1)
