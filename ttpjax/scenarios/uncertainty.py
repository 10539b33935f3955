"""The ``[uncertainty]`` scenario section: which inputs are uncertain, and their laws.

Each key of the section names one uncertain input (:data:`UNCERTAIN_KEYS`: the key, the
config path it varies and that path's parameter table) and holds one inline table, its
distribution (:data:`DISTRIBUTION`)::

    [uncertainty]
    v50 = {dist = "lognormal", sigma = 0.2}          # median: the scenario's V50
    size_m = {dist = "normal", sd = 0.2}             # absolute, in m (the key's unit)
    contrast = {dist = "normal", rel_sd = 0.1}       # relative: sd = 0.1 x the contrast
    extinction_per_km = {dist = "uniform", low = 0.1, high = 0.3}   # absolute, 1/km
    cn2_m23 = {dist = "lognormal", sigma = 1.0}      # turbulent paths: Cn^2 spans decades

Relative and absolute spreads have different names, so a file says which it means:
``sd``, ``low`` and ``high`` are in the unit of the uncertain key (m for ``size_m``, 1/km
for ``extinction_per_km``...); ``rel_sd`` and ``rel_half_width`` are fractions of the
scenario's value; ``sigma`` is the standard deviation of ln(value), the median being the
scenario's value. Every law is centred on the scenario's value: a normal's mean and a
lognormal's median are that value, and a uniform interval must contain it.

Each law is truncated to its key's physical domain (a size is positive, an extinction at
most 50/km, :mod:`ttpjax.params` tables): a law that puts more than :data:`MAX_TRUNCATED`
of its probability outside that domain is refused (a normal size whose sd is a large
fraction of the size: use a lognormal), one that puts less is truncated there and the
mass cut off is reported with the results. A uniform must lie inside the domain.

To make a new input uncertain, add an :class:`UncertainKey` to :data:`UNCERTAIN_KEYS`: its
config path (:mod:`ttpjax.config_paths`) and the Param that bounds it, and, where a
scenario may give the quantity another way (a task preset instead of V50), a rewrite that
puts the value at the path.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

from ..atmosphere import ATMOSPHERE
from ..config_paths import get_value
from ..distributions import KINDS, Distribution
from ..metric import TASK_PRESETS
from ..params import Param, ParameterError, validate
from ..performance import TARGET, TASK
from ..turbulence import TURBULENCE

__all__ = ["DISTRIBUTION", "MAX_TRUNCATED", "UNCERTAIN_KEYS", "UNCERTAINTY", "UncertainKey",
           "input_distributions", "nominal_config", "validate_uncertainty"]

#: The largest probability a law may put outside its key's domain (it is truncated there).
MAX_TRUNCATED = 0.01


def _param(table, name) -> Param:
    return next(p for p in table if p.name == name)


def _task_v50(cfg):
    """A preset task (Table 6.2) rewritten as its V50 and chance probability."""
    task = cfg["task"]
    if "preset" not in task:
        return cfg
    row = TASK_PRESETS[task["preset"]]
    new = {k: v for k, v in task.items() if k != "preset"}
    new["v50"] = float(row["v50"])
    new.setdefault("p_chance", float(row["p_chance"]))
    return {**cfg, "task": new}


def _atmosphere_extinction(cfg):
    """An atmosphere given by its 1-km transmission (or by nothing: no extinction)
    rewritten as its extinction coefficient beta = -ln(tau_1km) 1/km."""
    atm = cfg["atmosphere"]
    if "extinction_per_km" in atm:
        return cfg
    new = {k: v for k, v in atm.items() if k != "transmission_per_km"}
    new["extinction_per_km"] = (-math.log(atm["transmission_per_km"])
                                if "transmission_per_km" in atm else 0.0)
    return {**cfg, "atmosphere": new}


def _needs_target(key, other):
    def check(cfg):
        if key not in cfg["target"]:
            raise ParameterError(f"uncertainty.{key}: the scenario's target gives no {key} "
                                 f"(it gives {other}); make uncertainty.{other} uncertain "
                                 "instead")
        return cfg
    return check


def _constant_cn2(cfg):
    """A turbulent horizontal path's Cn^2 (``[atmosphere] turbulence`` on, constant
    profile), or a ParameterError: without turbulence Cn^2 changes nothing."""
    atm = cfg["atmosphere"]
    if atm.get("turbulence", "none") == "none" or atm.get("cn2_profile", "constant") != \
            "constant":
        raise ParameterError("uncertainty.cn2_m23: needs a turbulent horizontal path "
                             "([atmosphere] turbulence = \"long\" or \"short\" with the "
                             "constant profile and cn2_m23)")
    return {**cfg, "atmosphere": {**atm, "cn2_m23": float(atm.get("cn2_m23", 0.0))}}


@dataclass(frozen=True)
class UncertainKey:
    """One input that ``[uncertainty]`` may make uncertain.

    Args:
        name: its key in ``[uncertainty]``.
        path: the config path it varies (:mod:`ttpjax.config_paths`).
        param: the Param of that path (unit and physical domain).
        prepare: config -> config with the value at ``path`` (a rewrite of an equivalent
            form, e.g. a task preset as its V50), or a ParameterError when the scenario
            has no such value.
    """

    name: str
    path: str
    param: Param
    prepare: Callable = lambda cfg: cfg


#: The inputs ``[uncertainty]`` may make uncertain, by key.
UNCERTAIN_KEYS = {k.name: k for k in (
    UncertainKey("v50", "task.v50", _param(TASK, "v50"), _task_v50),
    UncertainKey("size_m", "target.size_m", _param(TARGET, "size_m")),
    UncertainKey("contrast", "target.contrast", _param(TARGET, "contrast"),
                 _needs_target("contrast", "delta_t_K")),
    UncertainKey("delta_t_K", "target.delta_t_K", _param(TARGET, "delta_t_K"),
                 _needs_target("delta_t_K", "contrast")),
    UncertainKey("extinction_per_km", "atmosphere.extinction_per_km",
                 _param(ATMOSPHERE, "extinction_per_km"), _atmosphere_extinction),
    UncertainKey("cn2_m23", "atmosphere.cn2_m23", _param(TURBULENCE, "cn2_m23"),
                 _constant_cn2),
)}

#: ``[uncertainty]``: one optional inline table per uncertain key.
UNCERTAINTY = tuple(
    Param(k.name, "table", "", f"the law of {k.path} ({k.param.doc}"
          f"{', ' + k.param.unit if k.param.unit else ''}): a distribution table",
          optional=True) for k in UNCERTAIN_KEYS.values())

#: The keys of one distribution table; ``unit`` "key" means the uncertain key's unit.
DISTRIBUTION = (
    Param("dist", "str", "", "the law", choices=KINDS),
    Param("sd", "float", "key", "normal: standard deviation, absolute (the key's unit)",
          low=0.0, low_open=True, optional=True),
    Param("rel_sd", "float", "", "normal: standard deviation as a fraction of the "
          "scenario's value", low=0.0, low_open=True, high=10.0, optional=True),
    Param("sigma", "float", "", "lognormal: standard deviation of ln(value); the median is "
          "the scenario's value", low=0.0, low_open=True, high=3.0, optional=True),
    Param("low", "float", "key", "uniform: lower end, absolute (the key's unit)",
          optional=True),
    Param("high", "float", "key", "uniform: upper end, absolute (the key's unit)",
          optional=True),
    Param("rel_half_width", "float", "", "uniform: half-width as a fraction of the "
          "scenario's value (value (1 - w) to value (1 + w))", low=0.0, low_open=True,
          high=1.0, high_open=True, optional=True),
)
#: The parameter sets each law takes (exactly one of them).
_FORMS = {"normal": (("sd",), ("rel_sd",)), "lognormal": (("sigma",),),
          "uniform": (("low", "high"), ("rel_half_width",))}


def _forms_text(dist):
    return " or ".join(" and ".join(f) for f in _FORMS[dist])


def _domain_text(key: UncertainKey) -> str:
    unit = f" {key.param.unit}" if key.param.unit else ""
    return f"{key.param.range_text()}{unit}"


def nominal_config(cfg: dict, names=None) -> dict:
    """``cfg`` rewritten so that every uncertain key's path holds its value (each key's
    :attr:`UncertainKey.prepare`); the model it describes is the same.

    Args:
        cfg: a validated scenario config.
        names: the uncertain keys (default: those of ``cfg["uncertainty"]``).

    Returns:
        The rewritten config (``cfg`` itself is not changed).
    """
    for name in (cfg.get("uncertainty", {}) if names is None else names):
        cfg = UNCERTAIN_KEYS[name].prepare(cfg)
    return cfg


def _distribution(key: UncertainKey, table: dict, value: float) -> Distribution:
    """The truncated law of one key from its validated table and the scenario's value."""
    p, dist, where = key.param, table["dist"], f"uncertainty.{key.name}"
    lower = -math.inf if p.low is None else float(p.low)
    upper = math.inf if p.high is None else float(p.high)
    unit = f" {p.unit}" if p.unit else ""
    relative = any(k.startswith("rel_") for k in table) or dist == "lognormal"
    if relative and not value > 0.0:
        raise ParameterError(f"{where}: a {dist} law given relative to the scenario's value "
                             f"needs a positive value; {key.path} = {value!r}{unit}: give "
                             "absolute ones (sd, or low and high)")
    if dist == "normal":
        sd = table["sd"] if "sd" in table else table["rel_sd"] * value
        law = (value, sd)
    elif dist == "lognormal":
        law = (value, table["sigma"])
    elif "rel_half_width" in table:
        w = table["rel_half_width"]
        law = (value * (1.0 - w), value * (1.0 + w))
    else:
        law = (table["low"], table["high"])
        if not law[0] < law[1]:
            raise ParameterError(f"{where}: low = {law[0]!r} must be < high = {law[1]!r}")
    if dist == "uniform":
        if not law[0] <= value <= law[1]:
            raise ParameterError(f"{where}: the interval [{law[0]:g}, {law[1]:g}]{unit} must "
                                 f"contain the scenario's value {key.path} = {value:g}{unit}")
        inside = Param(key.path, "float", low=p.low, high=p.high, low_open=p.low_open,
                       high_open=p.high_open)
        for end in law:
            if not _within(end, inside):
                raise ParameterError(f"{where}: the interval [{law[0]:g}, {law[1]:g}]{unit} "
                                     f"leaves the domain of {key.path}: {_domain_text(key)}")
    out = Distribution(dist, float(law[0]), float(law[1]), lower, upper, p.low_open,
                       p.high_open)
    if out.truncated > MAX_TRUNCATED:
        raise ParameterError(
            f"{where}: {out.describe()} puts {out.truncated:.3g} of its probability outside "
            f"the domain of {key.path} ({_domain_text(key)}); at most {MAX_TRUNCATED:g} may "
            "be truncated: give a smaller spread (or a lognormal for a positive quantity)")
    return out


