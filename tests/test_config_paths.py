"""The config-path grammar (ttpjax.config_paths): parsing, round trips, copy on write and
the one error format."""

import jax
import jax.numpy as jnp
import pytest

from ttpjax.config_paths import format_path, get_value, numeric_paths, parse_path, set_value
from ttpjax.params import ParameterError
from ttpjax.scenarios import load_config, read


@pytest.fixture(scope="module")
def r45():
    return load_config("report-4.5")


def test_parse_and_format_round_trip():
    cases = {"imager.display.luminance_fL": ("imager", "display", "luminance_fL"),
             "imager.h_pre[0].sigma_mrad": ("imager", "h_pre", 0, "sigma_mrad"),
             "imager.h_post[12].gain": ("imager", "h_post", 12, "gain"),
             "target.size_m": ("target", "size_m"),
             "imager.h_pre[1]": ("imager", "h_pre", 1)}
    for text, toks in cases.items():
        assert parse_path(text) == toks
        assert format_path(toks) == text
        assert parse_path(format_path(toks)) == toks
    # a digit-only dotted segment is the same list index
    assert parse_path("imager.h_pre.0.sigma_mrad") == cases["imager.h_pre[0].sigma_mrad"]
    assert format_path(parse_path("imager.h_pre.0.sigma_mrad")) == "imager.h_pre[0].sigma_mrad"


@pytest.mark.parametrize("bad", ["", ".imager", "imager.", "imager..f_number", "[0].gain",
                                 "imager.h_pre[0]gain", "imager.h_pre[x]", "imager.h_pre[-1]"])
def test_unparsable_paths(bad):
    with pytest.raises(ParameterError, match="config path"):
        parse_path(bad)
    with pytest.raises(ParameterError):
        parse_path(None)


def test_get_and_set_with_indices(r45):
    assert get_value(r45, "imager.h_pre[0].coef_mrad2") == 0.035  # report-4.5.toml
    assert get_value(r45, "imager.h_pre.0.coef_mrad2") == 0.035
    new = set_value(r45, "imager.h_pre[0].coef_mrad2", 0.05)
    assert get_value(new, "imager.h_pre.0.coef_mrad2") == 0.05
    assert get_value(r45, "imager.h_pre[0].coef_mrad2") == 0.035  # not mutated
    # copy on write: the path is copied, every other table is shared
    assert new["imager"] is not r45["imager"] and new["imager"]["h_pre"] is not \
        r45["imager"]["h_pre"]
    assert new["target"] is r45["target"] and new["imager"]["display"] is \
        r45["imager"]["display"]
    # a new key in an existing table is allowed
    assert set_value(r45, "imager.display.extra", 1.0)["imager"]["display"]["extra"] == 1.0


def test_create_missing_tables():
    raw = read("report-4.5")
    raw.pop("atmosphere", None)
    with pytest.raises(ParameterError, match="no such key 'atmosphere'"):
        set_value(raw, "atmosphere.extinction_per_km", 0.2)
    out = set_value(raw, "atmosphere.extinction_per_km", 0.2, create=True)
    assert out["atmosphere"] == {"extinction_per_km": 0.2} and "atmosphere" not in raw


def test_set_under_jit_with_tracers(r45):
    """set_value copies only the path, so it takes tracers (the design layer and sweeps)."""

    def f(x):
        cfg = set_value(r45, "imager.display.magnification", x)
        return get_value(cfg, "imager.display.magnification") * 2.0

    assert float(jax.jit(f)(jnp.asarray(3.0))) == 6.0


def test_one_error_format(r45):
    """Missing key: the path, the key, where, a difflib suggestion and the valid keys; index
    out of range: the valid indices; a value used as a table: says so."""
    with pytest.raises(ParameterError) as err:
        get_value(r45, "imager.display.magnificaton")
    msg = str(err.value)
    for needle in ("imager.display.magnificaton: no such key 'magnificaton' in "
                   "imager.display", "did you mean imager.display.magnification?",
                   "valid keys: ", "luminance_fL"):
        assert needle in msg, msg
    with pytest.raises(ParameterError, match=r"did you mean imager\.display\.magnification\?"):
        set_value(r45, "imager.dsplay.magnification", 1.0)
    with pytest.raises(ParameterError, match=r"index \[3\] out of range in imager.h_pre "
                                             r"\(length 1; valid indices: 0 to 0\)"):
        set_value(r45, "imager.h_pre[3].sigma_mrad", 1.0)
    with pytest.raises(ParameterError, match="out of range"):
        get_value(r45, "imager.h_pre.3.sigma_mrad")
    with pytest.raises(ParameterError, match="is a value"):
        get_value(r45, "imager.display.magnification.x")
    with pytest.raises(ParameterError, match="given for a list"):
        set_value(r45, "imager.h_pre.x", 1.0)
    for fn in (lambda: get_value(r45, "nothing"), lambda: set_value(r45, "nothing.x", 1.0)):
        with pytest.raises(ParameterError, match="no such key 'nothing' in the top level"):
            fn()


def test_numeric_paths_round_trip(r45):
    paths = numeric_paths(r45)
    assert "imager.display.luminance_fL" in paths and "imager.h_pre[0].coef_mrad2" in paths
    for p in paths:
        v = get_value(r45, p)
        assert isinstance(v, float)
        assert get_value(set_value(r45, p, v + 1.0), p) == v + 1.0
    assert set(numeric_paths(r45, None)) >= set(paths) | {"target.size_m"}
