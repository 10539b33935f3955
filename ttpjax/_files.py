"""Output files: checked before any computation, written whole or not at all.

* :func:`check_file` and :func:`check_dir` validate an output path before the work that
  fills it starts (the folder exists and a file can really be created in it: a trial file
  is made and removed, since ``os.access`` says yes for /proc, read-only mounts and root);
  a bad path raises :class:`~ttpjax.params.ParameterError` naming the option, the path and
  the reason, and nothing is created.
* :func:`atomic_write` is the one way a file is written: through a temporary name in the
  same folder, renamed over the target (``os.replace``) only when the writer has finished,
  and removed on any failure or interrupt, so a reader never sees half a file.
  A failure while writing raises :class:`WriteError` (an ``OSError`` whose text is one line
  naming the file and the reason).
* :class:`ChunkStore` keeps the finished chunks of a long computation in a folder next to
  its output (one ``chunk-000003.npz`` per chunk, each written atomically, and a
  ``manifest.json`` describing the computation), so an interrupted run can resume.

No units: paths and arrays.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from .params import ParameterError

__all__ = ["ChunkStore", "WriteError", "atomic_write", "check_dir", "check_file", "make_dir"]


class WriteError(OSError):
    """A file or folder could not be written; ``str()`` is one line: the path and the reason."""

    def __init__(self, path, err: OSError):
        super().__init__(err.errno, err.strerror or str(err), str(path))

    def __str__(self) -> str:
        return f"cannot write {self.filename!r} ({self.strerror})"


def _reason(err: OSError) -> str:
    return err.strerror or type(err).__name__


def _probe(folder: Path) -> OSError | None:
    """None if a file can be created (and was removed again) in ``folder``, else the error."""
    try:
        fd, name = tempfile.mkstemp(dir=folder, prefix=".ttpjax-probe-")
    except OSError as err:
        return err
    os.close(fd)
    try:
        os.unlink(name)
    except OSError:
        pass
    return None


def check_file(path, suffixes, key: str = "--out") -> Path:
    """The output file ``path`` as a Path, checked before any computation; creates nothing.

    Its suffix must be one of ``suffixes`` (lower case, with the dot: ``(".csv", ".npz")``),
    it must not be a folder, and its folder must exist and take a new file. Otherwise
    ParameterError ``{key} = 'path': reason``.
    """
    out = Path(path)
    if out.suffix.lower() not in suffixes:
        raise ParameterError(f"{key} = {str(path)!r}: unknown format; allowed: a file name "
                             f"ending in {', '.join(suffixes)}")
    if out.is_dir():
        raise ParameterError(f"{key} = {str(path)!r}: is a directory")
    folder = out.parent
    if not folder.is_dir():
        raise ParameterError(f"{key} = {str(path)!r}: directory {str(folder)!r} does not "
                             "exist")
    _require_writable(folder, path, key)
    return out


def check_dir(path, key: str = "--out") -> Path:
    """The output folder ``path`` as a Path, checked before any computation; creates nothing.

    It must be a folder that takes a new file, or not exist yet with its nearest existing
    ancestor a folder that takes a new file (it is made, with any missing parents, when
    the first file is written: :func:`make_dir`). Otherwise ParameterError
    ``{key} = 'path': reason``.
    """
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"{key} = {str(path)!r}: exists and is not a directory")
    existing = next(p for p in (out, *out.absolute().parents) if p.exists())
    if not existing.is_dir():
        raise ParameterError(f"{key} = {str(path)!r}: {str(existing)!r} is a file, not a "
                             "directory")
    _require_writable(existing, path, key)
    return out


def _require_writable(folder: Path, path, key: str) -> None:
    """ParameterError ``{key} = 'path': cannot write in 'folder' (reason)`` unless a trial
    file can be made in ``folder``."""
    err = _probe(folder)
    if err is not None:
        raise ParameterError(f"{key} = {str(path)!r}: cannot write in {str(folder)!r} "
                             f"({_reason(err)})")


def make_dir(path) -> Path:
    """Create the folder ``path`` and its missing parents (no error if it exists);
    WriteError if it cannot be made."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise WriteError(path, err) from None
    return path


def _temporary_name(path: Path) -> Path:
    """A fresh hidden name next to ``path`` that keeps its suffix (writers that choose the
    format by suffix still see it)."""
    token = secrets.token_hex(4)
    return path.with_name(f".{path.name}.{os.getpid()}-{token}.tmp{path.suffix}")


