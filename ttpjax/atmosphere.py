"""Atmospheric contrast transmission and contrast enhancement (Sections 8.5, 9.3).

Beer's law tau(R) = exp(-beta R), beta in 1/km. Reflected light with path radiance
(Eq 8.41, sign restored): C(R) = C0 / (1 + SGR (exp(beta R) - 1)); SGR = 1 is pure Beer,
which is also the thermal case Delta T(R) = Delta T0 tau(R) (C_TGT = Delta T/(2 SCN_TMP)).
Table 8.1 SGR values are in ``SKY_TO_GROUND``. ``ATMOSPHERE`` and ``ENHANCEMENT`` are the
parameter tables of the scenario sections ``[atmosphere]`` and ``[enhancement]``; the
objects check their concrete fields against them (:func:`ttpjax.params.check_fields`).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from ._numerics import as_float
from .params import REASON_TRANSMISSION, Param, check_fields, params_by_name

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
)
ENHANCEMENT = (
    Param("mode", "str", "", "contrast enhancement", choices=ENHANCEMENT_MODES, default="none"),
    Param("display_contrast", "float", "", "held display contrast (mode 'display', Eq 8.45)",
          low=0.0, low_open=True, high=1.0, default=0.5),
)
_ATMOSPHERE_FIELDS = params_by_name(ATMOSPHERE, names=("extinction_per_km", "sky_to_ground"))
_TRANSMISSION = params_by_name(ATMOSPHERE, names=("transmission_per_km",))
_ENHANCEMENT_FIELDS = params_by_name(ENHANCEMENT)


class Atmosphere(eqx.Module):
    """Extinction beta (1/km) and sky-to-ground ratio SGR (1 = Beer's law only).

    Concrete values are checked against :data:`ATMOSPHERE` (beta in [0, 50] 1/km, SGR in
    (0, 1000]); tracers pass.
    """

    extinction_per_km: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    sky_to_ground: jnp.ndarray = eqx.field(converter=as_float, default=1.0)

    def __check_init__(self):
        check_fields("Atmosphere", {"extinction_per_km": self.extinction_per_km,
                                    "sky_to_ground": self.sky_to_ground}, _ATMOSPHERE_FIELDS)

    @classmethod
    def from_transmission(cls, transmission_per_km, sky_to_ground=1.0):
        """From the transmission over 1 km (e.g. 0.9, in (0, 1]), beta = -ln(tau_1km) 1/km."""
        check_fields("Atmosphere.from_transmission",
                     {"transmission_per_km": transmission_per_km}, _TRANSMISSION)
        return cls(-jnp.log(jnp.asarray(transmission_per_km, float)), sky_to_ground)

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
