"""Design objectives: the grammar, the parsed terms and their values (all maximised).

Objectives (:func:`parse_objective`):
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
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from ..metric import TASK_PRESETS
from ..params import ParameterError
from ..performance import Task, as_system
from ..performance import evaluate as _evaluate
from ..performance import range_at_probability as _range_at_probability

__all__ = ["HALF_SAMPLE", "MEAN_NODES", "OBJECTIVE_KINDS", "TASK_ALIASES", "Objective", "Term",
           "band_limits", "objective_label", "objective_value", "parse_objective",
           "term_task", "term_value"]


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
    r"(?P<a>[-+]?[0-9.]+(?:[eE][-+]?\d+)?)\s*(?::\s*(?P<b>[-+]?[0-9.]+(?:[eE][-+]?\d+)?))?\s*"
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
        try:
            kind, a = m.group("kind"), float(m.group("a"))
            b = None if m.group("b") is None else float(m.group("b"))
            w = 1.0 if m.group("w") is None else float(m.group("w"))
        except ValueError:
            raise ParameterError(f"objective term {part.strip()!r}: its numbers do not parse "
                                 "(e.g. 'range@0.5', '2*probability@1.5')") from None
        if not all(math.isfinite(x) for x in (a, w, 0.0 if b is None else b)):
            raise ParameterError(f"objective term {part.strip()!r}: its numbers must be "
                                 "finite")
        if kind == "mean-probability":
            if b is None or not 0.0 < a < b:
                raise ParameterError(f"objective term {part.strip()!r}: mean-probability needs "
                                     "a range band R1:R2 km with 0 < R1 < R2")
        elif b is not None:
            raise ParameterError(f"objective term {part.strip()!r}: {kind} takes one argument")
        if kind == "range" and not 0.0 < a < 1.0:
            raise ParameterError(f"objective term {part.strip()!r}: range@p needs 0 < p < 1; "
                                 f"got p = {a:g}")
        if kind == "probability" and not a > 0.0:
            raise ParameterError(f"objective term {part.strip()!r}: probability@R needs "
                                 f"R > 0 km; got R = {a:g} km")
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


def term_task(term: Term, default: Task) -> Task:
    """The task of a term: its own (a preset or v50=<cycles>) or ``default``."""
    if term.task is None:
        return default
    if term.task.startswith("v50="):
        return Task(float(term.task[4:]), default.ttpf, 0.0, default.mistakes,
                    default.direction)
    return Task.preset(term.task, default.ttpf, default.mistakes, default.direction)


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
    system = as_system(imager)
    pitches = (system.sample_pitch_h_mrad, system.sample_pitch_v_mrad)
    if any(p is None for p in pitches):
        raise ParameterError(f"objective term {term.label()!r}: the {name} imager is not "
                             "sampled (no sample pitch), so it has no half-sample frequency; "
                             "give the band limit in cy/mrad (band<=F)")
    return tuple(0.5 / jnp.asarray(p, float) for p in pitches)


def term_value(scenario, term: Term, grid=None):
    """Value of one objective term for a built scenario (differentiable)."""
    task = term_task(term, scenario.task)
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


def objective_label(objective, unit="") -> str:
    """An axis label for an objective (text as :func:`parse_objective` takes it): "range at
    P = 0.5 (km)", "P at 2 km", "mean P over 1-3 km" for one plain term, else the text and
    ``unit``."""
    terms = parse_objective(objective).terms if objective else ()
    if len(terms) == 1 and terms[0].weight == 1.0 and terms[0].task is None:
        t = terms[0]
        band = "" if t.band is None else (
            f", band <= {t.band}" if isinstance(t.band, str) else f", band <= {t.band:g}")
        if t.kind == "range":
            return f"range at P = {t.a:g} (km{band})"
        if t.kind == "probability":
            return f"P at {t.a:g} km{band}"
        return f"mean P over {t.a:g}-{t.b:g} km{band}"
    return f"{objective} {unit}".strip()
