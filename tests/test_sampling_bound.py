"""A physical bound on the out-of-band spurious response ratio of Eq 7.3.

For a pre-sample MTF whose magnitude is at most 1 and does not increase with frequency,
the ratio of Eq 7.3 is a convex function of |Hpre| (a root-sum-square, integrated) over a
linear one, hence quasiconvex: its largest value over that convex set sits at an extreme
point, an ideal low-pass 1[0, a]. Maximising over the cutoff a therefore gives the
supremum. Here the bound is computed independently of ttpjax (the reconstruction MTF as a
numerical Fourier transform of its kernel, plain trapezoid integrals, a scan over a and a
random search over monotone step tables), and the package's ratio and sampling factor
(Eqs 7.3 and 7.5) must never pass it for random monotone pre-sample MTFs.
"""

from __future__ import annotations

import equinox as eqx
import numpy as np
import pytest

import ttpjax  # noqa: F401  (x64)
from ttpjax import sampling as S
from ttpjax.mtf import Detector, Diffraction, Gaussian, ProximityFocus, Reconstruction, Tabulated
from ttpjax.system import Observer

_GL_X, _GL_W = np.polynomial.legendre.leggauss(40)


def _kernel(method, x):
    """Interpolation kernel in units of the sample pitch: pixel replication (a unit box)
    or Keys cubic convolution with a = -0.5 (MATLAB bicubic)."""
    x = np.abs(x)
    if method == "replicate":
        return (x < 0.5).astype(float)
    a = -0.5
    inner = (a + 2) * x**3 - (a + 3) * x**2 + 1
    outer = a * x**3 - 5 * a * x**2 + 8 * a * x - 4 * a
    return np.where(x <= 1, inner, np.where(x < 2, outer, 0.0))


def _reconstruction_mtf(method, t):
    """2 int_0^L k(x) cos(2 pi t x) dx by Gauss-Legendre on the kernel's polynomial pieces
    (t in units of the sample frequency)."""
    pieces = [(0.0, 0.5)] if method == "replicate" else [(0.0, 1.0), (1.0, 2.0)]
    out = np.zeros_like(t)
    for lo, hi in pieces:
        x = 0.5 * (hi - lo) * _GL_X + 0.5 * (hi + lo)
        w = 0.5 * (hi - lo) * _GL_W
        out += 2.0 * np.cos(2 * np.pi * np.outer(t, x)) @ (w * _kernel(method, x))
    return out


_T_SPUR = np.linspace(0.5, 2.5, 8001)
_T_TRANSFER = np.linspace(0.0, 2.5, 10001)


def _ratio(h, post):
    """Eq 7.3 in t = xi / nu for |Hpre| = h (callable on t >= 0); post: Hpost on the two
    fixed grids (spurious [1/2, 5/2], transfer [0, 5/2])."""
    t, t0 = _T_SPUR, _T_TRANSFER
    spur = np.sqrt(sum(h(np.abs(t - k)) ** 2 for k in (-2, -1, 1, 2))) * post[0]
    return np.trapezoid(spur, t) / np.trapezoid(np.abs(h(t0)) * post[1], t0)


def _supremum(method):
    """(max over low-pass cutoffs a of the ratio, the best a, |Hpost| on the grids): the
    supremum over monotone pre-sample MTFs <= 1, by a scan of a on [0.02, 5]."""
    post = (np.abs(_reconstruction_mtf(method, _T_SPUR)),
            np.abs(_reconstruction_mtf(method, _T_TRANSFER)))
    cut = np.linspace(0.02, 5.0, 250)
    values = [_ratio(lambda x, a=a: (x <= a).astype(float), post) for a in cut]
    i = int(np.argmax(values))
    return values[i], cut[i], post


@pytest.fixture(scope="module", params=["bicubic", "replicate"])
def bound(request):
    return (request.param, *_supremum(request.param))


def test_no_monotone_step_table_beats_the_low_pass_maximum(bound):
    """Random non-increasing step tables on [0, 4.5] (the convex set's interior) stay at or
    below the maximum over ideal low-pass cutoffs: the quasiconvexity argument, checked."""
    _method, sup, _a, post = bound
    rng = np.random.default_rng(11)
    edges = np.linspace(0.0, 4.5, 19)[1:]
    for _ in range(40):
        levels = np.sort(rng.uniform(0.0, 1.0, edges.size))[::-1]
        levels[0] = 1.0

        def h(x, levels=levels):
            return levels[np.minimum(np.searchsorted(edges, x), edges.size - 1)]
        assert _ratio(h, post) <= sup + 1e-9


