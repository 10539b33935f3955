"""Couplings, inequality constraints and penalties of a design problem, and their constructors.

* :class:`Coupling`: a derived parameter set after the free ones (focal length = F# x D
  at a fixed aperture: :func:`fixed_aperture`; :func:`fixed_focal_length`);
* :class:`Constraint`: an inequality g(design) >= 0, dimensionless and scaled to O(1)
  (:func:`min_field_of_view` in degrees, :func:`detector_within_pitch`,
  :func:`max_array_size`, :func:`max_array_for_field`, :func:`max_pixels`,
  :func:`max_f_number`, :func:`max_aperture` in focal-length units, :func:`bound_constraint`
  on any path);
* :class:`Penalty`: ``weight x fn(design)`` subtracted from the maximised objective
  (:func:`aperture_penalty`, in objective units per focal-length unit).

A scenario's ``[constraints]`` table (:func:`config_constraints`) and the command line's
constraint options build the same objects.

All three are equinox Modules: their *structure* (name, the function, the paths it reads,
the text) is static and hashed into the jit cache key, their *numbers* (``values``, a
penalty's ``weight``) are array leaves, traced arguments of the compiled model. So
``min_field_of_view(30)`` and ``min_field_of_view(35)`` share one compiled model (and one
compiled search): the built-in constructors return the same function object for the same
paths (cached factories) and put every number into ``values``. A function written by hand
(a lambda) is hashed by identity: build it once and reuse it, and pass its numbers as
``values`` (``fn(get, *values)``) rather than closing over them.
"""

from __future__ import annotations

import functools
import math
import numbers
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..config_paths import get_value, set_value
from ..params import ParameterError

__all__ = ["Constraint", "Coupling", "Penalty", "aperture_penalty", "bound_constraint",
           "config_constraints", "detector_within_pitch", "feasibility", "fixed_aperture",
           "fixed_focal_length", "max_aperture", "max_array_for_field", "max_array_size",
           "max_f_number", "max_pixels",
           "min_field_of_view"]


def _numbers(values):
    """A tuple of float64 numpy scalars (array leaves: traced under jit, not hashed)."""
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (numbers.Real, np.ndarray, jnp.ndarray)):
            raise ParameterError(f"constraint value {v!r}: expected a number")
        out.append(np.asarray(v, np.float64) if not isinstance(v, jax.core.Tracer) else v)
    return tuple(out)


def _getter(config):
    return lambda p: get_value(config, p)


def _fill(template, values):
    """``template`` with its ``{0}``, ``{1:g}``... filled from concrete ``values``."""
    if not values or "{" not in template:
        return template
    try:
        return template.format(*(float(v) for v in values))
    except (IndexError, KeyError, ValueError, TypeError, jax.errors.ConcretizationTypeError):
        return template


class Coupling(eqx.Module):
    """A derived parameter: ``target`` is set to ``fn(get, *values)`` after the free
    parameters.

    ``get(path)`` returns the current (possibly traced) value of any config path;
    ``values`` are numbers, traced in the compiled model (change them without a recompile).
    Built by :func:`fixed_aperture`, :func:`fixed_focal_length` or directly, e.g.
    ``Coupling("same boost V", "imager.v_post[1].gain", lambda get: get(GAIN), (GAIN,))``.
    ``fixed``: a path the coupling holds fixed (it cannot be free); ``resolve(get)``: the
    values from the starting design, filled in when the problem is set up.
    """

    name: str = eqx.field(static=True)
    target: str = eqx.field(static=True)
    fn: Callable = eqx.field(static=True)
    sources: tuple = eqx.field(static=True)
    values: tuple
    fixed: str | None = eqx.field(static=True)
    resolve: Callable | None = eqx.field(static=True)

    def __init__(self, name, target, fn, sources=(), values=(), *, fixed=None, resolve=None):
        self.name, self.target, self.fn = name, target, fn
        self.sources = tuple(sources)
        self.values = _numbers(values)
        self.fixed, self.resolve = fixed, resolve

    def resolved(self, config):
        """This coupling with ``values`` from ``resolve`` at ``config`` (itself if none)."""
        if self.resolve is None:
            return self
        return Coupling(self.name, self.target, self.fn, self.sources,
                        self.resolve(_getter(config)), fixed=self.fixed)

    def apply(self, config):
        if self.resolve is not None:
            raise ParameterError(f"{self.name}: its values come from the starting design; "
                                 "set up a design Problem (or call .resolved(config)) first")
        return set_value(config, self.target, self.fn(_getter(config), *self.values))


