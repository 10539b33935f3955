"""The System's shortcuts equal the plain formula: identity MTFs are left out of chains only
when their values are concrete, and an eager call's specialised System (identities pruned,
the Section 4.4 peak search decided) gives the fully traced model's curves."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ttpjax.mtf import Boost, Detector, Gaussian, Tabulated
from ttpjax.system import chain_mtf


def test_identity_components_are_left_out_only_when_concrete():
    f = jnp.linspace(0.0, 20.0, 57)
    det = Detector(0.05)
    assert Gaussian(0.0).is_identity() and Boost(1.0, 0.1).is_identity()
    assert not Gaussian(1e-3).is_identity() and not Boost(1.5, 0.1).is_identity()
    # values equal the product with the identities evaluated
    np.testing.assert_array_equal(np.asarray(chain_mtf((Gaussian(0.0), det, Boost(1.0, 0.1)), f)),
                                  np.asarray(det(f)))
    flags = {}

    def p(gain, sigma):
        chain = (Boost(gain, 0.1), Gaussian(sigma), det)
        flags["identity"] = [c.is_identity() for c in chain]
        return chain_mtf(chain, f).sum()

    # traced leaves (swept or differentiated) are never dropped: d/dgain at gain = 1
    g_gain, g_sigma = jax.grad(p, argnums=(0, 1))(1.0, 0.0)
    assert flags["identity"] == [False, False, False]
    want = np.sum((1.0 - np.cos(2 * np.pi * 0.1 * np.asarray(f))) / 2 * np.asarray(det(f)))
    assert float(g_gain) == pytest.approx(want, rel=1e-12)
    assert float(g_sigma) == 0.0  # d exp(-2 pi^2 s^2 f^2)/ds = 0 at s = 0

    @jax.jit
    def built_inside(x):
        chain = (Gaussian(0.0), Boost(1.0, x), det)
        flags["inside"] = [c.is_identity() for c in chain]
        return chain_mtf(chain, f)

    built_inside(0.1)
    assert flags["inside"] == [True, True, False]


def _small_system(gain_h):
    from ttpjax.system import NoiseSource, System

    post_h = (Boost(gain_h, 0.05), Gaussian(0.0), Detector(0.05))
    post_v = (Gaussian(0.0), Tabulated([2.0, 8.0], [0.9, 0.2]))
    return System(h_pre=(Detector(0.05),), h_post=post_h, v_pre=(Gaussian(0.02),),
                  v_post=post_v, noise=(NoiseSource(1e-5, post_h, post_v),),
                  luminance_fL=5.0, magnification=4.0)


@pytest.mark.slow
def test_evaluate_skips_identities_and_matches_the_fully_traced_model(monkeypatch):
    import equinox as eqx

    import ttpjax
    from ttpjax import mtf

    system, target, task = _small_system(1.0), ttpjax.Target(2.0, 0.3), ttpjax.Task(10.0)
    r = jnp.asarray([0.3, 1.0, 3.0])
    calls = []
    boost = mtf.Boost.__call__
    monkeypatch.setattr(mtf.Boost, "__call__", lambda self, f: calls.append(1) or boost(self, f))
    # every leaf traced: nothing is known, so the boost (gain 1) and the peak search run
    full = eqx.filter_jit(lambda s: ttpjax.evaluate(s, target, task, r))(system).probability
    assert calls
    calls.clear()
    # eager: the System is specialised on its concrete values
    eager = ttpjax.evaluate(system, target, task, r).probability
    assert not calls

    def p(lum):
        return ttpjax.evaluate(eqx.tree_at(lambda s: s.luminance_fL, system, lum), target, task,
                               r).probability

    traced = jax.jit(p)(5.0)
    assert not calls  # inside a trace the concrete gain 1 is seen, and the boost skipped
    np.testing.assert_allclose(np.asarray(eager), np.asarray(full), rtol=1e-13)
    np.testing.assert_allclose(np.asarray(traced), np.asarray(full), rtol=1e-13)


@pytest.mark.parametrize("gain_h", [1.0, 2.5])
def test_specialise_prunes_identities_and_decides_the_peak_search(gain_h):
    import ttpjax
    from ttpjax.ctf import system_curves
    from ttpjax.system import specialise

    system = _small_system(gain_h)
    s = specialise(system)
    assert [type(c).__name__ for c in s.h_post] == ["Boost"] * (gain_h > 1) + ["Detector"]
    assert [type(c).__name__ for c in s.v_post] == ["Tabulated"]
    assert s.noise[0].h_filters == s.h_post and s.noise[0].v_filters == s.v_post
    assert s.peak_search == (gain_h > 1, False)
    grid = ttpjax.default_grid()
    curves = jax.jit(system_curves, static_argnums=1)
    got, want = curves(s, grid), curves(system, grid)
    assert (float(got.gain) < 1.0) == (gain_h > 1)  # the boost's peak is normalised
    for name in ("gain", "mtf_h", "mtf_v", "noise_h", "noise_v", "log_eye_h", "log_eye_v"):
        np.testing.assert_allclose(np.asarray(getattr(got, name)),
                                   np.asarray(getattr(want, name)), rtol=1e-13, atol=0.0)




def test_a_common_structure_keeps_what_any_design_keeps_and_changes_no_curve():
    """One structure for a boost of gain 1 and one of 2.5: the union of what each keeps,
    with the peak search; the gain-1 design computes its own curves with it, and an eager
    call keeps the structure it was given."""
    import ttpjax
    from ttpjax.ctf import system_curves
    from ttpjax.system import common_structure, specialise, structure, with_structure

    plain, boosted = _small_system(1.0), _small_system(2.5)
    common = common_structure([structure(plain), structure(boosted)])
    assert common == structure(boosted)
    assert structure(plain) != common
    shared = with_structure(plain, common)
    assert [type(c).__name__ for c in shared.h_post] == ["Boost", "Detector"]
    assert shared.peak_search == (True, False)
    assert specialise(shared) is shared  # a fixed structure is kept
    grid = ttpjax.default_grid()
    curves = jax.jit(system_curves, static_argnums=1)
    got, want = curves(shared, grid), curves(plain, grid)
    for name in ("gain", "mtf_h", "mtf_v", "noise_h", "noise_v", "log_eye_h", "log_eye_v"):
        np.testing.assert_allclose(np.asarray(getattr(got, name)),
                                   np.asarray(getattr(want, name)), rtol=1e-13, atol=0.0)


def test_common_structure_refuses_systems_of_different_layouts():
    from ttpjax.system import common_structure, structure

    short = structure(_small_system(1.0))
    masks, noise, peak = short
    longer = ((masks[0] + (True,),) + masks[1:], noise, peak)
    with pytest.raises(ValueError, match="different layouts"):
        common_structure([short, longer])
