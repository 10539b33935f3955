"""Component MTFs as callables of object-space spatial frequency (docs/model.md section 8).

Every component is an ``equinox.Module`` whose physical numbers are differentiable
leaves. ``component(f)`` takes frequency ``f`` in cy/mrad (object space, any shape, any
sign: MTFs are even, evaluated at |f|) and returns the (signed) transfer function.
``component.spec()`` returns a plain dict (``{"kind": ..., <params as floats>}``) that the
numpy reference path (:mod:`ttpjax.reference.mtf`) rebuilds independently.

Every formula has finite values and finite gradients (w.r.t. every leaf and w.r.t. f) at
f = 0, at cutoffs and beyond them (double-``where`` pattern, :mod:`ttpjax._numerics`).
Constructors validate concrete parameter values (ValueError naming the parameter, its
value and the valid range); traced values (under ``jit``/``grad``/``vmap``) are not checked.

Spec kinds and keys (all frequencies cy/mrad, angles mrad):

================================  ===================================================
kind                              keys
================================  ===================================================
``gaussian``                      ``sigma_mrad``
``detector``                      ``width_mrad``
``sample_hold``                   ``pitch_mrad``
``diffraction``                   ``wavelength_um``, ``aperture_mm``
``obscured_diffraction``          ``wavelength_um``, ``aperture_mm``, ``obscuration``
``electronic_filter``             ``cutoff_cy_mrad``, ``poles``
``charge_transfer``               ``transfers``, ``efficiency``, ``pitch_mrad``
``pseudo_interlace``              ``spacing_mrad``
``fiber_taper``                   ``limit_cy_mrad``
``proximity_focus``               ``beta_cy_mrad``, ``gamma``
``tabulated``                     ``freq_cy_mrad`` (list), ``mtf`` (list), ``unity_at_zero``
``reconstruction``                ``method``, ``pitch_mrad`` (+ ``taps`` (list) for "fir")
``boost``                         ``gain``, ``pitch_mrad``
``smear``                         ``rate_mrad_per_s``, ``time_s``
``vibration``                     ``amplitude_mrad``
================================  ===================================================
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._elementary import arccos, bessel_j0, cos_pi
from ._numerics import as_float, safe_div, safe_pow, safe_sinc
from ._numerics import concrete as _concrete

LN_003 = float(np.log(0.03))

#: Eq A-1 as printed: the 2x-interpolation kernel on the interpolated grid (see
#: :meth:`Reconstruction.eq_a1` for how it is read).
EQ_A1_TAPS = (0.011, 0.0, -0.089, 0.0, 0.58, 0.0, 0.58, 0.0, -0.089, 0.0, 0.011)

RECONSTRUCTION_METHODS = ("replicate", "bilinear", "bicubic", "fir")


def _f(x):
    return float(jnp.asarray(x))


def _as_float(x):
    """Leaf converter: a float array (float64 under x64, float32 otherwise), or None."""
    return None if x is None else as_float(x)


def _leaf(**kwargs):
    return eqx.field(converter=_as_float, **kwargs)




def _check(owner, name, value, ok, valid):
    a = _concrete(value)
    if a is not None and not bool(np.all(ok(a))):
        raise ValueError(f"{type(owner).__name__}: {name}={a.tolist()!r} is outside {valid}")


def _nonneg(owner, name, value):
    _check(owner, name, value, lambda a: a >= 0.0, "[0, inf)")


def _pos(owner, name, value):
    _check(owner, name, value, lambda a: a > 0.0, "(0, inf)")


def _concretely(value, target):
    """Whether ``value`` is concrete (not a tracer) and equal to ``target`` everywhere."""
    a = _concrete(value)
    return a is not None and bool(np.all(a == target))


def _absf(f):
    return jnp.abs(jnp.asarray(f, dtype=jnp.result_type(float)))


def _chord(x):
    """(2/pi)(acos x - x sqrt(1 - x^2)) for 0 <= x < 1, else 0 (circular-pupil OTF, E.6).

    d/dx = -(4/pi) sqrt(1 - x^2) is finite up to x = 1; the strict ``x < 1`` keeps the
    arccos/sqrt derivative singularity out of the evaluated branch.
    """
    inside = x < 1.0
    xs = jnp.where(inside, x, 0.5)
    val = (2.0 / jnp.pi) * (arccos(xs) - xs * jnp.sqrt(1.0 - xs**2))
    return jnp.where(inside, val, 0.0)


class MTF(eqx.Module):
    """Base class: an even transfer function of frequency (cy/mrad).

    ``may_exceed_one`` (class attribute or property) says whether |MTF| can be above 1
    anywhere; only chains holding such a component need the Section 4.4 peak normalisation
    search. :meth:`is_identity` says whether it is 1 at every frequency for its (concrete)
    leaf values; :func:`ttpjax.system.chain_mtf` leaves such components out.
    """

    may_exceed_one: ClassVar[bool] = False

    def __call__(self, f):
        raise NotImplementedError

    def is_identity(self) -> bool:
        """True when this MTF is 1 everywhere for its leaf values; False when unknown
        (a JAX tracer: a swept or differentiated leaf is never dropped)."""
        return False

    def spec(self) -> dict:
        raise NotImplementedError


class Gaussian(MTF):
    """Gaussian blur, exp(-2 pi^2 sigma^2 f^2); sigma_mrad is the blur-spot standard deviation.

    Used for jitter (:func:`jitter`), Gaussian display spots (:func:`display_spot`, Eq D.10)
    and Gaussian system fits (Eq 4.16). Build it from other conventions with
    :meth:`from_coefficient` (exp(-a f^2), Eq 4.16), :meth:`from_equivalent_width`
    (exp(-pi rho^2 f^2), Eq D.10 with pi restored) or :meth:`from_fwhm`.
    """

    sigma_mrad: jnp.ndarray = _leaf()

    def __check_init__(self):
        _nonneg(self, "sigma_mrad", self.sigma_mrad)

    def __call__(self, f):
        return jnp.exp(-2.0 * jnp.pi**2 * self.sigma_mrad**2 * jnp.asarray(f) ** 2)

    def is_identity(self):
        return _concretely(self.sigma_mrad, 0.0)

    @classmethod
    def from_coefficient(cls, coef_mrad2):
        """exp(-coef f^2) with coef in mrad^2 (e.g. Section 4.5: 0.07)."""
        return cls(jnp.sqrt(jnp.asarray(coef_mrad2, float) / (2.0 * jnp.pi**2)))

    @classmethod
    def from_equivalent_width(cls, width_mrad):
        """exp(-pi w^2 f^2): w = width of the rectangle of equal area (docs/model.md section 7)."""
        return cls(jnp.asarray(width_mrad, float) / jnp.sqrt(2.0 * jnp.pi))

    @classmethod
    def from_fwhm(cls, fwhm_mrad):
        """Spot given by its full width at half maximum (mrad)."""
        return cls(jnp.asarray(fwhm_mrad, float) / (2.0 * jnp.sqrt(2.0 * jnp.log(2.0))))

    def spec(self):
        return {"kind": "gaussian", "sigma_mrad": _f(self.sigma_mrad)}


def jitter(rms_mrad):
    """Gaussian line-of-sight jitter of one-axis rms ``rms_mrad`` (mrad): a :class:`Gaussian`."""
    return Gaussian(rms_mrad)


def display_spot(equivalent_width_mm, viewing_distance_cm, magnification=1.0):
    """Gaussian display spot of equivalent width (mm, Eq D.10 with pi restored), in object space.

    The spot subtends rho_eye = width / viewing distance at the eye (mrad); with
    f_eye = f / SMAG (Eq 4.2) the object-space width is rho_eye / SMAG. Returns a
    :class:`Gaussian` (exp(-pi rho^2 f^2)). Appendix D: 0.306 mm H, 0.237 mm V at 38.1 cm.
    """
    rho_eye = (
        100.0 * jnp.asarray(equivalent_width_mm, float) / jnp.asarray(viewing_distance_cm, float)
    )
    return Gaussian.from_equivalent_width(rho_eye / jnp.asarray(magnification, float))


class Detector(MTF):
    """Detector spatial integration, sinc(f w) (App E 3, Eq D.9).

    width_mrad: w = active size / focal length, mrad (fill factor: w = Dfil * pitch).
    """

    width_mrad: jnp.ndarray = _leaf()

    def __check_init__(self):
        _nonneg(self, "width_mrad", self.width_mrad)

    def __call__(self, f):
        return safe_sinc(jnp.asarray(f) * self.width_mrad)

    @classmethod
    def from_size(cls, size_um, focal_length_cm, taper_ratio=1.0):
        """From active size (um) and focal length (cm): w = 0.1 size ratio / F0 mrad (App E 3).

        taper_ratio: the fiber-optic taper reduction ratio, if any (App E 3).
        """
        return cls(0.1 * jnp.asarray(size_um, float) * taper_ratio / jnp.asarray(focal_length_cm))

    def spec(self):
        return {"kind": "detector", "width_mrad": _f(self.width_mrad)}


class SampleHold(MTF):
    """Electronic sample-and-hold, sinc(f pitch) (App E 3); pitch_mrad = detector pitch, mrad."""

    pitch_mrad: jnp.ndarray = _leaf()

    def __check_init__(self):
        _nonneg(self, "pitch_mrad", self.pitch_mrad)

    def __call__(self, f):
        return safe_sinc(_absf(f) * self.pitch_mrad)

    def spec(self):
        return {"kind": "sample_hold", "pitch_mrad": _f(self.pitch_mrad)}


class Diffraction(MTF):
    """Diffraction-limited circular aperture (App E 6, Eq E.6).

    MTF = (2/pi)(acos Q - Q sqrt(1 - Q^2)) for Q < 1, 0 beyond, with Q = lambda f / D:
    wavelength_um in um, aperture_mm in mm and f in cy/mrad (cutoff D/lambda cy/mrad).
    """

    wavelength_um: jnp.ndarray = _leaf()
    aperture_mm: jnp.ndarray = _leaf()

    def __check_init__(self):
        _pos(self, "wavelength_um", self.wavelength_um)
        _pos(self, "aperture_mm", self.aperture_mm)

    @classmethod
    def from_optics(cls, wavelength_um, focal_length_cm, f_number):
        """D = F0/F# (App E 6): focal length in cm, D = 10 F0 / F# mm."""
        return cls(wavelength_um, 10.0 * jnp.asarray(focal_length_cm, float) / f_number)

    @property
    def cutoff_cy_mrad(self):
        return self.aperture_mm / self.wavelength_um

    def __call__(self, f):
        return _chord(_absf(f) * self.wavelength_um / self.aperture_mm)

    def spec(self):
        return {
            "kind": "diffraction",
            "wavelength_um": _f(self.wavelength_um),
            "aperture_mm": _f(self.aperture_mm),
        }


