"""A design problem: the config, free parameters, objective and constraints, and its values.

:class:`Problem` holds a validated config, its free parameters
(:mod:`~ttpjax.design.parameters`), the parsed objective
(:mod:`~ttpjax.design.objectives`) and the couplings, constraints and penalties
(:mod:`~ttpjax.design.constraints`), gathered in a :class:`Spec`. Its value and exact
reverse-mode gradient (physical units: P, or km for range objectives, per unit of each
parameter) are compiled once per problem *structure*: the config is an
:func:`~ttpjax.design.arrays.array_config` and the constraint numbers are array leaves,
so problems that differ only in numbers share every compiled function.

Batches: :meth:`Problem.value_batch` and :meth:`Problem.value_and_grad_batch` (and
:func:`objective_batch` on a scenario) evaluate many physical designs, vmapped in compiled
chunks of :data:`BATCH_CHUNK` (bounded memory, :mod:`ttpjax._batching`), the designs
checked (shape, parameter names, physical limits) before anything compiles.
:func:`batch_map` does the same for any per-design function (several metrics at once), on
an :func:`~ttpjax.design.arrays.array_config`.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import numbers
import os

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._batching import equal_width, map_chunks, map_in_passes
from .._dispatch import flat_jit
from ..config_paths import get_value, set_value
from ..grids import FrequencyGrid
from ..params import ParameterError
from ..performance import as_system
from ..scenarios import build, load_config, parse_override, validate_config
from ..system import structure, with_structure
from .arrays import _arrayify, plain_config
from .constraints import Constraint, Coupling, Penalty, check_sources, config_constraints
from .objectives import HALF_SAMPLE, Objective, band_limits, objective_value, parse_objective
from .parameters import _limits, check_params, free_params, normalise_for, set_free_value

__all__ = ["BATCH_CHUNK", "GRADIENT_VMAP_WIDTH", "Problem", "Spec", "batch_map", "check_chunk",
           "constraint_values", "design_config", "design_scenario", "design_structure",
           "gradient_pass_width", "in_gradient_passes",
           "load_scenario", "objective_batch", "penalty_value", "physical_objective"]


class Spec(eqx.Module):
    """What a design problem evaluates: params, objective, couplings, constraints, grid.

    A pytree: the free parameters, the objective, the grid and the *structure* of the
    couplings, constraints and penalties are static (hashed into the jit cache key), their
    numbers are array leaves (traced). Two problems that differ only in those numbers
    (min_field_of_view(30) vs min_field_of_view(35)) share every compiled function.
    ``structure``: the imager System's static structure (:func:`design_structure`), or None
    for a range-dependent front end.
    """

    params: tuple = eqx.field(static=True)
    objective: Objective = eqx.field(static=True)
    couplings: tuple = ()
    constraints: tuple = ()
    penalties: tuple = ()
    grid: FrequencyGrid | None = eqx.field(static=True, default=None)
    structure: tuple | None = eqx.field(static=True, default=None)


def design_config(theta, config, spec: Spec):
    """Config with physical values ``theta`` (1-D, order of spec.params) and couplings applied;
    a key tied to a free parameter (:data:`~ttpjax.design.parameters.TIED_KEYS`, SCN_TMP)
    follows it."""
    for i, p in enumerate(spec.params):
        config = set_free_value(config, p.path, theta[i])
    for c in spec.couplings:
        config = c.apply(config)
    return config


def design_scenario(cfg, spec: Spec):
    """The scenario of a design's config (:func:`design_config`), its imager the System with
    the problem's static structure (:func:`design_structure`) when it has one."""
    sc = build(cfg)
    if spec.structure is None:
        return sc
    return eqx.tree_at(lambda s: s.imager, sc,
                       with_structure(as_system(sc.imager), spec.structure))


