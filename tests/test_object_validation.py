"""The Python object API validates like the scenario files: concrete field values are
checked at construction against the same Param tables, with the same one-line message;
tracers (jit, grad, vmap) pass unchecked."""

import dataclasses
import math
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ttpjax
from ttpjax import scenarios
from ttpjax.atmosphere import Atmosphere, ContrastEnhancement
from ttpjax.config_paths import set_value
from ttpjax.display import Display
from ttpjax.imagers import REGISTRY, LaserGatedImager
from ttpjax.imagers._base import field_params
from ttpjax.metric import ttpf
from ttpjax.params import ParameterError
from ttpjax.performance import Target, Task
from ttpjax.system import Observer

CONFIGS = {
    "thermal": {"f_number": 2.0, "focal_length_cm": 22.0, "pitch_um": 30.0,
                "dstar_cm_sqrtHz_per_W": 1e11, "display": {"luminance_fL": 5.0}},
    "reflective": {"focal_length_cm": 5.0, "f_number": 1.4, "pitch_h_um": 10.0,
                   "display": {"luminance_fL": 10.0}},
    "i2-direct": {"focal_length_cm": 2.5, "f_number": 1.2},
    "i2-ccd": {"focal_length_cm": 5.0, "f_number": 1.4, "pitch_h_um": 10.0,
               "display": {"luminance_fL": 10.0}},
    "ebccd": {"focal_length_cm": 5.0, "f_number": 1.4, "pitch_h_um": 10.0,
              "display": {"luminance_fL": 10.0}},
    "laser-gated": {},
    "generic": {"noise_psd_fL2_s_mrad2": 1e-5,
                "display": {"luminance_fL": 5.0, "magnification": 10.0}},
}


def base(kind):
    cls = REGISTRY[kind]
    return cls.from_config(cls.validate_config(CONFIGS[kind]))


def changed(kind, **changes):
    """A front end of ``kind`` rebuilt through its constructor with some fields changed."""
    obj = base(kind)
    fields = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    return type(obj)(**{**fields, **changes})


def _target_size():
    return Target(size_m=-3, contrast=0.2)


# (construction, the message's start "Class.field = value unit: why", the allowed range)
INVALID = [
    (_target_size, "Target.size_m = -3.0 m: out of range", "0 < value <= 1000 (in m)"),
    (lambda: Target(3.0, float("nan")), "Target.contrast = nan: must be finite",
     "0 < value <= 10"),
    (lambda: Target(3.0, 0.0), "Target.contrast = 0.0: out of range", "0 < value <= 10"),
    (lambda: Target.thermal(3.0, -2.0, 10.0), "Target.thermal.delta_t_K = -2.0 K",
     "0 < value <= 1000 (in K)"),
    (lambda: Task(-1.0), "Task.v50 = -1.0 cycles: out of range",
     "0 < value <= 1000 (in cycles)"),
    (lambda: Task(20.0, p_chance=1.0), "Task.p_chance = 1.0: out of range",
     "0 <= value < 1"),
    (lambda: Task(20.0, "nope"), "Task.ttpf = 'nope': unknown", "one of 'default'"),
    (lambda: Task.preset("spot"), "Task.preset = 'spot'", "one of "),
    (lambda: Atmosphere(-0.1), "Atmosphere.extinction_per_km = -0.1 1/km: out of range",
     "0 <= value <= 50 (in 1/km)"),
    (lambda: Atmosphere(0.1, 0.0), "Atmosphere.sky_to_ground = 0.0: out of range",
     "0 < value <= 1000"),
    (lambda: Atmosphere.from_transmission(1.5),
     "Atmosphere.from_transmission.transmission_per_km = 1.5: out of range",
     "0 < value <= 1"),
    (lambda: Atmosphere.from_transmission(0.0),
     "Atmosphere.from_transmission.transmission_per_km = 0.0", "0 < value <= 1"),
    (lambda: ContrastEnhancement("display", 1.5),
     "ContrastEnhancement.display_contrast = 1.5", "0 < value <= 1"),
    (lambda: ContrastEnhancement("fancy"), "ContrastEnhancement.mode = 'fancy'",
     "one of 'none', 'display', 'thermal-gain'"),
    (lambda: Display(0.0), "Display.luminance_fL = 0.0 fL: out of range",
     "0 < value <= 10000 (in fL)"),
    (lambda: Display(5.0, height_cm=-15.0), "Display.height_cm = -15.0 cm", "0 < value"),
    (lambda: Display(5.0, spot_sigma_cm=float("inf")),
     "Display.spot_sigma_cm = inf cm: must be finite", "0 <= value"),
    (lambda: Observer(field_deg=200.0), "Observer.field_deg = 200.0 deg: out of range",
     "0 < value <= 180 (in deg)"),
    (lambda: Observer(eyes=3), "Observer.eyes = 3: out of range", "1 <= value <= 2"),
    (lambda: changed("thermal", pitch_h_um=-30.0),
     "ThermalImager.pitch_h_um = -30.0 um: out of range", "0 < value <= 10000 (in um)"),
    (lambda: changed("thermal", optics_transmission=1.5),
     "ThermalImager.optics_transmission = 1.5", "0 < value <= 1"),
    (lambda: changed("thermal", fov_v_mrad=-1.0), "ThermalImager.fov_v_mrad = -1.0 mrad",
     "0 < value <= 3141.59 (in mrad)"),
    (lambda: changed("thermal", boost_gain=0.5), "ThermalImager.boost_gain = 0.5",
     "1 <= value <= 100"),
    (lambda: changed("reflective", fill_h=1.5), "ReflectiveCamera.fill_h = 1.5",
     "0 < value <= 1"),
    (lambda: changed("reflective", f_number=200.0), "ReflectiveCamera.f_number = 200.0",
     "0.5 <= value <= 100"),
    (lambda: changed("reflective", f_number=0.4), "ReflectiveCamera.f_number = 0.4",
     "0.5 <= value <= 100"),
    (lambda: changed("reflective", target_reflectance=np.r_[0.2, 1.2, np.full(98, 0.2)]),
     "ReflectiveCamera.target_reflectance[1] = 1.2", "0 <= value <= 1"),
    (lambda: changed("i2-direct", noise_factor=0.3), "DirectViewI2.noise_factor = 0.3",
     "1 <= value <= 100"),
    (lambda: changed("i2-direct", eyepiece_transmission=0.0),
     "DirectViewI2.eyepiece_transmission = 0.0", "0 < value <= 1"),
    (lambda: changed("i2-ccd", phosphor_wavelength_um=1.0),
     "I2CCDCamera.phosphor_wavelength_um = 1.0 um", "0.38 <= value <= 0.78 (in um)"),
    (lambda: changed("i2-ccd", illumination_scale=-1.0),
     "I2CCDCamera.illumination_scale = -1.0 fc", "0 < value <= 100000 (in fc)"),
    (lambda: changed("ebccd", electron_gain=0.5), "EBCCDCamera.electron_gain = 0.5 e/e",
     "1 <= value <= 1e+07"),
    (lambda: LaserGatedImager(obscuration=1.0),
     "LaserGatedImager.obscuration = 1.0", "0 <= value < 1"),
    (lambda: LaserGatedImager(shots=0.5), "LaserGatedImager.shots = 0.5",
     "1 <= value <= 100000"),
    (lambda: changed("generic", noise_psd=-1.0),
     "GenericImager.noise_psd = -1.0 fL^2 s mrad^2", "0 <= value <= 1e+06"),
    (lambda: changed("generic", contrast_gain=0.0), "GenericImager.contrast_gain = 0.0",
     "0 < value <= 1e+06"),
]


