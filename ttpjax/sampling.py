"""Sampling artifacts: out-of-band spurious response ratio and sampling factor (Section 7).

    SRRH_out = int_{nu/2}^{2.5 nu} sqrt( sum_{n=+-1,+-2} [Hpre(xi - n nu) Hpost(xi)]^2 ) dxi
               / int_0^{2.5 nu} |Hsys(xi)| dxi                                       (Eq 7.3)
    N_sampled = N_resolved sqrt(1 - 0.58 SRRH_out) sqrt(1 - 0.58 SRRV_out)          (Eq 7.5)

Hpost here includes the eye MTF at xi/SMAG (Section 7.2: Hpost = Helec Hdsp Heye) and
Hsys = Hpre Hpost is the transfer response. Overlapping replicas add root-sum-square.
Integrals run in t = xi/nu on fixed nodes (so they are smooth in the pitch): a per-interval
cubic rule that splits sign-change intervals at their roots (:func:`abs_integral`), with
graded nodes where the eye MTF is singular at f = 0.
MTFs are even functions of frequency (tests/test_mtf.py::test_even), which lets the four
replicas share one evaluation of the pre-sample chain.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ._numerics import materialise, materialise_rows, safe_div, safe_sqrt
from .eye import observer_mtf
from .system import System, chain_mtf

#: Nodes per nu in t = xi/nu. The rule (:func:`abs_integral`) is O(h^4) on smooth stretches
#: and splits every sign-change interval at the local cubic's root, so the kinks of |sinc|
#: products cost nothing in order; a kink of a tabulated (piecewise-linear) MTF stays O(h^2)
#: locally.
SRR_PER_NU = 48

#: Panel ends in t of the uniform part: the lower limit of the spurious integral at 1/2 and
#: the cusps of the even-extended replicas Hpre(|t - n|) at t = 1 and 2; every panel gets
#: one-sided end stencils.
_PANEL_ENDS = (0.5, 1.0, 2.0, 2.5)

#: The transfer integral's first panel [0, 1/2] runs in u with t = u^GRADING / 2, on
#: SRR_PER_NU intervals (so no step in t exceeds the uniform one): the eye MTF goes as
#: exp(-c |f|^0.75) at f = 0 (Eq D.16's exponent e0 < 1), which would leave the uniform rule
#: O(h^1.75). Against 1280 nodes per nu this panel is then within 6e-7 (Exp 25, parity
#: design 0); t = u^3/2 on half as many intervals is 2e-5 to 4e-5 off.
GRADING = 2

#: Stencil shifts of the per-interval cubic: interval k reads nodes k + s, s in _SHIFTS.
_SHIFTS = tuple(range(-2, 4))


def _stencil_weights(ends):
    """[4, len(_SHIFTS), intervals]: the cubic of interval k in its local s = (t - t_k)/h has
    coefficients sum_s w[c, s, k] q[k + s]; ``ends`` are the panels' node indices, and the
    intervals next to a panel end use one-sided stencils (nodes k..k+3 or k-2..k+1)."""
    n_int = ends[-1] - ends[0]
    offset = np.full(n_int, -1)  # interior: nodes k-1..k+2
    for a, b in zip(ends[:-1], ends[1:]):
        if b - a < 3:
            raise ValueError(f"SRR rule: a panel of {b - a} intervals (need >= 3)")
        offset[a - ends[0]], offset[b - 1 - ends[0]] = 0, -2
    weights = np.zeros((4, len(_SHIFTS), n_int))
    for o in (-1, 0, -2):
        vander = np.array([[float(o + i) ** c for c in range(4)] for i in range(4)])
        inv = np.linalg.inv(vander)  # coefficients = inv @ values at s = o..o+3
        ks = np.nonzero(offset == o)[0]
        for i in range(4):
            weights[:, _SHIFTS.index(o + i), ks] = inv[:, i, None]
    return weights


@functools.lru_cache(maxsize=4)
def _srr_rule(per_nu: int = SRR_PER_NU):
    """Static pieces of the SRR rule for ``per_nu`` nodes per nu (even, >= 6).

    t: uniform nodes on [1/2, 5/2]; u: graded nodes of [0, 1/2] (t = u^GRADING / 2, u on
    [0, 1] in per_nu steps); extended: [0, 4.5] with the uniform step; weights of the
    uniform part and of the graded panel (:func:`_stencil_weights`).
    """
    if per_nu % 2 or per_nu < 6:
        raise ValueError(f"SRR per_nu={per_nu}: need an even number >= 6")
    ends = [int(round(e * per_nu)) for e in _PANEL_ENDS]
    t = np.arange(ends[0], ends[-1] + 1) / per_nu
    u = np.arange(per_nu + 1) / per_nu
    extended = np.arange(int(4.5 * per_nu) + 1) / per_nu
    return t, u, extended, _stencil_weights(ends), _stencil_weights([0, per_nu]), per_nu


def abs_integral(q, weights, step):
    """int |q| dt from node values q on a uniform grid (step h), O(h^4).

    Each interval's cubic (coefficients from the static stencil ``weights``) is integrated
    exactly; where q changes sign between the interval's nodes the cubic is split at its
    root (3 Newton steps from the chord's root) and the two parts enter with their own
    signs. The integrand vanishes at the root, so the root's derivative drops out and
    gradients keep the rule's order. The derivative is a custom JVP: the gradient in q
    (:func:`abs_integral_and_gradient`) is computed with the value, so reverse mode
    transposes one dot product instead of every stencil slice.
    """
    return _abs_integral(q, _Weights(weights), float(step))


class _Weights:
    """Static stencil weights as a nondiff argument of a custom JVP: hashed and compared
    by value, so that every trace with the same rule hits the same caches."""

    def __init__(self, weights):
        self.weights = np.asarray(weights, dtype=float)
        self._key = (self.weights.shape, self.weights.tobytes())

    def __hash__(self):
        return hash(self._key)

    def __eq__(self, other):
        return isinstance(other, _Weights) and self._key == other._key


@functools.partial(jax.custom_jvp, nondiff_argnums=(1, 2))
def _abs_integral(q, weights, step):
    cubics = _interval_cubics(q, weights.weights)
    return _value(*_whole_and_part(cubics), cubics[1], step)


@_abs_integral.defjvp
def _abs_integral_jvp(weights, step, primals, tangents):
    value, grad = abs_integral_and_gradient(primals[0], weights.weights, step)
    return value, jnp.sum(grad * tangents[0])


def _interval_cubics(q, weights):
    """Per interval: the cubic's coefficients (c0..c3), whether q changes sign, and the
    root s in [0, 1] (3 Newton steps from the chord's root; 1/2 where there is none)."""
    n_int = weights.shape[-1]
    pad = jnp.pad(q, (-_SHIFTS[0], _SHIFTS[-1]))
    cols = [pad[j: j + n_int] for j in range(len(_SHIFTS))]
    # every stencil holds the interval's own two nodes: the cubic is q there (s = 0, 1)
    c0, end = q[:-1], q[1:]
    c1, c2, c3 = (sum(w[j] * col for j, col in enumerate(cols) if np.any(w[j]))
                  for w in weights[1:])
    change = c0 * end < 0.0
    s = safe_div(c0, c0 - end, 0.5)
    for _ in range(3):
        p = c0 + s * (c1 + s * (c2 + s * c3))
        dp = c1 + s * (2.0 * c2 + s * 3.0 * c3)
        s = jnp.clip(s - safe_div(p, dp, 0.0), 0.0, 1.0)
    return (c0, c1, c2, c3), change, jnp.where(change, s, 0.5)


def _whole_and_part(cubics):
    """Each interval's cubic integrated over [0, 1] and over [0, s] (in the local s)."""
    (c0, c1, c2, c3), _, s = cubics
    return (c0 + c1 / 2.0 + c2 / 3.0 + c3 / 4.0,
            s * (c0 + s * (c1 / 2.0 + s * (c2 / 3.0 + s * c3 / 4.0))))


def _value(whole, part, change, step):
    """h sum_k |whole_k|, or |part_k| + |whole_k - part_k| where interval k changes sign."""
    return step * jnp.sum(jnp.where(change, jnp.abs(part) + jnp.abs(whole - part),
                                    jnp.abs(whole)))


def abs_integral_and_gradient(q, weights, step):
    """(:func:`abs_integral` of q, its gradient in q), both as plain (primal) arrays.

    With the roots s_k held (their derivative drops out), interval k contributes
    |sum_c m_c c_c| with moments m_c = 1/(c+1) (no sign change), or |part| + |whole - part|
    with the part's moments s^(c+1)/(c+1); d/dc_c is sign x moment, and the stencil carries
    it back to the nodes: dI/dq_j = h sum_{k, s: k+s=j} sum_c g_c[k] w[c, s, k].
    """
    cubics = _interval_cubics(q, weights)
    _, change, s = cubics
    whole, part = _whole_and_part(cubics)
    # the root (3 Newton steps) and the integrals feed all four rows of g: computed once
    s, whole, part = materialise(jnp.stack([s, whole, part]))
    sw, sp, sr = jnp.sign(whole), jnp.sign(part), jnp.sign(whole - part)
    g = []
    for c in range(4):  # moments of s'^c over [0, 1] and [0, s]
        m_whole, m_part = 1.0 / (c + 1), s ** (c + 1) / (c + 1)
        g.append(step * jnp.where(change, sp * m_part + sr * (m_whole - m_part), sw * m_whole))
    g = materialise(jnp.stack(g))  # read by all six stencil shifts below
    n_int = weights.shape[-1]
    grad = jnp.zeros(n_int + len(_SHIFTS) - 1)
    for j, shift in enumerate(_SHIFTS):
        terms = [weights[c][j] * g[c] for c in range(1, 4) if np.any(weights[c][j])]
        if shift == 0:
            terms.append(g[0])  # c0 is the node itself
        if terms:
            grad = grad + jnp.pad(sum(terms), (j, len(_SHIFTS) - 1 - j))
    return _value(whole, part, change, step), grad[-_SHIFTS[0]: -_SHIFTS[0] + n_int + 1]


def _mirrored(a, start, count):
    """a[|i|] for i = start .. start + count - 1 (static slices; a is even about index 0)."""
    if start >= 0:
        return a[start: start + count]
    return jnp.concatenate([a[-start:0:-1], a[: start + count]])


def spurious_response_ratio(pre, post, pitch_mrad, observer, luminance_fL, magnification):
    """SRR_out in one direction (Eq 7.3/7.4); pitch in mrad (nu = 1/pitch cy/mrad).

    Both integrals run in t = xi/nu (the 1/nu of dxi cancels): the spurious one and the
    transfer one above t = 1/2 on uniform nodes, the transfer one below t = 1/2 on graded
    nodes (:data:`GRADING`). MTFs are even in frequency, so the replicas Hpre(xi - n nu) are
    one evaluation of the pre-sample chain on the extended grid [0, 4.5 nu], read at
    |t - n| (static slices).
    """
    t, u, extended, weights, weights_low, k = _srr_rule()
    nu = 1.0 / pitch_mrad

    nu_eye = nu / magnification  # the sample frequency at the eye, cy/mrad

    def post_eye(tt):
        tt = jnp.asarray(tt)
        return chain_mtf(post, nu * tt) * observer_mtf(observer, nu_eye * tt, luminance_fL)

    t_low = 0.5 * u**GRADING
    jac = 0.5 * GRADING * u ** (GRADING - 1)
    # each chain is computed once, not again in every stencil slice that reads it
    hpost, pre_ext, low = materialise_rows(
        post_eye(t), chain_mtf(pre, nu * jnp.asarray(extended)),
        chain_mtf(pre, nu * jnp.asarray(t_low)) * post_eye(t_low) * jnp.asarray(jac))
    first, m = k // 2, t.size  # extended index of t[0]; uniform nodes
    sq = pre_ext**2
    replicas = sum(_mirrored(sq, first - n * k, m) for n in (-2, -1, 1, 2))
    spurious = abs_integral(safe_sqrt(replicas) * hpost, weights, 1.0 / k)
    transfer = (abs_integral(pre_ext[first: first + m] * hpost, weights, 1.0 / k)
                + abs_integral(low, weights_low, 1.0 / (u.size - 1)))
    return spurious / transfer


def system_srr(system: System):
    """(SRR_H, SRR_V) of a system; 0 in a direction whose sample pitch is None."""
    out = []
    for pre, post, pitch in (
        (system.h_pre, system.h_post, system.sample_pitch_h_mrad),
        (system.v_pre, system.v_post, system.sample_pitch_v_mrad),
    ):
        if pitch is None:
            out.append(jnp.zeros(()))
        else:
            out.append(
                spurious_response_ratio(
                    pre, post, pitch, system.observer, system.luminance_fL, system.magnification
                )
            )
    return tuple(out)


def sampling_factor(srr_h, srr_v):
    """sqrt(1 - 0.58 SRR_H) sqrt(1 - 0.58 SRR_V) (Eq 7.5, roots restored), floored at 0."""
    return safe_sqrt(1.0 - 0.58 * srr_h) * safe_sqrt(1.0 - 0.58 * srr_v)
