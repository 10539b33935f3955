"""Independent numpy/scipy reference path of the TTP model core (docs/architecture.md).

It implements exactly the numbered equations of the JAX/reference contract
(docs/architecture.md, "The equations both paths implement"), rebuilt from the plain spec
dicts, and shares no discretisation with the JAX path:

* every frequency integral is an adaptive ``scipy.integrate.quad``; bandpass-filtered noise
  bandwidths are integrated in the log-frequency variable t = ln(xi'/xi), where Barten's
  filter B = exp(-2.2 t^2) is a Gaussian;
* every band edge (CTF_sys = C_TGT) is a ``scipy.optimize.brentq`` root of
  ln C - ln CTF_sys(xi), bracketed by a coarse log-frequency scan;
* the peak of the MTF chain (Section 4.4 normalisation) is a scan refined by a bounded
  ``scipy.optimize.minimize_scalar``.

Units (docs/model.md section 1): object-space spatial frequency xi, eta in cy/mrad; eye-space
frequency xi / SMAG; luminance in fL; range in km; target size in m (size/range in mrad);
noise densities in s mrad^2 (noise power spectral density over signal squared, two-sided).

No jax (nor equinox, optimistix, jaxopt) is imported here, directly or indirectly: this
package only imports numpy, scipy and its own sibling modules (``.eye``, ``.mtf``).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.integrate import IntegrationWarning, quad, quad_vec
from scipy.optimize import brentq, minimize_scalar
from scipy.special import expit

from .eye import ctf_eye, make_eye_mtf
from .mtf import from_spec

__all__ = [
    "ALPHA",
    "ReferenceSystem",
    "ttpf",
    "chance_correct",
    "contrast_at_range",
    "performance",
    "range_at_probability",
    "report_4_5_spec",
]

ALPHA = 169.6  # noise-to-eye calibration, sqrt(Hz) (Section 4.6)

# Scan grid for band edges: eye-space 1e-5 .. 10 cy/mrad (times SMAG in object space).
# The low end is below 1e-3 on purpose: Barten's CTF is only ~0.23 at 1e-3 cy/mrad, so
# targets with C_TGT > 0.23 have their lower band edge below 1e-3. A band still open at an
# end of the grid is followed outwards (factors of 10 down, 2 up) and solved there.
SCAN_EYE_MIN = 1e-5
SCAN_EYE_MAX = 10.0
SCAN_POINTS = 301

_T_HALF = 5.0  # |ln(xi'/xi)| range of bandpassed integrals: B^2 e^t < 1e-45 beyond it
_T_POINTS = (-2.0, -0.7, 0.7, 2.0)  # break points in t: B^2 has its bulk in |t| < 1
_EPSREL = 1e-9  # relative tolerance of noise-bandwidth integrals
_EPSABS_T = 1e-14  # absolute tolerance of the normalised (t-variable) noise integrals
_EPSREL_METRIC = 1e-7  # TTP and SRR integrals
_LN_CTF_BEYOND_CUTOFF = 1e3  # ln CTF_sys stand-in past an optics cutoff (C <= 1: ln C <= 0)

# Set to a callable spec -> MTF callable to override ``ttpjax.reference.mtf.from_spec``
# (tests use it for a Gaussian-only fallback).
_MTF_FACTORY = None


def _mtf_factory():
    if _MTF_FACTORY is not None:
        return _MTF_FACTORY
    return from_spec


def _quad(func, a, b, **kw):
    """scipy quad; on an IntegrationWarning retry with a larger subdivision limit, and
    re-emit the warning only if that fails too."""
    kw.setdefault("limit", 200)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", IntegrationWarning)
        val, err = quad(func, a, b, **kw)
    if any(issubclass(w.category, IntegrationWarning) for w in caught):
        kw["limit"] = 2000
        with warnings.catch_warnings(record=True) as caught2:
            warnings.simplefilter("always", IntegrationWarning)
            val, err = quad(func, a, b, **kw)
        for w in caught2:
            if issubclass(w.category, IntegrationWarning):
                warnings.warn(f"reference quad on [{a}, {b}]: {w.message}", IntegrationWarning,
                              stacklevel=3)
                break
    return val


class _Chain:
    """Product of component MTFs at |f| (f in cy/mrad); 1 for an empty chain."""

    def __init__(self, components):
        self.components = list(components)

    def __call__(self, f):
        f = np.abs(f)
        out = 1.0
        for c in self.components:
            out = out * c(f)
        if np.ndim(f) and np.ndim(out) == 0:
            out = np.full(np.shape(f), float(out))
        return out

    def scalar(self, x):
        """Fast path for a Python float (used inside quad integrands)."""
        x = abs(x)
        out = 1.0
        for c in self.components:
            out *= float(c(x))
        return out


def _sign_change_roots(func, a, b, n=4001):
    """Zeros of a signed function on [a, b] (sign changes on an n-point grid, brentq)."""
    x = np.linspace(a, b, n)
    v = np.asarray(func(x), dtype=float)
    roots = []
    for i in np.nonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0)[0]:
        roots.append(brentq(lambda z: float(func(np.asarray(z))), x[i], x[i + 1],
                            xtol=1e-14, rtol=4 * np.finfo(float).eps))
    # Exact zeros: keep only where a run of zeros starts (e.g. an optics cutoff, beyond
    # which the MTF is identically 0), not every node of the run.
    roots += [float(x[i]) for i in np.nonzero(v == 0.0)[0] if 0 < i < n - 1 and v[i - 1] != 0.0]
    return sorted(roots)


class ReferenceSystem:
    """One design, rebuilt from the system spec dict of docs/architecture.md.

    spec keys: h_pre, h_post, v_pre, v_post (lists of component spec dicts), noise (list of
    {"density": s mrad^2, "h_filters": [...], "v_filters": [...]}), luminance_fL, glare_fL,
    magnification (SMAG), contrast_gain (kappa), sample_pitch_h_mrad / sample_pitch_v_mrad
    (mrad or None), observer {"field_deg", "eyes", "ctf_model", "mtf_model"}.

    Per-system quantities (peak gain, the non-bandpassed noise bandwidths, SRR, the scan of
    the noise term on the band-edge grid, and every bandpassed QH/QV already evaluated) are
    cached in the object.
    """

    def __init__(self, spec: dict, mtf_factory=None):
        self.spec = spec
        fac = mtf_factory or _mtf_factory()

        def chain(lst):
            return _Chain([fac(c) for c in (lst or [])])

        self.h_pre = chain(spec.get("h_pre"))
        self.h_post = chain(spec.get("h_post"))
        self.v_pre = chain(spec.get("v_pre"))
        self.v_post = chain(spec.get("v_post"))
        self.noise = [
            (float(n["density"]), chain(n.get("h_filters")), chain(n.get("v_filters")))
            for n in (spec.get("noise") or [])
        ]
        self.luminance_fL = float(spec["luminance_fL"])
        self.glare_fL = float(spec.get("glare_fL") or 0.0)
        self.magnification = float(spec.get("magnification", 1.0))
        cg = spec.get("contrast_gain")
        self.contrast_gain = 1.0 if cg is None else float(cg)
        ph, pv = spec.get("sample_pitch_h_mrad"), spec.get("sample_pitch_v_mrad")
        self.sample_pitch_h_mrad = None if ph is None else float(ph)
        self.sample_pitch_v_mrad = None if pv is None else float(pv)
        obs = spec.get("observer") or {}
        self.field_deg = float(obs.get("field_deg", 10.0))
        self.eyes = int(obs.get("eyes", 2))
        self.ctf_model = obs.get("ctf_model", "barten")
        self.mtf_model = obs.get("mtf_model", "appendix-e")
        L, Lg = self.luminance_fL, self.glare_fL
        self.m_dsp = (L - Lg) / (L + Lg)  # Eq 4.12
        self._eye_fe = make_eye_mtf(L, self.eyes, self.mtf_model)
        M = self.magnification
        self.scan_grid = M * np.geomspace(SCAN_EYE_MIN, SCAN_EYE_MAX, SCAN_POINTS)
        self._gain = None
        self._srr = {}
        self._plain = {}  # (direction, k) -> non-bandpassed bandwidth
        self._noise_memo = {"h": {}, "v": {}}  # xi -> alpha^2 sum_k n_k QH_k QV_k
        self._scan = {}
        self._bands_memo = {}

    # ----------------------------------------------------------------- building blocks
    def eye_mtf(self, f):
        """Eye MTF at object-space frequency f (cy/mrad): Heye(f / SMAG) (contract item 2)."""
        return self._eye_fe(np.abs(np.asarray(f, dtype=float)) / self.magnification)

    def naked_eye_ctf(self, f):
        """Naked-eye CTF at object-space frequency f: CTF(f / SMAG) (contract item 1)."""
        return ctf_eye(np.asarray(f, dtype=float) / self.magnification, self.luminance_fL,
                       self.field_deg, self.eyes, self.ctf_model, self.magnification)

    def mtf_sys_h(self, xi):
        """Un-normalised horizontal signal MTF Hsys = prod(h_pre) prod(h_post) (signed)."""
        xi = np.asarray(xi, dtype=float)
        return self.h_pre(xi) * self.h_post(xi)

    def mtf_sys_v(self, eta):
        """Un-normalised vertical signal MTF Vsys = prod(v_pre) prod(v_post) (signed)."""
        eta = np.asarray(eta, dtype=float)
        return self.v_pre(eta) * self.v_post(eta)

    def _chains(self, d):
        return (self.h_pre, self.h_post) if d == "h" else (self.v_pre, self.v_post)

    @staticmethod
    def _peak(pre, post, fmax):
        """max(1, max_f |pre(f) post(f)|) on [0, fmax]: scan, then bounded refinement."""
        f = np.unique(np.concatenate([np.linspace(0.0, fmax, 4001),
                                      np.geomspace(fmax * 1e-5, fmax, 801)]))
        v = np.abs(np.asarray(pre(f) * post(f), dtype=float))
        i = int(np.argmax(v))
        best = float(v[i])
        lo, hi = f[max(i - 1, 0)], f[min(i + 1, f.size - 1)]
        if hi > lo:
            res = minimize_scalar(lambda x: -abs(pre.scalar(x) * post.scalar(x)),
                                  bounds=(lo, hi), method="bounded",
                                  options={"xatol": 1e-10 * max(hi, 1e-300)})
            best = max(best, -float(res.fun))
        return max(1.0, best)

    def peak_gain(self):
        """g = 1 / (p_H p_V), p_X = max(1, max_f |prod(pre_X) prod(post_X)|) (contract item 3;
        Section 4.4). The max is searched over object-space 0 .. 10 SMAG cy/mrad (eye-space
        0 .. 10 cy/mrad, the band-edge scan range)."""
        if self._gain is None:
            fmax = SCAN_EYE_MAX * self.magnification
            p_h = self._peak(self.h_pre, self.h_post, fmax)
            p_v = self._peak(self.v_pre, self.v_post, fmax)
            self._gain = (1.0 / (p_h * p_v), p_h, p_v)
        return self._gain[0]

    # ----------------------------------------------------------------- noise bandwidths
    def _filt(self, d, k):
        """Noise filter of source k along direction d ('h' or 'v'), eye included: scalar fn."""
        _, hf, vf = self.noise[k]
        ch = hf if d == "h" else vf
        eye = self._eye_fe
        inv_m = 1.0 / self.magnification

        def filt(x):
            return ch.scalar(x) * float(eye(abs(x) * inv_m))
        return filt

    def _bandpassed(self, d, k, f):
        """2 int_0^inf [B(x/f) filt(x)]^2 dx = 2 f int exp(-4.4 t^2 + t) filt(f e^t)^2 dt."""
        f = abs(float(f))
        if f == 0.0:
            return 0.0
        filt = self._filt(d, k)

        def g(t):
            v = filt(f * math.exp(t))
            return math.exp(t * (1.0 - 4.4 * t)) * v * v

        return 2.0 * f * _quad(g, -_T_HALF, _T_HALF, epsabs=_EPSABS_T, epsrel=_EPSREL,
                               points=_T_POINTS)

    def _bandpassed_vec(self, d, k, fgrid):
        """_bandpassed for a whole array of frequencies in one adaptive vector quadrature
        (scipy quad_vec, max-norm error); used only for the bracketing scan."""
        _, hf, vf = self.noise[k]
        ch = hf if d == "h" else vf
        eye = self._eye_fe
        inv_m = 1.0 / self.magnification
        fgrid = np.asarray(fgrid, dtype=float)

        def g(t):
            x = fgrid * math.exp(t)
            v = ch(x) * eye(x * inv_m)
            return math.exp(t * (1.0 - 4.4 * t)) * v * v

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", IntegrationWarning)
            val = quad_vec(g, -_T_HALF, _T_HALF, epsabs=1e-12, epsrel=1e-8, norm="max",
                           points=_T_POINTS)[0]
        return 2.0 * fgrid * val

    def _plain_bw(self, d, k):
        """2 int_0^inf filt(x)^2 dx (no bandpass): linear on [0, a], log variable above,
        a = 0.01 SMAG, upper end 300 SMAG cy/mrad (eye-space 300 cy/mrad, eye MTF ~ 0)."""
        key = (d, k)
        if key not in self._plain:
            filt = self._filt(d, k)
            M = self.magnification
            a, b = 0.01 * M, 300.0 * M

            def g_lin(x):
                v = filt(x)
                return v * v

            def g_log(u):
                x = math.exp(u)
                v = filt(x)
                return x * v * v

            lin = _quad(g_lin, 0.0, a, epsabs=1e-16 * a, epsrel=_EPSREL)
            lg = _quad(g_log, math.log(a), math.log(b), epsabs=1e-16 * a, epsrel=_EPSREL,
                       points=[math.log(M * c) for c in (0.1, 1.0, 10.0)])
            self._plain[key] = 2.0 * (lin + lg)
        return self._plain[key]

    def qh(self, xi, source=0):
        """QH_k(xi) of the horizontal CTF, cy/mrad (contract item 4; Eqs 4.3, 4.24):
        2 int_0^inf [B(xi'/xi) prod(h_filters_k)(xi') Heye(xi'/SMAG)]^2 dxi'. Array in, array
        out."""
        xi = np.asarray(xi, dtype=float)
        out = np.array([self._bandpassed("h", source, x) for x in xi.ravel()]).reshape(xi.shape)
        return out[()] if out.ndim == 0 else out

    def qv(self, source=0):
        """QV_k of the horizontal CTF, cy/mrad (contract item 4; Eqs 4.4, 4.25):
        2 int_0^inf [prod(v_filters_k)(eta) Veye(eta/SMAG)]^2 deta (no bandpass)."""
        return self._plain_bw("v", source)

    def qh_vertical(self, source=0):
        """QH_k of the vertical CTF: 2 int_0^inf [prod(h_filters_k) Heye]^2 dxi (no bandpass)."""
        return self._plain_bw("h", source)

    def qv_vertical(self, eta, source=0):
        """QV_k(eta) of the vertical CTF: 2 int_0^inf [B(eta'/eta) prod(v_filters_k)(eta')
        Veye(eta'/SMAG)]^2 deta'."""
        eta = np.asarray(eta, dtype=float)
        out = np.array([self._bandpassed("v", source, x) for x in eta.ravel()]).reshape(eta.shape)
        return out[()] if out.ndim == 0 else out

    def _noise_term(self, d, f):
        """alpha^2 sum_k n_k QH_k QV_k at frequency f along d (memoised per f)."""
        f = float(f)
        memo = self._noise_memo[d]
        val = memo.get(f)
        if val is None:
            val = 0.0
            other = "v" if d == "h" else "h"
            for k, (n, _, _) in enumerate(self.noise):
                if n != 0.0:
                    val += n * self._bandpassed(d, k, f) * self._plain_bw(other, k)
            val *= ALPHA**2
            if len(memo) > 200000:
                memo.clear()
            memo[f] = val
        return val

    # ----------------------------------------------------------------- CTF_sys
    def _kappa_eff(self, kappa):
        return (self.contrast_gain if kappa is None else float(kappa)) * self.peak_gain()

    def _ln_ctf_scalar(self, d, f, ke, s):
        f = abs(float(f))
        pre, post = self._chains(d)
        H = abs(pre.scalar(f) * post.scalar(f))
        if H == 0.0 or f == 0.0:
            return math.inf
        ce = float(self.naked_eye_ctf(f))
        return (math.log(ce) - math.log(self.m_dsp) - math.log(H)
                + 0.5 * math.log(1.0 / (ke * ke) + s * self._noise_term(d, f)))

    def _ctf_sys(self, d, f, kappa, noise_scale):
        ke = self._kappa_eff(kappa)
        f = np.asarray(f, dtype=float)
        lns = [self._ln_ctf_scalar(d, x, ke, noise_scale) for x in f.ravel()]
        out = np.array([math.exp(v) if v < 709.0 else math.inf for v in lns]).reshape(f.shape)
        return out[()] if out.ndim == 0 else out

    def ctf_sys_h(self, xi, kappa=None, noise_scale=1.0):
        """Horizontal system CTF (contract item 5; Eqs 4.9-4.15, 4.23):
        CTF(xi/SMAG) / (M_dsp |Hsys(xi)|) sqrt(1/kappa_eff^2 + alpha^2 s sum_k n_k QH_k QV_k),
        kappa_eff = kappa g (kappa defaults to the spec's contrast_gain), s = noise_scale."""
        return self._ctf_sys("h", xi, kappa, noise_scale)

    def ctf_sys_v(self, eta, kappa=None, noise_scale=1.0):
        """Vertical system CTF: ctf_sys_h with the roles of xi and eta exchanged."""
        return self._ctf_sys("v", eta, kappa, noise_scale)

    def _split(self, d, f, kappa, noise_scale, part):
        ke = self._kappa_eff(kappa)
        f = np.abs(np.asarray(f, dtype=float))
        pre, post = self._chains(d)
        out = []
        for x in f.ravel():
            H = abs(pre.scalar(x) * post.scalar(x))
            base = float(self.naked_eye_ctf(x)) / (self.m_dsp * H) if H > 0 else math.inf
            if part == "eye":
                out.append(base / ke)
            else:
                out.append(base * math.sqrt(noise_scale * self._noise_term(d, x)))
        out = np.array(out).reshape(f.shape)
        return out[()] if out.ndim == 0 else out

    def ctf_eye_term_h(self, xi, kappa=None):
        """Eye term of the split CTF_sys^2 = CTF_eye^2 + CTF_sen^2 (Eqs 8.42-8.44):
        CTF(xi/SMAG) / (kappa_eff M_dsp |Hsys(xi)|)."""
        return self._split("h", xi, kappa, 1.0, "eye")

    def ctf_sensor_term_h(self, xi, noise_scale=1.0):
        """Sensor term (Eqs 8.42-8.44): CTF/(M_dsp |Hsys|) sqrt(alpha^2 s sum n_k QH_k QV_k)."""
        return self._split("h", xi, None, noise_scale, "sensor")

    def ctf_eye_term_v(self, eta, kappa=None):
        """Vertical eye term (Eqs 8.42-8.44)."""
        return self._split("v", eta, kappa, 1.0, "eye")

    def ctf_sensor_term_v(self, eta, noise_scale=1.0):
        """Vertical sensor term (Eqs 8.42-8.44)."""
        return self._split("v", eta, None, noise_scale, "sensor")

    # ----------------------------------------------------------------- bands, TTP, Johnson
    def _scan_lnctf(self, d, ke, s):
        """ln CTF_sys on the scan grid (for bracketing only), from cached noise terms."""
        if d not in self._scan:
            g = self.scan_grid
            pre, post = self._chains(d)
            with np.errstate(divide="ignore"):
                base = (np.log(np.asarray(self.naked_eye_ctf(g), dtype=float))
                        - math.log(self.m_dsp) - np.log(np.abs(pre(g) * post(g))))
            noise = np.zeros_like(g)
            other = "v" if d == "h" else "h"
            for k, (n, _, _) in enumerate(self.noise):
                if n != 0.0:
                    noise += n * self._bandpassed_vec(d, k, g) * self._plain_bw(other, k)
            self._scan[d] = (base, ALPHA**2 * noise)
        base, noise = self._scan[d]
        return base + 0.5 * np.log(1.0 / (ke * ke) + s * noise)

    def bands(self, d, C, kappa=None, noise_scale=1.0):
        """Frequency intervals [(lo, hi), ...] (cy/mrad) where CTF_sys < C along d ('h'/'v').

        Bracketed by sign changes of ln(C / CTF_sys) on the scan grid (eye-space
        SCAN_EYE_MIN .. SCAN_EYE_MAX cy/mrad, SCAN_POINTS log-spaced points, times SMAG),
        each edge solved by brentq. Empty if no band. A band between two scan points above C
        (narrower than the scan cells) is found at a local minimum of the scan with no
        band next to it: the exact minimum of ln CTF_sys on the two cells around it (bounded
        Brent in ln xi), and, where C exceeds it, an edge on each side (:meth:`_dip`)."""
        ke = self._kappa_eff(kappa)
        s = float(noise_scale)
        key = (d, float(C), ke, s)
        if key in self._bands_memo:
            return self._bands_memo[key]
        if not C > 0:
            return []
        g = self.scan_grid
        lnC = math.log(C)
        pos = (lnC - self._scan_lnctf(d, ke, s)) > 0.0

        def phi(x):
            v = lnC - self._ln_ctf_scalar(d, x, ke, s)
            return max(v, -1e6)

        # The scan only brackets: at every grid point next to a sign change, replace the
        # scanned sign by that of the exact (scalar-quad) phi, until the pattern is stable.
        exact = {}
        while True:
            changed = False
            for i in np.nonzero(pos[:-1] != pos[1:])[0]:
                for j in (int(i), int(i) + 1):
                    if j not in exact:
                        exact[j] = phi(float(g[j]))
                        if (exact[j] > 0.0) != bool(pos[j]):
                            pos[j] = exact[j] > 0.0
                            changed = True
            if not changed:
                break

        roots = []
        for i in np.nonzero(pos[:-1] != pos[1:])[0]:
            a, b = float(g[i]), float(g[i + 1])
            fa, fb = exact[int(i)], exact[int(i) + 1]
            if fa == 0.0:
                roots.append(a)
            elif fb == 0.0:
                roots.append(b)
            elif fa * fb < 0.0:
                roots.append(brentq(phi, a, b, xtol=1e-13 * a, rtol=4 * np.finfo(float).eps,
                                    maxiter=200))
        lo_edge, hi_edge = float(g[0]), float(g[-1])
        if pos[0]:  # band open at the bottom of the grid: CTF_sys -> inf as xi -> 0
            a = lo_edge
            for _ in range(60):
                b, a = a, a * 0.1
                if phi(a) < 0.0:
                    roots.insert(0, brentq(phi, a, b, xtol=1e-13 * a,
                                           rtol=4 * np.finfo(float).eps, maxiter=200))
                    break
            lo_edge = a
        if pos[-1]:  # band open at the top of the grid
            b = hi_edge
            for _ in range(60):
                a, b = b, b * 2.0
                if phi(b) < 0.0:
                    roots.append(brentq(phi, a, b, xtol=1e-13 * a,
                                        rtol=4 * np.finfo(float).eps, maxiter=200))
                    break
            hi_edge = b
        edges = [lo_edge] + roots + [hi_edge]
        out = []
        for lo, hi in zip(edges[:-1], edges[1:]):
            if hi <= lo:
                continue
            inside = np.nonzero((g > lo) & (g < hi))[0]
            inband = bool(pos[inside[0]]) if inside.size else phi(math.sqrt(lo * hi)) > 0.0
            if inband:
                out.append((lo, hi))
        scan = self._scan_lnctf(d, ke, s)
        for i in range(1, g.size - 1):
            if (pos[i - 1] or pos[i] or pos[i + 1] or not np.isfinite(scan[i])
                    or scan[i] > min(scan[i - 1], scan[i + 1])):
                continue  # no minimum here, or beyond a cutoff (CTF_sys infinite)
            # a parabola through the three scan values dips below the middle one by at most
            # an eighth of the larger rise next to it: skip minima that cannot reach C
            rise = max(scan[i - 1], scan[i + 1]) - scan[i]
            if lnC > scan[i] - rise - 1e-6:
                band = self._dip(d, g[i - 1], g[i + 1], lnC, ke, s)
                if band:
                    out.append(band)
        out.sort()
        # merge touching intervals
        merged = []
        for lo, hi in out:
            if merged and lo <= merged[-1][1]:
                merged[-1] = (merged[-1][0], max(hi, merged[-1][1]))
            else:
                merged.append((lo, hi))
        self._bands_memo[key] = merged
        return merged

    def _dip(self, d, a, b, lnC, ke, s):
        """The band (lo, hi) inside [a, b] around the minimum of ln CTF_sys there, or None
        where CTF_sys >= C on all of it (ln CTF_sys above ln C at a and b)."""

        def lnctf(u):
            # beyond an optics cutoff ln CTF_sys is +inf: a finite stand-in far out of band
            # keeps the bounded minimiser's parabolic steps finite
            v = self._ln_ctf_scalar(d, math.exp(u), ke, s)
            return v if math.isfinite(v) else _LN_CTF_BEYOND_CUTOFF

        ua, ub = math.log(a), math.log(b)
        if lnctf(ua) <= lnC or lnctf(ub) <= lnC:
            return None
        res = minimize_scalar(lnctf, bounds=(ua, ub), method="bounded",
                              options={"xatol": 1e-13 * max(1.0, abs(ua))})
        if not res.fun < lnC:
            return None

        def phi(u):
            return lnC - lnctf(u)

        lo = brentq(phi, ua, res.x, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
        hi = brentq(phi, res.x, ub, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
        return math.exp(lo), math.exp(hi)

    def _ttp(self, d, C, band_limit, kappa, noise_scale):
        ke = self._kappa_eff(kappa)
        s = float(noise_scale)
        lnC = math.log(C) if C > 0 else -math.inf
        total = 0.0
        for lo, hi in self.bands(d, C, kappa, noise_scale):
            if band_limit is not None:
                hi = min(hi, float(band_limit))
            if hi <= lo:
                continue

            # integrated in u = ln xi (d xi = xi du): CTF_sys ~ 1/xi at low frequency
            def integrand(u):
                x = math.exp(u)
                return x * math.exp(0.5 * (lnC - self._ln_ctf_scalar(d, x, ke, s)))

            total += _quad(integrand, math.log(lo), math.log(hi), epsabs=0.0,
                           epsrel=_EPSREL_METRIC)
        return total

    def ttp_h(self, C, band_limit=None, kappa=None, noise_scale=1.0):
        """TTP_H(C) = int_{CTFH_sys < C, xi <= band_limit} sqrt(C / CTFH_sys(xi)) dxi, cy/mrad
        (contract item 6; Eqs 6.1, 6.8). 0 if C never exceeds CTFH_sys."""
        return self._ttp("h", C, band_limit, kappa, noise_scale)

    def ttp_v(self, C, band_limit=None, kappa=None, noise_scale=1.0):
        """TTP_V(C), the vertical counterpart of ttp_h."""
        return self._ttp("v", C, band_limit, kappa, noise_scale)

    def johnson_h(self, C, kappa=None, noise_scale=1.0):
        """F_J = sup{xi : CTFH_sys(xi) < C} (highest crossing), cy/mrad; 0 if none (item 7)."""
        b = self.bands("h", C, kappa, noise_scale)
        return b[-1][1] if b else 0.0

    def johnson_v(self, C, kappa=None, noise_scale=1.0):
        """Vertical F_J, cy/mrad."""
        b = self.bands("v", C, kappa, noise_scale)
        return b[-1][1] if b else 0.0

    # ----------------------------------------------------------------- sampling
    def _srr_dir(self, d):
        pitch = self.sample_pitch_h_mrad if d == "h" else self.sample_pitch_v_mrad
        if pitch is None or not pitch > 0:
            return 0.0
        nu = 1.0 / pitch
        pre, post = self._chains(d)
        eye = self._eye_fe
        inv_m = 1.0 / self.magnification

        def hpost_eye(x):
            return post.scalar(x) * float(eye(abs(x) * inv_m))

        def num(x):
            s2 = 0.0
            for n in (-2, -1, 1, 2):
                v = pre.scalar(x - n * nu)
                s2 += v * v
            return math.sqrt(s2) * abs(hpost_eye(x))

        def den(x):
            return abs(pre.scalar(x) * hpost_eye(x))

        top = 2.5 * nu
        z_post = _sign_change_roots(lambda x: post(x), 0.0, top)
        z_sys = _sign_change_roots(lambda x: pre(x) * post(x), 0.0, top)
        pts_num = sorted({nu, 2.0 * nu, *[z for z in z_post if 0.5 * nu < z < top]})
        pts_den = sorted({z for z in z_sys if 0.0 < z < top} | {nu, 2.0 * nu})
        numer = _quad(num, 0.5 * nu, top, epsabs=0.0, epsrel=_EPSREL_METRIC, points=pts_num)
        denom = _quad(den, 0.0, top, epsabs=0.0, epsrel=_EPSREL_METRIC, points=pts_den)
        return numer / denom

    def srr_h(self):
        """Horizontal spurious response ratio (contract item 8; Eq 7.3):
        int_{nu/2}^{2.5 nu} sqrt(sum_{n=+-1,+-2} [Hpre(xi - n nu) Hpost(xi) Heye(xi/SMAG)]^2)
        dxi / int_0^{2.5 nu} |Hpre Hpost Heye| dxi, nu = 1/pitch; 0 if unsampled."""
        if "h" not in self._srr:
            self._srr["h"] = self._srr_dir("h")
        return self._srr["h"]

    def srr_v(self):
        """Vertical spurious response ratio (Eq 7.3 with eta and the vertical chains)."""
        if "v" not in self._srr:
            self._srr["v"] = self._srr_dir("v")
        return self._srr["v"]

    def sampling_factor(self):
        """sqrt(max(0, 1 - 0.58 SRR_H)) sqrt(max(0, 1 - 0.58 SRR_V)) (contract item 10; Eq 7.5)."""
        return (math.sqrt(max(0.0, 1.0 - 0.58 * self.srr_h()))
                * math.sqrt(max(0.0, 1.0 - 0.58 * self.srr_v())))


# --------------------------------------------------------------------- TTPF, chance, range
def ttpf(x, variant="default", v50=1.0):
    """Target transfer probability function (docs/model.md section 4).

    x is the metric N (N_sampled, or N_J for "johnson"), v50 the task's V50 / N50; with the
    default v50 = 1, x is N/V50 itself (fine for "default" and "appendix-d"). Variants:
    "default" (Eqs 6.6-6.7): r = N/V50, E = 1.51 + 0.24 r;
    "appendix-a" (A-3, A-4): r = max(N - 2.6, 0)/V50, E = 1.33 + 0.33 r;
    "appendix-d" (D.24): r = N/V50, E = 1.33 + 0.23 r;
    "johnson" (A-5): r = max(N - 1.6, 0)/V50, E = 1.33 + 0.23 r.
    P = r^E / (1 + r^E). The shifts apply to N before dividing by V50.
    """
    n = np.asarray(x, dtype=float)
    if variant == "default":
        r = n / v50
        e = 1.51 + 0.24 * r
    elif variant == "appendix-a":
        r = np.maximum(n - 2.6, 0.0) / v50
        e = 1.33 + 0.33 * r
    elif variant == "appendix-d":
        r = n / v50
        e = 1.33 + 0.23 * r
    elif variant == "johnson":
        r = np.maximum(n - 1.6, 0.0) / v50
        e = 1.33 + 0.23 * r
    else:
        raise ValueError(f"unknown TTPF variant {variant!r}")
    r = np.maximum(r, 0.0)
    with np.errstate(divide="ignore"):
        out = expit(e * np.log(r))  # r^E / (1 + r^E), stable for r -> 0 and r -> inf
    return out[()] if out.ndim == 0 else out


def chance_correct(p_model, p_chance=0.0, mistakes=0.0):
    """Predicted measured probability from the model probability (Eqs 6.11-6.13):
    P = P_model (1 - m - P_chance) + P_chance, m = mistake rate (True -> 0.1, False/None
    -> 0, or a number)."""
    if mistakes is True:
        m = 0.1
    elif mistakes is None or mistakes is False:
        m = 0.0
    else:
        m = float(mistakes)
    pc = float(p_chance or 0.0)
    return np.asarray(p_model, dtype=float) * (1.0 - m - pc) + pc


def contrast_at_range(C0, R_km, extinction_per_km, sky_to_ground=1.0):
    """Apparent target contrast at range (contract item 12; Eq 8.41 with Beer's law):
    C0 / (1 + SGR (exp(beta R) - 1)), beta in 1/km, R in km; SGR = 1 gives C0 exp(-beta R)."""
    R = np.asarray(R_km, dtype=float)
    out = C0 / (1.0 + sky_to_ground * np.expm1(extinction_per_km * R))
    return out[()] if np.ndim(out) == 0 else out


def _conditions(sysm, target, atmosphere, enhancement, R):
    """(C, kappa, noise_scale) at range R (contract items 12-13)."""
    C0 = float(target["contrast"])
    beta = float((atmosphere or {}).get("extinction_per_km", 0.0) or 0.0)
    sgr = (atmosphere or {}).get("sky_to_ground", 1.0)
    sgr = 1.0 if sgr is None else float(sgr)
    enh = enhancement or {}
    mode = enh.get("mode", "none") or "none"
    if mode == "none":
        C = float(contrast_at_range(C0, R, beta, sgr))
        return C, sysm.contrast_gain, 1.0
    if mode == "display":
        C = float(contrast_at_range(C0, R, beta, sgr))
        return C, float(enh["display_contrast"]) / C, 1.0
    if mode == "thermal-gain":
        return C0, sysm.contrast_gain, math.exp(2.0 * beta * R)
    raise ValueError(f"unknown enhancement mode {mode!r}")


#: The metric directions of a task (docs/model.md section 4): "geometric" sqrt(H V)
#: (Eq 6.10) or "horizontal", H alone (Eq D.23).
DIRECTIONS = ("geometric", "horizontal")


def directional(h, v, direction="geometric"):
    """A task's metric from the horizontal and vertical ones: sqrt(h v) for "geometric"
    (Eq 6.10), h for "horizontal" (Eq D.23); ValueError for any other direction."""
    if direction == "geometric":
        return math.sqrt(h * v)
    if direction == "horizontal":
        return h
    raise ValueError(f"task direction {direction!r}: must be one of "
                     f"{', '.join(repr(d) for d in DIRECTIONS)}")


def _perf_one(sysm, target, atmosphere, enhancement, task, R):
    direction = task.get("direction", "geometric") or "geometric"
    directional(1.0, 1.0, direction)  # an unknown direction fails before any quadrature
    C, kappa, s = _conditions(sysm, target, atmosphere, enhancement, R)
    size = float(target["size_m"])
    th = sysm.ttp_h(C, kappa=kappa, noise_scale=s)
    tv = sysm.ttp_v(C, kappa=kappa, noise_scale=s)
    fh = sysm.johnson_h(C, kappa=kappa, noise_scale=s)
    fv = sysm.johnson_v(C, kappa=kappa, noise_scale=s)
    ttp = directional(th, tv, direction)
    n_res = size * ttp / R
    n_samp = n_res * sysm.sampling_factor()
    n_j = size * directional(fh, fv, direction) / R
    variant = task.get("ttpf", "default") or "default"
    v50 = float(task["v50"])
    p = ttpf(n_j, "johnson", v50) if variant == "johnson" else ttpf(n_samp, variant, v50)
    p = float(chance_correct(p, task.get("p_chance", 0.0), task.get("mistakes", 0.0)))
    return {"contrast": C, "kappa": kappa, "ttp_h": th, "ttp_v": tv, "ttp": ttp,
            "n_resolved": n_res, "n_sampled": n_samp, "n_johnson": n_j,
            "srr_h": sysm.srr_h(), "srr_v": sysm.srr_v(), "probability": p}


def _as_system(system_spec):
    return system_spec if isinstance(system_spec, ReferenceSystem) else ReferenceSystem(system_spec)


def performance(system_spec, target, atmosphere, enhancement, task, ranges_km):
    """Task performance versus range (contract items 5-13).

    system_spec: system spec dict (or a ReferenceSystem, reused with its caches); target
    {"size_m", "contrast"}; atmosphere {"extinction_per_km", "sky_to_ground"}; enhancement
    {"mode": "none" | "display" | "thermal-gain", "display_contrast"}; task {"v50", "ttpf",
    "p_chance", "mistakes", "direction"} (direction "geometric", the default, or
    "horizontal"); ranges_km: range(s), km.

    Returns a dict of numpy arrays over ranges: contrast, kappa, ttp_h, ttp_v, ttp (cy/mrad),
    n_resolved, n_sampled, n_johnson (cycles on target), srr_h, srr_v, probability.
    For ttpf "johnson" the probability uses N_J with N50 = task v50; otherwise N_sampled.
    """
    sysm = _as_system(system_spec)
    R = np.atleast_1d(np.asarray(ranges_km, dtype=float))
    rows = [_perf_one(sysm, target, atmosphere, enhancement, task, float(r)) for r in R]
    return {k: np.array([row[k] for row in rows]) for k in rows[0]} if rows else {}


def range_at_probability(system_spec, target, atmosphere, enhancement, task, p,
                         r_min_km=1e-4, r_max_km=1e4):
    """Range (km) where the predicted probability equals p: brentq on ln R of P(R) - p.

    The bracket is found by doubling/halving from 1 km within [r_min_km, r_max_km]; returns
    nan if p is outside (P_chance, 1 - mistakes), the range of the chance/mistake-corrected
    TTPF, or if P - p does not change sign within the limits. ``system_spec`` may be a
    callable range_km -> system spec (or ReferenceSystem), for a range-dependent imager
    (the laser range-gated system, Appendix D)."""
    if callable(system_spec):
        def system_at(r):
            return _as_system(system_spec(r))
    else:
        fixed = _as_system(system_spec)

        def system_at(r):
            return fixed
    p_lo = float(chance_correct(0.0, task.get("p_chance", 0.0), task.get("mistakes", 0.0)))
    p_hi = float(chance_correct(1.0, task.get("p_chance", 0.0), task.get("mistakes", 0.0)))
    if not p_lo < p < p_hi:  # outside the range of the corrected TTPF: no root
        return math.nan

    def h(u):
        r = math.exp(u)
        return _perf_one(system_at(r), target, atmosphere, enhancement, task, r)[
            "probability"] - p

    lo_lim, hi_lim = math.log(r_min_km), math.log(r_max_km)
    u = min(max(0.0, lo_lim), hi_lim)  # start at 1 km, or the nearest limit
    hu = h(u)
    step = math.log(2.0)
    if hu == 0.0:
        return math.exp(u)
    direction = 1.0 if hu > 0 else -1.0
    a, ha = u, hu
    while True:
        b = a + direction * step
        if b > hi_lim or b < lo_lim:
            return math.nan
        hb = h(b)
        if hb == 0.0:
            return math.exp(b)
        if ha * hb < 0:
            break
        a, ha = b, hb
    lo, hi = (a, b) if a < b else (b, a)
    return math.exp(brentq(h, lo, hi, xtol=1e-12, rtol=4 * np.finfo(float).eps))


def report_4_5_spec():
    """System spec of the Section 4.5 example (Table 4.1).

    Hsys = exp(-0.07 xi^2) split as pre = post = exp(-0.035 xi^2) each way (Eqs 4.16-4.17),
    noise density psd / L^2 with psd = ((5/8) sqrt(60 15 15) / (60 15 15))^2 fL^2 s mrad^2
    (Eq 4.22) and L = 5 fL, filtered by Hpost; SMAG 10; 5 fL fits for eye CTF and MTF
    (Eqs 4.18-4.20); no glare, kappa 1, unsampled."""
    sigma = math.sqrt(0.035 / (2.0 * math.pi**2))
    g = {"kind": "gaussian", "sigma_mrad": sigma}
    n = 60.0 * 15.0 * 15.0
    psd = ((5.0 / 8.0) * math.sqrt(n) / n) ** 2
    L = 5.0
    return {
        "h_pre": [dict(g)], "h_post": [dict(g)], "v_pre": [dict(g)], "v_post": [dict(g)],
        "noise": [{"density": psd / L**2, "h_filters": [dict(g)], "v_filters": [dict(g)]}],
        "luminance_fL": L, "glare_fL": 0.0, "magnification": 10.0, "contrast_gain": 1.0,
        "sample_pitch_h_mrad": None, "sample_pitch_v_mrad": None,
        "observer": {"field_deg": 10.0, "eyes": 2, "ctf_model": "fit-5fl",
                     "mtf_model": "fit-5fl"},
    }
