"""Differentiable sensor design: free parameters, objectives, constraints, gradients.

A *design problem* is a validated scenario config (:func:`ttpjax.scenarios.load_config`),
a list of free parameters named by their paths in that config, an objective, and
optionally couplings (derived parameters, e.g. focal length = F# x aperture at fixed
aperture) and inequality constraints (e.g. a minimum field of view). The solvers live in
:mod:`ttpjax.solvers`.

Paths
    Dotted keys with list indices: ``imager.display.luminance_fL``,
    ``imager.noise_psd_fL2_s_mrad2``, ``imager.h_pre[0].sigma_mrad``,
    ``imager.h_post[1].gain`` (a boost component). A Gaussian given in the scenario by
    ``coef_mrad2`` (exp(-coef f^2)) can be freed as ``...sigma_mrad``: the table is
    rewritten to the equivalent sigma first.

Objectives (:func:`parse_objective`), all *maximised*:
    ``probability@R``        P(task) at range R km (model probability, chance removed);
    ``range@p``              the range (km) at which P = p (implicit-function derivative);
    ``mean-probability@a:b`` mean of P over the range band [a, b] km (16-node
                             Gauss-Legendre quadrature);
    sums with weights and per-term tasks:
    ``0.2*range@0.5[detect] + 0.3*range@0.5[recognize] + 0.5*range@0.5[identify]``.
    A task in brackets is a Table 6.2 preset name, an alias (``detect`` =
    detect-medium-clutter, ``recognize``/``recognise`` = recognize-tracked-wheeled-truck,
    ``identify`` = identify-12-target) or ``v50=<cycles>``; without one the scenario's task
    is used.
    Band limit: ``band<=F`` in the brackets (alone or after the task, comma-separated:
    ``range@0.5[band<=half-sample]``, ``probability@2[identify, band<=3.5]``) cuts the TTP
    integration band, horizontal and vertical, at F cy/mrad (object space), or at the
    imager's half-sample frequencies 1/(2 x sample pitch) for ``half-sample`` (H and V each
    from its own pitch, so it follows a free pitch or focal length): the Appendix A
    convention, the ``band_limit_h/v`` of :func:`ttpjax.performance.evaluate`. With a
    Johnson TTPF the cut limits F_J as well.

Transforms
    Users see physical values and units. Internally each parameter is mapped to a unit box
    w in [0, 1]: logarithmically (w = ln(theta/lo)/ln(hi/lo)) when lo > 0, linearly
    otherwise. Box solvers (jaxopt LBFGSB, projected gradient) work on w; unconstrained
    solvers (optimistix BFGS) on u = logit(w).

Kinks (documented physics, values and gradients stay finite there)
    * A TTP band edge that appears or vanishes (C_TGT touching a CTF_sys minimum): the
      metric is continuous (integrand 1 at the edges) but its derivative jumps; the
      Johnson cutoff F_J jumps. ``ttpjax.metric.band_integral`` stays finite on both sides.
    * The Section 4.4 peak normalisation max(1, peak |Hsys|): a boost whose chain first
      exceeds 1 makes the derivative with respect to the boost gain jump (the eye term
      starts paying). Finite on both sides.
    * Hard parameter bounds (boost gain >= 1, fill factor <= 1, TTPF shift max(N - 2.6, 0)):
      one-sided derivatives; the box solvers handle them as active bounds.
    * range@p when p is not reached inside the range bracket: the returned range sits at the
      bracket end and its gradient is 0 (``bracketed`` False).

Couplings, constraints, penalties (:class:`Coupling`, :class:`Constraint`,
:class:`Penalty`)
    equinox Modules: their structure (function, paths, text) is static, their numbers
    (``values``, a penalty's ``weight``) are traced. Problems that differ only in numbers
    (``min_field_of_view(30)`` vs ``min_field_of_view(35)``, another fixed aperture, another
    penalty weight, other config values) share every compiled function: the model, the
    batched model and the search. A hand-written function is hashed by identity; pass its
    numbers as ``values`` (``fn(get, *values)``) instead of closing over them.

Batches
    :meth:`Problem.value_batch` (and ``ttpjax.objective_batch`` on a scenario): the
    objective at many physical designs, vmapped in compiled chunks of :data:`BATCH_CHUNK`
    (bounded memory), the designs checked (shape, parameter names, physical limits) before
    anything compiles. :func:`batch_map` does the same for any per-design function (several
    metrics at once), on an :func:`array_config`.
"""

from __future__ import annotations

import functools
import math
import numbers
import re
from collections.abc import Callable
from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .config_paths import format_path, get_value, numeric_paths, parse_path, set_value
from .grids import FrequencyGrid
from .metric import TASK_PRESETS
from .params import ParameterError
from .performance import Task
from .performance import evaluate as _evaluate
from .performance import range_at_probability as _range_at_probability

