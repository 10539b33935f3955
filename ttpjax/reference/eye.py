"""Human-vision pieces of the reference path, in plain numpy (no jax; docs/model.md section 2).

Units: eye-space spatial frequency ``f_eye`` in cy/mrad (object-space frequency divided by
the angular magnification SMAG, Eq 4.2); Barten's frequency ``u`` in cy/deg; luminance
``L_fL`` in foot-lamberts (Barten's formula itself takes cd/m^2, 1 fL = 3.426 cd/m^2);
field of view ``field_deg`` = square root of the picture area, degrees.

Every function accepts scalars or numpy arrays and returns numpy values (float for scalars).
"""

from __future__ import annotations

import math

import numpy as np

CPD_PER_CPMRAD = 17.453292519943295  # 1 cy/mrad = 1000 pi / 180 cy/deg
CD_M2_PER_FL = 3.426  # cd/m^2 per fL (docs/model.md section 1)

__all__ = [
    "CPD_PER_CPMRAD",
    "CD_M2_PER_FL",
    "barten_ctf",
    "fit5fl_ctf",
    "ctf_eye",
    "pupil_diameter_mm",
    "eye_mtf",
    "make_eye_mtf",
    "eye_integration_time_s",
    "bandpass",
]


def barten_ctf(u_cpd, L_cd_m2, w_deg):
    """Barten's naked-eye sine-wave CTF (Appendix E 2), binocular.

    CTF(u) = 1 / (a u exp(-b u) sqrt(1 + c exp(b u))), with
    a = 540 (1 + 0.7/L)^-0.2 / (1 + 12 / (w (1 + u/3)^2))   -- the *squared* (1 + u/3) form,
    b = 0.3 (1 + 100/L)^0.15, c = 0.06.

    u_cpd: spatial frequency at the eye, cy/deg. L_cd_m2: display luminance, cd/m^2.
    w_deg: square root of the picture area, degrees. Returns the threshold contrast
    (dimensionless); infinite at u = 0.
    """
    u = np.abs(np.asarray(u_cpd, dtype=float))
    L = float(L_cd_m2)
    a = 540.0 * (1.0 + 0.7 / L) ** -0.2 / (1.0 + 12.0 / (w_deg * (1.0 + u / 3.0) ** 2))
    b = 0.3 * (1.0 + 100.0 / L) ** 0.15
    c = 0.06
    with np.errstate(divide="ignore", over="ignore"):
        out = 1.0 / (a * u * np.exp(-b * u) * np.sqrt(1.0 + c * np.exp(b * u)))
    return out[()] if out.ndim == 0 else out


def fit5fl_ctf(f_eye_cpmrad, magnification):
    """The 5 fL CTF fit of Section 4.5 (Eqs 4.19-4.20), as a function of eye-space frequency.

    With object-space xi = SMAG f_eye:
    CTF = 1 / (beta xi exp(-7 f_eye) sqrt(1 + 0.06 exp(7 f_eye))),
    beta = (0.06544 + 0.76 f_eye + 2.216 f_eye^2) 1e5 / (19 + 81.5 f_eye + 237 f_eye^2).
    The bare (object-space) xi in "beta xi" is as printed; it reproduces Table 4.1's CTFeye
    column. Luminance and field are implicit (5 fL); no monocular factor is applied.
    """
    fe = np.abs(np.asarray(f_eye_cpmrad, dtype=float))
    xi = magnification * fe
    beta = (0.06544 + 0.76 * fe + 2.216 * fe**2) * 1e5 / (19.0 + 81.5 * fe + 237.0 * fe**2)
    with np.errstate(divide="ignore", over="ignore"):
        out = 1.0 / (beta * xi * np.exp(-7.0 * fe) * np.sqrt(1.0 + 0.06 * np.exp(7.0 * fe)))
    return out[()] if out.ndim == 0 else out