def design_structure(config, spec: Spec, start) -> tuple | None:
    """The static structure (:func:`ttpjax.system.structure`) of a problem's System, decided
    once from the config's fixed numbers: the free parameters are traced, so every component
    that depends on them is kept and only what the fixed numbers make identically 1 (a
    jitter of 0, a boost of gain 1) leaves the traced model; the peak searches follow. None
    for a range-dependent front end (its System changes with range) and with turbulence
    (the front end's optics give the turbulence MTF of each range)."""
    out = []

    def trace(theta):
        sc = build(design_config(theta, plain_config(config), spec))
        imager = sc.imager
        out.append(None if getattr(imager, "range_dependent", False)
                   or sc.atmosphere.turbulence is not None
                   else structure(as_system(imager)))
        return jnp.zeros(())

    jax.make_jaxpr(trace)(jnp.asarray(start, float))
    return out[0]


def physical_objective(theta, config, spec: Spec):
    """The maximised objective at physical values theta (differentiable)."""
    return objective_value(design_scenario(design_config(theta, config, spec), spec),
                           spec.objective, spec.grid)


def constraint_values(theta, config, spec: Spec):
    """g_k (>= 0 feasible) of every constraint, as a 1-D array (empty if none)."""
    if not spec.constraints:
        return jnp.zeros((0,))
    cfg = design_config(theta, config, spec)
    return jnp.stack([jnp.asarray(c.value(cfg), float) for c in spec.constraints])


def penalty_value(theta, config, spec: Spec):
    if not spec.penalties:
        return jnp.zeros(())
    cfg = design_config(theta, config, spec)
    return sum(jnp.asarray(p.value(cfg), float) for p in spec.penalties)


@flat_jit
def _value_and_grad(theta, config, spec):
    return jax.value_and_grad(physical_objective)(theta, config, spec)


@flat_jit
def _value(theta, config, spec):
    return physical_objective(theta, config, spec)


@flat_jit
def _batch_values(thetas, config, spec):
    return jax.vmap(lambda theta: physical_objective(theta, config, spec))(thetas)


#: Designs per compiled call of :meth:`Problem.value_batch` / :func:`batch_map`.
BATCH_CHUNK = 128

#: Designs vectorised together in a reverse-mode pass (:meth:`Problem.value_and_grad_batch`,
#: ``jax.lax.map`` batch size, at most). Reverse mode keeps tens of grid-sized residuals per
#: design alive until the backward pass; passes of up to 64 designs keep them in cache
#: (``benchmarks/bench_gradient.py`` compares pass widths).
GRADIENT_VMAP_WIDTH = 64


def gradient_pass_width(n: int) -> int:
    """Designs per reverse pass for a batch of ``n``: the fewest passes of at most
    :data:`GRADIENT_VMAP_WIDTH`, all of one width (:func:`ttpjax._batching.equal_width`)."""
    return equal_width(n, GRADIENT_VMAP_WIDTH)


def in_gradient_passes(fn):
    """``fn`` (one design -> a pytree) mapped over the leading axis of its argument in
    passes of :func:`gradient_pass_width` designs (``jax.lax.map``); the last pass is
    padded with the last design, and the padding is dropped from the result."""
    return lambda xs: map_in_passes(fn, xs, GRADIENT_VMAP_WIDTH)


@flat_jit
def _batch_values_and_grads(thetas, config, spec):
    return in_gradient_passes(lambda theta: _value_and_grad(theta, config, spec))(thetas)


def check_chunk(chunk_size) -> int:
    """``chunk_size`` as an int >= 1 (ParameterError otherwise)."""
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, numbers.Integral) or \
            chunk_size < 1:
        raise ParameterError(f"chunk_size={chunk_size!r}: must be an integer >= 1")
    return int(chunk_size)