@pytest.mark.parametrize("build, start, allowed", INVALID,
                         ids=[s.split(" =")[0] for _, s, _ in INVALID])
def test_invalid_construction_names_field_value_and_range(build, start, allowed):
    with pytest.raises(ParameterError) as err:
        build()
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(start), msg
    assert f"allowed: {allowed}" in msg, msg


def test_object_and_file_messages_agree():
    """A file value and the object field it becomes fail with one message after the path."""
    with pytest.raises(ParameterError) as file_err:
        scenarios.load("lwir-staring", ["target.size_m=-3.0"])
    with pytest.raises(ParameterError) as obj_err:
        Target(-3.0, 0.2)
    assert str(file_err.value).startswith("target.size_m = ")
    assert str(file_err.value)[len("target."):] == str(obj_err.value)[len("Target."):]


def test_files_implying_invalid_objects_are_rejected():
    """A value derived from a file's keys obeys its table: the file is rejected."""
    geometry = ["imager.display.height_cm=150.0", "imager.display.viewing_distance_cm=3.81"]
    with pytest.raises(ParameterError, match=re.escape(
            "scenario: the keys imply an invalid model object: Observer.field_deg = ")):
        scenarios.load_config("lwir-staring", geometry)
    with pytest.raises(ParameterError, match=re.escape("Target.contrast = 15.0: out of range")):
        scenarios.load_config("lwir-staring", ["target.delta_t_K=300.0"])


CROSS = [
    (lambda: Display(5.0, glare_fL=6.0),
     "Display.glare_fL = 6.0 fL: must be below luminance_fL = 5.0 fL"),
    (lambda: changed("thermal", detector_h_um=31.0),
     "ThermalImager.detector_h_um = 31.0 um: must be <= pitch_h_um = 30.0 um"),
    (lambda: changed("thermal", integration_time_s=0.1),
     "ThermalImager.integration_time_s = 0.1 s: must be <= 1/frame_rate_hz"),
    (lambda: changed("thermal", wavelength_um=(5.0, 3.0)),
     "ThermalImager.wavelength_um = [5.0, 3.0] um: must be strictly increasing"),
    (lambda: changed("thermal", scan="parallel"), "ThermalImager.n_detectors: required"),
    (lambda: changed("reflective", wavelength_um=(0.5, 0.6)),
     "ReflectiveCamera.illumination: shape"),
    (lambda: changed("generic", glare_fL=5.0),
     "GenericImager.glare_fL = 5.0 fL: must be below luminance_fL = 5.0 fL"),
    (lambda: changed("generic", magnification=0.0),
     "GenericImager.magnification = 0.0: the generic imager needs a magnification > 0"),
    (lambda: LaserGatedImager(glare_fL=6.0),
     "LaserGatedImager.glare_fL = 6.0 fL: must be below luminance_fL = 5.0 fL"),
]


