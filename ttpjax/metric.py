"""TTP metric, Johnson metric, target transfer probability functions and task tables.

TTP (Eqs 6.1, 6.8, 8.46-8.47): TTP_H = int sqrt(C_TGT / CTFH_sys(xi)) dxi over the band(s)
where CTFH_sys < C_TGT. On the log grid we work with d = ln(C_TGT / CTF_sys), linear
between nodes; band edges are located *inside* grid intervals where d changes sign, and
each interval's piece of the integral is integrated in closed form
(the integrand exp(d/2) dxi = SMAG exp(d/2 + s) ds is exponential in s on the interval).
The integrand is 1 at a band edge, so the metric and its gradient (including the boundary
term) are continuous in every parameter; the error is O(ds^2) with no staircase.

Johnson (Section 6.4): F_J = highest frequency where C_TGT > CTF_sys.
TTPF (Eqs 6.6-6.7): P = x^E/(1 + x^E), x = N/V50, E = 1.51 + 0.24 x, and the variants of
Appendix A (A-3, A-4), Appendix D (D.24) and the Johnson criteria (A-5).
"""

from __future__ import annotations

import jax.numpy as jnp

from ._numerics import safe_div, safe_pow
from .grids import FrequencyGrid


def _expm1_over_x(x):
    """(e^x - 1)/x with the limit 1 at x = 0 (grad-safe)."""
    small = jnp.abs(x) < 1e-6
    xs = jnp.where(small, 1.0, x)
    return jnp.where(small, 1.0 + 0.5 * x + x * x / 6.0, jnp.expm1(xs) / xs)


def band_integral(d, magnification, grid: FrequencyGrid, band_limit=None):
    """TTP from the log ratio d = ln(C_TGT/CTF_sys) on the grid nodes (last axis).

    Returns (ttp, f_j): the TTP metric, cy/mrad (Eq 6.1), and the Johnson cutoff F_J, the
    highest band edge, cy/mrad (0 when there is no band). ``band_limit`` (cy/mrad, object
    space) optionally truncates the band (Appendix A: integrate to the half-sample rate).
    """
    s = jnp.asarray(grid.s)
    h = grid.step
    d0, d1 = d[..., :-1], d[..., 1:]
    up0, up1 = d0 > 0.0, d1 > 0.0
    t_cross = safe_div(d0, d0 - d1, 0.5)  # where d crosses 0 in [0, 1], if it does
    t_a = jnp.where(up0, 0.0, jnp.where(up1, t_cross, 1.0))
    t_b = jnp.where(up1, 1.0, jnp.where(up0, t_cross, 0.0))
    if band_limit is not None:
        s_lim = jnp.log(jnp.asarray(band_limit, float) / magnification)
        t_lim = jnp.clip((s_lim[..., None] - s[:-1]) / h, 0.0, 1.0)
        t_b = jnp.minimum(t_b, t_lim)
    length = jnp.maximum(t_b - t_a, 0.0)
    q0 = 0.5 * d0 + s[:-1]
    dq = 0.5 * (d1 - d0) + h
    piece = h * jnp.exp(jnp.minimum(q0 + dq * t_a, 700.0)) * _expm1_over_x(dq * length) * length
    ttp = magnification * jnp.sum(jnp.where(length > 0.0, piece, 0.0), axis=-1)

    edge_s = jnp.where(up0 & ~up1, s[:-1] + h * t_cross, -jnp.inf)
    top = jnp.max(edge_s, axis=-1)
    top = jnp.where(d[..., -1] > 0.0, s[-1], top)
    if band_limit is not None:
        top = jnp.minimum(top, s_lim)
    f_j = jnp.where(jnp.isfinite(top), magnification * jnp.exp(jnp.where(jnp.isfinite(top), top, 0.0)), 0.0)
    return ttp, f_j


# --- target transfer probability functions -------------------------------------------

TTPF_VARIANTS = ("default", "appendix-a", "appendix-d", "johnson")
VARIANT_V50 = {"appendix-a": 20.8, "appendix-d": 28.0, "johnson": 6.98}


