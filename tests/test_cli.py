"""The `ttpjax` console script, run for real in subprocesses.

Each subprocess pays JAX start-up and compilation (several seconds), so the default set
runs few of them: `evaluate --json` on every embedded scenario whose front end is
registered, `curves` and a small `sweep` on one, and the fast cases (help, version,
scenarios, bad input: those fail before any computation). Bad input must exit 2, name the
key and write nothing. The heavier commands on every scenario, and the demo, are
`@pytest.mark.slow` (`make test-slow`).
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest
import tomllib

import ttpjax
from ttpjax import scenarios as S
from ttpjax.cli import main
from ttpjax.imagers import REGISTRY
from ttpjax.report import OUTPUT_KEYS, scenarios_markdown
from ttpjax.sweep import available_cores

ROOT = Path(__file__).resolve().parents[1]
PNG = b"\x89PNG\r\n\x1a\n"
PDF = b"%PDF"


def _script() -> list[str]:
    exe = shutil.which("ttpjax", path=str(Path(sys.executable).parent)) or shutil.which("ttpjax")
    return [exe] if exe else [sys.executable, "-m", "ttpjax"]


def _env():
    env = dict(os.environ)
    env.update(JAX_NUMPY_RANK_PROMOTION="raise", MPLBACKEND="Agg")
    env.pop("JAX_DEBUG_NANS", None)
    # the program's compile cache is the test run's (tests/conftest.py), not the user's
    env["TTPJAX_COMPILE_CACHE"] = os.environ["TTPJAX_TEST_COMPILATION_CACHE"]
    return env


def run(*args, cwd, timeout=300):
    return subprocess.run(_script() + [str(a) for a in args], cwd=cwd, env=_env(),
                          capture_output=True, text=True, timeout=timeout)


def run_many(commands, cwd, timeout=300):
    """Several short commands at once (they are mostly start-up time)."""
    procs = [subprocess.Popen(_script() + [str(a) for a in c], cwd=cwd, env=_env(),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for c in commands]
    out = []
    for p in procs:
        so, se = p.communicate(timeout=timeout)
        out.append(subprocess.CompletedProcess(p.args, p.returncode, so, se))
    return out


def strict_json(text: str):
    def no_constant(name):
        raise AssertionError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=no_constant)


def _registered(name) -> bool:
    raw = S.read(name)
    return raw.get("imager", {}).get("type") in REGISTRY


SCENARIOS = list(S.available())
RUNNABLE = [n for n in SCENARIOS if _registered(n)]


def _needs_front_end(name):
    if not _registered(name):
        pytest.skip(f"{name}: front end {S.read(name)['imager']['type']!r} not in REGISTRY yet")


# ----------------------------------------------------------------------------- fast cases

COMMANDS = ("evaluate", "curves", "gradient", "optimize", "sweep", "demo", "scenarios")


def test_help_version_scenarios(tmp_path):
    commands = [["--help"], ["--version"], ["scenarios"], ["scenarios", "--json"],
                ["sweep", "--help"]]
    results = run_many(commands, tmp_path)
    for cmd, res in zip(commands, results):
        assert res.returncode == 0, (cmd, res.stderr)
        assert "Traceback" not in res.stderr
    assert "usage: ttpjax" in results[0].stdout
    for c in COMMANDS:
        assert c in results[0].stdout
    assert results[1].stdout.strip() == f"ttpjax {ttpjax.__version__}"
    for name in SCENARIOS:
        assert name in results[2].stdout
    assert strict_json(results[3].stdout) == S.available()
    assert "--grid" in results[4].stdout and "--out" in results[4].stdout
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", COMMANDS)
def test_help_every_command(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert f"usage: ttpjax {command}" in text and "--json" in text
    if command not in ("demo", "scenarios"):
        assert "SCENARIO" in text and "--set" in text


@pytest.mark.parametrize("argv", [["evaluate"], ["nosuchcommand"], ["gradient", "report-4.5"],
                                  ["sweep", "report-4.5"]])
def test_argparse_errors_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert "usage:" in capsys.readouterr().err


def test_docs_show_the_reasons_of_physical_limits():
    """The key tables in docs/scenarios.md carry each Param's reason next to its range."""
    text = scenarios_markdown()
    for reason in ("aplanatic limit", "transmits at most", "reflects at most",
                   "lies within its pitch"):
        assert reason in text, reason


