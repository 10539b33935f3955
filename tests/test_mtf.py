"""Component MTFs: JAX vs numpy reference, analytic checks, gradients, specs, validation."""

import jax

jax.config.update("jax_enable_x64", True)

import importlib.util  # noqa: E402
import pathlib  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from ttpjax import mtf as M  # noqa: E402

REF_PATH = pathlib.Path(__file__).resolve().parents[1] / "ttpjax" / "reference" / "mtf.py"


def _load_reference():
    """Load ttpjax/reference/mtf.py as a standalone module (it must not need jax)."""
    spec = importlib.util.spec_from_file_location("_ref_mtf_standalone", REF_PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


ref = _load_reference()


class J:
    """Jitted view of a component (attribute access passes through)."""

    def __init__(self, m):
        self.m = m

    def __call__(self, f):
        return _call(self.m, jnp.asarray(f, dtype=float))

    def __getattr__(self, k):
        return getattr(self.m, k)


# Jitted evaluators: one XLA compile per component instead of one per eager primitive.
_call = jax.jit(lambda m, f: m(f))
# gradient w.r.t. (every leaf, f) at each of a batch of frequencies
_grads = jax.jit(jax.vmap(jax.grad(lambda m, f: m(f), argnums=(0, 1)), in_axes=(None, 0)))

# (name, component, critical frequencies: cutoffs, zeros, region boundaries, cy/mrad)
CASES = [
    ("gaussian", M.Gaussian(0.2), [1.0, 5.0]),
    ("jitter", M.jitter(0.05), [3.0]),
    ("display_spot", M.display_spot(0.306, 38.1, 2.0), [1.0]),
    ("detector", M.Detector(0.1), [10.0, 20.0]),
    ("detector_size", M.Detector.from_size(13.0, 125.0), [96.15]),
    ("sample_hold", M.SampleHold(0.12), [1 / 0.12]),
    ("diffraction", M.Diffraction(4.0, 100.0), [25.0, 30.0]),
    ("diffraction_optics", M.Diffraction.from_optics(10.0, 22.0, 2.0), [11.0]),
    ("obscured_0", M.ObscuredDiffraction(1.57, 125.0, 0.0), [125 / 1.57 / 2, 125 / 1.57]),
    (
        "obscured_d",
        M.ObscuredDiffraction(1.57, 125.0, 0.3125),
        [f * 125 / 1.57 for f in (0.3125, (1 - 0.3125) / 2, (1 + 0.3125) / 2, 1.0)],
    ),
    ("obscured_big", M.ObscuredDiffraction(1.0, 10.0, 0.8), [1.0, 8.0, 9.0, 10.0]),
    ("electronic", M.ElectronicFilter(3.0, 2.0), [3.0]),
    ("electronic_frac", M.ElectronicFilter.from_cutoff_fraction(1.2, 0.136, 1.0), [4.41]),
    ("cte", M.ChargeTransfer(500.0, 0.9999, 0.136), [1 / 0.136, 0.5 / 0.136]),
    ("pseudo_interlace", M.PseudoInterlace(0.136), [0.5 / 0.136, 1 / 0.136]),
    ("fiber", M.FiberTaper(8.0), [8.0]),
    ("fiber_from", M.FiberTaper.from_fiber(6.0, 10.0), [10.0]),
    ("proximity", M.ProximityFocus(), [25.5]),
    ("proximity_img", M.ProximityFocus.from_image_plane(20.4, 1.64, 1250.0), [25.5]),
    (
        "tabulated",
        M.Tabulated([0.1, 0.2, 0.4, 0.8, 1.4], [0.98, 0.94, 0.77, 0.35, 0.04]),
        [0.1, 0.2, 1.4],
    ),
    ("tabulated_hold", M.Tabulated([0.0, 1.0, 2.0], [1.0, 0.5, 0.1], False), [1.0, 2.0]),
    ("replicate", M.Reconstruction(0.25, "replicate"), [4.0, 2.0]),
    ("bilinear", M.Reconstruction(0.25, "bilinear"), [4.0, 2.0]),
    ("bicubic", M.Reconstruction(0.25, "bicubic"), [4.0, 2.0, 8.0]),
    ("fir_a1", M.Reconstruction.eq_a1(0.25), [2.0, 4.0]),
    ("fir_even", M.Reconstruction(0.1, "fir", [0.25, 0.75, 0.75, 0.25]), [5.0]),
    ("boost", M.Boost(3.0, 0.136), [0.5 / 0.136, 1 / 0.136]),
    ("boost_unit", M.Boost(1.0, 0.136), [0.5 / 0.136]),
    ("smear", M.Smear(20.0, 1 / 60), [3.0, 6.0]),  # zeros at k / (v t) = 3k cy/mrad
    ("smear_zero", M.Smear(0.0, 1 / 60), [3.0]),
    # first zeros of J0 at 2 pi a f = 2.405, 5.520; 25 is past the series/Hankel switch
    ("vibration", M.Vibration(0.1), [2.405 / (0.2 * np.pi), 5.520 / (0.2 * np.pi),
                                     25.0 / (0.2 * np.pi)]),
]
IDS = [c[0] for c in CASES]


def _pad(crit, n=4):
    """Critical points padded to a fixed count, so every case has the same array shapes."""
    return list(crit) + [crit[-1]] * (n - len(crit))


def _freqs(crit):
    """Dense grid incl. 0, negative f, the critical points and well beyond the last one."""
    crit = _pad(crit)
    top = 2.5 * max(crit)
    grid = np.linspace(0.0, top, 257)
    return np.concatenate([grid, -grid[1:40:7], np.asarray(crit, float)])


@pytest.mark.parametrize("name,comp,crit", CASES, ids=IDS)
def test_parity_with_reference(name, comp, crit):
    f = _freqs(crit)
    got = np.asarray(_call(comp, jnp.asarray(f)))
    want = ref.from_spec(comp.spec())(f)
    assert got.shape == want.shape == f.shape
    assert np.all(np.isfinite(got))
    # Closed forms agree to rounding (1e-12). Obscured aperture: D.8 vs circle-overlap
    # areas, both ~1e-13 near the region edges (arccos of nearly +-1). Bicubic: closed form
    # vs QUADPACK cosine-weighted quadrature (epsabs 1e-14 per piece).
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-11)
    assert got[0] == pytest.approx(1.0, abs=1e-12)  # f = 0: every component is normalised