# --------------------------------------------------------------------------- paths

def _normalise_for(config, paths):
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


# --------------------------------------------------------------------------- bounds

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


def _param_table(config, toks):
    """The Param for a path, from the imager DOMAIN / display / observer / section tables."""
    from .display import DISPLAY_DOMAIN
    from .scenarios import SECTIONS
    from .system import OBSERVER_DOMAIN

    if toks[0] == "imager" and len(toks) >= 2:
        if toks[1] == "display" and len(toks) == 3:
            table = DISPLAY_DOMAIN.params
        elif toks[1] == "observer" and len(toks) == 3:
            table = OBSERVER_DOMAIN.params
        elif len(toks) == 2:
            from .imagers import REGISTRY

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
        """w in [0, 1] -> physical value."""
        if self.transform == "log":
            return jnp.exp(math.log(self.low) + w * math.log(self.high / self.low))
        return self.low + w * (self.high - self.low)


def free_params(config, params, bounds=None) -> tuple[FreeParam, ...]:
    """FreeParam records for ``params`` (paths), with ``bounds`` {path: (lo, hi)} overrides."""
    bounds = dict(bounds or {})
    unknown = set(bounds) - set(params)
    if unknown:
        raise ParameterError(f"bounds given for {sorted(unknown)}, which are not free "
                             f"parameters ({params})")
    out = []
    for path in params:
        x0 = get_value(config, path)
        if isinstance(x0, bool) or not isinstance(x0, (int, float)):
            raise ParameterError(f"{path} = {x0!r}: a free parameter must be a number")
        lo, hi = bounds[path] if path in bounds else default_bounds(config, path)
        lo, hi = float(lo), float(hi)
        if not lo < hi:
            raise ParameterError(f"{path}: bounds ({lo}, {hi}) need low < high")
        if not lo <= float(x0) <= hi:
            raise ParameterError(f"{path} = {x0!r}: the starting value lies outside its "
                                 f"bounds [{lo:g}, {hi:g}]")
        p = _param_table(config, parse_path(path))
        out.append(FreeParam(path, lo, hi, "log" if lo > 0 else "linear",
                             p.unit if p is not None else ""))
    return tuple(out)


# --------------------------------------------------------------------------- objectives

TASK_ALIASES = {
    "detect": "detect-medium-clutter",
    "recognize": "recognize-tracked-wheeled-truck",
    "recognise": "recognize-tracked-wheeled-truck",
    "identify": "identify-12-target",
}
OBJECTIVE_KINDS = ("probability", "range", "mean-probability")
MEAN_NODES = 16


HALF_SAMPLE = "half-sample"


@dataclass(frozen=True)
class Term:
    """One objective term: weight x kind@argument, optionally for another task and with
    the TTP band cut at ``band`` (cy/mrad, or :data:`HALF_SAMPLE`; None: no cut)."""

    kind: str
    a: float
    b: float | None = None
    weight: float = 1.0
    task: str | None = None
    band: float | str | None = None

    def label(self):
        arg = f"{self.a:g}:{self.b:g}" if self.b is not None else f"{self.a:g}"
        w = "" if self.weight == 1.0 else f"{self.weight:g}*"
        opts = [self.task] if self.task else []
        if self.band is not None:
            opts.append(f"band<={self.band if isinstance(self.band, str) else f'{self.band:g}'}")
        t = f"[{', '.join(opts)}]" if opts else ""
        return f"{w}{self.kind}@{arg}{t}"


@dataclass(frozen=True)
class Objective:
    """A parsed objective: a weighted sum of terms, to be maximised."""

    terms: tuple

    @property
    def text(self):
        return " + ".join(t.label() for t in self.terms)

    @property
    def unit(self):
        kinds = {t.kind for t in self.terms}
        return "km" if kinds == {"range"} else ("" if "range" not in kinds else "mixed")


_TERM = re.compile(
    r"^\s*(?:(?P<w>[-+]?[0-9.]+(?:[eE][-+]?\d+)?)\s*\*\s*)?(?P<kind>[a-z-]+)\s*@\s*"
    r"(?P<a>[0-9.]+(?:[eE][-+]?\d+)?)\s*(?::\s*(?P<b>[0-9.]+(?:[eE][-+]?\d+)?))?\s*"
    r"(?:\[\s*(?P<task>[^\]]+?)\s*\])?\s*$"
)


