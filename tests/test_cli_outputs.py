"""The command line's output files: checked before any computation, written whole or not at
all, and a sweep interrupted after k chunks keeps them for --resume."""

from __future__ import annotations

import errno
import json
from pathlib import Path

import numpy as np
import pytest

import ttpjax.cli
import ttpjax.curves
import ttpjax.design
import ttpjax.performance
import ttpjax.sweep
from ttpjax._files import ChunkStore
from ttpjax.cli import main
from ttpjax.sweep import DEFAULT_CHUNK, CompiledSweep

OPT = ["--objective", "range@0.5", "--params", "imager.f_number"]
UNWRITABLE = [
    # (id, argv, the option and path the one error line names)
    ("sweep-out", ["sweep", "exp25-mwir", "--grid", "imager.f_number=1.4:3:3", "--out",
                   "/proc/s.csv"], "--out = '/proc/s.csv'"),
    ("sweep-npz", ["sweep", "exp25-mwir", "--grid", "imager.f_number=1.4:3:3", "--out",
                   "/proc/s.npz", "--resume"], "--out = '/proc/s.npz'"),
    ("sweep-plot", ["sweep", "exp25-mwir", "--grid", "imager.f_number=1.4:3:3", "--plot",
                    "/proc/s.png"], "--plot = '/proc/s.png'"),
    ("optimize-out", ["optimize", "exp25-mwir", *OPT, "--out", "/proc/optx"],
     "--out = '/proc/optx'"),
    ("optimize-plot", ["optimize", "exp25-mwir", *OPT, "--no-save", "--plot", "/proc/h.png"],
     "--plot = '/proc/h.png'"),
    ("demo-out", ["demo", "--out", "/proc/demo"], "--out = '/proc/demo'"),
    ("curves-plot", ["curves", "report-4.5", "--plot", "/proc/c.pdf"], "--plot = '/proc/c.pdf'"),
]


def _error_line(err: str) -> str:
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


@pytest.fixture
def no_computation(monkeypatch):
    """Every entry point that computes raises if it is reached."""
    def computed(*args, **kw):
        raise AssertionError("computed before the output paths were checked")

    monkeypatch.setattr(ttpjax.sweep, "sweep", computed)
    monkeypatch.setattr(ttpjax.design, "optimize", computed)
    monkeypatch.setattr(ttpjax.performance, "range_at_probability", computed)
    monkeypatch.setattr(ttpjax.curves, "ctf_at_range", computed)


