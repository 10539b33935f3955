"""TTP metric, Johnson metric, target transfer probability functions and task tables.

TTP (Eqs 6.1, 6.8, 8.46-8.47): TTP_H = int sqrt(C_TGT / CTFH_sys(xi)) dxi over the band(s)
where CTFH_sys < C_TGT. On the log grid we work with d = ln(C_TGT / CTF_sys); band edges
are located *inside* grid intervals where d changes sign, or on both sides of the
interpolant's minimum where a band is narrower than one interval (see :func:`band_eval`).
The integrand is 1 at a band edge, so the metric and its gradient (including the boundary
term) are continuous in every parameter, with no staircase; the error is O(ds^4). The
evaluation works only on the intervals a band edge or the band limit cuts: in each valley
of CTF_sys (it falls to a minimum, then rises; usually one, a single band) binary
searches find them and prefix sums add the whole intervals, O(log n) per valley and range.

Johnson (Section 6.4): F_J = highest frequency where C_TGT > CTF_sys.
TTPF (Eqs 6.6-6.7): P = x^E/(1 + x^E), x = N/V50, E = 1.51 + 0.24 x, and the variants of
Appendix A (A-3, A-4), Appendix D (D.24) and the Johnson criteria (A-5).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ._numerics import first_argmax, materialise, safe_div, safe_log
from .grids import FrequencyGrid

#: exp() arguments of the integrand are clipped here: in-band values are far below (f =
#: sqrt(C/CTF) e^s <= e^15), and a low cap keeps 0 * inf out of masked-out gradients.
F_LOG_MAX = 50.0
CUBIC_SAFE = 60.0  # |ln CTF_sys| above which a node is taken as clipped (it carries no shape)
EDGE_SAFE_STEPS = 2  # safeguarded Newton/bisection steps for a band edge (no gradient)
EDGE_NEWTON_STEPS = 3  # plain Newton steps after them: these carry the implicit derivative
#: A safeguarded Newton step on t in [0, 1] this small is taken without the bracket test.
EDGE_STEP_AT_ROOT = 1e-9


class BandPrep(NamedTuple):
    """Range-independent part of the TTP integral for one CTF_sys curve on the grid.

    lnctf: ln CTF_sys at the nodes. coef: (4, n-1) monomial coefficients in t in [0, 1] of
    interval k's interpolant of ln CTF_sys: the cubic through nodes k-1..k+2 (ends
    extrapolated linearly), one-sided or the chord next to clipped values
    (|ln CTF| > CUBIC_SAFE, see :func:`_interpolant`). whole: Simpson's rule on each whole
    interval for F = exp(s - lnctf/2), the integrand in s being f = sqrt(C_TGT) F (midpoint
    from the same interpolant the band edges use).
    """

    lnctf: jnp.ndarray
    coef: jnp.ndarray
    whole: jnp.ndarray


def _interpolant(lnctf):
    """Monomial coefficients of each interval's interpolant (see BandPrep): a tuple of 4
    arrays (n-1,), stacked only by the caller (reading rows of a stacked array back would
    cost reverse mode a full-size padded cotangent per row).

    A clipped value (|ln CTF| > CUBIC_SAFE: beyond an optics cutoff, where CTF_sys is
    clipped at e^LOG_CTF_MAX) carries no shape. Where only the far node of the stencil on
    one side is clipped, the cubic shifts to the 4 nodes ending at the interval on the
    other side (one-sided: it follows the steep rise towards a cutoff, where the chord
    cuts across it and moved a band edge there by up to ~1 % of the frequency); where a
    node of the interval itself is clipped, or both outer ones, the chord.
    """
    pad = jnp.concatenate([3.0 * lnctf[:1] - 2.0 * lnctf[1:2], 2.0 * lnctf[:1] - lnctf[1:2], lnctf,
                           2.0 * lnctf[-1:] - lnctf[-2:-1], 3.0 * lnctf[-1:] - 2.0 * lnctf[-2:-1]])
    dmm, dm, d0, d1, d2, d3 = pad[:-5], pad[1:-4], lnctf[:-1], lnctf[1:], pad[4:-1], pad[5:]
    ok_mm, ok_m, ok_0, ok_1, ok_2, ok_3 = (jnp.abs(x) < CUBIC_SAFE
                                            for x in (dmm, dm, d0, d1, d2, d3))
    inner = ok_0 & ok_1
    left, right = inner & ok_mm & ok_m & ~ok_2, inner & ~ok_m & ok_2 & ok_3
    # every case is the cubic through t = -1, 0, 1, 2 on outer values replaced by the
    # one-sided cubic's (zero 4th difference) or the chord's (zero 2nd difference)
    # extrapolation: one formula, two selects
    centred = inner & ok_m & ok_2
    dm = jnp.where(centred | left, dm, jnp.where(right, 4.0 * (d0 + d2) - 6.0 * d1 - d3,
                                                  2.0 * d0 - d1))
    d2 = jnp.where(centred | right, d2, jnp.where(left, 4.0 * (d1 + dm) - 6.0 * d0 - dmm,
                                                   2.0 * d1 - d0))
    # Lagrange cubic through t = -1, 0, 1, 2 in monomial form
    c1 = -dm / 3.0 - d0 / 2.0 + d1 - d2 / 6.0
    c2 = dm / 2.0 - d0 + d1 / 2.0
    c3 = -dm / 6.0 + d0 / 2.0 - d1 / 2.0 + d2 / 6.0
    # not materialised: each consumer (whole-interval rule, the gathered cut intervals)
    # computes the few flops it needs from the (materialised) curve
    return d0, c1, c2, c3


def _poly(coef, t):
    """Value of the interval interpolants at t (Horner)."""
    return coef[0] + t * (coef[1] + t * (coef[2] + t * coef[3]))


def _big_f(coef, s_k, h, t):
    """F = exp(s - ln CTF_sys / 2) at t in interval k, from its interpolant (clipped)."""
    return jnp.exp(jnp.minimum(s_k + h * t - 0.5 * _poly(coef, t), F_LOG_MAX))


def _simpson(coef, s_k, h, a, b):
    """Simpson's rule for F over [a, b] (t units) of each interval, in s units."""
    return h * (b - a) / 6.0 * (_big_f(coef, s_k, h, a) + 4.0 * _big_f(coef, s_k, h, 0.5 * (a + b))
                                + _big_f(coef, s_k, h, b))


