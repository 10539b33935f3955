"""Reflected-light staring FPA camera (TR-230 Section 8.1, Eqs 8.1-8.16; Appendix E 3, E 6).

Physics (docs/model.md section 7), everything per second per square milliradian of object space:

* Photocurrent per detector (Eq 8.1), A:
  i = Vdet Hdet / (4 F#^2) * int I(l) T(l) R(l) Rsp(l) C(l) dl, with I the scene
  illumination (W cm^-2 um^-1), T the atmosphere, R the reflectance (target RT or
  background RB), Rsp the detector response (A/W), C the optics/filter transmission and
  Vdet, Hdet the active detector sizes (cm). The spectra are sampled on the static
  wavelength grid (um) and read as linear between its nodes; the integral of their product
  is exact (Gauss-Legendre per interval, :func:`spectral_integral`).
* Signal electrons (Eq 8.2): Eav = 0.5e-6 (RT + RB) Fo^2 / (Vpit Hpit e), Fo and pitches in
  cm: Fo^2/(Vpit Hpit) detectors per square radian, 1e-6 to square milliradians.
* Noise (Eqs 8.9, 8.12, 8.13), a variance density in electrons^2 (= electrons for Poisson
  noise) per s per mrad^2, all terms in quadrature and referred to the input of the gain:

      Enoise = (Eav + T_CCD E_DC P) Nf^2 / I_signal + T_CCD E_amp^2 P / (Gain^2 I_amp),
      P = 1e-6 Fo^2 / (Hpit Vpit) detectors per mrad^2, Nf = Gain^gamma.

  Squares: the amplifier noise E_amp is an rms (electrons per pixel per frame), so its
  variance is E_amp^2; gain multiplies signal and shot-noise amplitude alike, so referred to
  the input the amplifier variance is divided by Gain^2 and the shot variance multiplied by
  the excess-noise factor squared Nf^2. Unit check: an ideal shot-noise-limited sensor
  (no dark current, no amplifier noise, Gain = Nf = 1, no interlace) has Enoise = Eav, the
  Poisson variance of Eav electrons; its noise density Enoise/Eav^2 = 1/Eav.
* Interlace (Section 8.1.1): I_amp = 1 (none) or 2 (any interlace), I_signal = 1 (none,
  pseudo) or 2 (electronic); electronic interlace discards half the rows, so the signal in
  Eqs 8.10-8.11 is Eav / I_signal (= Eav/2) while the Eav inside Enoise is the undivided
  one. Pseudo interlace adds a vertical cos(pi V f) MTF (App E 3) after noise entry.
* The noise density handed to the core is Enoise / (Eav/I_signal)^2, s mrad^2 (CTF Eqs
  8.10-8.11: sqrt(1/kappa^2 + alpha^2 Enoise QH QV / Eav^2)), times a temporal factor
  (Section 8.1.2, t_eye = eye integration time at the display luminance):
  "framing": 1; "snapshot": t_eye / (F_INT t_act) (Eqs 8.14-8.15); "framing-integrate":
  T_CCD t_eye / (F_INT + t_eye T_CCD) (Eq 8.16, as printed; note that it does not reduce to
  1 at F_INT = 1, so it is a separate mode). t_act: the frame time (1/T_CCD non-interlaced,
  2/T_CCD for the two fields of an interlaced frame), half of it for electronic interlace.

MTFs (Appendix E 3, E 6): pre-noise (signal only): diffraction-limited optics at the
signal-weighted mean wavelength (or ``optics_wavelength_um``), optional Gaussian blur,
detector sinc(Dpit Dfil f). Post-noise (signal and noise): charge-transfer loss (H and V),
sample-and-hold and electronic filter (H), pseudo-interlace (V), display spot and pixel
reconstruction. Sample pitch = detector pitch.
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .. import spectra as S
from .._numerics import as_float
from ..display import Display, check_glare, display_from_config
from ..eye import eye_integration_time_s
from ..mtf import (
    ChargeTransfer,
    Detector,
    Diffraction,
    ElectronicFilter,
    Gaussian,
    PseudoInterlace,
    SampleHold,
)
from ..params import (
    REASON_F_NUMBER,
    REASON_FILL,
    REASON_FRACTION,
    REASON_REFLECTANCE,
    REASON_TRANSMISSION,
    Domain,
    Param,
    ParameterError,
)
from ..system import NoiseSource, Observer, System, observer_from_config
from ._base import FrontEnd
from ._motion import JITTER_PARAM, MOTION_KEYS, MOTION_PARAMS, motion_config, motion_mtfs

E_CHARGE = 1.602176634e-19  # C per electron (the report rounds to 1.6e-19)
INTERLACE_MODES = ("none", "electronic", "pseudo")
TEMPORAL_MODES = ("framing", "snapshot", "framing-integrate")


# ------------------------------------------------------------------------------ helpers
def _leaf(**kw):
    return eqx.field(converter=as_float, **kw)


def _opt_leaf(**kw):
    return eqx.field(converter=lambda x: None if x is None else as_float(x), **kw)




def check_grid(owner, wavelength_um, arrays: dict):
    """The spectra match the wavelength grid (at least 2 strictly increasing values, um)
    in length; ``owner`` names the object in the ParameterError."""
    lam = np.asarray(wavelength_um, float)
    if lam.ndim != 1 or lam.size < 2 or np.any(np.diff(lam) <= 0):
        raise ParameterError(f"{owner}.wavelength_um = [{lam.size} values] um: must hold at "
                             "least 2 strictly increasing wavelengths")
    for name, arr in arrays.items():
        shape = np.shape(arr)
        if shape != lam.shape:
            raise ParameterError(f"{owner}.{name}: shape {shape}, the wavelength grid "
                                 f"{lam.shape}")


def spectral_integral(wavelength_um, *factors):
    """int prod_i y_i(l) dl over the static wavelength grid, um x prod [y_i] (Eqs 8.1, 8.17).

    ``wavelength_um``: the static grid (numpy or a tuple of floats, um); ``factors``: the
    spectra, each sampled on the grid (arrays of its length, may be JAX tracers), given
    *separately*. Each spectrum is read as linear between the grid nodes, so on an interval
    [l_k, l_k+1] of width h_k a factor is (1 - t) y[k] + t y[k+1], t in [0, 1], and the
    product of m factors is a polynomial of degree m in t. n = m // 2 + 1 Gauss-Legendre
    points per interval (static numpy nodes and weights, ``ttpjax.spectra.linear_product_rule``)
    are exact to degree 2n - 1 >= m, so the result is the exact integral of the product of
    the piecewise-linear spectra (to rounding), for any number of factors: 5 in Eqs 8.1 and
    8.17 (illumination, atmosphere, reflectance, response, optics: 3 nodes), 6 for the mean
    wavelength (lambda times those: 4 nodes), 2 for the responsivity (Planck x response:
    2 nodes). One factor reduces to the trapezoid rule. Differentiable in the factors.
    """
    lam = np.asarray(wavelength_um, float)
    t, w = S.linear_product_rule(lam, len(factors))
    prod = jnp.ones(w.shape)
    for y in factors:
        y = jnp.asarray(y, float)
        if y.shape != lam.shape:
            raise ValueError(f"spectral_integral: a factor has shape {y.shape}, the "
                             f"wavelength grid {lam.shape}")
        prod = prod * (y[:-1, None] * (1.0 - t)[None, :] + y[1:, None] * t[None, :])
    return jnp.sum(jnp.asarray(w) * prod)


def display_spec(d: Display) -> dict:
    """Plain dict of a Display (the ``[imager.display]`` keys)."""
    return {
        "luminance_fL": float(d.luminance_fL),
        "height_cm": float(d.height_cm),
        "viewing_distance_cm": float(d.viewing_distance_cm),
        "magnification": float(d.magnification),
        "glare_fL": float(d.glare_fL),
        "spot_sigma_cm": float(d.spot_sigma_cm),
        "reconstruction": d.reconstruction,
    }


def observer_spec(o: Observer) -> dict:
    return {"field_deg": float(o.field_deg), "eyes": int(o.eyes), "ctf_model": o.ctf_model,
            "mtf_model": o.mtf_model}


def glare_for_modulation(luminance_fL, modulation):
    """Glare L_g with (L - L_g)/(L + L_g) = modulation (Eq 4.12 solved for L_g)."""
    return luminance_fL * (1.0 - modulation) / (1.0 + modulation)


def ccd_mtfs(pitch_h_mrad, pitch_v_mrad, fill_h, fill_v, cte, transfers_h, transfers_v,
             filter_cutoff, filter_poles, pseudo_interlace=False):
    """App E 3 CCD MTFs: ((det_h,), (det_v,)) pre-noise and (h_elec, v_elec) post-noise.

    Detector sinc(Dpit Dfil f) (H, V); charge-transfer loss (H, V); sample-and-hold
    sinc(Dpit f) and electronic filter with fc = Ecut/(2 Hpit) (H); pseudo-interlace
    cos(pi Vint f), Vint = vertical pitch (V). Pitches in mrad.
    """
    det = ((Detector(fill_h * pitch_h_mrad),), (Detector(fill_v * pitch_v_mrad),))
    h_elec = (
        ChargeTransfer(transfers_h, cte, pitch_h_mrad),
        SampleHold(pitch_h_mrad),
        ElectronicFilter.from_cutoff_fraction(filter_cutoff, pitch_h_mrad, filter_poles),
    )
    v_elec = (ChargeTransfer(transfers_v, cte, pitch_v_mrad),)
    if pseudo_interlace:
        v_elec = v_elec + (PseudoInterlace(pitch_v_mrad),)
    return det, (h_elec, v_elec)


# ----------------------------------------------------------------- spectral parameters
def spectrum_params(name, presets, default, unit, doc, values_key=None, high=1.0, reason=""):
    """Param pair for a spectrum: a preset name and an optional array on the grid (``reason``:
    the physical reason of the array's limits, :attr:`ttpjax.params.Param.reason`)."""
    values_key = values_key or f"{name}_values"
    return (
        Param(name, "str", "", f"{doc}: preset (ILLUSTRATIVE, ttpjax.spectra)",
              choices=tuple(presets), default=default),
        Param(values_key, "float-array", unit, f"{doc} on the wavelength grid (overrides the "
              "preset)", low=0.0, high=high, optional=True, max_length=10_000, reason=reason),
    )


def resolve_spectrum(cfg, name, presets, lam, values_key=None):
    """The array of a spectrum: the user's values if given, else the preset on ``lam``."""
    values_key = values_key or f"{name}_values"
    if cfg.get(values_key) is not None:
        return jnp.asarray(cfg[values_key], float)
    return jnp.asarray(presets[cfg[name]](lam), float)


def check_spectra_lengths(cfg, keys):
    """ParameterError if any spectrum array differs in length from the wavelength grid."""
    lam = cfg["wavelength_um"]
    if len(lam) < 2 or not all(b > a for a, b in zip(lam[:-1], lam[1:])):
        raise ParameterError(f"imager.wavelength_um = [{len(lam)} values]: must hold at least 2 "
                             "strictly increasing wavelengths (um)")
    for key in keys:
        if key in cfg and len(cfg[key]) != len(lam):
            raise ParameterError(f"imager.{key} = [{len(cfg[key])} values]: must have one value "
                                 f"per wavelength_um entry ({len(lam)})")


def illumination_params(default="sunlight"):
    return (
        Param("illumination", "str", "", "scene illumination preset (ILLUSTRATIVE shapes, "
              "ttpjax.spectra), scaled to illuminance_fc",
              choices=tuple(S.ILLUMINATION_PRESETS), default=default),
        Param("illuminance_fc", "float", "fc", "photopic illuminance on the scene (default: "
              "the preset's typical level)", low=0.0, low_open=True, high=1e5, optional=True),
        Param("illumination_W_cm2_um", "float-array", "W cm^-2 um^-1", "absolute spectral "
              "irradiance on the grid (overrides the preset and illuminance_fc)", low=0.0,
              high=1.0, optional=True, max_length=10_000),
    )


def resolve_illumination(cfg, lam):
    """(spectral irradiance per unit scale, scale): preset per fc and the illuminance."""
    if cfg.get("illumination_W_cm2_um") is not None:
        return jnp.asarray(cfg["illumination_W_cm2_um"], float), 1.0
    name = cfg["illumination"]
    scale = cfg.get("illuminance_fc")
    if scale is None:
        scale = S.TYPICAL_ILLUMINANCE_FC[S.ILLUMINATION_PRESETS[name][1]]
    return jnp.asarray(S.illumination_per_fc(name, lam), float), scale


def check_illumination(cfg):
    if cfg.get("illumination_W_cm2_um") is not None and cfg.get("illuminance_fc") is not None:
        raise ParameterError("imager.illuminance_fc: give it with a preset illumination, not "
                             "with illumination_W_cm2_um (absolute values)")


def check_display(cfg):
    check_glare("imager.display", cfg["display"]["glare_fL"], cfg["display"]["luminance_fL"])


GRID_PARAM = Param("wavelength_um", "float-array", "um", "static wavelength grid, strictly "
                   "increasing", low=0.2, high=3.0, default=list(S.default_grid_um()),
                   max_length=10_000)
DISPLAY_PARAM = Param("display", "table", "", "display: luminance_fL, height_cm, "
                      "viewing_distance_cm, magnification, glare_fL, spot_sigma_cm, "
                      "reconstruction")
OBSERVER_PARAM = Param("observer", "table", "", "observer: field_deg, eyes, ctf/mtf models",
                       default={})
COMMON_SPECTRA = (
    *spectrum_params("atmosphere_transmission", S.TRANSMISSION_PRESETS, "unity", "",
                     "atmospheric transmission T(lambda) (zero range; range effects by "
                     "Eq 8.41)", reason=REASON_TRANSMISSION),
    *spectrum_params("target_reflectance", S.REFLECTANCE_PRESETS, "olive-paint", "",
                     "target reflectance RT(lambda)", reason=REASON_REFLECTANCE),
    *spectrum_params("background_reflectance", S.REFLECTANCE_PRESETS, "green-vegetation", "",
                     "background reflectance RB(lambda)", reason=REASON_REFLECTANCE),
    Param("optics_transmission", "float", "", "objective and filter transmission (scalar "
          "factor of C(lambda))", low=0.0, low_open=True, high=1.0, default=0.8,
          reason=REASON_TRANSMISSION),
    Param("optics_transmission_values", "float-array", "", "spectral C(lambda) on the grid "
          "(times optics_transmission)", low=0.0, high=1.0, optional=True, max_length=10_000,
          reason=REASON_TRANSMISSION),
)
#: Fields of the reflected-light front ends whose Param has another name: a spectrum
#: field is bounded by the Param of its array key, the scene illumination scale by
#: illuminance_fc (fc; 1 with an absolute spectrum) and the linear fill factors by
#: fill_factor_h/v.
FIELD_PARAMS = {
    "illumination": "illumination_W_cm2_um",
    "illumination_scale": "illuminance_fc",
    "atmosphere_transmission": "atmosphere_transmission_values",
    "target_reflectance": "target_reflectance_values",
    "background_reflectance": "background_reflectance_values",
    "optics_transmission": "optics_transmission_values",
    "fill_h": "fill_factor_h",
    "fill_v": "fill_factor_v",
}
ARRAY_KEYS = ("illumination_W_cm2_um", "atmosphere_transmission_values",
              "target_reflectance_values", "background_reflectance_values", "response_A_W",
              "optics_transmission_values")


def resolve_common_spectra(cfg, lam):
    """Arrays of T, RT, RB and C on ``lam`` from a validated config."""
    c = jnp.asarray(cfg["optics_transmission"], float)
    if cfg.get("optics_transmission_values") is not None:
        c = c * jnp.asarray(cfg["optics_transmission_values"], float)
    else:
        c = c * jnp.ones(len(lam))
    return dict(
        atmosphere_transmission=resolve_spectrum(cfg, "atmosphere_transmission",
                                                 S.TRANSMISSION_PRESETS, lam),
        target_reflectance=resolve_spectrum(cfg, "target_reflectance", S.REFLECTANCE_PRESETS,
                                            lam),
        background_reflectance=resolve_spectrum(cfg, "background_reflectance",
                                                S.REFLECTANCE_PRESETS, lam),
        optics_transmission=c,
    )


def contrast_from_currents(rt, rb):
    """Eq 6.3 with a uniform target: C = |RT - RB| / (RT + RB) = Delta mu / (2 mu)."""
    return jnp.abs(rt - rb) / (rt + rb)


# ------------------------------------------------------------------------------- camera
class ReflectiveCamera(FrontEnd):
    """Reflected-light staring FPA camera (Section 8.1).

    Spectra (arrays on the static grid ``wavelength_um``, um): ``illumination`` (W cm^-2
    um^-1 per unit ``illumination_scale``, e.g. per fc), ``atmosphere_transmission``,
    ``target_reflectance``, ``background_reflectance``, ``response_A_W`` (detector, A/W),
    ``optics_transmission`` (C(lambda)). Optics: ``focal_length_cm`` Fo, ``f_number`` F#,
    ``optics_wavelength_um`` (diffraction wavelength; None = signal-weighted mean),
    ``optics_blur_mrad`` (Gaussian sigma). FPA: ``pitch_h_um``/``pitch_v_um``, linear fill
    factors ``fill_h``/``fill_v`` (App E 3's Dfil; active size = fill x pitch <= pitch),
    ``columns``/``rows``, ``frame_rate_hz`` T_CCD (frames, or fields for interlace, per s),
    ``dark_electrons`` E_DC and ``read_noise_electrons`` E_amp (rms) per pixel per frame,
    ``gain`` and ``noise_exponent`` gamma (Nf = gain^gamma, 0.5 for avalanche silicon),
    ``interlace``, ``temporal`` with ``frames_integrated`` F_INT, ``cte`` with
    ``transfers_h``/``transfers_v``, electronic filter ``filter_cutoff`` (Ecut, fraction of
    the half-sample frequency) and ``filter_poles``. Line-of-sight motion
    (:mod:`ttpjax.imagers._motion`): ``jitter_rms_mrad``, ``smear_rate_h_mrad_per_s`` /
    ``smear_rate_v_mrad_per_s`` (over the field time 1/T_CCD, :meth:`smear_time_s`),
    ``vibration_h_mrad`` / ``vibration_v_mrad``. Then ``display`` and ``observer``.
    """

    TYPE: ClassVar[str] = "reflective"

    wavelength_um: tuple = eqx.field(static=True)
    illumination: jnp.ndarray = _leaf()
    atmosphere_transmission: jnp.ndarray = _leaf()
    target_reflectance: jnp.ndarray = _leaf()
    background_reflectance: jnp.ndarray = _leaf()
    response_A_W: jnp.ndarray = _leaf()
    optics_transmission: jnp.ndarray = _leaf()
    focal_length_cm: jnp.ndarray = _leaf()
    f_number: jnp.ndarray = _leaf()
    pitch_h_um: jnp.ndarray = _leaf()
    pitch_v_um: jnp.ndarray = _leaf()
    display: Display
    observer: Observer = eqx.field(default_factory=Observer)
    illumination_scale: jnp.ndarray = _leaf(default=1.0)
    optics_wavelength_um: jnp.ndarray | None = _opt_leaf(default=None)
    optics_blur_mrad: jnp.ndarray = _leaf(default=0.0)
    fill_h: jnp.ndarray = _leaf(default=1.0)
    fill_v: jnp.ndarray = _leaf(default=1.0)
    columns: jnp.ndarray = _leaf(default=640.0)
    rows: jnp.ndarray = _leaf(default=480.0)
    frame_rate_hz: jnp.ndarray = _leaf(default=60.0)
    dark_electrons: jnp.ndarray = _leaf(default=0.0)
    read_noise_electrons: jnp.ndarray = _leaf(default=0.0)
    gain: jnp.ndarray = _leaf(default=1.0)
    noise_exponent: jnp.ndarray = _leaf(default=0.5)
    frames_integrated: jnp.ndarray = _leaf(default=1.0)
    cte: jnp.ndarray = _leaf(default=1.0)
    transfers_h: jnp.ndarray = _leaf(default=0.0)
    transfers_v: jnp.ndarray = _leaf(default=0.0)
    filter_cutoff: jnp.ndarray = _leaf(default=1.0)
    filter_poles: jnp.ndarray = _leaf(default=2.0)
    jitter_rms_mrad: jnp.ndarray = _leaf(default=0.0)
    smear_rate_h_mrad_per_s: jnp.ndarray = _leaf(default=0.0)
    smear_rate_v_mrad_per_s: jnp.ndarray = _leaf(default=0.0)
    vibration_h_mrad: jnp.ndarray = _leaf(default=0.0)
    vibration_v_mrad: jnp.ndarray = _leaf(default=0.0)
    interlace: str = eqx.field(static=True, default="none")
    temporal: str = eqx.field(static=True, default="framing")

    FIELD_PARAMS: ClassVar[dict] = FIELD_PARAMS

    def check_consistency(self):
        check_grid("ReflectiveCamera", self.wavelength_um, {
            "illumination": self.illumination,
            "atmosphere_transmission": self.atmosphere_transmission,
            "target_reflectance": self.target_reflectance,
            "background_reflectance": self.background_reflectance,
            "response_A_W": self.response_A_W,
            "optics_transmission": self.optics_transmission,
        })

    # ------------------------------------------------------------------ geometry
    @property
    def pitch_h_mrad(self):
        """Horizontal detector pitch, mrad: 0.1 pitch_um / Fo_cm."""
        return 0.1 * self.pitch_h_um / self.focal_length_cm

    @property
    def pitch_v_mrad(self):
        return 0.1 * self.pitch_v_um / self.focal_length_cm

    @property
    def fov_h_mrad(self):
        return self.columns * self.pitch_h_mrad

    @property
    def fov_v_mrad(self):
        return self.rows * self.pitch_v_mrad

    # ------------------------------------------------------------------ radiometry
    def _factors(self, reflectance):
        """The spectra of Eq 8.1 as separate factors on the grid: illumination (per unit
        ``illumination_scale``), atmosphere, ``reflectance``, response, optics."""
        return (self.illumination, self.atmosphere_transmission, reflectance,
                self.response_A_W, self.optics_transmission)

    def photocurrents_A(self):
        """(RT, RB): photocurrent per detector for target and background, A (Eq 8.1)."""
        area = (self.fill_h * self.pitch_h_um * 1e-4) * (self.fill_v * self.pitch_v_um * 1e-4)
        k = area * self.illumination_scale / (4.0 * self.f_number**2)
        lam = self.wavelength_um
        rt = k * spectral_integral(lam, *self._factors(self.target_reflectance))
        rb = k * spectral_integral(lam, *self._factors(self.background_reflectance))
        return rt, rb

    def target_contrast(self):
        """Zero-range target contrast from the reflectances (Eq 6.3, uniform target):
        |RT - RB| / (RT + RB), RT and RB the Eq 8.1 photocurrents."""
        return contrast_from_currents(*self.photocurrents_A())

    def mean_wavelength_um(self):
        """Signal-weighted mean wavelength, um (used for the diffraction MTF by default):
        int l S dl / int S dl with S the Eq 8.1 integrand for RT + RB (lambda is one more
        linear factor: exact, see :func:`spectral_integral`; the scale cancels)."""
        lam = self.wavelength_um
        f = self._factors(self.target_reflectance + self.background_reflectance)
        return spectral_integral(lam, np.asarray(lam, float), *f) / spectral_integral(lam, *f)

    def interlace_factors(self):
        """(I_signal, I_amp) of Section 8.1.1."""
        return {"none": (1.0, 1.0), "electronic": (2.0, 2.0), "pseudo": (1.0, 2.0)}[
            self.interlace]

    def electrons(self) -> dict:
        """Electron rates per s per mrad^2 (Eqs 8.2, 8.9, 8.12, 8.13) and the noise density.

        Keys: eav (Eq 8.2), eav_displayed (Eav / I_signal), enoise (Eq 8.13), temporal
        (Section 8.1.2 factor), density (s mrad^2) = temporal Enoise / eav_displayed^2.
        """
        rt, rb = self.photocurrents_A()
        fo = self.focal_length_cm
        apix = (self.pitch_h_um * 1e-4) * (self.pitch_v_um * 1e-4)
        per_mrad2 = 1e-6 * fo**2 / apix  # detectors per mrad^2
        eav = 0.5 * (rt + rb) * per_mrad2 / E_CHARGE
        i_sig, i_amp = self.interlace_factors()
        nf = self.gain**self.noise_exponent
        t = self.frame_rate_hz
        shot = (eav + t * self.dark_electrons * per_mrad2) * nf**2 / i_sig
        amp = t * self.read_noise_electrons**2 * per_mrad2 / (self.gain**2 * i_amp)
        enoise = shot + amp
        eav_disp = eav / i_sig
        factor = self.temporal_factor()
        return {"eav": eav, "eav_displayed": eav_disp, "enoise": enoise, "temporal": factor,
                "density": factor * enoise / eav_disp**2, "photocurrent_target_A": rt,
                "photocurrent_background_A": rb}

    def temporal_factor(self):
        """Section 8.1.2 noise factor (Eqs 8.14-8.16); t_eye at the display luminance."""
        if self.temporal == "framing":
            return jnp.asarray(1.0)
        t_eye = eye_integration_time_s(self.display.luminance_fL)
        t = self.frame_rate_hz
        if self.temporal == "snapshot":
            frame = (1.0 if self.interlace == "none" else 2.0) / t
            t_act = 0.5 * frame if self.interlace == "electronic" else frame
            return t_eye / (self.frames_integrated * t_act)
        return t * t_eye / (self.frames_integrated + t_eye * t)

    # ------------------------------------------------------------------ MTFs and System
    def optics_pupil(self):
        """(wavelength_um, aperture_mm) of the diffraction MTF: the signal-weighted mean (or
        given optics) wavelength and D = 10 F0 / F# mm (App E 6)."""
        lam = self.mean_wavelength_um() if self.optics_wavelength_um is None else \
            self.optics_wavelength_um
        return lam, 10.0 * jnp.asarray(self.focal_length_cm, float) / self.f_number

    def optics_mtfs(self):
        return (Diffraction(*self.optics_pupil()), Gaussian(self.optics_blur_mrad))

    def smear_time_s(self):
        """Integration time of the smear MTF, s: the field time 1/T_CCD over which Eq 8.2's
        electrons are collected."""
        return 1.0 / self.frame_rate_hz

    def system(self) -> System:
        """Core System: MTF chains of App E 3/E 6, one noise (Eqs 8.10-8.13), display."""
        ph, pv = self.pitch_h_mrad, self.pitch_v_mrad
        (det_h, det_v), (elec_h, elec_v) = ccd_mtfs(
            ph, pv, self.fill_h, self.fill_v, self.cte, self.transfers_h, self.transfers_v,
            self.filter_cutoff, self.filter_poles, self.interlace == "pseudo")
        fov_v = self.fov_v_mrad
        h_post = elec_h + self.display.mtfs(fov_v, ph)
        v_post = elec_v + self.display.mtfs(fov_v, pv)
        optics = self.optics_mtfs()
        motion_h, motion_v = motion_mtfs(self, self.smear_time_s())
        density = self.electrons()["density"]
        return System(
            h_pre=optics + motion_h + det_h,
            h_post=h_post,
            v_pre=optics + motion_v + det_v,
            v_post=v_post,
            noise=(NoiseSource(density, h_post, v_post),),
            luminance_fL=self.display.luminance_fL,
            magnification=self.display.system_magnification(fov_v),
            observer=self.observer,
            glare_fL=self.display.glare_fL,
            sample_pitch_h_mrad=ph,
            sample_pitch_v_mrad=pv,
        )

    # ------------------------------------------------------------------ config and spec
    DOMAIN: ClassVar[Domain] = Domain(
        "reflective",
        (
            GRID_PARAM,
            *illumination_params("sunlight"),
            *COMMON_SPECTRA,
            Param("response", "str", "", "detector response preset (ILLUSTRATIVE)",
                  choices=tuple(S.RESPONSE_PRESETS), default="silicon-ccd"),
            Param("response_A_W", "float-array", "A/W", "detector response on the grid "
                  "(overrides the preset)", low=0.0, high=2.0, optional=True,
                  max_length=10_000),
            Param("focal_length_cm", "float", "cm", "objective focal length Fo", low=0.0,
                  low_open=True, high=1e3),
            Param("f_number", "float", "", "F# = Fo / aperture diameter", low=0.5,
                  high=100.0, reason=REASON_F_NUMBER),
            Param("optics_wavelength_um", "float", "um", "diffraction wavelength (default: "
                  "signal-weighted mean)", low=0.2, high=3.0, optional=True),
            Param("optics_blur_mrad", "float", "mrad", "Gaussian optics blur (sigma)",
                  low=0.0, high=100.0, default=0.0),
            Param("pitch_h_um", "float", "um", "horizontal detector pitch", low=0.0,
                  low_open=True, high=1e3),
            Param("pitch_v_um", "float", "um", "vertical detector pitch (default: "
                  "pitch_h_um)", low=0.0, low_open=True, high=1e3, optional=True),
            Param("fill_factor_h", "float", "", "horizontal linear fill factor (active "
                  "size / pitch, App E 3 Dfil)", low=0.0, low_open=True, high=1.0,
                  default=1.0, reason=REASON_FILL),
            Param("fill_factor_v", "float", "", "vertical linear fill factor", low=0.0,
                  low_open=True, high=1.0, default=1.0, reason=REASON_FILL),
            Param("columns", "int", "", "detector columns", low=1, high=100_000, default=640),
            Param("rows", "int", "", "detector rows", low=1, high=100_000, default=480),
            Param("frame_rate_hz", "float", "Hz", "T_CCD: frames (fields if interlaced) per "
                  "second", low=0.0, low_open=True, high=1e5, default=60.0),
            Param("dark_electrons", "float", "e/pixel/frame", "dark-current electrons E_DC",
                  low=0.0, high=1e9, default=0.0),
            Param("read_noise_electrons", "float", "e rms/pixel/frame", "amplifier noise "
                  "E_amp", low=0.0, high=1e7, default=0.0),
            Param("gain", "float", "", "electron gain before the amplifier", low=1.0,
                  high=1e7, default=1.0),
            Param("noise_exponent", "float", "", "gamma of Nf = gain^gamma (0.5 avalanche Si)",
                  low=0.0, high=2.0, default=0.5),
            Param("interlace", "str", "", "Section 8.1.1", choices=INTERLACE_MODES,
                  default="none"),
            Param("temporal", "str", "", "Section 8.1.2: framing, snapshot, framing-integrate",
                  choices=TEMPORAL_MODES, default="framing"),
            Param("frames_integrated", "float", "", "F_INT, frames integrated", low=1.0,
                  high=1e4, default=1.0),
            Param("cte", "float", "", "charge-transfer efficiency", low=0.0, high=1.0,
                  default=0.99999, reason=REASON_FRACTION),
            Param("transfers_h", "float", "", "horizontal charge transfers (default: "
                  "columns)", low=0.0, high=1e6, optional=True),
            Param("transfers_v", "float", "", "vertical charge transfers (default: rows)",
                  low=0.0, high=1e6, optional=True),
            Param("filter_cutoff", "float", "", "electronic filter cutoff Ecut, fraction of "
                  "1/(2 pitch)", low=0.0, low_open=True, high=100.0, default=1.0),
            Param("filter_poles", "float", "", "electronic filter poles", low=0.0,
                  low_open=True, high=20.0, default=2.0),
            JITTER_PARAM,
            *MOTION_PARAMS,
            DISPLAY_PARAM,
            OBSERVER_PARAM,
        ),
    )

    @classmethod
    def check_config(cls, cfg):
        check_spectra_lengths(cfg, ARRAY_KEYS)
        check_illumination(cfg)
        check_display(cfg)
        return cfg

    @classmethod
    def from_config(cls, cfg):
        """Build from a validated ``[imager]`` table (numbers may be JAX tracers)."""
        lam = np.asarray(cfg["wavelength_um"], float)
        illum, scale = resolve_illumination(cfg, lam)
        response = resolve_spectrum(cfg, "response", S.RESPONSE_PRESETS, lam, "response_A_W")
        display = display_from_config(cfg["display"])
        pitch_h = cfg["pitch_h_um"]
        pitch_v = cfg.get("pitch_v_um", pitch_h)
        columns, rows = cfg["columns"], cfg["rows"]
        aspect = (columns * pitch_h) / (rows * pitch_v)
        return cls(
            wavelength_um=tuple(float(x) for x in lam),
            illumination=illum,
            illumination_scale=scale,
            response_A_W=response,
            **resolve_common_spectra(cfg, lam),
            focal_length_cm=cfg["focal_length_cm"],
            f_number=cfg["f_number"],
            optics_wavelength_um=cfg.get("optics_wavelength_um"),
            optics_blur_mrad=cfg["optics_blur_mrad"],
            pitch_h_um=pitch_h,
            pitch_v_um=pitch_v,
            fill_h=cfg["fill_factor_h"],
            fill_v=cfg["fill_factor_v"],
            columns=columns,
            rows=rows,
            frame_rate_hz=cfg["frame_rate_hz"],
            dark_electrons=cfg["dark_electrons"],
            read_noise_electrons=cfg["read_noise_electrons"],
            gain=cfg["gain"],
            noise_exponent=cfg["noise_exponent"],
            interlace=cfg["interlace"],
            temporal=cfg["temporal"],
            frames_integrated=cfg["frames_integrated"],
            cte=cfg["cte"],
            transfers_h=cfg.get("transfers_h", columns),
            transfers_v=cfg.get("transfers_v", rows),
            filter_cutoff=cfg["filter_cutoff"],
            filter_poles=cfg["filter_poles"],
            jitter_rms_mrad=cfg["jitter_rms_mrad"],
            **motion_config(cfg),
            display=display,
            observer=observer_from_config(cfg["observer"], display.field_deg(aspect)),
        )

    def spec(self) -> dict:
        """Physical parameters as plain floats/lists (spectra resolved on the grid)."""
        def arr(x):
            return [float(v) for v in np.asarray(x)]

        out = {"type": self.TYPE, "wavelength_um": list(self.wavelength_um)}
        for k in ("illumination", "atmosphere_transmission", "target_reflectance",
                  "background_reflectance", "response_A_W", "optics_transmission"):
            out[k] = arr(getattr(self, k))
        for k in ("illumination_scale", "focal_length_cm", "f_number", "optics_blur_mrad",
                  "pitch_h_um", "pitch_v_um", "fill_h", "fill_v", "columns", "rows",
                  "frame_rate_hz", "dark_electrons", "read_noise_electrons", "gain",
                  "noise_exponent", "frames_integrated", "cte", "transfers_h", "transfers_v",
                  "filter_cutoff", "filter_poles", "jitter_rms_mrad", *MOTION_KEYS):
            out[k] = float(getattr(self, k))
        out["optics_wavelength_um"] = (None if self.optics_wavelength_um is None
                                       else float(self.optics_wavelength_um))
        out["interlace"] = self.interlace
        out["temporal"] = self.temporal
        out["display"] = display_spec(self.display)
        out["observer"] = observer_spec(self.observer)
        return out


__all__ = ["E_CHARGE", "INTERLACE_MODES", "TEMPORAL_MODES", "ReflectiveCamera"]
