"""Image-intensifier front ends (TR-230 Sections 8.2-8.4, Eqs 8.17-8.40; Appendix E 3-6).

Common cathode physics (all per second per square milliradian of object space):

* Photocurrent per cm^2 of cathode (Eq 8.17), A/cm^2:
  RT, RB = 1/(4 F#^2) int I(l) T(l) R(l) Rsp(l) C(l) dl (Rsp the photocathode response,
  A/W; the spectra sampled on the static grid and read as linear between its nodes, the
  integral of their product exact: :func:`ttpjax.imagers.reflective.spectral_integral`).
* Signal (Eq 8.18): Eav = 0.5e-6 (RT + RB) Fo^2 Bio / e  (3.13e12 (RT+RB) Fo^2 Bio with
  e = 1.6e-19); Fo in cm, Fo^2 cm^2 of cathode per square radian; Bio = 2 for binocular
  (two tubes), else 1.
* EBI dark current (Eq 8.19): DC = EBI Resp 1e-6 / 929.03 A/cm^2 (EBI in fc of 2856 K light,
  Resp in uA/lm; 929.03 cm^2 per ft^2). Resp defaults to the response curve's own
  responsivity to 2856 K light (:func:`ttpjax.spectra.luminous_responsivity_uA_lm`).
* Eq 8.20 (garbled in print, derived): the EBI current is a Poisson stream of DC/e
  electrons per s per cm^2 of cathode; per mrad^2 of object space that is
  1e-6 DC Fo^2 / e, and two tubes double it like the signal, so

      Enoise = Eav + 1e-6 DC_EBI Fo^2 Bio / e     (= Eav + 6.25e12 DC_EBI Fo^2 Bio),

  a variance density (electrons per s per mrad^2). The print's 6.25E6 is this factor with
  DC in uA/cm^2, i.e. without Eq 8.19's 1E-6.
* Output brightness (Eqs 8.21-8.22): Gelec = Gtube 929.03 / Resp (fL cm^2 / uA);
  Bout = (0.5 (RT + RB) 1e6 Gelec + EBI Gtube) tau (RT, RB in A/cm^2, hence 1e6 to uA).
  An automatic brightness control caps the phosphor brightness at ``brightness_limit_fL``
  (0: no limit) by lowering the tube gain; that changes neither the noise nor the EBI
  contrast ratio.
* Eq 8.23: CTF_sys = CTF / ((Eav/Enoise) Hsys) sqrt(1/kappa^2 + alpha^2 Nf^2 Enoise QH QV
  / Eav^2). The tube noise density handed to the core is Nf^2 Enoise / Eav^2 (s mrad^2);
  Eav/Enoise, the contrast loss from the uniform EBI glow, is passed as the display glare
  L_g = L (1 - M)/(1 + M) that makes the core's M_dsp = (L - L_g)/(L + L_g) equal to it
  (times the video display's own glare modulation for the camera types).

CCD noise in cathode-electron equivalents (Eqs 8.27 and 8.40 are garbled in print; both
follow from one derivation). Per CCD pixel per field the read-out variance is
sigma^2 = E_amp^2 + E_DC + n (CCD electrons^2: amplifier rms squared, dark electrons, and
the Poisson variance of the n electrons the CCD collects per field). At T_CCD fields per
second and P CCD pixels per mrad^2 of object space that is a variance density
V = sigma^2 T_CCD P. If one cathode photoelectron becomes g CCD electrons on average, a
CCD variance V is the same as a cathode-referred variance V / g^2, which adds in quadrature
to Enoise and is filtered by its own (CCD-electronics, display, eye) MTFs:

    E_CCD = (E_amp^2 + E_DC + n) T_CCD P / g^2.

* I2 optically coupled to a CCD (8.3, Eq 8.27): the tube output plane is imaged on the CCD
  with reduction ratios Kh, Kv (fiber taper or relay lens) and illuminance transfer
  tau_c (CCD illuminance E_ccd = tau_c Bphos, fc per fL; a fiber taper conserves at most
  luminance, so tau_c <= its transmission). A CCD pixel (area Apix = Hpit Vpit cm^2) sees
  Kh Kv Apix of cathode, so P = 1e-6 Fo^2 / (Kh Kv Apix); with R_CCD the fc*s that make one
  CCD electron per pixel, n = E_ccd / (R_CCD T_CCD) and the gain is
  g = (tau_c 1e6 Gelec j / R_CCD) / (j Kh Kv Apix / e) = tau_c 1e6 Gelec e / (R_CCD Kh Kv
  Apix). Substituting Gelec = Gtube 929.03 / Resp gives the printed structure,

      E_CCD = kappa_cst (E_amp^2 T_CCD + E_ccd / R_CCD) R_CCD^2 Apix Kh Kv Fo^2 Resp^2
              / (tau_c Gtube)^2,   kappa_cst = 1e-18 / (929.03 e)^2 = 4.53e13,

  which reproduces the report's constant 4.53E13.
* CCD inside the tube (8.4, Eq 8.40): cathode electrons hit the CCD directly with electron
  gain G_e (bombardment and/or MCP), 1:1 geometry: P = 1e-6 Fo^2 / (Hpit Vpit), g = G_e,
  n = (0.5 (RT + RB) + DC_EBI) Hdet Vdet G_e / (e T_CCD), so

      E_CCD = 1e-6 (E_amp^2 + E_DC + (0.5 (RT+RB) + DC) Hdet Vdet G_e / (e T_CCD)) T_CCD Fo^2
              / (Hpit Vpit G_e^2),

  the printed 8.40 with its lost fraction bars and e restored (and the EBI electrons the
  CCD also collects). The multiplication noise of the gain stage is the tube's Nf.

Limits: E_amp, E_DC -> 0 and R_CCD -> 0 (I2-CCD) or G_e -> inf (EBCCD) make E_CCD -> 0 and
recover Eq 8.23 with the camera's MTFs (tested).
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .. import spectra as S
from ..display import Display, display_from_config
from ..mtf import Diffraction, FiberTaper, Gaussian, ProximityFocus, jitter
from ..params import (
    REASON_F_NUMBER,
    REASON_FILL,
    REASON_FRACTION,
    REASON_NOISE_FACTOR,
    REASON_TRANSMISSION,
    Domain,
    Param,
)
from ..system import NoiseSource, Observer, System, observer_from_config
from ._base import FrontEnd
from ._motion import JITTER_PARAM, MOTION_KEYS, MOTION_PARAMS, motion_config
from ._motion import motion_mtfs as _motion_mtfs
from .reflective import (
    COMMON_SPECTRA,
    DISPLAY_PARAM,
    E_CHARGE,
    FIELD_PARAMS,
    GRID_PARAM,
    OBSERVER_PARAM,
    _leaf,
    _opt_leaf,
    ccd_mtfs,
    check_display,
    check_grid,
    check_illumination,
    check_spectra_lengths,
    contrast_from_currents,
    display_spec,
    glare_for_modulation,
    illumination_params,
    observer_spec,
    resolve_common_spectra,
    resolve_illumination,
    resolve_spectrum,
    spectral_integral,
)

CM2_PER_FT2 = 929.0304
VIEWING = ("binocular", "biocular", "monocular")
COUPLINGS = ("fiber-taper", "relay-lens")
FC_LM_CM2 = 1.0 / CM2_PER_FT2  # lm/cm^2 in one fc
H_PLANCK = 6.62607015e-34
C_LIGHT = 2.99792458e8

ARRAY_KEYS = ("illumination_W_cm2_um", "atmosphere_transmission_values",
              "target_reflectance_values", "background_reflectance_values",
              "cathode_response_A_W", "optics_transmission_values")


#: 683 int P_2856 V dl, lm/cm^2 per (W cm^-2 um^-1) of 2856 K Planck exitance (numpy, at
#: import; analytic integrand, converged to ~1e-15: :func:`ttpjax.spectra.lumens_2856_per_W_cm2`).
LUMENS_2856 = S.lumens_2856_per_W_cm2()


# ------------------------------------------------------------------- shared cathode
class _Cathode(FrontEnd):
    """Fields and physics shared by the three intensifier front ends (not registered)."""

    wavelength_um: tuple = eqx.field(static=True)
    illumination: jnp.ndarray = _leaf()
    atmosphere_transmission: jnp.ndarray = _leaf()
    target_reflectance: jnp.ndarray = _leaf()
    background_reflectance: jnp.ndarray = _leaf()
    cathode_response_A_W: jnp.ndarray = _leaf()
    optics_transmission: jnp.ndarray = _leaf()
    focal_length_cm: jnp.ndarray = _leaf()
    f_number: jnp.ndarray = _leaf()
    illumination_scale: jnp.ndarray = _leaf(default=1.0)
    responsivity_uA_lm: jnp.ndarray | None = _opt_leaf(default=None)
    ebi_fc: jnp.ndarray = _leaf(default=2.3e-8)
    noise_factor: jnp.ndarray = _leaf(default=2.0)
    tube_mtf_beta_cy_mm: jnp.ndarray = _leaf(default=25.0)
    tube_mtf_gamma: jnp.ndarray = _leaf(default=1.25)
    optics_wavelength_um: jnp.ndarray | None = _opt_leaf(default=None)
    optics_blur_mrad: jnp.ndarray = _leaf(default=0.0)
    jitter_rms_mrad: jnp.ndarray = _leaf(default=0.0)

    FIELD_PARAMS: ClassVar[dict] = FIELD_PARAMS

    def check_consistency(self):
        check_grid(type(self).__name__, self.wavelength_um, {
            "illumination": self.illumination,
            "atmosphere_transmission": self.atmosphere_transmission,
            "target_reflectance": self.target_reflectance,
            "background_reflectance": self.background_reflectance,
            "cathode_response_A_W": self.cathode_response_A_W,
            "optics_transmission": self.optics_transmission,
        })

    def _factors(self, reflectance):
        """The spectra of Eq 8.17 as separate factors on the grid: illumination (per unit
        ``illumination_scale``), atmosphere, ``reflectance``, cathode response, optics."""
        return (self.illumination, self.atmosphere_transmission, reflectance,
                self.cathode_response_A_W, self.optics_transmission)

    def photocurrents_A_cm2(self):
        """(RT, RB): cathode photocurrent density for target and background, A/cm^2 (Eq 8.17)."""
        k = self.illumination_scale / (4.0 * self.f_number**2)
        lam = self.wavelength_um
        rt = k * spectral_integral(lam, *self._factors(self.target_reflectance))
        rb = k * spectral_integral(lam, *self._factors(self.background_reflectance))
        return rt, rb

    def target_contrast(self):
        """Zero-range contrast from the reflectances (Eq 6.3, uniform target): |RT-RB|/(RT+RB)."""
        return contrast_from_currents(*self.photocurrents_A_cm2())

    def responsivity(self):
        """Resp, uA/lm of 2856 K light: given, or from the response curve.

        1e6 int P_2856 Rsp dl / LUMENS_2856, the Planck exitance sampled on the grid and, like
        the response, read as linear between the nodes (exact product integral,
        :func:`~ttpjax.imagers.reflective.spectral_integral`; equals
        :func:`ttpjax.spectra.luminous_responsivity_uA_lm`)."""
        if self.responsivity_uA_lm is not None:
            return self.responsivity_uA_lm
        lam = np.asarray(self.wavelength_um, float)
        planck = S.planck_W_cm2_um(lam, S.ILLUMINANT_A_K)
        amps = spectral_integral(lam, planck, self.cathode_response_A_W)
        return 1e6 * amps / LUMENS_2856

    def mean_wavelength_um(self):
        """Signal-weighted mean wavelength, um: int l S dl / int S dl, S the Eq 8.17
        integrand for RT + RB (lambda one more linear factor, exact; the scale cancels)."""
        lam = self.wavelength_um
        f = self._factors(self.target_reflectance + self.background_reflectance)
        return spectral_integral(lam, np.asarray(lam, float), *f) / spectral_integral(lam, *f)

    def binocular_factor(self):
        return 1.0

    def cathode_electrons(self) -> dict:
        """Eqs 8.17-8.20: eav, dark (EBI electrons), enoise per s per mrad^2; dc A/cm^2."""
        rt, rb = self.photocurrents_A_cm2()
        bio = self.binocular_factor()
        fo2 = self.focal_length_cm**2
        eav = 0.5e-6 * (rt + rb) * fo2 * bio / E_CHARGE
        resp = self.responsivity()
        dc = self.ebi_fc * resp * 1e-6 / CM2_PER_FT2
        dark = 1e-6 * dc * fo2 * bio / E_CHARGE
        return {"rt": rt, "rb": rb, "eav": eav, "dc": dc, "dark": dark, "enoise": eav + dark,
                "resp": resp, "ebi_modulation": eav / (eav + dark)}

    def optics_pupil(self):
        """(wavelength_um, aperture_mm) of the diffraction MTF: the mean (or given optics)
        wavelength and D = 10 F0 / F# mm (App E 6)."""
        lam = self.mean_wavelength_um() if self.optics_wavelength_um is None else \
            self.optics_wavelength_um
        return lam, 10.0 * jnp.asarray(self.focal_length_cm, float) / self.f_number

    def optics_mtfs(self):
        return (Diffraction(*self.optics_pupil()), Gaussian(self.optics_blur_mrad))

    def motion_mtfs(self):
        """(horizontal, vertical) line-of-sight motion MTFs: the jitter (a direct-view tube
        has no integration time of its own; the CCD cameras add smear and vibration)."""
        jit = (jitter(self.jitter_rms_mrad),)
        return jit, jit

    def tube_mtf(self):
        """Tube (or proximity-focus) MTF exp(-(f/beta)^gamma), beta given at the cathode in
        cy/mm (Eq D.2 form; ILLUSTRATIVE defaults beta 25 cy/mm, gamma 1.25 fit a typical
        Gen III 64 lp/mm tube: ~0.81 at 7.5, 0.6 at 15, 0.38 at 25 lp/mm)."""
        return ProximityFocus.from_image_plane(self.tube_mtf_beta_cy_mm, self.tube_mtf_gamma,
                                               10.0 * self.focal_length_cm)

    def _cathode_spec(self) -> dict:
        def arr(x):
            return [float(v) for v in np.asarray(x)]

        out = {"type": self.TYPE, "wavelength_um": list(self.wavelength_um)}
        for k in ("illumination", "atmosphere_transmission", "target_reflectance",
                  "background_reflectance", "cathode_response_A_W", "optics_transmission"):
            out[k] = arr(getattr(self, k))
        for k in ("illumination_scale", "focal_length_cm", "f_number", "ebi_fc",
                  "noise_factor", "tube_mtf_beta_cy_mm", "tube_mtf_gamma", "optics_blur_mrad",
                  "jitter_rms_mrad"):
            out[k] = float(getattr(self, k))
        for k in ("responsivity_uA_lm", "optics_wavelength_um"):
            v = getattr(self, k)
            out[k] = None if v is None else float(v)
        return out

    @staticmethod
    def _cathode_kwargs(cfg) -> dict:
        lam = np.asarray(cfg["wavelength_um"], float)
        illum, scale = resolve_illumination(cfg, lam)
        return dict(
            wavelength_um=tuple(float(x) for x in lam),
            illumination=illum,
            illumination_scale=scale,
            cathode_response_A_W=resolve_spectrum(cfg, "cathode_response", S.RESPONSE_PRESETS,
                                                  lam, "cathode_response_A_W"),
            **resolve_common_spectra(cfg, lam),
            focal_length_cm=cfg["focal_length_cm"],
            f_number=cfg["f_number"],
            responsivity_uA_lm=cfg.get("responsivity_uA_lm"),
            ebi_fc=cfg["ebi_fc"],
            noise_factor=cfg["noise_factor"],
            tube_mtf_beta_cy_mm=cfg["tube_mtf_beta_cy_mm"],
            tube_mtf_gamma=cfg["tube_mtf_gamma"],
            optics_wavelength_um=cfg.get("optics_wavelength_um"),
            optics_blur_mrad=cfg["optics_blur_mrad"],
            jitter_rms_mrad=cfg["jitter_rms_mrad"],
        )