def band_prep(lnctf, grid: FrequencyGrid) -> BandPrep:
    """Precompute what :func:`band_eval` needs from a CTF_sys curve (once per design)."""
    s = jnp.asarray(grid.s)
    coef = _interpolant(lnctf)
    big_f = jnp.exp(jnp.minimum(s - 0.5 * lnctf, F_LOG_MAX))
    f_mid = _big_f(coef, s[:-1], grid.step, 0.5)
    whole = grid.step / 6.0 * (big_f[:-1] + 4.0 * f_mid + big_f[1:])
    return BandPrep(lnctf, jnp.stack(coef), whole)


def _edge(coef, level, rising, lo, hi, start):
    """t in [lo, hi] where each interval's interpolant crosses ``level`` (where it does).

    ``rising``: the interpolant goes from below ``level`` at t = lo to above it at t = hi.
    Safeguarded Newton from ``start`` keeps the bracket (no gradient: the start only); the
    final plain Newton steps give the implicit derivative dt = -dg/g' exactly. The
    arguments broadcast against each other (several problems solve as one).
    """
    a0, a1, a2, a3 = coef[0] - level, coef[1], coef[2], coef[3]
    shape = jnp.broadcast_shapes(jnp.shape(a0), jnp.shape(lo), jnp.shape(hi), jnp.shape(start))
    lo, hi, start = (jnp.broadcast_to(x, shape) for x in (lo, hi, start))
    t, lo, hi, g0 = (jax.lax.stop_gradient(x) for x in (start, lo, hi, (a0, a1, a2, a3)))
    bracket = lo, hi
    for _ in range(EDGE_SAFE_STEPS):
        g = _poly(g0, t)
        slope = g0[1] + t * (2.0 * g0[2] + 3.0 * t * g0[3])
        newton = t - safe_div(g, slope, 0.0)
        # at the root to rounding, g's sign is noise: a bracket moved by it could exclude
        # the root and send the step to the midpoint, so a step this small is taken as is
        small = jnp.abs(newton - t) <= EDGE_STEP_AT_ROOT
        up = (g < 0.0) == rising  # the root lies above t
        lo, hi = jnp.where(up & ~small, t, lo), jnp.where(up | small, hi, t)
        t = jnp.where(small | ((newton > lo) & (newton < hi)), newton, 0.5 * (lo + hi))
    for _ in range(EDGE_NEWTON_STEPS):
        g = a0 + t * (a1 + t * (a2 + t * a3))
        slope = a1 + t * (2.0 * a2 + 3.0 * t * a3)
        t = jnp.clip(t - safe_div(g, slope, 0.0), *bracket)
    return t


def _chord_root(coef, level):
    """t in [0, 1] where the chord of each interval's interpolant crosses ``level``."""
    return jnp.clip(safe_div(level - coef[0], coef[1] + coef[2] + coef[3], 0.5), 0.0, 1.0)


def _start_near_min(coef, level, t_min, p_min, rising):
    """Newton start for the crossing of ``level`` > p_min on the rising (t > t_min) or
    falling side of an interior minimum (:func:`_interior_min`): the root of the local
    parabola p_min + sqrt(D) (t - t_min)^2, exact as the level falls to p_min (no
    gradient)."""
    coef, level = jax.lax.stop_gradient((coef, level))
    half_curv = coef[2] + 3.0 * coef[3] * t_min  # p''(t_min)/2 = sqrt(D) > 0
    u = jnp.sqrt(jnp.maximum(level - p_min, 0.0) / jnp.maximum(half_curv, 1e-300))
    return jnp.where(rising, jnp.minimum(t_min + u, 1.0), jnp.maximum(t_min - u, 0.0))


