"""Human vision: naked-eye CTF, eye MTF, pupil, integration time, cortical bandpass filter.

Sources: Appendix E (Barten CTF, Overington eye MTF, Table E-1 pupil), Eqs 4.18-4.21
(Section 4.5 fits at 5 fL), Section 8.1.2 (eye integration time), Eqs 3.8/4.21/D.22
(Barten's bandpass filter, natural logarithm: docs/model.md section 2).
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from ._numerics import safe_log
from .units import CD_M2_PER_FL, CPD_PER_CPMRAD

#: ln CTF of the eye is clipped here (CTF = e^700: invisible, without overflow).
LOG_CTF_EYE_MAX = 700.0


def log_barten_ctf(u_cpd, luminance_cd_m2, field_deg):
    """ln of Barten's naked-eye contrast threshold (Appendix E), binocular, unclipped.

    u_cpd: spatial frequency at the eye, cy/deg. luminance_cd_m2: cd/m^2.
    field_deg: square root of the picture area, degrees. Uses the squared (1 + u/3)^2
    form of Barten's field term (docs/model.md section 2). Finite (very large) at u = 0.
    """
    u = jnp.abs(jnp.asarray(u_cpd, float))
    lum = jnp.asarray(luminance_cd_m2, float)
    a = 540.0 * (1.0 + 0.7 / lum) ** -0.2 / (1.0 + 12.0 / (field_deg * (1.0 + u / 3.0) ** 2))
    b = 0.3 * (1.0 + 100.0 / lum) ** 0.15
    c = 0.06
    # ln of 1/(a u e^{-bu} sqrt(1 + c e^{bu})): u -> 0 and large u stay finite
    return -(jnp.log(a) + safe_log(u) - b * u + 0.5 * jnp.logaddexp(0.0, jnp.log(c) + b * u))


def barten_ctf(u_cpd, luminance_cd_m2, field_deg):
    """Barten's naked-eye contrast threshold (Appendix E), binocular: exp of
    :func:`log_barten_ctf`, clipped at e^700 (arguments as there)."""
    return _exp_clipped(log_barten_ctf(u_cpd, luminance_cd_m2, field_deg))


def _exp_clipped(log_ctf):
    return jnp.exp(jnp.minimum(log_ctf, LOG_CTF_EYE_MAX))


def log_ctf_barten_eye(f_eye, luminance_fL, field_deg, eyes=2):
    """ln of the Barten CTF at eye-space frequency f_eye (cy/mrad), luminance in fL.

    A monocular display (eyes == 1) raises the CTF by sqrt(2) (Appendix E).
    """
    log_ctf = log_barten_ctf(CPD_PER_CPMRAD * jnp.asarray(f_eye), CD_M2_PER_FL * luminance_fL,
                             field_deg)
    return log_ctf + (0.5 * math.log(2.0) if eyes == 1 else 0.0)


def ctf_barten_eye(f_eye, luminance_fL, field_deg, eyes=2):
    """Barten CTF at eye-space frequency f_eye (cy/mrad), luminance in fL (exp of
    :func:`log_ctf_barten_eye`, clipped at e^700)."""
    return _exp_clipped(log_ctf_barten_eye(f_eye, luminance_fL, field_deg, eyes))


def log_ctf_fit_5fl(xi, magnification):
    """ln of the eye CTF fit at 5 fL (Eqs 4.19-4.20), xi in object-space cy/mrad.

    CTF = 1/(beta xi exp(-7 xi/SMAG) sqrt(1 + 0.06 exp(7 xi/SMAG))): the bare object-space
    xi in "beta xi" is what reproduces Table 4.1's CTFeye column (docs/model.md section 2).
    """
    x = jnp.abs(jnp.asarray(xi, float))
    r = x / magnification
    beta = (0.06544 + 0.76 * r + 2.216 * r**2) * 1e5 / (19.0 + 81.5 * r + 237.0 * r**2)
    return -(jnp.log(beta) + safe_log(x) - 7.0 * r
             + 0.5 * jnp.logaddexp(0.0, jnp.log(0.06) + 7.0 * r))


def ctf_fit_5fl(xi, magnification):
    """Eye CTF fit at 5 fL used in Section 4.5 (Eqs 4.19-4.20): exp of
    :func:`log_ctf_fit_5fl`, clipped at e^700."""
    return _exp_clipped(log_ctf_fit_5fl(xi, magnification))


def pupil_diameter_mm(luminance_fL, eyes=2):
    """Pupil diameter, mm (Appendix E; Eq D.21 with 13.23, which reproduces Table E-1)."""
    bb = jnp.log10(jnp.asarray(luminance_fL, float))
    return -9.011 + 13.23 * jnp.exp(-bb / 21.082) - 0.5 * (eyes - 1)


def eye_mtf(f_eye, luminance_fL, eyes=2):
    """Eye MTF (Overington fit, Appendix E; Eqs D.15-D.20) at eye frequency f_eye, cy/mrad.

    Optics (pupil-dependent) x retina x tremor; even in f_eye. The three factors are one
    exponential, and both powers of f come from one logarithm (f = 0 gives 1).
    """
    fr = jnp.abs(jnp.asarray(f_eye, float))
    d = pupil_diameter_mm(luminance_fL, eyes)
    e0 = (0.7155 + 0.277 / jnp.sqrt(d)) ** 2
    log_fi = 3.663 - 0.04974 * d**2 * jnp.log10(d)
    log_f = safe_log(fr)  # floored: at f = 0 both powers underflow to 0
    optics = jnp.exp(e0 * (log_f + (math.log(43.69) - log_fi)))  # (43.69 f/fi)^e0
    retina = jnp.exp(1.21 * log_f)  # f^1.21
    return jnp.exp(-(optics + 0.375 * retina + 0.4441 * fr**2))


def eye_mtf_fit_5fl(f_eye):
    """Eye MTF fit at 5 fL, exp(-2.2 f_eye) (Eq 4.18 with f_eye = xi/SMAG)."""
    return jnp.exp(-2.2 * jnp.abs(jnp.asarray(f_eye, float)))


def eye_integration_time_s(luminance_fL):
    """Eye temporal integration time, s (Section 8.1.2): 0.0673 s at 5 fL."""
    return 0.0192 + 0.0625 * (jnp.asarray(luminance_fL, float) / 1.076) ** -0.17


def bandpass(ratio):
    """Barten's cortical bandpass filter B(r) = exp(-2.2 ln^2 |r|) (Eqs 3.8, 4.21, D.22)."""
    return jnp.exp(-2.2 * safe_log(jnp.abs(ratio)) ** 2)