def batch_map(fn, *, chunk_size=BATCH_CHUNK):
    """``fn`` (one design -> a pytree of arrays) vmapped and jit-compiled once: the returned
    function takes arrays of equal length (one entry per design along the leading axis),
    evaluates them in chunks of ``chunk_size`` (the last padded with its last design, so
    every call reuses the one executable and device memory stays bounded by a chunk) and
    returns numpy arrays with the leading design axis.

    The building block of :meth:`Problem.value_batch`, for evaluations that are not one
    objective (several metrics at once, e.g. ``studies/boost.py``): write ``fn`` for one
    design on an :func:`array_config`, setting the design's values with :func:`set_value`.
    """
    chunk_size = check_chunk(chunk_size)
    call = jax.jit(jax.vmap(fn))

    def run(*columns):
        cols = [np.asarray(c) for c in columns]
        if not cols:
            raise ParameterError("batch_map: give at least one array of designs")
        lengths = {c.shape[0] if c.ndim else None for c in cols}
        if None in lengths or len(lengths) != 1 or 0 in lengths:
            raise ParameterError(f"batch_map: the arrays need one common, non-zero leading "
                                 f"length; got shapes {[c.shape for c in cols]}")
        return map_chunks(call, cols, chunk_size)

    return run


def _numeric(values, what) -> np.ndarray:
    """A float64 array of ``values``; ParameterError for ragged input, bools or non-numbers."""
    try:
        raw = np.asarray(values)
    except ValueError:
        raw = None
    if raw is None or raw.dtype == object:
        raise ParameterError(f"{what}: expected a rectangular array of numbers")
    if raw.dtype.kind not in "iuf":
        raise ParameterError(f"{what}: expected numbers, got {raw.dtype} values")
    return raw.astype(np.float64)


#: Free parameters up to which every corner of the search box is validated (beyond: each
#: parameter's two bounds with the others at their start).
BOX_CORNERS_UP_TO = 6


def _why_invalid(config, spec: Spec, theta) -> str:
    """'' when the design ``theta`` (couplings applied) passes the scenario's validation,
    else the validation's message."""
    try:
        validate_config(plain_config(design_config(np.asarray(theta, float), config, spec)))
    except ParameterError as err:
        return str(err)
    return ""


def _narrow_default_bounds(config, spec: Spec, start, given) -> tuple:
    """The free parameters with each *default* bound (not in ``given``) moved towards the
    start until the design there is valid (the others at their start), so that default
    bounds respect the scenario's cross-key checks (a free pitch stays above a fixed
    detector size). Bisection, in ln theta where the bound is positive. ``start``: the
    starting design (1-D, order of spec.params)."""
    out = []
    for i, p in enumerate(spec.params):
        ends = []
        for bound in (p.low, p.high):
            theta = start.copy()
            theta[i] = bound
            if p.path in given or _why_invalid(config, spec, theta) == "":
                ends.append(bound)
                continue
            log = bound > 0.0 and start[i] > 0.0
            bad, good = (math.log(bound), math.log(start[i])) if log else (bound, start[i])
            for _ in range(60):
                mid = 0.5 * (bad + good)
                theta[i] = math.exp(mid) if log else mid
                if _why_invalid(config, spec, theta) == "":
                    good = mid
                else:
                    bad = mid
            ends.append(math.exp(good) if log else good)
        out.append(dataclasses.replace(p, low=ends[0], high=ends[1]) if ends != [p.low, p.high]
                   else p)
    return tuple(out)