def _interior_min(coef):
    """(t_min, p_min): each interval's interior minimum of its interpolant, t_min in (0, 1),
    and the interpolant there; p_min = +inf (t_min = 1/2) where there is none.

    p'(t) = a1 + 2 a2 t + 3 a3 t^2 = 0 with p'' = 2 sqrt(D) > 0, D = a2^2 - 3 a1 a3: the root
    (sqrt(D) - a2)/(3 a3), written -a1/(a2 + sqrt(D)) where a2 >= 0 (no cancellation, and
    the parabola's -a1/(2 a2) when a3 = 0). Brackets, classification and Newton starts only
    (no gradient).
    """
    c = jax.lax.stop_gradient(tuple(coef))
    a1, a2, a3 = c[1:]
    disc = a2 * a2 - 3.0 * a1 * a3
    pos = disc > 0.0
    root = jnp.sqrt(jnp.where(pos, disc, 1.0))
    t = jnp.where(a2 >= 0.0, safe_div(-a1, a2 + root, -1.0), safe_div(root - a2, 3.0 * a3, -1.0))
    has = pos & (t > 0.0) & (t < 1.0)
    t = jnp.where(has, t, 0.5)
    return t, jnp.where(has, _poly(c, t), jnp.inf)


def _next_to_node_min(lnctf):
    """Whether each interval has a local minimum of the node values ``lnctf`` at one of
    its nodes: only there can a band lie between two nodes above the level (a cubic that
    wiggles below its nodes on a monotone stretch of the curve makes no band; there the
    node values decide, as they do everywhere else)."""
    big = jnp.full((1,), jnp.inf)
    x = jnp.concatenate([big, jax.lax.stop_gradient(lnctf), big])
    low = (x[1:-1] <= x[:-2]) & (x[1:-1] <= x[2:])
    return low[:-1] | low[1:]


def _second_root(coef, level, r, lo):
    """The rising crossing of ``level`` in [lo, 1] of a cubic interpolant that crosses it
    falling at r (< lo): a root of the quadratic left by dividing p(t) - level by (t - r),
    in the form without cancellation. Exact in r, so its derivative is exact wherever r's
    is (:func:`_edge`); it grows like 1/sqrt(level - p_min) as the level falls to the
    interior minimum p_min."""
    a1, a2, a3 = coef[1], coef[2], coef[3]
    b1 = a2 + a3 * r  # p(t) - level = (t - r) (a3 t^2 + b1 t + b0)
    b0 = a1 + r * b1
    disc = b1 * b1 - 4.0 * a3 * b0
    pos = disc > 0.0
    root = jnp.where(pos, jnp.sqrt(jnp.where(pos, disc, 1.0)), 0.0)
    t = jnp.where(b1 >= 0.0, safe_div(-2.0 * b0, b1 + root, 1.0),
                  safe_div(root - b1, 2.0 * a3, 1.0))
    return jnp.clip(t, lo, 1.0)


def _interval_pieces(coef, end, whole, s_k, h, level, t_lim, dips, materialised=False):
    """Integral of F over the in-band part of each interval (t <= t_lim), and its top.

    coef, whole: the intervals' interpolants and whole-interval integrals (BandPrep); end:
    ln CTF_sys at each interval's upper node. In band: ln CTF_sys < level at a node (the
    node values decide, so that neighbouring intervals agree), or, between two nodes above
    the level, where the interpolant's interior minimum p_min lies below it: a band
    narrower than one interval (a "dip"), counted where ``dips`` (a mask that broadcasts,
    :func:`_next_to_node_min`). A piece runs from its entry (t = 0 when the lower node is
    in band, else the falling crossing) to its exit (t = 1 when the upper node is in band,
    else the rising crossing), cut at t_lim. Each interval solves one crossing
    (:func:`_edge`, exact implicit derivative): where p_min < level it is bracketed on its
    side of the minimum and started from the local parabola (:func:`_start_near_min`), so
    a dip's edges and an ordinary edge next to a minimum converge alike and a piece stays
    continuous where a dip's edge crosses a node; a dip's rising crossing follows from its
    falling one in closed form (:func:`_second_root`). The piece is integrated by the same
    Simpson rule. A dip's width grows like sqrt(level - p_min), so its integral goes
    continuously to 0 at the minimum; its derivative there is unbounded but finite for
    every level above it, and 0 at and below.
    Returns (integral in s units, top s or -inf if none). ``materialised``: the edges
    (shape (m, ...), m <= 16) are computed once, not again in each consumer.
    """
    in0, in1 = coef[0] < level, end < level
    t_min, p_min = _interior_min(coef)
    near = p_min < level
    dip = near & ~in0 & ~in1 & dips
    lo = jnp.where(near & in0, t_min, 0.0)
    hi = jnp.where(near & ~in0, t_min, 1.0)
    start = jnp.where(near, _start_near_min(coef, level, t_min, p_min, in0),
                      _chord_root(jax.lax.stop_gradient(coef), jax.lax.stop_gradient(level)))
    t_x = _edge(coef, level, in0, lo, hi, start)
    t_y = _second_root(coef, level, t_x, t_min)
    if materialised:
        t_x, t_y = materialise(jnp.stack([t_x, t_y]))
    t_a = jnp.where(in0, 0.0, t_x)
    t_b = jnp.minimum(jnp.where(in1, 1.0, jnp.where(in0, t_x, jnp.where(dip, t_y, 0.0))), t_lim)
    full = in0 & in1 & (t_lim >= 1.0)
    length = jnp.where(~full & (in0 | in1 | dip), jnp.maximum(t_b - t_a, 0.0), 0.0)
    part = jnp.where(length > 0.0, _simpson(coef, s_k, h, t_a, t_a + length), 0.0)
    value = jnp.where(full, whole, part)
    top = jnp.where(full, s_k + h, jnp.where(length > 0.0, s_k + h * t_b, -jnp.inf))
    return value, top


