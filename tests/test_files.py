"""ttpjax._files: output paths checked before any work, files written whole or not at all,
chunk stores that a resumed run can trust."""

import errno
from pathlib import Path

import numpy as np
import pytest

from ttpjax._files import ChunkStore, WriteError, atomic_write, check_dir, check_file, make_dir
from ttpjax.params import ParameterError

#: A folder that exists but takes no new file, for root too (os.access says it does).
UNWRITABLE = Path("/proc")


def _names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_check_file(tmp_path):
    assert check_file(tmp_path / "a.csv", (".csv",)) == tmp_path / "a.csv"
    (tmp_path / "d.csv").mkdir()
    cases = [
        (UNWRITABLE / "s.csv", "--out = '/proc/s.csv': cannot write in '/proc' ("),
        (tmp_path / "d.csv", "is a directory"),
        (tmp_path / "no" / "s.csv", "does not exist"),
        (tmp_path / "s.xlsx", "unknown format; allowed: a file name ending in .csv, .npz"),
    ]
    for path, needle in cases:
        with pytest.raises(ParameterError) as err:
            check_file(path, (".csv", ".npz"))
        assert needle in str(err.value), (path, str(err.value))
        assert "\n" not in str(err.value)
    with pytest.raises(ParameterError, match=r"^--plot = "):
        check_file(UNWRITABLE / "f.png", (".png",), key="--plot")
    assert _names(tmp_path) == ["d.csv"]  # the trial files are gone


def test_check_dir(tmp_path):
    (tmp_path / "f.txt").write_text("x")
    assert check_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert check_dir(tmp_path) == tmp_path
    for path, needle in [(UNWRITABLE / "optx", "cannot write in '/proc' ("),
                         (UNWRITABLE / "a" / "b", "cannot write in '/proc' ("),
                         (tmp_path / "f.txt", "exists and is not a directory"),
                         (tmp_path / "f.txt" / "sub", "is a file, not a directory")]:
        with pytest.raises(ParameterError) as err:
            check_dir(path, key="--out")
        assert str(err.value).startswith(f"--out = {str(path)!r}: "), str(err.value)
        assert needle in str(err.value), str(err.value)
    assert _names(tmp_path) == ["f.txt"]  # nothing created
    assert make_dir(tmp_path / "new" / "deeper").is_dir()
    with pytest.raises(WriteError, match=r"^cannot write '/proc/optx' \("):
        make_dir(UNWRITABLE / "optx")


def test_atomic_write_success_replaces_whole(tmp_path):
    target = tmp_path / "r.json"
    target.write_text("old")
    seen = []

    def writer(tmp):
        seen.append(Path(tmp))
        assert Path(tmp).parent == tmp_path and Path(tmp).suffix == ".json"
        assert target.read_text() == "old"  # the target is untouched while writing
        Path(tmp).write_text("new")

    assert atomic_write(target, writer) == target
    assert target.read_text() == "new" and _names(tmp_path) == ["r.json"]
    assert seen[0].name.startswith(".r.json.")


@pytest.mark.parametrize("exc", [ValueError("bad"), KeyboardInterrupt(),
                                 OSError(errno.ENOSPC, "No space left on device")])
def test_atomic_write_leaves_no_file_when_the_writer_fails(tmp_path, exc):
    def writer(tmp):
        Path(tmp).write_text("half a fi")
        raise exc

    expected = WriteError if isinstance(exc, OSError) else type(exc)
    with pytest.raises(expected) as err:
        atomic_write(tmp_path / "s.csv", writer)
    assert _names(tmp_path) == []
    if expected is WriteError:
        assert str(err.value) == f"cannot write {str(tmp_path / 's.csv')!r} (No space left on " \
                                 "device)"
    (tmp_path / "s.csv").write_text("kept")  # an existing file is left as it was
    with pytest.raises(expected):
        atomic_write(tmp_path / "s.csv", writer)
    assert _names(tmp_path) == ["s.csv"] and (tmp_path / "s.csv").read_text() == "kept"


def test_chunk_store_round_trip_and_checks(tmp_path):
    manifest = {"grid": [["a", [1.0, 2.0]]], "chunk_size": 2, "x": (0.1, 0.3)}
    store = ChunkStore(tmp_path / "r.npz.partial", manifest)
    assert store.check(resume=False) == 0 and store.check(resume=True) == 0
    assert not store.folder.exists()  # made by the first save, not before
    chunk = {"p": np.array([[0.1, 0.2], [0.3, 1 / 3]]), "ok": np.array([True, False])}
    store.save(3, chunk)
    store.save(0, {k: v[:1] for k, v in chunk.items()})
    (store.folder / ".chunk-000004.npz.1-ab.tmp.npz").write_bytes(b"half")  # not a chunk
    assert _names(store.folder)[-3:] == ["chunk-000000.npz", "chunk-000003.npz",
                                         "manifest.json"]
    assert store.indices() == [0, 3]
    loaded = store.load()
    assert sorted(loaded) == [0, 3]
    for k, v in chunk.items():
        assert np.array_equal(loaded[3][k], v) and loaded[3][k].dtype == v.dtype
    # the same run resumes; a new run, or another run, is told what is in the way
    assert ChunkStore(store.folder, manifest).check(resume=True) == 2
    with pytest.raises(ParameterError, match=r"holds 2 chunk\(s\) of an unfinished run; add "
                                             r"--resume"):
        ChunkStore(store.folder, manifest).check(resume=False)
    other = dict(manifest, chunk_size=3)
    with pytest.raises(ParameterError, match=r"^--resume: '.*r.npz.partial' holds a different "
                                             r"run \(chunk_size differs"):
        ChunkStore(store.folder, other).check(resume=True)
    store.chunk_path(3).write_bytes(b"PK not an archive")  # changed by hand
    with pytest.raises(ParameterError, match=r"cannot read the kept chunk .*chunk-000003.npz'"
                                             r" \(.*\); remove that file to compute it again"):
        store.load()
    (store.folder / "manifest.json").write_text("{")
    with pytest.raises(ParameterError, match="no readable manifest.json"):
        ChunkStore(store.folder, manifest).check(resume=True)
    store.remove()
    assert _names(tmp_path) == []