def _logistic(x, exponent):
    xe = safe_pow(x, exponent)
    return xe / (1.0 + xe)


def ttpf(n, v50, variant="default"):
    """Probability of task performance (chance removed) for N cycles and task V50.

    variant: "default" (Eqs 6.6-6.7: E = 1.51 + 0.24 N/V50), "appendix-a" (A-3, A-4:
    N - 2.6, E = 1.33 + 0.33 N/V50), "appendix-d" (D.24: E = 1.33 + 0.23 N/V50) or
    "johnson" (A-5: N_J - 1.6, E = 1.33 + 0.23 N/N50). Shifted N is not allowed below 0.
    """
    n = jnp.asarray(n, float)
    if variant == "default":
        x = n / v50
        return _logistic(x, 1.51 + 0.24 * x)
    if variant == "appendix-a":
        x = jnp.maximum(n - 2.6, 0.0) / v50
        return _logistic(x, 1.33 + 0.33 * x)
    if variant == "appendix-d":
        x = n / v50
        return _logistic(x, 1.33 + 0.23 * x)
    if variant == "johnson":
        x = jnp.maximum(n - 1.6, 0.0) / v50
        return _logistic(x, 1.33 + 0.23 * x)
    raise ValueError(f"ttpf variant={variant!r}: use one of {', '.join(TTPF_VARIANTS)}")


def remove_chance(p_measured, p_chance, mistakes=False):
    """Model probability from a measured one (Eq 6.11; Eq A-6 with the 0.1 mistake rate)."""
    top = 0.9 if mistakes else 1.0
    return (p_measured - p_chance) / (top - p_chance)


def add_chance(p_model, p_chance, mistakes=False):
    """Predicted measured probability from the model one (Eqs 6.12-6.13)."""
    top = 0.9 if mistakes else 1.0
    return p_model * (top - p_chance) + p_chance


# --- task difficulty tables ----------------------------------------------------------

#: Table 6.2: V50 with chance removed, and the chance probability of the task's choices.
TASK_PRESETS = {
    "detect-low-clutter": {"v50": 2.0, "p_chance": 0.0, "description": "Low clutter thermal detect (Fig 6.3)"},
    "detect-medium-clutter": {"v50": 4.6, "p_chance": 0.0, "description": "Medium clutter thermal detect (Fig 6.4)"},
    "recognize-tank-truck-apc": {"v50": 14.5, "p_chance": 1 / 3, "description": "Recognize tank/truck/APC (Fig 6.5)"},
    "recognize-tracked-wheeled-truck": {"v50": 16.9, "p_chance": 1 / 3, "description": "Recognize truck / wheeled-armored / tracked-armored (Fig 6.6)"},
    "identify-12-target": {"v50": 23.3, "p_chance": 1 / 12, "description": "ID 12-target set (Fig 6.7)"},
    "identify-9-target": {"v50": 20.0, "p_chance": 1 / 9, "description": "ID 9-target set (Fig 6.8)"},
}

#: Table 6.1: factor raising an N50 fitted with chance included to one with chance removed.
N50_CHANCE_MULTIPLIER = {3: 1.79, 4: 1.43, 5: 1.3, 6: 1.23, 8: 1.16, 10: 1.12, 12: 1.1, 20: 1.05}

#: Section 6.4: TTP value is about 2.7 times the Johnson metric where both predict well.
TTP_PER_JOHNSON_CYCLE = 2.7


def v50_from_johnson_n50(n50, choices):
    """V50 for the TTP model from a Johnson N50 fitted with chance included (Section 6.4)."""
    if choices not in N50_CHANCE_MULTIPLIER:
        raise ValueError(
            f"choices={choices!r}: Table 6.1 lists {sorted(N50_CHANCE_MULTIPLIER)} choices"
        )
    return n50 * N50_CHANCE_MULTIPLIER[choices] * TTP_PER_JOHNSON_CYCLE