class ObscuredDiffraction(MTF):
    """Centrally obscured circular aperture, incoherent MTF (Eqs D.8a-f).

    MTF = (A + B + C) / (1 - eps^2), nu = f / f0, f0 = D / lambda (Eq D.8f; D in mm,
    lambda in um, f0 in cy/mrad), eps = obscuration (diameter ratio) in [0, 1):

    * A = chord(nu) (Eq D.8b), chord(x) = (2/pi)(acos x - x sqrt(1 - x^2)), 0 for x >= 1;
    * B = eps^2 chord(nu/eps) (Eq D.8c; the print loses the square on eps);
    * C = -2 eps^2 for nu <= (1-eps)/2, 0 for nu >= (1+eps)/2 and in between (Eq D.8d)
      C = (2 eps/pi) sin(phi) + (1+eps^2) phi/pi
      - (2 (1-eps^2)/pi) atan[(1+eps)/(1-eps) tan(phi/2)] - 2 eps^2,
      phi = acos[(1 + eps^2 - 4 nu^2) / (2 eps)] (Eq D.8e, read with (2 f/f0)^2).

    The print's range limits for C ("f0 <= f <= (1+eps)/2 f0") are read as
    (1-eps)/2 f0 <= f <= (1+eps)/2 f0, which makes C continuous (phi = 0 and pi at the
    ends) and MTF(0) = 1. The reference path checks this against the autocorrelation of
    the annular pupil. eps = 0 gives :class:`Diffraction` exactly.
    """

    wavelength_um: jnp.ndarray = _leaf()
    aperture_mm: jnp.ndarray = _leaf()
    obscuration: jnp.ndarray = _leaf(default=0.0)

    def __check_init__(self):
        _pos(self, "wavelength_um", self.wavelength_um)
        _pos(self, "aperture_mm", self.aperture_mm)
        _check(self, "obscuration", self.obscuration, lambda a: (a >= 0) & (a < 1), "[0, 1)")

    @property
    def cutoff_cy_mrad(self):
        return self.aperture_mm / self.wavelength_um

    def __call__(self, f):
        nu = _absf(f) * self.wavelength_um / self.aperture_mm
        eps = self.obscuration
        e2 = eps**2
        a = _chord(nu)
        # B: only where nu < eps (so eps > 0 there); safe denominator elsewhere.
        in_b = nu < eps
        b = jnp.where(in_b, e2 * _chord(nu / jnp.where(in_b, eps, 1.0)), 0.0)
        # C: region by y = cos(phi); y >= 1 <=> nu <= (1-eps)/2, y <= -1 <=> nu >= (1+eps)/2.
        pos = eps > 0.0
        y = (1.0 + e2 - 4.0 * nu**2) / (2.0 * jnp.where(pos, eps, 1.0))
        mid = pos & (jnp.abs(y) < 1.0)
        ys = jnp.where(mid, y, 0.0)
        phi = jnp.arccos(ys)
        c_mid = (
            (2.0 / jnp.pi) * eps * jnp.sin(phi)
            + (1.0 + e2) * phi / jnp.pi
            - (2.0 / jnp.pi)
            * (1.0 - e2)
            * jnp.arctan2((1.0 + eps) * jnp.sin(phi / 2), (1.0 - eps) * jnp.cos(phi / 2))
            - 2.0 * e2
        )
        c_out = jnp.where(pos & (y <= -1.0), 0.0, -2.0 * e2)
        c = jnp.where(mid, c_mid, jnp.where(nu < 1.0, c_out, 0.0))
        return (a + b + c) / (1.0 - e2)

    def spec(self):
        return {
            "kind": "obscured_diffraction",
            "wavelength_um": _f(self.wavelength_um),
            "aperture_mm": _f(self.aperture_mm),
            "obscuration": _f(self.obscuration),
        }


