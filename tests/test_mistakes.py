"""A table of the mistakes users make, through the command line and the Python API.

Every command-line mistake exits 2 with one ``error:`` line on stderr that names the key
(or option), the value and what is allowed; nothing is written to the working folder and
nothing is compiled (the error comes before any computation). Every Python mistake raises
``ttpjax.params.ParameterError`` (a ``ValueError``) with the same kind of message.
"""

from __future__ import annotations

import math

import jax
import numpy as np
import pytest

import ttpjax
import ttpjax.sweep
from tests.test_cli import run_many
from ttpjax import design
from ttpjax import scenarios as S
from ttpjax.cli import main
from ttpjax.config_paths import set_value

GOOD_FILE = """
name = "user"
[imager]
type = "generic"
noise_psd_fL2_s_mrad2 = 1e-5
[imager.display]
luminance_fL = 5.0
magnification = 10.0
[target]
{target}
[task]
v50 = 20.0
[ranges]
km = [1.0, 2.0]
"""

FILES = {
    "missing.toml": GOOD_FILE.format(target="contrast = 0.2"),
    "typo.toml": GOOD_FILE.format(target="sise_m = 3.0\ncontrast = 0.2"),
    "syntax.toml": "name = 'x'\n[imager\n",
    "negative.toml": GOOD_FILE.format(target="size_m = -3.0\ncontrast = 0.2"),
    "nan.toml": GOOD_FILE.format(target="size_m = nan\ncontrast = 0.2"),
    "binary.toml": b"\xff\xfe\x00name",
}

EV = ["evaluate", "report-4.5"]
TH = ["evaluate", "exp25-mwir"]
GR = ["gradient", "exp25-mwir", "--objective", "range@0.5", "--params"]
OPT = ["optimize", "exp25-mwir", "--objective", "range@0.5", "--params", "imager.f_number"]
SW = ["sweep", "report-4.5"]

