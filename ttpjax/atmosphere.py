"""Atmospheric contrast transmission and contrast enhancement (Sections 8.5, 9.3).

Beer's law tau(R) = exp(-beta R), beta in 1/km. Reflected light with path radiance
(Eq 8.41, sign restored): C(R) = C0 / (1 + SGR (exp(beta R) - 1)); SGR = 1 is pure Beer,
which is also the thermal case Delta T(R) = Delta T0 tau(R) (C_TGT = Delta T/(2 SCN_TMP)).
Table 8.1 SGR values are in ``SKY_TO_GROUND``.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from ._numerics import as_float

#: Table 8.1 sky-to-ground ratios.
SKY_TO_GROUND = {
    "desert-clear": 1.4,
    "desert-overcast": 7.0,
    "forest-clear": 5.0,
    "forest-overcast": 25.0,
    "typical": 3.0,
}

ENHANCEMENT_MODES = ("none", "display", "thermal-gain")


class Atmosphere(eqx.Module):
    """Extinction beta (1/km) and sky-to-ground ratio SGR (1 = Beer's law only)."""

    extinction_per_km: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    sky_to_ground: jnp.ndarray = eqx.field(converter=as_float, default=1.0)

    @classmethod
    def from_transmission(cls, transmission_per_km, sky_to_ground=1.0):
        """From the transmission over 1 km (e.g. 0.9), beta = -ln(tau_1km)."""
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
    with tau(R), so the noise term grows by 1/tau(R)^2 (Section 9.3.3).
    """

    mode: str = eqx.field(static=True, default="none")
    display_contrast: jnp.ndarray = eqx.field(converter=as_float, default=0.5)

    def __check_init__(self):
        if self.mode not in ENHANCEMENT_MODES:
            raise ValueError(
                f"enhancement mode={self.mode!r}: use one of {', '.join(ENHANCEMENT_MODES)}"
            )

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