def _band_limit(grid: FrequencyGrid, magnification, band_limit):
    """ln f_eye of the band limit and t_lim in [0, 1] per interval (1 below, 0 above)."""
    s_k = jnp.asarray(grid.s)[:-1]
    if band_limit is None:
        return None, jnp.ones_like(s_k)
    s_lim = jnp.log(jnp.asarray(band_limit, float) / magnification)
    s_k = jnp.reshape(s_k, (1,) * max(s_lim.ndim - 1, 0) + s_k.shape)  # (batch, 1) limits
    return s_lim, jnp.clip((s_lim - s_k) / grid.step, 0.0, 1.0)


def _result(pieces, top, log_contrast, magnification):
    """(TTP, F_J) from the summed F integral and the top of the highest in-band piece."""
    ttp = magnification * jnp.exp(0.5 * log_contrast) * jnp.maximum(pieces, 0.0)
    ok = jnp.isfinite(top)
    f_j = jnp.where(ok, magnification * jnp.exp(jnp.where(ok, top, 0.0)), 0.0)
    return ttp, f_j


@functools.partial(jax.jit, static_argnums=(3,))
def _band_eval_dense(prep: BandPrep, log_contrast, magnification, grid: FrequencyGrid,
                     band_limit=None):
    """:func:`band_eval` for one scalar level by evaluating every grid interval.

    The definition that :func:`band_eval` reproduces with work on the few cut intervals
    only; kept to test that (values and gradients) and as the readable form of the rule.
    """
    s_k = jnp.asarray(grid.s)[:-1]
    _, t_lim = _band_limit(grid, magnification, band_limit)
    value, top = _interval_pieces(prep.coef, prep.lnctf[1:], prep.whole, s_k, grid.step,
                                  log_contrast, t_lim, _next_to_node_min(prep.lnctf))
    return _result(jnp.sum(value), jnp.max(top), log_contrast, magnification)


#: Up to this many pieces per level are summed and compared by unrolled elementwise ops: a
#: reduction over so short an axis is slow on XLA CPU (and pulls its producers into it).
UNROLLED_PIECES = 4


def _sum_pieces(x, axis=0):
    """Sum over the pieces axis (unrolled when short, see :data:`UNROLLED_PIECES`)."""
    if x.shape[axis] > UNROLLED_PIECES:
        return jnp.sum(x, axis=axis)
    parts = [jnp.take(x, i, axis=axis) for i in range(x.shape[axis])]
    return functools.reduce(jnp.add, parts)


def _first_max(top):
    """(index, value) of the first maximum of ``top`` (m, R) over its pieces axis 0."""
    if top.shape[0] > UNROLLED_PIECES:
        best = jnp.argmax(top, axis=0)
        return best, jnp.take_along_axis(top, best[None], axis=0)[0]
    best, value = jnp.zeros(top.shape[1:], dtype=int), top[0]
    for i in range(1, top.shape[0]):
        up = top[i] > value
        best, value = jnp.where(up, i, best), jnp.where(up, top[i], value)
    return best, value


def _pick(x, best, axis=0):
    """x at piece ``best`` along ``axis`` (the pieces axis of x; best broadcasts against
    the remaining axes after it)."""
    if x.shape[axis] > UNROLLED_PIECES:
        at = jnp.expand_dims(best, tuple(range(axis + 1)))
        return jnp.take_along_axis(x, at, axis=axis).squeeze(axis)
    out = jnp.take(x, 0, axis=axis)
    for i in range(1, x.shape[axis]):
        out = jnp.where(best == i, jnp.take(x, i, axis=axis), out)
    return out