@pytest.mark.parametrize("name,comp,crit", CASES, ids=IDS)
def test_even(name, comp, crit):
    f = jnp.asarray(_freqs(crit))
    np.testing.assert_allclose(np.asarray(_call(comp, -f)), np.asarray(_call(comp, f)), atol=1e-15)


@pytest.mark.parametrize("name,comp,crit", CASES, ids=IDS)
def test_finite_gradients(name, comp, crit, debug_nans):
    # f = 0, each critical frequency, just inside/outside it, and far beyond; jax_debug_nans
    # is on, so a NaN even in a masked-out branch fails the test.
    c = np.asarray(_pad(crit), float)
    pts = jnp.asarray(np.concatenate([[0.0], c, c * (1 + 1e-7), c * (1 - 1e-7), [3 * c.max()]]))
    g_leaf, g_f = _grads(comp, pts)
    for leaf in jax.tree_util.tree_leaves(g_leaf):
        assert np.all(np.isfinite(np.asarray(leaf))), (name, g_leaf)
    assert np.all(np.isfinite(np.asarray(g_f))), (name, g_f)


@pytest.mark.parametrize("name,comp,crit", CASES, ids=IDS)
def test_spec_round_trip(name, comp, crit):
    s = comp.spec()
    assert isinstance(s["kind"], str)
    for k, v in s.items():
        assert isinstance(v, (str, float, bool, list)), (k, type(v))
    again = M.from_spec(s)
    assert type(again) is type(comp)
    assert again.spec() == s
    f = jnp.asarray(_freqs(crit))
    np.testing.assert_array_equal(np.asarray(_call(again, f)), np.asarray(_call(comp, f)))


