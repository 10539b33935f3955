"""The valid domain of every public parameter, in one place (used by validators and docs).

Each front end and scenario section declares a table of :class:`Param`; :func:`validate`
checks a plain dict (from TOML, ``--set`` or keyword arguments) against it *before* any
computation and raises :class:`ParameterError` (a ``ValueError``) naming the key, the value
and what is allowed. ``docs/scenarios.md`` is generated from the same tables
(:func:`ttpjax.report.scenarios_markdown`), so documentation and checks cannot drift.

The model objects check their concrete field values against the same tables at
construction (:func:`check_fields`, called from their ``__check_init__``): a file value and
the object field it becomes obey one Param and fail with one message format.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import sys
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: Reasons of the physical limits that many parameter tables share (:attr:`Param.reason`).
REASON_F_NUMBER = "F# >= 0.5 is the aplanatic limit in air, numerical aperture <= 1"
REASON_TRANSMISSION = "a passive element transmits at most the light it receives"
REASON_FILL = "the active area of a detector lies within its pitch"
REASON_FRACTION = "a fraction of what arrives"
REASON_REFLECTANCE = "a surface reflects at most the light that falls on it"
REASON_NOISE_FACTOR = "a gain stage adds noise; it cannot remove it"
REASON_PROBABILITY = "a probability"
REASON_BOOST = "a boost amplifies high frequencies: gain 1 is none, below 1 is not a boost"


class ParameterError(ValueError):
    """Invalid user input: the message names the parameter, its value and the valid range."""


@dataclass(frozen=True)
class Param:
    """One public parameter.

    kind: "float", "int", "bool", "str", "float-array" (1-D list of floats) or "table"
      (a nested section validated elsewhere) or "table-list" (a list of tables).
    unit: the unit as users should read it ("" when dimensionless).
    low/high: inclusive bounds unless ``low_open``/``high_open``; None = unbounded.
    choices: allowed strings for kind "str". default: None means required (unless
      ``optional``).
    reason: the physical reason for the limits, where they are physics rather than a sanity
      cap (e.g. "the aplanatic limit in air"); shown with an out-of-range error and in
      docs/scenarios.md.
    """

    name: str
    kind: str
    unit: str = ""
    doc: str = ""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple = ()
    default: Any = None
    optional: bool = False
    max_length: int = 100_000
    reason: str = ""

    def range_text(self) -> str:
        """Human-readable valid range, e.g. '0 < value <= 1'."""
        if self.kind == "str" and self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "bool":
            return "true or false"
        if self.kind == "table":
            return "a table"
        if self.kind == "table-list":
            return "a list of tables"
        lo = "" if self.low is None else f"{self.low:g} {'<' if self.low_open else '<='} "
        hi = "" if self.high is None else f" {'<' if self.high_open else '<='} {self.high:g}"
        if not lo and not hi:
            return "any finite number"
        return f"{lo}value{hi}"

    @property
    def required(self) -> bool:
        return self.default is None and not self.optional

    def scaled(self, factor: float, unit: str, name: str | None = None) -> Param:
        """This Param in another unit: bounds multiplied by ``factor`` (> 0), e.g. a field
        of view in deg as one in mrad (factor 1000 pi/180)."""
        return dataclasses.replace(
            self, name=name or self.name, unit=unit, default=None,
            low=None if self.low is None else self.low * factor,
            high=None if self.high is None else self.high * factor)


def _fail(path, value, param: Param, why=""):
    unit = f" {param.unit}" if param.unit else ""
    many = isinstance(value, (list, tuple)) and len(value) >= 8
    shown = f"[{len(value)} values]" if many else value
    msg = f"{path} = {shown!r}{unit}: {why + '; ' if why else ''}allowed: {param.range_text()}"
    if param.unit:
        msg += f" (in {param.unit})"
    if param.reason and why == "out of range":
        msg += f": {param.reason}"
    raise ParameterError(msg)


def _check_number(path, value, param: Param):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        _fail(path, value, param, f"expected a number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        _fail(path, value, param, "must be finite")
    if param.kind == "int" and v != int(v):
        _fail(path, value, param, "expected an integer")
    if param.low is not None and (v < param.low or (param.low_open and v == param.low)):
        _fail(path, value, param, "out of range")
    if param.high is not None and (v > param.high or (param.high_open and v == param.high)):
        _fail(path, value, param, "out of range")
    return int(v) if param.kind == "int" else v


def check_value(path: str, value, param: Param):
    """Validate one value against its Param; return it normalised (float/int/str/list)."""
    if param.kind in ("float", "int"):
        return _check_number(path, value, param)
    if param.kind == "bool":
        if not isinstance(value, bool):
            _fail(path, value, param, f"expected true/false, got {type(value).__name__}")
        return value
    if param.kind == "str":
        if not isinstance(value, str):
            _fail(path, value, param, f"expected a string, got {type(value).__name__}")
        if param.choices and value not in param.choices:
            close = difflib.get_close_matches(value, param.choices, n=1)
            _fail(path, value, param, f"did you mean {close[0]!r}?" if close else "unknown")
        return value
    if param.kind == "float-array":
        if not isinstance(value, (list, tuple, np.ndarray)):
            _fail(path, value, param, f"expected a list of numbers, got {type(value).__name__}")
        if len(value) == 0 or len(value) > param.max_length:
            _fail(path, value, param, f"expected 1 to {param.max_length} values, got {len(value)}")
        return [_check_number(f"{path}[{i}]", v, param) for i, v in enumerate(value)]
    if param.kind == "table-list":
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, dict) for v in value):
            _fail(path, value, param, "expected a list of tables ([[...]] in TOML)")
        if len(value) > 64:
            _fail(path, value, param, f"at most 64 entries, got {len(value)}")
        return list(value)
    if param.kind == "table":
        if not isinstance(value, dict):
            _fail(path, value, param, f"expected a table, got {type(value).__name__}")
        return value
    raise AssertionError(f"unknown Param kind {param.kind!r}")


def _inside(a, param: Param):
    """Finite and inside the Param's range: a bool for a float, elementwise for an array."""
    ok = np.isfinite(a) if isinstance(a, np.ndarray) else math.isfinite(a)
    if param.low is not None:
        ok = ok & ((a > param.low) if param.low_open else (a >= param.low))
    if param.high is not None:
        ok = ok & ((a < param.high) if param.high_open else (a <= param.high))
    return ok


