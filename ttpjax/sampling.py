"""Sampling artifacts: out-of-band spurious response ratio and sampling factor (Section 7).

    SRRH_out = int_{nu/2}^{2.5 nu} sqrt( sum_{n=+-1,+-2} [Hpre(xi - n nu) Hpost(xi)]^2 ) dxi
               / int_0^{2.5 nu} |Hsys(xi)| dxi                                       (Eq 7.3)
    N_sampled = N_resolved sqrt(1 - 0.58 SRRH_out) sqrt(1 - 0.58 SRRV_out)          (Eq 7.5)

Hpost here includes the eye MTF at xi/SMAG (Section 7.2: Hpost = Helec Hdsp Heye) and
Hsys = Hpre Hpost is the transfer response. Overlapping replicas add root-sum-square.
Integrals use a fixed uniform grid scaled by nu (so they are smooth in the pitch).
MTFs are even functions of frequency (tests/test_mtf.py::test_even), which lets the four
replicas share one evaluation of the pre-sample chain.
"""

from __future__ import annotations

import functools

import jax.numpy as jnp
import numpy as np

from ._numerics import safe_sqrt
from .eye import observer_mtf
from .system import System, chain_mtf

#: Nodes on [0, 2.5 nu] (nu/2 falls on node 200, nu on node 400). The trapezoid error is
#: O(h^2) at the kinks of |H|: against 8001 nodes on the embedded scenarios |dSRR| is
#: 1.2e-6 here (5.8e-6 at 401); against the reference over the 200-design parity registry
#: the worst relative error is 2.6e-4 on a small SRR (design 78, inside the registry's
#: absolute floor). Fewer nodes were tried: 801 costs the Exp 25 fill-factor gradient check
#: (tests/test_imager_gradients.py) 1.6e-5 against its 1e-5, and 401 the registry's SRR
#: tolerance.
SRR_NODES = 1001


@functools.lru_cache(maxsize=4)
def _srr_grid(nodes: int = SRR_NODES):
    """Uniform t = xi/nu on [0, 2.5], trapezoid weights (all, and from t = 1/2 on), the
    extended grid [0, 4.5] with the same step, and (nodes per nu, nodes): node i of
    |t - n| (n = -2, -1, 1, 2) is node |i - n per_nu| of the extended grid."""
    per_nu = (nodes - 1) / 2.5
    if per_nu != int(per_nu) or int(per_nu) % 2:
        raise ValueError(f"SRR nodes={nodes}: need (nodes - 1)/2.5 an even integer")
    per_nu = int(per_nu)
    t = np.linspace(0.0, 2.5, nodes)
    w = np.full(nodes, t[1] - t[0])
    w[0] = w[-1] = 0.5 * w[0]
    start = per_nu // 2
    w_out = w.copy()
    w_out[:start] = 0.0
    w_out[start] = 0.5 * w[1]
    extended = np.arange(int(4.5 * per_nu) + 1) / per_nu
    return t, w, w_out, extended, (per_nu, nodes)


def spurious_response_ratio(pre, post, pitch_mrad, observer, luminance_fL, magnification):
    """SRR_out in one direction (Eq 7.3/7.4); pitch in mrad (nu = 1/pitch cy/mrad).

    MTFs are even in frequency, so the replicas Hpre(xi - n nu) are one evaluation of the
    pre-sample chain on the extended grid [0, 4.5 nu], read at |t - n| (static slices).
    """
    t, w, w_out, extended, shifted = _srr_grid()
    t, w, w_out = (jnp.asarray(a) for a in (t, w, w_out))
    nu = 1.0 / pitch_mrad
    xi = nu * t
    post_eye = chain_mtf(post, xi) * observer_mtf(observer, xi / magnification, luminance_fL)
    pre_ext = chain_mtf(pre, nu * jnp.asarray(extended))
    transfer = jnp.abs(pre_ext[: t.size] * post_eye)
    sq = pre_ext**2
    k, m = shifted
    replicas = (sq[2 * k: 2 * k + m] + sq[k: k + m]
                + jnp.concatenate([sq[k:0:-1], sq[: m - k]])
                + jnp.concatenate([sq[2 * k:0:-1], sq[: m - 2 * k]]))
    spurious = safe_sqrt(replicas * post_eye**2)
    return jnp.sum(w_out * spurious) / jnp.sum(w * transfer)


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
