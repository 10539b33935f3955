"""Distributions of one uncertain input: normal, lognormal or uniform, truncated to a domain.

A :class:`Distribution` is the law of one scalar input (a V50, a target size...) given by
two numbers, ``loc`` and ``scale``:

* ``normal``: mean ``loc`` and standard deviation ``scale`` (the input's unit);
* ``lognormal``: median ``loc`` and ``scale`` = sigma, the standard deviation of ln(x)
  (dimensionless), so ``x = loc exp(sigma z)`` with z standard normal;
* ``uniform``: constant density on [``loc``, ``scale``] (low and high, the input's unit).

Each is truncated to the input's physical domain [``lower``, ``upper``] (a V50 is
positive, a contrast at most 10...): the density outside is cut off and the rest
renormalised. :attr:`Distribution.mass` is the probability the untruncated law puts inside
the domain (1 when nothing is cut). Samples come from the quantile function of the
truncated law, x = F^-1(F(lower) + u (F(upper) - F(lower))) with u uniform on [0, 1)
(:meth:`Distribution.sample`, in JAX), so a seed gives the same samples on every machine;
the mean and variance are the truncated law's, in closed form (:meth:`Distribution.mean`,
:meth:`Distribution.variance`; the truncated-normal moments are those of Johnson, Kotz &
Balakrishnan, *Continuous Univariate Distributions* vol. 1, 2nd ed., Sec. 10.1).

Host-side values (cdf, mass, moments) are Python floats; :meth:`Distribution.sample` takes
and returns JAX arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np
from jax.scipy.special import ndtri

from . import _jax  # noqa: F401  (float64 on)

__all__ = ["KINDS", "Distribution"]

#: The distribution kinds.
KINDS = ("normal", "lognormal", "uniform")

_SQRT2 = math.sqrt(2.0)
_SQRT2PI = math.sqrt(2.0 * math.pi)


def _std_cdf(z: float) -> float:
    """Phi(z), the standard normal CDF (0 at -inf, 1 at +inf)."""
    return 0.5 * math.erfc(-z / _SQRT2)


def _std_pdf(z: float) -> float:
    """phi(z), the standard normal density (0 at +-inf)."""
    return 0.0 if math.isinf(z) else math.exp(-0.5 * z * z) / _SQRT2PI


def _z_phi(z: float) -> float:
    """z phi(z), 0 at +-inf."""
    return 0.0 if math.isinf(z) else z * _std_pdf(z)


def _inside(end: float, toward: float) -> float:
    """The float next to an open domain end ``end``, toward ``toward``, and not subnormal
    (a compiled program may flush subnormals to 0, which is the end itself): next to 0 it
    is the smallest normal float."""
    tiny = np.finfo(float).tiny
    step = np.nextafter(end, toward)
    return float(max(step, end + tiny) if toward > end else min(step, end - tiny))


@dataclass(frozen=True)
class Distribution:
    """One input's law: ``kind`` with ``loc``, ``scale`` (see the module docstring),
    truncated to [``lower``, ``upper``] (open ends: ``lower_open``, ``upper_open``).

    Args:
        kind: "normal", "lognormal" or "uniform".
        loc: normal mean, lognormal median (> 0), or uniform low; the input's unit.
        scale: normal standard deviation (> 0, the input's unit), lognormal sigma of ln x
            (> 0, dimensionless), or uniform high (> low, the input's unit).
        lower: the lower end of the input's domain (-inf: none); the law is truncated there.
        upper: the upper end (inf: none).
        lower_open: whether the domain excludes its lower end (samples then stay strictly
            above it).
        upper_open: whether it excludes its upper end.
    """

    kind: str
    loc: float
    scale: float
    lower: float = -math.inf
    upper: float = math.inf
    lower_open: bool = False
    upper_open: bool = False

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"distribution kind {self.kind!r}: one of {', '.join(KINDS)}")
        if self.kind == "uniform":
            if not self.loc < self.scale:
                raise ValueError(f"uniform: low {self.loc!r} must be < high {self.scale!r}")
        elif not self.scale > 0.0:
            raise ValueError(f"{self.kind}: scale {self.scale!r} must be > 0")
        if self.kind == "lognormal" and not self.loc > 0.0:
            raise ValueError(f"lognormal: median {self.loc!r} must be > 0")
        if not self.lower < self.upper:
            raise ValueError(f"domain [{self.lower!r}, {self.upper!r}]: need lower < upper")
        if not self.mass > 0.0:
            raise ValueError(f"{self.kind}({self.loc!r}, {self.scale!r}) puts no probability "
                             f"inside [{self.lower!r}, {self.upper!r}]")

    def _z(self, x: float) -> float:
        """The standard variable of x: (x - mean)/sd (normal), ln(x/median)/sigma
        (lognormal; -inf for x <= 0), (x - low)/(high - low) (uniform)."""
        if self.kind == "normal":
            return (x - self.loc) / self.scale if math.isfinite(x) else x
        if self.kind == "lognormal":
            if x <= 0.0:
                return -math.inf
            return math.log(x / self.loc) / self.scale if math.isfinite(x) else x
        return (x - self.loc) / (self.scale - self.loc) if math.isfinite(x) else x

    def cdf(self, x: float) -> float:
        """F(x) of the untruncated law."""
        z = self._z(float(x))
        if self.kind == "uniform":
            return min(max(z, 0.0), 1.0)
        return _std_cdf(z)

    @property
    def mass(self) -> float:
        """The probability the untruncated law puts inside the domain, in (0, 1]."""
        return self.cdf(self.upper) - self.cdf(self.lower)

    @property
    def truncated(self) -> float:
        """The probability the truncation cuts off, 1 - :attr:`mass`, from the two tails
        (each computed on its own: no cancellation for tiny tails)."""
        below = self.cdf(self.lower)
        above = (1.0 - self.cdf(self.upper)) if self.kind == "uniform" else \
            _std_cdf(-self._z(self.upper))
        return below + above

    def sample(self, u):
        """Samples x = F^-1(F(lower) + u (F(upper) - F(lower))) of the truncated law.

        Args:
            u: JAX array of uniform variates in [0, 1).

        Returns:
            JAX array of the shape of u, in the input's unit, inside the domain (strictly,
            at an open end).
        """
        f_lo, f_hi = self.cdf(self.lower), self.cdf(self.upper)
        w = f_lo + jnp.asarray(u, float) * (f_hi - f_lo)
        if self.kind == "normal":
            x = self.loc + self.scale * ndtri(w)
        elif self.kind == "lognormal":
            x = self.loc * jnp.exp(self.scale * ndtri(w))
        else:
            x = self.loc + w * (self.scale - self.loc)
        lo = _inside(self.lower, np.inf) if self.lower_open else self.lower
        hi = _inside(self.upper, -np.inf) if self.upper_open else self.upper
        return jnp.clip(x, lo, hi)

    def quantile(self, q: float) -> float:
        """The q-quantile (q in (0, 1)) of the truncated law, in the input's unit."""
        return float(self.sample(jnp.asarray(q, float)))

    def _bounds_z(self):
        return self._z(self.lower), self._z(self.upper)

    def mean(self) -> float:
        """The mean of the truncated law, in the input's unit."""
        if self.kind == "uniform":
            lo, hi = max(self.loc, self.lower), min(self.scale, self.upper)
            return 0.5 * (lo + hi)
        a, b = self._bounds_z()
        if self.kind == "normal":
            return self.loc + self.scale * (_std_pdf(a) - _std_pdf(b)) / self.mass
        return self._lognormal_moment(1)

    def variance(self) -> float:
        """The variance of the truncated law, in the input's unit squared."""
        if self.kind == "uniform":
            lo, hi = max(self.loc, self.lower), min(self.scale, self.upper)
            return (hi - lo) ** 2 / 12.0
        a, b = self._bounds_z()
        if self.kind == "normal":
            z = self.mass
            d = (_std_pdf(a) - _std_pdf(b)) / z
            return self.scale**2 * (1.0 + (_z_phi(a) - _z_phi(b)) / z - d * d)
        s = self.scale
        if self.truncated < 1e-15:  # untruncated: (e^{s^2} - 1) e^{s^2} m^2, no cancellation
            return math.expm1(s * s) * math.exp(s * s) * self.loc**2
        return self._lognormal_moment(2) - self._lognormal_moment(1) ** 2

    def _lognormal_moment(self, k: int) -> float:
        """E[x^k] of the truncated lognormal: m^k e^{k^2 s^2 / 2} (Phi(b - k s) -
        Phi(a - k s)) / (Phi(b) - Phi(a)), a and b the domain's standard variables."""
        a, b = self._bounds_z()
        s = self.scale
        inside = _std_cdf(b - k * s) - _std_cdf(a - k * s)
        return self.loc**k * math.exp(0.5 * (k * s) ** 2) * inside / self.mass

    def sd(self) -> float:
        """The standard deviation of the truncated law, in the input's unit."""
        return math.sqrt(self.variance())

    def describe(self) -> str:
        """The untruncated law in words, e.g. ``lognormal(median 20, sigma 0.2)``."""
        if self.kind == "normal":
            text = f"normal(mean {self.loc:.6g}, sd {self.scale:.4g})"
        elif self.kind == "lognormal":
            text = f"lognormal(median {self.loc:.6g}, sigma {self.scale:.4g})"
        else:
            text = f"uniform({self.loc:.6g} to {self.scale:.6g})"
        return text