class Constraint(eqx.Module):
    """An inequality g = fn(get, *values) >= 0 (dimensionless, scaled to O(1)); violated
    when g < 0.

    ``describe`` is a human-readable statement (used in error messages and reports); given
    as a template, its ``{0:g}``, ``{1:g}``... are filled from ``values``, which are traced
    in the compiled model (a constraint with other numbers reuses the compiled model).
    """

    name: str = eqx.field(static=True)
    fn: Callable = eqx.field(static=True)
    template: str = eqx.field(static=True)
    sources: tuple = eqx.field(static=True)
    values: tuple
    unit: str = eqx.field(static=True)

    def __init__(self, name, fn, describe="", sources=(), values=(), unit=""):
        self.name, self.fn, self.template = name, fn, describe
        self.sources = tuple(sources)
        self.values = _numbers(values)
        self.unit = unit

    @property
    def describe(self) -> str:
        return _fill(self.template, self.values)

    def value(self, config):
        return self.fn(_getter(config), *self.values)

    def limit_derivative(self, config) -> float:
        """dg / d(limit) at ``config``, the limit being ``values[0]`` (in :attr:`unit`);
        NaN for a constraint without numbers. With the search's multiplier it gives the
        shadow price of the limit (:func:`ttpjax.design.search.optimize`)."""
        if not self.values:
            return math.nan
        get = _getter(config)
        rest = self.values[1:]
        return float(jax.grad(lambda c: jnp.asarray(self.fn(get, c, *rest), float))(
            jnp.asarray(self.values[0], float)))


class Penalty(eqx.Module):
    """An additive term ``weight * fn(get, *values)`` subtracted from the maximised
    objective (``weight`` and ``values`` traced)."""

    name: str = eqx.field(static=True)
    fn: Callable = eqx.field(static=True)
    weight: np.ndarray
    values: tuple

    def __init__(self, name, fn, weight=1.0, values=()):
        self.name, self.fn = name, fn
        (self.weight,) = _numbers((weight,))
        self.values = _numbers(values)

    def value(self, config):
        return self.weight * self.fn(_getter(config), *self.values)


@functools.cache
def _aperture_fns(f_number, focal_length):
    def fn(get, diameter):
        return get(f_number) * diameter

    def resolve(get):
        return (float(get(focal_length)) / float(get(f_number)),)

    return fn, resolve


def fixed_aperture(diameter=None, *, f_number="imager.f_number",
                   focal_length="imager.focal_length_cm", name="fixed aperture"):
    """Hold the aperture diameter D fixed: focal_length = F# x D (D in focal-length units).

    ``diameter=None`` takes D = focal_length / F# of the starting design (resolved when the
    problem is set up). Use with f_number free (focal length follows).
    """
    fn, resolve = _aperture_fns(f_number, focal_length)
    if diameter is None:
        return Coupling(name, focal_length, fn, (f_number, focal_length), (math.nan,),
                        resolve=resolve)
    return Coupling(name, focal_length, fn, (f_number, focal_length), (diameter,))


@functools.cache
def _focal_fns(focal_length, f_number, aperture, given):
    if aperture is None:
        return (lambda get, fl: fl) if given else (lambda get: get(focal_length))
    if given:
        return lambda get, fl: fl / get(f_number)
    return lambda get: get(focal_length) / get(f_number)


