"""Property tests over every imager type: perturb each scenario's numeric imager keys inside
their validated domain and check what physics and the standards require of the outputs."""

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from ttpjax import scenarios
from ttpjax.design import get_value, numeric_paths, set_value
from ttpjax.params import ParameterError
from ttpjax.performance import evaluate

# A thermal scenario in the default run; every scenario with make test-slow.
DEFAULT = {"lwir-staring"}
NAMES = [n if n in DEFAULT else pytest.param(n, marks=pytest.mark.slow)
         for n in sorted(scenarios.available())]
RANGES = jnp.geomspace(0.1, 20.0, 8)


@pytest.mark.parametrize("name", NAMES)
def test_outputs_valid_over_each_imagers_domain(name):
    base = scenarios.load_config(name)
    paths = [p for p in numeric_paths(base) if get_value(base, p) > 0.0]

    def ok(path, k):
        try:
            scenarios.validate_config(set_value(base, path, get_value(base, path) * k))
            return True
        except ParameterError:
            return False

    # Factor range per key: down to 0.6 and up to 1.6 where that alone stays in the domain
    # (keys at a bound, e.g. transmission 1 or SCN_TMP tied to the target, keep factor 1).
    span = {p: (0.6 if ok(p, 0.6) else 1.0, 1.6 if ok(p, 1.6) else 1.0) for p in paths}

    @settings(max_examples=4, deadline=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    @given(st.lists(st.floats(0.0, 1.0), min_size=len(paths), max_size=len(paths)))
    def check(us):
        cfg = base
        for path, u in zip(paths, us):
            lo, hi = span[path]
            cfg = set_value(cfg, path, get_value(base, path) * (lo + u * (hi - lo)))
        try:
            cfg = scenarios.validate_config(cfg)
        except ParameterError:
            assume(False)  # outside the documented domain (e.g. detector > pitch)
        sc = scenarios.build(cfg)
        perf = evaluate(sc.imager, sc.target, sc.task, RANGES, atmosphere=sc.atmosphere,
                        enhancement=sc.enhancement)
        p = np.asarray(perf.probability)
        assert np.all(np.isfinite(p)) and np.all((p >= 0.0) & (p <= 1.0)), p
        assert np.all(np.diff(p) <= 1e-9), p  # P does not increase with range
        for field in ("ttp_h", "ttp_v", "srr_h", "srr_v", "n_sampled"):
            a = np.asarray(getattr(perf, field))
            assert np.all(np.isfinite(a)) and np.all(a >= 0.0), field

    check()
