"""Thermal imagers, staring and parallel-scan (TR-230 Part 9, Eqs 9.1-9.18; docs/model.md).

Signal and noise (Section 9.1). The thermal signal of a temperature difference near 300 K is
the Planck derivative weighted by the relative spectral response S(lambda) (Eq 9.9):

    delta = int dL(lambda, T)/dT |_{300 K} S(lambda) dlambda        [W cm^-2 sr^-1 K^-1]

The signal-to-noise for Delta T = 1 K in one second and one square milliradian (Eq 9.10,
read as docs/model.md section 7 resolves it: the print shows 1e-6 and loses the squares):

    SN_det = 1e-3 delta Fo eta D*_peak pi tau / (4 sqrt(2) F#^2)     [K^-1 s^-1/2 mrad^-1]
    Gamma_det = 1 / SN_det^2                                          [K^2 s mrad^2]

Fo = focal length (cm), D* in cm sqrt(Hz)/W, tau = optics transmission. Going from one
square radian to one square milliradian multiplies a signal-to-noise ratio by 1e-3;
Gamma_det is the noise *variance* per unit time and solid angle, so that it multiplies
QH QV (cy/mrad each) and is divided by SCN_TMP^2 (Eqs 9.11-9.12):

    CTFH_sys = CTF(xi/SMAG)/(M_dsp Hsys) sqrt(1 + alpha^2 Gamma_det QH_hor QV_hor / SCN_TMP^2)

so the core noise density is Gamma_det / SCN_TMP^2 (s mrad^2), filtered by the post-noise
chain (boost, electronics, display, e-zoom; not the optics or the detector).

Efficiency factors: staring eta_stare = sqrt(t_int T_CCD Hdet Vdet / (Hpit Vpit)) (Eq 9.17,
root restored: "square root of the fill factor ratio", Section 9.1), T_CCD = frame (field)
rate; parallel scan eta_eff = sqrt(eta_scan N_det Hdet Vdet / (FOV_H FOV_V Fo^2)) (Eq 9.18,
FOV in rad, sizes and Fo in cm).

NETD (docs/model.md section 7). The NETD printed and taken as input (``netd_mK``) is the
datasheet (textbook) one, NEP / (dP/dT), with the noise bandwidth Delta f = 1/(2 t) of a
detector integrating for t. Eq 9.5 takes the noise "in one second" as sqrt(2 A_det)/D*:
"2 Hertz is the bandwidth Delta f" (after Eq 9.6), where integrating for one second gives
1/2 Hz. Noise goes as sqrt(Delta f), so the per-pixel, per-frame NETD that Gamma_det
implies, 1/(SN_det sqrt(Omega_pix / T_CCD)) (Omega_pix = Hpit Vpit / Fo^2, mrad^2), is
sqrt(2 / (1/2)) = 2 (:data:`MODEL_NETD_PER_DATASHEET_NETD`) times the datasheet NETD:

    NETD = 1 / (2 SN_det sqrt(Omega_pix / T_CCD))
         = 4 F#^2 / (sqrt(2) pi tau delta D* sqrt(Hdet Vdet t))

with t = t_int for a staring array, and for a parallel scan the time each sample cell is
integrated per frame, summed over the detectors that cross it (TDI),
t_s = eta_scan N_det Omega_pix / (FOV_H FOV_V T_CCD): eta_eff (Eq 9.18) gives
eta_eff^2 Hpit Vpit / T_CCD = Hdet Vdet t_s as eta_stare (Eq 9.17) gives Hdet Vdet t_int.
Gamma_det stays the model's (Eqs 9.10-9.12); an imager given by ``netd_mK`` runs on the D*
that this NETD inverts to (:meth:`ThermalImager.dstar`).

Sanity check (docs/model.md section 7, tested): F/2, Fo 22 cm, 30 um pitch, 100 % fill,
D* 1e11, tau 0.8, flat 3-5 um -> delta 6.8e-6, SN_det 1.66e3, per-pixel per-frame NETD at
60 Hz 0.017 K.

MTFs (Section 9.2, App E): pre-noise = diffraction at the response-weighted mean wavelength
(the band centre for a flat band; Eq E.6), detector sinc (active size / Fo), optional
line-of-sight jitter, smear over t_int (staring) or the dwell time (parallel scan) and
sinusoidal vibration (:mod:`ttpjax.imagers._motion`; identities at their default 0),
optional measured sensor MTF exp(-a f^b) (Eq A-2, as a super-Gaussian
``ProximityFocus``), and for a parallel scan an optional scan-direction temporal blur (a rect
of ``scan_blur_um`` at the focal plane). Post-noise = boost (Boost, gain 1 = identity),
optional electronic low-pass (horizontal), display spot and reconstruction
(:class:`ttpjax.display.Display`), optional staged 2x e-zoom (Table A3) and an optional
measured display MTF table (Table A1, given at the eye and converted with SMAG).
Sampling: sample pitch = pitch / Fo (mrad) in each direction (SRR, Section 7).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._dispatch import flat_jit
from .._numerics import as_float
from .._numerics import concrete as _concrete
from ..display import Display, check_glare, display_from_config
from ..mtf import (
    Boost,
    Detector,
    Diffraction,
    ElectronicFilter,
    ProximityFocus,
    Reconstruction,
    Tabulated,
)
from ..params import (
    REASON_BOOST,
    REASON_F_NUMBER,
    REASON_FILL,
    REASON_FRACTION,
    REASON_TRANSMISSION,
    Domain,
    Param,
    ParameterError,
    check_relation,
)
from ..performance import Target
from ..system import NoiseSource, Observer, System, observer_from_config
from ..units import MRAD_PER_DEG
from ._base import FrontEnd
from ._motion import JITTER_PARAM, MOTION_KEYS, MOTION_PARAMS, motion_config, motion_mtfs

# Planck constants in the units of Eq 9.9: lambda in um, radiance in W cm^-2 sr^-1 um^-1.
PLANCK_C1 = 1.191042972e4  # 2 h c^2, W um^4 cm^-2 sr^-1
PLANCK_C2 = 1.438776877e4  # h c / k, um K
BACKGROUND_K = 300.0  # Section 9.1: detectors specified for a 300 K background
GL_NODES = 16  # Gauss-Legendre nodes per interval of the spectral-response table

SCAN_MODES = ("staring", "parallel")
#: The model's per-pixel, per-frame NETD over the datasheet (textbook) NETD of the same
#: detector: the noise bandwidth of Eq 9.5's "one second" is 2 Hz (after Eq 9.6), an
#: integrating detector's for one second 1/(2 s) = 1/2 Hz, and noise ~ sqrt(Delta f):
#: sqrt(2 / (1/2)) = 2.
MODEL_NETD_PER_DATASHEET_NETD = 2.0
EZOOM_INTERPOLATIONS = ("replicate", "bilinear", "eq-a1")


def _opt_float(x):
    return None if x is None else as_float(x)




def planck_derivative(lambda_um, temperature_K=BACKGROUND_K):
    """dL/dT of Planck's law, W cm^-2 sr^-1 um^-1 K^-1 (Eqs 9.7, 9.9); lambda in um, T in K.

    L = c1 / (lambda^5 (e^x - 1)), x = c2/(lambda T); dL/dT = c1 c2 e^x / (lambda^6 T^2
    (e^x - 1)^2), evaluated as e^-x / (1 - e^-x)^2 (no overflow at short wavelengths).
    """
    lam = jnp.asarray(lambda_um, float)
    t = jnp.asarray(temperature_K, float)
    x = PLANCK_C2 / (lam * t)
    em = jnp.exp(-x)
    return PLANCK_C1 * PLANCK_C2 * em / (lam**6 * t**2 * (-jnp.expm1(-x)) ** 2)


def _gl(n=GL_NODES):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w  # nodes and weights on [0, 1]


def spectral_quadrature(wavelength_um, response):
    """Nodes (lambda, S(lambda)) and weights integrating over a piecewise-linear S(lambda).

    Gauss-Legendre with ``GL_NODES`` nodes on each interval of the (strictly increasing)
    wavelength table; S is linear inside each interval, so the rule is exact to rounding for
    smooth integrands times S. Shapes are static (they depend on the table length only).
    Returns (lam, s, w), each of shape (intervals, GL_NODES).
    """
    lam = jnp.asarray(wavelength_um, float)
    s = jnp.asarray(response, float)
    t, w = (jnp.asarray(a) for a in _gl())
    lo, hi = lam[:-1, None], lam[1:, None]
    s0, s1 = s[:-1, None], s[1:, None]
    nodes = lo + (hi - lo) * t[None, :]
    values = s0 + (s1 - s0) * t[None, :]
    weights = (hi - lo) * w[None, :]
    return nodes, values, weights


def delta_planck(wavelength_um, response, temperature_K=BACKGROUND_K):
    """delta = int dL/dT S(lambda) dlambda (Eq 9.9), W cm^-2 sr^-1 K^-1.

    Flat 3-5 um gives ~6.8e-6, flat 8-12 um ~6.3e-5.
    """
    lam, s, w = spectral_quadrature(wavelength_um, response)
    return jnp.sum(w * s * planck_derivative(lam, temperature_K))


def response_centroid(wavelength_um, response):
    """Response-weighted mean wavelength int lambda S / int S (um): the band centre if flat."""
    lam, s, w = spectral_quadrature(wavelength_um, response)
    return jnp.sum(w * s * lam) / jnp.sum(w * s)


def ezoom_chain(sample_pitch_mrad, stages, interpolation):
    """Staged 2x electronic zoom of Table A3 as post-noise MTFs (object space, cy/mrad).

    ``stages`` 2x stages (total zoom 2^stages): the first stages-1 use ``interpolation``
    ("replicate", "bilinear" or "eq-a1"), the last is pixel replication, then the display
    pixel (a rect of the final pitch). On input samples at pitch q a 2x stage is the FIR
    whose new pixels sit q/2 apart: replicate [1, 1] -> cos(pi f q/2); bilinear
    [1/2, 1, 1/2] -> cos^2(pi f q/2); Eq A-1 -> :meth:`Reconstruction.eq_a1`. E.g. Table A3
    line 1 (none, replicate, replicate; zoom 4) gives cos(pi f p/2) cos(pi f p/4)
    sinc(f p/4) = sinc(f p), plain pixel replication at the sensor pitch p.
    """
    out = []
    q = jnp.asarray(sample_pitch_mrad, float)
    for k in range(stages):
        method = interpolation if k < stages - 1 else "replicate"
        if method == "replicate":
            out.append(Reconstruction(0.5 * q, "fir", (1.0, 1.0)))
        elif method == "bilinear":
            out.append(Reconstruction(0.5 * q, "fir", (0.5, 1.0, 0.5)))
        else:
            out.append(Reconstruction.eq_a1(q))
        q = 0.5 * q
    if stages > 0:
        out.append(Reconstruction(q, "replicate"))
    return tuple(out)


def _check_detector(path, detector_um, pitch_path, pitch_um):
    """The active detector no larger than the pitch (um; to 1e-12 relative)."""
    check_relation(path, detector_um, pitch_path, pitch_um,
                   lambda d, p: d <= p * (1 + 1e-12), "<=", "um")


def _check_integration(path, integration_time_s, frame_rate_hz):
    """t_int <= 1/T_CCD (Eq 9.17; to 1e-9 relative); skipped for a traced frame rate."""
    rate = _concrete(frame_rate_hz)
    if rate is not None:
        check_relation(path, integration_time_s, "1/frame_rate_hz", 1.0 / rate,
                       lambda t, frame: t <= frame * (1 + 1e-9), "<=", "s")


def _check_response(prefix, wavelength_um, response):
    """A relative spectral response table: at least 2 strictly increasing wavelengths (um),
    one response value per wavelength, not all zero; traced tables are not checked."""
    lam, s = _concrete(wavelength_um), _concrete(response)
    if lam is not None:
        if lam.ndim != 1 or lam.size < 2:
            raise ParameterError(f"{prefix}wavelength_um = {lam.tolist()!r} um: need at "
                                 "least 2 wavelengths")
        if np.any(np.diff(lam) <= 0):
            raise ParameterError(f"{prefix}wavelength_um = {lam.tolist()!r} um: must be "
                                 "strictly increasing")
    if s is not None:
        if lam is not None and s.shape != lam.shape:
            raise ParameterError(f"{prefix}spectral_response: {s.size} values for {lam.size} "
                                 "wavelengths (they must match)")
        if not np.any(s > 0):
            raise ParameterError(f"{prefix}spectral_response: all zero")


def _check_display_table(prefix, freq, mtf_h, mtf_v):
    """A measured display MTF table: all three arrays or none, frequencies strictly
    increasing, one MTF value per frequency; traced tables are not checked."""
    given = [x is not None for x in (freq, mtf_h, mtf_v)]
    if not any(given):
        return
    if not all(given):
        raise ParameterError(f"{prefix}display_mtf_*: give display_mtf_freq_eye_cy_mrad, "
                             "display_mtf_h and display_mtf_v together")
    f = _concrete(freq)
    if f is not None and np.any(np.diff(f) <= 0):
        raise ParameterError(f"{prefix}display_mtf_freq_eye_cy_mrad: must be strictly "
                             "increasing")
    for name, m in (("display_mtf_h", mtf_h), ("display_mtf_v", mtf_v)):
        if f is not None and np.shape(m) != f.shape:
            raise ParameterError(f"{prefix}{name}: {np.size(m)} values for {f.size} "
                                 "frequencies")


def _p(name, kind, unit, doc, **kw):
    return Param(name, kind, unit, doc, **kw)


_POS = {"low": 0.0, "low_open": True}


class ThermalImager(FrontEnd):
    """A staring (``scan="staring"``) or parallel-scan (``"parallel"``) thermal imager.

    Leaves (units in the names): f_number; focal_length_cm (Fo); optics_transmission (tau);
    wavelength_um / spectral_response (relative response S(lambda), a piecewise-linear
    table, strictly increasing wavelengths; a flat band is [lo, hi] with [1, 1]);
    diffraction_wavelength_um (None: the response centroid); pitch_h_um / pitch_v_um (sample
    spacing at the focal plane; for a parallel scan pitch_h is the electronic sample spacing
    along the scan); detector_h_um / detector_v_um (active size, <= pitch);
    dstar_cm_sqrtHz_per_W (D*_peak) or netd_mK (the per-pixel per-frame datasheet NETD it
    gives, :meth:`netd_K`, :meth:`dstar`; exactly one of the two); frame_rate_hz (T_CCD, Eq
    9.17); integration_time_s (t_int <= 1/T_CCD); scn_tmp_K (SCN_TMP, Section 9.2: the scene
    temperature contrast that drives the display from zero to average luminance); fov_h_mrad
    / fov_v_mrad; boost_gain (>= 1); scan_efficiency, n_detectors (Eq 9.18, parallel scan);
    scan_blur_um (scan-direction temporal blur, parallel scan); jitter_rms_mrad,
    smear_rate_h_mrad_per_s / smear_rate_v_mrad_per_s, vibration_h_mrad / vibration_v_mrad
    (line-of-sight motion, :mod:`ttpjax.imagers._motion`); sensor_mtf_coef /
    sensor_mtf_exponent (optional exp(-a f^b), Eq A-2); electronics_cutoff_fraction /
    electronics_poles (optional horizontal low-pass, cutoff as a fraction of the half-sample
    frequency); display_mtf_* (optional measured display MTF at the eye, Table A1). Static:
    scan, ezoom_stages, ezoom_interpolation.
    """

    DOMAIN = Domain(
        "thermal",
        (
            _p("scan", "str", "", "staring FPA or parallel scan", choices=SCAN_MODES,
               default="staring"),
            _p("f_number", "float", "", "optics F-number (or give aperture_mm)", high=1e3,
               optional=True, low=0.5, reason=REASON_F_NUMBER),
            _p("aperture_mm", "float", "mm", "entrance aperture diameter (instead of f_number)",
               high=1e5, optional=True, **_POS),
            _p("focal_length_cm", "float", "cm", "effective focal length Fo", high=1e5, **_POS),
            _p("optics_transmission", "float", "", "optics transmission tau", high=1.0,
               default=0.8, **_POS, reason=REASON_TRANSMISSION),
            _p("band_um", "float-array", "um", "flat spectral band [lo, hi] (strictly "
               "increasing), used when wavelength_um is not given", high=100.0,
               default=[3.0, 5.0], max_length=2, **_POS),
            _p("wavelength_um", "float-array", "um", "wavelengths of a tabulated relative "
               "spectral response (strictly increasing)", high=100.0, optional=True,
               max_length=1000, **_POS),
            _p("spectral_response", "float-array", "", "relative response S at wavelength_um "
               "(peak 1)", low=0.0, high=1.0, optional=True, max_length=1000,
               reason=REASON_FRACTION),
            _p("diffraction_wavelength_um", "float", "um", "wavelength for the diffraction "
               "MTF (default: response-weighted mean, the band centre)", high=100.0,
               optional=True, **_POS),
            _p("pitch_um", "float", "um", "detector (sample) pitch, both directions",
               high=1e4, optional=True, **_POS),
            _p("pitch_h_um", "float", "um", "horizontal pitch (overrides pitch_um)", high=1e4,
               optional=True, **_POS),
            _p("pitch_v_um", "float", "um", "vertical pitch (overrides pitch_um)", high=1e4,
               optional=True, **_POS),
            _p("detector_um", "float", "um", "active detector size, both directions "
               "(<= pitch; or give fill_factor)", high=1e4, optional=True, **_POS),
            _p("detector_h_um", "float", "um", "horizontal active size (<= pitch_h)", high=1e4,
               optional=True, **_POS),
            _p("detector_v_um", "float", "um", "vertical active size (<= pitch_v)", high=1e4,
               optional=True, **_POS),
            _p("fill_factor", "float", "", "linear fill factor per axis, active size / pitch "
               "(area fill = fill_factor^2; default 1 unless a detector size is given)",
               high=1.0, optional=True, **_POS, reason=REASON_FILL),
            _p("pixels_h", "int", "", "detectors (samples) across the field", low=1,
               high=100_000, default=256),
            _p("pixels_v", "int", "", "detectors (samples) down the field", low=1,
               high=100_000, default=256),
            _p("fov_h_deg", "float", "deg", "horizontal field of view (default: pixels_h "
               "pitch_h / Fo)", high=180.0, optional=True, **_POS),
            _p("fov_v_deg", "float", "deg", "vertical field of view (default: pixels_v "
               "pitch_v / Fo)", high=180.0, optional=True, **_POS),
            _p("dstar_cm_sqrtHz_per_W", "float", "cm sqrt(Hz)/W", "peak spectral D* (or give "
               "netd_mK)", high=1e16, optional=True, **_POS),
            _p("netd_mK", "float", "mK", "per-pixel, per-frame NETD, datasheet definition "
               "(NEP/(dP/dT), bandwidth 1/(2 t_int)), at the imager's own band, F-number, "
               "transmission and integration time (instead of dstar_cm_sqrtHz_per_W)",
               high=1e6, optional=True, **_POS),
            _p("frame_rate_hz", "float", "Hz", "frame (field) rate T_CCD of Eq 9.17",
               high=1e6, default=60.0, **_POS),
            _p("integration_time_s", "float", "s", "detector integration time t_int "
               "(<= 1/frame_rate; default: the full frame time)", high=10.0, optional=True,
               **_POS),
            _p("scan_efficiency", "float", "", "scan efficiency eta_scan (parallel scan, "
               "Eq 9.18; typically 0.4-0.75)", high=1.0, default=0.75, **_POS,
               reason=REASON_FRACTION),
            _p("n_detectors", "int", "", "total detectors N_det (parallel scan, Eq 9.18; "
               "e.g. 240 x 4 TDI = 960)", low=1, high=10_000_000, optional=True),
            _p("scan_blur_um", "float", "um", "scan-direction temporal integration blur at "
               "the focal plane (parallel scan)", low=0.0, high=1e4, default=0.0),
            _p("scn_tmp_K", "float", "K", "scene contrast temperature SCN_TMP (Section 9.2; "
               "must equal target.scene_contrast_temperature_K)", high=1e4, default=10.0,
               **_POS),
            _p("boost_gain", "float", "", "high-frequency boost gain at the half-sample "
               "frequency (1 = none)", low=1.0, high=100.0, default=1.0, reason=REASON_BOOST),
            _p("electronics_cutoff_fraction", "float", "", "horizontal electronic low-pass "
               "cutoff as a fraction of the half-sample frequency (omit: none)", high=1e3,
               optional=True, **_POS),
            _p("electronics_poles", "float", "", "electronic filter poles", high=20.0,
               default=1.0, **_POS),
            JITTER_PARAM,
            *MOTION_PARAMS,
            _p("sensor_mtf_coef", "float", "", "measured pre-sample sensor MTF exp(-a f^b): a "
               "(f in cy/mrad; Eq A-2: 0.82)", high=1e4, optional=True, **_POS),
            _p("sensor_mtf_exponent", "float", "", "exponent b of the sensor MTF (Eq A-2: "
               "1.2)", high=10.0, default=1.2, **_POS),
            _p("ezoom_stages", "int", "", "number of 2x e-zoom stages (Table A3; 0 = none, "
               "display.reconstruction applies)", low=0, high=4, default=0),
            _p("ezoom_interpolation", "str", "", "interpolation of all but the last 2x stage "
               "(the last is replicate)", choices=EZOOM_INTERPOLATIONS, default="replicate"),
            _p("display_mtf_freq_eye_cy_mrad", "float-array", "cy/mrad", "frequencies (at "
               "the eye) of a measured display MTF table (Table A1)", low=0.0, high=1e4,
               optional=True, max_length=1000),
            _p("display_mtf_h", "float-array", "", "measured horizontal display MTF",
               low=-1.0, high=2.0, optional=True, max_length=1000),
            _p("display_mtf_v", "float-array", "", "measured vertical display MTF",
               low=-1.0, high=2.0, optional=True, max_length=1000),
            _p("display", "table", "", "display: ttpjax.display.Display keys"),
            _p("observer", "table", "", "observer: field_deg, eyes, ctf/mtf models",
               default={}),
        ),
    )

    f_number: jnp.ndarray = eqx.field(converter=as_float)
    focal_length_cm: jnp.ndarray = eqx.field(converter=as_float)
    pitch_h_um: jnp.ndarray = eqx.field(converter=as_float)
    pitch_v_um: jnp.ndarray = eqx.field(converter=as_float)
    detector_h_um: jnp.ndarray = eqx.field(converter=as_float)
    detector_v_um: jnp.ndarray = eqx.field(converter=as_float)
    fov_h_mrad: jnp.ndarray = eqx.field(converter=as_float)
    fov_v_mrad: jnp.ndarray = eqx.field(converter=as_float)
    display: Display
    observer: Observer = eqx.field(default_factory=Observer)
    dstar_cm_sqrtHz_per_W: jnp.ndarray | None = eqx.field(converter=_opt_float, default=None)
    netd_mK: jnp.ndarray | None = eqx.field(converter=_opt_float, default=None)
    optics_transmission: jnp.ndarray = eqx.field(converter=as_float, default=0.8)
    wavelength_um: jnp.ndarray = eqx.field(converter=as_float, default=(3.0, 5.0))
    spectral_response: jnp.ndarray = eqx.field(converter=as_float, default=(1.0, 1.0))
    diffraction_wavelength_um: jnp.ndarray | None = eqx.field(converter=_opt_float,
                                                              default=None)
    frame_rate_hz: jnp.ndarray = eqx.field(converter=as_float, default=60.0)
    integration_time_s: jnp.ndarray | None = eqx.field(converter=_opt_float, default=None)
    scn_tmp_K: jnp.ndarray = eqx.field(converter=as_float, default=10.0)
    boost_gain: jnp.ndarray = eqx.field(converter=as_float, default=1.0)
    scan_efficiency: jnp.ndarray = eqx.field(converter=as_float, default=0.75)
    n_detectors: jnp.ndarray | None = eqx.field(converter=_opt_float, default=None)
    scan_blur_um: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    jitter_rms_mrad: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    smear_rate_h_mrad_per_s: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    smear_rate_v_mrad_per_s: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    vibration_h_mrad: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    vibration_v_mrad: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    sensor_mtf_coef: jnp.ndarray | None = eqx.field(converter=_opt_float, default=None)
    sensor_mtf_exponent: jnp.ndarray = eqx.field(converter=as_float, default=1.2)
    electronics_cutoff_fraction: jnp.ndarray | None = eqx.field(converter=_opt_float,
                                                                default=None)
    electronics_poles: jnp.ndarray = eqx.field(converter=as_float, default=1.0)
    display_mtf_freq_eye_cy_mrad: jnp.ndarray | None = eqx.field(converter=_opt_float,
                                                                 default=None)
    display_mtf_h: jnp.ndarray | None = eqx.field(converter=_opt_float, default=None)
    display_mtf_v: jnp.ndarray | None = eqx.field(converter=_opt_float, default=None)
    scan: str = eqx.field(static=True, default="staring")
    ezoom_stages: int = eqx.field(static=True, default=0)
    ezoom_interpolation: str = eqx.field(static=True, default="replicate")

    #: Fields without a key of their name: the field of view in mrad is bounded by the
    #: fov_*_deg Params.
    FIELD_PARAMS = {
        "fov_h_mrad": DOMAIN["fov_h_deg"].scaled(MRAD_PER_DEG, "mrad", "fov_h_mrad"),
        "fov_v_mrad": DOMAIN["fov_v_deg"].scaled(MRAD_PER_DEG, "mrad", "fov_v_mrad"),
    }

    # ------------------------------------------------------------------ validation
    def check_consistency(self):
        n = "ThermalImager."
        if not isinstance(self.ezoom_stages, int):
            raise ParameterError(f"{n}ezoom_stages = {self.ezoom_stages!r}: expected an "
                                 "integer")
        for a in ("h", "v"):
            _check_detector(f"{n}detector_{a}_um", getattr(self, f"detector_{a}_um"),
                            f"pitch_{a}_um", getattr(self, f"pitch_{a}_um"))
        _check_response(n, self.wavelength_um, self.spectral_response)
        _check_integration(f"{n}integration_time_s", self.integration_time_s,
                           self.frame_rate_hz)
        if (self.dstar_cm_sqrtHz_per_W is None) == (self.netd_mK is None):
            raise ParameterError(f"{n}dstar_cm_sqrtHz_per_W / {n}netd_mK: give exactly one "
                                 "of them")
        if self.scan == "parallel" and self.n_detectors is None:
            raise ParameterError(f"{n}n_detectors: required for scan = 'parallel' (Eq 9.18)")
        _check_display_table(n, self.display_mtf_freq_eye_cy_mrad, self.display_mtf_h,
                             self.display_mtf_v)

    # ------------------------------------------------------------------ config
    @classmethod
    def check_config(cls, cfg):
        def fail(msg):
            raise ParameterError(msg)

        if ("f_number" in cfg) == ("aperture_mm" in cfg):
            fail("imager.f_number / imager.aperture_mm: give exactly one of them")
        if ("dstar_cm_sqrtHz_per_W" in cfg) == ("netd_mK" in cfg):
            fail("imager.dstar_cm_sqrtHz_per_W / imager.netd_mK: give exactly one of them")
        if "aperture_mm" in cfg and 10.0 * cfg["focal_length_cm"] / cfg["aperture_mm"] < 0.5:
            fail(f"imager.aperture_mm = {cfg['aperture_mm']!r} mm: the F-number "
                 f"{10.0 * cfg['focal_length_cm'] / cfg['aperture_mm']:.3g} it gives with "
                 f"focal_length_cm = {cfg['focal_length_cm']!r} is below 0.5; "
                 f"{REASON_F_NUMBER}")
        if "wavelength_um" in cfg or "spectral_response" in cfg:
            if not ("wavelength_um" in cfg and "spectral_response" in cfg):
                fail("imager.wavelength_um / imager.spectral_response: give both or neither")
            _check_response("imager.", cfg["wavelength_um"], cfg["spectral_response"])
        else:
            band = cfg["band_um"]
            if len(band) != 2 or not band[1] > band[0]:
                fail(f"imager.band_um = {band!r} um: need [lo, hi] with lo < hi")
        for axis in ("h", "v"):
            pitch = cfg.get(f"pitch_{axis}_um", cfg.get("pitch_um"))
            if pitch is None:
                fail(f"imager.pitch_um: missing (or give pitch_{axis}_um)")
            det = cfg.get(f"detector_{axis}_um", cfg.get("detector_um"))
            if det is not None and "fill_factor" in cfg:
                fail("imager.fill_factor: give a detector size or a fill factor, not both")
            _check_detector(f"imager.detector_{axis}_um", det, "the pitch", pitch)
        if "integration_time_s" in cfg:
            _check_integration("imager.integration_time_s", cfg["integration_time_s"],
                               cfg["frame_rate_hz"])
        if cfg["scan"] == "parallel":
            for key in ("n_detectors", "fov_h_deg", "fov_v_deg"):
                if key not in cfg:
                    fail(f"imager.{key}: required for scan = 'parallel' (Eq 9.18)")
        _check_display_table("imager.", cfg.get("display_mtf_freq_eye_cy_mrad"),
                             cfg.get("display_mtf_h"), cfg.get("display_mtf_v"))
        check_glare("imager.display", cfg["display"]["glare_fL"],
                    cfg["display"]["luminance_fL"])
        return cfg

    @classmethod
    def from_config(cls, cfg):
        """Build from a validated ``[imager]`` table (numeric values may be JAX tracers)."""
        fo = cfg["focal_length_cm"]
        f_number = cfg["f_number"] if "f_number" in cfg else 10.0 * fo / cfg["aperture_mm"]
        pitch = {a: cfg.get(f"pitch_{a}_um", cfg.get("pitch_um")) for a in ("h", "v")}
        det = {}
        for a in ("h", "v"):
            d = cfg.get(f"detector_{a}_um", cfg.get("detector_um"))
            det[a] = d if d is not None else cfg.get("fill_factor", 1.0) * pitch[a]
        if "wavelength_um" in cfg:
            lam, resp = cfg["wavelength_um"], cfg["spectral_response"]
        else:
            lam, resp = cfg["band_um"], [1.0, 1.0]
        deg = MRAD_PER_DEG
        fov_h = cfg["fov_h_deg"] * deg if "fov_h_deg" in cfg else (
            cfg["pixels_h"] * 0.1 * jnp.asarray(pitch["h"], float) / fo)
        fov_v = cfg["fov_v_deg"] * deg if "fov_v_deg" in cfg else (
            cfg["pixels_v"] * 0.1 * jnp.asarray(pitch["v"], float) / fo)
        display = display_from_config(cfg["display"])
        if "fov_h_deg" in cfg or "fov_v_deg" in cfg:
            aspect = jnp.asarray(fov_h, float) / jnp.asarray(fov_v, float)
        else:  # the focal length cancels: the eye's field does not depend on it
            aspect = (cfg["pixels_h"] * jnp.asarray(pitch["h"], float)
                      / (cfg["pixels_v"] * jnp.asarray(pitch["v"], float)))
        observer = observer_from_config(cfg.get("observer", {}), display.field_deg(aspect))
        return cls(
            f_number=f_number,
            focal_length_cm=fo,
            dstar_cm_sqrtHz_per_W=cfg.get("dstar_cm_sqrtHz_per_W"),
            netd_mK=cfg.get("netd_mK"),
            pitch_h_um=pitch["h"],
            pitch_v_um=pitch["v"],
            detector_h_um=det["h"],
            detector_v_um=det["v"],
            fov_h_mrad=fov_h,
            fov_v_mrad=fov_v,
            display=display,
            observer=observer,
            optics_transmission=cfg["optics_transmission"],
            wavelength_um=jnp.asarray(lam, float),
            spectral_response=jnp.asarray(resp, float),
            diffraction_wavelength_um=cfg.get("diffraction_wavelength_um"),
            frame_rate_hz=cfg["frame_rate_hz"],
            integration_time_s=cfg.get("integration_time_s"),
            scn_tmp_K=cfg["scn_tmp_K"],
            boost_gain=cfg["boost_gain"],
            scan_efficiency=cfg["scan_efficiency"],
            n_detectors=cfg.get("n_detectors"),
            scan_blur_um=cfg["scan_blur_um"],
            jitter_rms_mrad=cfg["jitter_rms_mrad"],
            **motion_config(cfg),
            sensor_mtf_coef=cfg.get("sensor_mtf_coef"),
            sensor_mtf_exponent=cfg["sensor_mtf_exponent"],
            electronics_cutoff_fraction=cfg.get("electronics_cutoff_fraction"),
            electronics_poles=cfg["electronics_poles"],
            display_mtf_freq_eye_cy_mrad=cfg.get("display_mtf_freq_eye_cy_mrad"),
            display_mtf_h=cfg.get("display_mtf_h"),
            display_mtf_v=cfg.get("display_mtf_v"),
            scan=cfg["scan"],
            ezoom_stages=int(cfg["ezoom_stages"]),
            ezoom_interpolation=cfg["ezoom_interpolation"],
        )

    # ------------------------------------------------------------------ physics
    @property
    def t_int_s(self):
        """Integration time t_int (s): the full frame time 1/T_CCD unless given."""
        if self.integration_time_s is None:
            return 1.0 / self.frame_rate_hz
        return self.integration_time_s

    def delta(self):
        """delta (Eq 9.9), W cm^-2 sr^-1 K^-1, at 300 K over the relative response."""
        return delta_planck(self.wavelength_um, self.spectral_response)

    def diffraction_wavelength(self):
        """Wavelength of the diffraction MTF, um (response centroid unless given)."""
        if self.diffraction_wavelength_um is not None:
            return self.diffraction_wavelength_um
        return response_centroid(self.wavelength_um, self.spectral_response)

    def efficiency(self):
        """eta: eta_stare (Eq 9.17) for a staring FPA, eta_eff (Eq 9.18) for a parallel scan."""
        det_area = self.detector_h_um * self.detector_v_um
        if self.scan == "staring":
            ratio = self.t_int_s * self.frame_rate_hz * det_area / (
                self.pitch_h_um * self.pitch_v_um)
            return jnp.sqrt(ratio)
        # Eq 9.18: sizes and Fo in cm (1 um = 1e-4 cm), FOV in rad.
        fov_rad2 = self.fov_h_mrad * self.fov_v_mrad * 1e-6
        return jnp.sqrt(self.scan_efficiency * self.n_detectors * det_area * 1e-8
                        / (fov_rad2 * self.focal_length_cm**2))

    def sn_det_per_dstar(self):
        """SN_det / D*_peak (Eq 9.10): 1e-3 delta Fo eta pi tau / (4 sqrt(2) F#^2), in
        K^-1 s^-1/2 mrad^-1 per cm sqrt(Hz)/W."""
        return (1e-3 * self.delta() * self.focal_length_cm * self.efficiency() * jnp.pi
                * self.optics_transmission / (4.0 * jnp.sqrt(2.0) * self.f_number**2))

    def dstar(self):
        """D*_peak, cm sqrt(Hz)/W: given, or the one whose NETD (:meth:`netd_K`) is netd_mK.

        NETD = 1/(2 SN_det sqrt(Omega_pix / T_CCD)) with SN_det = D* (SN_det/D*) (Eq 9.10)
        inverts to D* = 1/(2 NETD (SN_det/D*) sqrt(Omega_pix / T_CCD)), at this imager's own
        band, F-number, transmission, focal length, efficiency (Eqs 9.17-9.18) and frame
        rate; NETD in K = 1e-3 netd_mK.
        """
        if self.dstar_cm_sqrtHz_per_W is not None:
            return self.dstar_cm_sqrtHz_per_W
        return 1.0 / (1e-3 * self.netd_mK * self._netd_per_inverse_sn_det()
                      * self.sn_det_per_dstar())

    def sn_det(self):
        """SN_det (Eq 9.10, docs/model.md section 7): 1 K, 1 s, 1 mrad^2; K^-1 s^-1/2 mrad^-1."""
        return self.sn_det_per_dstar() * self.dstar()

    def gamma_det(self):
        """Gamma_det = 1/SN_det^2, K^2 s mrad^2: the detector noise variance density."""
        return 1.0 / self.sn_det() ** 2

    def sample_pitch_mrad(self):
        """(horizontal, vertical) sample pitch, mrad: 0.1 pitch_um / Fo_cm."""
        return (0.1 * self.pitch_h_um / self.focal_length_cm,
                0.1 * self.pitch_v_um / self.focal_length_cm)

    def _netd_per_inverse_sn_det(self):
        """NETD x SN_det, mrad s^1/2: 2 sqrt(Omega_pix / T_CCD) (:meth:`netd_K`)."""
        ph, pv = self.sample_pitch_mrad()
        return MODEL_NETD_PER_DATASHEET_NETD * jnp.sqrt(ph * pv / self.frame_rate_hz)

    def netd_K(self):
        """Per-pixel, per-frame NETD, K, datasheet definition (module docstring):
        1/(2 SN_det sqrt(Omega_pix / T_CCD)).

        Omega_pix = Hpit Vpit / Fo^2 (mrad^2) is the sample cell, T_CCD the frame rate; the
        2 is :data:`MODEL_NETD_PER_DATASHEET_NETD`. Equal to NEP/(dP/dT) =
        4 F#^2 / (sqrt(2) pi tau delta D* sqrt(Hdet Vdet t)) with t = t_int (staring) or
        t_s (parallel scan, module docstring). For an imager given by ``netd_mK`` this
        returns 1e-3 netd_mK (the D* of :meth:`dstar` is its inverse). About 0.017 K for the
        sanity design of docs/model.md section 7.
        """
        return 1.0 / (self.sn_det() * self._netd_per_inverse_sn_det())

    def dwell_time_s(self):
        """Parallel scan: the time a scene point is integrated per frame, s (Eq 9.18's
        reading): eta_scan N_det Hdet Vpit / (FOV_H FOV_V Fo^2 T_CCD).

        The scan moves the image across one detector's active width Hdet/Fo in
        eta_scan (Hdet/Fo) / (FOV_H T_CCD); N_det Vpit / (Fo FOV_V) detectors (the TDI
        stages) see the point in turn. Angles in mrad: Hdet/Fo = 0.1 detector_h_um / Fo_cm.
        """
        det_h = 0.1 * self.detector_h_um / self.focal_length_cm
        pv = 0.1 * self.pitch_v_um / self.focal_length_cm
        return (self.scan_efficiency * self.n_detectors * det_h * pv
                / (self.fov_h_mrad * self.fov_v_mrad * self.frame_rate_hz))

    def smear_time_s(self):
        """Integration time of the smear MTF, s: t_int (staring) or the dwell time
        (:meth:`dwell_time_s`, parallel scan)."""
        return self.t_int_s if self.scan == "staring" else self.dwell_time_s()

    def magnification(self):
        """System magnification SMAG (Eq 4.2) from the display and the vertical field."""
        return self.display.system_magnification(self.fov_v_mrad)

    def optics_pupil(self):
        """(wavelength_um, aperture_mm) of the diffraction MTF: the diffraction wavelength
        and D = 10 F0 / F# mm (App E 6)."""
        return self.diffraction_wavelength(), 10.0 * self.focal_length_cm / self.f_number

    def _chains(self):
        fo = self.focal_length_cm
        ph, pv = self.sample_pitch_mrad()
        optics = Diffraction(*self.optics_pupil())
        pre = {"h": [optics, Detector.from_size(self.detector_h_um, fo)],
               "v": [optics, Detector.from_size(self.detector_v_um, fo)]}
        if self.scan == "parallel":
            pre["h"].append(Detector.from_size(self.scan_blur_um, fo))
        motion = dict(zip(("h", "v"), motion_mtfs(self, self.smear_time_s())))
        for a in ("h", "v"):
            pre[a].extend(motion[a])
            if self.sensor_mtf_coef is not None:
                beta = self.sensor_mtf_coef ** (-1.0 / self.sensor_mtf_exponent)
                pre[a].append(ProximityFocus(beta, self.sensor_mtf_exponent))
        post = {"h": [Boost(self.boost_gain, ph)], "v": [Boost(self.boost_gain, pv)]}
        if self.electronics_cutoff_fraction is not None:
            post["h"].append(ElectronicFilter.from_cutoff_fraction(
                self.electronics_cutoff_fraction, ph, self.electronics_poles))
        smag = self.magnification()
        for a, p in (("h", ph), ("v", pv)):
            post[a].extend(self.display.mtfs(self.fov_v_mrad, p))
            post[a].extend(ezoom_chain(p, self.ezoom_stages, self.ezoom_interpolation))
        if self.display_mtf_freq_eye_cy_mrad is not None:
            f_obj = smag * self.display_mtf_freq_eye_cy_mrad
            post["h"].append(Tabulated(f_obj, self.display_mtf_h))
            post["v"].append(Tabulated(f_obj, self.display_mtf_v))
        return {k: tuple(v) for k, v in pre.items()}, {k: tuple(v) for k, v in post.items()}

    def system(self) -> System:
        """The core System (Eqs 9.11-9.16): noise density Gamma_det / SCN_TMP^2 (s mrad^2)."""
        pre, post = self._chains()
        ph, pv = self.sample_pitch_mrad()
        density = self.gamma_det() / self.scn_tmp_K**2
        return System(
            h_pre=pre["h"],
            h_post=post["h"],
            v_pre=pre["v"],
            v_post=post["v"],
            noise=(NoiseSource(density, post["h"], post["v"]),),
            luminance_fL=self.display.luminance_fL,
            magnification=self.magnification(),
            observer=self.observer,
            glare_fL=self.display.glare_fL,
            contrast_gain=1.0,
            sample_pitch_h_mrad=ph,
            sample_pitch_v_mrad=pv,
        )

    def target(self, size_m, delta_t_K):
        """Thermal target at this imager's SCN_TMP: C_TGT0 = Delta T0 / (2 SCN_TMP) (Sec 9.3)."""
        return Target.thermal(size_m, delta_t_K, self.scn_tmp_K)

    # ------------------------------------------------------------------ spec
    def spec(self) -> dict:
        """Plain floats for :func:`ttpjax.reference.imagers_thermal.thermal_system_spec`."""

        def fl(x):
            return None if x is None else float(np.asarray(x))

        def lst(x):
            return None if x is None else [float(v) for v in np.asarray(x).ravel()]

        d = self.display
        return {
            "type": "thermal",
            "scan": self.scan,
            "f_number": fl(self.f_number),
            "focal_length_cm": fl(self.focal_length_cm),
            "optics_transmission": fl(self.optics_transmission),
            "wavelength_um": lst(self.wavelength_um),
            "spectral_response": lst(self.spectral_response),
            "diffraction_wavelength_um": fl(self.diffraction_wavelength_um),
            "pitch_h_um": fl(self.pitch_h_um),
            "pitch_v_um": fl(self.pitch_v_um),
            "detector_h_um": fl(self.detector_h_um),
            "detector_v_um": fl(self.detector_v_um),
            "fov_h_mrad": fl(self.fov_h_mrad),
            "fov_v_mrad": fl(self.fov_v_mrad),
            "dstar_cm_sqrtHz_per_W": fl(self.dstar_cm_sqrtHz_per_W),
            "netd_mK": fl(self.netd_mK),
            "frame_rate_hz": fl(self.frame_rate_hz),
            "integration_time_s": fl(self.integration_time_s),
            "scn_tmp_K": fl(self.scn_tmp_K),
            "boost_gain": fl(self.boost_gain),
            "scan_efficiency": fl(self.scan_efficiency),
            "n_detectors": fl(self.n_detectors),
            "scan_blur_um": fl(self.scan_blur_um),
            "jitter_rms_mrad": fl(self.jitter_rms_mrad),
            **{k: fl(getattr(self, k)) for k in MOTION_KEYS},
            "sensor_mtf_coef": fl(self.sensor_mtf_coef),
            "sensor_mtf_exponent": fl(self.sensor_mtf_exponent),
            "electronics_cutoff_fraction": fl(self.electronics_cutoff_fraction),
            "electronics_poles": fl(self.electronics_poles),
            "display_mtf_freq_eye_cy_mrad": lst(self.display_mtf_freq_eye_cy_mrad),
            "display_mtf_h": lst(self.display_mtf_h),
            "display_mtf_v": lst(self.display_mtf_v),
            "ezoom_stages": int(self.ezoom_stages),
            "ezoom_interpolation": self.ezoom_interpolation,
            "display": {
                "luminance_fL": fl(d.luminance_fL),
                "height_cm": fl(d.height_cm),
                "viewing_distance_cm": fl(d.viewing_distance_cm),
                "magnification": fl(d.magnification),
                "glare_fL": fl(d.glare_fL),
                "spot_sigma_cm": fl(d.spot_sigma_cm),
                "reconstruction": d.reconstruction,
            },
            "observer": {
                "field_deg": fl(self.observer.field_deg),
                "eyes": int(self.observer.eyes),
                "ctf_model": self.observer.ctf_model,
                "mtf_model": self.observer.mtf_model,
            },
        }


def netd_mK(imager):
    """Per-pixel, per-frame datasheet NETD of ``imager`` in mK (:meth:`ThermalImager.netd_K`),
    or None for a front end that is not thermal."""
    if not isinstance(imager, ThermalImager):
        return None
    return 1e3 * float(_netd_K(imager))


#: :meth:`ThermalImager.netd_K` in one compiled call (op by op it is some twenty).
_netd_K = flat_jit(ThermalImager.netd_K)


def staring_imager(*, f_number, focal_length_cm, pitch_um, display,
                   dstar_cm_sqrtHz_per_W=None, fill_factor=1.0, pixels=(256, 256),
                   band_um=(3.0, 5.0),
                   optics_transmission=0.8, frame_rate_hz=60.0, scn_tmp_K=10.0,
                   observer=None, **kwargs) -> ThermalImager:
    """Convenience constructor of a square-pitch staring imager (Python values or tracers).

    Give ``dstar_cm_sqrtHz_per_W`` or (as a keyword) ``netd_mK``.
    fill_factor is linear per axis (active size = fill_factor pitch). ``display`` is a
    :class:`~ttpjax.display.Display`; the observer's field defaults to the display's.
    Other keywords go to :class:`ThermalImager`.
    """
    fov_h = pixels[0] * 0.1 * jnp.asarray(pitch_um, float) / focal_length_cm
    fov_v = pixels[1] * 0.1 * jnp.asarray(pitch_um, float) / focal_length_cm
    if observer is None:
        observer = Observer(field_deg=display.field_deg(pixels[0] / pixels[1]))
    det = jnp.asarray(fill_factor, float) * pitch_um
    return ThermalImager(
        f_number=f_number, focal_length_cm=focal_length_cm,
        dstar_cm_sqrtHz_per_W=dstar_cm_sqrtHz_per_W, pitch_h_um=pitch_um, pitch_v_um=pitch_um,
        detector_h_um=det, detector_v_um=det, fov_h_mrad=fov_h, fov_v_mrad=fov_v,
        display=display, observer=observer, optics_transmission=optics_transmission,
        wavelength_um=tuple(band_um), spectral_response=(1.0, 1.0),
        frame_rate_hz=frame_rate_hz, scn_tmp_K=scn_tmp_K, **kwargs,
    )