def _check_task(name, text):
    name = TASK_ALIASES.get(name, name)
    if name in TASK_PRESETS:
        return name
    if name.startswith("v50="):
        try:
            v = float(name[4:])
        except ValueError:
            v = -1.0
        if v > 0:
            return f"v50={v:g}"
    raise ParameterError(f"objective {text!r}: task {name!r} is not a Table 6.2 preset "
                         f"({', '.join(TASK_PRESETS)}), an alias ({', '.join(TASK_ALIASES)}) "
                         "or v50=<cycles>")


def parse_objective(text) -> Objective:
    """Parse 'probability@2.0', 'range@0.5', 'mean-probability@1:3', weighted sums.

    See the module docstring for the grammar. Raises ParameterError (a ValueError) naming
    the term that does not parse and what is allowed.
    """
    if isinstance(text, Objective):
        return text
    if not isinstance(text, str) or not text.strip():
        raise ParameterError(f"objective {text!r}: expected e.g. 'range@0.5'")
    terms = []
    for part in re.split(r"\+(?![^\[]*\])(?<![eE]\+)", text):
        m = _TERM.match(part)
        if not m or m.group("kind") not in OBJECTIVE_KINDS:
            raise ParameterError(
                f"objective term {part.strip()!r}: expected [weight*]kind@arg[task] with kind "
                f"one of {', '.join(OBJECTIVE_KINDS)} (probability@R_km, range@p, "
                "mean-probability@R1:R2)")
        kind, a = m.group("kind"), float(m.group("a"))
        b = None if m.group("b") is None else float(m.group("b"))
        w = 1.0 if m.group("w") is None else float(m.group("w"))
        if kind == "mean-probability":
            if b is None or not 0.0 < a < b:
                raise ParameterError(f"objective term {part.strip()!r}: mean-probability needs "
                                     "a range band R1:R2 km with 0 < R1 < R2")
        elif b is not None:
            raise ParameterError(f"objective term {part.strip()!r}: {kind} takes one argument")
        if kind == "range" and not 0.0 < a < 1.0:
            raise ParameterError(f"objective term {part.strip()!r}: range@p needs 0 < p < 1")
        if kind == "probability" and not a > 0.0:
            raise ParameterError(f"objective term {part.strip()!r}: probability@R needs R > 0 km")
        task, band = _term_options(m.group("task"), part.strip())
        terms.append(Term(kind, a, b, w, task, band))
    return Objective(tuple(terms))


_BAND = re.compile(r"^band\s*<=\s*(?P<f>\S+)$")


def _term_options(text, part):
    """(task, band) from the bracket of a term: a task, ``band<=F``, or both, with commas."""
    task, band = None, None
    if text is None:
        return task, band
    for item in (x.strip() for x in text.split(",")):
        m = _BAND.match(item)
        if m:
            if band is not None:
                raise ParameterError(f"objective term {part!r}: more than one band limit")
            f = m.group("f")
            if f == HALF_SAMPLE:
                band = HALF_SAMPLE
            else:
                try:
                    band = float(f)
                except ValueError:
                    band = -1.0
                if not (math.isfinite(band) and band > 0.0):
                    raise ParameterError(
                        f"objective term {part!r}: band limit {f!r}: expected band<=F with F "
                        f"> 0 cy/mrad (object space) or band<={HALF_SAMPLE}")
        elif item.startswith("band"):
            raise ParameterError(f"objective term {part!r}: {item!r}: write the band limit as "
                                 f"band<=F (F in cy/mrad) or band<={HALF_SAMPLE}")
        elif task is not None:
            raise ParameterError(f"objective term {part!r}: more than one task ({task!r}, "
                                 f"{item!r})")
        else:
            task = _check_task(item, part)
    return task, band


def _task(term: Term, default: Task) -> Task:
    if term.task is None:
        return default
    if term.task.startswith("v50="):
        return Task(float(term.task[4:]), default.ttpf, 0.0, default.mistakes)
    return Task.preset(term.task, default.ttpf, default.mistakes)


def band_limits(scenario, term: Term):
    """(band_limit_h, band_limit_v) in cy/mrad of a term for a built scenario (None, None
    without a band limit); ``half-sample``: 0.5 / sample pitch of the imager's system, H and
    V (traced when the pitch is). ParameterError for an unsampled or range-dependent
    imager, which has no one half-sample frequency."""
    if term.band is None:
        return None, None
    if term.band != HALF_SAMPLE:
        return term.band, term.band
    imager = scenario.imager
    name = getattr(getattr(type(imager), "DOMAIN", None), "name", type(imager).__name__)
    if getattr(imager, "range_dependent", False):
        raise ParameterError(f"objective term {term.label()!r}: the {name} front end is range "
                             "dependent; give the band limit in cy/mrad (band<=F)")
    from .performance import as_system

    system = as_system(imager)
    pitches = (system.sample_pitch_h_mrad, system.sample_pitch_v_mrad)
    if any(p is None for p in pitches):
        raise ParameterError(f"objective term {term.label()!r}: the {name} imager is not "
                             "sampled (no sample pitch), so it has no half-sample frequency; "
                             "give the band limit in cy/mrad (band<=F)")
    return tuple(0.5 / jnp.asarray(p, float) for p in pitches)