def ctf_eye(f_eye_cpmrad, L_fL, field_deg=10.0, eyes=2, model="barten", magnification=1.0):
    """Naked-eye CTF at eye-space frequency f_eye (cy/mrad) (contract item 1).

    model "barten": Appendix E with u = 17.4533 f_eye cy/deg, L = 3.426 L_fL cd/m^2,
    w = field_deg, multiplied by sqrt(2) for a monocular display (eyes == 1).
    model "fit-5fl": Eqs 4.19-4.20 with object-space xi = magnification * f_eye
    (L_fL, field_deg and eyes are not used).
    """
    if model == "barten":
        out = barten_ctf(CPD_PER_CPMRAD * np.asarray(f_eye_cpmrad, dtype=float),
                         CD_M2_PER_FL * L_fL, field_deg)
        if int(eyes) == 1:
            out = out * math.sqrt(2.0)
        return out
    if model == "fit-5fl":
        return fit5fl_ctf(f_eye_cpmrad, magnification)
    raise ValueError(f"unknown eye CTF model {model!r}")


def pupil_diameter_mm(L_fL, eyes=2):
    """Pupil diameter, mm (Appendix E 1; Eq D.21 with 13.23, which reproduces Table E-1).

    D = -9.011 + 13.23 exp(-log10(L_fL) / 21.082) - 0.5 (eyes - 1); Table E-1 is eyes = 1.
    """
    bb = np.log10(np.asarray(L_fL, dtype=float))
    out = -9.011 + 13.23 * np.exp(-bb / 21.082) - 0.5 * (int(eyes) - 1)
    return out[()] if np.ndim(out) == 0 else out


def make_eye_mtf(L_fL, eyes=2, model="appendix-e"):
    """Return a fast callable f_eye (cy/mrad, any sign) -> eye MTF, constants precomputed.

    "appendix-e" (Appendix E 1, Eqs D.15-D.21): with D the pupil diameter (mm),
    e0 = (0.7155 + 0.277/sqrt(D))^2, fi = exp(3.663 - 0.04974 D^2 log10 D),
    MTF(fr) = exp(-(43.69 fr / fi)^e0) exp(-0.375 fr^1.21) exp(-0.4441 fr^2).
    "fit-5fl" (Eq 4.18): exp(-2.2 f_eye).
    """
    if model == "fit-5fl":
        def mtf(f_eye):
            return np.exp(-2.2 * np.abs(f_eye))
        return mtf
    if model == "appendix-e":
        d = float(pupil_diameter_mm(L_fL, eyes))
        e0 = (0.7155 + 0.277 / math.sqrt(d)) ** 2
        fi = math.exp(3.663 - 0.04974 * d * d * math.log10(d))
        k = 43.69 / fi

        def mtf(f_eye):
            fr = np.abs(f_eye)
            return np.exp(-((k * fr) ** e0) - 0.375 * fr**1.21 - 0.4441 * fr * fr)
        return mtf
    raise ValueError(f"unknown eye MTF model {model!r}")


def eye_mtf(f_eye_cpmrad, L_fL, eyes=2, model="appendix-e"):
    """Eye MTF at eye-space frequency f_eye, cy/mrad (contract item 2; see make_eye_mtf)."""
    out = make_eye_mtf(L_fL, eyes, model)(np.asarray(f_eye_cpmrad, dtype=float))
    return out[()] if np.ndim(out) == 0 else out


def eye_integration_time_s(L_fL):
    """Eye temporal integration time, s (Section 8.1.2): 0.0192 + 0.0625 (L/1.076)^-0.17."""
    return 0.0192 + 0.0625 * (np.asarray(L_fL, dtype=float) / 1.076) ** -0.17


def bandpass(r):
    """Barten's visual-cortex bandpass filter B(r) = exp(-2.2 ln^2 |r|) (Eqs 3.8, 4.21, D.22).

    r = xi'/xi, the ratio of the noise frequency to the grating frequency; natural log.
    B(0) = 0.
    """
    r = np.abs(np.asarray(r, dtype=float))
    with np.errstate(divide="ignore"):
        lr = np.log(r)
    out = np.exp(-2.2 * lr * lr)
    return out[()] if out.ndim == 0 else out