def _pieces_at(idx, valid, coef, end, t_lim, levels, grid, jac):
    """In-band integral and top of the cut intervals ``idx`` (m, R: m per level) of each level.

    Returns (value (R,), top (R,), derivatives): with ``jac`` the derivatives of value and
    top with respect to coef (4, R, n), t_lim (R, n) and the level (R,), assembled from each
    piece's local derivative (pieces are independent: one JVP per input direction).
    Levels are the minor axis, so that the arithmetic vectorises over them.
    """
    n, r = coef.shape[1], levels.shape[0]
    table = jnp.concatenate([coef, jnp.stack([end, t_lim, jnp.asarray(grid.s)[:-1]])])
    # one row gather of a per-interval table (separate element gathers are slow on CPU)
    rows = jnp.moveaxis(table.T[idx], -1, 0)  # (7, m, R)
    c_k, e_k, t_k, s_k = rows[:4], rows[4], rows[5], rows[6]
    lev = jnp.broadcast_to(levels[None, :], idx.shape)

    def pieces(c, t, level):
        v, top = _interval_pieces(c, e_k, jnp.zeros_like(t), s_k, grid.step, level, t, True,
                                  materialised=idx.shape[0] <= UNROLLED_PIECES)
        return jnp.where(valid, v, 0.0), jnp.where(valid, top, -jnp.inf)

    if not jac:
        v, top = pieces(c_k, t_k, lev)
        return _sum_pieces(v), _first_max(top)[1], ()
    # one linearisation, its linear map vmapped over the 6 unit directions (4 coefficients,
    # t_lim, level)
    (v, top), linear = jax.linearize(pieces, c_k, t_k, lev)
    best, top_best = _first_max(top)
    eye = jnp.eye(6)[:, :, None, None]
    units = (eye[:, :4] * jnp.ones_like(c_k)[None], eye[:, 4] * jnp.ones_like(t_k)[None],
             eye[:, 5] * jnp.ones_like(t_k)[None])
    dv, dtop = jax.vmap(lambda u: linear(*u))(units)  # (6, m, R)
    cols = jnp.broadcast_to(jnp.arange(r)[None, :], idx.shape)
    gc = jnp.zeros((4, r, n)).at[:, cols, idx].add(dv[:4])
    gt = jnp.zeros((r, n)).at[cols, idx].add(dv[4])
    i_best = _pick(idx, best)
    at_best = _pick(dtop, best, axis=1)  # (6, R)
    hc = jnp.zeros((4, r, n)).at[:, jnp.arange(r), i_best].add(at_best[:4])
    ht = jnp.zeros((r, n)).at[jnp.arange(r), i_best].add(at_best[4])
    return _sum_pieces(v), top_best, ((gc, gt, _sum_pieces(dv[5])), (hc, ht, at_best[5]))


def _peaks(lnctf, levels):
    """(c, peak): ln CTF_sys with the nodes above every level flattened (c = min(lnctf,
    max(levels) + 1): what lies above all levels cannot change a band), and the nodes of c
    where it stops rising (or stays level) and starts to fall, except the end of a level
    start. Between two such nodes (or one and an end) c falls to its minimum and then
    rises, a valley, whose band at a level is one run of nodes, or, below every node, at
    most a dip next to the lowest node (a band inside one interval,
    :func:`_interior_min`). Every node where the last change was a rise and the next is a
    fall is one of them (a node after a fall and a level stretch may be too: splitting a
    valley leaves two). A curve with none has a single band at every level."""
    c = jnp.minimum(lnctf, jnp.max(levels) + 1.0)
    d = jnp.sign(jnp.diff(c))
    first = first_argmax(d != 0.0)  # the first change; a fall there ends a level start
    k = jnp.arange(1, d.size)
    no = jnp.zeros(1, bool)
    return c, jnp.concatenate([no, (d[:-1] >= 0.0) & (d[1:] < 0.0) & (k != first), no])


def _valley_count(lnctf, levels):
    """How many valleys ln CTF_sys has at these levels (see :func:`_peaks`)."""
    return 1 + jnp.sum(_peaks(lnctf, levels)[1])


def _valley(coef, lnctf, t_lim, levels, c, peak, prefix, below, lo, first, grid, jac, limited):
    """The band of each level inside one valley of the curve (see :func:`_peaks`): the one
    from node ``lo`` to the next peak (or the last node). ``prefix``: the prefix sums of the
    whole-interval integrals; ``below``: how many intervals lie wholly below the band limit
    (both the curve's, not the valley's). Returns (the next valley's first node, the
    band's (integral, top) at each level, and with ``jac`` its derivative parts).

    In the valley a level's band is one run of nodes [a, b]: binary searches on the
    valley's falling and rising branches find a and b; the full intervals [a, hi) (hi =
    min(b, intervals below the band limit)) add a difference of prefix sums, and only the
    entry (a - 1) and exit (b) intervals inside the valley are cut. A level below every
    node of the valley (a > b) can only have a dip next to its lowest node m: the entry
    and exit pieces are then the two intervals beside it (m - 1 and m). The ``first``
    valley also takes the band-limit interval when both its nodes are in band
    (``limited``, static: without a band limit that piece is never cut and is not
    evaluated). O(log n) per level.
    """
    n = coef.shape[1]
    k = jnp.arange(n + 1)
    hi_node = jnp.min(jnp.where(peak & (k > lo), k, n))
    m = first_argmax(jnp.where((k >= lo) & (k <= hi_node), -c, -jnp.inf))
    # the valley's branches over all nodes, extended flat beyond it (monotone throughout)
    left = jnp.where(k < lo, c[lo], jnp.where(k <= m, c, c[m]))
    right = jnp.where(k > hi_node, c[hi_node], jnp.where(k >= m, c, c[m]))
    a = jnp.maximum(jnp.searchsorted(-left, -levels, side="right", method="scan_unrolled"), lo)
    b = jnp.minimum(jnp.searchsorted(right, levels, side="left", method="scan_unrolled") - 1,
                    hi_node)
    hi = jnp.minimum(b, below)
    some = a <= b
    entry = jnp.where(some, jnp.maximum(a - 1, 0), jnp.maximum(m - 1, 0))
    leave = jnp.where(some, jnp.minimum(b, n - 1), jnp.minimum(m, n - 1))
    valid = [jnp.where(some, a > lo, m > lo) & (t_lim[entry] > 0.0),
             jnp.where(some, b < hi_node, m < hi_node) & (t_lim[leave] > 0.0)]
    idx = [entry, leave]
    if limited:
        k_lim = jnp.minimum(below, n - 1)
        valid.append(first & (below < n) & (t_lim[k_lim] > 0.0) & (c[k_lim] < levels)
                     & (c[k_lim + 1] < levels))
        idx.append(jnp.broadcast_to(k_lim, levels.shape))
    valid, idx = jnp.stack(valid), jnp.stack(idx)
    value, cut_top, deriv = _pieces_at(idx, valid, coef, lnctf[1:], t_lim, levels, grid, jac)
    has_full = hi > a
    total = jnp.where(has_full, prefix[jnp.clip(hi, 0, n)] - prefix[jnp.clip(a, 0, n)], 0.0)
    top = jnp.maximum(cut_top, jnp.where(has_full, jnp.asarray(grid.s)[jnp.clip(hi, 0, n)],
                                         -jnp.inf))
    if not jac:
        return hi_node, (total + value, top)
    j = jnp.arange(n)[None]
    full = has_full[:, None] & (j >= a[:, None]) & (j < hi[:, None])
    return hi_node, (total + value, top), (full, deriv, cut_top)