def fixed_focal_length(focal_length_value=None, *, focal_length="imager.focal_length_cm",
                       f_number="imager.f_number", aperture=None, name="fixed focal length"):
    """Hold the focal length fixed (it must not be a free parameter).

    With ``aperture`` (a config path) the aperture follows as focal_length / F#; without, the
    front end derives it from F# and the (fixed) focal length.
    """
    given = focal_length_value is not None
    fn = _focal_fns(focal_length, f_number, aperture, given)
    return Coupling(name, aperture or focal_length, fn, (focal_length, f_number),
                    (focal_length_value,) if given else (), fixed=focal_length)


@functools.cache
def _fov_fn(pixels, pitch, focal_length):
    def fn(get, fov_deg, pitch_per_focal_unit):
        half = get(pixels) * get(pitch) * pitch_per_focal_unit / (2.0 * get(focal_length))
        return jnp.degrees(2.0 * jnp.arctan(half)) / fov_deg - 1.0

    return fn


#: The pixel-count key of each axis of a field of view.
FOV_AXES = {"h": "imager.pixels_h", "v": "imager.pixels_v"}


def min_field_of_view(fov_deg, *, axis="h", pixels=None, pitch="imager.pitch_um",
                      focal_length="imager.focal_length_cm", pitch_per_focal_unit=1e-4,
                      name=None):
    """The full field of view along ``axis`` is at least ``fov_deg`` degrees.

    Field of view = 2 atan(N p / (2 f)) (exact, not the small-angle N p / f), N the pixel
    count of the axis (``imager.pixels_h`` for ``axis="h"``, ``imager.pixels_v`` for
    ``"v"``, or the path ``pixels``), p the pitch and f the focal length;
    ``pitch_per_focal_unit`` converts the pitch to focal-length units (1e-4: um to cm).
    g = FOV / fov_deg - 1.
    """
    if axis not in FOV_AXES:
        raise ParameterError(f"min_field_of_view(axis={axis!r}): use 'h' or 'v'")
    if isinstance(fov_deg, numbers.Real) and not 0.0 < fov_deg < 180.0:
        raise ParameterError(f"min_field_of_view({fov_deg!r}): a full field of view in "
                             "degrees, 0 < value < 180")
    pixels = pixels or FOV_AXES[axis]
    return Constraint(name or f"minimum field of view ({axis})",
                      _fov_fn(pixels, pitch, focal_length),
                      f"2 atan({pixels} x {pitch} / 2 {focal_length}) >= {{0:g}} deg",
                      (pixels, pitch, focal_length), (fov_deg, pitch_per_focal_unit), unit="deg")


@functools.cache
def _detector_fn(detector, pitch):
    return lambda get: 1.0 - get(detector) / get(pitch)


def detector_within_pitch(*, detector="imager.detector_um", pitch="imager.pitch_um",
                          name="detector no larger than its pitch"):
    """detector size <= pitch."""
    return Constraint(name, _detector_fn(detector, pitch), f"{detector} <= {pitch}",
                      (detector, pitch))


@functools.cache
def _array_fn(pixels):
    return lambda get, n_max: 1.0 - get(pixels) / n_max


def max_array_size(n_max, *, pixels="imager.pixels_h", name="maximum array size"):
    """pixels <= n_max (one axis)."""
    return Constraint(name, _array_fn(pixels), f"{pixels} <= {{0:g}}", (pixels,), (n_max,),
                      unit="pixel")


@functools.cache
def _field_array_fn(fov, pitch, focal_length):
    def fn(get, n_max, pitch_per_focal_unit):
        n = (2.0 * get(focal_length) * jnp.tan(jnp.radians(get(fov)) / 2.0)
             / (get(pitch) * pitch_per_focal_unit))
        return 1.0 - n / n_max

    return fn


