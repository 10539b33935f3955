"""Reference component MTFs in numpy/scipy, rebuilt from plain spec dicts (no jax).

``from_spec(spec)`` returns a callable ``m(f) -> np.ndarray`` of object-space frequency
``f`` in cy/mrad (any shape; MTFs are even, evaluated at |f|). The formulas here are
written independently of :mod:`ttpjax.mtf` (which must not be imported: it pulls in jax):

* the centrally obscured aperture is computed from circle-overlap areas (autocorrelation
  of an annular pupil), not from Eq D.8a-f;
* the Keys bicubic reconstruction is the Fourier cosine transform of the kernel computed
  by adaptive quadrature (``scipy.integrate.quad``), not the closed form;
* the fiber taper is ``0.03 ** ((f/f_lim)**2)``, the boost ``1 + (g-1) sin^2(pi p f)``;
* the vibration MTF J0(2 pi a f) is ``scipy.special.j0`` (the JAX path sums its series).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import integrate, special


def _abs(f):
    return np.abs(np.asarray(f, dtype=float))


def _sinc(x):
    """sin(pi x) / (pi x), 1 at 0: np.sinc, with a math fast path for a scalar float
    (Python or numpy: the adaptive quadratures evaluate the chains one abscissa at a time)."""
    if isinstance(x, float):
        if x == 0.0:
            return 1.0
        y = math.pi * x
        return math.sin(y) / y
    return np.sinc(x)


def _gaussian(s):
    sigma = float(s["sigma_mrad"])
    return lambda f: np.exp(-2.0 * np.pi**2 * sigma**2 * _abs(f) ** 2)


def _detector(s):
    w = float(s["width_mrad"])
    return lambda f: _sinc(_abs(f) * w)


def _sample_hold(s):
    p = float(s["pitch_mrad"])
    return lambda f: _sinc(_abs(f) * p)


def _diffraction(s):
    # f0 = D/lambda: D in mm over lambda in um is 1e3 cycles per radian = cycles per mrad.
    f0 = float(s["aperture_mm"]) / float(s["wavelength_um"])

    def m(f):
        q = _abs(f) / f0
        qc = np.clip(q, 0.0, 1.0)
        val = (2.0 / np.pi) * (np.arccos(qc) - qc * np.sqrt(1.0 - qc**2))
        return np.where(q < 1.0, val, 0.0)

    return m


def _overlap(r1, r2, d):
    """Area common to two discs of radii r1, r2 whose centres are d apart (d array, or a
    scalar float: the quadrature integrands' one-abscissa path, in math)."""
    if isinstance(d, float):
        if r1 <= 0.0 or r2 <= 0.0 or not d < r1 + r2:
            return 0.0
        if d <= abs(r1 - r2):
            return math.pi * min(r1, r2) ** 2
        k = (-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2)
        root = math.sqrt(max(k, 0.0))
        return (r1**2 * math.atan2(root, d**2 + r1**2 - r2**2)
                + r2**2 * math.atan2(root, d**2 + r2**2 - r1**2) - 0.5 * root)
    d = np.asarray(d, dtype=float)
    out = np.zeros_like(d)
    if r1 <= 0.0 or r2 <= 0.0:
        return out
    inside = d <= abs(r1 - r2)
    out[inside] = np.pi * min(r1, r2) ** 2
    lens = (~inside) & (d < r1 + r2)
    dl = d[lens]
    k = (-dl + r1 + r2) * (dl + r1 - r2) * (dl - r1 + r2) * (dl + r1 + r2)
    root = np.sqrt(np.maximum(k, 0.0))  # = 2 d r sin(half-angle) for either disc
    # half-angles subtended by the common chord, by atan2 (well conditioned at tangency)
    a1 = np.arctan2(root, dl**2 + r1**2 - r2**2)
    a2 = np.arctan2(root, dl**2 + r2**2 - r1**2)
    out[lens] = r1**2 * a1 + r2**2 * a2 - 0.5 * root
    return out


def _obscured_diffraction(s):
    # Incoherent OTF = autocorrelation of the pupil / pupil area. Pupil = disc(1) - disc(eps)
    # (radius in units of D/2); a frequency f shifts the pupil by d = 2 f / f0.
    f0 = float(s["aperture_mm"]) / float(s["wavelength_um"])
    eps = float(s["obscuration"])

    def m(f):
        fa = _abs(f)
        if fa.ndim == 0:
            d = 2.0 * float(fa) / f0
            auto = _overlap(1.0, 1.0, d) - 2.0 * _overlap(1.0, eps, d) + _overlap(eps, eps, d)
            return np.float64(auto / (np.pi * (1.0 - eps**2)))
        d = (2.0 * fa / f0).ravel()
        auto = _overlap(1.0, 1.0, d) - 2.0 * _overlap(1.0, eps, d) + _overlap(eps, eps, d)
        return (auto / (np.pi * (1.0 - eps**2))).reshape(fa.shape)

    return m


def _electronic_filter(s):
    fc = float(s["cutoff_cy_mrad"])
    n = float(s["poles"])
    return lambda f: 1.0 / np.sqrt(1.0 + (_abs(f) / fc) ** (2.0 * n))


def _charge_transfer(s):
    n = float(s["transfers"])
    cte = float(s["efficiency"])
    p = float(s["pitch_mrad"])
    return lambda f: np.exp(-n * (1.0 - cte) * (1.0 - np.cos(2.0 * np.pi * p * _abs(f))))


def _pseudo_interlace(s):
    v = float(s["spacing_mrad"])
    return lambda f: np.cos(np.pi * v * _abs(f))


def _fiber_taper(s):
    flim = float(s["limit_cy_mrad"])
    return lambda f: 0.03 ** ((_abs(f) / flim) ** 2)


def _proximity_focus(s):
    beta = float(s["beta_cy_mrad"])
    gamma = float(s["gamma"])
    return lambda f: np.exp(-((_abs(f) / beta) ** gamma))


def _tabulated(s):
    xp = np.asarray(s["freq_cy_mrad"], dtype=float)
    fp = np.asarray(s["mtf"], dtype=float)
    if s.get("unity_at_zero", True) and xp[0] > 0.0:
        xp = np.concatenate([[0.0], xp])
        fp = np.concatenate([[1.0], fp])
    return lambda f: np.interp(_abs(f), xp, fp)


def _keys(x, a=-0.5):
    x = abs(x)
    if x <= 1.0:
        return (a + 2.0) * x**3 - (a + 3.0) * x**2 + 1.0
    if x < 2.0:
        return a * x**3 - 5.0 * a * x**2 + 8.0 * a * x - 4.0 * a
    return 0.0


def _keys_transform(u):
    """2 * int_0^2 k(x) cos(2 pi u x) dx, x in pixels, by QUADPACK's cosine-weighted rule."""
    w = 2.0 * np.pi * u
    total = 0.0
    for lo, hi in ((0.0, 1.0), (1.0, 2.0)):
        if w == 0.0:
            val, _ = integrate.quad(_keys, lo, hi, epsabs=1e-14, epsrel=1e-12)
        else:
            val, _ = integrate.quad(_keys, lo, hi, weight="cos", wvar=w, epsabs=1e-14)
        total += val
    return 2.0 * total


def _reconstruction(s):
    method = s["method"]
    p = float(s["pitch_mrad"])
    if method == "replicate":
        return lambda f: _sinc(_abs(f) * p)
    if method == "bilinear":
        return lambda f: _sinc(_abs(f) * p) ** 2
    if method == "bicubic":
        vec = np.vectorize(_keys_transform, otypes=[float])
        return lambda f: vec(_abs(f) * p)
    if method == "fir":
        taps = np.asarray(s["taps"], dtype=float)
        x = (np.arange(taps.size) - 0.5 * (taps.size - 1)) * p

        def m(f):
            fa = _abs(f)
            dtft = np.exp(-2j * np.pi * fa[..., None] * x) @ taps
            return dtft.real / taps.sum()

        return m
    raise ValueError(
        f"reconstruction method {method!r}: known methods are "
        "'replicate', 'bilinear', 'bicubic', 'fir'"
    )


def _boost(s):
    g = float(s["gain"])
    p = float(s["pitch_mrad"])
    return lambda f: 1.0 + (g - 1.0) * np.sin(np.pi * p * _abs(f)) ** 2


def _smear(s):
    length = float(s["rate_mrad_per_s"]) * float(s["time_s"])  # smear length, mrad
    return lambda f: _sinc(_abs(f) * length)


def _vibration(s):
    a = float(s["amplitude_mrad"])
    return lambda f: special.j0(2.0 * np.pi * a * _abs(f))


_BUILDERS = {
    "gaussian": _gaussian,
    "detector": _detector,
    "sample_hold": _sample_hold,
    "diffraction": _diffraction,
    "obscured_diffraction": _obscured_diffraction,
    "electronic_filter": _electronic_filter,
    "charge_transfer": _charge_transfer,
    "pseudo_interlace": _pseudo_interlace,
    "fiber_taper": _fiber_taper,
    "proximity_focus": _proximity_focus,
    "tabulated": _tabulated,
    "reconstruction": _reconstruction,
    "boost": _boost,
    "smear": _smear,
    "vibration": _vibration,
}

KINDS = tuple(sorted(_BUILDERS))


def from_spec(spec: dict):
    """Callable ``m(f) -> np.ndarray`` (f in cy/mrad) for a component spec dict."""
    kind = spec.get("kind")
    if kind not in _BUILDERS:
        raise ValueError(f"unknown MTF kind {kind!r}; known kinds: {', '.join(KINDS)}")
    return _BUILDERS[kind](spec)


def chain_from_specs(specs) -> callable:
    """Product of the components of a list of spec dicts (1 for an empty list)."""
    parts = [from_spec(s) for s in specs]

    def m(f):
        out = np.ones_like(np.asarray(f, dtype=float))
        for p in parts:
            out = out * p(f)
        return out

    return m
