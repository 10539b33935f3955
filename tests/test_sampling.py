"""The SRR quadrature (ttpjax.sampling): its rule against exact integrals, and SRR values
and derivatives against the adaptive-quadrature reference path (Eq 7.3)."""

from __future__ import annotations

import math
import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import quad

import ttpjax  # noqa: F401  (x64)
import ttpjax.reference.model as rm
from ttpjax import sampling as S
from ttpjax.mtf import Detector
from ttpjax.performance import as_system
from ttpjax.scenarios import build, load_config
from ttpjax.system import system_spec

SAMPLED_SCENARIOS = ("exp25-mwir", "exp36-mwir", "lwir-staring", "vis-ccd-day", "i2-ccd")


def _rule(per_nu):
    t, _u, _ext, weights, _wl, _k = S._srr_rule.__wrapped__(per_nu)
    return t, weights


def _abs_int(f, per_nu):
    t, weights = _rule(per_nu)
    return float(S.abs_integral(jnp.asarray(f(t)), weights, 1.0 / per_nu))


def test_rule_is_exact_for_cubics_on_every_panel():
    """Every interval's stencil (interior and one-sided) integrates cubics exactly."""
    rng = np.random.default_rng(3)
    for per_nu in (6, 20, 60):
        for _ in range(5):
            c = rng.uniform(-1.0, 1.0, 4)
            c[0] = 30.0  # > sum |c_i| 2.5^i: positive on [1/2, 5/2], no sign change
            f = np.polynomial.Polynomial(c)
            exact = f.integ()(2.5) - f.integ()(0.5)
            assert _abs_int(f, per_nu) == pytest.approx(exact, rel=1e-13)


def test_sign_changes_are_split_at_the_root():
    """|q| of a cubic with roots between nodes: the split at the local cubic's root is
    exact up to Newton's convergence; without the split the error would be O(h^2)."""
    roots = (0.731, 1.4142, 2.2718)  # none on a node of per_nu = 20
    q = np.polynomial.Polynomial.fromroots(roots)
    anti = q.integ()
    pts = (0.5, *roots, 2.5)
    exact = sum(abs(anti(b) - anti(a)) for a, b in zip(pts[:-1], pts[1:]))
    assert _abs_int(q, 20) == pytest.approx(exact, rel=1e-12)


@pytest.mark.parametrize("fn", [lambda t: np.cos(3.0 * t), lambda t: np.exp(-t) * np.sinc(1.3 * t)])
def test_rule_converges_at_fourth_order_across_sign_changes(fn):
    """Smooth integrands with sign changes: error falls ~16x per halving of the step."""
    exact = quad(lambda t: abs(fn(t)), 0.5, 2.5, limit=400,
                 points=[k / 1.3 for k in (1, 2, 3)] + [math.pi / 6 * k for k in (1, 3, 5)])[0]
    e1, e2 = (abs(_abs_int(fn, p) / exact - 1.0) for p in (20, 40))
    assert e2 < 1e-6 and e1 / e2 > 10.0


def test_gradient_through_a_moving_root():
    """d/dr int_{1/2}^{5/2} |t - r| dt = 2r - 3 (the root's own derivative drops out)."""
    t, weights = _rule(20)
    g = jax.grad(lambda r: S.abs_integral(jnp.asarray(t) - r, weights, 1.0 / 20))
    for r in (0.93, 1.517, 2.2):
        assert float(g(r)) == pytest.approx(2.0 * r - 3.0, rel=1e-12, abs=1e-12)


def _systems():
    return {name: as_system(build(load_config(name)).imager) for name in SAMPLED_SCENARIOS}


def _srr(system, pre=None, pitch=None):
    return S.spurious_response_ratio(
        system.h_pre if pre is None else pre, system.h_post,
        system.sample_pitch_h_mrad if pitch is None else pitch,
        system.observer, system.luminance_fL, system.magnification)


@pytest.fixture(scope="module")
def sampled():
    return _systems()


def test_srr_matches_the_reference_on_the_sampled_scenarios(sampled):
    """SRR_H of every embedded sampled scenario (tabulated display MTFs, e-zoom FIRs,
    boost, CCD transfer) within 5e-5 of the reference's adaptive quadrature (measured:
    <= 2.7e-5, the Exp 25 display table's kinks; 1e-5 and below elsewhere)."""
    for name, system in sampled.items():
        want = rm.ReferenceSystem(system_spec(system)).srr_h()
        assert float(_srr(system)) == pytest.approx(want, rel=5e-5), name


@pytest.mark.slow
def test_srr_gradients_match_reference_differences(sampled):
    """dSRR/d(detector width) and dSRR/d(pitch) of lwir-staring against central differences
    of the reference SRR (quadrature at 1e-13), to 2e-5 relative: the moving sinc zeros
    are split exactly, so the derivative keeps the rule's order."""
    system = sampled["lwir-staring"]
    det = next(i for i, c in enumerate(system.h_pre) if isinstance(c, Detector))
    w0 = float(system.h_pre[det].width_mrad)
    p0 = float(system.sample_pitch_h_mrad)

    def pre_with(w):
        return tuple(Detector(w) if i == det else c for i, c in enumerate(system.h_pre))

    def ref(w, p):
        s = eqx.tree_at(lambda x: (x.h_pre, x.sample_pitch_h_mrad), system, (pre_with(w), p))
        return rm.ReferenceSystem(system_spec(s)).srr_h()

    g_w, g_p = jax.grad(lambda w, p: _srr(system, pre_with(w), p), argnums=(0, 1))(w0, p0)
    saved = rm._EPSREL_METRIC
    rm._EPSREL_METRIC = 1e-13
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            hw, hp = 1e-4 * w0, 1e-4 * p0
            fd_w = (ref(w0 + hw, p0) - ref(w0 - hw, p0)) / (2 * hw)
            fd_p = (ref(w0, p0 + hp) - ref(w0, p0 - hp)) / (2 * hp)
    finally:
        rm._EPSREL_METRIC = saved
    assert float(g_w) == pytest.approx(fd_w, rel=2e-5)
    assert float(g_p) == pytest.approx(fd_p, rel=2e-5)


def test_srr_rule_rejects_bad_node_counts():
    with pytest.raises(ValueError, match="per_nu"):
        S._srr_rule.__wrapped__(7)
