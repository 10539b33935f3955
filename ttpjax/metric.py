"""TTP metric, Johnson metric, target transfer probability functions and task tables.

TTP (Eqs 6.1, 6.8, 8.46-8.47): TTP_H = int sqrt(C_TGT / CTFH_sys(xi)) dxi over the band(s)
where CTFH_sys < C_TGT. On the log grid we work with d = ln(C_TGT / CTF_sys); band edges
are located *inside* grid intervals where d changes sign (see :func:`band_integral`). The
integrand is 1 at a band edge, so the metric and its gradient (including the boundary
term) are continuous in every parameter, with no staircase; the error is O(ds^4).

Johnson (Section 6.4): F_J = highest frequency where C_TGT > CTF_sys.
TTPF (Eqs 6.6-6.7): P = x^E/(1 + x^E), x = N/V50, E = 1.51 + 0.24 x, and the variants of
Appendix A (A-3, A-4), Appendix D (D.24) and the Johnson criteria (A-5).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ._numerics import safe_div, safe_log
from .grids import FrequencyGrid


def _cubic(dm, d0, d1, d2, t):
    """Lagrange cubic through d at t = -1, 0, 1, 2, and its derivative, at t."""
    a = -t * (t - 1.0) * (t - 2.0) / 6.0
    b = (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0
    c = -(t + 1.0) * t * (t - 2.0) / 2.0
    e = (t + 1.0) * t * (t - 1.0) / 6.0
    da = -(3.0 * t**2 - 6.0 * t + 2.0) / 6.0
    db = (3.0 * t**2 - 4.0 * t - 1.0) / 2.0
    dc = -(3.0 * t**2 - 2.0 * t - 2.0) / 2.0
    de = (3.0 * t**2 - 1.0) / 6.0
    return dm * a + d0 * b + d1 * c + d2 * e, dm * da + d0 * db + d1 * dc + d2 * de


#: exp() arguments of the integrand are clipped here: in-band values are far below (f =
#: sqrt(C/CTF) e^s <= e^15), and a low cap keeps 0 * inf out of masked-out gradients.
F_LOG_MAX = 50.0
CUBIC_SAFE = 60.0  # |ln CTF_sys| above which a 4-node stencil is not trusted (clipped)


class BandPrep(NamedTuple):
    """Range-independent part of the TTP integral for one CTF_sys curve on the grid.

    lnctf: ln CTF_sys at the nodes; stencil: (lnctf at k-1, k, k+1, k+2) per interval k
    (ends extrapolated linearly); trusted: whether interval k's stencil is free of clipped
    values (cubic interpolation there, linear otherwise); big_f: F = exp(s - lnctf/2) at the
    nodes, so that the integrand in s is f = sqrt(C_TGT) F; whole: Simpson's rule for F on
    each whole interval (midpoint from the same interpolant the band edges use).
    """

    lnctf: jnp.ndarray
    stencil: tuple
    trusted: jnp.ndarray
    big_f: jnp.ndarray
    whole: jnp.ndarray


def band_prep(lnctf, grid: FrequencyGrid) -> BandPrep:
    """Precompute what :func:`band_eval` needs from a CTF_sys curve (once per design)."""
    s = jnp.asarray(grid.s)
    h = grid.step
    pad = jnp.concatenate([2.0 * lnctf[:1] - lnctf[1:2], lnctf, 2.0 * lnctf[-1:] - lnctf[-2:-1]])
    stencil = (pad[:-3], lnctf[:-1], lnctf[1:], pad[3:])
    trusted = jnp.max(jnp.abs(jnp.stack(stencil)), axis=0) < CUBIC_SAFE
    big_f = jnp.exp(jnp.minimum(s - 0.5 * lnctf, F_LOG_MAX))
    mid = _interp(stencil, trusted, 0.5)
    f_mid = jnp.exp(jnp.minimum(s[:-1] + 0.5 * h - 0.5 * mid, F_LOG_MAX))
    whole = h / 6.0 * (big_f[:-1] + 4.0 * f_mid + big_f[1:])
    return BandPrep(lnctf, stencil, trusted, big_f, whole)


def _interp(stencil, trusted, t):
    """Value at t in [0, 1] of interval k's cubic (trusted) or linear interpolant."""
    cubic, _ = _cubic(*stencil, t)
    return jnp.where(trusted, cubic, stencil[1] + (stencil[2] - stencil[1]) * t)