class ElectronicFilter(MTF):
    """Electronic low-pass (App E 3): 1 / sqrt(1 + (f / fc)^(2 n)).

    cutoff_cy_mrad: fc, object-space cy/mrad (App E: fc = Ecut / (2 pitch), see
    :meth:`from_cutoff_fraction`). poles: n, a differentiable float (integer in hardware).
    """

    cutoff_cy_mrad: jnp.ndarray = _leaf()
    poles: jnp.ndarray = _leaf(default=1.0)

    def __check_init__(self):
        _pos(self, "cutoff_cy_mrad", self.cutoff_cy_mrad)
        _pos(self, "poles", self.poles)

    @classmethod
    def from_cutoff_fraction(cls, ecut, pitch_mrad, poles=1.0):
        """fc = Ecut / (2 pitch): Ecut = cutoff as a fraction of the half-sample frequency."""
        return cls(jnp.asarray(ecut, float) / (2.0 * jnp.asarray(pitch_mrad, float)), poles)

    def __call__(self, f):
        x = _absf(f) / self.cutoff_cy_mrad
        return 1.0 / jnp.sqrt(1.0 + safe_pow(x, 2.0 * self.poles))

    def spec(self):
        return {
            "kind": "electronic_filter",
            "cutoff_cy_mrad": _f(self.cutoff_cy_mrad),
            "poles": _f(self.poles),
        }


