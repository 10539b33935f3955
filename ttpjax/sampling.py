"""Sampling artifacts: out-of-band spurious response ratio and sampling factor (Section 7).

    SRRH_out = int_{nu/2}^{2.5 nu} sqrt( sum_{n=+-1,+-2} [Hpre(xi - n nu) Hpost(xi)]^2 ) dxi
               / int_0^{2.5 nu} |Hsys(xi)| dxi                                       (Eq 7.3)
    N_sampled = N_resolved sqrt(1 - 0.58 SRRH_out) sqrt(1 - 0.58 SRRV_out)          (Eq 7.5)

Hpost here includes the eye MTF at xi/SMAG (Section 7.2: Hpost = Helec Hdsp Heye) and
Hsys = Hpre Hpost is the transfer response. Overlapping replicas add root-sum-square.
Integrals use a fixed uniform grid scaled by nu (so they are smooth in the pitch).
"""

from __future__ import annotations

import functools

import jax.numpy as jnp
import numpy as np

from ._numerics import safe_sqrt
from .eye import observer_mtf
from .system import System, chain_mtf

SRR_NODES = 1001  # nodes on [0, 2.5 nu]; nu/2 falls on node 200


@functools.lru_cache(maxsize=4)
def _srr_grid(nodes: int = SRR_NODES):
    t = np.linspace(0.0, 2.5, nodes)
    w = np.full(nodes, t[1] - t[0])
    w[0] = w[-1] = 0.5 * w[0]
    start = int(round(0.5 / (t[1] - t[0])))
    w_out = w.copy()
    w_out[:start] = 0.0
    w_out[start] = 0.5 * w[1]
    return t, w, w_out


def spurious_response_ratio(pre, post, pitch_mrad, observer, luminance_fL, magnification):
    """SRR_out in one direction (Eq 7.3/7.4); pitch in mrad (nu = 1/pitch cy/mrad)."""
    t, w, w_out = (jnp.asarray(a) for a in _srr_grid())
    nu = 1.0 / pitch_mrad
    xi = nu * t
    post_eye = chain_mtf(post, xi) * observer_mtf(observer, xi / magnification, luminance_fL)
    transfer = jnp.abs(chain_mtf(pre, xi) * post_eye)
    replicas = sum(chain_mtf(pre, xi - n * nu) ** 2 for n in (-2, -1, 1, 2))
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
