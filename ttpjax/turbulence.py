"""Atmospheric turbulence: Fried parameter of a path and the turbulence MTF (docs/model.md
section "Atmospheric turbulence").

Fried parameter of a spherical wave (a point of the target seen by the sensor; Fried 1966,
Andrews & Phillips 2005 ch. 6), z the distance from the sensor along a path of length L:

    r0^(-5/3) = 0.423 k^2 int_0^L Cn^2(z) (1 - z/L)^(5/3) dz,   k = 2 pi / lambda,

which for a constant Cn^2 (a horizontal path) is r0 = (0.1587 k^2 Cn^2 L)^(-3/5)
(int_0^L (1 - z/L)^(5/3) dz = 3 L / 8). A slant path from a sensor at height h_s with
zenith angle zeta reads the profile at h = h_s + z cos(zeta); dz = sec(zeta) dh is the
sec(zeta) of the profile form. ``hv57`` is the Hufnagel-Valley 5/7 profile (v = 21 m/s,
A = 1.7e-14 m^(-2/3)): r0 = 5 cm at 0.5 um for a plane wave at zenith.

MTF, rho = lambda f the separation in the pupil (f in cycles per radian, lambda in m),
D the aperture diameter (Fried 1966; Goodman, Statistical Optics, 8.5):

    long exposure   exp(-3.44 (rho / r0)^(5/3))
    short exposure  exp(-3.44 (rho / r0)^(5/3) [1 - alpha (rho / D)^(1/3)])

alpha = 1 near field, 0.5 far field. The bracket is held at 1 - alpha for rho >= D (beyond
the diffraction cutoff, where the optics MTF is 0): rho^(5/3) (rho/D)^(1/3) = rho^2 D^(-1/3)
below it and rho^(5/3) above, continuous at rho = D, with no fractional power of a vanishing
argument, so values and gradients stay finite everywhere.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._numerics import as_float, safe_pow
from ._numerics import concrete as _concrete
from .mtf import MTF
from .params import Param, ParameterError, check_fields, params_by_name

EXPOSURES = ("long", "short")
PROFILES = ("constant", "hv57")
FIELDS = ("near", "far")
#: alpha of the short-exposure bracket: Fried's near-field (D >> sqrt(lambda L)) and
#: far-field (D << sqrt(lambda L)) values.
ALPHA = {"near": 1.0, "far": 0.5}

#: The turbulence keys of the scenario section ``[atmosphere]`` (part of
#: :data:`ttpjax.atmosphere.ATMOSPHERE`); :class:`TurbulencePath` checks its fields with them.
TURBULENCE = (
    Param("turbulence", "str", "", "turbulence MTF: none, long or short exposure (default "
          "none)", choices=("none",) + EXPOSURES, optional=True),
    Param("cn2_m23", "float", "m^(-2/3)", "Cn^2 along a horizontal path (constant profile; "
          "default 0)", low=0.0, high=1e-11, optional=True),
    Param("cn2_profile", "str", "", "Cn^2 profile: constant (cn2_m23) or hv57 "
          "(Hufnagel-Valley 5/7 on a slant path; default constant)", choices=PROFILES,
          optional=True),
    Param("zenith_deg", "float", "deg", "hv57 path: zenith angle (90 horizontal; default "
          "90)", low=0.0, high=90.0, optional=True),
    Param("sensor_height_m", "float", "m", "hv57 path: sensor height above the ground "
          "(default 0)", low=0.0, high=2e4, optional=True),
    Param("turbulence_field", "str", "", "short exposure: near (alpha 1) or far (alpha 0.5) "
          "field (default near)", choices=FIELDS, optional=True),
)
_PATH_FIELDS = params_by_name(TURBULENCE, {"exposure": "turbulence", "profile": "cn2_profile",
                                           "field": "turbulence_field"},
                              names=("exposure", "cn2_m23", "profile", "zenith_deg",
                                     "sensor_height_m", "field"))

FRIED_COEF = 0.423  # 2.91 / 6.88: D_phase = 2.91 k^2 rho^(5/3) int Cn^2 w dz = 6.88 (rho/r0)^(5/3)
MTF_COEF = 3.44  # 6.88 / 2: MTF = exp(-D_phase / 2), D_phase = 6.88 (rho / r0)^(5/3)

#: Hufnagel-Valley 5/7: rms upper wind (m/s) and ground-level Cn^2 (m^(-2/3)).
HV57_WIND_M_S = 21.0
HV57_GROUND_CN2 = 1.7e-14

#: Panels of the slant-path quadrature, as fractions of the path: geometric near the sensor,
#: where the ground layer of HV 5/7 falls off over 100 m of height, and near the target,
#: where the weight (1 - z/L)^(5/3) is not smooth; GL_TURB nodes each.
PATH_PANELS = (0.0, 1e-4, 3e-4, 1e-3, 3e-3, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6,
               0.7, 0.8, 0.9, 0.97, 0.99, 0.997, 0.999, 1.0)
GL_TURB = 16


def hv57_cn2(height_m, wind_m_s=HV57_WIND_M_S, ground_cn2=HV57_GROUND_CN2):
    """Hufnagel-Valley Cn^2(h), m^(-2/3), h in m above the ground (Andrews & Phillips 12.2).

    0.00594 (v/27)^2 (1e-5 h)^10 exp(-h/1000) + 2.7e-16 exp(-h/1500) + A exp(-h/100).
    """
    h = jnp.asarray(height_m, float)
    return (0.00594 * (wind_m_s / 27.0) ** 2 * (1e-5 * h) ** 10 * jnp.exp(-h / 1000.0)
            + 2.7e-16 * jnp.exp(-h / 1500.0) + ground_cn2 * jnp.exp(-h / 100.0))


def wavenumber_per_m(wavelength_um):
    """k = 2 pi / lambda, 1/m (lambda in um)."""
    return 2.0 * jnp.pi / (1e-6 * jnp.asarray(wavelength_um, float))


def horizontal_cn2_integral(cn2_m23, range_km):
    """int_0^L Cn^2 (1 - z/L)^(5/3) dz = 3 Cn^2 L / 8 for a constant Cn^2, m^(1/3)."""
    return 0.375 * cn2_m23 * 1000.0 * range_km


def _gl01(n):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def _path_nodes():
    """Fractions t of the path and weights of the composite rule for int_0^1 g(t) dt."""
    t, w = _gl01(GL_TURB)
    edges = np.asarray(PATH_PANELS)
    lo, width = edges[:-1, None], np.diff(edges)[:, None]
    return (lo + width * t[None, :]).ravel(), (width * w[None, :]).ravel()


_T, _W = _path_nodes()


def slant_cn2_integral(range_km, zenith_deg, sensor_height_m, profile=hv57_cn2):
    """int_0^L Cn^2(h_s + z cos zeta) (1 - z/L)^(5/3) dz (m^(1/3)) along a slant path.

    L = 1000 range_km m from the sensor (at ``sensor_height_m``, m) at zenith angle
    ``zenith_deg`` (90: horizontal); ``profile``: Cn^2(h) of the height in m. Composite
    Gauss-Legendre on :data:`PATH_PANELS` (fixed nodes, differentiable in every argument).
    """
    length = 1000.0 * jnp.asarray(range_km, float)
    t, w = jnp.asarray(_T), jnp.asarray(_W)
    cos_z = jnp.cos(jnp.deg2rad(jnp.asarray(zenith_deg, float)))
    h = sensor_height_m + (length * t) * cos_z
    return length * jnp.sum(w * profile(h) * (1.0 - t) ** (5.0 / 3.0))


def fried_inverse(wavelength_um, cn2_integral_m13):
    """r0^(-5/3) = 0.423 k^2 int Cn^2 w dz, m^(-5/3) (spherical wave; 0 without turbulence)."""
    return FRIED_COEF * wavenumber_per_m(wavelength_um) ** 2 * cn2_integral_m13


def fried_parameter_m(wavelength_um, cn2_integral_m13):
    """Fried parameter r0, m: (0.423 k^2 int Cn^2 w dz)^(-3/5) (inf for a zero integral)."""
    return fried_inverse(wavelength_um, cn2_integral_m13) ** (-0.6)


def turbulence_exponent(f, wavelength_um, aperture_mm, r0_inv53, exposure, alpha):
    """-ln MTF of turbulence at f (cy/mrad): 3.44 r0^(-5/3) (rho^(5/3) - alpha B(rho)).

    rho = lambda f in m (lambda in um, f in cy/mrad: rho = 1e-3 lambda_um f); B = 0 for a
    long exposure, rho^2 D^(-1/3) for rho < D and rho^(5/3) beyond (short exposure, D the
    aperture diameter in m): the bracket [1 - alpha (rho/D)^(1/3)] held at 1 - alpha past the
    diffraction cutoff.
    """
    rho = 1e-3 * wavelength_um * jnp.abs(jnp.asarray(f, float))
    rho53 = safe_pow(rho, 5.0 / 3.0)
    if exposure == "long":
        return MTF_COEF * r0_inv53 * rho53
    d = 1e-3 * aperture_mm
    inside = rho < d
    capped = jnp.where(inside, rho**2 * d ** (-1.0 / 3.0), rho53)
    return MTF_COEF * r0_inv53 * (rho53 - alpha * capped)


class TurbulencePath(eqx.Module):
    """The turbulence of a path: exposure, Cn^2 (constant, or a profile on a slant path), and
    the near/far-field alpha of the short exposure.

    exposure: "long" or "short" (static). profile: "constant" (Cn^2 = ``cn2_m23`` along the
    path) or "hv57" (Hufnagel-Valley 5/7 on a slant path from a sensor at
    ``sensor_height_m`` m with zenith angle ``zenith_deg``; ``cn2_m23`` is not read).
    field: "near" (alpha = 1) or "far" (alpha = 0.5). Concrete values are checked against
    :data:`TURBULENCE` (Cn^2 in [0, 1e-11] m^(-2/3), zenith in [0, 90] deg, height in
    [0, 2e4] m; exposure "long" or "short": no path is "none").
    """

    exposure: str = eqx.field(static=True, default="long")
    cn2_m23: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    profile: str = eqx.field(static=True, default="constant")
    zenith_deg: jnp.ndarray = eqx.field(converter=as_float, default=90.0)
    sensor_height_m: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    field: str = eqx.field(static=True, default="near")

    def __check_init__(self):
        check_fields("TurbulencePath", {k: getattr(self, k) for k in _PATH_FIELDS},
                     _PATH_FIELDS)
        if self.exposure not in EXPOSURES:
            raise ParameterError(f"TurbulencePath.exposure = {self.exposure!r}: allowed: one "
                                 f"of {', '.join(repr(e) for e in EXPOSURES)} (no path is "
                                 "turbulence 'none')")

    @property
    def alpha(self):
        return ALPHA[self.field]

    def cn2_integral(self, range_km):
        """int_0^L Cn^2 (1 - z/L)^(5/3) dz along the path to ``range_km``, m^(1/3)."""
        if self.profile == "constant":
            return horizontal_cn2_integral(self.cn2_m23, range_km)
        return slant_cn2_integral(range_km, self.zenith_deg, self.sensor_height_m)

    def fried_parameter_m(self, wavelength_um, range_km):
        """r0 (m) at ``wavelength_um`` over the path to ``range_km``."""
        return fried_parameter_m(wavelength_um, self.cn2_integral(range_km))

    def is_identity(self) -> bool:
        """Concretely no turbulence: a constant profile with Cn^2 = 0."""
        c = _concrete(self.cn2_m23)
        return self.profile == "constant" and c is not None and bool(np.all(c == 0.0))

    def mtf(self, wavelength_um, aperture_mm, range_km) -> TurbulenceMTF:
        """The turbulence MTF of an aperture (lambda in um, D in mm) at ``range_km``."""
        return TurbulenceMTF(self, wavelength_um, aperture_mm, range_km)

    def spec(self) -> dict:
        """Plain values for the reference path (:mod:`ttpjax.reference.turbulence`)."""
        return {"exposure": self.exposure, "cn2_m23": float(np.asarray(self.cn2_m23)),
                "profile": self.profile, "zenith_deg": float(np.asarray(self.zenith_deg)),
                "sensor_height_m": float(np.asarray(self.sensor_height_m)),
                "field": self.field}


class TurbulenceMTF(MTF):
    """Turbulence MTF of an aperture at one range (module docstring): long or short exposure.

    path: the :class:`TurbulencePath`; wavelength_um (um) and aperture_mm (mm): the imager's
    diffraction wavelength and aperture diameter; range_km: the path length. Bounded by 1.
    Spec kind ``turbulence`` (the path's keys with ``wavelength_um``, ``aperture_mm`` and
    ``range_km``), rebuilt by :func:`ttpjax.reference.turbulence.mtf_factory`.
    """

    path: TurbulencePath
    wavelength_um: jnp.ndarray = eqx.field(converter=as_float)
    aperture_mm: jnp.ndarray = eqx.field(converter=as_float)
    range_km: jnp.ndarray = eqx.field(converter=as_float)

    def __call__(self, f):
        r0_inv53 = fried_inverse(self.wavelength_um, self.path.cn2_integral(self.range_km))
        return jnp.exp(-turbulence_exponent(f, self.wavelength_um, self.aperture_mm, r0_inv53,
                                            self.path.exposure, self.path.alpha))

    def is_identity(self):
        return type(self.path).is_identity(self.path)

    def spec(self):
        return {"kind": "turbulence", **self.path.spec(),
                "wavelength_um": float(np.asarray(self.wavelength_um)),
                "aperture_mm": float(np.asarray(self.aperture_mm)),
                "range_km": float(np.asarray(self.range_km))}