class ChargeTransfer(MTF):
    """CCD charge-transfer loss (App E 3, exponent lost in print).

    exp(-N (1 - CTE) (1 - cos(2 pi pitch f))): transfers = N, efficiency = CTE in [0, 1],
    pitch_mrad = detector pitch (mrad).
    """

    transfers: jnp.ndarray = _leaf()
    efficiency: jnp.ndarray = _leaf()
    pitch_mrad: jnp.ndarray = _leaf()

    def __check_init__(self):
        _nonneg(self, "transfers", self.transfers)
        _check(self, "efficiency", self.efficiency, lambda a: (a >= 0) & (a <= 1), "[0, 1]")
        _nonneg(self, "pitch_mrad", self.pitch_mrad)

    def __call__(self, f):
        c = cos_pi(2.0 * self.pitch_mrad * _absf(f))
        return jnp.exp(-self.transfers * (1.0 - self.efficiency) * (1.0 - c))

    def spec(self):
        return {
            "kind": "charge_transfer",
            "transfers": _f(self.transfers),
            "efficiency": _f(self.efficiency),
            "pitch_mrad": _f(self.pitch_mrad),
        }


class PseudoInterlace(MTF):
    """Vertical pseudo-interlace (App E 3): cos(pi V f); spacing_mrad = V, row spacing in mrad."""

    spacing_mrad: jnp.ndarray = _leaf()

    def __check_init__(self):
        _nonneg(self, "spacing_mrad", self.spacing_mrad)

    def __call__(self, f):
        return cos_pi(self.spacing_mrad * _absf(f))

    def spec(self):
        return {"kind": "pseudo_interlace", "spacing_mrad": _f(self.spacing_mrad)}


