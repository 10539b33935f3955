"""The augmented Lagrangian for inequality constraints g(design) >= 0 of a design search.

A few outer rounds, each a warm-started inner solve of the unit-box objective plus
sum_k (max(0, lambda_k - rho g_k)^2 - lambda_k^2) / (2 rho) (:func:`penalty`), the
multipliers then updated lambda <- max(0, lambda - rho g) (:func:`run`). The g_k are
dimensionless (:class:`ttpjax.design.Constraint`), rho and lambda too, in units of the
normalised objective.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

__all__ = ["FEASIBLE", "ROUNDS", "penalty", "run"]

#: Outer rounds when constraints are present and ``outer_rounds`` is not given.
ROUNDS = 6
#: g >= -FEASIBLE counts as satisfied when deciding to stop the outer rounds.
FEASIBLE = 1e-6


def penalty(g, lam, rho):
    """The augmented Lagrangian term of constraints ``g`` (>= 0 feasible), multipliers
    ``lam`` and weight ``rho``: sum (max(0, lam - rho g)^2 - lam^2) / (2 rho)."""
    return jnp.sum(jnp.maximum(0.0, lam - rho * g) ** 2 - lam**2) / (2.0 * rho)


def run(inner, feasibility, w, lam, rho, rounds, verbose=False):
    """Outer rounds of inner solves from the starts ``w`` [n_starts, n] with multipliers
    ``lam`` [n_starts, n_constraints].

    Args:
        inner: ``inner(w, lam) -> (w, f, iterations, reason, history, iterates)``, vmapped
            over starts.
        feasibility: ``feasibility(w) -> g`` [n_starts, n_constraints] (numpy).
        w, lam: the starting points and multipliers.
        rho: the penalty weight.
        rounds: at most this many rounds; with no constraints, one.
        verbose: print min g and the multipliers after each round.

    Returns:
        (w, lam, reason, iterations summed over rounds, [history per round],
        [iterates per round]).
    """
    n_c = lam.shape[1]
    iters = np.zeros(w.shape[0], int)
    hists, paths = [], []
    for r in range(rounds):
        w, _, k, reason, hist, path = inner(w, lam)
        iters += np.asarray(k)
        hists.append(np.asarray(hist))
        paths.append(np.asarray(path))
        if not n_c:
            break
        g = feasibility(w)
        lam = jnp.maximum(0.0, lam - rho * jnp.asarray(g))
        if verbose:
            print(f"AL round {r}: min g = {g.min():.3g}, lambda = {np.asarray(lam)[0]}")
        if np.all(g >= -FEASIBLE) and r >= 1:
            break
    return w, lam, reason, iters, hists, paths
