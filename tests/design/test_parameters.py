"""Free parameters (ttpjax.design.parameters): indexed paths as parameters, the Gaussian
sigma rewrite, default bounds and the unit-box transforms."""

import math

import pytest

from ttpjax import design
from ttpjax.config_paths import get_value, numeric_paths, parse_path, set_value
from ttpjax.scenarios import load_config


def test_paths_with_indices():
    cfg = load_config("report-4.5")
    assert parse_path("imager.h_post[1].gain") == ("imager", "h_post", 1, "gain")
    new = set_value(cfg, "imager.h_pre[0].coef_mrad2", 0.05)
    assert get_value(new, "imager.h_pre[0].coef_mrad2") == 0.05
    assert get_value(cfg, "imager.h_pre[0].coef_mrad2") == 0.035  # not mutated
    with pytest.raises(ValueError, match="no such key"):
        get_value(cfg, "imager.display.brightness")
    with pytest.raises(ValueError, match="out of range"):
        set_value(cfg, "imager.h_pre[3].sigma_mrad", 1.0)
    paths = numeric_paths(cfg)
    assert "imager.display.luminance_fL" in paths and "imager.h_pre[0].coef_mrad2" in paths
    # a coef_mrad2 Gaussian freed by its sigma is rewritten to the same MTF
    p = design.Problem(cfg, "range@0.5", ["imager.h_pre[0].sigma_mrad"])
    assert p.start[0] == pytest.approx(math.sqrt(0.035 / (2 * math.pi**2)))


def test_bounds_and_transforms():
    cfg = load_config("report-4.5")
    lo, hi = design.default_bounds(cfg, "imager.display.luminance_fL")
    assert (lo, hi) == (0.5, 50.0)
    (fp,) = design.free_params(cfg, ["imager.display.luminance_fL"])
    assert fp.transform == "log"
    assert float(fp.from_unit(fp.to_unit(7.0))) == pytest.approx(7.0)
    with pytest.raises(ValueError, match="outside its bounds"):
        design.free_params(cfg, ["imager.display.luminance_fL"],
                           {"imager.display.luminance_fL": (6.0, 9.0)})
    with pytest.raises(ValueError, match="not free"):
        design.free_params(cfg, ["imager.display.luminance_fL"], {"imager.x": (1, 2)})


@pytest.mark.parametrize("free, tied", [
    ("imager.scn_tmp_K", "target.scene_contrast_temperature_K"),
    ("target.scene_contrast_temperature_K", "imager.scn_tmp_K"),
])
def test_free_scn_tmp_sets_both_keys_of_the_quantity(free, tied):
    """SCN_TMP is held twice, in the thermal noise (imager.scn_tmp_K, Eqs 9.11-9.12) and in
    the target contrast Delta T / (2 SCN_TMP) (Section 9.3): freeing either key sets both, so
    the traced design is the scenario the validation accepts with that SCN_TMP. (The
    gradient against the reference path: tests/design/test_reference_gradients.py.)"""
    from ttpjax.scenarios import build, read, validate_config

    cfg = load_config("lwir-staring")
    prob = design.Problem(cfg, "probability@3", [free])
    at = prob.config_at([12.5])
    assert get_value(at, free) == 12.5 and get_value(at, tied) == 12.5
    sc = build(at)
    assert float(sc.target.contrast) == pytest.approx(4.0 / (2.0 * 12.5), rel=1e-15)
    assert float(sc.imager.scn_tmp_K) == 12.5
    raw = read("lwir-staring")
    raw["imager"]["scn_tmp_K"] = 12.5
    raw["target"].pop("scene_contrast_temperature_K")
    assert at == design.plain_config(validate_config(raw))  # the validated scenario


def test_both_keys_of_scn_tmp_cannot_be_free():
    cfg = load_config("lwir-staring")
    both = ["imager.scn_tmp_K", "target.scene_contrast_temperature_K"]
    for call in (lambda: design.Problem(cfg, "probability@3", both),
                 lambda: design.check_params(cfg, both)):
        with pytest.raises(ValueError, match=r"imager\.scn_tmp_K and target\.scene_contrast_"
                                              r"temperature_K are both free.*SCN_TMP"):
            call()


def test_scn_tmp_of_a_contrast_target_sets_the_imager_only():
    """A thermal imager with a target given by its contrast has no target SCN_TMP: freeing
    imager.scn_tmp_K changes the noise only."""
    from ttpjax.scenarios import read, validate_config

    raw = read("lwir-staring")
    raw["target"] = {"size_m": 3.11, "contrast": 0.2}
    cfg = validate_config(raw)
    at = design.Problem(cfg, "probability@3", ["imager.scn_tmp_K"]).config_at([12.5])
    assert at["imager"]["scn_tmp_K"] == 12.5 and at["target"] == cfg["target"]
