"""Reference turbulence MTF in numpy/scipy, rebuilt from the ``turbulence`` spec (no jax).

Written from the textbook forms, independently of :mod:`ttpjax.turbulence`: the Fried
parameter r0 = (0.423 k^2 int_0^L Cn^2(z) (1 - z/L)^(5/3) dz)^(-3/5) by adaptive quadrature
(``scipy.integrate.quad``) for a profile, (0.1587 k^2 Cn^2 L)^(-3/5) for a constant Cn^2;
the MTF as exp(-3.44 (lambda f / r0)^(5/3) [1 - alpha min(lambda f / D, 1)^(1/3)]).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import integrate

from .mtf import from_spec as _base_from_spec

ALPHA = {"near": 1.0, "far": 0.5}


def hv57(h):
    """Hufnagel-Valley 5/7 Cn^2(h), m^(-2/3), h in m (v = 21 m/s, A = 1.7e-14)."""
    return (0.00594 * (21.0 / 27.0) ** 2 * (1e-5 * h) ** 10 * math.exp(-h / 1000.0)
            + 2.7e-16 * math.exp(-h / 1500.0) + 1.7e-14 * math.exp(-h / 100.0))


def path_integral(spec: dict) -> float:
    """int_0^L Cn^2 (1 - z/L)^(5/3) dz, m^(1/3), z from the sensor, L = range."""
    length = 1000.0 * float(spec["range_km"])
    if spec["profile"] == "constant":
        return float(spec["cn2_m23"]) * length * 3.0 / 8.0
    cos_z = math.cos(math.radians(float(spec["zenith_deg"])))
    h0 = float(spec["sensor_height_m"])

    def g(z):
        return hv57(h0 + z * cos_z) * (1.0 - z / length) ** (5.0 / 3.0)

    # breakpoints where the profile's scales (100 m, 1-1.5 km, the 10 km peak) fall
    pts = [z for z in (100.0 / max(cos_z, 1e-12) * k for k in (1, 3, 10, 30, 100))
           if 0.0 < z < length]
    val, _ = integrate.quad(g, 0.0, length, points=pts or None, epsabs=0.0, epsrel=1e-12,
                            limit=400)
    return val


def fried_parameter_m(spec: dict) -> float:
    """r0 in m (inf without turbulence) at the spec's wavelength (um)."""
    k = 2.0 * math.pi / (1e-6 * float(spec["wavelength_um"]))
    x = 0.423 * k**2 * path_integral(spec)
    return math.inf if x == 0.0 else x ** (-3.0 / 5.0)


def turbulence(spec: dict):
    """MTF callable of frequency f in cy/mrad (1000 f cycles per radian)."""
    lam = 1e-6 * float(spec["wavelength_um"])
    d = 1e-3 * float(spec["aperture_mm"])
    r0 = fried_parameter_m(spec)
    alpha = ALPHA[spec["field"]] if spec["exposure"] == "short" else 0.0

    def m(f):
        if isinstance(f, float):  # the quadratures' one-abscissa path, in math
            rho = lam * 1000.0 * abs(f)
            if math.isinf(r0):
                return 1.0
            bracket = 1.0 - alpha * min(rho / d, 1.0) ** (1.0 / 3.0)
            return math.exp(-3.44 * (rho / r0) ** (5.0 / 3.0) * bracket)
        rho = lam * 1000.0 * np.abs(np.asarray(f, dtype=float))
        if math.isinf(r0):
            return np.ones_like(rho)
        bracket = 1.0 - alpha * np.minimum(rho / d, 1.0) ** (1.0 / 3.0)
        return np.exp(-3.44 * (rho / r0) ** (5.0 / 3.0) * bracket)

    return m


def mtf_factory(base=None):
    """A reference component factory: ``turbulence`` here, every other kind from ``base``
    (default :func:`ttpjax.reference.mtf.from_spec`)."""
    base = base or _base_from_spec

    def factory(spec: dict):
        if spec.get("kind") == "turbulence":
            return turbulence(spec)
        return base(spec)

    return factory


def with_turbulence(system_spec: dict, turbulence_spec: dict) -> dict:
    """``system_spec`` with the turbulence component appended to both pre-noise chains."""
    out = dict(system_spec)
    for chain in ("h_pre", "v_pre"):
        out[chain] = list(system_spec.get(chain) or []) + [turbulence_spec]
    return out