def test_every_kind_has_a_case_and_a_reference():
    kinds = {c[1].spec()["kind"] for c in CASES}
    assert kinds == set(M.KINDS) == set(ref.KINDS)


# ----------------------------------------------------------------------------- analytic


def test_diffraction_zero_at_and_beyond_cutoff():
    m = J(M.Diffraction(4.0, 100.0))
    assert float(m.cutoff_cy_mrad) == 25.0
    assert float(m(25.0)) == 0.0
    assert np.all(np.asarray(m(jnp.array([25.0001, 30.0, 1e3]))) == 0.0)
    assert 0.0 < float(m(24.999)) < 1e-5
    # the slope at Q -> 1 vanishes (d/dQ = -(4/pi) sqrt(1-Q^2)), and is -4/pi at Q = 0+
    assert float(jax.grad(m)(25.0)) == 0.0
    q_slope = float(jax.grad(m)(1e-9)) * 25.0
    assert q_slope == pytest.approx(-4 / np.pi, rel=1e-6)
    # e.g. Q = 1/2: (2/pi)(pi/3 - sqrt(3)/4)
    assert float(m(12.5)) == pytest.approx((2 / np.pi) * (np.pi / 3 - np.sqrt(3) / 4), rel=1e-14)


def test_obscured_reduces_to_unobscured():
    f = jnp.linspace(0.0, 120.0, 501)
    a = J(M.ObscuredDiffraction(1.57, 125.0, 0.0))(f)
    b = J(M.Diffraction(1.57, 125.0))(f)
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=0, atol=1e-15)
    # and continuously: a tiny obscuration changes it by O(eps^2)
    c = J(M.ObscuredDiffraction(1.57, 125.0, 1e-4))(f)
    assert np.max(np.abs(np.asarray(c - b))) < 1e-7


def test_obscured_zero_beyond_cutoff_and_gradient_in_eps():
    m = J(M.ObscuredDiffraction(1.57, 125.0, 0.3125))
    f0 = 125.0 / 1.57
    assert float(m(f0)) == pytest.approx(0.0, abs=1e-15)
    assert np.all(np.asarray(m(jnp.array([1.0001 * f0, 2 * f0]))) == 0.0)
    # obscuration lifts high frequencies and lowers mid frequencies (known behaviour)
    m0 = J(M.Diffraction(1.57, 125.0))
    assert float(m(0.9 * f0)) > float(m0(0.9 * f0))
    assert float(m(0.3 * f0)) < float(m0(0.3 * f0))
    # d/d eps at eps = 0 is finite (0: B and C are O(eps^2))
    g = jax.jit(jax.grad(lambda e: J(M.ObscuredDiffraction(1.57, 125.0, e))(30.0)))(0.0)
    assert float(g) == pytest.approx(0.0, abs=1e-12)
    # gradient matches a central difference at the report's eps
    fd = (
        J(M.ObscuredDiffraction(1.57, 125.0, 0.3125 + 1e-6))(50.0)
        - J(M.ObscuredDiffraction(1.57, 125.0, 0.3125 - 1e-6))(50.0)
    ) / 2e-6
    g = jax.jit(jax.grad(lambda e: J(M.ObscuredDiffraction(1.57, 125.0, e))(50.0)))(0.3125)
    assert float(g) == pytest.approx(float(fd), rel=1e-6)


def test_replicate_first_zero_and_bilinear_square():
    p = 0.25
    rep = J(M.Reconstruction(p, "replicate"))
    assert abs(float(rep(1 / p))) < 1e-15
    assert float(rep(0.5 / p)) == pytest.approx(2 / np.pi, rel=1e-14)
    f = jnp.linspace(0, 10, 101)
    bil = J(M.Reconstruction(p, "bilinear"))
    np.testing.assert_allclose(np.asarray(bil(f)), np.asarray(rep(f)) ** 2, atol=1e-15)