def cathode_params(illumination="starlight", response="gaas-gen3", noise_factor=2.0,
                   tube_doc="tube"):
    """Param table of the cathode, objective and tube MTF (shared by the I2 front ends)."""
    return (
        GRID_PARAM,
        *illumination_params(illumination),
        *COMMON_SPECTRA,
        Param("cathode_response", "str", "", "photocathode response preset (ILLUSTRATIVE)",
              choices=tuple(S.RESPONSE_PRESETS), default=response),
        Param("cathode_response_A_W", "float-array", "A/W", "photocathode response on the "
              "grid (overrides the preset)", low=0.0, high=2.0, optional=True,
              max_length=10_000),
        Param("responsivity_uA_lm", "float", "uA/lm", "cathode responsivity to 2856 K light "
              "(default: from the response curve)", low=0.0, low_open=True, high=1e5,
              optional=True),
        Param("ebi_fc", "float", "fc", "equivalent background input (2856 K light); typical "
              "Gen III 2.5e-11 lm/cm^2 = 2.3e-8 fc", low=0.0, high=1.0, default=2.3e-8),
        Param("noise_factor", "float", "", "Nf of the gain stage (ideal MCP 1.4, typical 2)",
              low=1.0, high=100.0, default=noise_factor, reason=REASON_NOISE_FACTOR),
        Param("focal_length_cm", "float", "cm", "objective focal length Fo", low=0.0,
              low_open=True, high=1e3),
        Param("f_number", "float", "", "objective F#", low=0.5, high=100.0, reason=REASON_F_NUMBER),
        Param("optics_wavelength_um", "float", "um", "diffraction wavelength (default: "
              "signal-weighted mean)", low=0.2, high=3.0, optional=True),
        Param("optics_blur_mrad", "float", "mrad", "Gaussian objective blur (sigma)",
              low=0.0, high=100.0, default=0.0),
        Param("tube_mtf_beta_cy_mm", "float", "cy/mm", f"{tube_doc} MTF exp(-(f/beta)^gamma): "
              "beta at the cathode", low=0.0, low_open=True, high=1e4, default=25.0),
        Param("tube_mtf_gamma", "float", "", f"{tube_doc} MTF exponent gamma", low=0.0,
              low_open=True, high=10.0, default=1.25),
        JITTER_PARAM,
    )