def observer_log_ctf(observer, f_eye, luminance_fL, magnification):
    """ln of the naked-eye CTF of an :class:`~ttpjax.system.Observer` at eye frequency
    f_eye (cy/mrad), unclipped."""
    if observer.ctf_model == "barten":
        return log_ctf_barten_eye(f_eye, luminance_fL, observer.field_deg, observer.eyes)
    if observer.ctf_model == "fit-5fl":
        # A fit to one display and viewing condition: used as is, whatever `eyes` says.
        return log_ctf_fit_5fl(magnification * jnp.asarray(f_eye), magnification)
    raise ValueError(f"observer.ctf_model={observer.ctf_model!r}: use 'barten' or 'fit-5fl'")


def observer_ctf(observer, f_eye, luminance_fL, magnification):
    """Naked-eye CTF of an :class:`~ttpjax.system.Observer` at eye frequency f_eye (cy/mrad)."""
    return _exp_clipped(observer_log_ctf(observer, f_eye, luminance_fL, magnification))


def observer_mtf(observer, f_eye, luminance_fL):
    """Eye MTF of an :class:`~ttpjax.system.Observer` at eye frequency f_eye (cy/mrad)."""
    if observer.mtf_model == "appendix-e":
        return eye_mtf(f_eye, luminance_fL, observer.eyes)
    if observer.mtf_model == "fit-5fl":
        return eye_mtf_fit_5fl(f_eye)
    raise ValueError(f"observer.mtf_model={observer.mtf_model!r}: use 'appendix-e' or 'fit-5fl'")


__all__ = [
    "bandpass",
    "barten_ctf",
    "ctf_barten_eye",
    "ctf_fit_5fl",
    "eye_integration_time_s",
    "eye_mtf",
    "eye_mtf_fit_5fl",
    "log_barten_ctf",
    "log_ctf_barten_eye",
    "log_ctf_fit_5fl",
    "observer_ctf",
    "observer_log_ctf",
    "observer_mtf",
    "pupil_diameter_mm",
]