def test_bicubic_keys_properties():
    p = 1.0
    m = J(M.Reconstruction(p, "bicubic"))
    # zeros at every nonzero integer multiple of the sample frequency (interpolating kernel)
    assert np.max(np.abs(np.asarray(m(jnp.array([1.0, 2.0, 3.0]))))) < 1e-15
    # half-sample value 16 (3 sin(pi/2)... ) = (2/pi)^3 * (3 * 2/pi) = 48/pi^4
    assert float(m(0.5)) == pytest.approx(48 / np.pi**4, rel=1e-14)
    # Taylor near 0: 1 - w^4/80 with w = 2 pi u (no w^2 term)
    u = 1e-3
    assert float(m(u)) == pytest.approx(1 - (2 * np.pi * u) ** 4 / 80, abs=1e-15)


def test_fir_eq_a1_reading():
    p = 0.2
    m = J(M.Reconstruction.eq_a1(p))
    assert m.spec()["pitch_mrad"] == pytest.approx(p / 2)
    assert m.spec()["taps"][5] == 1.0
    assert float(m(0.0)) == pytest.approx(1.0)
    assert float(m(0.5 / p)) == pytest.approx(1 / 2.004, rel=1e-12)  # half-sample: 1/2
    assert abs(float(m(1 / p))) < 0.0025  # first sampling replica suppressed
    # in-between phase only (the printed taps) is the half-pixel interpolator
    half = J(M.Reconstruction(p / 2, "fir", list(M.EQ_A1_TAPS)))
    assert abs(float(half(0.5 / p))) < 1e-15


def test_fiber_taper_limit_and_app_e_coefficient():
    pitch_um, f0_cm = 6.0, 10.0
    m = J(M.FiberTaper.from_fiber(pitch_um, f0_cm))
    flim = 6.0 * f0_cm / pitch_um
    assert float(m.limit_cy_mrad) == pytest.approx(flim)
    assert float(m(flim)) == pytest.approx(0.03, rel=1e-14)
    coef = 10000 * pitch_um**2 * np.log(0.03) / (600 * f0_cm) ** 2  # App E 4 as printed
    f = jnp.linspace(0, 30, 31)
    np.testing.assert_allclose(np.asarray(m(f)), np.exp(coef * np.asarray(f) ** 2), rtol=1e-13)


def test_proximity_focus_units():
    m = J(M.ProximityFocus())
    assert m.spec() == {"kind": "proximity_focus", "beta_cy_mrad": 25.5, "gamma": 1.64}
    assert float(m(25.5)) == pytest.approx(np.exp(-1.0))
    img = J(M.ProximityFocus.from_image_plane(20.4, 1.64, 1250.0))
    assert float(img.beta_cy_mrad) == pytest.approx(25.5)


def test_boost_identity_and_gain():
    p = 0.136
    f = jnp.linspace(0, 20, 201)
    np.testing.assert_array_equal(np.asarray(M.Boost(1.0, p)(f)), 1.0)
    assert float(M.Boost(4.0, p)(0.5 / p)) == pytest.approx(4.0, rel=1e-14)
    assert float(M.Boost(4.0, p)(1 / p)) == pytest.approx(1.0, abs=1e-14)
    assert float(jax.jit(jax.grad(lambda g: J(M.Boost(g, p))(0.5 / p)))(2.0)) == pytest.approx(1.0)


def test_simple_closed_forms():
    assert float(M.ElectronicFilter(3.0, 2.0)(3.0)) == pytest.approx(1 / np.sqrt(2))
    assert float(M.ElectronicFilter.from_cutoff_fraction(1.0, 0.1).cutoff_cy_mrad) == 5.0
    assert float(M.PseudoInterlace(0.2)(2.5)) == pytest.approx(0.0, abs=1e-15)
    cte = J(M.ChargeTransfer(1000.0, 0.9999, 0.1))
    assert float(cte(5.0)) == pytest.approx(np.exp(-0.2), rel=1e-10)
    assert float(cte(10.0)) == pytest.approx(1.0)
    assert float(M.Detector.from_size(13.0, 125.0).width_mrad) == pytest.approx(0.0104)
    assert float(M.Diffraction.from_optics(4.0, 22.0, 2.0).aperture_mm) == pytest.approx(110.0)
    spot = J(M.display_spot(0.306, 38.1, 1.0))
    rho = 0.306 / 381.0 * 1000.0
    assert float(spot(1.0)) == pytest.approx(np.exp(-np.pi * rho**2), rel=1e-13)