def _check_cathode_config(cfg):
    check_spectra_lengths(cfg, ARRAY_KEYS)
    check_illumination(cfg)


# ----------------------------------------------------------------------- direct view
class DirectViewI2(_Cathode):
    """Direct-view image intensifier, goggle or sight (Section 8.2, Eqs 8.17-8.26).

    Beyond the cathode fields (spectra on the grid, Fo, F#, Resp, EBI, Nf, tube MTF):
    ``tube_gain_fL_fc`` Gtube, ``eyepiece_transmission`` tau_eye, ``eyepiece_sigma_mrad``
    (Gaussian eyepiece blur, sigma at the eye), ``magnification`` SMAG (1 for a goggle),
    ``fov_deg`` (field of view, for Barten's w), ``brightness_limit_fL`` (0: none; goggles
    ~3 fL), ``viewing`` ("binocular": Bio = 2, two eyes; "biocular": one tube, two eyes;
    "monocular": one tube, one eye). Hsys = Hopt Htube Hep (Eq 8.24); the tube noise passes
    Htube Hep and the eye (Eqs 8.25-8.26). Unsampled (the MCP channels are not modelled).
    """

    TYPE: ClassVar[str] = "i2-direct"

    tube_gain_fL_fc: jnp.ndarray = _leaf(default=3.0e4)
    eyepiece_transmission: jnp.ndarray = _leaf(default=0.9)
    eyepiece_sigma_mrad: jnp.ndarray = _leaf(default=0.1)
    magnification: jnp.ndarray = _leaf(default=1.0)
    fov_deg: jnp.ndarray = _leaf(default=40.0)
    brightness_limit_fL: jnp.ndarray = _leaf(default=3.0)
    observer: Observer = eqx.field(default_factory=lambda: Observer(field_deg=40.0 * 0.886))
    viewing: str = eqx.field(static=True, default="binocular")

    def binocular_factor(self):
        return 2.0 if self.viewing == "binocular" else 1.0

    def brightness(self) -> dict:
        """Eqs 8.21-8.22: gelec (fL cm^2/uA), output brightness (fL), before/after the limit."""
        e = self.cathode_electrons()
        gelec = self.tube_gain_fL_fc * CM2_PER_FT2 / e["resp"]
        raw = (0.5 * (e["rt"] + e["rb"]) * 1e6 * gelec
               + self.ebi_fc * self.tube_gain_fL_fc) * self.eyepiece_transmission
        lim = self.brightness_limit_fL
        out = jnp.where(lim > 0.0, jnp.minimum(raw, jnp.where(lim > 0.0, lim, 1.0)), raw)
        return {"gelec": gelec, "bout_unlimited_fL": raw, "bout_fL": out}

    def noise(self) -> dict:
        e = self.cathode_electrons()
        e["density"] = self.noise_factor**2 * e["enoise"] / e["eav"] ** 2
        return e

    def system(self) -> System:
        """Core System of Eq 8.23 (M = Eav/Enoise carried as glare, see module docstring)."""
        e = self.noise()
        lum = self.brightness()["bout_fL"]
        tube = self.tube_mtf()
        ep = Gaussian(self.eyepiece_sigma_mrad / self.magnification)
        motion_h, motion_v = self.motion_mtfs()
        optics = self.optics_mtfs()
        post = (tube, ep)
        return System(
            h_pre=optics + motion_h, h_post=post, v_pre=optics + motion_v, v_post=post,
            noise=(NoiseSource(e["density"], post, post),),
            luminance_fL=lum,
            magnification=self.magnification,
            observer=self.observer,
            glare_fL=glare_for_modulation(lum, e["ebi_modulation"]),
        )

    DOMAIN: ClassVar[Domain] = Domain(
        "i2-direct",
        (
            *cathode_params(),
            Param("tube_gain_fL_fc", "float", "fL/fc", "tube brightness gain Gtube (typical "
                  "3e4)", low=0.0, low_open=True, high=1e7, default=3.0e4),
            Param("eyepiece_transmission", "float", "", "eyepiece transmission tau_eye",
                  low=0.0, low_open=True, high=1.0, default=0.9, reason=REASON_TRANSMISSION),
            Param("eyepiece_sigma_mrad", "float", "mrad", "eyepiece Gaussian blur sigma at "
                  "the eye", low=0.0, high=100.0, default=0.1),
            Param("magnification", "float", "", "angular magnification SMAG (goggle: 1)",
                  low=0.0, low_open=True, high=1e3, default=1.0),
            Param("fov_deg", "float", "deg", "circular field of view (for Barten's w)",
                  low=0.0, low_open=True, high=180.0, default=40.0),
            Param("brightness_limit_fL", "float", "fL", "automatic brightness limit at the eye "
                  "(0: none)", low=0.0, high=1e4, default=3.0),
            Param("viewing", "str", "", "binocular (2 tubes), biocular (1 tube, 2 eyes), "
                  "monocular", choices=VIEWING, default="binocular"),
            OBSERVER_PARAM,
        ),
    )

    @classmethod
    def validate_config(cls, body):
        """As FrontEnd's; ``observer.eyes`` defaults to 1 for monocular viewing, else 2."""
        raw_obs = body.get("observer") if isinstance(body, dict) else None
        cfg = super().validate_config(body)
        if not (isinstance(raw_obs, dict) and "eyes" in raw_obs):
            cfg["observer"] = dict(cfg["observer"],
                                   eyes=1 if cfg["viewing"] == "monocular" else 2)
        return cfg

    @classmethod
    def check_config(cls, cfg):
        _check_cathode_config(cfg)
        return cfg

    @classmethod
    def from_config(cls, cfg):
        """Build from a validated ``[imager]`` table (numbers may be JAX tracers)."""
        viewing = cfg["viewing"]
        obs = dict(cfg["observer"])
        # Barten's w: square root of the circular field's area at the eye.
        field = cfg["fov_deg"] * cfg["magnification"] * 0.5 * float(np.sqrt(np.pi))
        return cls(
            **cls._cathode_kwargs(cfg),
            tube_gain_fL_fc=cfg["tube_gain_fL_fc"],
            eyepiece_transmission=cfg["eyepiece_transmission"],
            eyepiece_sigma_mrad=cfg["eyepiece_sigma_mrad"],
            magnification=cfg["magnification"],
            fov_deg=cfg["fov_deg"],
            brightness_limit_fL=cfg["brightness_limit_fL"],
            viewing=viewing,
            observer=observer_from_config(obs, jnp.minimum(field, 90.0)),
        )

    def spec(self) -> dict:
        out = self._cathode_spec()
        for k in ("tube_gain_fL_fc", "eyepiece_transmission", "eyepiece_sigma_mrad",
                  "magnification", "fov_deg", "brightness_limit_fL"):
            out[k] = float(getattr(self, k))
        out["viewing"] = self.viewing
        out["observer"] = observer_spec(self.observer)
        return out


