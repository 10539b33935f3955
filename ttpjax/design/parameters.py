"""Free parameters of a design problem: physical limits, search bounds, unit-box transforms.

A free parameter is a numeric config path (:mod:`ttpjax.config_paths`) with search bounds
in its physical unit (the unit of its Param table, or the one its key name carries:
``_um``, ``_cm``, ``_mrad``...). Limits come from the Param tables (:mod:`ttpjax.params`,
each front end's DOMAIN, the display and observer tables), from :data:`MTF_FIELD_LIMITS`
for MTF component fields and from :data:`KEY_LIMITS`. Default bounds are start / 10 ..
10 x start inside those limits (:func:`default_bounds`).

Transforms: each parameter is mapped to a unit box w in [0, 1], logarithmically
(w = ln(theta/lo)/ln(hi/lo)) when lo > 0, linearly otherwise (:class:`FreeParam`). Box
solvers work on w, unconstrained ones on u = logit(w).

A Gaussian given in the scenario by ``coef_mrad2`` (exp(-coef f^2)) can be freed as
``...sigma_mrad``: the table is rewritten to the equivalent sigma first
(:func:`normalise_for`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import jax.numpy as jnp

from ..config_paths import format_path, get_value, parse_path, set_value
from ..display import DISPLAY_DOMAIN
from ..imagers import REGISTRY
from ..params import Param, ParameterError
from ..scenarios import SECTIONS
from ..system import OBSERVER_DOMAIN
from .arrays import plain_config

__all__ = ["DEFAULT_SPAN", "FreeParam", "KEY_LIMITS", "MTF_FIELD_LIMITS", "TIED_KEYS",
           "check_bounds_in_domain", "check_params", "default_bounds", "domain_text",
           "free_params", "normalise_for", "param_limits", "set_free_value", "unit_of"]


#: Physical limits of MTF component fields (path leaf name -> (low, high)).
MTF_FIELD_LIMITS = {
    "gain": (1.0, 64.0),
    "obscuration": (0.0, 0.95),
    "efficiency": (0.0, 1.0),
    "poles": (0.5, 16.0),
    "gamma": (0.2, 8.0),
}

#: Physical limits of common front-end keys where a Param table is wider (or absent).
KEY_LIMITS = {
    "fill_factor": (0.0, 1.0),
    "display_contrast": (0.0, 1.0),
}

DEFAULT_SPAN = 10.0  # default bounds: start / 10 .. start x 10, inside the Param limits

#: Keys that hold one model quantity twice (path -> the other key): a free parameter sets
#: both. SCN_TMP (Section 9.2) divides the thermal noise (imager.scn_tmp_K, Eqs 9.11-9.12)
#: and the target contrast Delta T / (2 SCN_TMP) (target.scene_contrast_temperature_K,
#: Section 9.3); the scenario validation requires the two to be equal.
TIED_KEYS = {
    "imager.scn_tmp_K": "target.scene_contrast_temperature_K",
    "target.scene_contrast_temperature_K": "imager.scn_tmp_K",
}


def _param_table(config, toks):
    """The Param for a path, from the imager DOMAIN / display / observer / section tables."""
    if toks[0] == "imager" and len(toks) >= 2:
        if toks[1] == "display" and len(toks) == 3:
            table = DISPLAY_DOMAIN.params
        elif toks[1] == "observer" and len(toks) == 3:
            table = OBSERVER_DOMAIN.params
        elif len(toks) == 2:
            cls = REGISTRY.get(config["imager"].get("type"))
            table = cls.DOMAIN.params if cls is not None else ()
        else:
            return None
    elif toks[0] in SECTIONS and len(toks) == 2:
        table = SECTIONS[toks[0]]
    else:
        return None
    for p in table:
        if p.name == toks[-1]:
            return p
    return None


def default_bounds(config, path, start=None) -> tuple[float, float]:
    """Default search bounds of a parameter: start/10 .. 10 start, clipped to its limits.

    Limits come from the Param tables (:mod:`ttpjax.params`, each front end's DOMAIN), from
    :data:`MTF_FIELD_LIMITS` for MTF component fields and :data:`KEY_LIMITS`. A parameter
    whose start is 0 or negative needs explicit bounds.
    """
    toks = parse_path(path)
    x0 = float(get_value(config, path) if start is None else start)
    lo, hi = param_limits(config, path)
    if not x0 > 0.0:
        raise ParameterError(f"{path} = {x0!r}: give explicit bounds for a parameter whose "
                             "starting value is not positive")
    lo = max(lo, x0 / DEFAULT_SPAN, 1e-300)
    hi = min(hi, x0 * DEFAULT_SPAN)
    if toks[-1] == "gain" and isinstance(toks[-2], int):  # boost: explore up to 8x at least
        hi = max(hi, min(8.0, MTF_FIELD_LIMITS["gain"][1]))
    return lo, hi


@dataclass(frozen=True)
class FreeParam:
    """One free parameter: path, bounds (physical units), transform ('log' or 'linear')."""

    path: str
    low: float
    high: float
    transform: str = "log"
    unit: str = ""

    def to_unit(self, x):
        """Physical value -> w in [0, 1]."""
        if self.transform == "log":
            return (jnp.log(x) - math.log(self.low)) / math.log(self.high / self.low)
        return (x - self.low) / (self.high - self.low)

    def from_unit(self, w):
        """w in [0, 1] -> physical value, exactly ``low`` at w = 0 and ``high`` at w = 1
        (each half is written from its own end, so rounding never leaves the bounds)."""
        upper = w > 0.5
        if self.transform == "log":
            span = math.log(self.high / self.low)
            return jnp.where(upper, self.high * jnp.exp((w - 1.0) * span),
                             self.low * jnp.exp(w * span))
        span = self.high - self.low
        return jnp.where(upper, self.high - (1.0 - w) * span, self.low + w * span)


def _tied(path):
    """The key tied to ``path`` (:data:`TIED_KEYS`, paths compared in bracket form), or None."""
    return TIED_KEYS.get(format_path(parse_path(path)))


def set_free_value(config, path, value):
    """``config`` with a free parameter set to ``value``, and the key tied to it
    (:data:`TIED_KEYS`) where the config has that key (a thermal target given by its
    contrast has no scene_contrast_temperature_K)."""
    config = set_value(config, path, value)
    tied = _tied(path)
    if tied is not None:
        try:
            get_value(config, tied)
        except ParameterError:
            return config
        config = set_value(config, tied, value)
    return config


def _check_ties(params, prefix=""):
    """Two keys of one quantity (:data:`TIED_KEYS`) cannot both be free."""
    names = {format_path(parse_path(p)) for p in params if isinstance(p, str)}
    for p in sorted(names):
        tied = TIED_KEYS.get(p)
        if tied in names and p < tied:
            raise ParameterError(f"{prefix}{p} and {tied} are both free: they are one "
                                 "quantity (SCN_TMP, Section 9.2), set together; free one")


def free_params(config, params, bounds=None) -> tuple[FreeParam, ...]:
    """FreeParam records for ``params`` (paths), with ``bounds`` {path: (lo, hi)} overrides.
    Two keys of one quantity (:data:`TIED_KEYS`) cannot both be free."""
    _check_ties(params)
    bounds = dict(bounds or {})
    unknown = set(bounds) - set(params)
    if unknown:
        raise ParameterError(f"bounds given for {sorted(unknown)}, which are not free "
                             f"parameters ({params})")
    out = []
    for path in params:
        x0 = get_value(config, path)
        _check_continuous(config, path, x0)
        lo, hi = bounds[path] if path in bounds else default_bounds(config, path)
        lo, hi = float(lo), float(hi)
        if not lo < hi:
            raise ParameterError(f"{path}: bounds ({lo}, {hi}) need low < high")
        if path in bounds:
            check_bounds_in_domain(config, path, lo, hi)
        if not lo <= float(x0) <= hi:
            raise ParameterError(f"{path} = {x0!r}: the starting value lies outside its "
                                 f"bounds [{lo:g}, {hi:g}]")
        p = _param_table(config, parse_path(path))
        out.append(FreeParam(path, lo, hi, "log" if lo > 0 else "linear",
                             p.unit if p is not None else ""))
    return tuple(out)


def domain_text(config, path) -> str:
    """A parameter's physical domain in words (:meth:`ttpjax.params.Param.range_text` of its
    limits, :func:`param_limits`), e.g. ``0.5 <= value <= 1000``, with its unit and the
    reason where its table gives one."""
    lo, hi, lo_open, hi_open = _limits(config, path)
    p = _param_table(config, parse_path(path))
    unit = unit_of(path, p.unit if p is not None else "")
    text = Param(path, "float", low=None if lo == -math.inf else lo, low_open=lo_open,
                 high=None if hi == math.inf else hi, high_open=hi_open).range_text()
    return text + (f" {unit}" if unit else "") + (f" ({p.reason})" if p is not None and
                                                  p.reason else "")


def check_bounds_in_domain(config, path, lo, hi) -> None:
    """Search bounds (lo, hi) must lie inside the parameter's physical domain
    (:func:`param_limits`): a search never evaluates a design outside it. An infinite bound
    on its own side (-inf low, +inf high) does not narrow the domain. ParameterError naming
    the parameter, the bound and the domain otherwise."""
    d_lo, d_hi, lo_open, hi_open = _limits(config, path)
    for name, b, unbounded in (("lower", lo, -math.inf), ("upper", hi, math.inf)):
        if b == unbounded:  # no narrowing on that side (evaluation-only problems)
            continue
        if math.isnan(b) or b < d_lo or b > d_hi or (lo_open and b == d_lo) or \
                (hi_open and b == d_hi):
            raise ParameterError(f"{path}: {name} bound {b:g} lies outside the parameter's "
                                 f"domain {domain_text(config, path)}; bounds may only "
                                 "narrow it")


def param_limits(config, path) -> tuple[float, float]:
    """Physical limits (low, high) of a parameter (-inf/inf where none): the Param tables,
    :data:`MTF_FIELD_LIMITS` for MTF component fields and :data:`KEY_LIMITS`. Inclusive,
    except where the Param table says ``low_open``/``high_open`` (see :func:`_limits`)."""
    return _limits(config, path)[:2]


def _limits(config, path):
    """(low, high, low_open, high_open) of a parameter (see :func:`param_limits`)."""
    toks = parse_path(path)
    lo, hi, lo_open, hi_open = -math.inf, math.inf, False, False
    p = _param_table(config, toks)
    if p is not None:
        lo = -math.inf if p.low is None else float(p.low)
        hi = math.inf if p.high is None else float(p.high)
        lo_open, hi_open = p.low is not None and p.low_open, p.high is not None and p.high_open
    limits = MTF_FIELD_LIMITS.get(toks[-1]) if len(toks) > 1 and isinstance(toks[-2], int) \
        else None
    limits = limits or KEY_LIMITS.get(toks[-1])
    if limits is not None:
        if limits[0] >= lo:
            lo, lo_open = limits[0], False
        if limits[1] <= hi:
            hi, hi_open = limits[1], False
    return lo, hi, lo_open, hi_open


def normalise_for(config, paths):
    """Rewrite Gaussian coef_mrad2 tables whose sigma_mrad is requested as a free parameter."""
    for p in paths:
        toks = parse_path(p)
        if toks[-1] != "sigma_mrad":
            continue
        parent = format_path(toks[:-1])
        try:
            table = get_value(config, parent)
        except ParameterError:
            continue
        if isinstance(table, dict) and "coef_mrad2" in table and "sigma_mrad" not in table:
            new = {k: v for k, v in table.items() if k != "coef_mrad2"}
            new["sigma_mrad"] = math.sqrt(float(table["coef_mrad2"]) / (2.0 * math.pi**2))
            config = set_value(config, parent, new)
    return config


_UNIT_SUFFIXES = (("_mrad2", "mrad^2"), ("_mrad", "mrad"), ("_um", "um"), ("_cm", "cm"),
                  ("_km", "km"), ("_m", "m"), ("_fL", "fL"), ("_K", "K"), ("_s", "s"),
                  ("_hz", "Hz"), ("_deg", "deg"))


def unit_of(path: str, unit: str = "") -> str:
    """A parameter's unit: its Param table's, else the one its key name carries."""
    if unit:
        return unit
    leaf = parse_path(path)[-1]
    for suffix, u in _UNIT_SUFFIXES:
        if isinstance(leaf, str) and leaf.endswith(suffix):
            return u
    return ""


def param_label(config, path: str) -> str:
    """A parameter in words with its unit, for a figure: its Param's description without a
    trailing parenthesis, then the unit (``"detector pitch (um)"``); the path itself when
    no table describes it."""
    par = _param_table(config, parse_path(path))
    words = re.sub(r"\s*\([^()]*\)\s*$", "", par.doc).strip() if par is not None else ""
    if not words:
        return path
    return f"{words} ({par.unit})" if par.unit else words


def check_params(config, params) -> list:
    """Free-parameter paths (a list, or one comma-separated string), checked against
    ``config``: every path must name a number in the scenario; ParameterError naming the
    bad path (:mod:`ttpjax.config_paths` error format) otherwise."""
    if isinstance(params, str):
        params = [p.strip() for p in params.split(",") if p.strip()]
    params = list(params or ())
    if not params:
        raise ParameterError("params: give one or more scenario key paths, e.g. "
                             "['imager.f_number']")
    if len(set(params)) != len(params):
        raise ParameterError(f"params {params}: a parameter is repeated")
    _check_ties(params, "params: ")
    cfg = normalise_for(plain_config(config), [p for p in params if isinstance(p, str)])
    for p in params:
        try:
            value = get_value(cfg, p)
        except ParameterError as err:
            hint = "" if "did you mean" in str(err) else (
                "; a free parameter is a numeric key of the scenario, e.g. "
                "imager.display.magnification or imager.h_pre[0].sigma_mrad")
            raise ParameterError(f"params: {err}{hint}") from None
        _check_continuous(cfg, p, value, "params: ")
    return params


def _check_continuous(config, path, value, prefix=""):
    """A free parameter must be a float key: ParameterError for strings, bools and integer
    keys (counts the model does not treat as continuous)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{prefix}{path} = {value!r}: not a continuous (numeric) "
                             "parameter")
    table = _param_table(config, parse_path(path))
    if isinstance(value, int) or (table is not None and table.kind == "int"):
        what = f" ({table.doc})" if table is not None and table.doc else ""
        raise ParameterError(f"{prefix}{path} = {value!r}: an integer key{what}; the model "
                             "does not treat it as continuous, so it cannot be a free "
                             "parameter (set its value with --set)")
