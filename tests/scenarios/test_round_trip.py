"""A scenario written out by ttpjax (``ttpjax.scenarios.to_toml``) and read back is the same
config, value for value, and gives bit-identical results."""

import numpy as np
import pytest
import tomllib
from hypothesis import given, settings
from hypothesis import strategies as st

from ttpjax import scenarios as S
from ttpjax.config_paths import format_path, get_value, numeric_paths, set_value


@pytest.mark.parametrize("name", sorted(S.available()))
def test_every_embedded_scenario_round_trips(name):
    cfg = S.load_config(name)
    again = S.validate_config(tomllib.loads(S.to_toml(cfg)))
    assert again == cfg
    assert S.to_toml(again) == S.to_toml(cfg)


@pytest.mark.slow  # equal configs build equal models; this runs them (two compiles)
@pytest.mark.parametrize("name", ["report-4.5", "exp25-mwir"])
def test_results_are_bit_identical(name):
    cfg = S.load_config(name)
    again = S.validate_config(tomllib.loads(S.to_toml(cfg)))
    a, b = S.evaluate(S.build(cfg)), S.evaluate(S.build(again))
    for field in ("probability", "ttp", "srr_h", "srr_v"):
        assert np.array_equal(np.asarray(getattr(a, field)), np.asarray(getattr(b, field)))


_FLOAT_KEYS = {name: [p for p in numeric_paths(S.load_config(name), "imager")
                      if isinstance(get_value(S.load_config(name), p), float)]
               for name in S.available()}


@settings(max_examples=200, deadline=None)
@given(name=st.sampled_from(sorted(S.available())), data=st.data())
def test_any_float_value_round_trips_exactly(name, data):
    """Every finite float64 (subnormals, 17 significant digits, huge exponents) at any
    numeric key survives the TOML text exactly (the file layer, before validation)."""
    cfg = S.load_config(name)
    path = data.draw(st.sampled_from(_FLOAT_KEYS[name]))
    value = data.draw(st.floats(allow_nan=False, allow_infinity=False))
    changed = set_value(cfg, path, value)
    back = tomllib.loads(S.to_toml(changed))
    assert get_value(back, path) == value
    assert back == changed, format_path(path)


def test_non_finite_values_are_refused():
    cfg = set_value(S.load_config("report-4.5"), "target.size_m", float("inf"))
    with pytest.raises(ValueError, match=r"target\.size_m = inf: a scenario holds finite"):
        S.to_toml(cfg)


def test_cli_dump_reads_back_to_the_same_results(tmp_path, monkeypatch, capsys):
    """``ttpjax evaluate --dump``: the file it writes, evaluated again, prints the same JSON."""
    import json

    from ttpjax.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["evaluate", "report-4.5", "--set", "target.size_m=4.5", "--dump", "d.toml",
                 "--json"]) == 0
    first = json.loads(capsys.readouterr().out)
    assert main(["evaluate", "d.toml", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == first
    assert S.load_config("d.toml") == S.load_config("report-4.5", ["target.size_m=4.5"])
