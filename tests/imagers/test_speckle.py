"""Laser range-gated imager with speckle (TR-230 Appendix D): speckle PSD normalisation,
eye-space magnification, monotonicity in shots, validation and JAX-vs-reference parity."""

import dataclasses

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import ttpjax  # noqa: E402
from ttpjax.grids import default_grid  # noqa: E402
from ttpjax.imagers.speckle import (  # noqa: E402
    LaserGatedImager,
    SpecklePSD,
    image_field_deg,
    obscured_mtf_integral,
)
from ttpjax.mtf import ObscuredDiffraction  # noqa: E402
from ttpjax.params import ParameterError  # noqa: E402
from ttpjax.reference import imagers_thermal as RT  # noqa: E402
from ttpjax.reference.model import ReferenceSystem  # noqa: E402
from ttpjax.system import system_spec  # noqa: E402

GRID = default_grid()
TASK = ttpjax.Task(v50=28.0, ttpf="appendix-d")
RANGES = jnp.array([1.0, 3.0, 5.0, 7.5, 10.0, 15.0])


@eqx.filter_jit
def _curves(system, xi):
    return ttpjax.system_curves(system, GRID, frequency=xi)


def _perf(imager, contrast=0.37):
    return ttpjax.evaluate(imager, imager.target(contrast), TASK, RANGES)


def test_appendix_d_geometry():
    im = LaserGatedImager()
    # 31 mrad at the eye with M = 0.01028 R(m): 3.0156 m at every range
    assert float(im.target_size_m()) == pytest.approx(31.0 / 10.28, rel=1e-12)
    assert float(im.magnification_at(5.0)) == pytest.approx(51.4, rel=1e-12)
    assert float(image_field_deg(295, 200, 70.9, 38.1)) == pytest.approx(5.152, abs=1e-3)
    # display spot: exp(-pi (rho f_e)^2), rho = 0.306 mm at 38.1 cm, f_e = f / M
    s = im.system_at(2.0)
    f_e = 0.7
    rho = 0.306 / 381.0 * 1000.0  # mrad at the eye
    assert float(s.h_post[2](f_e * 20.56)) == pytest.approx(np.exp(-np.pi * (rho * f_e) ** 2),
                                                            rel=1e-12)
    # detector 13 um / 1250 mm = 0.0104 mrad
    assert float(s.h_post[1].width_mrad) == pytest.approx(0.0104)


def test_speckle_psd_normalisation():
    # int_0^inf MTF of an unobscured pupil is 4 f0 / (3 pi); obscured ones against quad.
    f0 = 125.0 / 1.57
    assert float(obscured_mtf_integral(ObscuredDiffraction(1.57, 125.0, 0.0))) == pytest.approx(
        4.0 * f0 / (3.0 * np.pi), rel=1e-7)
    for eps in (0.1, 0.3125, 0.6):
        assert float(obscured_mtf_integral(ObscuredDiffraction(1.57, 125.0, eps))) == \
            pytest.approx(RT._obscured_integral(1.57, 125.0, eps), rel=1e-6)
    # S_n/L integrates to 2 over all frequencies (Eq D.14), so unfiltered sigma^2/L^2 = 4/N
    psd = SpecklePSD(ObscuredDiffraction(1.57, 125.0, 0.3125))
    f = np.linspace(0.0, f0, 400_001)
    vals = np.asarray(eqx.filter_jit(lambda m, x: m(x))(psd, jnp.asarray(f)))
    total = 2.0 * np.trapezoid(vals**2, f)
    assert total == pytest.approx(2.0, rel=1e-6)


def test_noise_density_and_incoherent_mode():
    assert float(LaserGatedImager(shots=8.0).speckle_density()) == pytest.approx(1 / 8)
    assert float(LaserGatedImager.incoherent().speckle_density()) == 0.0
    cfg = LaserGatedImager.validate_config({"mode": "incoherent", "shots": 2})
    assert float(LaserGatedImager.from_config(cfg).speckle_density()) == 0.0


