"""How the command line compiles: JAX's persistent compilation cache and XLA's options.

The ``ttpjax`` program keeps what JAX compiles in a user cache directory, so the second
run of a command reads its programs instead of compiling them again, and compiles its
programs with :data:`FAST_COMPILE_OPTIONS` (a sweep's with :data:`SWEEP_COMPILE_OPTIONS`)
where this jaxlib knows them (:func:`ttpjax._program_store.accepted_options`). Python callers
are left alone: ``jax.config.update("jax_compilation_cache_dir", ...)`` and their
compiler options are theirs to set.
"""

from __future__ import annotations

import os
from pathlib import Path

#: Environment variable: the compile cache's directory, or ``0``/``off`` for no cache.
COMPILE_CACHE_ENV = "TTPJAX_COMPILE_CACHE"
#: XLA options of a sweep's program, which runs over every chunk of its grid: XLA's older
#: CPU fusion emitters, which compile a ttpjax model in markedly less time and run it as
#: fast (see benchmarks/RESULTS.md).
SWEEP_COMPILE_OPTIONS = {"xla_cpu_use_fusion_emitters": False}
#: XLA options of the command line's other programs (an evaluation, a gradient, a search's
#: model, a grid of a few batches): those of a sweep, with the CPU backend's (LLVM's)
#: optimisation off. These programs run for milliseconds, a few to a few hundred times,
#: after compiling for seconds: unoptimised machine code compiles in about half the time
#: and runs them in about twice theirs, with the same values to rounding.
FAST_COMPILE_OPTIONS = {**SWEEP_COMPILE_OPTIONS, "xla_backend_optimization_level": 0}


def compile_cache_dir(environ=None) -> Path | None:
    """The directory of the command line's persistent compilation cache, or None when off.

    Args:
        environ: the environment to read (default ``os.environ``).

    Returns:
        ``$TTPJAX_COMPILE_CACHE`` when it names a directory; None when it is ``0``, ``off``,
        ``false`` or ``no`` (any case); otherwise ``$XDG_CACHE_HOME/ttpjax/jax``, or
        ``~/.cache/ttpjax/jax`` when ``XDG_CACHE_HOME`` is unset or empty.
    """
    environ = os.environ if environ is None else environ
    value = environ.get(COMPILE_CACHE_ENV, "").strip()
    if value.lower() in ("0", "off", "false", "no"):
        return None
    if value:
        return Path(value).expanduser()
    base = environ.get("XDG_CACHE_HOME", "").strip()
    return (Path(base) if base else Path.home() / ".cache") / "ttpjax" / "jax"


def compile_cache_settings(path: Path) -> dict:
    """The ``jax.config`` settings that keep every compiled program in ``path``.

    The thresholds are lowered so that the many small CPU executables of a command are
    kept too (by default JAX keeps only programs that took over a second to compile).
    """
    return {
        "jax_compilation_cache_dir": str(path),
        "jax_persistent_cache_min_compile_time_secs": 0.0,
        "jax_persistent_cache_min_entry_size_bytes": -1,  # no size minimum
    }


def program_store_dir(path: Path) -> Path:
    """Where the command line keeps its exported programs (:mod:`ttpjax._program_store`):
    a folder inside the compile cache's directory ``path``, so that one setting (and one
    ``rm -r``) covers both."""
    return Path(path) / "ttpjax-programs"
