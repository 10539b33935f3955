"""Component MTFs as callables of object-space spatial frequency (MODEL.md section 8).

Every component is an ``equinox.Module`` whose physical numbers are differentiable
leaves. ``component(f)`` takes frequency ``f`` in cy/mrad (object space, any shape, any
sign: MTFs are even, evaluated at |f|) and returns the (signed) transfer function.
``component.spec()`` returns a plain dict (``{"kind": ..., <params as floats>}``) that the
numpy reference path (:mod:`ttpjax.reference.mtf`) rebuilds independently.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from ._numerics import safe_sinc


def _f(x):
    return float(jnp.asarray(x))


class MTF(eqx.Module):
    """Base class: an even transfer function of frequency (cy/mrad)."""

    def __call__(self, f):
        raise NotImplementedError

    def spec(self) -> dict:
        raise NotImplementedError


class Gaussian(MTF):
    """Gaussian blur, exp(-2 pi^2 sigma^2 f^2); sigma_mrad is the blur-spot standard deviation.

    Build it from other conventions with :meth:`from_coefficient` (exp(-a f^2), Eq 4.16),
    :meth:`from_equivalent_width` (exp(-pi rho^2 f^2), Eq D.10 with pi restored) or
    :meth:`from_fwhm`.
    """

    sigma_mrad: jnp.ndarray

    def __call__(self, f):
        return jnp.exp(-2.0 * jnp.pi**2 * self.sigma_mrad**2 * jnp.asarray(f) ** 2)

    @classmethod
    def from_coefficient(cls, coef_mrad2):
        """exp(-coef f^2) with coef in mrad^2 (e.g. Section 4.5: 0.07)."""
        return cls(jnp.sqrt(jnp.asarray(coef_mrad2, float) / (2.0 * jnp.pi**2)))

    @classmethod
    def from_equivalent_width(cls, width_mrad):
        """exp(-pi w^2 f^2): w = width of the rectangle of equal area (MODEL.md section 7)."""
        return cls(jnp.asarray(width_mrad, float) / jnp.sqrt(2.0 * jnp.pi))

    @classmethod
    def from_fwhm(cls, fwhm_mrad):
        """Spot given by its full width at half maximum (mrad)."""
        return cls(jnp.asarray(fwhm_mrad, float) / (2.0 * jnp.sqrt(2.0 * jnp.log(2.0))))

    def spec(self):
        return {"kind": "gaussian", "sigma_mrad": _f(self.sigma_mrad)}


class Detector(MTF):
    """Detector spatial integration, sinc(f w) (App E 3); w = active size / focal length, mrad."""

    width_mrad: jnp.ndarray

    def __call__(self, f):
        return safe_sinc(jnp.asarray(f) * self.width_mrad)

    def spec(self):
        return {"kind": "detector", "width_mrad": _f(self.width_mrad)}