@pytest.mark.slow
def test_more_shots_cannot_lower_probability():
    perfs = [_perf(LaserGatedImager(shots=n)) for n in (1.0, 2.0, 8.0)]
    perfs.append(_perf(LaserGatedImager.incoherent()))
    p = np.stack([np.asarray(x.probability) for x in perfs])
    assert np.all(np.diff(p, axis=0) >= -1e-12)
    assert np.all(np.diff(p, axis=1) <= 1e-12)  # and P falls with range
    # N = 31 mrad x TTP at the eye: size TTP / R with size = 31/M per km
    x = perfs[0]
    m = 10.28 * np.asarray(RANGES)
    np.testing.assert_allclose(np.asarray(x.n_resolved), 31.0 * np.asarray(x.ttp) / m,
                               rtol=1e-12)
    assert np.all(np.asarray(x.srr_h) == 0.0)


@pytest.mark.parametrize(
    "changes, name",
    [
        ({"obscuration": 1.0}, "obscuration"),
        ({"shots": 0.5}, "shots"),
        ({"speckle_contrast": 1.5}, "speckle_contrast"),
        ({"aperture_mm": -1.0}, "aperture_mm"),
        ({"glare_fL": 6.0}, "glare_fL"),
    ],
)
def test_invalid_inputs_raise_naming_the_parameter(changes, name):
    with pytest.raises(ValueError, match=name):
        LaserGatedImager(**changes)


@pytest.mark.parametrize("changes, name", [({"shots": 0}, "shots"), ({"mode": "laser"}, "mode"),
                                           ({"obscuration": 1.0}, "obscuration")])
def test_invalid_config_raises(changes, name):
    with pytest.raises(ParameterError, match=name):
        LaserGatedImager.validate_config(changes)


def test_system_matches_reference():
    # Reference: quad noise bandwidths with the annular-pupil (circle-overlap) MTF and a quad
    # PSD normalisation. Agreement is set by the JAX log grid: < 1e-4 observed.
    rng = np.random.default_rng(11)
    designs = [LaserGatedImager(shots=2.0),
               LaserGatedImager(shots=float(rng.integers(1, 9)),
                                obscuration=rng.uniform(0.0, 0.5),
                                aperture_mm=rng.uniform(60.0, 200.0),
                                detector_um=rng.uniform(5.0, 25.0))]
    for im, r in zip(designs, (1.0, 7.5)):
        sys = im.system_at(r)
        rs = RT.laser_gated_system_spec(im.spec(), r)
        js = system_spec(sys)
        assert js["magnification"] == pytest.approx(rs["magnification"], rel=1e-12)
        assert js["noise"][0]["density"] == pytest.approx(rs["noise"][0]["density"], rel=1e-12)
        for a, b in zip(js["h_post"] + js["v_post"], rs["h_post"] + rs["v_post"]):
            assert a["kind"] == b["kind"]
            for k in a:
                if k != "kind":
                    assert a[k] == pytest.approx(b[k], rel=1e-12)
        xi = np.array([0.05, 0.2, 0.5]) * js["magnification"]
        ref = ReferenceSystem(rs, mtf_factory=RT.mtf_factory)
        c = _curves(sys, jnp.asarray(xi))
        j_h, j_v = (np.asarray(a) for a in ttpjax.ctf_sys(c))
        np.testing.assert_allclose(j_h, ref.ctf_sys_h(xi), rtol=5e-4)
        np.testing.assert_allclose(j_v, ref.ctf_sys_v(xi), rtol=5e-4)


def test_scenario_loads():
    from ttpjax import scenarios
    from ttpjax.imagers import REGISTRY

    REGISTRY.setdefault("laser-gated", LaserGatedImager)  # until the lead registers it
    sc = scenarios.load("lrg-speckle", ["imager.shots=8"])
    assert float(sc.imager.speckle_density()) == pytest.approx(1 / 8)
    assert float(sc.target.size_m) == pytest.approx(float(sc.imager.target_size_m()), rel=1e-12)
    sc = scenarios.load("lrg-speckle", ["imager.mode='incoherent'"])
    assert float(sc.imager.speckle_density()) == 0.0


@pytest.mark.slow
def test_gradient_finite(debug_nans):
    base = LaserGatedImager()
    tgt = base.target(0.37)

    def p(x):
        im = eqx.tree_at(lambda m: (m.shots, m.aperture_mm), base, (x[0], x[1]))
        return ttpjax.probability(im, tgt, TASK, RANGES)[2]

    g = np.asarray(jax.grad(p)(jnp.array([2.0, 125.0])))
    assert np.all(np.isfinite(g)) and g[0] > 0.0


def test_dataclass_fields_are_physical():
    names = {f.name for f in dataclasses.fields(LaserGatedImager())}
    assert {"shots", "speckle_contrast", "magnification_per_m"} <= names