def term_value(scenario, term: Term, grid=None):
    """Value of one objective term for a built scenario (differentiable)."""
    task = _task(term, scenario.task)
    bh, bv = band_limits(scenario, term)
    kw = dict(atmosphere=scenario.atmosphere, enhancement=scenario.enhancement, grid=grid,
              band_limit_h=bh, band_limit_v=bv)
    if term.kind == "probability":
        return _evaluate(scenario.imager, scenario.target, task, jnp.array([term.a]),
                         **kw).probability[0]
    if term.kind == "range":
        r, _ = _range_at_probability(scenario.imager, scenario.target, task, term.a, **kw)
        return r
    x, w = np.polynomial.legendre.leggauss(MEAN_NODES)
    r = 0.5 * (term.a + term.b) + 0.5 * (term.b - term.a) * x
    p = _evaluate(scenario.imager, scenario.target, task, jnp.asarray(r), **kw).probability
    return 0.5 * jnp.sum(jnp.asarray(w) * p)


def objective_value(scenario, objective, grid=None):
    """The (maximised) objective for a built scenario: sum of weight x term."""
    obj = parse_objective(objective)
    return sum(t.weight * term_value(scenario, t, grid) for t in obj.terms)


# --------------------------------------------------------------------------- constraints
#
# Couplings, constraints and penalties are equinox Modules: their *structure* (name, the
# function, the paths it reads, the text) is static and hashed into the jit cache key, their
# *numbers* (``values``, a penalty's ``weight``) are array leaves, traced arguments of the
# compiled model. So min_field_of_view(30) and min_field_of_view(35) share one compiled model
# (and one compiled search): the built-in constructors below return the same function object
# for the same paths (cached factories) and put every number into ``values``. A function
# written by hand (a lambda) is hashed by identity: build it once and reuse it, and pass its
# numbers as ``values`` (``fn(get, *values)``) rather than closing over them.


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

    def __init__(self, name, fn, describe="", sources=(), values=()):
        self.name, self.fn, self.template = name, fn, describe
        self.sources = tuple(sources)
        self.values = _numbers(values)

    @property
    def describe(self) -> str:
        return _fill(self.template, self.values)

    def value(self, config):
        return self.fn(_getter(config), *self.values)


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
    def fn(get, fov_mrad, mrad_per_unit):
        fov = get(pixels) * get(pitch) / get(focal_length) * mrad_per_unit
        return fov / fov_mrad - 1.0

    return fn


def min_field_of_view(fov_mrad, *, pixels="imager.pixels_v", pitch="imager.pitch_um",
                      focal_length="imager.focal_length_cm", mrad_per_unit=0.1,
                      name="minimum field of view"):
    """pixels x pitch / focal_length >= fov_mrad.

    ``mrad_per_unit`` converts pitch/focal length to mrad: 0.1 for um over cm.
    """
    return Constraint(name, _fov_fn(pixels, pitch, focal_length),
                      f"{pixels} x {pitch} / {focal_length} >= {{0:g}} mrad",
                      (pixels, pitch, focal_length), (fov_mrad, mrad_per_unit))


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
    """pixels <= n_max."""
    return Constraint(name, _array_fn(pixels), f"{pixels} <= {{0:g}}", (pixels,), (n_max,))


@functools.cache
def _max_aperture_fn(f_number, focal_length):
    return lambda get, d_max: 1.0 - get(focal_length) / get(f_number) / d_max


def max_aperture(diameter_max, *, f_number="imager.f_number",
                 focal_length="imager.focal_length_cm", name="maximum aperture"):
    """Aperture D = focal_length / F# <= diameter_max (weight/size proxy; focal-length units)."""
    return Constraint(name, _max_aperture_fn(f_number, focal_length),
                      f"{focal_length} / {f_number} <= {{0:g}}", (f_number, focal_length),
                      (diameter_max,))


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


def bound_constraint(path, low=None, high=None, name=None):
    """A general bound on any path (e.g. a derived focal length): low <= value <= high."""
    if low is None and high is None:
        raise ParameterError(f"bound_constraint({path!r}): give low, high or both")
    fn = _bound_fn(path, None if low is None else bool(low > 0),
                   None if high is None else bool(high > 0))
    lo = "-inf" if low is None else "{0:g}"
    hi = "inf" if high is None else ("{1:g}" if low is not None else "{0:g}")
    return Constraint(name or f"bound on {path}", fn, f"{lo} <= {path} <= {hi}", (path,),
                      tuple(b for b in (low, high) if b is not None))


