"""System contrast threshold CTF_sys (Eqs 4.9-4.15, 4.23, 8.42-8.44, 9.11-9.12).

    CTFH_sys(xi) = CTF(xi/SMAG) / (M_dsp |Hsys(xi)|)
                   * sqrt( 1/(kappa g)^2 + alpha^2 s sum_k n_k QH_k(xi) QV_k )

M_dsp = (L - L_glare)/(L + L_glare) (Eq 4.12), g = 1/(p_H p_V) the peak normalisation of
Section 4.4 (a boosted chain is scaled so that displayed modulation never exceeds 1; since
signal and noise are scaled alike, only the eye term pays), s the noise scale of a
contrast-enhancement mode (:mod:`ttpjax.atmosphere`), n_k the noise densities of the
system's :class:`~ttpjax.system.NoiseSource` list. The eye/sensor split of Eqs 8.42-8.44 is
``eye_term`` (CTF/(M_dsp Hsys)) and ``noise_term`` (alpha^2 sum n QH QV).

Everything that does not depend on range is computed once, in :func:`system_curves`;
:func:`log_ctf_sys` then combines it for any kappa and noise scale.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ._numerics import first_argmax, materialise_rows, safe_log
from .eye import LOG_CTF_EYE_MAX, observer_log_ctf, observer_mtf
from .grids import FrequencyGrid
from .noise import bandpass_bandwidth, filtered_power, flat_bandwidth
from .system import System, chain_mtf, may_exceed_one
from .units import ALPHA_SQRT_HZ

LOG_CTF_MAX = 700.0  # CTF_sys is clipped at e^700: "invisible" without overflow


class Curves(eqx.Module):
    """Range-independent model curves of one design on the grid (object space, cy/mrad).

    frequency: grid nodes xi, cy/mrad. ctf_eye: naked-eye CTF at xi/SMAG.
    mtf_h, mtf_v: un-normalised signal MTFs prod(pre) prod(post). gain: g of Section 4.4.
    log_eye_h/v: ln(CTF/(M_dsp |Hsys|)). noise_h/v: alpha^2 sum_k n_k QH_k QV_k (Eq 4.14).
    qh/qv: bandwidths of the first noise source (for reports), cy/mrad.
    """

    frequency: jnp.ndarray
    ctf_eye: jnp.ndarray
    mtf_h: jnp.ndarray
    mtf_v: jnp.ndarray
    gain: jnp.ndarray
    log_eye_h: jnp.ndarray
    log_eye_v: jnp.ndarray
    noise_h: jnp.ndarray
    noise_v: jnp.ndarray
    qh: jnp.ndarray
    qv_for_h: jnp.ndarray
    qv: jnp.ndarray
    qh_for_v: jnp.ndarray
    magnification: jnp.ndarray
    contrast_gain: jnp.ndarray


def _refined_peak(pre, post, magnification, grid: FrequencyGrid, values):
    """Peak of |prod(pre) prod(post)| (no eye): grid maximum, parabola, then Newton in ln f.

    The location is not differentiated (stop_gradient): by the envelope theorem the
    derivative of a maximum is the partial derivative at the maximiser.
    """
    s = jnp.asarray(grid.s)
    k = jnp.clip(first_argmax(values), 1, values.shape[-1] - 2)
    y0, y1, y2 = values[k - 1], values[k], values[k + 1]
    curv = y0 - 2.0 * y1 + y2
    ok = curv < 0.0
    offset = jnp.where(ok, 0.5 * (y0 - y2) / jnp.where(ok, curv, -1.0), 0.0)
    s0 = s[k] + grid.step * jnp.clip(offset, -1.0, 1.0)

    def chain(pre, post, magnification):
        def g(x):
            xi = magnification * jnp.exp(x)
            return chain_mtf(pre, xi) * chain_mtf(post, xi)
        return g

    g = chain(pre, post, magnification)
    # the search sees the chain without its derivatives (its location has none): under an
    # outer derivative the loop's own derivative is then known to vanish, not traced
    fixed = chain(*jax.tree.map(lambda a: jax.lax.stop_gradient(a) if eqx.is_array(a) else a,
                                (pre, post, magnification)))
    dg = jax.grad(fixed)
    d2g = jax.grad(dg)

    def newton(_, x):
        g1, g2 = dg(x), d2g(x)
        step = jnp.where(g2 < 0.0, g1 / jnp.where(g2 < 0.0, g2, -1.0), 0.0)
        return jax.lax.stop_gradient(x - jnp.clip(step, -grid.step, grid.step))

    # a loop, not unrolled: the second-order chain is traced and compiled once
    x = jax.lax.fori_loop(0, 3, newton, jax.lax.stop_gradient(s0))
    return jnp.maximum(jnp.max(values), jnp.abs(g(x)))


def peak_gain(system: System, grid: FrequencyGrid, mtf_h, mtf_v):
    """g = 1/(p_H p_V), p = max(1, peak |Hsys|): the Section 4.4 normalisation.

    mtf_h, mtf_v: the un-normalised signal MTFs on the grid nodes. A chain is searched
    only when it can exceed 1 (``System.peak_search``, or read from its components).
    """
    smag = system.magnification
    peaks = []
    search = system.peak_search
    if search is None:
        search = (may_exceed_one(system.h_pre, system.h_post),
                  may_exceed_one(system.v_pre, system.v_post))
    for pre, post, mtf, needed in ((system.h_pre, system.h_post, mtf_h, search[0]),
                                   (system.v_pre, system.v_post, mtf_v, search[1])):
        if needed:
            peaks.append(jnp.maximum(1.0, _refined_peak(pre, post, smag, grid, jnp.abs(mtf))))
        else:  # every factor is bounded by 1 in magnitude: the chain peak is <= 1
            peaks.append(1.0)
    return 1.0 / (peaks[0] * peaks[1]) * jnp.ones(())


def display_modulation(luminance_fL, glare_fL):
    """M_dsp = (L - L_glare)/(L + L_glare) (Eq 4.12 as printed)."""
    return (luminance_fL - glare_fL) / (luminance_fL + glare_fL)


def system_curves(system: System, grid: FrequencyGrid, frequency=None) -> Curves:
    """Evaluate every range-independent curve of ``system`` on ``grid``.

    With ``frequency`` (object-space cy/mrad, 1-D) the curves are returned at those
    frequencies instead of the grid nodes; the integrals (QH, QV, peak) still use the grid.
    """
    smag = jnp.asarray(system.magnification, float)
    lum = jnp.asarray(system.luminance_fL, float)
    f_eye = jnp.asarray(grid.f_eye)
    xi = smag * f_eye
    # Every distinct chain (and the eye) is evaluated once on the grid and materialised:
    # the signal MTFs, the noise filters, the peak search and ln CTF_sys all read them.
    distinct = {}
    for chain in (system.h_pre, system.v_pre, system.h_post, system.v_post,
                  *(c for src in system.noise for c in (src.h_filters, src.v_filters))):
        distinct.setdefault(tuple(map(id, chain)), chain)
    keys = list(distinct)
    values = materialise_rows(observer_mtf(system.observer, f_eye, lum),
                              *(chain_mtf(c, xi) for c in distinct.values()))
    eye, on_grid = values[0], dict(zip(keys, values[1:]))

    def at_grid(chain):
        return on_grid[tuple(map(id, chain))]

    mtf_h = at_grid(system.h_pre) * at_grid(system.h_post)
    mtf_v = at_grid(system.v_pre) * at_grid(system.v_post)
    gain = peak_gain(system, grid, mtf_h, mtf_v)
    f_eval = None
    if frequency is not None:
        xi = jnp.abs(jnp.asarray(frequency, float)).reshape(-1)
        f_eval = xi / smag
        mtf_h = chain_mtf(system.h_pre, xi) * chain_mtf(system.h_post, xi)
        mtf_v = chain_mtf(system.v_pre, xi) * chain_mtf(system.v_post, xi)
    # the eye's CTF is read at the eye frequencies themselves (not xi/SMAG): on the grid
    # they are constants, so the CTF is computed once, not per design, when the luminance
    # is fixed; it stays in logs (no exp/log round trip)
    log_ctf_eye = jnp.minimum(
        observer_log_ctf(system.observer, f_eye if f_eval is None else f_eval, lum, smag),
        LOG_CTF_EYE_MAX)
    ctf_eye = jnp.exp(log_ctf_eye)
    m_dsp = display_modulation(lum, jnp.asarray(system.glare_fL, float))
    log_ctf = log_ctf_eye - jnp.log(m_dsp)
    noise_h = jnp.zeros_like(xi)
    noise_v = jnp.zeros_like(xi)
    qh = qh_v = jnp.zeros_like(xi)
    qv_h = qv = jnp.zeros(())
    for i, src in enumerate(system.noise):
        p_h = filtered_power(at_grid(src.h_filters), eye)
        p_v = filtered_power(at_grid(src.v_filters), eye)
        qh_k = bandpass_bandwidth(p_h, smag, grid, f_eval)
        qv_k = bandpass_bandwidth(p_v, smag, grid, f_eval)
        qv_for_h, qh_for_v = flat_bandwidth(p_v, smag, grid), flat_bandwidth(p_h, smag, grid)
        n = ALPHA_SQRT_HZ**2 * jnp.asarray(src.density, float)
        noise_h = noise_h + n * qh_k * qv_for_h
        noise_v = noise_v + n * qv_k * qh_for_v
        if i == 0:
            qh, qv_h, qv, qh_v = qh_k, qv_for_h, qv_k, qh_for_v
    return Curves(
        frequency=xi,
        ctf_eye=ctf_eye,
        mtf_h=mtf_h,
        mtf_v=mtf_v,
        gain=gain,
        log_eye_h=log_ctf - safe_log(jnp.abs(mtf_h)),
        log_eye_v=log_ctf - safe_log(jnp.abs(mtf_v)),
        noise_h=noise_h,
        noise_v=noise_v,
        qh=qh,
        qv_for_h=qv_h,
        qv=qv,
        qh_for_v=qh_v,
        magnification=smag,
        contrast_gain=jnp.asarray(system.contrast_gain, float),
    )


def log_ctf_sys(log_eye, noise, gain, kappa, noise_scale=1.0):
    """ln CTF_sys from the eye/sensor split (Eqs 8.42-8.44), clipped at LOG_CTF_MAX.

    kappa and noise_scale broadcast against the frequency axis (use [..., None] for ranges).
    """
    k = kappa * gain
    val = log_eye + 0.5 * jnp.log(1.0 / k**2 + noise_scale * noise)
    return jnp.minimum(val, LOG_CTF_MAX)


def ctf_sys(curves: Curves, kappa=None, noise_scale=1.0):
    """(CTFH_sys, CTFV_sys) on the grid; kappa defaults to the system's contrast gain."""
    kappa = curves.contrast_gain if kappa is None else kappa
    h = log_ctf_sys(curves.log_eye_h, curves.noise_h, curves.gain, kappa, noise_scale)
    v = log_ctf_sys(curves.log_eye_v, curves.noise_v, curves.gain, kappa, noise_scale)
    return jnp.exp(h), jnp.exp(v)
