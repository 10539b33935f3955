"""Scenario files: TOML descriptions of an imager, target, task, atmosphere and ranges.

``load(name_or_path, overrides)`` reads an embedded scenario (``available()`` lists them) or
a file, applies ``--set``-style overrides, validates every section against the parameter
tables of :mod:`ttpjax.params` *before any computation*, and builds a :class:`Scenario`.
``build(config)`` builds from an already validated config without checking it, so the
design layer can put JAX tracers at any numeric key (``imager.f_number``) and differentiate;
the objects check their concrete fields against the same tables (JAX tracers pass), and
validation builds them once so that a value the keys imply (e.g. the observer's field from
the display geometry) is held to its table as well.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import tomllib

from ..atmosphere import (
    ATMOSPHERE,
    ENHANCEMENT,
    SKY_TO_GROUND,
    Atmosphere,
    ContrastEnhancement,
    turbulence_from_config,
)
from ..config_paths import parse_path, set_value
from ..imagers import REGISTRY
from ..metric import TASK_PRESETS
from ..params import Param, ParameterError, check_value, validate
from ..performance import TARGET, TASK, Target, Task
from ..performance import evaluate as _evaluate
from .uncertainty import validate_uncertainty

SCENARIO_DIR = Path(__file__).parent
MAX_FILE_BYTES = 1_000_000
MAX_DEPTH = 6

TOP = (
    Param("name", "str", doc="scenario name"),
    Param("description", "str", doc="one-line description", default=""),
    Param("imager", "table", doc="the imager: `type` plus that front end's keys"),
    Param("target", "table", doc="target size and contrast (or thermal Delta T)"),
    Param("task", "table", doc="task preset or V50"),
    Param("atmosphere", "table", doc="extinction and sky-to-ground ratio", default={}),
    Param("enhancement", "table", doc="contrast-enhancement mode", default={}),
    Param("ranges", "table", doc="ranges to evaluate"),
    Param("constraints", "table", doc="limits a design search or sweep must respect",
          default={}),
    Param("uncertainty", "table", doc="laws of uncertain inputs (V50, target, extinction) "
          "for `ttpjax.uncertainty` and `ttpjax evaluate --uncertainty`", default={}),
)
RANGES = (
    Param("km", "float-array", "km", "explicit ranges", low=0.0, low_open=True, high=1e4,
          optional=True, max_length=10_000),
    Param("start_km", "float", "km", "first range", low=0.0, low_open=True, high=1e4,
          optional=True),
    Param("stop_km", "float", "km", "last range", low=0.0, low_open=True, high=1e4,
          optional=True),
    Param("num", "int", "", "number of ranges", low=1, high=10_000, optional=True),
)
#: ``[constraints]``: what a design search (``ttpjax optimize``, :func:`ttpjax.optimize`)
#: and a sweep respect; :func:`ttpjax.design.config_constraints` builds them.
CONSTRAINTS = (
    Param("min_fov_h_deg", "float", "deg", "horizontal full field of view at least this: "
          "2 atan(pixels_h pitch / (2 focal length))", low=0.0, low_open=True, high=180.0,
          high_open=True, optional=True, reason="a full field of view is below 180 deg"),
    Param("min_fov_v_deg", "float", "deg", "vertical full field of view at least this "
          "(pixels_v)", low=0.0, low_open=True, high=180.0, high_open=True, optional=True,
          reason="a full field of view is below 180 deg"),
    Param("fixed_aperture_mm", "float", "mm", "aperture diameter held fixed: the focal "
          "length follows F# x D", low=0.0, low_open=True, high=1e4, optional=True),
    Param("max_aperture_mm", "float", "mm", "aperture diameter focal length / F# at most "
          "this", low=0.0, low_open=True, high=1e4, optional=True),
    Param("max_f_number", "float", "", "F-number at most this", low=0.5, high=1e3,
          optional=True, reason="F# >= 0.5 is the aplanatic limit in air"),
    Param("max_pixels", "int", "", "pixels_h x pixels_v at most this", low=1, high=10**9,
          optional=True),
)
SECTIONS = {"target": TARGET, "task": TASK, "atmosphere": ATMOSPHERE,
            "enhancement": ENHANCEMENT, "ranges": RANGES, "constraints": CONSTRAINTS}


class Scenario(eqx.Module):
    """A loaded scenario: the model objects plus its validated config."""

    imager: eqx.Module
    target: Target
    task: Task
    atmosphere: Atmosphere
    enhancement: ContrastEnhancement
    range_km: jnp.ndarray
    name: str = eqx.field(static=True)
    description: str = eqx.field(static=True, default="")


def available() -> dict[str, str]:
    """Embedded scenario names and their one-line descriptions."""
    out = {}
    for path in sorted(SCENARIO_DIR.glob("*.toml")):
        raw = tomllib.loads(path.read_text())
        out[path.stem] = raw.get("description", "")
    return out


def _scenario_path(name_or_path) -> Path:
    """The file of an embedded scenario name or a path, checked to be a readable size."""
    path = Path(name_or_path)
    embedded = SCENARIO_DIR / f"{name_or_path}.toml"
    if "/" not in str(name_or_path) and embedded.exists():
        path = embedded
    if not path.exists():
        names = ", ".join(available())
        raise ParameterError(f"scenario {str(name_or_path)!r}: no such embedded name or file "
                             f"(embedded: {names})")
    if path.is_dir():
        raise ParameterError(f"scenario {str(name_or_path)!r}: is a folder, not a TOML file")
    if path.stat().st_size > MAX_FILE_BYTES:
        raise ParameterError(f"scenario file {path}: larger than {MAX_FILE_BYTES} bytes")
    return path


def source_text(name_or_path) -> str:
    """The TOML text of an embedded scenario name or a file path, as written (comments,
    with the assumptions an embedded scenario states, kept)."""
    path = _scenario_path(name_or_path)
    try:
        return path.read_text()
    except UnicodeDecodeError as err:
        raise ParameterError(f"scenario file {path}: not UTF-8 text ({err.reason})") from None
    except OSError as err:
        raise ParameterError(f"scenario file {path}: cannot be read ({err.strerror})") from None


def read(name_or_path) -> dict:
    """The raw TOML dict of an embedded scenario name or a file path."""
    text = source_text(name_or_path)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ParameterError(f"scenario file {_scenario_path(name_or_path)}: invalid TOML: "
                             f"{err}") from None


_NAME_LINE = re.compile(r"^name\s*=.*$", re.MULTILINE)
_FIRST_TABLE = re.compile(r"^\[", re.MULTILINE)


def renamed_text(text: str, name: str) -> str:
    """Scenario TOML ``text`` with its top-level ``name`` set to ``name`` (added before the
    first table when absent); every other line, comments included, is kept."""
    value = f"name = {_toml_value('name', name)}"
    table = _FIRST_TABLE.search(text)
    cut = table.start() if table else len(text)
    head, tail = text[:cut], text[cut:]  # top-level keys come before the first table
    if _NAME_LINE.search(head):
        head = _NAME_LINE.sub(lambda _: value, head, count=1)
    else:
        head = head.rstrip("\n") + ("\n" if head.strip() else "") + value + "\n\n"
    return head + tail


def parse_override(text: str) -> tuple[str, object]:
    """'imager.f_number=2.5' -> ('imager.f_number', 2.5); the value is read as TOML."""
    if "=" not in text:
        raise ParameterError(f"--set {text!r}: expected KEY.PATH=VALUE")
    key, value = text.split("=", 1)
    key = key.strip()
    if not key:
        raise ParameterError(f"--set {text!r}: empty key path")
    try:
        parse_path(key)
    except ParameterError as err:
        raise ParameterError(f"--set {text!r}: {err}") from None
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    return key, parsed


def _depth(tree, level=0):
    if level > MAX_DEPTH:
        raise ParameterError(f"scenario: tables nested deeper than {MAX_DEPTH} levels")
    if isinstance(tree, dict):
        for v in tree.values():
            _depth(v, level + 1)
    elif isinstance(tree, list):
        for v in tree:
            _depth(v, level + 1)


def validate_config(raw: dict) -> dict:
    """Check a whole scenario dict; return it normalised with defaults filled in."""
    _depth(raw)
    cfg = validate(raw, TOP, "")
    for name, params in SECTIONS.items():
        cfg[name] = validate(cfg.get(name, {}), params, name)
    imager = cfg["imager"]
    kinds = REGISTRY
    kind = check_value("imager.type", imager.get("type"),
                       Param("type", "str", choices=tuple(kinds)))
    body = {k: v for k, v in imager.items() if k != "type"}
    cfg["imager"] = {"type": kind, **kinds[kind].validate_config(body)}
    t = cfg["target"]
    scn = cfg["imager"].get("scn_tmp_K")  # a thermal imager's SCN_TMP (Section 9.2)
    if scn is not None and "delta_t_K" in t:
        if "scene_contrast_temperature_K" not in t:
            t["scene_contrast_temperature_K"] = scn
        elif t["scene_contrast_temperature_K"] != scn:
            raise ParameterError(
                f"target.scene_contrast_temperature_K = {t['scene_contrast_temperature_K']} "
                f"differs from imager.scn_tmp_K = {scn}: both are SCN_TMP (Section 9.2); "
                "give it once, in the imager")
    thermal = "delta_t_K" in t or "scene_contrast_temperature_K" in t
    if thermal and not ("delta_t_K" in t and "scene_contrast_temperature_K" in t):
        raise ParameterError("target: a thermal target needs both delta_t_K and "
                             "scene_contrast_temperature_K")
    if thermal == ("contrast" in t):
        raise ParameterError("target: give either contrast, or delta_t_K with "
                             "scene_contrast_temperature_K (not both, not neither)")
    if ("preset" in cfg["task"]) == ("v50" in cfg["task"]):
        raise ParameterError("task: give exactly one of preset (Table 6.2) or v50")
    a = cfg["atmosphere"]
    if "transmission_per_km" in a and "extinction_per_km" in a:
        raise ParameterError("atmosphere: give transmission_per_km or extinction_per_km, "
                             "not both")
    if "sky_to_ground" in a and "sky_to_ground_preset" in a:
        raise ParameterError("atmosphere: give sky_to_ground or sky_to_ground_preset, not both")
    r = cfg["ranges"]
    if ("km" in r) == any(k in r for k in ("start_km", "stop_km", "num")):
        raise ParameterError("ranges: give km = [...] or start_km, stop_km and num")
    if "km" not in r:
        for k in ("start_km", "stop_km", "num"):
            if k not in r:
                raise ParameterError(f"ranges.{k}: missing (needed with start_km/stop_km/num)")
        if r["stop_km"] < r["start_km"]:
            raise ParameterError(f"ranges.stop_km = {r['stop_km']}: must be >= start_km "
                                 f"= {r['start_km']}")
    try:  # values the keys imply (a default observer field, a thermal contrast) obey the
        build(cfg)  # tables too: the objects check them at construction
    except ParameterError as err:
        raise ParameterError(f"scenario: the keys imply an invalid model object: {err}") \
            from None
    cfg["uncertainty"] = validate_uncertainty(cfg["uncertainty"], cfg)
    return cfg


def build(cfg: dict) -> Scenario:
    """Build the model objects from a validated config (numeric values may be tracers)."""
    imager = REGISTRY[cfg["imager"]["type"]].from_config(
        {k: v for k, v in cfg["imager"].items() if k != "type"}
    )
    t = cfg["target"]
    if "contrast" in t:
        target = Target(t["size_m"], t["contrast"])
    else:
        target = Target.thermal(t["size_m"], t["delta_t_K"], t["scene_contrast_temperature_K"])
    k = cfg["task"]
    if "preset" in k:
        row = TASK_PRESETS[k["preset"]]
        task = Task(row["v50"], k["ttpf"], k.get("p_chance", row["p_chance"]), k["mistakes"],
                    k["direction"])
    else:
        task = Task(k["v50"], k["ttpf"], k.get("p_chance", 0.0), k["mistakes"], k["direction"])
    a = cfg["atmosphere"]
    sgr = a.get("sky_to_ground", SKY_TO_GROUND.get(a.get("sky_to_ground_preset"), 1.0))
    turbulence = turbulence_from_config(a)
    if "transmission_per_km" in a:
        atmosphere = Atmosphere.from_transmission(a["transmission_per_km"], sgr, turbulence)
    else:
        atmosphere = Atmosphere(a.get("extinction_per_km", 0.0), sgr, turbulence)
    e = cfg["enhancement"]
    enhancement = ContrastEnhancement(e["mode"], e["display_contrast"])
    r = cfg["ranges"]
    if "km" in r:
        ranges = jnp.asarray(r["km"], float)
    else:
        ranges = jnp.asarray(np.linspace(r["start_km"], r["stop_km"], int(r["num"])))
    return Scenario(imager, target, task, atmosphere, enhancement, ranges, cfg["name"],
                    cfg.get("description", ""))


def load_config(name_or_path, overrides=None) -> dict:
    """Read, override and validate a scenario; return the validated config dict."""
    raw = read(name_or_path)
    for item in overrides or ():
        key, value = parse_override(item) if isinstance(item, str) else item
        raw = set_value(raw, key, value, create=True)
    return validate_config(raw)


def load(name_or_path, overrides=None) -> Scenario:
    """Load, override (``["imager.f_number=2.5", ...]`` or ``[(path, value)]``), validate, build."""
    return build(load_config(name_or_path, overrides))


def evaluate(scenario: Scenario, **kwargs):
    """:func:`ttpjax.evaluate` on a scenario's own target, task, atmosphere and ranges."""
    return _evaluate(scenario.imager, scenario.target, scenario.task, scenario.range_km,
                     atmosphere=scenario.atmosphere, enhancement=scenario.enhancement, **kwargs)