def _add_valley(acc, new, jac):
    """One curve's bands of the valleys so far with the next valley's (:func:`_valley`):
    integrals add and the top is the highest; with the derivative parts (``jac``), those
    of the integral add and those of the top come from the valley whose cut piece is
    highest."""
    if not jac:
        return acc[0] + new[0], jnp.maximum(acc[1], new[1])
    (value, top), (full, ((gc, gt, gl), (hc, ht, hl)), cut_top) = acc
    (v2, top2), (full2, ((gc2, gt2, gl2), (hc2, ht2, hl2)), cut_top2) = new
    up = cut_top2 > cut_top  # (R,): the new valley holds the highest cut piece
    tops = (jnp.where(up[None, :, None], hc2, hc), jnp.where(up[:, None], ht2, ht),
            jnp.where(up, hl2, hl))
    return ((value + v2, jnp.maximum(top, top2)),
            (full | full2, ((gc + gc2, gt + gt2, gl + gl2), tops),
             jnp.maximum(cut_top, cut_top2)))


def _band_batch(coef, lnctf, whole, t_lim, levels, grid, jac, limited):
    """:func:`_band_sums` for a batch of curves (leading axis): the bands of every valley
    (:func:`_valley`), one valley of every curve at a time, for as many valleys as the
    batch's curve with the most has (usually one, a single band; a curve with fewer adds
    empty valleys, whose pieces are not valid)."""
    c, peak = jax.vmap(_peaks)(lnctf, levels)
    count = 1 + jnp.max(jnp.sum(peak, axis=1))
    # what does not depend on the valley, once: prefix sums of the whole intervals and the
    # intervals wholly below the band limit (0 .. below - 1)
    prefix = jax.vmap(lambda w: jnp.concatenate(
        [jnp.zeros(1), jax.lax.associative_scan(jnp.add, w)]))(whole)
    below = jnp.sum(t_lim >= 1.0, axis=1)

    def valley(lo, first):
        out = jax.vmap(functools.partial(_valley, grid=grid, jac=jac, limited=limited),
                       in_axes=(0,) * 9 + (None,))(coef, lnctf, t_lim, levels, c, peak,
                                                   prefix, below, lo, first)
        return out[0], out[1:] if jac else out[1]

    def step(state):
        i, lo, acc = state
        lo, new = valley(lo, i == 0)
        return i + 1, lo, jax.vmap(functools.partial(_add_valley, jac=jac))(acc, new)

    # the start: integrals and derivative parts 0, tops -inf, nothing full; made from the
    # batch's values, so that under shard_map the loop's carry varies like its outputs
    seed = jnp.zeros_like(levels[:, 0] + lnctf[:, 0] + coef[:, 0, 0] + whole[:, 0]
                          + t_lim[:, 0])

    def filled(x, value=0.0):
        ones = (1,) * (len(x.shape) - 1)
        return jnp.broadcast_to(seed.reshape((-1,) + ones) + value, x.shape).astype(x.dtype)

    # the shapes of a valley's output (:func:`_valley`, :func:`_pieces_at`), written out
    # rather than found by tracing the valley once more
    (b, r), n = levels.shape, coef.shape[2]
    lo = filled(jax.ShapeDtypeStruct((b,), int))
    per_level = jax.ShapeDtypeStruct((b, r), float)
    per_interval = jax.ShapeDtypeStruct((b, r, n), float)
    value, top = filled(per_level), filled(per_level, -jnp.inf)
    if jac:
        parts = (filled(jax.ShapeDtypeStruct((b, 4, r, n), float)), filled(per_interval),
                 filled(per_level))
        none = ((value, top), (filled(jax.ShapeDtypeStruct((b, r, n), bool)), (parts, parts),
                               filled(per_level, -jnp.inf)))
    else:
        none = value, top
    return jax.lax.while_loop(lambda state: state[0] < count, step, (0, lo, none))[2]