def test_flat_pre_sample_mtf_attains_the_supremum(bound):
    """The maximising cutoff covers every replica read by Eq 7.3 (a >= 4.5 nu), so the
    supremum is the flat pre-sample MTF's ratio 2 int_{1/2}^{5/2} |P| / int_0^{5/2} |P|."""
    _method, sup, a, _post = bound
    assert a >= 4.0
    method = bound[0]
    t0, t1 = np.linspace(0.0, 2.5, 50001), np.linspace(0.5, 2.5, 40001)
    flat = (2 * np.trapezoid(np.abs(_reconstruction_mtf(method, t1)), t1)
            / np.trapezoid(np.abs(_reconstruction_mtf(method, t0)), t0))
    assert sup == pytest.approx(flat, abs=2e-4)


def _random_monotone_pre(rng, pitch):
    """A pre-sample chain whose magnitude does not increase on [0, 4.5/pitch], drawn at
    random (one structure, so one trace): diffraction, a detector whose first zero lies
    beyond 4.5/pitch, a Gaussian, a super-Gaussian, and a decreasing table."""
    nu = 1.0 / pitch
    return (Diffraction(4.0, 4.0 * rng.uniform(0.5, 20.0) * nu),  # cutoff D / lambda
            Detector(rng.uniform(0.0, 0.22) * pitch),
            Gaussian(rng.uniform(0.0, 0.3) * pitch),
            ProximityFocus(rng.uniform(0.5, 50.0) * nu, rng.uniform(0.8, 2.5)),
            Tabulated(np.sort(rng.uniform(0.0, 5.0 * nu, 6)),
                      np.sort(rng.uniform(0.05, 1.0, 6))[::-1]))


@eqx.filter_jit
def _package_srr(pre, post, pitch):
    return S.spurious_response_ratio(pre, post, pitch, Observer(), 5.0, 1e7)


@pytest.mark.slow
def test_package_sampling_factor_never_passes_the_bound(bound):
    """Eq 7.3/7.5 as implemented, on random monotone pre-sample chains with the
    reconstruction as the only post filter (eye MTF ~ 1 at magnification 1e7): the ratio
    stays below the supremum, and a nearly flat pre-sample MTF comes within 0.1 %."""
    method, sup, _a, _post = bound
    rng = np.random.default_rng(5)
    pitch = 0.34
    post = (Reconstruction(pitch, method),)
    for _ in range(6):
        srr = float(_package_srr(_random_monotone_pre(rng, pitch), post, pitch))
        assert 0.0 < srr <= sup + 1e-4
        assert float(S.sampling_factor(srr, srr)) >= 1.0 - 0.58 * sup - 1e-4
    flat = (Diffraction(4.0, 4e4 / pitch), Detector(0.0), Gaussian(0.0),
            ProximityFocus(1e6 / pitch, 2.0), Tabulated([0.0, 1.0], [1.0, 1.0]))
    nearly_flat = float(_package_srr(flat, post, pitch))
    assert nearly_flat == pytest.approx(sup, rel=1e-3)


@pytest.mark.slow
def test_exp36_small_fill_pre_sample_mtf_is_in_the_bounds_class():
    """The 1 um detector of Experiment 36 (with diffraction and Eq A-2) has a pre-sample
    magnitude that does not increase on [0, 4.5 nu], both axes: the bound applies to it."""
    from ttpjax.scenarios import load
    from ttpjax.system import chain_mtf

    imager = load("exp36-mwir", [("imager.fill_factor", 0.04)]).imager
    system = imager.system()
    for chain, pitch in zip((system.h_pre, system.v_pre), imager.sample_pitch_mrad()):
        f = np.linspace(0.0, 4.5, 4501) / float(pitch)
        mag = np.abs(np.asarray(chain_mtf(chain, f)))
        assert mag[0] == pytest.approx(1.0) and np.all(np.diff(mag) <= 1e-12)
