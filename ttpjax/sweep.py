"""Design sweeps: many designs of one scenario, compiled once, chunked, sharded over devices.

    out = sweep(load_config("report-4.5"),
                full_factorial({"imager.display.magnification": (5.0, 15.0, 100),
                                "imager.noise_psd_fL2_s_mrad2": (1e-5, 1e-4, 1000)}))
    out["probability"]          # [n_designs, n_ranges], chance removed
    out["imager.display.magnification"]   # [n_designs], the swept column

How it works:

* The model of one design is built *inside* the traced function: every swept key of the
  validated scenario config is replaced by a tracer with :func:`ttpjax.config_paths.set_value`
  (list entries as ``imager.h_pre[0].coef_mrad2`` or ``imager.h_pre.0.coef_mrad2``), then
  :func:`ttpjax.scenarios.build` and :func:`ttpjax.evaluate` run on it. That function is
  vmapped over the design axis and compiled ahead of time *once* for a fixed chunk shape;
  every chunk (the last one padded to the chunk size) reuses the same executable.
* Memory is bounded by the chunk size: only one chunk's intermediates live at a time (plus
  the next one in flight: chunks are dispatched one ahead so host copies overlap compute),
  and the results are copied into preallocated numpy arrays. Ask only for the ``outputs``
  you need to keep the result itself small.
* The design axis of each chunk is sharded over ``devices`` (default: all of
  ``jax.devices()``) with a one-axis :class:`jax.sharding.Mesh` and
  ``NamedSharding(mesh, P("batch"))``; the chunk size is rounded up to a multiple of the
  device count. On a machine with several GPUs the same call uses all of them.
* On a CPU, JAX makes one device of all the cores by default, and this model's long
  chain of small operations keeps little more than one core busy. :func:`use_cpu_devices`
  (called before the first JAX computation; importing ttpjax does not start JAX), or
  ``JAX_NUM_CPU_DEVICES=N`` in the environment, splits the host into N devices, and each
  core then runs its own shard of every chunk.

Multi-host use (untested here): start every process with ``jax.distributed.initialize()``
(coordinator address, process count and id from the environment or arguments) *before*
any other JAX call, and call :func:`sweep` with the same arguments on every process.
``jax.devices()`` then spans all hosts; each process builds only its addressable shards of a
chunk (``jax.make_array_from_callback``), and the results are gathered to every process
with ``jax.experimental.multihost_utils.process_allgather``.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.experimental import multihost_utils
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from . import _program_store
from .config_paths import get_value, set_value
from .grids import FrequencyGrid, default_grid
from .params import ParameterError
from .performance import evaluate
from .scenarios import build, load_config, validate_config

__all__ = ["DEFAULT_OUTPUTS", "PER_DESIGN", "CompiledSweep", "available_cores", "chunk_width",
           "compile_sweep", "full_factorial", "sweep", "use_cpu_devices"]

#: Performance fields returned by default, each [n_designs, n_ranges].
DEFAULT_OUTPUTS = ("probability", "probability_measured", "n_resolved", "n_sampled", "ttp_h",
                   "ttp_v", "contrast")
#: Fields that do not depend on range: returned as [n_designs] (first range's value).
PER_DESIGN = ("srr_h", "srr_v")
#: designs per compiled call: on a 2-core CPU, 16-128 run at the same CPU time per design
#: and 1024 is 1.7x slower (the [chunk, ranges, grid] intermediates leave the cache); see
#: benchmarks/RESULTS.md
DEFAULT_CHUNK = 128
ALL_OUTPUTS = ("contrast", "kappa", "ttp_h", "ttp_v", "ttp", "n_resolved", "n_sampled",
               "n_johnson", "srr_h", "srr_v", "probability", "probability_measured")


def full_factorial(spec: Mapping[str, tuple]) -> dict[str, np.ndarray]:
    """Every combination of ``{path: (start, stop, num)}`` (linspace each): a design grid.

    The first path varies slowest. Returns ``{path: array [prod(num)]}``.
    """
    axes = []
    for path, item in spec.items():
        if not (isinstance(item, (tuple, list)) and len(item) == 3):
            raise ParameterError(f"full_factorial[{path!r}] = {item!r}: give (start, stop, num)")
        start, stop, num = item
        if int(num) != num or num < 1:
            raise ParameterError(f"full_factorial[{path!r}]: num = {num!r} must be an int >= 1")
        axes.append(np.linspace(float(start), float(stop), int(num)))
    if not axes:
        return {}
    mesh = np.meshgrid(*axes, indexing="ij")
    return {path: m.reshape(-1) for path, m in zip(spec, mesh)}


def _is_factorial(grid: Mapping) -> bool:
    return bool(grid) and all(
        isinstance(v, tuple) and len(v) == 3 and not isinstance(v[2], float) for v in grid.values()
    )


def _check_paths(config: dict, columns: dict[str, np.ndarray]):
    """Every swept key exists, holds a float, and its sweep range passes validation."""
    for path, col in columns.items():
        current = get_value(config, path)
        if isinstance(current, bool) or not isinstance(current, (float, int)):
            raise ParameterError(f"sweep: {path} = {current!r} is not a numeric key")
        if not np.all(np.isfinite(col)):
            raise ParameterError(f"sweep: {path}: values must be finite")
        for value in (float(np.min(col)), float(np.max(col))):
            validate_config(set_value(config, path, value))


def _columns(grid) -> dict[str, np.ndarray]:
    if _is_factorial(grid):
        grid = full_factorial(grid)
    cols = {path: np.asarray(v, dtype=np.float64).reshape(-1) for path, v in grid.items()}
    if not cols:
        raise ParameterError("sweep: the design grid is empty (give {path: values})")
    sizes = {v.size for v in cols.values()}
    if len(sizes) != 1:
        raise ParameterError(f"sweep: columns have different lengths {sorted(sizes)}; use "
                             "full_factorial for a product grid")
    if sizes == {0}:
        raise ParameterError("sweep: the design grid has no designs")
    return cols


class CompiledSweep:
    """One executable for a chunk of designs of one scenario (see :func:`compile_sweep`).

    ``__call__(params)`` takes a [chunk_size, n_params] float array (host or device) and
    returns a dict of device arrays, sharded along the design axis.
    """

    def __init__(self, config, paths, range_km, chunk_size, devices, grid, outputs,
                 band_limit_h=None, band_limit_v=None, probabilities=()):
        self.config = config
        self.paths = tuple(paths)
        self.range_km = np.atleast_1d(np.asarray(range_km, dtype=np.float64))
        self.devices = tuple(devices)
        n_dev = len(self.devices)
        self.chunk_size = _round_up(chunk_size, n_dev)
        self.grid = grid
        self.outputs = tuple(outputs)
        self.probabilities = np.asarray(probabilities, dtype=np.float64).reshape(-1)
        self.mesh = Mesh(np.asarray(self.devices, dtype=object), ("batch",))
        self.sharding = NamedSharding(self.mesh, PartitionSpec("batch"))
        self.traces = 0
        ranges = jnp.asarray(self.range_km)

        def one(theta):
            self.traces += 1
            cfg = config
            for i, path in enumerate(self.paths):
                cfg = set_value(cfg, path, theta[i])
            sc = build(cfg)
            kw = dict(atmosphere=sc.atmosphere, enhancement=sc.enhancement, grid=grid,
                      band_limit_h=band_limit_h, band_limit_v=band_limit_v)
            perf = evaluate(sc.imager, sc.target, sc.task, ranges, **kw,
                            probabilities=(jnp.asarray(self.probabilities)
                                           if self.probabilities.size else None))
            out = {k: (getattr(perf, k)[0] if k in PER_DESIGN else getattr(perf, k))
                   for k in self.outputs}
            if self.probabilities.size:
                out.update(range_at_probability=perf.range_at_probability,
                           bracketed=perf.bracketed)
            return out

        # shard_map: every device runs the same per-device program on its block of the
        # chunk (so a run on one device with chunk_size/n_devices designs per call does
        # exactly the same arithmetic); the jit around it fixes the global shardings.
        local = jax.shard_map(jax.vmap(one), mesh=self.mesh, in_specs=PartitionSpec("batch"),
                              out_specs=PartitionSpec("batch"))
        self._fn = jax.jit(local, in_shardings=self.sharding, out_shardings=self.sharding)
        t0 = time.perf_counter()
        spec = jax.ShapeDtypeStruct((self.chunk_size, len(self.paths)), jnp.float64,
                                    sharding=self.sharding)
        if _program_store.enabled():  # the command line: read the program a run stored
            key = (config, self.paths, self.range_km, self.chunk_size, grid, self.outputs,
                   band_limit_h, band_limit_v, self.probabilities)

            def chunk(_, arrays):
                return local(arrays[0])

            exe = _program_store.program(_sweep_program, chunk, key, [spec], self.sharding,
                                         throughput=True)
            self.compiled = lambda params: exe([params])
        else:
            self.compiled = self._fn.lower(spec).compile()
        self.compile_seconds = time.perf_counter() - t0

    def put(self, params: np.ndarray):
        """A host chunk [chunk_size, n_params] as a global array sharded over the devices."""
        params = np.ascontiguousarray(params, dtype=np.float64)
        return jax.make_array_from_callback(params.shape, self.sharding, lambda idx: params[idx])

    def __call__(self, params):
        if not isinstance(params, jax.Array):
            params = self.put(params)
        return self.compiled(params)

    def run(self, theta, progress=False, done=None, on_chunk=None) -> dict[str, np.ndarray]:
        """All designs ``theta`` [n, n_params] in chunks; a dict of numpy outputs.

        Chunk i holds designs ``i * chunk_size`` up to ``(i + 1) * chunk_size`` (the last
        one padded with its last design); chunk i+1 is dispatched before chunk i is copied
        back, so at most two chunks are alive at once.

        done: ``{i: outputs of chunk i}`` computed before (the dicts ``on_chunk`` was
          given): copied into the result, not computed again.
        on_chunk: ``on_chunk(i, outputs)`` with each chunk computed here, in order, as
          soon as it is on the host (a dict of numpy arrays, padding dropped); e.g. to
          save it, so that an interrupted run loses at most the chunks in flight.
        """
        theta = np.asarray(theta, dtype=np.float64).reshape(-1, len(self.paths))
        n = theta.shape[0]
        size, n_r = self.chunk_size, self.range_km.size
        result = {k: np.empty((n,) if k in PER_DESIGN else (n, n_r)) for k in self.outputs}
        if self.probabilities.size:
            k = self.probabilities.size
            result.update(range_at_probability=np.empty((n, k)),
                          bracketed=np.empty((n, k), bool))
        bar = _Progress(n, progress)
        done = dict(done or {})
        n_chunks = -(-n // size)
        unknown = sorted(i for i in done if not 0 <= i < n_chunks)
        if unknown:
            raise ParameterError(f"sweep: done chunks {unknown}: this sweep has chunks 0 to "
                                 f"{n_chunks - 1} of {size} designs")

        def bounds(i):
            return i * size, min((i + 1) * size, n)

        for i, outputs in done.items():
            start, stop = bounds(i)
            for k in result:
                if k not in outputs or len(outputs[k]) != stop - start:
                    raise ParameterError(f"sweep: done chunk {i}: needs {k!r} with "
                                         f"{stop - start} rows")
                result[k][start:stop] = outputs[k]
            bar.update(stop - start)

        def chunk(i):
            block = theta[i * size:(i + 1) * size]
            if block.shape[0] < size:  # pad with the last design: same shape, same executable
                block = np.concatenate([block, np.repeat(block[-1:], size - block.shape[0], 0)])
            return self(block)

        todo = [i for i in range(n_chunks) if i not in done]
        pending = chunk(todo[0]) if todo else None
        for j, i in enumerate(todo):
            current = pending
            if j + 1 < len(todo):
                pending = chunk(todo[j + 1])  # dispatched before we block on `current`
            start, stop = bounds(i)
            outputs = {k: v[: stop - start] for k, v in _fetch(current).items()}
            del current
            for k, v in outputs.items():
                result[k][start:stop] = v
            if on_chunk is not None:
                on_chunk(i, outputs)
            bar.update(stop - start)
        return result


def _sweep_program():
    """The identity of a :class:`CompiledSweep`'s program in the program store
    (:mod:`ttpjax._program_store`): the sweep's settings are its key."""