class FiberTaper(MTF):
    """Fiber-optic taper (App E 4): Gaussian with 3 % contrast at the limiting resolution.

    MTF = exp(ln(0.03) (f / f_lim)^2); limit_cy_mrad = f_lim (object space). See
    :meth:`from_fiber` for f_lim from the fiber pitch and the objective focal length.
    """

    limit_cy_mrad: jnp.ndarray = _leaf()

    def __check_init__(self):
        _pos(self, "limit_cy_mrad", self.limit_cy_mrad)

    @classmethod
    def from_fiber(cls, pitch_um, focal_length_cm):
        """f_lim = 6 F0 / pitch cy/mrad (pitch at the taper input in um, F0 in cm).

        Limiting resolution 600/pitch cy/mm (Schott); 1 mrad is F0/100 mm at the focal
        plane, so f_lim = (600/pitch)(F0/100) = 6 F0/pitch. This is App E 4's
        Coef = 10000 pitch^2 ln(.03) / (600 F0)^2 = ln(.03) / f_lim^2 with the MTF
        exp(+Coef f^2) (the print's exp(-Coef f^2) has the sign of the negative Coef lost).
        """
        return cls(6.0 * jnp.asarray(focal_length_cm, float) / jnp.asarray(pitch_um, float))

    def __call__(self, f):
        return jnp.exp(LN_003 * (_absf(f) / self.limit_cy_mrad) ** 2)

    def spec(self):
        return {"kind": "fiber_taper", "limit_cy_mrad": _f(self.limit_cy_mrad)}


class ProximityFocus(MTF):
    """Electron proximity focus, super-Gaussian exp(-(f / beta)^gamma) (Eq D.2).

    beta_cy_mrad: beta in object-space cy/mrad ("cycles per milliradian of angle measured
    from the sensor", App D); the defaults are the report's fit, beta = 25.5, gamma = 1.64,
    for its 1250 mm focal-length sensor (20.4 cy/mm at the photocathode). For another
    focal length use :meth:`from_image_plane` with beta in cy/mm at the tube.
    """

    beta_cy_mrad: jnp.ndarray = _leaf(default=25.5)
    gamma: jnp.ndarray = _leaf(default=1.64)

    def __check_init__(self):
        _pos(self, "beta_cy_mrad", self.beta_cy_mrad)
        _pos(self, "gamma", self.gamma)

    @classmethod
    def from_image_plane(cls, beta_cy_mm, gamma, focal_length_mm):
        """beta given at the focal plane (cy/mm): beta_obj = beta_mm * focal_length_mm / 1000."""
        return cls(jnp.asarray(beta_cy_mm, float) * jnp.asarray(focal_length_mm) / 1000.0, gamma)

    def __call__(self, f):
        return jnp.exp(-safe_pow(_absf(f) / self.beta_cy_mrad, self.gamma))

    def spec(self):
        return {
            "kind": "proximity_focus",
            "beta_cy_mrad": _f(self.beta_cy_mrad),
            "gamma": _f(self.gamma),
        }


