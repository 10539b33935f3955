"""The generic imager over its documented domain: properties of P, TTP, SRR and CTF_sys,
finite gradients, noise that never helps, parity with the numpy reference on generated
designs, and a design evaluated alone equal to the same design inside a batch."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ttpjax
from ttpjax.mtf import Boost, Detector, Diffraction, Gaussian

RANGES = jnp.geomspace(0.05, 40.0, 16)

# One design = one vector (documented domain in the comments), so that a single jitted
# function serves every hypothesis example.
DOMAIN = [  # (name, low, high, log-uniform)
    ("pitch_mrad", 0.02, 0.2, True),
    ("f_eye_nyquist", 0.3, 3.0, True),  # half-sample frequency at the eye, cy/mrad
    ("cutoff_over_sample", 0.7, 3.0, False),  # optics cutoff D/lambda in units of 1/pitch
    ("fill", 0.05, 1.0, False),  # detector width / pitch
    ("jitter_frac", 0.0, 0.3, False),
    ("spot_frac", 0.05, 0.6, False),
    ("boost", 1.0, 4.0, False),
    ("density", 1e-9, 1e-3, True),  # noise PSD / L^2, s mrad^2
    ("luminance_fL", 1e-3, 1e3, True),  # the report's eye-model range
    ("glare_frac", 0.0, 0.5, False),
    ("contrast", 1e-3, 1.0, True),
    ("size_m", 0.5, 10.0, True),
    ("extinction_per_km", 0.0, 2.0, False),
    ("sky_to_ground", 1.0, 25.0, True),
    ("v50", 1.0, 40.0, True),
]
NAMES = [d[0] for d in DOMAIN]


def _value(u, low, high, log):
    if log:
        return math.exp(math.log(low) + u * (math.log(high) - math.log(low)))
    return low + u * (high - low)


design_vectors = st.lists(st.floats(0.0, 1.0), min_size=len(DOMAIN), max_size=len(DOMAIN)).map(
    lambda us: jnp.asarray([_value(u, lo, hi, lg) for u, (_, lo, hi, lg) in zip(us, DOMAIN)])
)


def _build(x):
    p = dict(zip(NAMES, x))
    pitch = p["pitch_mrad"]
    wavelength = 4.0
    aperture = p["cutoff_over_sample"] / pitch * wavelength
    pre = (Diffraction(wavelength, aperture), Detector(pitch * p["fill"]),
           Gaussian(pitch * p["jitter_frac"]))
    post = (Gaussian(pitch * p["spot_frac"]), Boost(p["boost"], pitch))
    lum = p["luminance_fL"]
    imager = ttpjax.GenericImager(
        h_pre=pre, h_post=post, v_pre=pre, v_post=post, noise_psd=p["density"] * lum**2,
        luminance_fL=lum, magnification=0.5 / pitch / p["f_eye_nyquist"],
        observer=ttpjax.Observer(field_deg=10.0), glare_fL=lum * p["glare_frac"],
        sample_pitch_h_mrad=pitch, sample_pitch_v_mrad=pitch,
    )
    target = ttpjax.Target(p["size_m"], p["contrast"])
    atm = ttpjax.Atmosphere(p["extinction_per_km"], p["sky_to_ground"])
    return imager, target, ttpjax.Task(p["v50"]), atm


@jax.jit
def _run(x):
    imager, target, task, atm = _build(x)
    perf = ttpjax.evaluate(imager, target, task, RANGES, atmosphere=atm)
    curves = ttpjax.system_curves(imager.system(), ttpjax.default_grid())
    h, v = ttpjax.ctf_sys(curves)
    return perf, curves, h

@jax.jit
def _p_mid(x):
    imager, target, task, atm = _build(x)
    return ttpjax.probability(imager, target, task, RANGES[7:8], atmosphere=atm)[0]


_grad_p = jax.jit(jax.grad(_p_mid))

PROPERTY = settings(max_examples=40, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.slow
@PROPERTY
@given(design_vectors)
def test_properties_over_domain(x):
    perf, curves, ctf_h = _run(x)
    p = np.asarray(perf.probability)
    assert np.all(np.isfinite(p)) and np.all((p >= 0.0) & (p <= 1.0))
    assert np.all(np.diff(p) <= 1e-12), "P must not increase with range"
    for name in ("ttp_h", "ttp_v", "n_sampled", "srr_h", "srr_v"):
        a = np.asarray(getattr(perf, name))
        assert np.all(np.isfinite(a)) and np.all(a >= 0.0), name
    # CTF_sys >= naked-eye CTF / |Hsys| wherever the system passes any signal (kappa = 1).
    h = np.abs(np.asarray(curves.mtf_h))
    ok = (h > 1e-12) & (np.asarray(ctf_h) < 1e300)
    naked = np.asarray(curves.ctf_eye)[ok] / h[ok]
    assert np.all(np.asarray(ctf_h)[ok] >= naked * (1 - 1e-12))
    g = np.asarray(_grad_p(x))
    assert np.all(np.isfinite(g)), dict(zip(NAMES, g))


@pytest.mark.slow
@PROPERTY
@given(design_vectors, st.floats(1.01, 100.0))
def test_more_noise_never_raises_probability(x, factor):
    i = NAMES.index("density")
    noisier = x.at[i].multiply(factor)
    p0 = np.asarray(_run(x)[0].probability)
    p1 = np.asarray(_run(noisier)[0].probability)
    assert np.all(p1 <= p0 + 1e-12)


@settings(max_examples=3, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@pytest.mark.slow
@given(design_vectors)
def test_parity_with_reference_on_generated_designs(x):
    import ttpjax.reference.model as ref
    from ttpjax.system import system_spec

    imager, target, task, atm = _build(x)
    perf = _run(x)[0]
    p = dict(zip(NAMES, np.asarray(x)))
    rp = ref.performance(
        system_spec(imager.system()), {"size_m": p["size_m"], "contrast": p["contrast"]},
        {"extinction_per_km": p["extinction_per_km"], "sky_to_ground": p["sky_to_ground"]},
        {"mode": "none", "display_contrast": 0.5},
        {"v50": p["v50"], "ttpf": "default", "p_chance": 0.0, "mistakes": False},
        np.asarray(RANGES[::5]),
    )
    # Same tolerances and reasons as the parity registry (tests/reference/test_parity.py).
    np.testing.assert_allclose(np.asarray(perf.ttp[::5]), rp["ttp"], rtol=5e-5, atol=1e-9)
    np.testing.assert_allclose(np.asarray(perf.probability[::5]), rp["probability"], atol=2e-5)


# --- edge cases --------------------------------------------------------------------------

def _report():
    return ttpjax.report_4_5_imager(sampled=True)


# --- hostile scenario input ----------------------------------------------------------


# --- reproducibility ------------------------------------------------------------------


@pytest.mark.slow
def test_a_design_alone_equals_the_same_design_inside_a_batch():
    rng = np.random.default_rng(7)
    xs = jnp.asarray([[_value(u, lo, hi, lg)
                       for u, (_, lo, hi, lg) in zip(rng.uniform(size=len(DOMAIN)), DOMAIN)]
                      for _ in range(64)])
    batched = jax.jit(jax.vmap(lambda x: _run(x)[0].probability))(xs)
    alone = _run(xs[17])[0].probability  # the properties' compiled function
    np.testing.assert_allclose(np.asarray(alone), np.asarray(batched[17]), rtol=1e-12,
                               atol=1e-300)