# ------------------------------------------------------------------ shared CCD read-out
class _CCDReadout(_Cathode):
    """CCD fields shared by I2CCDCamera and EBCCDCamera (not registered).

    Line-of-sight motion (:mod:`ttpjax.imagers._motion`): ``smear_rate_h_mrad_per_s`` /
    ``smear_rate_v_mrad_per_s`` over the CCD field time 1/T_CCD (:meth:`smear_time_s`),
    ``vibration_h_mrad`` / ``vibration_v_mrad``, with the cathode's ``jitter_rms_mrad``.
    They blur the scene on the cathode: pre-noise, not in the tube noise's filters.
    """

    pitch_h_um: jnp.ndarray = _leaf(default=10.0)
    pitch_v_um: jnp.ndarray = _leaf(default=10.0)
    display: Display = eqx.field(default_factory=lambda: Display(10.0))
    observer: Observer = eqx.field(default_factory=Observer)
    fill_h: jnp.ndarray = _leaf(default=1.0)
    fill_v: jnp.ndarray = _leaf(default=1.0)
    columns: jnp.ndarray = _leaf(default=640.0)
    rows: jnp.ndarray = _leaf(default=480.0)
    frame_rate_hz: jnp.ndarray = _leaf(default=60.0)
    read_noise_electrons: jnp.ndarray = _leaf(default=50.0)
    dark_electrons: jnp.ndarray = _leaf(default=0.0)
    cte: jnp.ndarray = _leaf(default=1.0)
    transfers_h: jnp.ndarray = _leaf(default=0.0)
    transfers_v: jnp.ndarray = _leaf(default=0.0)
    filter_cutoff: jnp.ndarray = _leaf(default=1.0)
    filter_poles: jnp.ndarray = _leaf(default=2.0)
    smear_rate_h_mrad_per_s: jnp.ndarray = _leaf(default=0.0)
    smear_rate_v_mrad_per_s: jnp.ndarray = _leaf(default=0.0)
    vibration_h_mrad: jnp.ndarray = _leaf(default=0.0)
    vibration_v_mrad: jnp.ndarray = _leaf(default=0.0)

    @classmethod
    def check_config(cls, cfg):
        _check_cathode_config(cfg)
        check_display(cfg)
        return cfg

    def smear_time_s(self):
        """Integration time of the smear MTF, s: the CCD field time 1/T_CCD."""
        return 1.0 / self.frame_rate_hz

    def motion_mtfs(self):
        """(horizontal, vertical) motion MTFs: jitter, smear over 1/T_CCD, vibration."""
        return _motion_mtfs(self, self.smear_time_s())

    def reduction(self):
        """(Kh, Kv): cathode size over CCD size (1 inside the tube)."""
        return 1.0, 1.0

    @property
    def pitch_h_mrad(self):
        """CCD pitch in object space, mrad: 0.1 pitch_um K / Fo (App E 3)."""
        return 0.1 * self.pitch_h_um * self.reduction()[0] / self.focal_length_cm

    @property
    def pitch_v_mrad(self):
        return 0.1 * self.pitch_v_um * self.reduction()[1] / self.focal_length_cm

    @property
    def fov_v_mrad(self):
        return self.rows * self.pitch_v_mrad

    def pixels_per_mrad2(self):
        kh, kv = self.reduction()
        return 1e-6 * self.focal_length_cm**2 / (
            kh * kv * (self.pitch_h_um * 1e-4) * (self.pitch_v_um * 1e-4))

    def ccd_noise(self) -> dict:
        raise NotImplementedError

    def coupling_mtfs(self):
        return ()

    def system(self) -> System:
        """Two noises (Eqs 8.30-8.39): tube noise through tube, coupling, CCD, display; CCD
        noise through the CCD electronics and display only."""
        tube_e = self.cathode_electrons()
        ccd = self.ccd_noise()
        eav = tube_e["eav"]
        tube_density = self.noise_factor**2 * tube_e["enoise"] / eav**2
        ccd_density = ccd["eccd"] / eav**2
        ph, pv = self.pitch_h_mrad, self.pitch_v_mrad
        (det_h, det_v), (elec_h, elec_v) = ccd_mtfs(
            ph, pv, self.fill_h, self.fill_v, self.cte, self.transfers_h, self.transfers_v,
            self.filter_cutoff, self.filter_poles)
        fov_v = self.fov_v_mrad
        h_post = elec_h + self.display.mtfs(fov_v, ph)
        v_post = elec_v + self.display.mtfs(fov_v, pv)
        up = (self.tube_mtf(),) + self.coupling_mtfs()
        optics = self.optics_mtfs()
        motion_h, motion_v = self.motion_mtfs()
        lum = self.display.luminance_fL
        m = tube_e["ebi_modulation"] * (lum - self.display.glare_fL) / (
            lum + self.display.glare_fL)
        return System(
            h_pre=optics + motion_h + up + det_h,
            h_post=h_post,
            v_pre=optics + motion_v + up + det_v,
            v_post=v_post,
            noise=(
                NoiseSource(tube_density, up + det_h + h_post, up + det_v + v_post),
                NoiseSource(ccd_density, h_post, v_post),
            ),
            luminance_fL=lum,
            magnification=self.display.system_magnification(fov_v),
            observer=self.observer,
            glare_fL=glare_for_modulation(lum, m),
            sample_pitch_h_mrad=ph,
            sample_pitch_v_mrad=pv,
        )

    def _ccd_spec(self) -> dict:
        out = {}
        for k in ("pitch_h_um", "pitch_v_um", "fill_h", "fill_v", "columns", "rows",
                  "frame_rate_hz", "read_noise_electrons", "dark_electrons", "cte",
                  "transfers_h", "transfers_v", "filter_cutoff", "filter_poles", *MOTION_KEYS):
            out[k] = float(getattr(self, k))
        out["display"] = display_spec(self.display)
        out["observer"] = observer_spec(self.observer)
        return out

    @staticmethod
    def _ccd_kwargs(cfg, reduction=(1.0, 1.0)) -> dict:
        display = display_from_config(cfg["display"])
        pitch_h = cfg["pitch_h_um"]
        pitch_v = cfg.get("pitch_v_um", pitch_h)
        columns, rows = cfg["columns"], cfg["rows"]
        aspect = (columns * pitch_h * reduction[0]) / (rows * pitch_v * reduction[1])
        return dict(
            pitch_h_um=pitch_h, pitch_v_um=pitch_v,
            fill_h=cfg["fill_factor_h"], fill_v=cfg["fill_factor_v"],
            columns=columns, rows=rows,
            frame_rate_hz=cfg["frame_rate_hz"],
            read_noise_electrons=cfg["read_noise_electrons"],
            dark_electrons=cfg["dark_electrons"],
            cte=cfg["cte"],
            transfers_h=cfg.get("transfers_h", columns),
            transfers_v=cfg.get("transfers_v", rows),
            filter_cutoff=cfg["filter_cutoff"], filter_poles=cfg["filter_poles"],
            **motion_config(cfg),
            display=display,
            observer=observer_from_config(cfg["observer"], display.field_deg(aspect)),
        )