def check_fields(owner: str, values: dict, params: dict) -> None:
    """Check a model object's field values against their Params; raise ParameterError.

    ``values``: field name -> value; ``params``: field name -> :class:`Param` (fields
    without one are not checked). Messages name ``owner.field`` (``owner.field[i]`` for an
    array element) in the format of file validation, e.g. ``Target.size_m = -3.0 m: out
    of range; allowed: 0 < value <= 1000 (in m)``.

    None (an optional field left out) and JAX tracers (values under ``jit``, ``grad``,
    ``vmap``) pass unchecked. Python strings, bools and ints (static fields) are checked
    as file values are (:func:`check_value`). Numbers and arrays (numpy or JAX, any shape,
    e.g. a batch of designs) are checked elementwise: finite and inside the range; an
    "int" Param bounds such an array but does not require whole numbers (float leaves,
    which the design layer may relax continuously).
    """
    for name, value in values.items():
        param = params.get(name)
        if param is None:
            continue
        path = f"{owner}.{name}"
        if isinstance(value, (str, bool, int, np.integer)):
            check_value(path, value, param)
            continue
        a = _concrete_array(value)
        if a is None:
            continue
        if a.ndim == 0:  # plain floats: numpy on 0-d arrays costs microseconds per operation
            a = float(a)
            if _inside(a, param):
                continue
            index, at = (), ""
        else:
            ok = _inside(a, param)
            if ok.all():
                continue
            index = np.unravel_index(int(np.argmin(ok)), a.shape)
            at = _index_text(index, a.ndim)
        element = dataclasses.replace(param, kind="float")
        _check_number(path + at, float(np.asarray(a)[index]), element)
        raise AssertionError("unreachable: the element is outside the range")


