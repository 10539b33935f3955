"""The TTPF's inverse (metric.ttpf_cycles): the cycles at which each variant gives p.

Checked against the TTPF itself (Eqs 6.6-6.7, A-3 to A-5, D.24) at probabilities from
1e-12 to 1 - 1e-12, against an independent bracketing root of its logit (scipy's brentq), and at
p = 0.5, where every variant has x = 1: N = V50 + its shift.
"""

import numpy as np
import pytest
from scipy.optimize import brentq

from ttpjax import metric as M

PS = np.concatenate([np.logspace(-12, -1, 12), np.linspace(0.05, 0.95, 19),
                     1.0 - np.logspace(-1, -12, 12)])
V50 = 17.0


@pytest.mark.parametrize("variant", M.TTPF_VARIANTS)
@pytest.mark.parametrize("xp", ["numpy", "jax"])
def test_ttpf_of_its_inverse_is_p(variant, xp):
    import jax.numpy as jnp

    n = M.ttpf_cycles(PS, V50, variant, xp=np) if xp == "numpy" else \
        np.asarray(M.ttpf_cycles(jnp.asarray(PS), V50, variant))
    p = np.asarray(M.ttpf(n, V50, variant))
    # dP = P (1 - P) E dN/(N - shift): N is known to an ulp, which a shifted variant
    # divides by N - shift (small at small p); near 1, p itself is only known to an ulp
    shift, e0, e1 = M.TTPF_FORMS[variant]
    x = (n - shift) / V50
    rounding = 4.0 * np.spacing(n) / (n - shift)
    tol = PS * (1.0 - PS) * (e0 + e1 * x) * (1e-14 + rounding) + 2.0 * np.spacing(PS)
    assert np.all(np.abs(p - PS) <= tol)


@pytest.mark.parametrize("variant", M.TTPF_VARIANTS)
def test_inverse_equals_a_bracketing_root_of_the_ttpf(variant):
    """The root of E ln x = ln(p/(1 - p)) (the TTPF's logit, Eq 6.6: P = x^E/(1 + x^E)),
    found by bisection-safe brentq on N instead of Newton on ln x."""
    shift, e0, e1 = M.TTPF_FORMS[variant]

    def logit_gap(n, p):
        x = (n - shift) / V50
        return (e0 + e1 * x) * np.log(x) - (np.log(p) - np.log1p(-p))

    for p in PS:
        ref = brentq(logit_gap, shift + 1e-15 * V50, shift + 1e4, args=(p,), xtol=1e-300,
                     rtol=1e-15, maxiter=500)
        assert float(M.ttpf_cycles(np.float64(p), V50, variant, xp=np)) == pytest.approx(
            ref, rel=1e-13)


@pytest.mark.parametrize("variant", M.TTPF_VARIANTS)
def test_half_probability_is_at_v50_plus_the_shift(variant):
    shift = M.TTPF_FORMS[variant][0]
    assert float(M.ttpf_cycles(np.float64(0.5), V50, variant, xp=np)) == pytest.approx(
        V50 + shift, rel=1e-15)