@functools.cache
def _band_core(grid: FrequencyGrid, jac: bool, limited: bool):
    """:func:`_band_batch` whose vmap folds the new batch axis into the existing one."""

    @jax.custom_batching.custom_vmap
    def core(coef, lnctf, whole, t_lim, levels):
        return _band_batch(coef, lnctf, whole, t_lim, levels, grid, jac, limited)

    @core.def_vmap
    def _rule(axis_size, in_batched, *args):
        args = [x if b else jnp.broadcast_to(x, (axis_size,) + x.shape)
                for x, b in zip(args, in_batched)]
        flat = core(*(x.reshape((-1,) + x.shape[2:]) for x in args))
        out = jax.tree.map(lambda y: y.reshape((axis_size, -1) + y.shape[1:]), flat)
        return out, jax.tree.map(lambda _: True, out)

    return core


@functools.partial(jax.custom_jvp, nondiff_argnums=(5, 6))
def _band_sums(coef, lnctf, whole, t_lim, levels, grid, limited):
    """(integral of F over the band, top s of the band) at each level, for a batch of
    curves (leading axis; ``levels`` (batch, R)).

    Equal to summing :func:`_interval_pieces` over every interval
    (``_band_eval_dense``), but only the cut intervals (a band edge, a dip or the band-limit
    cut inside them, found valley by valley: :func:`_band_batch`) run the edge solve and
    partial Simpson rule; wholly in-band intervals add their prepared whole-interval
    integrals. The derivative (custom JVP) is assembled from each cut piece's local
    derivative, so it equals the dense rule's and works in reverse mode.
    """
    return _band_core(grid, False, limited)(coef, lnctf, whole, t_lim, levels)


@_band_sums.defjvp
def _band_sums_jvp(grid, limited, primals, tangents):
    coef, lnctf, whole, t_lim, levels = primals
    d_coef, _, d_whole, d_tlim, d_lev = tangents  # node values only classify intervals
    out, (full, ((gc, gt, gl), (hc, ht, hl)), cut_top) = _band_core(grid, True, limited)(
        coef, lnctf, whole, t_lim, levels)
    # the top moves only when a cut piece holds it (a full interval's top is a grid node)
    moves = (out[1] == cut_top).astype(float)
    d_value = (jnp.einsum("brn,bn->br", full.astype(float), d_whole)
               + jnp.einsum("bcrn,bcn->br", gc, d_coef)
               + jnp.einsum("brn,bn->br", gt, d_tlim) + gl * d_lev)
    d_top = moves * (jnp.einsum("bcrn,bcn->br", hc, d_coef)
                     + jnp.einsum("brn,bn->br", ht, d_tlim) + hl * d_lev)
    return out, (d_value, d_top)


@functools.partial(jax.jit, static_argnums=(3,))
def band_eval(prep: BandPrep, log_contrast, magnification, grid: FrequencyGrid, band_limit=None):
    """TTP and Johnson cutoff for target contrast exp(log_contrast) on a prepared curve.

    With d = ln(C_TGT/CTF_sys) and f(s) = exp(d/2 + s) the integrand in s
    (dxi = SMAG e^s ds), ln CTF_sys is interpolated on each grid interval by the cubic
    through the 4 nearest nodes (one-sided or the chord next to clipped values,
    |ln CTF| > CUBIC_SAFE). A band edge is the root of that interpolant (safeguarded
    Newton); a band narrower than one grid interval, where the interpolant dips below the
    level between two nodes above it, is found from the interpolant's interior minimum
    with a root on each side (:func:`_interval_pieces`). Every in-band piece of an interval,
    whole or partial (edge, band-limit cut, dip), is integrated by Simpson's rule on the
    same interpolant: O(h^4) overall. Because one rule covers whole and partial intervals,
    TTP stays continuous when an edge crosses a grid node, and the integrand is 1
    (f = e^s) at an edge, so TTP is smooth in every parameter; it rises from 0 at the
    interpolant's minimum like sqrt(log_contrast - min ln CTF_sys) (finite derivative above
    the minimum, 0 at and below it). Only the cut and dip intervals run the edge solve
    (:func:`_band_sums`): two per valley of the curve (usually one) and the band-limit
    interval, O(log n) work per valley and level.
    ``log_contrast``: a scalar or a 1-D array of levels (e.g. one per range).
    Returns (ttp, f_j) in cy/mrad (object space), shaped like ``log_contrast``; f_j = 0
    when there is no band.
    """
    batch = jax.tree.map(lambda x: x[None], prep)
    limit = None if band_limit is None else jnp.reshape(jnp.asarray(band_limit, float), (1,))
    ttp, f_j = band_eval_batch(batch, log_contrast, magnification, grid, limit)
    return ttp[0], f_j[0]


@functools.partial(jax.jit, static_argnums=(3,))
def band_eval_batch(preps: BandPrep, log_contrast, magnification, grid: FrequencyGrid,
                    band_limits=None):
    """:func:`band_eval` for a batch of prepared curves (leading axis, e.g. H and V) at the
    same levels and magnification, as one traced computation (a vmap of
    :func:`band_eval` would trace it twice).

    ``band_limits``: None, or one band limit per curve (cy/mrad; inf: no cut). Returns
    (ttp, f_j), each (batch,) + the shape of ``log_contrast``.
    """
    log_contrast = jnp.asarray(log_contrast, float)
    b, n = preps.coef.shape[0], preps.coef.shape[2]
    limits = None if band_limits is None else jnp.asarray(band_limits, float)[:, None]
    _, t_lim = _band_limit(grid, magnification, limits)
    levels = jnp.broadcast_to(jnp.reshape(log_contrast, (1, -1)), (b, log_contrast.size))
    value, top = _band_sums(preps.coef, preps.lnctf, preps.whole,
                            jnp.broadcast_to(t_lim, (b, n)), levels, grid,
                            band_limits is not None)
    shape = (b,) + log_contrast.shape
    return _result(value.reshape(shape), top.reshape(shape),
                   jnp.broadcast_to(log_contrast, shape), magnification)