def compile_sweep(config, paths: Sequence[str], *, ranges_km=None, chunk_size=None,
                  devices=None, grid: FrequencyGrid | None = None, outputs=DEFAULT_OUTPUTS,
                  band_limit_h=None, band_limit_v=None, probabilities=()) -> CompiledSweep:
    """Compile the vmapped, sharded model of ``config`` over the swept ``paths`` once.

    ``probabilities``: the ranges (km) at which P falls to each of them are returned too,
    as ``range_at_probability`` [n, k] with ``bracketed`` [n, k] (from
    :func:`ttpjax.range_at_probability`, solved inside the same compiled call).
    """
    if isinstance(config, str):
        config = load_config(config)
    unknown = [k for k in outputs if k not in ALL_OUTPUTS]
    if unknown:
        raise ParameterError(f"sweep outputs {unknown}: choose from {', '.join(ALL_OUTPUTS)}")
    q = np.asarray(probabilities, dtype=np.float64).reshape(-1)
    if not np.all((q > 0.0) & (q < 1.0)):
        raise ParameterError(f"sweep: probabilities={q.tolist()!r}: each must lie strictly "
                             "between 0 and 1")
    if ranges_km is None:
        ranges_km = np.asarray(build(config).range_km)
    r = np.atleast_1d(np.asarray(ranges_km, dtype=np.float64))
    if r.size == 0 or not np.all(np.isfinite(r)) or np.any(r <= 0.0):
        raise ParameterError(f"sweep: ranges_km={r.tolist()!r} must be finite and > 0 km")
    chunk_size = DEFAULT_CHUNK if chunk_size is None else chunk_size
    if int(chunk_size) < 1:
        raise ParameterError(f"sweep: chunk_size={chunk_size!r} must be >= 1")
    devices = list(jax.devices() if devices is None else devices)
    if not devices:
        raise ParameterError("sweep: no devices")
    return CompiledSweep(config, paths, r, chunk_size, devices,
                         grid if grid is not None else default_grid(), outputs,
                         band_limit_h, band_limit_v, q)


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def use_cpu_devices(n: int | None = None) -> int:
    """Split the host CPU into ``n`` JAX devices (default: one per core) for sweeps.

    :func:`sweep` shards every chunk over all devices, so each core then runs one shard as
    its own program, instead of all cores sharing one program that keeps about one of them
    busy (see benchmarks/RESULTS.md). Only CPU devices are affected; computations that are
    not sharded run on the first device, as before. JAX fixes its device count when it
    starts: call this before the first JAX computation. Returns ``n``; raises RuntimeError
    if JAX has already started with a different number of CPU devices.
    """
    if n is None:
        n = available_cores()
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise ParameterError(f"use_cpu_devices: n={n!r} must be an integer >= 1")
    n = int(n)
    try:
        jax.config.update("jax_num_cpu_devices", n)
    except RuntimeError:  # JAX has started: fine if it already has n CPU devices
        have = len(jax.devices("cpu"))
        if have != n:
            raise RuntimeError(
                f"use_cpu_devices({n}): JAX has already started with {have} CPU device(s); "
                f"call it before the first JAX computation, or set JAX_NUM_CPU_DEVICES={n} "
                "in the environment") from None
    return n