class Tabulated(MTF):
    """Measured MTF table (e.g. Table A1), linearly interpolated; leaves are the arrays.

    (A measured table may hold values above 1: ``may_exceed_one``.)

    freq_cy_mrad: increasing frequencies (cy/mrad, object space; convert eye-space tables
    with f = SMAG f_eye). mtf: values there. Beyond the table the last value is held.
    Below the first frequency: if unity_at_zero (static, default) and the table does not
    start at 0, the MTF goes linearly to 1 at f = 0; otherwise the first value is held.
    """

    freq_cy_mrad: jnp.ndarray = _leaf()
    mtf: jnp.ndarray = _leaf()
    unity_at_zero: bool = eqx.field(static=True, default=True)

    @property
    def may_exceed_one(self):  # interpolation and the ramp to 1 stay within the table
        y = _concrete(self.mtf)
        return y is None or bool(np.max(np.abs(y)) > 1.0)

    def __check_init__(self):
        x, y = _concrete(self.freq_cy_mrad), _concrete(self.mtf)
        if x is not None:
            if x.ndim != 1 or x.size < 1:
                raise ValueError(f"Tabulated: freq_cy_mrad must be a non-empty 1-D list, got {x}")
            _nonneg(self, "freq_cy_mrad", x)
            _check(self, "freq_cy_mrad", x, lambda a: np.all(np.diff(a) > 0), "increasing order")
        if x is not None and y is not None and y.shape != x.shape:
            raise ValueError(f"Tabulated: mtf has shape {y.shape}, freq_cy_mrad {x.shape}")

    def __call__(self, f):
        fa = _absf(f)
        xp, fp = self.freq_cy_mrad, self.mtf
        n = xp.shape[0]
        if n == 1:
            out = jnp.broadcast_to(fp[0], fa.shape)
        else:
            # segment index by counting nodes <= f (small tables; no sort/search primitives)
            above = fa[..., None] >= xp.reshape((1,) * fa.ndim + (n,))
            i = jnp.clip(jnp.sum(above, axis=-1) - 1, 0, n - 2)
            # one division per table segment, not one per frequency
            inv_dx = 1.0 / (xp[1:] - xp[:-1])
            x0, y0, y1 = xp[i], fp[i], fp[i + 1]
            t = jnp.clip((fa - x0) * inv_dx[i], 0.0, 1.0)  # clip: hold the end values
            out = y0 + t * (y1 - y0)
        if self.unity_at_zero:
            below = fa < xp[0]
            ramp = 1.0 + (fp[0] - 1.0) * safe_div(1.0, xp[0], 0.0) * fa
            out = jnp.where(below, ramp, out)
        return out

    def spec(self):
        return {
            "kind": "tabulated",
            "freq_cy_mrad": [float(v) for v in np.asarray(self.freq_cy_mrad)],
            "mtf": [float(v) for v in np.asarray(self.mtf)],
            "unity_at_zero": bool(self.unity_at_zero),
        }


def _fir_response(taps, u):
    """sum_k t_k cos(2 pi u x_k), x_k = k - (N-1)/2, with one cosine per frequency.

    cos is even, so taps k and N-1-k share cos(2 pi u |x_k|) (any taps, symmetric or not);
    the |x_k| are j + 1/2 (N even) or j (N odd), and cos((m + 2) theta) =
    2 cos(2 theta) cos(m theta) - cos((m - 2) theta), theta = pi u, gives them all from
    cos(theta) (error a few ulp for the short kernels of display interpolation).
    """
    n = taps.shape[0]
    half = n // 2
    folded = taps[n - half:] + taps[:half][::-1]  # pairs by |x_k|, nearest the centre first
    if n % 2:  # |x| = 0 (the centre tap), 1, 2, ...: cos(0), cos(2 theta), ...
        out = taps[half] * jnp.ones_like(u)
        c2 = cos_pi(2.0 * u)
        prev, cur = jnp.ones_like(u), c2
    else:  # |x| = 1/2, 3/2, ...: cos(theta), cos(3 theta), ...
        out = jnp.zeros_like(u)
        cur = cos_pi(u)
        c2, prev = 2.0 * cur**2 - 1.0, cur
    for j in range(half):
        out = out + folded[j] * cur
        prev, cur = cur, 2.0 * c2 * cur - prev
    return out