def band_integral(d, magnification, grid: FrequencyGrid, band_limit=None):
    """TTP and F_J from d = ln(C_TGT/CTF_sys) on the grid nodes (see :func:`band_eval`)."""
    return band_eval(band_prep(-d, grid), 0.0, magnification, grid, band_limit)


# --- target transfer probability functions -------------------------------------------

VARIANT_V50 = {"appendix-a": 20.8, "appendix-d": 28.0, "johnson": 6.98}

#: Each TTPF variant's (shift, E0, E1): x = max(N - shift, 0)/V50, E = E0 + E1 x,
#: P = x^E/(1 + x^E) (see :func:`ttpf`).
TTPF_FORMS = {
    "default": (0.0, 1.51, 0.24),  # Eqs 6.6-6.7
    "appendix-a": (2.6, 1.33, 0.33),
    "appendix-d": (0.0, 1.33, 0.23),  # D.24
    "johnson": (1.6, 1.33, 0.23),  # A-5 (N_J, N50)
}
TTPF_VARIANTS = tuple(TTPF_FORMS)


def _ttpf_form(variant):
    if variant not in TTPF_FORMS:
        raise ValueError(f"ttpf variant={variant!r}: use one of {', '.join(TTPF_VARIANTS)}")
    return TTPF_FORMS[variant]


def _logistic(x, exponent):
    """x^E / (1 + x^E), computed as sigmoid(E ln x): no overflow for huge N/V50, 0 at x = 0."""
    return jax.nn.sigmoid(exponent * safe_log(x, 1e-300))


def ttpf(n, v50, variant="default"):
    """Probability of task performance (chance removed) for N cycles and task V50.

    variant: "default" (Eqs 6.6-6.7: E = 1.51 + 0.24 N/V50), "appendix-a" (A-3, A-4:
    N - 2.6, E = 1.33 + 0.33 N/V50), "appendix-d" (D.24: E = 1.33 + 0.23 N/V50) or
    "johnson" (A-5: N_J - 1.6, E = 1.33 + 0.23 N/N50). Shifted N is not allowed below 0.
    """
    shift, e0, e1 = _ttpf_form(variant)
    n = jnp.asarray(n, float)
    x = (n if shift == 0.0 else jnp.maximum(n - shift, 0.0)) / v50
    return _logistic(x, e0 + e1 * x)


#: Newton steps of :func:`ttpf_cycles` (7 reach the root to rounding for every p in
#: [1e-15, 1 - 1e-15]).
TTPF_INVERSE_STEPS = 12


def ttpf_cycles(p, v50, variant="default", xp=jnp):
    """The cycles N (N_J for "johnson") at which :func:`ttpf` equals p, for p in (0, 1).

    Solves E(x) ln x = ln(p / (1 - p)), x = (N - shift)/V50, for u = ln x by Newton's
    method: h(u) = (E0 + E1 e^u) u is strictly increasing (h' = E0 + E1 e^u (1 + u) >=
    E0 - E1 e^-2 > 0), so the root is unique; the start min(L/E0, 4) lies left of it for
    p < 1/2 and right of it for p > 1/2, and :data:`TTPF_INVERSE_STEPS` steps reach it.
    ``xp``: the array namespace (numpy for host-side callers). No derivative is defined
    through the fixed steps.
    """
    shift, e0, e1 = _ttpf_form(variant)
    logit = xp.log(p) - xp.log1p(-p)
    u = xp.minimum(logit / e0, 4.0)
    for _ in range(TTPF_INVERSE_STEPS):
        eu = e1 * xp.exp(u)
        u = u - ((e0 + eu) * u - logit) / (e0 + eu * (1.0 + u))
    return shift + v50 * xp.exp(u)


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
    "detect-low-clutter": {
        "v50": 2.0, "p_chance": 0.0,
        "description": "Low clutter thermal detect (Fig 6.3)"},
    "detect-medium-clutter": {
        "v50": 4.6, "p_chance": 0.0,
        "description": "Medium clutter thermal detect (Fig 6.4)"},
    "recognize-tank-truck-apc": {
        "v50": 14.5, "p_chance": 1 / 3,
        "description": "Recognize tank/truck/APC (Fig 6.5)"},
    "recognize-tracked-wheeled-truck": {
        "v50": 16.9, "p_chance": 1 / 3,
        "description": "Recognize truck / wheeled-armored / tracked-armored (Fig 6.6)"},
    "identify-12-target": {
        "v50": 23.3, "p_chance": 1 / 12,
        "description": "ID 12-target set (Fig 6.7)"},
    "identify-9-target": {
        "v50": 20.0, "p_chance": 1 / 9,
        "description": "ID 9-target set (Fig 6.8)"},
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