def _index_text(index, ndim) -> str:
    return f"[{', '.join(str(i) for i in index)}]" if ndim else ""


def _concrete_array(x):
    """``x`` as a float numpy array, or None for None, a JAX tracer or a placeholder."""
    jax = sys.modules.get("jax")  # a tracer exists only once JAX is imported
    if x is None or (jax is not None and isinstance(x, jax.core.Tracer)):
        return None
    try:
        return np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        return None


def check_relation(path: str, value, other_path: str, other, holds, relation: str,
                   unit: str = "") -> None:
    """A cross-field check: ParameterError unless ``holds(value, other)`` elementwise.

    For concrete values only (None or a JAX tracer on either side skips the check);
    arrays broadcast. The message names both, e.g. ``ThermalImager.detector_h_um = 35.0
    um: must be <= pitch_h_um = 30.0 um``; ``relation`` is the phrase before
    ``other_path`` and ``unit`` the unit of both values.
    """
    a, b = _concrete_array(value), _concrete_array(other)
    if a is None or b is None:
        return
    if a.ndim == 0 and b.ndim == 0 and holds(float(a), float(b)):
        return
    a, b = np.broadcast_arrays(a, b)
    ok = np.asarray(holds(a, b), bool)
    if ok.all():
        return
    index = np.unravel_index(int(np.argmin(ok)), ok.shape)
    u = f" {unit}" if unit else ""
    raise ParameterError(f"{path}{_index_text(index, ok.ndim)} = {float(a[index])!r}{u}: "
                         f"must be {relation} {other_path} = {float(b[index])!r}{u}")


def params_by_name(params, renames: dict | None = None, names=None) -> dict:
    """Field name -> Param for :func:`check_fields`: the Param of the same name in the
    table ``params`` (a tuple of Param or a :class:`Domain`), or for a field in
    ``renames`` the Param it maps to (a name in the table, or a Param). ``names``: the
    fields (default: every Param of the table); fields without a Param are left out."""
    table = {p.name: p for p in getattr(params, "params", params)}
    renames = renames or {}
    out = {}
    for name in (table if names is None else names):
        key = renames.get(name, name)
        p = key if isinstance(key, Param) else table.get(key)
        if p is not None and p.kind not in ("table", "table-list"):
            out[name] = p
    return out


def validate(section: dict, params: list[Param] | tuple[Param, ...], path: str = "") -> dict:
    """Validate a dict against a parameter table; return it with defaults filled in.

    Unknown keys (with a "did you mean"), missing required keys, wrong types and
    out-of-range values raise :class:`ParameterError` naming ``path.key``.
    """
    if not isinstance(section, dict):
        raise ParameterError(f"{path or 'section'}: expected a table, got {type(section).__name__}")
    table = {p.name: p for p in params}
    prefix = f"{path}." if path else ""
    for key in section:
        if key not in table:
            close = difflib.get_close_matches(str(key), list(table), n=1)
            hint = f" did you mean {close[0]!r}?" if close else ""
            raise ParameterError(
                f"{prefix}{key}: unknown key.{hint} Known keys: {', '.join(sorted(table))}"
            )
    out = {}
    for name, param in table.items():
        if name in section:
            out[name] = check_value(prefix + name, section[name], param)
        elif param.required:
            raise ParameterError(
                f"{prefix}{name}: missing required key ({param.doc or param.kind}; "
                f"allowed: {param.range_text()}{' in ' + param.unit if param.unit else ''})"
            )
        elif param.default is not None:
            out[name] = param.default
    return out


@dataclass(frozen=True)
class Domain:
    """A named parameter table (e.g. one imager type)."""

    name: str
    params: tuple = field(default_factory=tuple)

    def validate(self, section, path=""):
        return validate(section, self.params, path or self.name)

    def __getitem__(self, name: str) -> Param:
        """The Param called ``name``."""
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(f"{self.name}: no parameter {name!r}")