def test_docs_scenarios_md_is_generated():
    committed = (ROOT / "docs" / "scenarios.md").read_text()
    assert committed == scenarios_markdown(), (
        "docs/scenarios.md is out of date: run `python docs/make_scenarios_md.py`")
    for kind in REGISTRY:
        assert f'`type = "{kind}"`' in committed
    for name in SCENARIOS:
        assert f"`{name}`" in committed


def test_embedded_scenarios_parse():
    for name in SCENARIOS:
        raw = tomllib.loads((S.SCENARIO_DIR / f"{name}.toml").read_text())
        assert raw["name"] == name and raw.get("description")


# ----------------------------------------------------------------------------- real runs


# two scenarios by default (the library's values of all are in tests/test_golden_values.py)
EVALUATED = [n if n in {"report-4.5", "exp25-mwir"} else pytest.param(n, marks=pytest.mark.slow)
             for n in SCENARIOS]


@pytest.mark.parametrize("name", EVALUATED)
def test_evaluate_json_each_scenario(name, tmp_path):
    _needs_front_end(name)
    res = run("evaluate", name, "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    out = strict_json(res.stdout)
    assert set(OUTPUT_KEYS["evaluate"]) <= set(out)
    assert out["scenario"] == name
    n = len(out["ranges_km"])
    for key in ("probability", "n_resolved", "n_sampled", "ttp_h", "ttp_v", "target_contrast",
                "srr_h", "srr_v"):
        assert len(out[key]) == n, key
    assert set(out["range_km_at_probability"]) == {"0.5", "0.8", "0.9"}
    p = out["probability"]
    assert all(0.0 <= x <= 1.0 for x in p)
    assert all(a >= b - 1e-9 for a, b in zip(p, p[1:]))  # falls with range
    r = out["range_km_at_probability"]
    if None not in r.values():
        assert r["0.5"] > r["0.8"] > r["0.9"] > 0.0
    # the NETD the thermal front end computes (tests/imagers/test_netd.py), null otherwise
    imager = S.load(name).imager
    if S.read(name)["imager"]["type"] == "thermal":
        assert out["netd_mK"] == pytest.approx(1e3 * float(imager.netd_K()), rel=1e-12)
    else:
        assert out["netd_mK"] is None
    assert list(tmp_path.iterdir()) == []


def _main_json(args, capsys):
    assert main(args) == 0
    return strict_json(capsys.readouterr().out)


def test_evaluate_table_and_override(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r0 = _main_json(["evaluate", "report-4.5", "--json"], capsys)["range_km_at_probability"]
    r1 = _main_json(["evaluate", "report-4.5", "--set", "target.size_m=6.0", "--json"],
                    capsys)["range_km_at_probability"]
    assert r1["0.5"] > r0["0.5"]  # a bigger target is seen further
    assert main(["evaluate", "report-4.5"]) == 0
    text = capsys.readouterr().out
    assert "range at P = 0.5" in text and "R km" in text
    with pytest.raises(json.JSONDecodeError):
        json.loads(text)
    assert list(tmp_path.iterdir()) == []


def test_curves_json_and_plot(tmp_path):
    res = run("curves", "report-4.5", "--range-km", "2.0", "--json", "--plot", "ctf.png",
              cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    out = strict_json(res.stdout)
    assert set(OUTPUT_KEYS["curves"]) <= set(out)
    n = len(out["frequency_cy_per_mrad"])
    for key in ("ctf_eye", "ctf_sys_h", "ctf_sys_v", "mtf_sys_h", "mtf_sys_v",
                "noise_bandwidth_h", "noise_bandwidth_v"):
        assert len(out[key]) == n, key
    assert isinstance(out["target_contrast"], float) and 0 < out["target_contrast"] < 0.2
    assert out["range_km"] == 2.0
    png = (tmp_path / "ctf.png").read_bytes()
    assert png.startswith(PNG) and len(png) > 5000


@pytest.mark.slow
def test_sweep_called_from_python_leaves_the_device_count_alone(tmp_path):
    """main([...]) in a fresh interpreter: the sweep runs, and JAX keeps one CPU device
    (only the program splits the CPU by default; the caller's later work is unaffected)."""
    code = ("import jax, sys; from ttpjax.cli import main; "
            "rc = main(['sweep', 'report-4.5', '--grid', 'target.size_m=2:4:2', '--no-progress']); "
            "print(rc, len(jax.devices('cpu')))")
    env = {k: v for k, v in _env().items() if k not in ("XLA_FLAGS", "JAX_NUM_CPU_DEVICES")}
    res = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    assert res.stdout.split()[-2:] == ["0", "1"]


# slow: compiles the sweep with its R columns; the sweep CLI's files and resume are
# checked in the default run by tests/test_cli_outputs.py
@pytest.mark.slow
def test_sweep_csv_npz_and_plot(tmp_path, capsys, monkeypatch):
    grid = ["--grid", "imager.display.magnification=6:14:3", "--grid", "target.size_m=2:4:2"]
    res = run("sweep", "report-4.5", *grid, "--out", "s.csv", "--plot", "s.png", "--json",
              cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "RuntimeWarning" not in res.stderr
    out = strict_json(res.stdout)
    assert set(OUTPUT_KEYS["sweep"]) <= set(out)
    assert out["n_points"] == 6
    assert out["cpu_devices"] == available_cores()  # a fresh process: one per core
    lines = (tmp_path / "s.csv").read_text().splitlines()
    assert len(lines) == 7
    header = lines[0].split(",")
    assert header[:5] == ["imager.display.magnification", "target.size_m", "range_km_at_0.5",
                          "range_km_at_0.8", "range_km_at_0.9"]
    assert (tmp_path / "s.png").read_bytes().startswith(PNG)
    # the sweep agrees with evaluate at a grid point (magnification 10, 4 m)
    monkeypatch.chdir(tmp_path)
    row = next(ln.split(",") for ln in lines[1:] if ln.startswith("10,4,"))
    ev = _main_json(["evaluate", "report-4.5", "--set", "target.size_m=4.0", "--json"], capsys)
    assert abs(float(row[2]) / ev["range_km_at_probability"]["0.5"] - 1.0) < 1e-5
    # main() from Python: the default keeps JAX's devices, a count it cannot have is an error
    assert main(["sweep", "report-4.5", "--grid", "target.size_m=2:4:3", "--out", "s.npz",
                 "--no-progress"]) == 0
    n_cpu = len(jax.devices("cpu"))
    assert main(["sweep", "report-4.5", "--grid", "target.size_m=2:4:3", "--cpu-devices",
                 str(n_cpu + 1), "--no-progress"]) == 2
    assert f"--cpu-devices={n_cpu + 1}: use_cpu_devices" in capsys.readouterr().err

    with np.load(tmp_path / "s.npz") as d:
        assert d["probability"].shape[0] == 3
        assert d["range_km_at_probability"].shape == (3, 3)


def _fake_result():
    """A real OptimizeResult with its summary filled in (nothing to compute)."""

    from ttpjax.design import STATUS, OptimizeResult

    r = np.linspace(0.2, 6.0, 8)
    return OptimizeResult(
        initial={"target.size_m": 3.0}, optimal={"target.size_m": 4.5},
        value_initial=2.7, value_optimal=3.9, iterations=7, converged=True, solver="bfgs",
        grad_norm=1e-8, history=np.array([2.7, 3.5, 3.9]), objective="range@0.5",
        unit="km", units={"target.size_m": "m"}, bounds={"target.size_m": (1.0, 6.0)},
        evaluations=9, scenario="report-4.5", status=STATUS[1],
        summary={"task": "V50 20 cycles", "probabilities": [0.5, 0.8, 0.9],
                 "range_km_initial": {"0.5": 2.7, "0.8": 1.6, "0.9": 1.3},
                 "range_km_optimal": {"0.5": 3.9, "0.8": 2.4, "0.9": None},
                 "r_star_km": 2.7, "r_star": "initial range at P = 0.5",
                 "p_at_r_star": [0.5, 0.7],
                 "curve": {"range_km": r.tolist(), "initial": np.exp(-r / 4).tolist(),
                           "optimal": np.exp(-r / 5).tolist()}})


def test_gradient_optimize_plumbing(tmp_path, capsys, monkeypatch):
    """The CLI side of gradient/optimize (ttpjax.design.gradient and ttpjax.optimize
    replaced by fakes): arguments passed through, the table printed, the files written to
    --out, the documented JSON keys."""
    import ttpjax.design
    from ttpjax.design import STATUS

    calls = []

    def gradient(cfg, objective, params):
        calls.append(("gradient", cfg["name"], objective, list(params)))
        return {"value": 2.7, "gradient": {p: 0.5 for p in params},
                "elasticity": {p: 0.6 for p in params}, "unit": "km"}

    def optimize(cfg, objective, params, solver="lbfgsb", *, bounds=None, multistart=0,
                 max_steps=100, out=None, stem="optimize", **kw):
        calls.append(("optimize", cfg["name"], objective, list(params), solver, bounds,
                      multistart, max_steps, out, stem))
        res = _fake_result()
        if multistart:
            res.spread = {"n": multistart + 1, "max": 3.9, "min": 3.8, "std": 0.05,
                          "converged": multistart + 1, "design_std": {"target.size_m": 0.1}}
        if out is not None:
            res.save(out, stem)
        return res

    monkeypatch.setattr(ttpjax.design, "gradient", gradient)
    monkeypatch.setattr(ttpjax.design, "optimize", optimize)
    monkeypatch.chdir(tmp_path)
    out = _main_json(["gradient", "report-4.5", "--objective", "range@0.5", "--params",
                      "target.size_m", "--json"], capsys)
    assert set(OUTPUT_KEYS["gradient"]) <= set(out)
    assert out["gradient"] == {"target.size_m": 0.5}
    args = ["optimize", "report-4.5", "--objective", "range@0.5", "--params", "target.size_m",
            "--bound", "target.size_m=1:6", "--solver", "bfgs", "--multistart", "2",
            "--max-steps", "30", "--out", "res", "--plot", "h.png"]
    out = _main_json(args + ["--json"], capsys)
    # every key written is documented and every documented key is written (spread: only
    # with --multistart, given here)
    assert set(out) == set(OUTPUT_KEYS["optimize"])
    assert out["optimal"] == {"target.size_m": 4.5} and out["converged"] is True
    assert out["status"] == STATUS[1] and out["grad_norm"] == 1e-8
    assert out["history"] == [2.7, 3.5, 3.9] and out["evaluations"] == 9
    assert out["spread"]["n"] == 3
    assert out["range_km_optimal"] == {"0.5": 3.9, "0.8": 2.4, "0.9": None}
    assert calls[-1] == ("optimize", "report-4.5", "range@0.5", ["target.size_m"], "bfgs",
                         {"target.size_m": (1.0, 6.0)}, 2, 30, Path("res"), "report-4.5")
    written = ["res/report-4.5-convergence.png", "res/report-4.5-p-vs-range.png",
               "res/report-4.5-result.json", "h.png"]
    assert out["files"] == written
    for f in written:
        data = (tmp_path / f).read_bytes()
        assert data.startswith(PNG) if f.endswith(".png") else strict_json(data.decode())
    assert strict_json((tmp_path / "res/report-4.5-result.json").read_text())["optimal"] == \
        {"target.size_m": 4.5}
    assert main(args) == 0
    text = capsys.readouterr().out
    for needle in ("bfgs: 7 iterations", "target.size_m", "objective range@0.5",
                   "range at P = 0.9", "not crossed", "P at R* = 2.7 km",
                   "wrote res/report-4.5-result.json"):
        assert needle in text, needle
    for f in written:
        (tmp_path / f).unlink()
    assert main(args[:-4] + ["--no-save"]) == 0
    assert "wrote" not in capsys.readouterr().out
    assert calls[-1][8] is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


# ----------------------------------------------------------------------------- slow


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_every_command_each_scenario(name, tmp_path):
    _needs_front_end(name)
    cfg = S.load_config(name)
    param = "target.size_m"
    res = run("curves", name, "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    assert set(OUTPUT_KEYS["curves"]) <= set(strict_json(res.stdout))
    res = run("gradient", name, "--objective", "range@0.5", "--params", param, "--json",
              cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    assert set(OUTPUT_KEYS["gradient"]) <= set(strict_json(res.stdout))
    size = cfg["target"]["size_m"]
    res = run("optimize", name, "--objective", "range@0.5", "--params", param, "--bound",
              f"{param}={size / 2}:{size * 1.5}", "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    out = strict_json(res.stdout)
    assert set(out) == set(OUTPUT_KEYS["optimize"]) - {"spread"}  # spread: --multistart only
    assert out["value_optimal"] >= out["value_initial"] - 1e-9
    for suffix in ("-convergence.png", "-p-vs-range.png", "-result.json"):  # default --out
        assert (tmp_path / "ttpjax-optimize" / f"{name}{suffix}").stat().st_size > 500
    res = run("sweep", name, "--grid", f"{param}={size / 2}:{size}:3", "--out", "s.csv",
              "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    assert strict_json(res.stdout)["n_points"] == 3


@pytest.mark.slow
def test_demo_writes_figures(tmp_path):
    res = run("demo", "--out", tmp_path / "demo", "--json", cwd=tmp_path, timeout=1200)
    assert res.returncode == 0, res.stderr[-3000:]
    out = strict_json(res.stdout)
    assert set(OUTPUT_KEYS["demo"]) <= set(out)
    assert out["elapsed_s"] > 0.0  # its speed is benchmarks/bench_cli.py's, not a test's
    stems = {"p_vs_range", "ctf_vs_contrast", "mtf_budget", "tornado", "convergence",
             "f_lambda_d"}
    files = [Path(f) for f in out["files"]]
    assert {f.stem for f in files} == stems
    for f in files:
        data = f.read_bytes()
        assert len(data) > 2000
        assert data.startswith(PNG if f.suffix == ".png" else PDF)
    assert out["value_optimal"] >= out["value_initial"] - 1e-9
    # the limits and their prices: the aperture and the field are held, and priced in km
    # per mm and per degree; every row names its limit and unit
    prices = {row["name"]: row for row in out["shadow_prices"]}
    assert prices["fixed aperture"]["price_unit"] == "km per mm"
    assert prices["field of view"]["price_unit"] == "km per deg"
    assert prices["maximum array size"]["price_unit"] == "km per pixel"
    for row in prices.values():
        assert set(row) >= {"name", "limit", "unit", "value", "price", "price_unit", "active"}
        assert isinstance(row["price"], float)
    # F lambda / d = F# lambda / pitch at the optimum, lambda the 3-5 um band's mean (4 um)
    fl = out["f_lambda_d"]
    assert fl["wavelength_um"] == pytest.approx(4.0)
    assert fl["value"] == pytest.approx(
        out["optimal"]["imager.f_number"] * 4.0 / out["optimal"]["imager.pitch_um"])
    assert fl["holst_band"] == [0.41, 1.0]
    assert fl["where"] in ("inside", "below", "above")
    grid = out["grid_check"]
    assert grid["value"] <= out["value_optimal"] * (1 + 1e-6)  # the optimum is the best
    assert 0 < grid["feasible"] < grid["designs"]  # the array limit excludes designs
    assert set(out["elasticity"]) >= set(out["optimal"])


@pytest.mark.slow
def test_sweep_and_optimize_respect_constraint_options(tmp_path, capsys, monkeypatch):
    """exp25-mwir over F# at a fixed 110 mm aperture (f = 11 cm x F#) with a horizontal
    field of view of at least 1.8 deg: 2 atan(0.768 cm / 2f) >= 1.8 deg holds up to
    F# = 2.22. The sweep sweeps the coupled focal length with F#, marks the designs past
    that F# infeasible and stars the best feasible one; the search stops on the limit."""
    limits = ["--fixed-aperture-mm", "110", "--min-fov-deg", "1.8"]
    res = run("sweep", "exp25-mwir", "--grid", "imager.f_number=1.6:3.0:8", *limits,
              "--out", "c.csv", "--json", "--no-progress", cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    out = strict_json(res.stdout)
    with (tmp_path / "c.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    f_number = np.array([float(r["imager.f_number"]) for r in rows])
    focal = np.array([float(r["imager.focal_length_cm"]) for r in rows])
    np.testing.assert_allclose(focal, 11.0 * f_number, rtol=1e-9)
    fov = np.degrees(2.0 * np.arctan(0.768 / (2.0 * focal)))
    feasible = np.array([r["feasible"] == "true" for r in rows])
    np.testing.assert_array_equal(feasible, fov >= 1.8)
    assert 0 < out["n_feasible"] == feasible.sum() < len(rows)
    r50 = np.array([float(r["range_km_at_0.5"]) for r in rows])
    best = int(np.argmax(np.where(feasible, r50, -np.inf)))
    assert out["best"]["imager.f_number"] == pytest.approx(f_number[best])
    assert r50[best] < r50.max()  # the unconstrained best is infeasible: a binding limit
    # the coupled design is the scenario with both keys set
    monkeypatch.chdir(tmp_path)
    sets = [f"imager.f_number={float(f_number[best])!r}",
            f"imager.focal_length_cm={float(focal[best])!r}"]
    ev = _main_json(["evaluate", "exp25-mwir", "--set", sets[0], "--set", sets[1], "--json"],
                    capsys)
    assert r50[best] == pytest.approx(ev["range_km_at_probability"]["0.5"], rel=1e-6)
    res = run("optimize", "exp25-mwir", "--objective", "range@0.5", "--params",
              "imager.f_number", "--bound", "imager.f_number=1.2:4", *limits, "--no-save",
              "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    opt = strict_json(res.stdout)
    limit = 0.768 / (2.0 * np.tan(np.radians(1.8) / 2.0)) / 11.0
    assert opt["optimal"]["imager.f_number"] == pytest.approx(limit, rel=1e-3)
