"""The display every imager carries: luminance, glare, spot, reconstruction, magnification.

Object-space conversion: a display of height ``height_cm`` shows the vertical field of view
``fov_v_mrad``, so 1 cm on the display is fov_v/height mrad in object space. The system
magnification (Eq 4.2) is the display's angular height at the eye over the field of view:
SMAG = (1000 height/viewing_distance) / fov_v (small angles). A display can instead be given
a fixed ``magnification`` (Section 4.5 style), in which case height and distance are unused.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from ._numerics import as_float, concrete
from .mtf import Gaussian, Reconstruction
from .params import Domain, Param, check_fields, check_relation, params_by_name
from .units import MRAD_PER_RAD

RECONSTRUCTIONS = ("none", "replicate", "bilinear", "bicubic")


class Display(eqx.Module):
    """A display and its viewing geometry.

    luminance_fL: average luminance, fL. glare_fL: glare luminance, fL (Eq 4.12).
    height_cm, viewing_distance_cm: display height and eye distance, cm (set SMAG).
    magnification: if > 0, overrides the geometry (SMAG given directly).
    spot_sigma_cm: Gaussian spot standard deviation on the display, cm (0 = ideal).
    reconstruction: pixel reconstruction ("replicate", "bilinear", "bicubic" or "none").
    Concrete values are checked against :data:`DISPLAY_DOMAIN`, and glare must be below
    the luminance (:func:`check_glare`); tracers pass.
    """

    luminance_fL: jnp.ndarray = eqx.field(converter=as_float)
    height_cm: jnp.ndarray = eqx.field(converter=as_float, default=15.0)
    viewing_distance_cm: jnp.ndarray = eqx.field(converter=as_float, default=38.1)
    magnification: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    glare_fL: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    spot_sigma_cm: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    reconstruction: str = eqx.field(static=True, default="replicate")

    def __check_init__(self):
        values = vars(self)  # the fields, without a Module attribute lookup each
        check_fields("Display", {name: values[name] for name in _DISPLAY_FIELDS},
                     _DISPLAY_FIELDS)
        check_glare("Display", values["glare_fL"], values["luminance_fL"])

    def system_magnification(self, fov_v_mrad):
        """SMAG (Eq 4.2) for a vertical field of view in mrad."""
        geometric = MRAD_PER_RAD * self.height_cm / self.viewing_distance_cm / fov_v_mrad
        return jnp.where(self.magnification > 0.0, self.magnification, geometric)

    def field_deg(self, aspect=1.0):
        """Barten's w: square root of the display area in degrees at the eye."""
        h_deg = jnp.degrees(self.height_cm / self.viewing_distance_cm)
        return h_deg * jnp.sqrt(aspect)

    def mtfs(self, fov_v_mrad, pixel_pitch_mrad):
        """Display MTFs in object space: Gaussian spot, then pixel reconstruction."""
        mrad_per_cm = fov_v_mrad / self.height_cm
        spot = concrete(self.spot_sigma_cm)
        # a spot of (concretely) zero size stays a concrete 0: an identity the chain skips
        out = (Gaussian(0.0 if spot is not None and spot == 0.0 else
                        self.spot_sigma_cm * mrad_per_cm),)
        if self.reconstruction != "none":
            out = out + (Reconstruction(pixel_pitch_mrad, method=self.reconstruction),)
        return out


DISPLAY_DOMAIN = Domain(
    "display",
    (
        Param("luminance_fL", "float", "fL", "average display luminance", low=0.0, low_open=True,
              high=1e4),
        Param("height_cm", "float", "cm", "display height", low=0.0, low_open=True, default=15.0),
        Param("viewing_distance_cm", "float", "cm", "eye-to-display distance", low=0.0,
              low_open=True, default=38.1),
        Param("magnification", "float", "", "system magnification SMAG (0: from geometry)",
              low=0.0, default=0.0),
        Param("glare_fL", "float", "fL", "display glare luminance (< luminance)", low=0.0,
              default=0.0),
        Param("spot_sigma_cm", "float", "cm", "Gaussian spot standard deviation", low=0.0,
              default=0.0),
        Param("reconstruction", "str", "", "pixel reconstruction", choices=RECONSTRUCTIONS,
              default="replicate"),
    ),
)


_DISPLAY_FIELDS = params_by_name(DISPLAY_DOMAIN)


def check_glare(path: str, glare_fL, luminance_fL) -> None:
    """ParameterError unless the glare is below the luminance (both fL; ``path`` names the
    display, e.g. ``imager.display``); JAX tracers are not compared."""
    check_relation(f"{path}.glare_fL", glare_fL, "luminance_fL", luminance_fL,
                   lambda g, lum: g < lum, "below", "fL")


def display_from_config(cfg: dict) -> Display:
    """A Display from a validated ``[imager.display]`` table (values may be JAX tracers)."""
    return Display(**cfg)