def max_array_for_field(n_max, *, fov="imager.fov_h_deg", pitch="imager.pitch_um",
                        focal_length="imager.focal_length_cm", pitch_per_focal_unit=1e-4,
                        name="maximum array size"):
    """The array that covers a given field has at most ``n_max`` pixels along its axis.

    For an imager given by its field of view (``fov``, degrees, a config key) rather than
    by its pixel count: the pixels across the field are N = 2 f tan(FOV/2) / p (the exact
    inverse of :func:`min_field_of_view`'s 2 atan(N p / (2 f))), f the focal length and p
    the pitch (``pitch_per_focal_unit`` converts it to focal-length units: 1e-4, um to cm).
    N is continuous (the smallest array that covers the field, before rounding up).
    g = 1 - N / n_max.
    """
    return Constraint(name, _field_array_fn(fov, pitch, focal_length),
                      f"2 {focal_length} tan({fov} / 2) / {pitch} <= {{0:g}}",
                      (fov, pitch, focal_length), (n_max, pitch_per_focal_unit), unit="pixel")


@functools.cache
def _pixels_fn(pixels_h, pixels_v):
    return lambda get, n_max: 1.0 - get(pixels_h) * get(pixels_v) / n_max


def max_pixels(n_max, *, pixels_h="imager.pixels_h", pixels_v="imager.pixels_v",
               name="maximum pixel count"):
    """pixels_h x pixels_v <= n_max (the detector count of the array)."""
    return Constraint(name, _pixels_fn(pixels_h, pixels_v),
                      f"{pixels_h} x {pixels_v} <= {{0:g}}", (pixels_h, pixels_v), (n_max,),
                      unit="pixel")


def max_f_number(n_max, *, f_number="imager.f_number", name="maximum F-number"):
    """F# <= n_max."""
    return bound_constraint(f_number, high=n_max, name=name)


@functools.cache
def _max_aperture_fn(f_number, focal_length):
    return lambda get, d_max: 1.0 - get(focal_length) / get(f_number) / d_max


def max_aperture(diameter_max, *, f_number="imager.f_number",
                 focal_length="imager.focal_length_cm", name="maximum aperture"):
    """Aperture D = focal_length / F# <= diameter_max (weight/size proxy; focal-length units)."""
    return Constraint(name, _max_aperture_fn(f_number, focal_length),
                      f"{focal_length} / {f_number} <= {{0:g}}", (f_number, focal_length),
                      (diameter_max,), unit="focal-length unit")


@functools.cache
def _aperture_size_fn(f_number, focal_length):
    return lambda get: get(focal_length) / get(f_number)


def aperture_penalty(weight, *, f_number="imager.f_number",
                     focal_length="imager.focal_length_cm", name="aperture penalty"):
    """Weight proxy: subtract weight x D (D = focal_length / F#) from the objective."""
    return Penalty(name, _aperture_size_fn(f_number, focal_length), weight)


@functools.cache
def _bound_fn(path, low_sign, high_sign):
    """g = min of the lower and upper bound terms; ``*_sign``: None (no bound), or whether
    that bound is > 0 (scaled relative to it) or not (an absolute difference)."""

    def fn(get, *bounds):
        v, gs, k = get(path), [], 0
        if low_sign is not None:
            low = bounds[k]
            k += 1
            gs.append(v / low - 1.0 if low_sign else v - low)
        if high_sign is not None:
            high = bounds[k]
            gs.append(1.0 - v / high if high_sign else high - v)
        return jnp.min(jnp.stack([jnp.asarray(g, float) for g in gs]))

    return fn


def bound_constraint(path, low=None, high=None, name=None, unit=""):
    """A general bound on any path (e.g. a derived focal length): low <= value <= high."""
    if low is None and high is None:
        raise ParameterError(f"bound_constraint({path!r}): give low, high or both")
    fn = _bound_fn(path, None if low is None else bool(low > 0),
                   None if high is None else bool(high > 0))
    lo = "-inf" if low is None else "{0:g}"
    hi = "inf" if high is None else ("{1:g}" if low is not None else "{0:g}")
    return Constraint(name or f"bound on {path}", fn, f"{lo} <= {path} <= {hi}", (path,),
                      tuple(b for b in (low, high) if b is not None), unit=unit)