def test_tabulated_interpolation_and_hold():
    m = J(M.Tabulated([0.1, 0.2, 0.4], [0.9, 0.8, 0.5]))
    assert float(m(0.05)) == pytest.approx(0.95)  # linear ramp to 1 at f = 0
    assert float(m(0.3)) == pytest.approx(0.65)
    assert float(m(5.0)) == pytest.approx(0.5)  # last value held
    held = J(M.Tabulated([0.1, 0.2, 0.4], [0.9, 0.8, 0.5], unity_at_zero=False))
    assert float(held(0.0)) == pytest.approx(0.9)


J0_FIRST_ZEROS = (2.404825557695773, 5.520078110286311, 8.653727912911013)  # A&S Table 9.5


def test_smear_zeros_sign_and_identity():
    v, t = 20.0, 1 / 60  # smear length v t = 1/3 mrad: zeros at f = k / (v t)
    m = J(M.Smear(v, t))
    for k in (1, 2, 3):
        assert float(m(k / (v * t))) == pytest.approx(0.0, abs=1e-15)
    # between the first two zeros sinc is negative (phase reversal), never below -0.2172
    f = jnp.linspace(1.0 / (v * t), 2.0 / (v * t), 101)[1:-1]
    assert np.all(np.asarray(m(f)) < 0.0) and float(np.min(np.asarray(m(f)))) > -0.2173
    assert float(m(0.5 / (v * t))) == pytest.approx(2.0 / np.pi, rel=1e-14)  # sinc(1/2)
    assert not M.Smear.may_exceed_one and not M.Vibration.may_exceed_one
    assert M.Smear(0.0, t).is_identity() and M.Smear(v, 0.0).is_identity()
    assert not M.Smear(v, t).is_identity()


def test_vibration_zeros_and_identity():
    a = 0.1
    m = J(M.Vibration(a))
    for z in J0_FIRST_ZEROS:  # to J0's absolute accuracy, a few ulp of the terms it sums
        assert float(m(z / (2 * np.pi * a))) == pytest.approx(0.0, abs=3e-14)
    # first minimum J0(3.8317) = -0.40276 (A&S Table 9.5: J1's first zero, J0 there)
    assert float(m(3.831705970207512 / (2 * np.pi * a))) == pytest.approx(
        -0.4027593957025531, rel=1e-12)
    assert M.Vibration(0.0).is_identity() and not M.Vibration(a).is_identity()
    # exact derivative: d/da J0(2 pi a f) = -2 pi f J1(2 pi a f)
    f = 2.0
    g = float(jax.jit(jax.grad(lambda amp: M.Vibration(amp)(f)))(a))
    from scipy.special import j1
    assert g == pytest.approx(-2 * np.pi * f * j1(2 * np.pi * a * f), rel=1e-12)


# ----------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "build,word",
    [
        (lambda: M.Gaussian(-0.1), "sigma_mrad"),
        (lambda: M.Detector(-1.0), "width_mrad"),
        (lambda: M.SampleHold(-1.0), "pitch_mrad"),
        (lambda: M.Diffraction(0.0, 10.0), "wavelength_um"),
        (lambda: M.Diffraction(1.0, -10.0), "aperture_mm"),
        (lambda: M.ObscuredDiffraction(1.0, 10.0, 1.0), "obscuration"),
        (lambda: M.ObscuredDiffraction(1.0, 10.0, -0.1), "obscuration"),
        (lambda: M.ElectronicFilter(0.0, 1.0), "cutoff_cy_mrad"),
        (lambda: M.ElectronicFilter(1.0, -1.0), "poles"),
        (lambda: M.ChargeTransfer(10.0, 1.5, 0.1), "efficiency"),
        (lambda: M.PseudoInterlace(-0.1), "spacing_mrad"),
        (lambda: M.FiberTaper(0.0), "limit_cy_mrad"),
        (lambda: M.ProximityFocus(25.5, 0.0), "gamma"),
        (lambda: M.Tabulated([0.2, 0.1], [1.0, 0.5]), "freq_cy_mrad"),
        (lambda: M.Tabulated([0.1, 0.2], [1.0]), "mtf"),
        (lambda: M.Reconstruction(0.1, "lanczos"), "lanczos"),
        (lambda: M.Reconstruction(0.1, "fir"), "taps"),
        (lambda: M.Reconstruction(0.1, "fir", [1.0, 2.0]), "symmetric"),
        (lambda: M.Reconstruction(-0.1, "replicate"), "pitch_mrad"),
        (lambda: M.Boost(0.5, 0.1), "gain"),
        (lambda: M.Smear(-1.0, 0.01), "rate_mrad_per_s"),
        (lambda: M.Smear(1.0, -0.01), "time_s"),
        (lambda: M.Vibration(-0.1), "amplitude_mrad"),
    ],
)
def test_validation(build, word):
    with pytest.raises(ValueError, match=word):
        build()


