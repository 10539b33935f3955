"""sin(pi x), cos(pi x), arccos(x) and Bessel J0, J1 from vectorisable arithmetic (float64).

XLA on CPU computes float64 ``sin``, ``cos`` and ``acos`` (via ``atan2``) one element at a
time through libm, an order of magnitude slower per element inside a fusion than a
polynomial, which the loop emitter vectorises. The MTF chains evaluate sincs,
cosines and the diffraction chord on every grid node of every design, so these are on the
hot path of every sweep.

* :func:`sin_pi` / :func:`cos_pi`: the argument is reduced exactly, x = n/2 + r with
  n = round(2x) and |r| <= 1/4 (both steps are exact in binary floating point), then
  sin(pi r) and cos(pi r) are Taylor polynomials in r to degree 17 and 16, whose
  truncation error is below 5e-17 on |pi r| <= pi/4. Unlike ``jnp.sin(jnp.pi * x)`` there
  is no rounding of pi x, so large arguments lose nothing.
* :func:`arccos`: the fdlibm (Sun, 1993) rational approximation of asin on [0, 1/2],
  with acos(x) = pi/2 - asin(x) for |x| <= 1/2 and 2 asin(sqrt((1 - x)/2)) (or pi minus it)
  beyond; finite at x = +-1.
* :func:`bessel_j0` / :func:`bessel_j1` (the vibration MTF, :class:`ttpjax.mtf.Vibration`):
  power series below |x| = 15, Hankel's asymptotic expansion above; absolute error below
  5e-11 (the series' rounding near the switch), a few 1e-16 for small |x|.

Derivatives are given exactly (custom JVPs from the same functions), so they are as
accurate as the values and differentiable again.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from . import _jax  # noqa: F401  (float64 on)

#: pi^(2k+1)/(2k+1)! (-1)^k, k = 0..8: sin(pi r) = r * poly(r^2).
_SIN_PI = tuple((-1) ** k * math.pi ** (2 * k + 1) / math.factorial(2 * k + 1) for k in range(9))
#: pi^(2k)/(2k)! (-1)^k, k = 0..8: cos(pi r) = poly(r^2).
_COS_PI = tuple((-1) ** k * math.pi ** (2 * k) / math.factorial(2 * k) for k in range(9))

# fdlibm e_asin.c: asin(x) = x + x R(x^2) on |x| <= 1/2, R = x^2 P(x^2) / Q(x^2)
_PS = (1.66666666666666657415e-01, -3.25565818622400915405e-01, 2.01212532134862925881e-01,
       -4.00555345006794114027e-02, 7.91534994289814532176e-04, 3.47933107596021167570e-05)
_QS = (-2.40339491173441421878e+00, 2.02094576023350569471e+00, -6.88283971605453293030e-01,
       7.70381505559019352791e-02)


def _horner(coefs, z):
    out = coefs[-1]
    for c in coefs[-2::-1]:
        out = out * z + c
    return out


def _sincos_pi(x):
    """(sin(pi x), cos(pi x)) by exact reduction to |r| <= 1/4 and Taylor polynomials."""
    x = jnp.asarray(x, float)
    n = jnp.round(2.0 * x)
    r = x - 0.5 * n
    z = r * r
    s = r * _horner(_SIN_PI, z)
    c = _horner(_COS_PI, z)
    q = n - 4.0 * jnp.floor(0.25 * n)  # n mod 4, in {0, 1, 2, 3}
    swap = (q == 1.0) | (q == 3.0)
    sin_x = jnp.where(swap, c, s)
    cos_x = jnp.where(swap, s, c)
    sin_x = jnp.where(q >= 2.0, -sin_x, sin_x)
    cos_x = jnp.where((q == 1.0) | (q == 2.0), -cos_x, cos_x)
    return sin_x, cos_x


@jax.custom_jvp
def _sincos(x):
    """(sin(pi x), cos(pi x)) with the derivative (pi cos(pi x), -pi sin(pi x)) dx from
    one evaluation: the JVP of either costs one pair of polynomials, not two."""
    return _sincos_pi(x)


@_sincos.defjvp
def _sincos_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    s, c = _sincos(x)
    return (s, c), (math.pi * c * dx, -math.pi * s * dx)


def sin_pi(x):
    """sin(pi x), float64, with exact argument reduction (see the module docstring)."""
    return _sincos(jnp.asarray(x, float))[0]


def cos_pi(x):
    """cos(pi x), float64, with exact argument reduction (see the module docstring)."""
    return _sincos(jnp.asarray(x, float))[1]


def _asin_small(x):
    """asin(x) for |x| <= 1/2 (fdlibm rational form)."""
    z = x * x
    return x + x * (z * _horner(_PS, z) / (1.0 + z * _horner(_QS, z)))


@jax.custom_jvp
def arccos(x):
    """arccos(x) on [-1, 1], float64 (fdlibm's asin kernel; see the module docstring)."""
    x = jnp.asarray(x, float)
    a = jnp.abs(x)
    small = a <= 0.5
    # one kernel call per element: asin(x) where |x| <= 1/2, else asin(w) with
    # acos(|x|) = 2 asin(w), w = sqrt((1 - |x|)/2) <= 1/2
    w = jnp.sqrt(jnp.maximum(0.5 * (1.0 - jnp.where(small, 0.5, a)), 0.0))
    kernel = _asin_small(jnp.where(small, x, w))
    outer = 2.0 * kernel  # acos(|x|) for |x| > 1/2
    big = jnp.where(x > 0.0, outer, math.pi - outer)
    return jnp.where(small, 0.5 * math.pi - kernel, big)


@arccos.defjvp
def _arccos_jvp(primals, tangents):
    """d acos/dx = -1/sqrt(1 - x^2); infinite at |x| = 1, as for jnp.arccos."""
    (x,), (dx,) = primals, tangents
    return arccos(x), -dx / jnp.sqrt(1.0 - x * x)


# ------------------------------------------------------------------ Bessel J0, J1
#: Below this |x| the power series (A&S 9.1.10), at and above it the Hankel asymptotic
#: expansion (A&S 9.2.5, DLMF 10.17.3). The series' largest term grows as e^x / x, so its
#: rounding error at the switch is ~eps * 3e5 = 3e-11 (absolute); the asymptotic series,
#: summed while its terms still decrease (k < 2x), is cut ~e^(-2x) = 1e-13 there.
BESSEL_SWITCH = 15.0
_SERIES_TERMS = 40  # (x^2/4)^k / (k!)^2 < 1e-20 at k = 40 for |x| < 15
_HANKEL_TERMS = 14  # a_k(nu) / x^k, k < 2 * 14 + 2 <= 2 * BESSEL_SWITCH: still decreasing


def _hankel_a(nu, n):
    """a_k(nu) = prod_{j=1..k} (4 nu^2 - (2j - 1)^2) / (k! 8^k), k = 0..n-1 (DLMF 10.17.1)."""
    out, a = [], 1.0
    for k in range(n):
        out.append(a)
        a *= (4.0 * nu**2 - (2 * k + 1) ** 2) / ((k + 1) * 8.0)
    return out


def _hankel_pq(nu):
    """Coefficients of P = sum (-1)^k a_2k / x^2k and Q = sum (-1)^k a_2k+1 / x^2k+1, as
    polynomials in 1/x^2 (Q without its leading 1/x)."""
    a = _hankel_a(nu, 2 * _HANKEL_TERMS)
    p = tuple((-1) ** k * a[2 * k] for k in range(_HANKEL_TERMS))
    q = tuple((-1) ** k * a[2 * k + 1] for k in range(_HANKEL_TERMS))
    return p, q


#: (-1)^k / (k!)^2: J0 = sum c_k (x^2/4)^k; (-1)^k / (k! (k+1)!): J1 = (x/2) sum c_k (x^2/4)^k
_J0_SERIES = tuple((-1) ** k / math.factorial(k) ** 2 for k in range(_SERIES_TERMS))
_J1_SERIES = tuple((-1) ** k / (math.factorial(k) * math.factorial(k + 1))
                   for k in range(_SERIES_TERMS))
_J0_HANKEL = _hankel_pq(0.0)
_J1_HANKEL = _hankel_pq(1.0)


def _bessel(x, series, hankel, nu):
    """J_nu(|x|) for nu = 0 or 1: power series below BESSEL_SWITCH, Hankel above."""
    a = jnp.abs(jnp.asarray(x, float))
    small = a < BESSEL_SWITCH
    xs = jnp.where(small, a, 0.0)
    low = _horner(series, 0.25 * xs * xs)
    if nu == 1:
        low = 0.5 * xs * low
    xl = jnp.where(small, BESSEL_SWITCH, a)
    w = 1.0 / (xl * xl)
    p = _horner(hankel[0], w)
    q = _horner(hankel[1], w) / xl
    # omega = x - (2 nu + 1) pi / 4, as cos_pi/sin_pi of x/pi - (2 nu + 1)/4
    t = xl / math.pi - 0.25 * (2 * nu + 1)
    s, c = sin_pi(t), cos_pi(t)
    high = jnp.sqrt(2.0 / (math.pi * xl)) * (p * c - q * s)
    return jnp.where(small, low, high)


@jax.custom_jvp
def bessel_j0(x):
    """Bessel J0(x), float64, any real x (even): absolute error below 5e-11, relative
    below 5e-9 where |J0| > 1e-2 (tested against scipy.special.j0).

    Power series (Abramowitz & Stegun 9.1.10) for |x| < 15, Hankel's asymptotic expansion
    (A&S 9.2.5, 9.2.9-9.2.10; DLMF 10.17.3) beyond, from vectorisable arithmetic. The
    derivative is exact: d J0 / dx = -J1(x) (A&S 9.1.28), from :func:`bessel_j1`.
    """
    return _bessel(x, _J0_SERIES, _J0_HANKEL, 0)


@jax.custom_jvp
def bessel_j1(x):
    """Bessel J1(x), float64, any real x (odd), by the same method as :func:`bessel_j0`.

    Derivative (A&S 9.1.27): J1'(x) = J0(x) - J1(x)/x, with the limit 1/2 at x = 0.
    """
    xa = jnp.asarray(x, float)
    return jnp.sign(xa) * _bessel(xa, _J1_SERIES, _J1_HANKEL, 1)


@bessel_j0.defjvp
def _bessel_j0_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    return bessel_j0(x), -bessel_j1(x) * dx


@bessel_j1.defjvp
def _bessel_j1_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    xa = jnp.asarray(x, float)
    tiny = jnp.abs(xa) < 1e-4
    xs = jnp.where(tiny, 1.0, xa)
    j0, j1 = bessel_j0(xa), bessel_j1(xa)
    # J0 - J1/x = 1/2 - 3 x^2/16 + O(x^4) near 0 (from A&S 9.1.10)
    deriv = jnp.where(tiny, 0.5 - 0.1875 * xa * xa, j0 - bessel_j1(xs) / xs)
    return j1, deriv * dx