def ccd_params(read_noise=50.0):
    return (
        Param("pitch_h_um", "float", "um", "CCD horizontal pitch", low=0.0, low_open=True,
              high=1e3),
        Param("pitch_v_um", "float", "um", "CCD vertical pitch (default: pitch_h_um)", low=0.0,
              low_open=True, high=1e3, optional=True),
        Param("fill_factor_h", "float", "", "CCD linear fill factor (active/pitch)", low=0.0,
              low_open=True, high=1.0, default=1.0, reason=REASON_FILL),
        Param("fill_factor_v", "float", "", "CCD vertical linear fill factor", low=0.0,
              low_open=True, high=1.0, default=1.0, reason=REASON_FILL),
        Param("columns", "int", "", "CCD columns", low=1, high=100_000, default=640),
        Param("rows", "int", "", "CCD rows", low=1, high=100_000, default=480),
        Param("frame_rate_hz", "float", "Hz", "T_CCD, fields per second", low=0.0,
              low_open=True, high=1e5, default=60.0),
        Param("read_noise_electrons", "float", "e rms/pixel/field", "CCD amplifier noise "
              "E_amp", low=0.0, high=1e7, default=read_noise),
        Param("dark_electrons", "float", "e/pixel/field", "CCD dark electrons", low=0.0,
              high=1e9, default=0.0),
        Param("cte", "float", "", "charge-transfer efficiency", low=0.0, high=1.0,
              default=0.99999, reason=REASON_FRACTION),
        Param("transfers_h", "float", "", "horizontal transfers (default: columns)", low=0.0,
              high=1e6, optional=True),
        Param("transfers_v", "float", "", "vertical transfers (default: rows)", low=0.0,
              high=1e6, optional=True),
        Param("filter_cutoff", "float", "", "electronic filter Ecut (fraction of 1/(2 pitch))",
              low=0.0, low_open=True, high=100.0, default=1.0),
        Param("filter_poles", "float", "", "electronic filter poles", low=0.0, low_open=True,
              high=20.0, default=2.0),
        *MOTION_PARAMS,
        DISPLAY_PARAM,
        OBSERVER_PARAM,
    )


