"""The eye (Appendix E): its MTF and its CTF in logs against the numpy reference path."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ttpjax import eye
from ttpjax.reference import eye as ref_eye
from ttpjax.system import Observer

F_EYE = np.concatenate([[0.0], np.geomspace(1e-4, 30.0, 300)])  # cy/mrad at the eye


@pytest.mark.parametrize("lum", [1e-3, 0.05, 5.0, 300.0])
@pytest.mark.parametrize("eyes", [1, 2])
def test_eye_mtf_matches_reference(lum, eyes):
    got = np.asarray(eye.eye_mtf(F_EYE, lum, eyes))
    want = ref_eye.eye_mtf(F_EYE, lum, eyes, "appendix-e")
    # exp(-x) carries x times the rounding of x: x reaches ~500 in the far tail
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-300)
    assert got[0] == 1.0


@pytest.mark.parametrize("lum", [1e-3, 5.0, 300.0])
@pytest.mark.parametrize("eyes", [1, 2])
def test_log_ctf_of_the_eye_matches_reference(lum, eyes):
    f = F_EYE[(F_EYE > 0.0) & (F_EYE < 5.0)]  # the reference overflows far beyond
    obs = Observer(field_deg=8.0, eyes=eyes)
    got = np.asarray(eye.observer_log_ctf(obs, f, lum, 3.0))
    want = np.log(ref_eye.ctf_eye(f, lum, 8.0, eyes, "barten"))
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(np.asarray(eye.observer_ctf(obs, f, lum, 3.0)), np.exp(want),
                               rtol=1e-12)
    fit = Observer(ctf_model="fit-5fl", mtf_model="fit-5fl")
    np.testing.assert_allclose(np.asarray(eye.observer_log_ctf(fit, f, 5.0, 4.0)),
                               np.log(ref_eye.ctf_eye(f, 5.0, model="fit-5fl", magnification=4.0)),
                               rtol=1e-13, atol=1e-13)


def test_eye_mtf_gradient_is_finite_at_zero_frequency():
    g = jax.grad(lambda f, lum: eye.eye_mtf(f, lum).sum(), argnums=(0, 1))(jnp.asarray(F_EYE), 5.0)
    assert np.all(np.isfinite(np.asarray(g[0]))) and np.isfinite(float(g[1]))
    assert float(g[0][0]) == 0.0