def _check_box(config, spec: Spec, start):
    """Every corner of the search box (finite bounds) passes the scenario's validation, with
    the couplings applied: the cross-key checks (detector <= pitch, integration time <=
    frame time...) are linear in the parameters they couple, so they then hold at every
    design a search can visit. A corner that a declared constraint excludes (g < 0 there,
    e.g. :func:`~ttpjax.design.detector_within_pitch`) is left to the search, whose result
    reports any constraint it ends up violating. ParameterError naming the corner and the
    check otherwise."""
    box = [i for i, p in enumerate(spec.params) if math.isfinite(p.low) and
           math.isfinite(p.high)]
    if not box:
        return
    sides = [(spec.params[i].low, spec.params[i].high) for i in box]
    if len(box) <= BOX_CORNERS_UP_TO:
        corners = list(itertools.product(*sides))
    else:
        corners = [tuple(start[box[j]] if j != k else side for j in range(len(box)))
                   for k, pair in enumerate(sides) for side in pair]
    for corner in corners:
        theta = start.copy()
        theta[box] = corner
        err = _why_invalid(config, spec, theta)
        if err and spec.constraints and np.any(
                np.asarray(constraint_values(jnp.asarray(theta), config, spec)) < 0.0):
            continue  # a declared constraint excludes the corner: the search handles it
        if err:
            where = ", ".join(f"{spec.params[i].path} = {v:g}" for i, v in zip(box, corner))
            raise ParameterError(f"search bounds: the design at {where} is not valid ({err}); "
                                 "narrow the bounds so that every design inside them is "
                                 "valid")


