"""Laser range-gated (LRG) SWIR imager with laser speckle (TR-230 Appendix D).

The Appendix D experiment displayed every image at the same size, so the angular
magnification grows with range: f_t = M f_e (Eq D.4) with M = 0.01028 R, R in metres
(Eq D.5). The system CTF is worked in eye space (Eq D.6),

    CTF_sys(f_e) = CTF_eye(f_e) / MTF_sys(M f_e) * sqrt(1 + alpha^2 sigma^2 / L^2),

MTF_sys = optics (centrally obscured, Eq D.8a-f) * proximity focus exp(-(f/25.5)^1.64)
(Eq D.2) * detector sinc(f w) (Eq D.9) * Gaussian display (Eq D.10). The display spots are
given as *equivalent widths* rho (0.306 mm H, 0.237 mm V at 38.1 cm): a Gaussian of
equivalent width rho has MTF exp(-pi (rho f)^2) (docs/model.md section 7; the print of Eq D.10
drops the pi).

Speckle noise (Eqs D.11-D.14): sigma^2 = sigma_h^2 sigma_v^2 / N for N averaged shots, with

    sigma_h^2 = int S_n(v) [MTF_det MTF_prox MTF_disp MTF_eye MTF_per](v)^2 dv   (D.12)
    sigma_v^2 = int S_n(v) [MTF_det MTF_prox MTF_disp MTF_eye](v)^2 dv           (D.13)
    S_n(v) = L MTF_optics(v) / int_0^inf MTF_optics(u) du                         (D.14)

(integrals over all frequencies, v in sensor-space cy/mrad; the eye MTF at v/M, the
perceptual bandpass MTF_per = B(v/f) in the horizontal only). This is exactly the core's
horizontal noise term alpha^2 n QH(xi) QV with one :class:`~ttpjax.system.NoiseSource`
whose filters are [sqrt(S_n/L), prox, det, display] (the eye and B are added by the core)
and n = C_s^2 / N: :class:`SpecklePSD` is the component returning sqrt(S_n(v)/L). C_s is
the speckle contrast, 1 for fully developed speckle (the report's case) and 0 for the
incoherent condition (no speckle noise). The noise density is dimensionless here (the
report's sigma^2/L^2 carries no time or solid-angle factor).

The system is range dependent (``range_dependent = True``, :meth:`system_at`): the core
evaluates it at each range in object space, with SMAG = M, which is the same CTF as Eq D.6
(xi = M f_e). Target: Appendix D's critical dimension at the eye is 31 mrad (sqrt(7021)
display pixels at 70.9 px/cm viewed from 38.1 cm), i.e. sqrt(A_t)/R = 31/M mrad at the
sensor: a fixed target size of 31/(0.01028 * 1000) = 3.0156 m at every range, so that
N = size TTP / R = 31 mrad * TTP_eye (Eq D.23). The report gives no target contrast; the
study states what it assumes. TTPF: Eq D.24 (``Task(v50=28, ttpf="appendix-d")``).

Eq D.23 integrates the one CTF of Eq D.6, whose perceptual filter is horizontal: the
horizontal metric, ``Task(..., direction="horizontal")`` (the ``lrg-speckle`` scenario's),
N = size TTP_H / R; a task's default direction is Eq 6.10's sqrt(TTP_H TTP_V).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._numerics import as_float, safe_sqrt
from ..display import check_glare
from ..mtf import MTF, Detector, ObscuredDiffraction, ProximityFocus, display_spot, jitter
from ..params import Domain, Param
from ..performance import Target
from ..system import NoiseSource, Observer, System, observer_from_config
from ._base import FrontEnd
from ._motion import JITTER_PARAM

GL_SPECKLE = 24  # Gauss-Legendre nodes per piece of int_0^1 MTF_optics(nu) d nu


def _gl01(n):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def obscured_mtf_integral(optics: ObscuredDiffraction):
    """int_0^inf MTF_optics(u) du (cy/mrad) of a centrally obscured aperture (Eq D.14).

    = f0 int_0^1 MTF(nu f0) d nu, f0 = D/lambda. Gauss-Legendre on the pieces between the
    kinks of Eq D.8 (nu = eps, (1-eps)/2, (1+eps)/2), sorted so that the rule follows eps
    continuously (differentiable in lambda, D and eps). eps = 0 gives 4 f0 / (3 pi).
    """
    eps = optics.obscuration
    f0 = optics.aperture_mm / optics.wavelength_um
    edges = jnp.sort(jnp.stack([jnp.zeros(()), eps, 0.5 * (1.0 - eps), 0.5 * (1.0 + eps),
                                jnp.ones(())]))
    t, w = (jnp.asarray(a) for a in _gl01(GL_SPECKLE))
    lo, hi = edges[:-1, None], edges[1:, None]
    nu = lo + (hi - lo) * t[None, :]
    vals = optics(nu * f0)
    return f0 * jnp.sum((hi - lo) * w[None, :] * vals)


class SpecklePSD(MTF):
    """sqrt(S_n(v)/L) = sqrt(MTF_optics(v) / int_0^inf MTF_optics) (Eq D.14), 1/sqrt(cy/mrad).

    A noise-shaping "filter" for a :class:`~ttpjax.system.NoiseSource`: the core squares
    its filters, so QH and QV become the sigma_h^2/L and sigma_v^2/L of Eqs D.12-D.13.
    Spec kind ``speckle_psd`` (keys ``wavelength_um``, ``aperture_mm``, ``obscuration``).
    """

    optics: ObscuredDiffraction

    def __call__(self, f):
        return safe_sqrt(self.optics(f) / obscured_mtf_integral(self.optics))

    def spec(self):
        o = self.optics.spec()
        return {"kind": "speckle_psd", "wavelength_um": o["wavelength_um"],
                "aperture_mm": o["aperture_mm"], "obscuration": o["obscuration"]}


_POS = {"low": 0.0, "low_open": True}
MODES = ("coherent", "incoherent")


class LaserGatedImager(FrontEnd):
    """The Appendix D EBCCD laser range-gated imager (Table D.1 defaults), eye-space model.

    Leaves: wavelength_um (1.57), aperture_mm (125, centrally obscured), obscuration
    (0.3125, diameter ratio), focal_length_mm (1250), detector_um (13, square),
    proximity_beta_cy_mrad (25.5, sensor space) and proximity_gamma (1.64) (Eq D.2),
    display_spot_h_mm / display_spot_v_mm (0.306 / 0.237, equivalent widths on the display),
    viewing_distance_cm (38.1), luminance_fL (5), glare_fL (0), magnification_per_m
    (0.01028: M = 0.01028 R with R in m, Eq D.5), shots (N of Eq D.11; a float leaf),
    speckle_contrast (1 coherent, 0 incoherent), target_eye_mrad (31), jitter_rms_mrad
    (line-of-sight jitter, pre-noise, :mod:`ttpjax.imagers._motion`; 0 in the report).
    ``observer``: Barten
    CTF with field = the 295 x 200 pixel image at 70.9 px/cm and 38.1 cm (5.15 deg).
    """

    DOMAIN = Domain(
        "laser-gated",
        (
            Param("wavelength_um", "float", "um", "laser wavelength", high=100.0, default=1.57,
                  **_POS),
            Param("aperture_mm", "float", "mm", "aperture diameter (centrally obscured)",
                  high=1e5, default=125.0, **_POS),
            Param("obscuration", "float", "", "central obscuration (diameter ratio)", low=0.0,
                  high=1.0, high_open=True, default=0.3125),
            Param("focal_length_mm", "float", "mm", "focal length", high=1e6, default=1250.0,
                  **_POS),
            Param("detector_um", "float", "um", "detector size (square)", high=1e4,
                  default=13.0, **_POS),
            Param("proximity_beta_cy_mrad", "float", "cy/mrad", "proximity-focus beta "
                  "(Eq D.2, sensor space)", high=1e4, default=25.5, **_POS),
            Param("proximity_gamma", "float", "", "proximity-focus exponent (Eq D.2)",
                  high=10.0, default=1.64, **_POS),
            Param("display_spot_h_mm", "float", "mm", "horizontal Gaussian display spot, "
                  "equivalent width", low=0.0, high=100.0, default=0.306),
            Param("display_spot_v_mm", "float", "mm", "vertical Gaussian display spot, "
                  "equivalent width", low=0.0, high=100.0, default=0.237),
            Param("viewing_distance_cm", "float", "cm", "eye-to-display distance", high=1e4,
                  default=38.1, **_POS),
            Param("luminance_fL", "float", "fL", "average display luminance", high=1e4,
                  default=5.0, **_POS),
            Param("glare_fL", "float", "fL", "display glare (< luminance)", low=0.0,
                  default=0.0),
            Param("magnification_per_m", "float", "1/m", "M/R of Eq D.5 (range in m)",
                  high=1e3, default=0.01028, **_POS),
            Param("mode", "str", "", "coherent (speckle) or incoherent (no speckle noise)",
                  choices=MODES, default="coherent"),
            Param("shots", "int", "", "number of averaged laser shots N (Eq D.11)", low=1,
                  high=100_000, default=1),
            Param("speckle_contrast", "float", "", "speckle contrast C_s in coherent mode "
                  "(1 = fully developed)", low=0.0, high=1.0, default=1.0),
            Param("target_eye_mrad", "float", "mrad", "target critical dimension at the eye "
                  "(Eq D.23: 31 mrad)", high=1e4, default=31.0, **_POS),
            Param("image_pixels_h", "int", "", "displayed image width, pixels (for the "
                  "observer field)", low=1, high=100_000, default=295),
            Param("image_pixels_v", "int", "", "displayed image height, pixels", low=1,
                  high=100_000, default=200),
            Param("display_pixels_per_cm", "float", "1/cm", "display pixel density",
                  high=1e4, default=70.9, **_POS),
            JITTER_PARAM,
            Param("observer", "table", "", "observer: field_deg (default: the image), eyes, "
                  "ctf/mtf models", default={}),
        ),
    )
    range_dependent = True

    wavelength_um: jnp.ndarray = eqx.field(converter=as_float, default=1.57)
    aperture_mm: jnp.ndarray = eqx.field(converter=as_float, default=125.0)
    obscuration: jnp.ndarray = eqx.field(converter=as_float, default=0.3125)
    focal_length_mm: jnp.ndarray = eqx.field(converter=as_float, default=1250.0)
    detector_um: jnp.ndarray = eqx.field(converter=as_float, default=13.0)
    proximity_beta_cy_mrad: jnp.ndarray = eqx.field(converter=as_float, default=25.5)
    proximity_gamma: jnp.ndarray = eqx.field(converter=as_float, default=1.64)
    display_spot_h_mm: jnp.ndarray = eqx.field(converter=as_float, default=0.306)
    display_spot_v_mm: jnp.ndarray = eqx.field(converter=as_float, default=0.237)
    viewing_distance_cm: jnp.ndarray = eqx.field(converter=as_float, default=38.1)
    luminance_fL: jnp.ndarray = eqx.field(converter=as_float, default=5.0)
    glare_fL: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    magnification_per_m: jnp.ndarray = eqx.field(converter=as_float, default=0.01028)
    shots: jnp.ndarray = eqx.field(converter=as_float, default=1.0)
    speckle_contrast: jnp.ndarray = eqx.field(converter=as_float, default=1.0)
    target_eye_mrad: jnp.ndarray = eqx.field(converter=as_float, default=31.0)
    jitter_rms_mrad: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    observer: Observer = eqx.field(default_factory=lambda: Observer(field_deg=5.152))

    def check_consistency(self):
        check_glare("LaserGatedImager", self.glare_fL, self.luminance_fL)

    @classmethod
    def check_config(cls, cfg):
        check_glare("imager", cfg["glare_fL"], cfg["luminance_fL"])
        return cfg

    @classmethod
    def from_config(cls, cfg):
        """Build from a validated ``[imager]`` table (numeric values may be tracers)."""
        keys = ("wavelength_um", "aperture_mm", "obscuration", "focal_length_mm",
                "detector_um", "proximity_beta_cy_mrad", "proximity_gamma",
                "display_spot_h_mm", "display_spot_v_mm", "viewing_distance_cm",
                "luminance_fL", "glare_fL", "magnification_per_m", "target_eye_mrad",
                "jitter_rms_mrad")
        coherent = cfg["mode"] == "coherent"
        field = image_field_deg(cfg["image_pixels_h"], cfg["image_pixels_v"],
                                cfg["display_pixels_per_cm"], cfg["viewing_distance_cm"])
        return cls(
            **{k: cfg[k] for k in keys},
            shots=cfg["shots"],
            speckle_contrast=cfg["speckle_contrast"] if coherent else 0.0,
            observer=observer_from_config(cfg.get("observer", {}), field),
        )

    @classmethod
    def incoherent(cls, **kwargs):
        """The incoherent condition of Table D.2 (no speckle noise)."""
        return cls(speckle_contrast=0.0, **kwargs)

    # ------------------------------------------------------------------ physics
    def magnification_at(self, range_km):
        """M = 0.01028 R (Eq D.5), R = 1000 range_km metres."""
        return self.magnification_per_m * 1000.0 * jnp.asarray(range_km, float)

    def optics_pupil(self):
        """(wavelength_um, aperture_mm): the laser wavelength and the outer aperture diameter."""
        return self.wavelength_um, self.aperture_mm

    def optics(self):
        return ObscuredDiffraction(self.wavelength_um, self.aperture_mm, self.obscuration)

    def speckle_density(self):
        """n = C_s^2 / N (Eq D.11): multiplies alpha^2 (sigma_h^2/L)(sigma_v^2/L) in the core."""
        return self.speckle_contrast**2 / self.shots

    def system_at(self, range_km) -> System:
        """The object-space System at one range (km): SMAG = M(R), speckle noise source."""
        m = self.magnification_at(range_km)
        optics = self.optics()
        prox = ProximityFocus(self.proximity_beta_cy_mrad, self.proximity_gamma)
        det = Detector(self.detector_um / self.focal_length_mm)  # um / mm = mrad
        disp_h = display_spot(self.display_spot_h_mm, self.viewing_distance_cm, m)
        disp_v = display_spot(self.display_spot_v_mm, self.viewing_distance_cm, m)
        post_h, post_v = (prox, det, disp_h), (prox, det, disp_v)
        psd = SpecklePSD(optics)
        pre = (optics, jitter(self.jitter_rms_mrad))
        return System(
            h_pre=pre,
            h_post=post_h,
            v_pre=pre,
            v_post=post_v,
            noise=(NoiseSource(self.speckle_density(), (psd,) + post_h, (psd,) + post_v),),
            luminance_fL=self.luminance_fL,
            magnification=m,
            observer=self.observer,
            glare_fL=self.glare_fL,
            contrast_gain=1.0,
            sample_pitch_h_mrad=None,
            sample_pitch_v_mrad=None,
        )

    def target_size_m(self):
        """Target size (m) with sqrt(A)/R = target_eye_mrad / M at every range (Eq D.23)."""
        return self.target_eye_mrad / (self.magnification_per_m * 1000.0)

    def target(self, contrast):
        """The Appendix D target (31 mrad at the eye) with zero-range contrast ``contrast``."""
        return Target(self.target_size_m(), contrast)

    def spec(self) -> dict:
        """Plain floats for :func:`ttpjax.reference.imagers_thermal.laser_gated_system_spec`."""
        names = ("wavelength_um", "aperture_mm", "obscuration", "focal_length_mm",
                 "detector_um", "proximity_beta_cy_mrad", "proximity_gamma",
                 "display_spot_h_mm", "display_spot_v_mm", "viewing_distance_cm",
                 "luminance_fL", "glare_fL", "magnification_per_m", "shots",
                 "speckle_contrast", "target_eye_mrad", "jitter_rms_mrad")
        out = {"type": "laser-gated"}
        out.update({k: float(np.asarray(getattr(self, k))) for k in names})
        out["observer"] = {
            "field_deg": float(np.asarray(self.observer.field_deg)),
            "eyes": int(self.observer.eyes),
            "ctf_model": self.observer.ctf_model,
            "mtf_model": self.observer.mtf_model,
        }
        return out


def image_field_deg(pixels_h, pixels_v, pixels_per_cm, viewing_distance_cm):
    """Barten's w: sqrt of the displayed image area in degrees (295 x 200 px, 70.9/cm, 38.1 cm
    -> 5.15 deg)."""
    side_cm = jnp.sqrt(jnp.asarray(pixels_h * pixels_v, float)) / pixels_per_cm
    return jnp.degrees(side_cm / viewing_distance_cm)