#: (id, argv, texts the error line must contain)
CLI_MISTAKES = [
    # scenario values, --set and files
    ("opt-fov-range", OPT + ["--min-fov-deg", "190"], ["--min-fov-deg", "180"]),
    ("opt-max-pixels", OPT + ["--max-pixels", "0"], ["--max-pixels", "1 <= value"]),
    ("opt-fixed-aperture-free-focal", ["optimize", "exp25-mwir", "--objective", "range@0.5",
                                       "--params", "imager.focal_length_cm",
                                       "--fixed-aperture-mm", "100"],
     ["imager.focal_length_cm", "derived"]),
    ("sweep-fov-generic", SW + ["--grid", "imager.display.magnification=5:10:3",
                                "--min-fov-deg", "10"], ["needs imager.pixels_h"]),
    ("show-unknown", ["scenarios", "show", "exp52-mwir"], ["exp52-mwir", "exp25-mwir"]),
    ("init-exists", ["init", "typo", "--from", "report-4.5"], ["typo.toml", "exists", "--force"]),
    ("init-suffix", ["init", "copy.txt", "--from", "report-4.5"], ["copy.txt", ".toml"]),
    ("init-no-folder", ["init", "no/such/copy", "--from", "report-4.5"], ["no/such"]),
    ("init-bad-set", ["init", "copy", "--from", "exp25-mwir", "--set", "imager.f_number=0.1"],
     ["imager.f_number", "0.5"]),
    ("init-unknown", ["init", "copy", "--from", "exp52-mwir"], ["exp52-mwir"]),
    ("set-unknown-key", EV + ["--set", "imager.display.luminanse_fL=5"],
     ["imager.display.luminanse_fL", "did you mean 'luminance_fL'"]),
    ("set-unknown-section", EV + ["--set", "imagr.f_number=2"], ["imagr"]),
    ("set-out-of-range", EV + ["--set", "imager.display.luminance_fL=-5"],
     ["imager.display.luminance_fL", "-5", "allowed", "fL"]),
    ("set-wrong-type", EV + ["--set", 'target.size_m="big"'],
     ["target.size_m", "'big'", "expected a number"]),
    ("set-bool-for-number", EV + ["--set", "target.size_m=true"], ["target.size_m", "number"]),
    ("set-list-for-number", EV + ["--set", "target.size_m=[1, 2]"], ["target.size_m"]),
    ("set-nan", EV + ["--set", "target.size_m=nan"], ["target.size_m", "finite"]),
    ("set-inf", EV + ["--set", "target.size_m=inf"], ["target.size_m", "finite"]),
    ("set-bad-choice", EV + ["--set", "imager.observer.ctf_model=bartn"],
     ["imager.observer.ctf_model", "did you mean 'barten'"]),
    ("set-syntax", EV + ["--set", "imager.display.luminance_fL"], ["--set", "KEY.PATH=VALUE"]),
    ("set-zero-size", EV + ["--set", "target.size_m=0"], ["target.size_m", "0 < value"]),
    ("set-contrast-zero", EV + ["--set", "target.contrast=0"], ["target.contrast", "allowed"]),
    ("set-v50-negative", EV + ["--set", "task.v50=-3"], ["task.v50", "-3"]),
    ("set-task-preset", EV + ["--set", "task.preset=identify"], ["task.preset"]),
    ("set-transmission", EV + ["--set", "atmosphere.transmission_per_km=1.5"],
     ["atmosphere.transmission_per_km", "1.5", "transmits at most"]),
    ("set-f-number", TH + ["--set", "imager.f_number=0.3"],
     ["imager.f_number", "0.3", "0.5 <= value", "aplanatic"]),
    ("set-negative-pitch", TH + ["--set", "imager.pitch_um=-30"],
     ["imager.pitch_um", "-30", "um"]),
    ("set-fill-above-one", TH + ["--set", "imager.fill_factor=1.2", "--set",
                                 "imager.detector_um=28"], ["imager."]),
    ("set-detector-above-pitch", TH + ["--set", "imager.detector_um=40"],
     ["imager.detector_h_um", "40", "pitch"]),
    ("set-integer-key-fraction", TH + ["--set", "imager.pixels_h=255.5"],
     ["imager.pixels_h", "expected an integer"]),
    ("set-optics-transmission", TH + ["--set", "imager.optics_transmission=1.01"],
     ["imager.optics_transmission", "1.01", "transmits at most"]),
    ("set-boost-below-one", TH + ["--set", "imager.boost_gain=0.5"],
     ["imager.boost_gain", "0.5", "boost"]),
    ("set-ranges", EV + ["--set", "ranges.num=0"], ["ranges.num", "0"]),
    ("no-scenario", ["evaluate", "no-such-scenario"], ["no-such-scenario", "report-4.5"]),
    ("file-missing-key", ["evaluate", "missing.toml"], ["target.size_m", "missing required key"]),
    ("file-typo", ["evaluate", "typo.toml"], ["target.sise_m", "did you mean 'size_m'"]),
    ("file-syntax", ["evaluate", "syntax.toml"], ["syntax.toml"]),
    ("file-negative", ["evaluate", "negative.toml"], ["target.size_m", "-3"]),
    ("file-nan", ["evaluate", "negative.toml".replace("negative", "nan")],
     ["target.size_m", "finite"]),
    ("file-binary", ["evaluate", "binary.toml"], ["binary.toml"]),
    ("file-is-folder", ["evaluate", "folder.toml"], ["folder.toml"]),
    # evaluate / curves options
    ("curves-negative-range", ["curves", "report-4.5", "--range-km", "-1"],
     ["--range-km", "-1"]),
    ("curves-zero-range", ["curves", "report-4.5", "--range-km", "0"], ["--range-km", "0"]),
    ("curves-plot-format", ["curves", "report-4.5", "--plot", "c.gif"], ["--plot", "c.gif"]),
    # objectives and free parameters
    ("objective-p-above-one", GR + ["imager.f_number", "--objective", "range@1.5"],
     ["range@1.5", "0 < p < 1"]),
    ("objective-negative-range", GR + ["imager.f_number", "--objective", "probability@-1"],
     ["probability@-1", "R > 0 km", "-1"]),
    ("objective-unknown", GR + ["imager.f_number", "--objective", "speed@2"],
     ["'speed@2'", "probability", "mean-probability"]),
    ("objective-bad-number", GR + ["imager.f_number", "--objective", "range@0.5.5"],
     ["range@0.5.5", "do not parse"]),
    ("objective-infinite", GR + ["imager.f_number", "--objective", "probability@1e400"],
     ["probability@1e400", "finite"]),
    ("objective-band-order", GR + ["imager.f_number", "--objective", "mean-probability@3:1"],
     ["mean-probability@3:1", "R1 < R2"]),
    ("objective-task", GR + ["imager.f_number", "--objective", "range@0.5[dance]"],
     ["dance"]),
    ("params-unknown", GR + ["imager.nosuch"], ["imager.nosuch"]),
    ("params-typo", GR + ["imager.f_numbr"], ["imager.f_numbr", "did you mean"]),
    ("params-integer-key", GR + ["imager.pixels_h"],
     ["imager.pixels_h", "integer key", "not treat it as continuous"]),
    ("params-string-key", GR + ["imager.scan"], ["imager.scan", "not a continuous"]),
    ("params-repeated", GR + ["imager.f_number,imager.f_number"], ["repeated"]),
    ("params-empty", GR + [","], ["--params"]),
    ("params-name", GR + ["name"], ["name"]),
    # searches
    ("optimize-solver", OPT + ["--solver", "newton"],
     ["--solver", "'newton'", "lbfgsb, projected-gradient, bfgs, lbfgs"]),
    ("optimize-solver-typo", OPT + ["--solver", "bfgss"], ["did you mean 'bfgs'"]),
    ("bound-below-domain", OPT + ["--bound", "imager.f_number=0:6"],
     ["imager.f_number", "lower bound 0", "0.5 <= value", "aplanatic"]),
    ("bound-negative", OPT + ["--bound", "imager.f_number=-1:6"],
     ["imager.f_number", "lower bound -1"]),
    ("bound-above-domain", OPT + ["--bound", "imager.f_number=1:5000"],
     ["imager.f_number", "upper bound 5000"]),
    ("bound-order", OPT + ["--bound", "imager.f_number=6:1"], ["--bound", "LOW < HIGH"]),
    ("bound-syntax", OPT + ["--bound", "imager.f_number=1"], ["--bound"]),
    ("bound-not-free", OPT + ["--bound", "imager.pitch_um=20:40"], ["imager.pitch_um"]),
    ("bound-start-outside", OPT + ["--bound", "imager.f_number=3:6"],
     ["imager.f_number", "starting value"]),
    ("bound-invalid-corner", ["optimize", "exp25-mwir", "--objective", "range@0.5",
                              "--params", "imager.pitch_um", "--bound",
                              "imager.pitch_um=10:40"],
     ["imager.pitch_um = 10", "imager.detector_h_um", "pitch"]),
    ("optimize-max-steps", OPT + ["--max-steps", "0"], ["--max-steps", "0", "integer >= 1"]),
    ("optimize-multistart", OPT + ["--multistart", "-1"], ["--multistart", "-1"]),
    ("optimize-out-is-file", OPT + ["--out", "typo.toml"], ["--out", "typo.toml"]),
    ("optimize-plot-format", OPT + ["--plot", "h.txt"], ["--plot", "h.txt"]),
    # sweeps
    ("sweep-key", SW + ["--grid", "imager.f_numbr=1:2:3"], ["imager.f_numbr", "unknown key"]),
    ("sweep-range", SW + ["--grid", "target.size_m=-1:2:3"], ["target.size_m", "-1", "allowed"]),
    ("sweep-spec", SW + ["--grid", "target.size_m=1:2"], ["--grid", "START:STOP:NUM"]),
    ("sweep-num-zero", SW + ["--grid", "target.size_m=1:2:0"], ["--grid"]),
    ("sweep-too-many", SW + ["--grid", "target.size_m=1:2:2000", "--grid",
                             "target.contrast=0.1:0.5:2000"], ["--grid", "at most"]),
    ("sweep-num-too-large", SW + ["--grid", "target.size_m=1:2:100000"],
     ["--grid", "NUM an integer from 1 to 10000"]),
    ("sweep-twice", SW + ["--grid", "target.size_m=1:2:3", "--grid", "target.size_m=1:3:3"],
     ["swept twice"]),
    ("sweep-integer-key", ["sweep", "exp25-mwir", "--grid", "imager.pixels_h=100:300:3"],
     ["imager.pixels_h", "integer key"]),
    ("sweep-string-key", ["sweep", "exp25-mwir", "--grid", "imager.scan=1:2:2"],
     ["imager.scan"]),
    ("sweep-format", SW + ["--grid", "target.size_m=1:2:3", "--out", "o.xlsx"],
     ["--out", "o.xlsx", ".csv"]),
    ("sweep-out-folder-missing", SW + ["--grid", "target.size_m=1:2:3", "--out",
                                       "nowhere/o.csv"], ["--out", "nowhere"]),
    ("sweep-plot-three-keys", SW + ["--grid", "target.size_m=1:2:2", "--grid",
                                    "target.contrast=0.1:0.2:2", "--grid",
                                    "task.v50=10:20:2", "--plot", "s.png"], ["--plot"]),
    ("sweep-set", SW + ["--grid", "target.size_m=1:2:3", "--set", "target.contrast=0"],
     ["target.contrast", "allowed"]),
    ("sweep-cpu-devices", SW + ["--grid", "target.size_m=1:2:3", "--cpu-devices", "0"],
     ["--cpu-devices"]),
    ("demo-out-is-file", ["demo", "--out", "typo.toml"], ["--out", "typo.toml"]),
    # output paths: checked before anything is computed
    ("sweep-out-unwritable", SW + ["--grid", "target.size_m=1:2:3", "--out", "/proc/s.csv"],
     ["--out = '/proc/s.csv'", "cannot write in '/proc'"]),
    ("sweep-plot-unwritable", SW + ["--grid", "target.size_m=1:2:3", "--plot", "/proc/s.png"],
     ["--plot = '/proc/s.png'", "cannot write"]),
    ("optimize-out-unwritable", OPT + ["--out", "/proc/optx"],
     ["--out = '/proc/optx'", "cannot write"]),
    ("optimize-plot-unwritable", OPT + ["--plot", "/proc/h.png"], ["--plot", "/proc/h.png"]),
    ("demo-out-unwritable", ["demo", "--out", "/proc/demo"], ["--out = '/proc/demo'"]),
    ("curves-plot-unwritable", ["curves", "report-4.5", "--plot", "/proc/c.png"],
     ["--plot", "/proc/c.png"]),
    ("sweep-resume-without-out", SW + ["--grid", "target.size_m=1:2:3", "--resume"],
     ["--resume", "--out"]),
    ("dump-format", EV + ["--dump", "d.txt"], ["--dump = 'd.txt'", ".toml"]),
    ("dump-unwritable", EV + ["--dump", "/proc/d.toml"], ["--dump = '/proc/d.toml'"]),
    ("sweep-chunk-size", SW + ["--grid", "target.size_m=1:2:3", "--chunk-size", "0"],
     ["--chunk-size = 0"]),
]


