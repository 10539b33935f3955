"""Couplings, constraints and penalties (ttpjax.design.constraints): a start that violates a
constraint, and constraint numbers as traced leaves (not part of the compiled structure)."""

import equinox as eqx
import jax
import numpy as np
import pytest

from ttpjax import design
from ttpjax.config_paths import set_value
from ttpjax.scenarios import load_config


def test_constraint_violated_at_start_raises():
    cfg = load_config("exp25-mwir")  # 256 x 30 um / 22 cm = 34.9 mrad
    fov = design.min_field_of_view(40.0)
    with pytest.raises(ValueError, match="minimum field of view"):
        design.Problem(cfg, "range@0.5", ["imager.f_number"], constraints=[fov])
    design.Problem(cfg, "range@0.5", ["imager.f_number"],
                   constraints=[design.min_field_of_view(30.0)])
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
    assert design.min_field_of_view(35.0).describe.endswith(">= 35 mrad")
    assert design.bound_constraint("imager.f_number", 1.5, 3.0).describe == \
        "1.5 <= imager.f_number <= 3"
    other_path = design.min_field_of_view(30.0, pixels="imager.pixels_h")
    assert eqx.partition(other_path, eqx.is_array)[1] != \
        eqx.partition(design.min_field_of_view(30.0), eqx.is_array)[1]