# --------------------------------------------------------------------------- the problem


def _arrayify(config):
    """Float leaves -> float64 arrays (traced under jit, so one compile per structure).

    ``ranges`` stays Python (``build`` makes a numpy linspace of it); ints, bools, strings
    stay static, and so do lists of numbers (spectral grids and tables, which front ends
    integrate with numpy): they become Python floats, never tracers. A free parameter inside
    such a list is still traced, because the design layer sets it after this conversion.
    """

    def conv(node, top=False):
        if isinstance(node, dict):
            return {k: (v if top and k == "ranges" else conv(v)) for k, v in node.items()}
        if isinstance(node, list) and node and all(
                isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
                for v in node):
            return [float(v) if isinstance(v, (float, np.floating)) else v for v in node]
        if isinstance(node, list):
            return [conv(v) for v in node]
        if isinstance(node, float):
            return jnp.asarray(node, float)
        return node

    return conv(config, True)


def _plain_config(config):
    """Arrays -> Python floats (for printing, validation, the reference path)."""
    if isinstance(config, dict):
        return {k: _plain_config(v) for k, v in config.items()}
    if isinstance(config, list):
        return [_plain_config(v) for v in config]
    if isinstance(config, (jnp.ndarray, np.ndarray)) and np.ndim(config) == 0:
        return float(config)
    return config


def plain_config(config) -> dict:
    """A config with every scalar array (traced values excepted) turned back into a Python
    float: for printing, validation and the numpy reference path."""
    return _plain_config(config)


def array_config(config) -> dict:
    """The config as the design layer traces it: every scalar float leaf a float64 array
    (a traced argument under jit, so one compile serves every config of the same
    structure), strings, ints, bools, ``ranges`` and lists of numbers left as they are.

    For hand-written vmapped/jitted evaluations over designs: set free values into it with
    :func:`set_value` inside the traced function and build it with
    ``ttpjax.scenarios.build`` (see ``studies/boost.py``).
    """
    return _arrayify(_plain_config(config))


class Spec(eqx.Module):
    """What a design problem evaluates: params, objective, couplings, constraints, grid.

    A pytree: the free parameters, the objective, the grid and the *structure* of the
    couplings, constraints and penalties are static (hashed into the jit cache key), their
    numbers are array leaves (traced). Two problems that differ only in those numbers
    (min_field_of_view(30) vs min_field_of_view(35)) share every compiled function.
    """

    params: tuple = eqx.field(static=True)
    objective: Objective = eqx.field(static=True)
    couplings: tuple = ()
    constraints: tuple = ()
    penalties: tuple = ()
    grid: FrequencyGrid | None = eqx.field(static=True, default=None)


def design_config(theta, config, spec: Spec):
    """Config with physical values ``theta`` (1-D, order of spec.params) and couplings applied."""
    for i, p in enumerate(spec.params):
        config = set_value(config, p.path, theta[i])
    for c in spec.couplings:
        config = c.apply(config)
    return config


def _build(config):
    from .scenarios import build

    return build(config)


def physical_objective(theta, config, spec: Spec):
    """The maximised objective at physical values theta (differentiable)."""
    return objective_value(_build(design_config(theta, config, spec)), spec.objective,
                           spec.grid)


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


@eqx.filter_jit
def _value_and_grad(theta, config, spec):
    return jax.value_and_grad(physical_objective)(theta, config, spec)


@eqx.filter_jit
def _value(theta, config, spec):
    return physical_objective(theta, config, spec)


@eqx.filter_jit
def _batch_values(thetas, config, spec):
    return jax.vmap(lambda theta: physical_objective(theta, config, spec))(thetas)


#: Designs per compiled call of :meth:`Problem.value_batch` / :func:`batch_map`.
BATCH_CHUNK = 128

#: Designs vectorised together in a reverse-mode pass (:meth:`Problem.value_and_grad_batch`,
#: ``jax.lax.map`` batch size, at most). Reverse mode keeps tens of grid-sized residuals per
#: design alive until the backward pass; up to 64 designs keep them in cache. Measured
#: (exp25-mwir, P at one range, 5 parameters, 1 core): 118-131 us/design at 16-64, 224 at
#: 128, 262 at 512 (the forward pass is 53-55 us/design at every width from 32 up). On 2
#: cores 64 beats 32 (session 8: batch 100 in 2 passes of 50, 2.56-2.76x the forward call
#: against 2.95-2.96x in 4 of 25; batch 1000 1.75-2.34x against 1.98-2.57x).
GRADIENT_VMAP_WIDTH = 64