@pytest.mark.parametrize("build, start", CROSS, ids=[s.split(":")[0] for _, s in CROSS])
def test_cross_field_checks_apply_to_objects(build, start):
    with pytest.raises(ParameterError) as err:
        build()
    assert str(err.value).startswith(start), str(err.value)


def test_valid_and_boundary_constructions_pass():
    for kind in REGISTRY:
        base(kind)
    Target(1000.0, 10.0)
    Target.thermal(3.0, 2.0, 10.0)
    Task(20.0, p_chance=0.0)
    Task.preset("identify-9-target", mistakes=True)
    for name in ttpjax.metric.VARIANT_V50:
        Task.variant(name)
    Atmosphere(50.0, 1000.0)
    assert float(Atmosphere.from_transmission(1.0).extinction_per_km) == 0.0
    ContrastEnhancement("display", 1.0)
    Display(5.0, magnification=0.0, glare_fL=0.0, spot_sigma_cm=0.0)
    Observer(field_deg=180.0, eyes=1, ctf_model="fit-5fl", mtf_model="fit-5fl")
    changed("thermal", integration_time_s=1.0 / 60.0, diffraction_wavelength_um=None)


def test_every_front_end_field_is_bounded_by_a_param():
    """Each numeric field of each front end maps to a Param of its table (sub-objects and
    MTF chains check themselves)."""
    own = {"display", "observer", "h_pre", "h_post", "v_pre", "v_post"}
    for cls in REGISTRY.values():
        names = {f.name for f in dataclasses.fields(cls)} - own
        assert names <= set(field_params(cls)), (cls.__name__, names - set(field_params(cls)))


def test_batches_are_checked_elementwise():
    sizes = np.array([1.0, 2.0, -1.0, 4.0])
    with pytest.raises(ParameterError, match=re.escape("Target.size_m[2] = -1.0 m")):
        Target(sizes, 0.2)
    grid = np.full((2, 3), 0.3)
    grid[1, 0] = 11.0
    with pytest.raises(ParameterError, match=re.escape("Target.contrast[1, 0] = 11.0: out")):
        Target(3.0, jnp.asarray(grid))
    with pytest.raises(ParameterError, match=re.escape("ThermalImager.f_number[1] = nan")):
        changed("thermal", f_number=np.array([2.0, np.nan, 4.0]))
    ok = Target(jnp.linspace(1.0, 5.0, 5), np.full(5, 0.2))
    assert ok.size_m.shape == (5,)
    changed("thermal", f_number=np.array([1.5, 2.0, 4.0]))


def test_concrete_values_are_checked_inside_jit():
    with pytest.raises(ParameterError, match="Target.contrast = -1.0"):
        jax.jit(lambda s: Target(s, -1.0).size_m)(3.0)


def test_tracers_pass_grad_jit_vmap():
    # P (Eq 6.6 TTPF) from a Target and a Task built inside jit, differentiated in size
    def prob(size_m, ttp=6.0, range_km=2.0):
        target, task = Target(size_m, 0.2), Task(20.0)
        return ttpf(target.size_m * ttp / range_km, task.v50, task.ttpf)

    g = jax.jit(jax.grad(prob))(3.0)
    h = 1e-6
    assert math.isclose(float(g), float((prob(3.0 + h) - prob(3.0 - h)) / (2 * h)),
                        rel_tol=1e-6)
    p = jax.vmap(prob)(jnp.array([1.0, 3.0, 10.0]))
    assert p.shape == (3,) and bool(jnp.all(jnp.diff(p) > 0))
    # traced values outside the range are not checked (they are not known yet)
    assert bool(jnp.isfinite(jax.vmap(lambda s: Target(s, 0.2).size_m)(jnp.array([-1.0]))[0]))
    # a front end built from a config with a traced key (the design layer's path)
    cfg = scenarios.load_config("lwir-staring")

    def netd(f_number):
        return scenarios.build(set_value(cfg, "imager.f_number", f_number)).imager.netd_K()

    d = jax.jit(jax.grad(netd))(2.0)
    assert float(d) > 0.0  # a slower lens is noisier
    fs = jnp.array([1.5, 2.0, 3.0])
    assert jax.vmap(netd)(fs).shape == (3,)
    assert jax.vmap(lambda f: Atmosphere.from_transmission(f).extinction_per_km)(
        jnp.array([0.5, 0.9])).shape == (2,)