class Problem:
    """A design problem: config, free parameters, objective, couplings, constraints.

    ``Problem(config, objective, params, bounds=None, constraints=(), grid=None)``;
    ``constraints`` may mix :class:`Coupling`, :class:`Constraint` and :class:`Penalty`;
    the config's ``[constraints]`` table (:func:`config_constraints`) adds its own.
    The starting design is the config's values; a constraint it violates raises
    ValueError naming the constraint.
    """

    def __init__(self, config, objective, params, bounds=None, constraints=None, grid=None,
                 check=True):
        if isinstance(params, str):
            params = [params]
        params = list(params)
        if not params:
            raise ParameterError("no free parameters given")
        if len(set(params)) != len(params):
            raise ParameterError(f"free parameters repeated: {params}")
        config = normalise_for(plain_config(config), params)
        self.objective = parse_objective(objective)
        items = list(constraints or ())
        other = [c for c in items if not isinstance(c, (Coupling, Constraint, Penalty))]
        if other:
            raise ParameterError(f"constraints: {other!r} are not Coupling/Constraint/Penalty "
                                 "(use the named constructors in ttpjax.design)")
        items += config_constraints(config)
        check_sources(items, config)
        couplings = []
        for c in (c for c in items if isinstance(c, Coupling)):
            if c.target in params:
                raise ParameterError(f"{c.name}: {c.target} is derived (focal length = F# x D "
                                     "and the like) and cannot also be a free parameter")
            if c.fixed is not None and c.fixed in params:
                raise ParameterError(f"{c.name}: {c.fixed} is held fixed and cannot be free")
            couplings.append(c.resolved(config))
        ineqs = tuple(c for c in items if isinstance(c, Constraint))
        pens = tuple(c for c in items if isinstance(c, Penalty))
        free = free_params(config, params, bounds)  # checks every path names a number
        self.start = np.array([float(get_value(config, p)) for p in params])
        self.params = _narrow_default_bounds(config, Spec(free, self.objective,
                                                          tuple(couplings)),
                                             self.start, set(bounds or ()))
        spec = Spec(self.params, self.objective, tuple(couplings), ineqs, pens, grid)
        self.spec = dataclasses.replace(spec, structure=design_structure(config, spec,
                                                                         self.start))
        self.config = config
        self._cfg = _arrayify(config)
        if any(t.band == HALF_SAMPLE for t in self.objective.terms):
            sc = build(design_config(jnp.asarray(self.start), config, self.spec))
            for t in self.objective.terms:
                band_limits(sc, t)  # an unsampled imager: ParameterError now, not in a trace
        _check_box(config, self.spec, self.start)
        if check:
            self.check_feasible(self.start, "the starting design")

    # -- helpers
    @property
    def paths(self):
        return [p.path for p in self.params]

    def config_at(self, theta) -> dict:
        """Plain config (Python floats, couplings applied) at physical values theta."""
        return plain_config(design_config(jnp.asarray(theta, float), self._cfg, self.spec))

    def check_feasible(self, theta, what="design"):
        """Raise ValueError naming every constraint that ``theta`` violates."""
        if not self.spec.constraints:
            return
        g = np.asarray(constraint_values(jnp.asarray(theta, float), self._cfg, self.spec))
        bad = [(c, v) for c, v in zip(self.spec.constraints, g) if not v >= -1e-12]
        if bad:
            text = "; ".join(f"{c.name} ({c.describe}): g = {v:.4g} < 0" for c, v in bad)
            raise ValueError(f"{what} violates constraint(s): {text}")

    def value(self, theta=None):
        theta = self.start if theta is None else theta
        return float(_value(jnp.asarray(theta, float), self._cfg, self.spec))

    def value_and_grad(self, theta=None):
        theta = self.start if theta is None else theta
        v, g = _value_and_grad(jnp.asarray(theta, float), self._cfg, self.spec)
        return float(v), np.asarray(g)

    def check_designs(self, designs) -> np.ndarray:
        """Designs as a float array (n, len(params)), checked (ParameterError otherwise).

        ``designs``: an array (n, k) in the order of :attr:`paths`, a 1-D array of n
        values when there is one free parameter, or a dict {path: n values} naming every
        free parameter. Every value must be finite and inside the parameter's physical
        limits (:func:`param_limits`); the search bounds do not apply.
        """
        paths, k = self.paths, len(self.params)
        if isinstance(designs, dict):
            unknown = [str(p) for p in designs if p not in paths]
            missing = [p for p in paths if p not in designs]
            if unknown or missing:
                what = ([f"unknown parameter(s) {', '.join(unknown)}"] if unknown else []) + (
                    [f"missing {', '.join(missing)}"] if missing else [])
                raise ParameterError(f"designs: {'; '.join(what)}; the free parameters are "
                                     f"{', '.join(paths)}")
            cols = [_numeric(designs[p], f"designs[{p!r}]") for p in paths]
            if any(c.ndim != 1 for c in cols) or len({c.size for c in cols}) != 1:
                raise ParameterError("designs: each dict entry must be a 1-D list of values, "
                                     f"all of one length; got shapes {[c.shape for c in cols]}")
            arr = np.stack(cols, axis=1)
        else:
            arr = _numeric(designs, "designs")
            if arr.ndim == 1 and k == 1:
                arr = arr[:, None]
            if arr.ndim != 2 or arr.shape[1] != k:
                want = "(n,) or (n, 1)" if k == 1 else f"(n, {k})"
                raise ParameterError(f"designs: shape {arr.shape}; expected {want}: one row "
                                     f"per design, columns {', '.join(paths)}")
        if arr.shape[0] == 0:
            raise ParameterError("designs: no designs given")
        arr = arr.astype(np.float64)
        for j, p in enumerate(paths):
            lo, hi, lo_open, hi_open = _limits(self.config, p)
            col = arr[:, j]
            below = (col <= lo) if lo_open else (col < lo)
            above = (col >= hi) if hi_open else (col > hi)
            out = np.nonzero(~np.isfinite(col) | below | above)[0]
            if out.size:
                i = int(out[0])
                rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
                more = f" ({out.size} designs out of range)" if out.size > 1 else ""
                raise ParameterError(f"designs[{i}] {p} = {float(col[i])!r}: outside its "
                                     f"physical limits {rng} or not finite{more}")
        return arr

    def value_batch(self, designs, *, chunk_size=BATCH_CHUNK) -> np.ndarray:
        """The objective (physical units: P, or km) at many physical designs, vmapped.

        ``designs``: see :meth:`check_designs` (checked before anything is compiled). Evaluated
        in compiled chunks of ``chunk_size`` designs (the last padded), so device memory
        is bounded by one chunk; couplings apply, inequality constraints and penalties do
        not (evaluate them with :func:`constraint_values`). One compile per problem
        *structure*: problems that differ only in config values or constraint numbers
        reuse it. Returns a float array of shape (n,).
        """
        chunk_size = check_chunk(chunk_size)
        thetas = self.check_designs(designs)
        cfg, spec = self._cfg, self.spec
        return map_chunks(lambda t: _batch_values(t, cfg, spec), [thetas], chunk_size)

    def value_and_grad_batch(self, designs, *, chunk_size=BATCH_CHUNK):
        """(values (n,), gradients (n, k)) of the objective at many physical designs.

        The exact reverse-mode gradient of :meth:`value_and_grad` at each design (physical
        units per unit of each parameter, columns in the order of :attr:`paths`), for
        sensitivity maps over a design grid. ``designs`` and ``chunk_size`` as for
        :meth:`value_batch`; inside a chunk, equal passes of at most
        :data:`GRADIENT_VMAP_WIDTH` designs are vectorised at a time (cache-sized reverse
        passes, :func:`gradient_pass_width`).
        """
        chunk_size = check_chunk(chunk_size)
        thetas = self.check_designs(designs)
        cfg, spec = self._cfg, self.spec
        return map_chunks(lambda t: _batch_values_and_grads(t, cfg, spec), [thetas], chunk_size)

    def to_unit(self, theta):
        return jnp.stack([p.to_unit(theta[i]) for i, p in enumerate(self.params)])

    def from_unit(self, w):
        return jnp.stack([p.from_unit(w[i]) for i, p in enumerate(self.params)])