def _write_files(folder):
    for name, text in FILES.items():
        path = folder / name
        path.write_bytes(text) if isinstance(text, bytes) else path.write_text(text)
    (folder / "folder.toml").mkdir()


def _check_error(case, needles, code, out, err):
    assert code == 2, (case, code, err[-2000:])
    assert "Traceback" not in err, (case, err)
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and len(err.strip().splitlines()) == 1, (case, err)
    for needle in needles:
        assert needle in lines[0], (case, needle, lines[0])


_COMPILES = []


@pytest.fixture(scope="module")
def compile_events():
    """The running list of XLA backend compiles (one entry per compile), after the small
    eager operations of building every embedded scenario have been compiled once (they are
    set-up, not the model)."""
    for name in S.available():
        S.build(S.load_config(name))
    _thermal()
    jax.monitoring.register_event_duration_secs_listener(
        lambda name, secs, **_: _COMPILES.append(name)
        if name.endswith("backend_compile_duration") else None)
    return _COMPILES


def test_the_table_is_large_and_distinct():
    ids = [c[0] for c in CLI_MISTAKES]
    assert len(ids) >= 60 and len(set(ids)) == len(ids)


@pytest.mark.parametrize("case,args,needles", CLI_MISTAKES, ids=[c[0] for c in CLI_MISTAKES])
def test_cli_mistake(case, args, needles, tmp_path, monkeypatch, capsys, compile_events):
    """Exit 2, one error line naming the key and value, no file written, nothing compiled."""
    _write_files(tmp_path)
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    n = len(compile_events)
    code = main(args)
    cap = capsys.readouterr()
    _check_error(case, needles, code, cap.out, cap.err)
    assert cap.out == "", (case, cap.out)
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert len(compile_events) == n, (case, "compiled before reporting the error")