@pytest.mark.parametrize("case,argv,named", UNWRITABLE, ids=[c[0] for c in UNWRITABLE])
def test_unwritable_output_exits_2_before_any_computation(case, argv, named, no_computation,
                                                          tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    cap = capsys.readouterr()
    line = _error_line(cap.err)
    assert line.startswith(f"error: {named}: cannot write in '/proc' ("), line
    assert cap.out == ""
    assert list(tmp_path.iterdir()) == []
    assert not Path(named.split("'")[1]).exists()


def _fake_sweep(cfg, columns, *, ranges_km, probabilities, chunk_size=None, on_chunk=None,
                **kw):
    """What ttpjax.sweep.sweep returns for the CLI, without a model; each chunk handed to
    ``on_chunk`` as the real one does."""
    n = len(next(iter(columns.values())))
    out = {"probability": np.full((n, len(ranges_km)), 0.5),
           "range_at_probability": np.ones((n, len(probabilities))),
           "bracketed": np.ones((n, len(probabilities)), bool)}
    width = ttpjax.sweep.chunk_width(n, chunk_size)
    for i in range(-(-n // width)) if on_chunk is not None else ():
        on_chunk(i, {k: v[i * width:(i + 1) * width] for k, v in out.items()})
    return out


def test_failed_write_is_one_line_and_leaves_no_file(tmp_path, monkeypatch, capsys):
    """A write that fails after the checks (a full disk): exit 2, one line naming the file
    and the reason, no partial or temporary file."""
    def full_disk(fh, **arrays):
        fh.write(b"PK\x03\x04 half an archive")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(ttpjax.sweep, "sweep", _fake_sweep)
    monkeypatch.setattr(np, "savez", full_disk)
    monkeypatch.setattr(ChunkStore, "save", lambda self, i, arrays: None)  # the final file only
    monkeypatch.chdir(tmp_path)
    argv = ["sweep", "report-4.5", "--grid", "target.size_m=2:4:3", "--no-progress"]
    assert main(argv + ["--out", "s.npz"]) == 2
    assert _error_line(capsys.readouterr().err) == \
        "error: cannot write 's.npz' (No space left on device)"
    assert list(tmp_path.iterdir()) == []
    assert main(argv + ["--out", "s.csv"]) == 0  # the CSV writer is not affected
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.csv"]


def test_sweep_help_names_the_chunk_default(capsys):
    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"(default {DEFAULT_CHUNK})" in text and "--resume" in text
    assert "FILE.partial/" in text


# --------------------------------------------------------------------- interrupt and resume

#: 7 designs in chunks of 3, 3 and 1: the program test_cli.py's sweep of 3 designs compiles
#: (one key, 3 designs per call), so a run of both compiles it once
SWEEP = ["sweep", "report-4.5", "--grid", "target.size_m=2:4:7", "--chunk-size", "3",
         "--no-progress"]


def _interrupt_after(monkeypatch, k):
    """Ctrl-C as chunk k - 1 has just been saved (k chunks kept)."""
    real = ChunkStore.save

    def save(self, index, arrays):
        path = real(self, index, arrays)
        if index == k - 1:
            raise KeyboardInterrupt
        return path

    monkeypatch.setattr(ChunkStore, "save", save)


@pytest.mark.slow  # two sweeps compiled through the CLI
def test_interrupted_sweep_resumes_to_the_same_result(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(SWEEP + ["--out", "ref.npz"]) == 0
    capsys.readouterr()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ref.npz"]  # no chunk folder left

    with monkeypatch.context() as mp:
        _interrupt_after(mp, 2)
        assert main(SWEEP + ["--out", "r.npz"]) == 130
    err = capsys.readouterr().err.strip()
    assert err == ("interrupted: 2 of 3 chunks of designs kept in 'r.npz.partial'; rerun the "
                   "same command with --resume to finish")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.npz.partial", "ref.npz"]
    partial = tmp_path / "r.npz.partial"
    assert sorted(p.name for p in partial.iterdir()) == [
        "chunk-000000.npz", "chunk-000001.npz", "manifest.json"]
    manifest = json.loads((partial / "manifest.json").read_text())
    assert manifest["chunk_size"] == 3 and manifest["grid"][0][0] == "target.size_m"
    assert manifest["scenario"]["name"] == "report-4.5"

    # a new run, or another sweep, does not touch the kept chunks
    for argv, needle in [
        (SWEEP + ["--out", "r.npz"], "error: --out = 'r.npz': 'r.npz.partial' holds 2 "
                                     "chunk(s) of an unfinished run; add --resume"),
        (SWEEP[:3] + ["target.size_m=2:4:8"] + SWEEP[4:] + ["--out", "r.npz", "--resume"],
         "error: --resume: 'r.npz.partial' holds a different run (grid differs"),
        (SWEEP + ["--set", "target.contrast=0.3", "--out", "r.npz", "--resume"],
         "error: --resume: 'r.npz.partial' holds a different run (scenario differs"),
        (SWEEP[:-2] + ["2", "--no-progress", "--out", "r.npz", "--resume"],
         "error: --resume: 'r.npz.partial' holds a different run (chunk_size differs"),
    ]:
        assert main(argv) == 2
        assert _error_line(capsys.readouterr().err).startswith(needle), argv
    assert len(list(partial.iterdir())) == 3

    calls = []
    real = CompiledSweep.__call__

    def counted(self, params):
        calls.append(params.shape[0])
        return real(self, params)

    monkeypatch.setattr(CompiledSweep, "__call__", counted)
    out = json.loads(_stdout(capsys, SWEEP + ["--out", "r.npz", "--resume", "--json"]))
    assert out["chunks_resumed"] == 2 and out["n_points"] == 7
    assert calls == [3]  # only the last chunk (one design, padded to 3) was computed
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.npz", "ref.npz"]
    with np.load(tmp_path / "r.npz") as got, np.load(tmp_path / "ref.npz") as ref:
        assert sorted(got.files) == sorted(ref.files)
        for k in ref.files:
            assert np.array_equal(got[k], ref[k], equal_nan=got[k].dtype.kind == "f"), k


def _stdout(capsys, argv) -> str:
    assert main(argv) == 0
    return capsys.readouterr().out


def test_interrupt_before_the_first_chunk_keeps_nothing(tmp_path, monkeypatch, capsys):
    """Ctrl-C before any chunk is finished: exit 130, one line, no folder and no file."""
    def interrupted(*args, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(ttpjax.sweep, "sweep", interrupted)
    monkeypatch.chdir(tmp_path)
    assert main(SWEEP + ["--out", "r.csv"]) == 130
    assert capsys.readouterr().err.strip() == \
        "interrupted: no chunk of designs was finished; nothing kept"
    assert list(tmp_path.iterdir()) == []


def test_interrupt_while_writing_the_output_keeps_every_chunk(tmp_path, monkeypatch, capsys):
    def interrupted(*args, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(ttpjax.sweep, "sweep", _fake_sweep)
    monkeypatch.setattr(ttpjax.cli, "_write_sweep", interrupted)
    monkeypatch.chdir(tmp_path)
    assert main(SWEEP + ["--out", "r.csv"]) == 130
    assert capsys.readouterr().err.strip() == (
        "interrupted: 3 of 3 chunks of designs kept in 'r.csv.partial'; rerun the same "
        "command with --resume to finish")
    assert sorted(p.name for p in (tmp_path / "r.csv.partial").iterdir()) == [
        "chunk-000000.npz", "chunk-000001.npz", "chunk-000002.npz", "manifest.json"]