# ------------------------------------------------------------------------ I2 + CCD
class I2CCDCamera(_CCDReadout):
    """Image intensifier optically coupled to a CCD/CMOS camera (Section 8.3, Eqs 8.27-8.39).

    Tube: Gtube ``tube_gain_fL_fc``, ``brightness_limit_fL`` (0: none). Coupling
    (``coupling`` "fiber-taper" or "relay-lens"): reduction ratios ``reduction_h``,
    ``reduction_v`` (Kh, Kv: tube format over CCD format, ~2), illuminance transfer
    ``coupling_transmission`` tau_c (fc at the CCD per fL at the phosphor); fiber taper MTF
    from ``taper_fiber_pitch_um`` (App E 4: 3 % at 600/pitch cy/mm), relay lens a Gaussian
    ``relay_sigma_um`` (at the tube output). CCD: ``rccd_fc_s`` R_CCD (fc*s per electron per
    pixel; default from ``ccd_quantum_efficiency`` at ``phosphor_wavelength_um`` and the
    pixel's active area). The display luminance is the user's (``display.luminance_fL``).
    """

    TYPE: ClassVar[str] = "i2-ccd"

    tube_gain_fL_fc: jnp.ndarray = _leaf(default=3.0e4)
    brightness_limit_fL: jnp.ndarray = _leaf(default=0.0)
    reduction_h: jnp.ndarray = _leaf(default=2.0)
    reduction_v: jnp.ndarray = _leaf(default=2.0)
    coupling_transmission: jnp.ndarray = _leaf(default=0.2)
    taper_fiber_pitch_um: jnp.ndarray = _leaf(default=6.0)
    relay_sigma_um: jnp.ndarray = _leaf(default=5.0)
    rccd_fc_s: jnp.ndarray | None = _opt_leaf(default=None)
    ccd_quantum_efficiency: jnp.ndarray = _leaf(default=0.4)
    phosphor_wavelength_um: jnp.ndarray = _leaf(default=0.545)
    coupling: str = eqx.field(static=True, default="fiber-taper")

    def reduction(self):
        return self.reduction_h, self.reduction_v

    def rccd(self):
        """R_CCD, fc*s per electron per pixel: given, or 1/(electrons per s per fc).

        One fc of monochromatic phosphor light at lambda_p is 1/929.03 lm/cm^2 =
        (1/929.03)/(683 V(lambda_p)) W/cm^2; times lambda_p/(h c) photons/J, the QE and the
        active pixel area (fill_h fill_v Hpit Vpit) it gives electrons per s per fc.
        """
        if self.rccd_fc_s is not None:
            return self.rccd_fc_s
        lam = self.phosphor_wavelength_um
        v = 1.019 * jnp.exp(-285.4 * (lam - 0.559) ** 2)
        w_cm2 = FC_LM_CM2 / (S.LM_PER_W * v)
        photons = w_cm2 * lam * 1e-6 / (H_PLANCK * C_LIGHT)
        area = self.fill_h * self.fill_v * self.pitch_h_um * self.pitch_v_um * 1e-8
        return 1.0 / (photons * self.ccd_quantum_efficiency * area)

    def phosphor(self) -> dict:
        """Phosphor brightness (fL, Eq 8.22 without eyepiece) and the effective tube gain."""
        e = self.cathode_electrons()
        gelec = self.tube_gain_fL_fc * CM2_PER_FT2 / e["resp"]
        raw = 0.5 * (e["rt"] + e["rb"]) * 1e6 * gelec + self.ebi_fc * self.tube_gain_fL_fc
        lim = self.brightness_limit_fL
        out = jnp.where(lim > 0.0, jnp.minimum(raw, jnp.where(lim > 0.0, lim, 1.0)), raw)
        return {"bphos_fL": out, "gelec": gelec * out / raw, "bphos_unlimited_fL": raw}

    def ccd_noise(self) -> dict:
        """Eq 8.27 (derived, module docstring): CCD noise in cathode electrons per s per mrad^2."""
        ph = self.phosphor()
        kh, kv = self.reduction()
        apix = (self.pitch_h_um * 1e-4) * (self.pitch_v_um * 1e-4)
        rccd = self.rccd()
        e_ccd = self.coupling_transmission * ph["bphos_fL"]
        t = self.frame_rate_hz
        n_field = e_ccd / (rccd * t)
        gain = self.coupling_transmission * 1e6 * ph["gelec"] * E_CHARGE / (rccd * kh * kv * apix)
        var = (self.read_noise_electrons**2 + self.dark_electrons + n_field) * t \
            * self.pixels_per_mrad2()
        return {"eccd": var / gain**2, "ccd_gain": gain, "ccd_illuminance_fc": e_ccd,
                "ccd_electrons_per_field": n_field, "rccd_fc_s": rccd, **ph}

    def coupling_mtfs(self):
        if self.coupling == "fiber-taper":
            return (FiberTaper.from_fiber(self.taper_fiber_pitch_um, self.focal_length_cm),)
        return (Gaussian(0.1 * self.relay_sigma_um / self.focal_length_cm),)

    DOMAIN: ClassVar[Domain] = Domain(
        "i2-ccd",
        (
            *cathode_params(),
            Param("tube_gain_fL_fc", "float", "fL/fc", "tube brightness gain Gtube", low=0.0,
                  low_open=True, high=1e7, default=3.0e4),
            Param("brightness_limit_fL", "float", "fL", "phosphor brightness limit (0: none)",
                  low=0.0, high=1e5, default=0.0),
            Param("coupling", "str", "", "tube-to-CCD coupling", choices=COUPLINGS,
                  default="fiber-taper"),
            Param("reduction_h", "float", "", "Kh: tube image size over CCD image size",
                  low=0.0, low_open=True, high=100.0, default=2.0),
            Param("reduction_v", "float", "", "Kv (default: reduction_h)", low=0.0,
                  low_open=True, high=100.0, optional=True),
            Param("coupling_transmission", "float", "fc/fL", "CCD illuminance per phosphor "
                  "luminance tau_c", low=0.0, low_open=True, high=1.0, default=0.2),
            Param("taper_fiber_pitch_um", "float", "um", "fiber pitch at the taper input "
                  "(App E 4)", low=0.0, low_open=True, high=1e3, default=6.0),
            Param("relay_sigma_um", "float", "um", "relay-lens Gaussian blur sigma at the "
                  "tube output", low=0.0, high=1e3, default=5.0),
            Param("rccd_fc_s", "float", "fc s", "R_CCD: fc for one electron per pixel per s "
                  "(default: from QE and pixel area)", low=0.0, low_open=True, high=1e6,
                  optional=True),
            Param("ccd_quantum_efficiency", "float", "", "CCD QE at the phosphor wavelength",
                  low=0.0, low_open=True, high=1.0, default=0.4, reason=REASON_FRACTION),
            Param("phosphor_wavelength_um", "float", "um", "phosphor peak (P43: 0.545)",
                  low=0.38, high=0.78, default=0.545),
            *ccd_params(),
        ),
    )

    @classmethod
    def from_config(cls, cfg):
        """Build from a validated ``[imager]`` table (numbers may be JAX tracers)."""
        kh = cfg["reduction_h"]
        kv = cfg.get("reduction_v", kh)
        return cls(
            **cls._cathode_kwargs(cfg),
            **cls._ccd_kwargs(cfg, (kh, kv)),
            tube_gain_fL_fc=cfg["tube_gain_fL_fc"],
            brightness_limit_fL=cfg["brightness_limit_fL"],
            reduction_h=kh, reduction_v=kv,
            coupling_transmission=cfg["coupling_transmission"],
            taper_fiber_pitch_um=cfg["taper_fiber_pitch_um"],
            relay_sigma_um=cfg["relay_sigma_um"],
            rccd_fc_s=cfg.get("rccd_fc_s"),
            ccd_quantum_efficiency=cfg["ccd_quantum_efficiency"],
            phosphor_wavelength_um=cfg["phosphor_wavelength_um"],
            coupling=cfg["coupling"],
        )

    def spec(self) -> dict:
        out = {**self._cathode_spec(), **self._ccd_spec()}
        for k in ("tube_gain_fL_fc", "brightness_limit_fL", "reduction_h", "reduction_v",
                  "coupling_transmission", "taper_fiber_pitch_um", "relay_sigma_um",
                  "ccd_quantum_efficiency", "phosphor_wavelength_um"):
            out[k] = float(getattr(self, k))
        out["rccd_fc_s"] = None if self.rccd_fc_s is None else float(self.rccd_fc_s)
        out["coupling"] = self.coupling
        return out