SUBPROCESS_CASES = ("set-unknown-key", "set-f-number", "file-missing-key", "sweep-key",
                    "objective-negative-range", "bound-below-domain")


@pytest.mark.slow  # six program starts; the same mistakes run in-process in the default suite
def test_cli_mistakes_through_the_console_script(tmp_path):
    """The installed program itself (argument parsing, exit status, stderr)."""
    _write_files(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    cases = [c for c in CLI_MISTAKES if c[0] in SUBPROCESS_CASES]
    results = run_many([args for _, args, _ in cases], tmp_path)
    for (case, _, needles), res in zip(cases, results):
        _check_error(case, needles, res.returncode, res.stdout, res.stderr)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def _thermal(**change):
    from ttpjax.display import Display
    from ttpjax.imagers.thermal import staring_imager

    kw = dict(f_number=2.0, focal_length_cm=22.0, pitch_um=30.0, dstar_cm_sqrtHz_per_W=1e11,
              display=Display(luminance_fL=10.0, height_cm=15.0, viewing_distance_cm=38.1))
    return staring_imager(**{**kw, **change})


#: (id, call, texts the message must contain)
PY_MISTAKES = [
    ("target-negative", lambda: ttpjax.Target(size_m=-3.0, contrast=0.2),
     ["Target.size_m = -3.0 m", "0 < value"]),
    ("target-nan", lambda: ttpjax.Target(size_m=3.0, contrast=float("nan")),
     ["Target.contrast", "finite"]),
    ("target-batch", lambda: ttpjax.Target(size_m=np.array([2.0, 3.0, -1.0]), contrast=0.2),
     ["Target.size_m[2]"]),
    ("task-v50", lambda: ttpjax.Task(v50=-1.0), ["Task.v50"]),
    ("task-ttpf", lambda: ttpjax.Task(v50=20.0, ttpf="nope"), ["Task.ttpf", "'default'"]),
    ("atmosphere-transmission", lambda: ttpjax.Atmosphere.from_transmission(1.5),
     ["transmission_per_km = 1.5", "0 < value <= 1"]),
    ("thermal-pitch", lambda: _thermal(pitch_um=-30.0), ["ThermalImager.pitch_h_um", "-30"]),
    ("thermal-fill", lambda: _thermal(fill_factor=1.5), ["ThermalImager.detector_h_um"]),
    ("thermal-f-number", lambda: _thermal(f_number=0.2),
     ["ThermalImager.f_number = 0.2", "aplanatic"]),
    ("range-negative", lambda: ttpjax.evaluate(*_report_model(), [-1.0]), ["range_km"]),
    ("probability-above-one", lambda: ttpjax.range_at_probability(*_report_model(), 1.5),
     ["p=", "between 0 and 1"]),
    ("optimize-bound-outside-domain",
     lambda: ttpjax.optimize("exp25-mwir", "range@0.5", ["imager.f_number"],
                             bounds={"imager.f_number": (-1.0, 6.0)}),
     ["imager.f_number", "lower bound -1", "aplanatic"]),
    ("optimize-bound-infinite",
     lambda: ttpjax.optimize("exp25-mwir", "range@0.5", ["imager.f_number"],
                             bounds={"imager.f_number": (1.0, math.inf)}),
     ["imager.f_number", "finite"]),
    ("gradient-integer-key",
     lambda: design.gradient(S.load_config("exp25-mwir"), "range@0.5", ["imager.pixels_h"]),
     ["imager.pixels_h", "integer key"]),
    ("sweep-unknown-key",
     lambda: ttpjax.sweep.sweep("report-4.5", {"target.sise_m": [1.0, 2.0]}, progress=False),
     ["target.sise_m"]),
    ("load-unknown-scenario", lambda: S.load_config("no-such"), ["no-such", "report-4.5"]),
    ("override-out-of-range", lambda: S.load_config("report-4.5", ["target.size_m=-2"]),
     ["target.size_m", "-2"]),
    ("to-toml-infinite",
     lambda: S.to_toml(set_value(S.load_config("report-4.5"), "target.size_m", math.inf)),
     ["target.size_m = inf"]),
]


def _report_model():
    sc = S.load("report-4.5")
    return sc.imager, sc.target, sc.task


@pytest.mark.parametrize("case,call,needles", PY_MISTAKES, ids=[c[0] for c in PY_MISTAKES])
def test_python_mistake(case, call, needles, compile_events):
    """A ParameterError (ValueError) whose one-line message names the value and the rule,
    raised before the model is compiled."""
    n = len(compile_events)
    with pytest.raises(ValueError) as err:
        call()
    text = str(err.value)
    assert "\n" not in text, (case, text)
    for needle in needles:
        assert needle in text, (case, needle, text)
    assert len(compile_events) == n, (case, "compiled before reporting the error")
