"""Atmospheric contrast transmission and contrast enhancement (Sections 8.5, 9.3).

Beer's law tau(R) = exp(-beta R), beta in 1/km. Reflected light with path radiance
(Eq 8.41, sign restored): C(R) = C0 / (1 + SGR (exp(beta R) - 1)); SGR = 1 is pure Beer,
which is also the thermal case Delta T(R) = Delta T0 tau(R) (C_TGT = Delta T/(2 SCN_TMP)).
Table 8.1 SGR values are in ``SKY_TO_GROUND``. ``ATMOSPHERE`` and ``ENHANCEMENT`` are the
parameter tables of the scenario sections ``[atmosphere]`` and ``[enhancement]``; the
objects check their concrete fields against them (:func:`ttpjax.params.check_fields`).

Turbulence (:mod:`ttpjax.turbulence`): ``Atmosphere.turbulence`` is None (no turbulence, the
model of the report) or a :class:`~ttpjax.turbulence.TurbulencePath`; with one, the imager is
seen through :class:`TurbulentImager`, whose System at each range has the turbulence MTF in
both pre-noise chains (it blurs the scene, not the noise).
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax.numpy as jnp

from ._numerics import as_float
from .params import REASON_TRANSMISSION, Param, ParameterError, check_fields, params_by_name
from .system import System
from .turbulence import TURBULENCE, TurbulencePath

#: Table 8.1 sky-to-ground ratios.
SKY_TO_GROUND = {
    "desert-clear": 1.4,
    "desert-overcast": 7.0,
    "forest-clear": 5.0,
    "forest-overcast": 25.0,
    "typical": 3.0,
}

ENHANCEMENT_MODES = ("none", "display", "thermal-gain")

ATMOSPHERE = (
    Param("transmission_per_km", "float", "", "Beer's-law transmission over 1 km", low=0.0,
          low_open=True, high=1.0, optional=True, reason=REASON_TRANSMISSION),
    Param("extinction_per_km", "float", "1/km", "Beer's-law coefficient beta", low=0.0,
          high=50.0, optional=True),
    Param("sky_to_ground", "float", "", "SGR (1 = Beer's law only)", low=0.0, low_open=True,
          high=1000.0, optional=True),
    Param("sky_to_ground_preset", "str", "", "Table 8.1 SGR", choices=tuple(SKY_TO_GROUND),
          optional=True),
    *TURBULENCE,
)
TURBULENCE_KEYS = tuple(p.name for p in TURBULENCE)
ENHANCEMENT = (
    Param("mode", "str", "", "contrast enhancement", choices=ENHANCEMENT_MODES, default="none"),
    Param("display_contrast", "float", "", "held display contrast (mode 'display', Eq 8.45)",
          low=0.0, low_open=True, high=1.0, default=0.5),
)
_ATMOSPHERE_FIELDS = params_by_name(ATMOSPHERE, names=("extinction_per_km", "sky_to_ground"))
_TRANSMISSION = params_by_name(ATMOSPHERE, names=("transmission_per_km",))
_ENHANCEMENT_FIELDS = params_by_name(ENHANCEMENT)


class Atmosphere(eqx.Module):
    """Extinction beta (1/km), sky-to-ground ratio SGR (1 = Beer's law only), turbulence.

    ``turbulence``: None (none) or a :class:`~ttpjax.turbulence.TurbulencePath`; whether
    there is one is part of the pytree's structure, so the model without turbulence is
    traced exactly as without this field.

    Concrete values are checked against :data:`ATMOSPHERE` (beta in [0, 50] 1/km, SGR in
    (0, 1000]); tracers pass.
    """

    extinction_per_km: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    sky_to_ground: jnp.ndarray = eqx.field(converter=as_float, default=1.0)
    turbulence: TurbulencePath | None = None

    def __check_init__(self):
        check_fields("Atmosphere", {"extinction_per_km": self.extinction_per_km,
                                    "sky_to_ground": self.sky_to_ground}, _ATMOSPHERE_FIELDS)

    @classmethod
    def from_transmission(cls, transmission_per_km, sky_to_ground=1.0, turbulence=None):
        """From the transmission over 1 km (e.g. 0.9, in (0, 1]), beta = -ln(tau_1km) 1/km."""
        check_fields("Atmosphere.from_transmission",
                     {"transmission_per_km": transmission_per_km}, _TRANSMISSION)
        return cls(-jnp.log(jnp.asarray(transmission_per_km, float)), sky_to_ground,
                   turbulence)

    def turbulent(self, imager):
        """``imager`` seen through this atmosphere's turbulence (:class:`TurbulentImager`),
        or ``imager`` itself without turbulence."""
        if self.turbulence is None:
            return imager
        wavelength_um, aperture_mm = optics_pupil(imager)
        return TurbulentImager(imager, self.turbulence, wavelength_um, aperture_mm)

    def transmission(self, range_km):
        """tau(R) = exp(-beta R) (Beer's law)."""
        return jnp.exp(-self.extinction_per_km * range_km)

    def contrast(self, contrast0, range_km):
        """Apparent contrast at range (Eq 8.41): C0 / (1 + SGR (exp(beta R) - 1))."""
        return contrast0 / (1.0 + self.sky_to_ground * jnp.expm1(self.extinction_per_km * range_km))


class ContrastEnhancement(eqx.Module):
    """How displayed contrast is set at each range (Eq 8.45, Section 9.3.3).

    mode "none": kappa = the system's contrast gain. "display": the display contrast is held
    at ``display_contrast`` (0.25 or 0.5 in the report), kappa = C_dsp / C_TGT(R) (Eq 8.45).
    "thermal-gain": gain follows the target, C_TGT = C0 at all ranges and SCN_TMP shrinks
    with tau(R), so the noise term grows by 1/tau(R)^2 (Section 9.3.3). Concrete values are
    checked against :data:`ENHANCEMENT` (display_contrast in (0, 1]).
    """

    mode: str = eqx.field(static=True, default="none")
    display_contrast: jnp.ndarray = eqx.field(converter=as_float, default=0.5)

    def __check_init__(self):
        check_fields("ContrastEnhancement", {"mode": self.mode,
                                             "display_contrast": self.display_contrast},
                     _ENHANCEMENT_FIELDS)

    def apply(self, contrast0, atmosphere: Atmosphere, range_km, contrast_gain):
        """(C_TGT, kappa, noise_scale) at each range."""
        if self.mode == "thermal-gain":
            tau = atmosphere.transmission(range_km)
            c = jnp.broadcast_to(contrast0, jnp.shape(tau))
            return c, jnp.broadcast_to(contrast_gain, c.shape), 1.0 / tau**2
        c = atmosphere.contrast(contrast0, range_km)
        if self.mode == "display":
            return c, self.display_contrast / c, jnp.ones_like(c)
        return c, jnp.broadcast_to(contrast_gain, c.shape), jnp.ones_like(c)


def optics_pupil(imager):
    """(wavelength_um, aperture_mm) of an imager's optics, from its ``optics_pupil()``: the
    wavelength (um) and aperture diameter (mm) of its diffraction MTF. ParameterError for
    an imager without them (a bare System, a generic imager without a diffraction MTF)."""
    method = getattr(type(imager), "optics_pupil", None)
    if method is None:
        name = getattr(getattr(type(imager), "DOMAIN", None), "name", type(imager).__name__)
        raise ParameterError(
            f"atmosphere.turbulence: the {name} imager has no optics aperture and wavelength, "
            "which the turbulence MTF needs (give a front end with optics; a generic imager "
            "needs a diffraction MTF in h_pre)")
    return method(imager)


class TurbulentImager(eqx.Module):
    """An imager seen through turbulence: range dependent, its System at each range the
    imager's with the turbulence MTF appended to ``h_pre`` and ``v_pre``.

    imager: a System or a front end (range dependent or not); path: the
    :class:`~ttpjax.turbulence.TurbulencePath`; wavelength_um (um) and aperture_mm (mm): the
    imager's optics (:func:`optics_pupil`). The MTF is bounded by 1, so the chains'
    peak-search structure (:attr:`ttpjax.system.System.peak_search`) is unchanged.
    """

    imager: object
    path: TurbulencePath
    wavelength_um: jnp.ndarray
    aperture_mm: jnp.ndarray
    range_dependent = True

    def base_system_at(self, range_km) -> System:
        """The imager's own System at ``range_km`` (without turbulence)."""
        im = self.imager
        if getattr(im, "range_dependent", False):
            return im.system_at(range_km)
        return im if isinstance(im, System) else im.system()

    def system_at(self, range_km) -> System:
        """The System at ``range_km`` with the turbulence MTF in both pre-noise chains."""
        base = self.base_system_at(range_km)
        turb = self.path.mtf(self.wavelength_um, self.aperture_mm, range_km)
        return dataclasses.replace(base, h_pre=base.h_pre + (turb,),
                                   v_pre=base.v_pre + (turb,))


def turbulence_from_config(a: dict) -> TurbulencePath | None:
    """The TurbulencePath of a validated ``[atmosphere]`` table, or None (turbulence "none").

    ParameterError when path keys are given without turbulence, ``cn2_m23`` with the hv57
    profile, or ``zenith_deg`` / ``sensor_height_m`` with the constant one.
    """
    mode = a.get("turbulence", "none")
    given = [k for k in TURBULENCE_KEYS[1:] if k in a]
    if mode == "none":
        if given:
            raise ParameterError(f"atmosphere.{given[0]}: read only with atmosphere.turbulence "
                                 "= 'long' or 'short' (turbulence is 'none')")
        return None
    profile = a.get("cn2_profile", "constant")
    wrong = ("cn2_m23",) if profile == "hv57" else ("zenith_deg", "sensor_height_m")
    for k in wrong:
        if k in a:
            raise ParameterError(f"atmosphere.{k}: not read with cn2_profile = {profile!r} "
                                 "(cn2_m23 is the constant profile's Cn^2; zenith_deg and "
                                 "sensor_height_m place the hv57 slant path)")
    return TurbulencePath(mode, a.get("cn2_m23", 0.0), profile, a.get("zenith_deg", 90.0),
                          a.get("sensor_height_m", 0.0), a.get("turbulence_field", "near"))