class _Progress:
    """A one-line stderr progress bar (no dependency)."""

    def __init__(self, total, enabled, stream=None, width=30):
        self.total, self.enabled, self.width = total, enabled, width
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.done = 0

    def update(self, n):
        self.done += n
        if not self.enabled:
            return
        frac = self.done / self.total
        rate = self.done / max(time.perf_counter() - self.t0, 1e-9)
        bar = "#" * int(round(frac * self.width))
        self.stream.write(f"\rsweep [{bar:<{self.width}}] {self.done}/{self.total} designs "
                          f"{rate:,.0f}/s")
        if self.done >= self.total:
            self.stream.write("\n")
        self.stream.flush()


def _fetch(arrays) -> dict[str, np.ndarray]:
    if jax.process_count() > 1:
        return {k: np.asarray(multihost_utils.process_allgather(v, tiled=True))
                for k, v in arrays.items()}
    return {k: np.asarray(v) for k, v in arrays.items()}


def chunk_width(n_designs: int, chunk_size=None, n_devices: int = 1) -> int:
    """Designs per compiled call of :func:`sweep`: ``chunk_size`` (default DEFAULT_CHUNK) but
    no more than ``n_designs``, rounded up to a multiple of ``n_devices``. Chunk i of a
    sweep holds designs ``i * width`` to ``(i + 1) * width``."""
    size = min(int(DEFAULT_CHUNK if chunk_size is None else chunk_size), int(n_designs))
    return _round_up(size, n_devices)


