"""Scenario input: hostile edits and malformed TOML fail with one-line ParameterErrors, what
validates builds, and the same scenario evaluates bit for bit the same twice."""

import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ttpjax import scenarios
from ttpjax.config_paths import set_value
from ttpjax.params import ParameterError

BASE = scenarios.read("report-4.5")


PATHS = ["name", "imager", "imager.type", "imager.noise_psd_fL2_s_mrad2", "imager.display",
         "imager.display.luminance_fL", "imager.h_pre", "imager.observer.eyes", "target",
         "target.size_m", "target.contrast", "task", "task.v50", "task.preset", "ranges",
         "ranges.km", "ranges.num", "atmosphere.sky_to_ground", "enhancement.mode",
         "imager.unknown_key", "extra"]


hostile = st.one_of(
    st.none(), st.booleans(), st.integers(-10**30, 10**30), st.floats(allow_nan=True),
    st.text(max_size=30), st.sampled_from(["nan", "inf", "-inf", "1e999", ""]),
    st.lists(st.floats(allow_nan=True), max_size=50),
    st.just([0.5] * 200_000),  # a huge array
    st.recursive(st.dictionaries(st.text(max_size=5), st.integers()),
                 lambda inner: st.dictionaries(st.text(max_size=5), inner), max_leaves=40),
)


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(PATHS), hostile), min_size=1, max_size=3))
def test_fuzzed_scenarios_fail_cleanly(edits):
    raw = BASE
    try:
        for path, value in edits:
            raw = set_value(raw, path, value, create=True)
        cfg = scenarios.validate_config(raw)
    except ParameterError as err:
        assert str(err) and "\n" not in str(err).strip()
        return
    scenarios.build(cfg)  # what validates must build


@settings(max_examples=100, deadline=None, derandomize=True)
@given(st.one_of(st.binary(max_size=300), st.text(max_size=300),
                 st.just("[a]\n" * 5000), st.just("x = [" * 2000)))
def test_fuzzed_toml_files_fail_cleanly(content):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.toml"
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
        with pytest.raises(ParameterError):
            scenarios.load(str(path))


def test_same_scenario_bit_identical_across_runs():
    a = scenarios.evaluate(scenarios.load("report-4.5"))
    b = scenarios.evaluate(scenarios.load("report-4.5"))
    assert np.array_equal(np.asarray(a.probability), np.asarray(b.probability))
    assert np.array_equal(np.asarray(a.ttp), np.asarray(b.ttp))
