"""ttpjax.sweep: chunked sweeps equal per-design evaluation, compile once, shard over devices."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import ttpjax
from ttpjax import scenarios
from ttpjax.config_paths import set_value
from ttpjax.params import ParameterError
from ttpjax.sweep import DEFAULT_CHUNK, chunk_width, compile_sweep, full_factorial, sweep

GRID = ttpjax.make_grid(128)  # a coarser grid than the default keeps compiles short
SWEEP = {
    "imager.display.magnification": np.array([6.0, 8.0, 10.0, 12.5, 14.0, 9.0, 7.5]),
    "imager.h_pre.0.coef_mrad2": np.array([0.02, 0.03, 0.035, 0.04, 0.05, 0.06, 0.045]),
    "target.contrast": np.array([0.1, 0.2, 0.3, 0.15, 0.25, 0.35, 0.05]),
}


@pytest.fixture(scope="module")
def config():
    return scenarios.load_config("report-4.5")


@pytest.fixture(scope="module")
def swept(config):
    out = sweep(config, SWEEP, chunk_size=3, progress=False, frequency_grid=GRID,
                outputs=("probability", "probability_measured", "n_resolved", "ttp_h", "ttp_v",
                         "srr_h"))
    return out, dict(sweep.last_info)


def test_chunked_sweep_equals_direct_evaluation(config, swept):
    out, info = swept
    assert info["chunks"] == 3 and info["chunk_size"] == 3  # 7 designs: the last chunk padded
    assert out["probability"].shape == (7, 32) and out["srr_h"].shape == (7,)
    for i in range(7):
        cfg = config
        for path, col in SWEEP.items():
            if path == "imager.h_pre.0.coef_mrad2":
                tables = [dict(t) for t in cfg["imager"]["h_pre"]]
                tables[0]["coef_mrad2"] = float(col[i])
                cfg = set_value(cfg, "imager.h_pre", tables)
            else:
                cfg = set_value(cfg, path, float(col[i]))
        perf = scenarios.evaluate(scenarios.build(cfg), grid=GRID)
        for key in ("probability", "probability_measured", "n_resolved", "ttp_h", "ttp_v"):
            np.testing.assert_allclose(out[key][i], np.asarray(getattr(perf, key)), rtol=1e-12,
                                       atol=1e-300, err_msg=key)
        np.testing.assert_allclose(out["srr_h"][i], float(perf.srr_h[0]), rtol=1e-12)
    for path, col in SWEEP.items():
        np.testing.assert_array_equal(out[path], col)
    np.testing.assert_array_equal(out["range_km"], np.asarray(scenarios.build(config).range_km))


def test_compiles_once_across_chunks(swept):
    _, info = swept
    assert info["compiles"] == 1 and info["chunks"] > 1


def test_chunks_handed_out_and_taken_back(config, swept):
    """on_chunk sees every chunk as it finishes; chunks given back as done are not computed
    again, and the result is the same to the last bit."""
    out, _ = swept
    keys = ("probability", "probability_measured", "n_resolved", "ttp_h", "ttp_v", "srr_h")
    fn = compile_sweep(config, list(SWEEP), chunk_size=3, grid=GRID, outputs=keys)
    theta = np.stack(list(SWEEP.values()), axis=1)
    seen, calls = {}, []
    first = fn.run(theta, on_chunk=lambda i, chunk: seen.__setitem__(i, chunk))
    assert sorted(seen) == [0, 1, 2] and len(seen[2]["probability"]) == 1  # padding dropped
    real = fn.compiled
    fn.compiled = lambda params: (calls.append(1), real(params))[1]
    again = fn.run(theta, done={0: seen[0], 2: seen[2]})
    assert len(calls) == 1  # chunk 1 only
    for k in keys:
        assert np.array_equal(first[k], out[k]) and np.array_equal(again[k], out[k]), k
    with pytest.raises(ParameterError, match=r"done chunks \[3\]: this sweep has chunks 0 to 2"):
        fn.run(theta, done={3: seen[0]})
    with pytest.raises(ParameterError, match=r"done chunk 2: needs 'probability' with 1 rows"):
        fn.run(theta, done={2: seen[0]})
    assert chunk_width(7, 3) == 3 and chunk_width(7, 3, n_devices=2) == 4
    assert chunk_width(5, None) == 5 and chunk_width(500, None) == DEFAULT_CHUNK


def test_full_factorial_and_errors(config):
    grid = full_factorial({"a.b": (0.0, 1.0, 3), "c": (5.0, 6.0, 2)})
    np.testing.assert_array_equal(grid["a.b"], [0, 0, 0.5, 0.5, 1, 1])
    np.testing.assert_array_equal(grid["c"], [5, 6, 5, 6, 5, 6])
    with pytest.raises(ParameterError, match="numeric"):
        sweep(config, {"imager.observer.ctf_model": [1.0]}, progress=False)
    with pytest.raises(ParameterError, match="no such key"):
        sweep(config, {"imager.nope": [1.0]}, progress=False)
    with pytest.raises(ParameterError, match="different lengths"):
        sweep(config, {"target.contrast": [0.1, 0.2], "target.size_m": [1.0]}, progress=False)
    with pytest.raises(ParameterError, match="target.contrast"):  # outside its domain
        sweep(config, {"target.contrast": [0.1, -0.2]}, progress=False)


def test_progress_bar_and_factorial_spec(config, capsys):
    out = sweep(config, {"target.contrast": (0.1, 0.3, 5)}, ranges_km=[1.0, 2.0],
                chunk_size=2, outputs=("probability",), frequency_grid=ttpjax.make_grid(64))
    assert out["probability"].shape == (5, 2)
    assert np.all(np.diff(out["probability"][:, 0]) > 0)  # more contrast, higher P
    err = capsys.readouterr().err
    assert "5/5 designs" in err


SHARDED = textwrap.dedent(
    """
    import json, os, sys
    import jax
    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_numpy_rank_promotion", "raise")
    import numpy as np
    import ttpjax
    from ttpjax import scenarios
    from ttpjax.sweep import compile_sweep, full_factorial, sweep, use_cpu_devices
    from jax._src import xla_bridge
    started_by_import = xla_bridge.backends_are_initialized()
    assert use_cpu_devices(4) == 4  # after importing ttpjax: the import does not start JAX
    assert len(jax.devices()) == 4, jax.devices()
    assert use_cpu_devices(4) == 4  # JAX has started, with 4: accepted
    try:
        use_cpu_devices(2)
        refused = False
    except RuntimeError as err:
        refused = "already started with 4" in str(err)
    cfg = scenarios.load_config("report-4.5")
    grid = full_factorial({"imager.display.magnification": (6.0, 14.0, 5),
                           "target.contrast": (0.1, 0.3, 3)})
    kw = dict(chunk_size=6, progress=False, frequency_grid=ttpjax.make_grid(48))
    many = sweep(cfg, grid, **kw)
    info = dict(sweep.last_info)
    one = sweep(cfg, grid, devices=jax.devices()[:1], **kw)
    two = sweep(cfg, grid, devices=jax.devices()[:2], **{**kw, "chunk_size": 4})  # 2 each
    fn = compile_sweep(cfg, list(grid), chunk_size=6, grid=ttpjax.make_grid(48))
    theta = np.stack([grid[p] for p in grid], axis=1)[:fn.chunk_size]
    out = fn(theta)["probability"]
    print(json.dumps({
        "started_by_import": started_by_import,
        "refused": refused,
        "info": info,
        "equal_2dev": all(np.array_equal(many[k], two[k]) for k in many),
        "maxrel_1dev": max(float(np.max(np.abs(many[k] - one[k]) / np.maximum(np.abs(one[k]),
                           1e-300))) for k in many if k != "range_km"),
        "chunk_size": fn.chunk_size,
        "devices": sorted(d.id for d in out.sharding.device_set),
        "shards": [list(s.data.shape) for s in out.addressable_shards],
        "shard_devices": sorted(s.device.id for s in out.addressable_shards),
    }))
    """
)


@pytest.mark.slow
def test_sharded_over_four_cpu_devices():
    """use_cpu_devices(4) in a fresh process: 4 host devices, the batch split over them."""
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_NUM_CPU_DEVICES")}
    env["JAX_PLATFORMS"] = "cpu"
    proc = subprocess.run([sys.executable, "-c", SHARDED], env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    assert not res["started_by_import"] and res["refused"]
    assert res["info"]["devices"] == 4 and res["info"]["chunk_size"] == 8  # 6 -> 8 (4 devices)
    assert res["info"]["chunks"] == 2 and res["info"]["compiles"] == 1
    # Partitioned programs (2 or 4 devices, 2 designs per device) agree bit for bit. The
    # one-device program is compiled without the SPMD partitioner, and XLA's fusion there
    # differs in the last bit (measured: <= 1 ulp of TTP, ~3e-16 relative): 1e-13 allowed.
    assert res["equal_2dev"]
    assert res["maxrel_1dev"] < 1e-13, res["maxrel_1dev"]
    assert res["chunk_size"] == 8
    assert res["devices"] == [0, 1, 2, 3] and res["shard_devices"] == [0, 1, 2, 3]
    assert res["shards"] == [[2, 32]] * 4  # the batch really split: 2 designs per device
