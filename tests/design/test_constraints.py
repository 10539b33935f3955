"""Couplings, constraints and penalties (ttpjax.design.constraints): a start that violates a
constraint, and constraint numbers as traced leaves (not part of the compiled structure)."""

import math

import equinox as eqx
import jax
import numpy as np
import pytest

from ttpjax import design
from ttpjax.config_paths import set_value
from ttpjax.scenarios import load_config


def test_constraint_violated_at_start_raises():
    cfg = load_config("exp25-mwir")  # 2 atan(256 x 30 um / (2 x 22 cm)) = 1.9998 deg
    fov = design.min_field_of_view(2.01)
    with pytest.raises(ValueError, match="minimum field of view"):
        design.Problem(cfg, "range@0.5", ["imager.f_number"], constraints=[fov])
    design.Problem(cfg, "range@0.5", ["imager.f_number"],
                   constraints=[design.min_field_of_view(1.99)])
    big = set_value(cfg, "imager.detector_um", 29.0)
    with pytest.raises(ValueError, match="detector no larger than its pitch"):
        design.Problem(big, "range@0.5", ["imager.pitch_um"],
                       constraints=[design.detector_within_pitch()],
                       bounds={"imager.pitch_um": (20.0, 40.0)}).check_feasible(
            np.array([28.0]))
    with pytest.raises(ValueError, match="derived"):
        design.Problem(cfg, "range@0.5", ["imager.focal_length_cm"],
                       constraints=[design.fixed_aperture()])


def test_constraint_numbers_are_not_part_of_the_structure():
    """Same constructor and paths, other numbers: the same static part (the jit cache key)
    and pytree structure, different array leaves."""
    pairs = [(design.min_field_of_view(30.0), design.min_field_of_view(35.0)),
             (design.max_array_size(1024), design.max_array_size(2048)),
             (design.max_aperture(10.0), design.max_aperture(12.0)),
             (design.fixed_aperture(11.0), design.fixed_aperture(12.0)),
             (design.fixed_focal_length(20.0), design.fixed_focal_length(25.0)),
             (design.aperture_penalty(0.1), design.aperture_penalty(0.3)),
             (design.bound_constraint("imager.f_number", 1.0, 4.0),
              design.bound_constraint("imager.f_number", 1.5, 3.0))]
    for a, b in pairs:
        (dyn_a, static_a), (dyn_b, static_b) = (eqx.partition(c, eqx.is_array) for c in (a, b))
        assert static_a == static_b and hash(static_a) == hash(static_b), a.name
        assert jax.tree_util.tree_structure(a) == jax.tree_util.tree_structure(b)
        leaves_a, leaves_b = jax.tree.leaves(dyn_a), jax.tree.leaves(dyn_b)
        assert leaves_a and not all(np.array_equal(x, y) for x, y in zip(leaves_a, leaves_b))
    assert design.min_field_of_view(35.0).describe.endswith(">= 35 deg")
    assert design.bound_constraint("imager.f_number", 1.5, 3.0).describe == \
        "1.5 <= imager.f_number <= 3"
    other_path = design.min_field_of_view(30.0, axis="v")
    assert eqx.partition(other_path, eqx.is_array)[1] != \
        eqx.partition(design.min_field_of_view(30.0), eqx.is_array)[1]


def test_min_field_of_view_is_the_exact_angle_in_degrees():
    """g = 2 atan(N p / 2 f) / FOV - 1, per axis (lwir-staring: 640 x 512, 15 um, 20 cm)."""
    cfg = load_config("lwir-staring")
    for axis, n in (("h", 640), ("v", 512)):
        fov = np.degrees(2.0 * np.arctan(n * 15e-4 / (2.0 * 20.0)))
        for want in (0.5 * fov, fov, 2.0 * fov):
            g = float(design.min_field_of_view(want, axis=axis).value(cfg))
            assert g == pytest.approx(fov / want - 1.0, rel=1e-12, abs=1e-15), (axis, want)
    for bad in (0.0, 180.0, -3.0):
        with pytest.raises(ValueError, match="0 < value < 180"):
            design.min_field_of_view(bad)
    with pytest.raises(ValueError, match="'h' or 'v'"):
        design.min_field_of_view(10.0, axis="x")


def test_max_array_for_field_inverts_the_field_of_view():
    """The pixels that cover a given field, N = 2 f tan(FOV/2) / p: at the field that
    lwir-staring's 640 x 15 um at 20 cm cover, exactly 640 (g = 0 at n_max = 640, and
    1 - 640 / n_max otherwise), and min_field_of_view agrees at that design."""
    cfg = load_config("lwir-staring")
    fov = float(np.degrees(2.0 * np.arctan(640 * 15e-4 / (2.0 * 20.0))))
    cfg = set_value(cfg, "imager.fov_h_deg", fov)
    for n_max in (320.0, 640.0, 1280.0):
        g = float(design.max_array_for_field(n_max).value(cfg))
        assert g == pytest.approx(1.0 - 640.0 / n_max, rel=1e-12, abs=1e-12)
    assert float(design.min_field_of_view(fov).value(cfg)) == pytest.approx(0.0, abs=1e-12)
    c = design.max_array_for_field(800.0)
    assert c.unit == "pixel" and "800" in c.describe
    # d g / d n_max = N / n_max^2 (the shadow price's factor)
    assert c.limit_derivative(cfg) == pytest.approx(640.0 / 800.0**2, rel=1e-9)