def _toml_value(path, value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if not np.isfinite(v):
            raise ParameterError(f"{path} = {v!r}: a scenario holds finite numbers only")
        return repr(v)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a TOML basic string
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(f"{path}[{i}]", v) for i, v in enumerate(value)) + "]"
    raise ParameterError(f"{path}: a {type(value).__name__} cannot be written to a scenario")


def _is_table_list(value) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def _toml_lines(table: dict, path: str, lines: list) -> None:
    plain = [(k, v) for k, v in table.items() if not isinstance(v, dict) and
             not _is_table_list(v)]
    lines += [f"{k} = {_toml_value(f'{path}.{k}' if path else k, v)}" for k, v in plain]
    for k, v in table.items():
        sub = f"{path}.{k}" if path else k
        if isinstance(v, dict):
            lines += ["", f"[{sub}]"]
            _toml_lines(v, sub, lines)
        elif _is_table_list(v):
            for item in v:
                lines += ["", f"[[{sub}]]"]
                _toml_lines(item, sub, lines)


def to_toml(config: dict) -> str:
    """A scenario config as TOML text that :func:`load_config` reads back to the same config.

    Floats are written with ``repr``, so every value round-trips exactly and the scenario
    read back gives bit-identical results. Tables and lists of tables (``[[imager.h_pre]]``)
    keep their order.
    """
    lines: list = []
    _toml_lines(config, "", lines)
    return "\n".join(lines).lstrip("\n") + "\n"
