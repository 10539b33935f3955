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
