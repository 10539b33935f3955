"""Appendix D worked literally in eye space, in numpy/scipy (no jax; TR-230 Appendix D).

The JAX path and :func:`ttpjax.reference.imagers_thermal.laser_gated_system_spec` map the
laser range-gated imager onto the object-space core (SMAG = M, noise bandwidths QH(xi), QV).
This module does not: it writes the report's equations in the report's own variables and
space, so that a parity test checks the mapping as well as the quadrature:

    f_t = M f_e,  M = 0.01028 R (R in m)                                         (D.4, D.5)
    CTF_sys(f_e) = CTF_eye(f_e) / MTF_sys(M f_e) sqrt(1 + alpha^2 sigma^2 / L^2)       (D.6)
    MTF_sys(M f_e) = MTF_optics(M f_e) MTF_prox(M f_e) MTF_det(M f_e) MTF_disp(f_e)     (D.7)
    sigma^2 = C_s^2 sigma_h^2 sigma_v^2 / N                                            (D.11)
    sigma_h^2(f_e) = int S_n(v) [MTF_det MTF_prox MTF_disp MTF_eye MTF_per](v)^2 dv    (D.12)
    sigma_v^2 = int S_n(v) [MTF_det MTF_prox MTF_disp MTF_eye](v)^2 dv                 (D.13)
    S_n(v) = L MTF_optics(v) / int_0^inf MTF_optics(u) du                              (D.14)
    N = 31 mrad int_{f1}^{f2} sqrt(C_t / CTF_sys(f_e)) df_e                            (D.23)
    P = (N/V50)^E / (1 + (N/V50)^E),  E = 1.33 + 0.23 N/V50                            (D.24)

v is sensor-space frequency (cy/mrad at the sensor) and f_e eye-space frequency; in
Eqs D.12-D.13 the eye-space MTFs take v / M: the display, the eye (Eqs D.16-D.18 carry
the 1/M themselves) and the perceptual filter MTF_per(v) = B(v / (M f_e)) (Eq D.22), whose
centre is the frequency f_e at which the CTF is evaluated, so sigma_h^2 is integrated anew
at every f_e. Integrals over v run over all frequencies, twice the integral over v > 0.
C_s is the speckle contrast (1, fully developed speckle, in the report's coherent
conditions; 0 in the incoherent one, which has no speckle noise).

Readings shared with the rest of the project (docs/model.md sections 2 and 7): Eq D.10's
Gaussian display of equivalent width rho is exp(-pi (rho f_e)^2); Eq D.19 is
a = 43.69 / exp(3.663 - 0.0216 D^2 ln D) (the inverse of the exponential only, as in
Appendix E, whose 0.04974 log10 is the same coefficient), Eq D.20 has sqrt(D), and the
pupil of Eq D.21 is Appendix E's (13.23, 0.5 mm smaller for two eyes). The naked-eye CTF
is Barten's (Appendix E 2) at u = 17.4533 f_e cy/deg. The optics MTF is the annular-pupil
autocorrelation of :mod:`ttpjax.reference.mtf`, not Eq D.8's closed form.

Units: frequencies in cy/mrad, luminance in fL, range in km (M takes metres), the metric
in cycles on target.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import quad
from scipy.optimize import brentq

from .eye import bandpass, ctf_eye, pupil_diameter_mm
from .imagers_thermal import _obscured_integral
from .model import ALPHA, ttpf
from .mtf import from_spec

__all__ = ["AppendixD", "appendix_d_performance", "appendix_d_range_at_probability"]

T_HALF = 5.0  # |ln(v / (M f_e))| range of Eq D.12: B^2 = exp(-4.4 t^2) < 1e-47 beyond
SCAN_EYE = (1e-5, 10.0, 301)  # eye-space scan for the crossings f1, f2 of Eq D.23, cy/mrad
EPSREL = 1e-11  # noise integrals (D.12, D.13)
GL_PANEL = 16  # Gauss-Legendre nodes per panel of the Eq D.12 rule
GL_START = 48  # Gauss-Legendre nodes per band of Eq D.23, doubled until converged
METRIC_RTOL = 1e-10


class AppendixD:
    """The Appendix D imager and observer at one range, in eye space.

    spec: :meth:`ttpjax.imagers.speckle.LaserGatedImager.spec` (plain floats);
    range_km: the range, km. Only the Barten CTF and the Appendix E eye MTF observer
    models are supported (the report's).
    """

    def __init__(self, spec: dict, range_km: float):
        obs = spec["observer"]
        if obs.get("ctf_model", "barten") != "barten" or \
                obs.get("mtf_model", "appendix-e") != "appendix-e":
            raise ValueError("AppendixD: observer ctf_model must be 'barten' and mtf_model "
                             f"'appendix-e' (Appendix D), got {obs!r}")
        self.M = spec["magnification_per_m"] * 1000.0 * float(range_km)  # Eq D.5
        self.L = spec["luminance_fL"]
        self.field_deg, self.eyes = obs["field_deg"], int(obs["eyes"])
        self.lam, self.d_mm, self.eps = (spec["wavelength_um"], spec["aperture_mm"],
                                         spec["obscuration"])
        self.f0 = self.d_mm / self.lam  # optics cutoff, sensor cy/mrad (Eq D.8f)
        self._optics = from_spec({"kind": "obscured_diffraction", "wavelength_um": self.lam,
                                  "aperture_mm": self.d_mm, "obscuration": self.eps})
        self._optics_area = _obscured_integral(self.lam, self.d_mm, self.eps)
        self.beta, self.gamma = spec["proximity_beta_cy_mrad"], spec["proximity_gamma"]
        self.w = spec["detector_um"] / spec["focal_length_mm"]  # mrad (um / mm)
        # display spots: equivalent widths at the eye, mrad (mm / cm * 100)
        self.rho_h = 100.0 * spec["display_spot_h_mm"] / spec["viewing_distance_cm"]
        self.rho_v = 100.0 * spec["display_spot_v_mm"] / spec["viewing_distance_cm"]
        self.shots = spec["shots"]
        self.c_s = spec["speckle_contrast"]
        self.critical_mrad = spec["target_eye_mrad"]
        d = float(pupil_diameter_mm(self.L, self.eyes))  # Eq D.21
        self.a = 43.69 / math.exp(3.663 - 0.0216 * d * d * math.log(d))  # Eq D.19
        self.b = (0.7155 + 0.277 / math.sqrt(d)) ** 2  # Eq D.20
        self._sigma_v2 = None
        self._rule = None

    # ------------------------------------------------------------ MTFs (v: sensor space)
    def mtf_optics(self, v):
        """Incoherent MTF of the centrally obscured aperture (Eq D.8), v in sensor cy/mrad."""
        return self._optics(v)

    def mtf_prox(self, v):
        """Proximity focus exp(-(v/beta)^gamma) (Eq D.2)."""
        return np.exp(-((np.abs(v) / self.beta) ** self.gamma))

    def mtf_det(self, v):
        """Detector sinc(v w), w the detector's angular subtense at the sensor (Eq D.9)."""
        return np.sinc(np.abs(v) * self.w)

    @staticmethod
    def mtf_disp(f_e, rho):
        """Gaussian display of equivalent width rho (mrad at the eye), f_e eye space (D.10)."""
        return np.exp(-math.pi * (rho * np.asarray(f_e, float)) ** 2)

    def mtf_eye(self, v):
        """Eye MTF at sensor-space v: optics, retina and tremor (Eqs D.15-D.18)."""
        x = np.abs(v) / self.M
        return np.exp(-((self.a * x) ** self.b) - 0.375 * x**1.21 - 0.4441 * x * x)

    def mtf_sys(self, f_e):
        """MTF_sys(M f_e) (Eq D.7) with the horizontal display, f_e in eye cy/mrad."""
        v = self.M * np.asarray(f_e, float)
        return (self.mtf_optics(v) * self.mtf_prox(v) * self.mtf_det(v)
                * self.mtf_disp(f_e, self.rho_h))

    def s_n_over_l(self, v):
        """Speckle PSD over luminance, S_n(v)/L (Eq D.14), mrad."""
        return np.maximum(self.mtf_optics(v), 0.0) / self._optics_area

    def _filter2(self, v, rho):
        """[MTF_det MTF_prox MTF_disp MTF_eye]^2 at sensor-space v (Eqs D.12-D.13)."""
        m = self.mtf_det(v) * self.mtf_prox(v) * self.mtf_disp(np.abs(v) / self.M, rho) \
            * self.mtf_eye(v)
        return m * m

    # ---------------------------------------------------------- noise (Eqs D.11-D.14)
    def sigma_h2_over_l(self, f_e):
        """sigma_h^2 / L at each eye-space frequency f_e (Eq D.12), array in, array out.

        2 int_0^f0 S_n/L [filters]^2 B(v/(M f_e))^2 dv, B^2 = exp(-4.4 ln^2(v/(M f_e))),
        by a fixed composite Gauss-Legendre rule in ln v (:meth:`_v_rule`) shared by every
        f_e, so that one matrix product evaluates all of them; the test suite checks it
        against adaptive quadrature (:meth:`sigma_h2_over_l_quad`).
        """
        fe = np.atleast_1d(np.asarray(f_e, float))
        v, wg = self._v_rule()
        t = np.log(v)[None, :] - np.log(self.M * fe)[:, None]
        out = 2.0 * np.exp(-4.4 * t * t) @ wg
        return out if np.ndim(f_e) else float(out[0])

    def sigma_h2_over_l_quad(self, f_e):
        """sigma_h^2 / L at one f_e (Eq D.12) by adaptive quadrature (scipy quad) in
        t = ln(v / (M f_e)), broken at the kinks of the optics MTF: the check of
        :meth:`sigma_h2_over_l`."""
        base = self.M * float(f_e)
        hi = min(T_HALF, math.log(self.f0 / base))
        kinks = [math.log(k / base) for k in self._kinks()]
        pts = sorted({p for p in kinks + [-2.0, -0.7, 0.0, 0.7, 2.0] if -T_HALF < p < hi})

        def g(t):
            v = base * math.exp(t)
            return math.exp(t) * float(self.s_n_over_l(v) * self._filter2(v, self.rho_h)) \
                * float(bandpass(math.exp(t))) ** 2

        return 2.0 * base * quad(g, -T_HALF, hi, points=pts, epsabs=0.0, epsrel=EPSREL,
                                 limit=2000)[0]

    def _kinks(self):
        """Sensor frequencies where the optics MTF changes form (Eq D.8), cy/mrad."""
        e, f0 = self.eps, self.f0
        return [k for k in (e * f0, 0.5 * (1.0 - e) * f0, 0.5 * (1.0 + e) * f0) if k > 0.0]

    def _v_rule(self):
        """Nodes v (sensor cy/mrad) and weights times S_n/L [filters]^2 of Eq D.12: panels of
        at most 0.05 in ln v from V_MIN_EYE M to f0 (the lowest f_e scanned, e^-T_HALF
        below), split at the optics' kinks and graded towards the cutoff f0, GL_PANEL
        Gauss-Legendre nodes each."""
        if self._rule is None:
            lo = SCAN_EYE[0] * self.M * math.exp(-T_HALF)
            edges = {lo, self.f0, *self._kinks(),
                     *(self.f0 * (1.0 - 10.0**-k) for k in range(1, 9))}
            edges = np.array(sorted(e for e in edges if lo <= e <= self.f0))
            fine = []
            for a, b in zip(edges[:-1], edges[1:]):
                n = max(1, math.ceil(math.log(b / a) / 0.05))
                fine.append(a * (b / a) ** (np.arange(n) / n))
            edges = np.append(np.concatenate(fine), self.f0)
            x, w = np.polynomial.legendre.leggauss(GL_PANEL)
            a, b = edges[:-1, None], edges[1:, None]
            v = (a + 0.5 * (b - a) * (x + 1.0)).ravel()
            wv = (0.5 * (b - a) * w).ravel()
            self._rule = v, wv * self.s_n_over_l(v) * self._filter2(v, self.rho_h)
        return self._rule

    def sigma_v2_over_l(self):
        """sigma_v^2 / L (Eq D.13): 2 int_0^f0 S_n/L [filters]^2 dv, no perceptual filter."""
        if self._sigma_v2 is None:
            pts = [p for p in sorted({*self._kinks(), 3.0 * self.M}) if p < self.f0]

            def g(v):
                return float(self.s_n_over_l(v) * self._filter2(v, self.rho_v))

            self._sigma_v2 = 2.0 * quad(g, 0.0, self.f0, points=pts, epsabs=0.0,
                                        epsrel=EPSREL, limit=2000)[0]
        return self._sigma_v2

    def noise_ratio(self, f_e):
        """alpha^2 sigma^2 / L^2 at f_e (Eqs D.6, D.11), sigma^2 = C_s^2 sigma_h^2 sigma_v^2/N."""
        if self.c_s == 0.0:
            return np.zeros(np.shape(f_e)) if np.ndim(f_e) else 0.0
        return ALPHA**2 * self.c_s**2 * self.sigma_h2_over_l(f_e) * self.sigma_v2_over_l() \
            / self.shots

    def ctf_sys(self, f_e):
        """CTF_sys(f_e) (Eq D.6); inf where MTF_sys is 0 (beyond the optics cutoff)."""
        fe = np.asarray(f_e, float)
        with np.errstate(divide="ignore"):
            out = ctf_eye(fe, self.L, self.field_deg, self.eyes, model="barten") \
                / self.mtf_sys(fe) * np.sqrt(1.0 + self.noise_ratio(fe))
        return np.where(self.mtf_sys(fe) > 0.0, out, np.inf)

    # ------------------------------------------------------------------ metric (D.23)
    def bands(self, c_t):
        """The eye-space intervals [f1, f2] where C_t > CTF_sys (Eq D.23), cy/mrad."""
        top = min(SCAN_EYE[1], self.f0 / self.M)  # CTF_sys is infinite beyond the cutoff
        fe = np.geomspace(SCAN_EYE[0], top * (1.0 - 1e-12), SCAN_EYE[2])
        d = np.log(c_t) - np.log(self.ctf_sys(fe))

        def h(x):
            return math.log(c_t) - math.log(float(self.ctf_sys(np.array([x]))[0]))

        out, start = [], None
        for i in range(fe.size):
            if d[i] > 0.0 and start is None:
                start = fe[0] if i == 0 else brentq(h, fe[i - 1], fe[i], xtol=1e-15,
                                                    rtol=1e-14)
            if d[i] <= 0.0 and start is not None:
                out.append((start, brentq(h, fe[i - 1], fe[i], xtol=1e-15, rtol=1e-14)))
                start = None
        if start is not None:
            raise ValueError(f"AppendixD: C_t = {c_t} exceeds CTF_sys up to the scan's end "
                             f"{fe[-1]:g} cy/mrad")
        if out and out[0][0] == fe[0]:
            raise ValueError(f"AppendixD: C_t = {c_t} exceeds CTF_sys at the scan's start "
                             f"{fe[0]:g} cy/mrad")
        return out

    def ttp_eye(self, c_t):
        """int_{f1}^{f2} sqrt(C_t / CTF_sys(f_e)) df_e over every band (Eq D.23), cy/mrad at
        the eye: Gauss-Legendre in ln f_e on the pieces between the optics' kinks (at
        f_e = kink / M), nodes doubled until two rules agree to METRIC_RTOL."""
        total = 0.0
        for lo, hi in self.bands(c_t):
            cuts = sorted({lo, hi, *(k / self.M for k in self._kinks() if lo < k / self.M < hi)})
            for a, b in zip(cuts[:-1], cuts[1:]):
                total += self._gl_log(lambda fe: np.sqrt(c_t / self.ctf_sys(fe)), a, b)
        return total

    @staticmethod
    def _gl_log(func, a, b):
        """int_a^b func(f) df by Gauss-Legendre in ln f, nodes doubled to METRIC_RTOL."""
        half, mid = 0.5 * (math.log(b) - math.log(a)), 0.5 * (math.log(b) + math.log(a))
        prev, n = None, GL_START
        while True:
            x, w = np.polynomial.legendre.leggauss(n)
            fe = np.exp(mid + half * x)
            val = half * float(np.sum(w * fe * func(fe)))
            if prev is not None and abs(val - prev) <= METRIC_RTOL * abs(val):
                return val
            if n > 1000:
                raise RuntimeError(f"AppendixD: the TTP integral over [{a:g}, {b:g}] cy/mrad "
                                   "did not converge")
            prev, n = val, 2 * n

    def metric(self, c_t):
        """Eq D.23: the critical dimension at the eye (mrad) times the eye-space TTP."""
        return self.critical_mrad * self.ttp_eye(c_t)


def appendix_d_performance(spec, contrast, ranges_km, v50=28.0):
    """The Appendix D metric (Eq D.23) and P (Eq D.24, chance removed) at each range (km):
    a dict of numpy arrays ``metric`` (cycles) and ``probability``."""
    n = np.array([AppendixD(spec, float(r)).metric(contrast) for r in np.atleast_1d(ranges_km)])
    return {"metric": n, "probability": np.asarray(ttpf(n, "appendix-d", v50), float)}


def appendix_d_range_at_probability(spec, contrast, p, v50=28.0, r_min_km=0.1,
                                    r_max_km=100.0):
    """The range (km) where P of Eq D.24 (chance removed) falls to p: brentq on ln R;
    nan when [r_min_km, r_max_km] does not bracket it."""
    def h(u):
        return float(ttpf(AppendixD(spec, math.exp(u)).metric(contrast), "appendix-d",
                          v50)) - p

    lo, hi = math.log(r_min_km), math.log(r_max_km)
    if not h(lo) > 0.0 > h(hi):
        return math.nan
    return math.exp(brentq(h, lo, hi, xtol=1e-10, rtol=1e-12))