class Reconstruction(MTF):
    """Display reconstruction (interpolation) of samples at pitch_mrad (App A, Table A3).

    method (static), with u = f * pitch_mrad:

    * "replicate": pixel replication, sinc(u) (first zero at f = 1/pitch);
    * "bilinear": linear interpolation (triangle kernel), sinc(u)^2;
    * "bicubic": Keys cubic convolution, a = -0.5 (MATLAB ``imresize`` bicubic). Its
      continuous Fourier transform (derived with sympy, checked by quadrature in the
      reference path) is sinc(u)^3 (3 sinc(u) - 2 cos(pi u)); near u = 0 the grad-safe
      sinc supplies the Taylor branch (series 1 - w^4/80 + ..., w = 2 pi u);
    * "fir": a symmetric FIR kernel ``taps`` (leaf array) whose taps are pitch_mrad apart:
      H(f) = sum_k t_k cos(2 pi f x_k) / sum_k t_k, x_k = (k - (N-1)/2) pitch_mrad,
      normalised to 1 at f = 0. For Eq A-1 use :meth:`eq_a1`.
    """

    pitch_mrad: jnp.ndarray = _leaf()
    method: str = eqx.field(static=True, default="replicate")

    @property
    def may_exceed_one(self):
        """Only an FIR kernel with negative taps can overshoot 1 (with taps >= 0,
        |sum t_k cos| <= sum t_k); taps that are traced count as possibly negative."""
        if self.method != "fir":
            return False
        taps = _concrete(self.taps)
        return taps is None or bool(np.any(taps < 0.0))

    taps: jnp.ndarray | None = _leaf(default=None)

    def __check_init__(self):
        if self.method not in RECONSTRUCTION_METHODS:
            raise ValueError(
                f"Reconstruction: method={self.method!r} is not one of {RECONSTRUCTION_METHODS}"
            )
        _pos(self, "pitch_mrad", self.pitch_mrad)
        if self.method == "fir":
            if self.taps is None:
                raise ValueError("Reconstruction: method='fir' needs taps")
            t = _concrete(self.taps)
            if t is not None:
                if t.ndim != 1 or t.size < 1:
                    raise ValueError(f"Reconstruction: taps must be a 1-D list, got {t}")
                if not np.allclose(t, t[::-1]):
                    raise ValueError(f"Reconstruction: taps={t.tolist()} are not symmetric")
                if t.sum() == 0.0:
                    raise ValueError("Reconstruction: taps sum to 0 (no DC response)")

    @classmethod
    def eq_a1(cls, sample_pitch_mrad):
        """Eq A-1 display interpolation (2x zoom) of samples at ``sample_pitch_mrad``.

        Read as a 2x interpolator on the zoomed grid (taps sample_pitch/2 apart): the
        nonzero taps sit at +-1/2, +-3/2, +-5/2 sample pitches and make the new in-between
        pixels, .58 (x0 + x1) - .089 (x-1 + x2) + .011 (x-2 + x3); the original pixels are
        kept, which is a unit centre tap (printed as 0: as printed, on a zero-stuffed grid
        the kernel would blank every original pixel). The result is 1 at f = 0, 1/2 at the
        half-sample frequency 1/(2 pitch) ("a good filter at the half-sample rate") and
        -0.002 at the sample frequency. The zoomed pixels are then shown by a separate
        "replicate" stage at their own pitch (Table A3).
        """
        taps = list(EQ_A1_TAPS)
        taps[len(taps) // 2] = 1.0
        return cls(0.5 * jnp.asarray(sample_pitch_mrad, float), "fir", taps)

    def __call__(self, f):
        u = _absf(f) * self.pitch_mrad
        if self.method == "replicate":
            return safe_sinc(u)
        if self.method == "bilinear":
            return safe_sinc(u) ** 2
        if self.method == "bicubic":
            s = safe_sinc(u)
            return s**3 * (3.0 * s - 2.0 * cos_pi(u))
        return _fir_response(self.taps, u) * (1.0 / jnp.sum(self.taps))

    def spec(self):
        out = {"kind": "reconstruction", "method": self.method, "pitch_mrad": _f(self.pitch_mrad)}
        if self.method == "fir":
            out["taps"] = [float(v) for v in np.asarray(self.taps)]
        return out


class Boost(MTF):
    """High-frequency boost (project definition; the report gives none, App B shows up to 8x).

    (``may_exceed_one``: its gain is above 1 between 0 and twice the half-sample rate.)

    H = 1 + (g - 1)(1 - cos(2 pi p f)) / 2: the 3-tap symmetric sharpening FIR
    [-(g-1)/4, 1 + (g-1)/2, -(g-1)/4] at pitch p (pitch_mrad). gain g >= 1 (leaf): identity
    at g = 1 and gain g at the half-sample frequency 1/(2p). Applied after detection to
    signal and noise alike. The peak normalisation of Section 4.4 (dividing the chain by
    its peak when the boost lifts it above 1) is done by the core (:mod:`ttpjax.ctf`),
    not here.
    """

    may_exceed_one: ClassVar[bool] = True
    gain: jnp.ndarray = _leaf()
    pitch_mrad: jnp.ndarray = _leaf()

    def __check_init__(self):
        _check(self, "gain", self.gain, lambda a: a >= 1.0, "[1, inf)")
        _nonneg(self, "pitch_mrad", self.pitch_mrad)

    def __call__(self, f):
        c = cos_pi(2.0 * self.pitch_mrad * _absf(f))
        return 1.0 + (self.gain - 1.0) * (1.0 - c) / 2.0

    def is_identity(self):
        return _concretely(self.gain, 1.0)

    def spec(self):
        return {"kind": "boost", "gain": _f(self.gain), "pitch_mrad": _f(self.pitch_mrad)}


class Smear(MTF):
    """Linear image motion during the integration time, sinc(v t f) (Holst; Wolfe & Zissis).

    A line of sight moving at a constant angular rate v (``rate_mrad_per_s``, mrad/s)
    while the detector integrates for t (``time_s``, s) spreads a point into a rect of
    length v t mrad, whose transfer function is sinc(v t f) = sin(pi v t f)/(pi v t f)
    (G. C. Holst, *Electro-Optical Imaging System Performance*, "motion" MTFs; The
    Infrared Handbook, Wolfe & Zissis eds., image motion). One component per axis, with
    that axis's rate. Like :class:`Detector` it is signed: beyond its first zero
    f = 1/(v t) it is negative (phase reversal), |MTF| <= 1, and the core reads it in
    magnitude. Identity when the rate is 0.
    """

    rate_mrad_per_s: jnp.ndarray = _leaf()
    time_s: jnp.ndarray = _leaf()

    def __check_init__(self):
        _nonneg(self, "rate_mrad_per_s", self.rate_mrad_per_s)
        _nonneg(self, "time_s", self.time_s)

    @property
    def length_mrad(self):
        """Smear length v t, mrad."""
        return self.rate_mrad_per_s * self.time_s

    def __call__(self, f):
        return safe_sinc(_absf(f) * self.length_mrad)

    def is_identity(self):
        return _concretely(self.rate_mrad_per_s, 0.0) or _concretely(self.time_s, 0.0)

    def spec(self):
        return {"kind": "smear", "rate_mrad_per_s": _f(self.rate_mrad_per_s),
                "time_s": _f(self.time_s)}


class Vibration(MTF):
    """Sinusoidal line-of-sight vibration, J0(2 pi a f) (Holst; Wolfe & Zissis).

    A vibration of amplitude a (``amplitude_mrad``, zero-to-peak, mrad) at a frequency
    high compared with 1/(integration time) spreads a point over the arcsine distribution
    of the sinusoid's positions, whose transfer function is the Bessel function
    J0(2 pi a f) (Holst, *Electro-Optical Imaging System Performance*, sinusoidal-vibration
    MTF; The Infrared Handbook, Wolfe & Zissis eds.). One component per axis. Signed, like
    :class:`Smear`: its first zero is at 2 pi a f = 2.4048, |MTF| <= 1. J0 is
    :func:`ttpjax._elementary.bessel_j0` (derivative -J1). Identity at a = 0.
    """

    amplitude_mrad: jnp.ndarray = _leaf()

    def __check_init__(self):
        _nonneg(self, "amplitude_mrad", self.amplitude_mrad)

    def __call__(self, f):
        return bessel_j0(2.0 * jnp.pi * self.amplitude_mrad * _absf(f))

    def is_identity(self):
        return _concretely(self.amplitude_mrad, 0.0)

    def spec(self):
        return {"kind": "vibration", "amplitude_mrad": _f(self.amplitude_mrad)}


KINDS = {
    "gaussian": Gaussian,
    "detector": Detector,
    "sample_hold": SampleHold,
    "diffraction": Diffraction,
    "obscured_diffraction": ObscuredDiffraction,
    "electronic_filter": ElectronicFilter,
    "charge_transfer": ChargeTransfer,
    "pseudo_interlace": PseudoInterlace,
    "fiber_taper": FiberTaper,
    "proximity_focus": ProximityFocus,
    "tabulated": Tabulated,
    "reconstruction": Reconstruction,
    "boost": Boost,
    "smear": Smear,
    "vibration": Vibration,
}


def from_spec(spec: dict) -> MTF:
    """Rebuild a JAX component from its ``spec()`` dict (the spec keys are the field names)."""
    kind = spec.get("kind")
    if kind not in KINDS:
        raise ValueError(f"unknown MTF kind {kind!r}; known kinds: {', '.join(sorted(KINDS))}")
    return KINDS[kind](**{k: v for k, v in spec.items() if k != "kind"})