def _round_up(size: int, n_devices: int) -> int:
    """``size`` rounded up to a multiple of ``n_devices`` (each device gets equal rows)."""
    return int(-(-int(size) // n_devices) * n_devices)


def sweep(config, grid, *, ranges_km=None, chunk_size=None, progress=True, devices=None,
          frequency_grid: FrequencyGrid | None = None, outputs=DEFAULT_OUTPUTS,
          band_limit_h=None, band_limit_v=None, probabilities=(), done=None,
          on_chunk=None) -> dict[str, np.ndarray]:
    """Evaluate a scenario for many designs, in bounded memory, on every device.

    config: a validated scenario config (:func:`ttpjax.scenarios.load_config`) or a
      scenario name/path. grid: ``{path: values}`` (equal lengths, one design per index)
      or a full-factorial spec ``{path: (start, stop, num)}`` (see :func:`full_factorial`).
      Paths are the scenario's dotted keys; list entries by number
      (``imager.h_pre.0.coef_mrad2``). The sweep range of each key is validated first.
    ranges_km: ranges (default: the scenario's). chunk_size: designs per compiled call
      (default DEFAULT_CHUNK; rounded up to a multiple of the device count; the last chunk
      is padded).
    progress: a stderr progress bar. devices: default ``jax.devices()``.
    frequency_grid: the model's frequency grid (default :func:`ttpjax.default_grid`).
    outputs: Performance fields to return (see ``ALL_OUTPUTS``).
    probabilities: also solve for the range (km) at which P (chance removed) falls to each
      of them (:func:`ttpjax.range_at_probability` on the same prepared model, in the same
      compiled call).
    done, on_chunk: chunks computed before, and a hook called with each chunk computed now
      (see :meth:`CompiledSweep.run`; chunk i holds designs ``i * w`` to ``(i + 1) * w``,
      ``w`` = :func:`chunk_width`): to keep finished chunks and resume an interrupted
      sweep.

    Returns a dict of numpy arrays: each output [n_designs, n_ranges] (``srr_h``/``srr_v``:
    [n_designs]), ``range_km`` [n_ranges], and each swept column [n_designs]; with
    ``probabilities``, ``range_at_probability`` and ``bracketed`` [n_designs, k] (a range
    outside 0.01-100 km is reported at the nearer end with ``bracketed`` False).
    """
    if isinstance(config, str):
        config = load_config(config)
    cols = _columns(grid)
    _check_paths(config, cols)
    paths = list(cols)
    theta = np.stack([cols[p] for p in paths], axis=1)
    n = theta.shape[0]
    fn = compile_sweep(config, paths, ranges_km=ranges_km, chunk_size=chunk_width(n, chunk_size),
                       devices=devices, grid=frequency_grid, outputs=outputs,
                       band_limit_h=band_limit_h, band_limit_v=band_limit_v,
                       probabilities=probabilities)
    result = fn.run(theta, progress=progress, done=done, on_chunk=on_chunk)
    result["range_km"] = fn.range_km.copy()
    for p in paths:
        result[p] = cols[p].copy()
    sweep.last_info = {"compiles": fn.traces, "chunks": -(-n // fn.chunk_size),
                       "chunk_size": fn.chunk_size, "devices": len(fn.devices),
                       "compile_seconds": fn.compile_seconds}
    return result


sweep.last_info = {}
