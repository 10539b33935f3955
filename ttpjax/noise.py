"""Noise bandwidths through the post-noise filters, eye MTF and cortical filter.

For the horizontal CTF (Eqs 4.3-4.5, 8.5-8.8, 9.13-9.16; two-sided, whole integrand squared):

    QH(xi) = int [B(xi'/xi) Hpost(xi') Heye(xi'/SMAG)]^2 dxi'
    QV     = int [Vpost(eta) Veye(eta/SMAG)]^2 deta

and the vertical CTF swaps the roles. On the log grid (:mod:`ttpjax.grids`) QH is the
fixed eye-filter kernel applied to SMAG * |Hpost Heye|^2.
"""

from __future__ import annotations

import jax.numpy as jnp

from . import _jax  # noqa: F401  (float64 on)
from .grids import FrequencyGrid


def filtered_power(filters_on_grid, eye_on_grid):
    """|Hpost(xi_j) Heye(xi_j/SMAG)|^2 on the grid nodes (dimensionless)."""
    return (filters_on_grid * eye_on_grid) ** 2


def bandpass_bandwidth(power, magnification, grid: FrequencyGrid, f_eye=None):
    """QH (Eq 4.3), cy/mrad: two-sided integral with Barten's filter, from the power on the grid.

    Evaluated at the grid nodes (the precomputed eye-filter kernel), or at any eye-space
    frequencies ``f_eye`` (cy/mrad) by building those kernel rows on the fly.
    """
    if f_eye is None:
        kernel = jnp.asarray(grid.kernel)
    else:
        s = jnp.asarray(grid.s)
        diff = s[None, :] - jnp.log(jnp.asarray(f_eye, float)).reshape(-1)[:, None]
        kernel = 2.0 * jnp.exp(-4.4 * diff**2) * jnp.asarray(grid.weights * grid.f_eye)[None, :]
    return magnification * (power @ kernel.T)


def flat_bandwidth(power, magnification, grid: FrequencyGrid):
    """QV (Eq 4.4), cy/mrad: two-sided integral of the squared filters, no bandpass filter.

    The part below the grid, [0, xi_min], is added as xi_min * power(xi_min).
    """
    w = jnp.asarray(grid.weights * grid.f_eye)
    below = grid.f_min * power[..., 0]
    return 2.0 * magnification * (power @ w + below)