def test_validation_skipped_for_tracers():
    # vmap/grad through the constructor must work (no concrete check on tracers)
    ws = jnp.array([0.1, 0.2, 0.3])
    out = jax.jit(jax.vmap(lambda w: M.Detector(w)(2.0)))(ws)
    np.testing.assert_allclose(np.asarray(out), np.sinc(2.0 * np.asarray(ws)), atol=1e-15)
    g = jax.jit(jax.grad(lambda e: M.ObscuredDiffraction(1.57, 125.0, e)(20.0)))(0.3)
    assert np.isfinite(float(g))
    out = jax.jit(lambda g: M.Boost(g, 0.1)(5.0))(2.0)
    assert float(out) == pytest.approx(2.0)


def test_reference_unknown_kind():
    with pytest.raises(ValueError, match=r"'nope'.*gaussian"):
        ref.from_spec({"kind": "nope"})
    with pytest.raises(ValueError, match="nope"):
        M.from_spec({"kind": "nope"})
    with pytest.raises(ValueError, match="lanczos"):
        ref.from_spec({"kind": "reconstruction", "method": "lanczos", "pitch_mrad": 1.0})


def test_reference_has_no_jax():
    code = (
        "import importlib.util, sys\n"
        f"s = importlib.util.spec_from_file_location('r', {str(REF_PATH)!r})\n"
        "m = importlib.util.module_from_spec(s); s.loader.exec_module(m)\n"
        "m.from_spec({'kind': 'reconstruction', 'method': 'bicubic', 'pitch_mrad': 1.0})([0.3])\n"
        "assert not any(k == 'jax' or k.startswith('jax.') for k in sys.modules), 'jax imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    assert "import jax" not in REF_PATH.read_text()
    text = REF_PATH.read_text()
    assert "import ttpjax" not in text and "from ttpjax" not in text and "from ." not in text


def test_tabulated_may_exceed_one_reads_its_table():
    x = [0.5, 1.0, 2.0]
    assert not M.Tabulated(x, [0.9, 0.5, 0.0]).may_exceed_one
    assert M.Tabulated(x, [1.2, 0.5, 0.0]).may_exceed_one
    assert M.Tabulated(x, [0.5, -1.1, 0.0]).may_exceed_one
    flag = {}

    @jax.jit
    def traced(y):
        flag["v"] = M.Tabulated(jnp.asarray(x), y).may_exceed_one
        return y

    traced(jnp.asarray([0.9, 0.5, 0.0]))
    assert flag["v"] is True


def test_reconstruction_overshoots_only_with_negative_taps():
    assert not M.Reconstruction(0.1).may_exceed_one
    assert not M.Reconstruction(0.1, "fir", [1.0, 1.0]).may_exceed_one
    eq_a1 = M.Reconstruction.eq_a1(0.2)
    assert eq_a1.may_exceed_one  # Eq A-1 has negative taps
    f = jnp.linspace(0.0, 40.0, 4001)
    assert float(jnp.max(jnp.abs(M.Reconstruction(0.1, "fir", [0.3, 1.0, 0.3])(f)))) <= 1.0 + 1e-15