def _within(x, p: Param) -> bool:
    lo_ok = p.low is None or (x > p.low if p.low_open else x >= p.low)
    hi_ok = p.high is None or (x < p.high if p.high_open else x <= p.high)
    return lo_ok and hi_ok


def validate_uncertainty(section: dict, cfg: dict) -> dict:
    """Check an ``[uncertainty]`` section against the scenario it belongs to.

    Args:
        section: the raw section (key -> distribution table).
        cfg: the rest of the scenario, validated.

    Returns:
        The section with each table validated (its law computable, see
        :func:`input_distributions`); ParameterError naming the key, the value and the
        valid range otherwise.
    """
    section = validate(section, UNCERTAINTY, "uncertainty")
    out = {}
    for name, table in section.items():
        key = UNCERTAIN_KEYS[name]
        where = f"uncertainty.{name}"
        unit = key.param.unit
        params = tuple(dataclasses.replace(q, unit=unit if q.unit == "key" else q.unit)
                       for q in DISTRIBUTION)
        table = validate(table, params, where)
        given = tuple(k for k in ("sd", "rel_sd", "sigma", "low", "high", "rel_half_width")
                      if k in table)
        if not any(set(given) == set(f) for f in _FORMS[table["dist"]]):
            raise ParameterError(f"{where}: dist = {table['dist']!r} takes "
                                 f"{_forms_text(table['dist'])}; got "
                                 f"{', '.join(given) if given else 'none of them'}")
        prepared = key.prepare(cfg)
        _distribution(key, table, float(get_value(prepared, key.path)))
        out[name] = table
    return out


def input_distributions(cfg: dict) -> dict[str, Distribution]:
    """The law of each uncertain input of a validated config, by config path.

    Args:
        cfg: a validated scenario config.

    Returns:
        ``{path: Distribution}`` in the order of ``cfg["uncertainty"]``.
    """
    nominal = nominal_config(cfg)
    return {UNCERTAIN_KEYS[name].path: _distribution(
        UNCERTAIN_KEYS[name], table, float(get_value(nominal, UNCERTAIN_KEYS[name].path)))
        for name, table in cfg.get("uncertainty", {}).items()}