# ------------------------------------------------------------------------ EBCCD
class EBCCDCamera(_CCDReadout):
    """CCD/CMOS array inside the intensifier vacuum (Section 8.4, Eq 8.40).

    ``electron_gain`` G_e: CCD electrons per cathode photoelectron (electron bombardment,
    100-200, or an MCP); ``noise_factor`` its Nf. The tube MTF (``tube_mtf_*``) is the
    cathode-to-array proximity focus (and MCP); geometry 1:1, so the CCD pitch in object space
    is 0.1 pitch_um / Fo. Display luminance is the user's.
    """

    TYPE: ClassVar[str] = "ebccd"

    electron_gain: jnp.ndarray = _leaf(default=150.0)

    def ccd_noise(self) -> dict:
        """Eq 8.40 (derived, module docstring): CCD noise in cathode electrons per s per mrad^2."""
        e = self.cathode_electrons()
        t = self.frame_rate_hz
        active = (self.fill_h * self.pitch_h_um * 1e-4) * (self.fill_v * self.pitch_v_um * 1e-4)
        g = self.electron_gain
        n_field = (0.5 * (e["rt"] + e["rb"]) + e["dc"]) * active * g / (E_CHARGE * t)
        var = (self.read_noise_electrons**2 + self.dark_electrons + n_field) * t \
            * self.pixels_per_mrad2()
        return {"eccd": var / g**2, "ccd_gain": g, "ccd_electrons_per_field": n_field}

    DOMAIN: ClassVar[Domain] = Domain(
        "ebccd",
        (
            *cathode_params(noise_factor=1.2, tube_doc="proximity-focus"),
            Param("electron_gain", "float", "e/e", "CCD electrons per cathode electron",
                  low=1.0, high=1e7, default=150.0),
            *ccd_params(),
        ),
    )

    @classmethod
    def from_config(cls, cfg):
        """Build from a validated ``[imager]`` table (numbers may be JAX tracers)."""
        return cls(**cls._cathode_kwargs(cfg), **cls._ccd_kwargs(cfg),
                   electron_gain=cfg["electron_gain"])

    def spec(self) -> dict:
        out = {**self._cathode_spec(), **self._ccd_spec()}
        out["electron_gain"] = float(self.electron_gain)
        return out


__all__ = ["DirectViewI2", "EBCCDCamera", "I2CCDCamera"]