def atomic_write(path, writer) -> Path:
    """Write the file ``path`` with ``writer(tmp)``, all of it or none of it.

    ``writer`` is called with a temporary path in the same folder (same suffix) and must
    create that file; it is then renamed over ``path`` (``os.replace``, atomic on one file
    system). If the writer or the rename fails, or the run is interrupted
    (KeyboardInterrupt), the temporary file is removed and ``path`` is left as it was.
    An ``OSError`` is raised as :class:`WriteError` naming ``path``. Returns ``path``.
    """
    path = Path(path)
    tmp = _temporary_name(path)
    try:
        writer(tmp)
        os.replace(tmp, path)
    except WriteError:
        raise
    except OSError as err:
        raise WriteError(path, err) from None
    finally:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
    return path


def _canonical(obj):
    """``obj`` as JSON reads it back (tuples as lists, floats exact), for comparison."""
    return json.loads(json.dumps(obj, allow_nan=True))


class ChunkStore:
    """Finished chunks of one computation, kept in ``folder`` until the output is complete.

    ``manifest`` (a JSON-able dict) describes the computation; it is written to
    ``folder/manifest.json`` with the first chunk, and a resumed run must bring an equal
    one. Chunk ``i`` is ``folder/chunk-{i:06d}.npz``, a dict of numpy arrays, written
    atomically, so every chunk file present is complete. The folder is created by the first
    :meth:`save`, not before.
    """

    MANIFEST = "manifest.json"

    def __init__(self, folder, manifest: dict):
        self.folder = Path(folder)
        self.manifest = _canonical(manifest)

    def chunk_path(self, index: int) -> Path:
        return self.folder / f"chunk-{int(index):06d}.npz"

    def indices(self) -> list[int]:
        """The chunk numbers present, ascending ([] when the folder does not exist)."""
        if not self.folder.is_dir():
            return []
        found = []
        for p in self.folder.glob("chunk-*.npz"):
            digits = p.stem.removeprefix("chunk-")
            if digits.isdigit():
                found.append(int(digits))
        return sorted(found)

    def check(self, resume: bool, key: str = "--out", resume_key: str = "--resume") -> int:
        """Before any computation: the number of chunks a run may keep (0 when the folder
        does not exist). An existing folder needs ``resume`` and a manifest equal to this
        one (else ParameterError naming the folder and the first field that differs, in
        the order of this manifest's keys)."""
        if not self.folder.exists():
            return 0
        where = str(self.folder)
        if not self.folder.is_dir():
            raise ParameterError(f"{key}: {where!r} is in the way (a file where the chunks of "
                                 "an unfinished run are kept); remove it")
        n = len(self.indices())
        if not resume:
            raise ParameterError(f"{key}: {where!r} holds {n} chunk(s) of an unfinished run; "
                                 f"add {resume_key} to finish it, or remove that folder to "
                                 "start again")
        try:
            stored = json.loads((self.folder / self.MANIFEST).read_text())
        except (OSError, ValueError) as err:
            raise ParameterError(f"{resume_key}: {where!r} has no readable {self.MANIFEST} "
                                 f"({err}); remove that folder to start again") from None
        if stored != self.manifest:
            fields = [*self.manifest, *(k for k in stored if k not in self.manifest)]
            diff = [k for k in fields if stored.get(k) != self.manifest.get(k)]
            raise ParameterError(f"{resume_key}: {where!r} holds a different run ({diff[0]} "
                                 "differs from this command's); remove that folder to "
                                 "start again, or give the command that made it")
        return n

    def load(self, resume_key: str = "--resume") -> dict[int, dict[str, np.ndarray]]:
        """Every chunk present: {index: {name: array}}. A chunk file that cannot be read
        (changed by hand) is a ParameterError naming it: removed, it is computed again."""
        out = {}
        for i in self.indices():
            path = self.chunk_path(i)
            try:
                with np.load(path) as data:
                    out[i] = {k: data[k] for k in data.files}
            except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
                raise ParameterError(f"{resume_key}: cannot read the kept chunk {str(path)!r} "
                                     f"({err}); remove that file to compute it again") from None
        return out

    def save(self, index: int, arrays: dict) -> Path:
        """Write chunk ``index`` (a dict of arrays) atomically; the folder and its manifest
        are made first if they do not exist yet."""
        if not (self.folder / self.MANIFEST).exists():
            make_dir(self.folder)
            text = json.dumps(self.manifest, indent=1) + "\n"
            atomic_write(self.folder / self.MANIFEST, lambda tmp: Path(tmp).write_text(text))

        def write(tmp):
            with open(tmp, "wb") as fh:
                np.savez(fh, **{k: np.asarray(v) for k, v in arrays.items()})

        return atomic_write(self.chunk_path(index), write)

    def remove(self) -> None:
        """Delete the folder and everything in it (once the output is complete)."""
        shutil.rmtree(self.folder, ignore_errors=True)