def band_eval(prep: BandPrep, log_contrast, magnification, grid: FrequencyGrid, band_limit=None):
    """TTP and Johnson cutoff for target contrast exp(log_contrast) on a prepared curve.

    With d = ln(C_TGT/CTF_sys) and f(s) = exp(d/2 + s) the integrand in s
    (dxi = SMAG e^s ds), d is interpolated on each grid interval by the cubic through the 4
    nearest nodes (linear next to clipped values, |ln CTF| > CUBIC_SAFE). A band edge is
    the root of that interpolant (two Newton steps from the linear guess); every in-band
    piece of an interval, whole or partial (edge, band-limit cut), is integrated by
    Simpson's rule on the same interpolant: O(h^4) overall. Because one rule covers whole
    and partial intervals, TTP stays continuous when an edge crosses a grid node, and the
    integrand is 1 (f = e^s) at an edge, so TTP is smooth in every parameter. A band
    narrower than one grid interval (both edges inside it) is missed.
    Returns (ttp, f_j) in cy/mrad (object space); f_j = 0 when there is no band.
    """
    s = jnp.asarray(grid.s)
    h = grid.step
    d = log_contrast - prep.lnctf
    inside = d > 0.0
    s_lim = (jnp.inf if band_limit is None
             else jnp.log(jnp.asarray(band_limit, float) / magnification))
    below = s[1:] <= s_lim  # interval k lies wholly below the band limit
    in0, in1 = inside[:-1], inside[1:]
    full = in0 & in1 & below
    sqrt_c = jnp.exp(0.5 * log_contrast)

    # Partial intervals (band edges, the interval holding the band limit), evaluated on
    # every interval and masked: cheaper on CPU than gathering the few that matter.
    partial = ((in0 != in1) | (in0 & ~below)) & (s[:-1] < s_lim)
    dst = tuple(log_contrast - x for x in prep.stencil)
    dm, d0, d1, d2 = dst
    s_k = s[:-1]
    t_lim = jnp.clip((s_lim - s_k) / h, 0.0, 1.0)
    cross = in0 != in1
    t_nat = jnp.where(cross, d0 / jnp.where(cross, d0 - d1, 1.0), 0.5)  # in [0, 1] if cross
    t_cub = t_nat
    for _ in range(2):
        val, slope = _cubic(dm, d0, d1, d2, t_cub)
        t_cub = jnp.clip(t_cub - safe_div(val, slope, 0.0), 0.0, 1.0)
    t_nat = jnp.where(prep.trusted & cross, t_cub, t_nat)
    t_a = jnp.where(in0, 0.0, t_nat)
    t_b = jnp.minimum(jnp.where(in1, 1.0, jnp.where(in0, t_nat, 0.0)), t_lim)
    length = jnp.where(partial & (in0 | in1), jnp.maximum(t_b - t_a, 0.0), 0.0)

    def fval(t):
        return jnp.exp(jnp.minimum(0.5 * _interp(dst, prep.trusted, t) + s_k + h * t, F_LOG_MAX))

    simpson = h * length / 6.0 * (fval(t_a) + 4.0 * fval(0.5 * (t_a + t_b)) + fval(t_b))
    pieces = sqrt_c * jnp.sum(jnp.where(full, prep.whole, 0.0))
    pieces = pieces + jnp.sum(jnp.where(length > 0.0, simpson, 0.0))
    ttp = magnification * jnp.maximum(pieces, 0.0)

    # Johnson cutoff: the top of the highest in-band piece.
    top_full = jnp.max(jnp.where(full, s[1:], -jnp.inf))
    top_part = jnp.max(jnp.where(length > 0.0, s_k + h * t_b, -jnp.inf))
    top = jnp.maximum(top_full, top_part)
    ok = jnp.isfinite(top)
    f_j = jnp.where(ok, magnification * jnp.exp(jnp.where(ok, top, 0.0)), 0.0)
    return ttp, f_j


def band_integral(d, magnification, grid: FrequencyGrid, band_limit=None):
    """TTP and F_J from d = ln(C_TGT/CTF_sys) on the grid nodes (see :func:`band_eval`)."""
    return band_eval(band_prep(-d, grid), 0.0, magnification, grid, band_limit)


# --- target transfer probability functions -------------------------------------------

TTPF_VARIANTS = ("default", "appendix-a", "appendix-d", "johnson")
VARIANT_V50 = {"appendix-a": 20.8, "appendix-d": 28.0, "johnson": 6.98}


def _logistic(x, exponent):
    """x^E / (1 + x^E), computed as sigmoid(E ln x): no overflow for huge N/V50, 0 at x = 0."""
    return jax.nn.sigmoid(exponent * safe_log(x, 1e-300))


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