def test_config_constraints_build_the_same_objects():
    cfg = load_config("lwir-staring", ["constraints.min_fov_h_deg=2.5",
                                       "constraints.min_fov_v_deg=2.0",
                                       "constraints.fixed_aperture_mm=100",
                                       "constraints.max_aperture_mm=120",
                                       "constraints.max_f_number=4",
                                       "constraints.max_pixels=400000"])
    items = design.config_constraints(cfg)
    by_name = {c.name: c for c in items}
    assert set(by_name) == {"fixed aperture", "minimum field of view (h)",
                            "minimum field of view (v)", "maximum aperture",
                            "maximum F-number", "maximum pixel count"}
    assert isinstance(by_name["fixed aperture"], design.Coupling)
    f = 20.0  # cm; F/2 -> D = 10 cm
    checks = {"maximum aperture": 1.0 - (f / 2.0) / 12.0,
              "maximum F-number": 1.0 - 2.0 / 4.0,
              "maximum pixel count": 1.0 - 640 * 512 / 400000,
              "minimum field of view (v)":
                  np.degrees(2 * np.arctan(512 * 15e-4 / (2 * f))) / 2.0 - 1.0}
    for name, g in checks.items():
        assert float(by_name[name].value(cfg)) == pytest.approx(g, rel=1e-12), name
    coupled = by_name["fixed aperture"].apply(set_value(cfg, "imager.f_number", 1.5))
    assert float(coupled["imager"]["focal_length_cm"]) == pytest.approx(1.5 * 10.0)
    with pytest.raises(ValueError, match="min_fov_deg"):
        load_config("lwir-staring", ["constraints.min_fov_deg=3"])


def test_problem_takes_the_scenario_constraints():
    cfg = load_config("exp25-mwir", ["constraints.fixed_aperture_mm=110",
                                     "constraints.min_fov_h_deg=1.9"])
    prob = design.Problem(cfg, "range@0.5", ["imager.f_number"],
                          bounds={"imager.f_number": (1.0, 4.0)})
    assert [c.name for c in prob.spec.couplings] == ["fixed aperture"]
    assert [c.name for c in prob.spec.constraints] == ["minimum field of view (h)"]
    # F/2 at D = 11 cm: f = 22 cm, the scenario's own design
    assert prob.config_at([2.0])["imager"]["focal_length_cm"] == pytest.approx(22.0)
    assert prob.config_at([3.0])["imager"]["focal_length_cm"] == pytest.approx(33.0)
    with pytest.raises(ValueError, match="derived"):
        design.Problem(cfg, "range@0.5", ["imager.focal_length_cm"])
    generic = load_config("report-4.5", ["constraints.min_fov_h_deg=10"])
    with pytest.raises(ValueError, match="needs imager.pixels_h"):
        design.Problem(generic, "range@0.5", ["imager.display.magnification"])


def test_feasibility_over_a_grid():
    """A fixed 110 mm aperture: f = F# x 11 cm; FOV = 2 atan(0.768 cm / 2 f) >= 1.8 deg."""
    cfg = load_config("exp25-mwir", ["constraints.fixed_aperture_mm=110",
                                     "constraints.min_fov_h_deg=1.8"])
    f_number = np.linspace(1.2, 3.0, 10)
    out = design.feasibility(cfg, {"imager.f_number": f_number})
    focal = 11.0 * f_number
    np.testing.assert_allclose(out["derived"]["imager.focal_length_cm"], focal, rtol=1e-14)
    fov = np.degrees(2.0 * np.arctan(0.768 / (2.0 * focal)))
    np.testing.assert_allclose(out["g"]["minimum field of view (h)"], fov / 1.8 - 1.0,
                               rtol=1e-12)
    np.testing.assert_array_equal(out["feasible"], fov >= 1.8)
    assert out["feasible"].any() and not out["feasible"].all()
    with pytest.raises(ValueError, match="cannot also be swept"):
        design.feasibility(cfg, {"imager.focal_length_cm": focal})


def test_limit_derivatives_are_dg_d_limit():
    """dg/d(limit) of each constructor, analytic: g = FOV/c - 1 -> -FOV/c^2; g = 1 - N/c ->
    N/c^2; a constraint without a limit has none."""
    cfg = load_config("lwir-staring")  # 640 x 512, 15 um, 20 cm, F/2
    fov = float(np.degrees(2 * np.arctan(640 * 15e-4 / 40.0)))
    assert design.min_field_of_view(3.0).limit_derivative(cfg) == \
        pytest.approx(-fov / 9.0, rel=1e-12)
    assert design.max_pixels(4e5).limit_derivative(cfg) == \
        pytest.approx(640 * 512 / 4e5**2, rel=1e-12)
    assert design.max_f_number(4.0).limit_derivative(cfg) == pytest.approx(2.0 / 16.0)
    assert math.isnan(design.detector_within_pitch().limit_derivative(cfg))