def load_scenario(scenario, overrides=None) -> dict:
    """Validated config from an embedded scenario name, a TOML file path or a config dict.

    ``overrides``: ``["imager.f_number=2.5", ...]`` or ``[(path, value), ...]``, applied
    before validation. A dict is validated too (a validated config passes unchanged).
    """
    if isinstance(scenario, (str, os.PathLike)):
        return load_config(scenario, overrides)
    if isinstance(scenario, dict):
        cfg = plain_config(scenario)
        for item in overrides or ():
            key, value = parse_override(item) if isinstance(item, str) else item
            cfg = set_value(cfg, key, value, create=True)
        return validate_config(cfg)
    raise ParameterError(f"scenario {type(scenario).__name__} {scenario!r:.60}: expected an "
                         "embedded scenario name (ttpjax.scenarios.available()), a path to a "
                         "TOML file, or a config dict (ttpjax.scenarios.load_config)")


def objective_batch(scenario, objective, params, designs, *, constraints=None, grid=None,
                    overrides=None, chunk_size=BATCH_CHUNK) -> np.ndarray:
    """The objective at many designs (``ttpjax.objective_batch``): physical values in,
    physical values (P, or km for range objectives) out, one per design.

    scenario: an embedded scenario name, a TOML path or a config dict (``overrides`` as
    for :func:`load_scenario`). objective: a :func:`ttpjax.design.parse_objective` string.
    params: the free config paths (a list, or one comma-separated string). designs: an
    array (n, len(params)) in the order of ``params``, a 1-D array when there is one
    parameter, or a dict {path: n values}. constraints: couplings (derived parameters)
    applied at every design; inequality constraints and penalties are accepted but not
    applied (they are not part of the objective). Evaluated vmapped, in compiled chunks
    of ``chunk_size`` designs (the last padded; device memory bounded by one chunk).

    Every input (scenario, params, objective, the designs' shape, numbers and physical
    limits, chunk_size) is checked before anything is compiled; ParameterError naming it
    otherwise. For repeated batches on one problem, set up a
    :class:`ttpjax.design.Problem` and call its ``value_batch``: problems of the same
    structure (other config values, other constraint numbers) share one compile.
    """
    check_chunk(chunk_size)
    parse_objective(objective)
    config = load_scenario(scenario, overrides)
    params = check_params(config, params)
    problem = Problem(config, objective, params, constraints=constraints, grid=grid,
                      check=False, bounds={p: (-math.inf, math.inf) for p in params})
    return problem.value_batch(designs, chunk_size=chunk_size)