def gradient_pass_width(n: int) -> int:
    """Designs per reverse pass for a batch of ``n``: the fewest passes of at most
    :data:`GRADIENT_VMAP_WIDTH`, all of one width (200 designs: 4 passes of 50, not 3 of
    64 and a remainder of 8, which would run as a separate, poorly vectorised call)."""
    passes = -(-n // GRADIENT_VMAP_WIDTH)
    return -(-n // passes)


def in_gradient_passes(fn):
    """``fn`` (one design -> a pytree) mapped over the leading axis of its argument in
    passes of :func:`gradient_pass_width` designs (``jax.lax.map``); the last pass is
    padded with the last design, and the padding is dropped from the result."""

    def run(xs):
        n = xs.shape[0]
        width = gradient_pass_width(n)
        pad = -n % width
        if pad:
            xs = jnp.concatenate([xs, jnp.repeat(xs[-1:], pad, axis=0)])
        out = jax.lax.map(fn, xs, batch_size=width)
        return jax.tree.map(lambda y: y[:n], out) if pad else out

    return run


@eqx.filter_jit
def _batch_values_and_grads(thetas, config, spec):
    return in_gradient_passes(lambda theta: _value_and_grad(theta, config, spec))(thetas)


def _check_chunk(chunk_size):
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, numbers.Integral) or \
            chunk_size < 1:
        raise ParameterError(f"chunk_size={chunk_size!r}: must be an integer >= 1")
    return int(chunk_size)


def _chunked(call, columns, chunk_size):
    """``call`` on padded chunks of ``chunk_size`` rows of the numpy ``columns`` (equal
    leading axes); the outputs (a pytree of arrays, leading axis the chunk) concatenated
    as numpy. Every call has the same shapes, so one executable serves all chunks; at most
    one chunk's inputs and outputs are alive on the device at a time."""
    n = columns[0].shape[0]
    out = []
    for i in range(0, n, chunk_size):
        block = [c[i:i + chunk_size] for c in columns]
        pad = chunk_size - block[0].shape[0]
        if pad:  # pad with the last design: same shape, same executable
            block = [np.concatenate([b, np.repeat(b[-1:], pad, 0)]) for b in block]
        res = call(*(jnp.asarray(b) for b in block))
        out.append(jax.tree.map(lambda a: np.asarray(a)[:chunk_size - pad], res))
    return jax.tree.map(lambda *parts: np.concatenate(parts), *out)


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
    chunk_size = _check_chunk(chunk_size)
    call = jax.jit(jax.vmap(fn))

    def run(*columns):
        cols = [np.asarray(c) for c in columns]
        if not cols:
            raise ParameterError("batch_map: give at least one array of designs")
        lengths = {c.shape[0] if c.ndim else None for c in cols}
        if None in lengths or len(lengths) != 1 or 0 in lengths:
            raise ParameterError(f"batch_map: the arrays need one common, non-zero leading "
                                 f"length; got shapes {[c.shape for c in cols]}")
        return _chunked(call, cols, chunk_size)

    return run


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


class Problem:
    """A design problem: config, free parameters, objective, couplings, constraints.

    ``Problem(config, objective, params, bounds=None, constraints=(), grid=None)``;
    ``constraints`` may mix :class:`Coupling`, :class:`Constraint` and :class:`Penalty`.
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
        config = _normalise_for(_plain_config(config), params)
        self.objective = parse_objective(objective)
        items = list(constraints or ())
        other = [c for c in items if not isinstance(c, (Coupling, Constraint, Penalty))]
        if other:
            raise ParameterError(f"constraints: {other!r} are not Coupling/Constraint/Penalty "
                                 "(use the named constructors in ttpjax.design)")
        for c in items:
            for path in getattr(c, "sources", ()):
                get_value(config, path)  # names a missing key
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
        self.params = free_params(config, params, bounds)
        self.spec = Spec(self.params, self.objective, tuple(couplings), ineqs, pens, grid)
        self.config = config
        self.start = np.array([float(get_value(config, p)) for p in params])
        self._cfg = _arrayify(config)
        if any(t.band == HALF_SAMPLE for t in self.objective.terms):
            sc = _build(design_config(jnp.asarray(self.start), config, self.spec))
            for t in self.objective.terms:
                band_limits(sc, t)  # an unsampled imager: ParameterError now, not in a trace
        if check:
            self.check_feasible(self.start, "the starting design")

    # -- helpers
    @property
    def paths(self):
        return [p.path for p in self.params]

    def config_at(self, theta) -> dict:
        """Plain config (Python floats, couplings applied) at physical values theta."""
        return _plain_config(design_config(jnp.asarray(theta, float), self._cfg, self.spec))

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
        chunk_size = _check_chunk(chunk_size)
        thetas = self.check_designs(designs)
        cfg, spec = self._cfg, self.spec
        return _chunked(lambda t: _batch_values(t, cfg, spec), [thetas], chunk_size)

    def value_and_grad_batch(self, designs, *, chunk_size=BATCH_CHUNK):
        """(values (n,), gradients (n, k)) of the objective at many physical designs.

        The exact reverse-mode gradient of :meth:`value_and_grad` at each design (physical
        units per unit of each parameter, columns in the order of :attr:`paths`), for
        sensitivity maps over a design grid. ``designs`` and ``chunk_size`` as for
        :meth:`value_batch`; inside a chunk, equal passes of at most
        :data:`GRADIENT_VMAP_WIDTH` designs are vectorised at a time (cache-sized reverse
        passes, :func:`gradient_pass_width`).
        """
        chunk_size = _check_chunk(chunk_size)
        thetas = self.check_designs(designs)
        cfg, spec = self._cfg, self.spec
        return _chunked(lambda t: _batch_values_and_grads(t, cfg, spec), [thetas], chunk_size)

    def to_unit(self, theta):
        return jnp.stack([p.to_unit(theta[i]) for i, p in enumerate(self.params)])

    def from_unit(self, w):
        return jnp.stack([p.from_unit(w[i]) for i, p in enumerate(self.params)])


# --------------------------------------------------------------------------- public API


def gradient(config, objective, params, *, grid=None, constraints=None) -> dict:
    """Objective value, d objective / d theta and elasticities at the config's design.

    Returns ``dict(value=float, gradient={path: float}, elasticity={path: float},
    unit=str)``; elasticity = d ln(objective) / d ln(theta) = theta/objective x gradient
    (0 for a parameter whose value is 0). Exact reverse-mode derivative through the whole
    pipeline (band edges, range-at-P by the implicit function theorem).
    """
    prob = Problem(config, objective, params, constraints=constraints, grid=grid,
                   check=False, bounds={p: (-math.inf, math.inf) for p in
                                        ([params] if isinstance(params, str) else params)})
    v, g = prob.value_and_grad()
    paths = prob.paths
    el = {p: (float(prob.start[i] * g[i] / v) if v != 0 else 0.0) for i, p in enumerate(paths)}
    return dict(value=v, gradient={p: float(g[i]) for i, p in enumerate(paths)},
                elasticity=el, unit=prob.objective.unit)


def sensitivity(config, objective="range@0.5", params=None, *, grid=None) -> list[dict]:
    """Gradient and elasticity of the objective for every parameter (table rows).

    ``params=None``: every non-zero scalar float leaf of the imager section (zero leaves are
    switches or sit on a hard bound, where an elasticity is undefined). Rows, sorted by
    |elasticity|: {"path", "value", "unit", "gradient", "elasticity"}; the objective value
    is in every row as "objective".
    """
    config = _plain_config(config)
    if params is None:
        params = [p for p in numeric_paths(config, "imager") if get_value(config, p) != 0.0]
    res = gradient(config, objective, params, grid=grid)
    rows = []
    for p in params:
        par = _param_table(config, parse_path(p))
        rows.append({"path": p, "value": float(get_value(config, p)),
                     "unit": par.unit if par is not None else "",
                     "gradient": res["gradient"][p], "elasticity": res["elasticity"][p],
                     "objective": res["value"]})
    rows.sort(key=lambda r: -abs(r["elasticity"]))
    return rows


def sensitivity_table(rows, objective="range@0.5") -> str:
    """A text table of :func:`sensitivity` rows."""
    obj = parse_objective(objective)
    lines = [f"objective {obj.text} = {rows[0]['objective']:.6g} {obj.unit}".rstrip(), "",
             f"{'parameter':44s} {'value':>12s} {'unit':>14s} {'d obj/d theta':>14s} "
             f"{'d ln obj/d ln theta':>20s}"]
    for r in rows:
        lines.append(f"{r['path']:44s} {r['value']:12.5g} {r['unit']:>14s} "
                     f"{r['gradient']:14.5g} {r['elasticity']:20.5f}")
    return "\n".join(lines)


def tornado_plot(rows, path, objective="range@0.5", top=20):
    """Horizontal bar ("tornado") plot of the elasticities, saved to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = rows[:top][::-1]
    fig, ax = plt.subplots(figsize=(7.5, 0.35 * len(rows) + 1.5))
    el = [r["elasticity"] for r in rows]
    ax.barh(range(len(rows)), el, color=["tab:blue" if e >= 0 else "tab:red" for e in el])
    ax.set_yticks(range(len(rows)), [r["path"] for r in rows], fontsize=8)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xlabel(f"elasticity  d ln({parse_objective(objective).text}) / d ln(theta)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------- reference path


def reference_inputs(scenario):
    """(system_spec, target, atmosphere, enhancement, task) plain dicts for ttpjax.reference.

    The system spec comes from ``ttpjax.reference.imagers*.<type>_system_spec(imager.spec())``
    when that numpy front end exists (e.g. ``imagers_thermal.thermal_system_spec``), else
    from ``ttpjax.system.system_spec(imager.system())`` (front-end physics in JAX, core in
    numpy). The task has chance removed (p_chance 0, no
    mistakes), matching the model probability the objectives use.
    """
    import importlib

    from .system import system_spec

    imager = scenario.imager
    spec = None
    domain = getattr(type(imager), "DOMAIN", None)
    if getattr(imager, "range_dependent", False):
        raise ParameterError(
            f"reference objective: the {getattr(domain, 'name', type(imager).__name__)} front "
            "end is range dependent; build its reference system per range (e.g. "
            "ttpjax.reference.imagers_thermal.laser_gated_system_spec(spec, range_km))")
    if domain is not None and hasattr(imager, "spec"):
        name = domain.name.replace("-", "_")  # "i2-ccd" -> i2_ccd_system_spec
        for mod in ("imagers", f"imagers_{name}", "imagers_reflective", "imagers_thermal"):
            try:
                m = importlib.import_module(f"ttpjax.reference.{mod}")
            except ImportError:
                continue
            fn = getattr(m, f"{name}_system_spec", None)
            if fn is not None:
                spec = fn(imager.spec())
                break
    if spec is None:
        spec = system_spec(imager.system() if hasattr(imager, "system") else imager)
    f = float
    target = {"size_m": f(scenario.target.size_m), "contrast": f(scenario.target.contrast)}
    atmosphere = {"extinction_per_km": f(scenario.atmosphere.extinction_per_km),
                  "sky_to_ground": f(scenario.atmosphere.sky_to_ground)}
    enhancement = {"mode": scenario.enhancement.mode,
                   "display_contrast": f(scenario.enhancement.display_contrast)}
    task = {"v50": f(scenario.task.v50), "ttpf": scenario.task.ttpf, "p_chance": 0.0,
            "mistakes": False}
    return spec, target, atmosphere, enhancement, task


def reference_objective(config, objective, task_override=None):
    """The objective computed by the numpy reference path (for gradient checks).

    A band-limited term (``band<=F``) raises ParameterError: the reference path's
    ``performance`` has no band-limit argument (its ``ReferenceSystem.ttp_h/ttp_v`` do).
    """
    from . import reference

    obj = parse_objective(objective)
    for t in obj.terms:
        if t.band is not None:
            raise ParameterError(f"reference objective: term {t.label()!r} has a band limit, "
                                 "which ttpjax.reference.performance does not take")
    sc = _build(_plain_config(config))
    spec, target, atm, enh, task = reference_inputs(sc)
    system = reference.ReferenceSystem(spec)
    total = 0.0
    for t in obj.terms:
        tk = task
        if t.task is not None:
            tt = _task(t, sc.task)
            tk = dict(task, v50=float(tt.v50))
        if t.kind == "probability":
            v = float(reference.performance(system, target, atm, enh, tk, [t.a])["probability"][0])
        elif t.kind == "range":
            v = reference.range_at_probability(system, target, atm, enh, tk, t.a)
        else:
            x, w = np.polynomial.legendre.leggauss(MEAN_NODES)
            r = 0.5 * (t.a + t.b) + 0.5 * (t.b - t.a) * x
            p = reference.performance(system, target, atm, enh, tk, r)["probability"]
            v = 0.5 * float(np.sum(w * p))
        total += t.weight * v
    return total


__all__ = [
    "BATCH_CHUNK",
    "GRADIENT_VMAP_WIDTH",
    "gradient_pass_width",
    "Constraint",
    "Coupling",
    "FreeParam",
    "HALF_SAMPLE",
    "Objective",
    "Penalty",
    "Problem",
    "Spec",
    "Term",
    "aperture_penalty",
    "array_config",
    "band_limits",
    "batch_map",
    "bound_constraint",
    "default_bounds",
    "detector_within_pitch",
    "fixed_aperture",
    "fixed_focal_length",
    "free_params",
    "get_value",
    "gradient",
    "in_gradient_passes",
    "max_aperture",
    "max_array_size",
    "min_field_of_view",
    "numeric_paths",
    "objective_value",
    "parse_objective",
    "param_limits",
    "parse_path",
    "plain_config",
    "reference_inputs",
    "reference_objective",
    "sensitivity",
    "sensitivity_table",
    "set_value",
    "tornado_plot",
]