#: Focal-length units (cm) per mm, for the ``[constraints]`` apertures given in mm.
_CM_PER_MM = 0.1


def config_constraints(config) -> list:
    """The couplings and constraints of a config's ``[constraints]`` table (empty if none).

    Keys (validated by :data:`ttpjax.scenarios.CONSTRAINTS`): ``min_fov_h_deg`` and
    ``min_fov_v_deg`` (:func:`min_field_of_view`), ``fixed_aperture_mm`` (a
    :func:`fixed_aperture` coupling: the focal length follows F#), ``max_aperture_mm``
    (:func:`max_aperture`), ``max_f_number`` and ``max_pixels``. Apertures are converted
    to the focal length's unit (cm).
    """
    table = (config or {}).get("constraints") or {}
    makers = {
        "fixed_aperture_mm": lambda v: fixed_aperture(v * _CM_PER_MM),
        "min_fov_h_deg": lambda v: min_field_of_view(v, axis="h"),
        "min_fov_v_deg": lambda v: min_field_of_view(v, axis="v"),
        "max_aperture_mm": lambda v: max_aperture(v * _CM_PER_MM),
        "max_f_number": max_f_number,
        "max_pixels": max_pixels,
    }
    unknown = sorted(set(table) - set(makers))
    if unknown:
        raise ParameterError(f"constraints: unknown key(s) {', '.join(unknown)}; known: "
                             f"{', '.join(makers)}")
    return [makers[k](float(table[k])) for k in makers if k in table]


def check_sources(items, config) -> None:
    """Every path a coupling, constraint or penalty reads is a key of ``config``
    (ParameterError naming the constraint and the path otherwise)."""
    for c in items:
        for path in getattr(c, "sources", ()):
            try:
                get_value(config, path)
            except ParameterError:
                raise ParameterError(f"{c.name}: needs {path}, which this scenario does not "
                                     "have") from None


def feasibility(config, columns, constraints=()) -> dict:
    """Couplings and constraints at many designs at once (a sweep's grid).

    ``columns``: ``{path: values [n]}``, the designs; ``constraints``: couplings and
    inequality constraints, added to the config's ``[constraints]``
    (:func:`config_constraints`); penalties are not constraints and are refused.
    Returns ``dict(derived={path: [n]}, g={name: [n]}, feasible=[n] bool)``: the values the
    couplings set at each design (e.g. the focal length at a fixed aperture, to sweep
    with the design), each constraint's g (>= 0 feasible) with the couplings applied, and
    whether every g >= 0.
    """
    items = list(constraints) + config_constraints(config)
    if any(isinstance(c, Penalty) for c in items):
        raise ParameterError("feasibility: a penalty is not a constraint")
    check_sources(items, config)
    n = len(next(iter(columns.values()))) if columns else 0
    cfg = config
    for path, values in columns.items():
        cfg = set_value(cfg, path, np.asarray(values, np.float64))
    derived = {}
    for c in (c for c in items if isinstance(c, Coupling)):
        c = c.resolved(config)
        if c.target in columns:
            raise ParameterError(f"{c.name}: {c.target} is derived and cannot also be swept")
        cfg = c.apply(cfg)
        derived[c.target] = np.broadcast_to(np.asarray(get_value(cfg, c.target), np.float64),
                                            (n,)).copy()
    g = {c.name: np.broadcast_to(np.asarray(c.value(cfg), np.float64), (n,)).copy()
         for c in items if isinstance(c, Constraint)}
    feasible = np.ones(n, bool)
    for v in g.values():
        feasible &= v >= 0.0
    return {"derived": derived, "g": g, "feasible": feasible}
