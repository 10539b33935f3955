"""Probability of task performance versus range, and range at a probability.

Pipeline (Sections 6.1, 8.5.3, 9.3.3): at each range R (km) the apparent contrast and
contrast-enhancement state give CTF_sys; the TTP metric in both directions gives
N_resolved = size sqrt(TTP_H TTP_V) / R (Eq 6.5/8.48/9.21; a task may take the horizontal
direction alone, ``Task.direction``), sampling artifacts reduce it
to N_sampled (Eq 7.5), and the TTPF gives P (Eqs 6.6-6.7). Everything that does not
depend on range is computed once per design.

An *imager* here is a :class:`~ttpjax.system.System` or any front end with a
``system()`` method; a front end whose system changes with range (e.g. the laser
range-gated imager, worked in eye space) sets ``range_dependent = True`` and provides
``system_at(range_km)``.
"""

from __future__ import annotations

import functools
import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._dispatch import flat_jit, flatten
from ._numerics import as_float, materialise, safe_sqrt
from .atmosphere import Atmosphere, ContrastEnhancement, TurbulentImager
from .ctf import log_ctf_sys, system_curves
from .grids import FrequencyGrid, default_grid
from .metric import (
    TASK_PRESETS,
    TTPF_VARIANTS,
    VARIANT_V50,
    add_chance,
    band_eval_batch,
    band_prep,
    remove_chance,
    ttpf,
    ttpf_cycles,
)
from .params import REASON_PROBABILITY, Param, check_fields, params_by_name
from .sampling import sampling_factor, system_srr
from .system import System, common_structure, specialise, with_structure
from .system import structure as system_structure

#: How a task combines the two directions' metrics into N_resolved and N_J: "geometric",
#: sqrt(H V) (Eq 6.10, every chapter of the report), or "horizontal", the horizontal metric
#: alone, as Appendix D computes it (Eq D.23 integrates the one CTF of Eq D.6, whose
#: perceptual filter is horizontal). No part of the report uses the vertical metric alone.
METRIC_DIRECTIONS = ("geometric", "horizontal")

#: Parameter tables of the scenario sections ``[target]`` and ``[task]``; :class:`Target`
#: and :class:`Task` check their concrete fields against them.
TARGET = (
    Param("size_m", "float", "m", "square root of the target area", low=0.0, low_open=True,
          high=1000.0),
    Param("contrast", "float", "", "zero-range contrast C_TGT0 (Eq 6.3)", low=0.0,
          low_open=True, high=10.0, optional=True),
    Param("delta_t_K", "float", "K", "thermal: zero-range target Delta T", low=0.0,
          low_open=True, high=1000.0, optional=True),
    Param("scene_contrast_temperature_K", "float", "K", "thermal: SCN_TMP", low=0.0,
          low_open=True, high=1000.0, optional=True),
)
TASK = (
    Param("preset", "str", "", "Table 6.2 task", choices=tuple(TASK_PRESETS), optional=True),
    Param("v50", "float", "cycles", "V50 with chance removed (instead of a preset)", low=0.0,
          low_open=True, high=1000.0, optional=True),
    Param("ttpf", "str", "", "TTPF variant", choices=TTPF_VARIANTS, default="default"),
    Param("p_chance", "float", "", "chance probability (preset sets it)", low=0.0, high=1.0,
          high_open=True, optional=True, reason=REASON_PROBABILITY),
    Param("mistakes", "bool", "", "apply the 0.1 mistake rate (Eq A-6)", default=False),
    Param("direction", "str", "", "metric direction: geometric sqrt(TTP_H TTP_V) (Eq 6.10) or "
          "horizontal TTP_H alone (Eq D.23)", choices=METRIC_DIRECTIONS,
          default="geometric"),
)
_TARGET_FIELDS = params_by_name(TARGET)
_TASK_FIELDS = params_by_name(TASK)


class Target(eqx.Module):
    """A target: size (m, square root of the viewed area) and zero-range contrast.

    contrast: C_TGT0 (Eq 6.3) for reflected light, or Delta T0/(2 SCN_TMP) for thermal
    imagers (Section 9.3; see :meth:`thermal`). Concrete values are checked against
    :data:`TARGET` (size in (0, 1000] m, contrast in (0, 10]); tracers pass.
    """

    size_m: jnp.ndarray = eqx.field(converter=as_float)
    contrast: jnp.ndarray = eqx.field(converter=as_float)

    def __check_init__(self):
        check_fields("Target", {"size_m": self.size_m, "contrast": self.contrast},
                     _TARGET_FIELDS)

    @classmethod
    def thermal(cls, size_m, delta_t_K, scene_contrast_temperature_K):
        """Thermal target: C_TGT0 = Delta T0 / (2 SCN_TMP) (Section 9.3); Delta T0 and
        SCN_TMP in K, each in (0, 1000]."""
        check_fields("Target.thermal", {"delta_t_K": delta_t_K,
                                        "scene_contrast_temperature_K":
                                            scene_contrast_temperature_K}, _TARGET_FIELDS)
        return cls(size_m, jnp.asarray(delta_t_K, float) / (2.0 * scene_contrast_temperature_K))


class Task(eqx.Module):
    """A task: V50 (cycles, chance removed), TTPF variant, chance and mistake corrections,
    and the metric direction.

    direction: how N_resolved and N_J combine the directions (:data:`METRIC_DIRECTIONS`):
    "geometric" sqrt(TTP_H TTP_V) (Eq 6.10, the default) or "horizontal" TTP_H alone
    (Appendix D, Eq D.23). Concrete values are checked against :data:`TASK` (V50 in
    (0, 1000] cycles, p_chance in [0, 1), ttpf one of the variants, mistakes a bool,
    direction one of the directions); tracers pass.
    """

    v50: jnp.ndarray = eqx.field(converter=as_float)
    ttpf: str = eqx.field(static=True, default="default")
    p_chance: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    mistakes: bool = eqx.field(static=True, default=False)
    direction: str = eqx.field(static=True, default="geometric")

    def __check_init__(self):
        check_fields("Task", {"v50": self.v50, "ttpf": self.ttpf, "p_chance": self.p_chance,
                              "mistakes": self.mistakes, "direction": self.direction},
                     _TASK_FIELDS)

    @classmethod
    def preset(cls, name, ttpf="default", mistakes=False, direction="geometric"):
        """A Table 6.2 task by name (see :data:`ttpjax.metric.TASK_PRESETS`)."""
        check_fields("Task", {"preset": name}, _TASK_FIELDS)
        row = TASK_PRESETS[name]
        return cls(row["v50"], ttpf, row["p_chance"], mistakes, direction)

    @classmethod
    def variant(cls, ttpf, p_chance=0.0, mistakes=False, direction="geometric"):
        """A task at the V50 (or N50) that a TTPF variant was fitted with."""
        return cls(VARIANT_V50[ttpf], ttpf, p_chance, mistakes, direction)


class Performance(eqx.Module):
    """Results over ranges (arrays with the shape of ``range_km``).

    ``ttp`` (cy/mrad) and ``n_johnson`` follow the task's direction (:func:`directional`);
    ``ttp_h`` and ``ttp_v`` are always both directions' metrics.
    """

    range_km: jnp.ndarray
    contrast: jnp.ndarray
    kappa: jnp.ndarray
    ttp_h: jnp.ndarray
    ttp_v: jnp.ndarray
    ttp: jnp.ndarray
    n_resolved: jnp.ndarray
    n_sampled: jnp.ndarray
    n_johnson: jnp.ndarray
    srr_h: jnp.ndarray
    srr_v: jnp.ndarray
    probability: jnp.ndarray  # model probability, chance removed
    probability_measured: jnp.ndarray  # with chance (and mistakes) put back, Eqs 6.12-6.13
    #: With ``evaluate(..., probabilities=p)``: the range (km) at which P falls to each p
    #: (:func:`range_at_probability`, shaped like p) and whether the bracket holds it.
    range_at_probability: jnp.ndarray | None = None
    bracketed: jnp.ndarray | None = None


def as_system(imager) -> System:
    """The core :class:`System` of an imager (a System, or a front end with ``system()``)."""
    if isinstance(imager, System):
        return imager
    if hasattr(imager, "system"):
        return imager.system()
    raise TypeError(f"{type(imager).__name__} is neither a System nor has a system() method")


def _design_terms(imager, range_km, grid, enhancement):
    """Curves, SRRs and prepared TTP bands: once per design, or per range for
    range-dependent front ends (see :func:`_prepared_bands`)."""
    if getattr(imager, "range_dependent", False):

        def one(r):
            sys = imager.system_at(r)
            return system_curves(sys, grid), system_srr(sys), None

        return jax.vmap(one)(range_km)
    sys = as_system(imager)
    curves = system_curves(sys, grid)
    return curves, system_srr(sys), _prepared_bands(curves, enhancement, grid)


def _prepared_bands(curves, enhancement, grid):
    """The band preparation of CTF_sys H and V (:func:`ttpjax.metric.band_prep`), when
    CTF_sys does not change with range (a range-independent System without contrast
    enhancement); None otherwise. Prepared once per design, only the contrast-dependent
    part of the TTP integral then runs per range."""
    if enhancement.mode != "none":
        return None
    lc_h = log_ctf_sys(curves.log_eye_h, curves.noise_h, curves.gain, curves.contrast_gain)
    lc_v = log_ctf_sys(curves.log_eye_v, curves.noise_v, curves.gain, curves.contrast_gain)
    return _band_prep(lc_h, lc_v, grid)


def _band_prep(lnctf_h, lnctf_v, grid):
    """Both curves' band preparations as one batch of 2 (one compiled instance)."""
    # materialised: every interval's stencil reads the curves, which are not recomputed
    return jax.vmap(lambda lc: band_prep(lc, grid))(materialise(jnp.stack([lnctf_h, lnctf_v])))


def _bands(preps, log_c, smag, grid, limits):
    """TTP and Johnson cutoff, H and V, at the levels log_c (scalar or one per range).

    A missing band limit of one direction is +inf there (no cut).
    """
    lim = None if limits[0] is None and limits[1] is None else jnp.stack(
        [jnp.asarray(jnp.inf if x is None else x, float) for x in limits])
    ttp, f_j = band_eval_batch(preps, log_c, smag, grid, lim)
    return ttp[0], f_j[0], ttp[1], f_j[1]


def directional(h, v, direction):
    """The metric of a task's direction from its horizontal and vertical parts (TTP in
    cy/mrad, or the Johnson cutoffs): sqrt(h v) for "geometric" (Eq 6.10), h for
    "horizontal" (Eq D.23). Any other direction is a ValueError."""
    if direction == "geometric":
        return safe_sqrt(h * v)
    if direction == "horizontal":
        return h
    raise ValueError(f"task direction {direction!r}: must be one of "
                     f"{', '.join(repr(d) for d in METRIC_DIRECTIONS)}")


def _task_cycles(task, n_sampled, n_johnson):
    """The cycles the task's TTPF takes: N_J for "johnson", N_sampled otherwise."""
    return n_johnson if task.ttpf == "johnson" else n_sampled


def _at_ranges(terms, target, task, range_km, atmosphere, enhancement, grid, limits):
    curves, srr, preps = terms
    c, kappa, noise_scale = enhancement.apply(
        target.contrast, atmosphere, range_km, curves.contrast_gain
    )
    log_c = jnp.log(c)
    if preps is not None:
        # CTF_sys does not change with range: all ranges' levels go to one band evaluation
        ttp_h, fj_h, ttp_v, fj_v = _bands(preps, log_c, curves.magnification, grid, limits)
    else:
        axis = 0 if curves.log_eye_h.ndim == 2 else None  # range-dependent front ends

        def one(log_eye_h, noise_h, log_eye_v, noise_v, gain, smag, lc, k, ns):
            lh = log_ctf_sys(log_eye_h, noise_h, gain, k, ns)
            lv = log_ctf_sys(log_eye_v, noise_v, gain, k, ns)
            return _bands(_band_prep(lh, lv, grid), lc, smag, grid, limits)

        ttp_h, fj_h, ttp_v, fj_v = jax.vmap(one, in_axes=(axis,) * 6 + (0, 0, 0))(
            curves.log_eye_h, curves.noise_h, curves.log_eye_v, curves.noise_v, curves.gain,
            curves.magnification, log_c, kappa, noise_scale,
        )
    ttp = directional(ttp_h, ttp_v, task.direction)
    n_res = target.size_m * ttp / range_km
    srr_h, srr_v = (jnp.broadcast_to(x, range_km.shape) for x in srr)
    n_samp = n_res * sampling_factor(srr_h, srr_v)
    n_j = target.size_m * directional(fj_h, fj_v, task.direction) / range_km
    p = ttpf(_task_cycles(task, n_samp, n_j), task.v50, task.ttpf)
    return Performance(
        range_km=range_km,
        contrast=c,
        kappa=kappa,
        ttp_h=ttp_h,
        ttp_v=ttp_v,
        ttp=ttp,
        n_resolved=n_res,
        n_sampled=n_samp,
        n_johnson=n_j,
        srr_h=srr_h,
        srr_v=srr_v,
        probability=p,
        probability_measured=add_chance(p, task.p_chance, task.mistakes),
    )


def arrayify(tree):
    """Turn Python float leaves into float64 arrays, so jit traces (not specialises) them
    (concrete arrays: see :func:`ttpjax._numerics.as_float`)."""
    return jax.tree.map(lambda x: as_float(x) if isinstance(x, float) else x, tree)


def _inline(*trees) -> bool:
    """Whether the call is already inside a JAX transformation (a leaf is a tracer).

    The model is then traced in line rather than through its own jit: the jit would turn
    every array leaf into an argument, while in line the values that are not traced stay
    concrete, so identity MTFs are skipped (``MTF.is_identity``) and XLA folds what does
    not depend on the traced values (sweeps close over every unswept number;
    ``benchmarks/bench_inline.py`` times a sweep both ways).
    """
    return any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves(trees))


#: Barten's CTF was fitted over 0.001-1000 fL (Section 3.4, Appendix E).
LUMINANCE_VALID_FL = (1e-3, 1e3)


class ModelValidityWarning(UserWarning):
    """An input lies outside the range the report's fits were made for."""


def _display_luminance(imager):
    for owner in (imager, getattr(imager, "display", None)):
        lum = getattr(owner, "luminance_fL", None)
        if lum is not None:
            return lum
    return None


def check_validity(imager):
    """Warn (ModelValidityWarning) when the display luminance is outside 0.001-1000 fL.

    Outside that range the eye model is extrapolated: results stay finite but are not
    supported by the report. Negative or zero luminance is an error.
    """
    lum = _display_luminance(imager)
    if lum is None or isinstance(lum, jax.core.Tracer):
        return
    arr = np.asarray(lum, float)
    if np.any(~np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ValueError(f"display luminance_fL={arr.tolist()!r}: must be finite and > 0 fL")
    lo, hi = LUMINANCE_VALID_FL
    if np.any(arr < lo) or np.any(arr > hi):
        warnings.warn(
            f"display luminance_fL={arr.tolist()!r} is outside the {lo:g}-{hi:g} fL range of "
            "the eye model (Barten CTF fit); results are extrapolated",
            ModelValidityWarning,
            stacklevel=3,
        )


#: The default range bracket of :func:`range_at_probability`, km.
R_MIN_KM, R_MAX_KM = 0.01, 100.0


def _check_probabilities(p):
    if not isinstance(p, jax.core.Tracer):
        q = np.asarray(p, float)
        if q.size == 0 or not np.all((q > 0.0) & (q < 1.0)):
            raise ValueError(f"probability p={q.tolist()!r}: every p must lie strictly "
                             "between 0 and 1")


def _check_ranges(range_km):
    if not isinstance(range_km, jax.core.Tracer):
        r = np.asarray(range_km, float)
        if r.size == 0 or not np.all(np.isfinite(r)) or np.any(r <= 0.0):
            raise ValueError(f"range_km={r.tolist()!r}: ranges must be finite and > 0 km")


@flat_jit
def _range_independent_terms(imager, grid, enhancement):
    """Curves, SRRs and prepared bands of a range-independent imager: one executable that
    evaluate and range_at_probability share (called eagerly, the second finds it
    compiled)."""
    return _design_terms(imager, None, grid, enhancement)


def range_independent_curves(imager, grid: FrequencyGrid | None = None,
                             enhancement: ContrastEnhancement | None = None):
    """The :class:`~ttpjax.ctf.Curves` of a range-independent imager (no turbulence), as an
    eager :func:`evaluate` computes them: from its specialised System, by the executable
    that evaluate and range_at_probability share.

    Args:
        imager: a System or a range-independent front end.
        grid: the frequency grid (default :func:`ttpjax.default_grid`).
        enhancement: default none (no contrast enhancement).
    """
    grid = grid if grid is not None else default_grid()
    enhancement = enhancement if enhancement is not None else ContrastEnhancement()
    system = _eager_imager(arrayify(imager), False)
    return _range_independent_terms(system, grid, enhancement)[0]


#: A front end's System, built in one compiled call (op by op it is ~5x slower).
_system_of = flat_jit(as_system)


def _eager_imager(imager, inline):
    """The imager an eager call compiles: a range-independent imager becomes its System,
    specialised on its concrete values (:func:`ttpjax.system.specialise`), so the compiled
    model leaves out the identity components and the peak searches that the values rule
    out, as the in-line trace does. The executable is shared by every design of the same
    specialised structure."""
    if isinstance(imager, TurbulentImager) and not inline \
            and not getattr(imager.imager, "range_dependent", False):
        # the turbulence MTF is appended per range to the imager's specialised System
        return eqx.tree_at(lambda t: t.imager, imager, _eager_imager(imager.imager, inline))
    if inline or getattr(imager, "range_dependent", False):
        return imager
    return specialise(imager if isinstance(imager, System) else _system_of(imager))


def with_common_structure(imagers, structure=None) -> list:
    """Range-independent front ends (or Systems) as their Systems, all with one structure:
    eager :func:`evaluate` and :func:`range_at_probability` then compile one model for all
    of them, where each design's own structure would need one each (a start design with a
    boost of gain 1 and its optimum with a boost of 3). The curves are those of each design.

    Args:
        imagers: front ends or Systems of one layout, with concrete values.
        structure: the structure to give them (:func:`ttpjax.system.structure`), one that
            keeps at least what each of theirs keeps, e.g. their design problem's
            (:func:`ttpjax.design.design_structure`), so that designs not yet known share
            the model; default (and where it does not fit their layout) the common
            structure of their own (:func:`ttpjax.system.common_structure`).

    Returns:
        The Systems; the imagers as given when one is range dependent or their layouts
        differ.
    """
    imagers = list(imagers)
    if any(getattr(i, "range_dependent", False) for i in imagers):
        return imagers
    systems = [i if isinstance(i, System) else _system_of(arrayify(i)) for i in imagers]
    try:
        common = common_structure([system_structure(s) for s in systems])
    except ValueError:
        return imagers
    if structure is not None:
        try:
            common = common_structure([common, structure])
        except ValueError:  # a structure of another layout: theirs in common
            pass
    return [with_structure(s, common) for s in systems]


def _model(imager, target, task, x, atmosphere, enhancement, grid, limits):
    """What evaluate and range_at_probability hand to the model (``x``: the ranges or p,
    only to tell whether the call is traced): whether it is traced in line, and
    (imager, terms, target, task, atmosphere, enhancement, grid, limits), with the
    defaults filled in, the imager seen through the atmosphere's turbulence (if any:
    :meth:`ttpjax.atmosphere.Atmosphere.turbulent`) and, for an eager call, the specialised
    System (:func:`_eager_imager`) and its precomputed terms."""
    imager = arrayify(imager)
    grid = grid if grid is not None else default_grid()
    atmosphere = atmosphere if atmosphere is not None else Atmosphere()
    imager = atmosphere.turbulent(imager)  # range dependent with turbulence
    enhancement = enhancement if enhancement is not None else ContrastEnhancement()
    inline = _inline(imager, target, task, x, atmosphere, enhancement, limits)
    imager = _eager_imager(imager, inline)
    terms = _terms(imager, grid, enhancement, inline)
    return inline, (imager, terms, arrayify(target), arrayify(task), atmosphere, enhancement,
                    grid, limits)


def _terms(imager, grid, enhancement, inline):
    """Precomputed design terms, or None for a range-dependent front end."""
    if getattr(imager, "range_dependent", False):
        return None
    if inline:
        return _design_terms(imager, None, grid, enhancement)
    return _range_independent_terms(imager, grid, enhancement)


def _evaluate_inline(imager, terms, target, task, range_km, atmosphere, enhancement, grid,
                     limits):
    range_km = jnp.atleast_1d(jnp.asarray(range_km, float))
    terms = _design_terms(imager, range_km, grid, enhancement) if terms is None else terms
    return _at_ranges(terms, target, task, range_km, atmosphere, enhancement, grid, limits)


@flat_jit
def _evaluate_compiled(model, range_km):
    """:func:`_evaluate_inline` of ``model`` (its arguments but the ranges) at ``range_km``:
    one executable per structure and number of ranges. The ranges are the last array leaf,
    so that an eager range search flattens the model once and replaces them each round."""
    return _evaluate_inline(*model[:4], range_km, *model[4:])


def evaluate(
    imager,
    target: Target,
    task: Task,
    range_km,
    *,
    atmosphere: Atmosphere | None = None,
    enhancement: ContrastEnhancement | None = None,
    grid: FrequencyGrid | None = None,
    band_limit_h=None,
    band_limit_v=None,
    probabilities=None,
) -> Performance:
    """Everything about task performance at each range (km): contrast, TTP, N, SRR, P.

    ``band_limit_h/v`` (cy/mrad) optionally cut the TTP bands (e.g. at the half-sample
    frequency, Appendix A). ``probabilities`` (a p or an array of them, each in (0, 1)):
    also the range at which P (chance removed) falls to each, by
    :func:`range_at_probability` on the same prepared model (its default 0.01-100 km
    bracket; in line, its scan is evaluated with ``range_km`` in one evaluation of the
    model). Called eagerly it is compiled once per structure of the specialised System
    (:func:`ttpjax.system.specialise`) and number of ranges (padded to a multiple of 32);
    inside a transformation it is traced in line; vmap-able over designs.
    """
    _check_ranges(range_km)
    if probabilities is not None:
        _check_probabilities(probabilities)
    check_validity(imager)
    inline, model = _model(imager, target, task, (range_km, probabilities), atmosphere,
                           enhancement, grid, (band_limit_h, band_limit_v))
    imager, terms, target, task, atmosphere, enhancement, grid, limits = model
    range_km = as_float(range_km)
    p = None if probabilities is None else as_float(probabilities)
    search = (*model[:4], p, *model[4:], R_MIN_KM, R_MAX_KM, False)
    if inline and probabilities is not None:  # the search's scan and these ranges at once
        perf, at_scan = _evaluate_with_scan(model, range_km, _scan_bounds(R_MIN_KM, R_MAX_KM))
        r, ok = _range_at_inline(*search, at_scan)
    else:
        perf = (_evaluate_inline if inline else _evaluate_eager)(
            imager, terms, target, task, range_km, atmosphere, enhancement, grid, limits)
        if probabilities is None:
            return perf
        r, ok = _range_at_eager(*search)
    return eqx.tree_at(lambda q: (q.range_at_probability, q.bracketed), perf, (r, ok),
                       is_leaf=lambda x: x is None)


def _evaluate_with_scan(model, range_km, bounds):
    """An in-line evaluate at ``range_km`` and ln N at the range search's scan points
    (:func:`_scan_points`), from one evaluation of the model at both (the scan's without
    gradient: it only brackets the roots)."""
    imager, terms, target, task, atmosphere, enhancement, grid, limits = model
    shape = jnp.shape(jnp.atleast_1d(range_km))
    r = jnp.reshape(jnp.asarray(range_km, float), (-1,))
    both = jnp.concatenate([r, jnp.exp(_scan_points(jnp, bounds))])
    perf = _evaluate_inline(imager, terms, target, task, both, atmosphere, enhancement, grid,
                            limits)
    mine = jax.tree.map(lambda y: y[:r.size].reshape(shape) if y.ndim else y, perf)
    return mine, jax.lax.stop_gradient(_log_cycles(jnp, perf, task)[r.size:])


def _evaluate_eager(imager, terms, target, task, range_km, atmosphere, enhancement, grid,
                    limits):
    """An eager evaluate: 1-D ranges are padded to a multiple of :data:`RANGE_SCAN` (the
    last one repeated; every range is evaluated on its own), so that calls of up to 32
    ranges and the scans of an eager range_at_probability share one executable; the
    padding is cut off."""
    model = (imager, terms, target, task, atmosphere, enhancement, grid, limits)
    r = np.atleast_1d(np.asarray(range_km))
    if r.ndim != 1:
        return _evaluate_compiled(model, range_km)
    n = r.size
    m = -(-n // RANGE_SCAN) * RANGE_SCAN
    perf = _evaluate_compiled(model, jnp.asarray(np.pad(r, (0, m - n), "edge")))
    return perf if m == n else _first_ranges(perf, n)


@functools.partial(jax.jit, static_argnums=1)
def _first_ranges(perf, n):
    """The first n ranges of every per-range output (one compiled call, not one per field)."""
    m = perf.range_km.shape[0]
    return jax.tree.map(lambda y: y[:n] if y.shape[:1] == (m,) else y, perf)


def probability(imager, target, task, range_km, **kwargs):
    """Model probability of task performance at each range (chance removed, Eq 6.6)."""
    return evaluate(imager, target, task, range_km, **kwargs).probability


#: R(P = p): P is the TTPF of the cycles on target N(R) (N_J for a Johnson TTPF), rising
#: in N, so P(R) = p where ln N(R) = ln N_p, N_p = TTPF^-1(p) (:func:`ttpf_cycles`; p with
#: chance removed first for a measured p). That residual, ln N(R) - ln N_p = ln(size TTP
#: SF) - ln R - ln N_p (Eqs 6.5, 7.5), is close to linear in ln R: TTP changes with R only
#: through the apparent contrast, while P(R) - p bends through the TTPF's S-shape. One scan
#: of RANGE_SCAN log-spaced ranges over [r_min, r_max], shared by every p, brackets each
#: p's first crossing (a bracket 0.3 wide in ln R for the default 1e4 span); then
#: Anderson-Bjorck steps (regula falsi that scales down the residual of an end kept twice,
#: so both ends move; superlinear, never leaves the bracket) solve for ln R until every p
#: is converged (see :func:`_bracket_step`) or ROOT_MAX_STEPS steps are taken. Where the
#: apparent contrast does not change with range (no extinction) the residual is linear and
#: the first step lands on the root; on the embedded scenarios with extinction 4 or 5 steps
#: reach it to 1 ulp; a design whose N(R) bends sharply inside the bracket takes more, and
#: on a discontinuous N(R) (a Johnson cutoff jumping between valleys) the bracket closes in
#: on the jump. Each step evaluates the model at one range per p; all probabilities share
#: every evaluation.
RANGE_SCAN = 32
ROOT_MAX_STEPS = 48
ROOT_TOL = 1e-14  # |ln N - ln N_p| at the last step (relative, in N)
ROOT_X_TOL = 1e-13  # or the bracket's width in ln R
#: N below this is taken as this (no band at all: ln N finite); and ln N_p for a p that
#: no range reaches (a measured p at or above the ceiling, or at or below chance).
CYCLES_FLOOR = 1e-300
UNREACHED_LOG_CYCLES = 1e3


def _at_log_ranges(model, x, *, grid):
    """The Performance at R = e^x, x of any shape (flattened: one evaluation for all of
    them); model = (imager, terms, target, task, atmosphere, enhancement, band limits),
    terms None for range-dependent front ends. The band limits may be traced (a free
    pitch's half-sample frequency), so they are differentiated like the rest of the
    model."""
    imager, terms, target, task, atmosphere, enhancement, limits = model
    r = jnp.exp(jnp.reshape(x, (-1,)))
    terms = _design_terms(imager, r, grid, enhancement) if terms is None else terms
    return _at_ranges(terms, target, task, r, atmosphere, enhancement, grid, limits)


def _residual(model, p, x, *, grid, measured):
    """P(e^x) - p at any shape of x (p broadcasts against x): the residual whose implicit
    derivative :func:`_log_range_root_jvp` takes."""
    perf = _at_log_ranges(model, x, grid=grid)
    out = perf.probability_measured if measured else perf.probability
    return out.reshape(jnp.shape(x)) - p


def _log_cycles(xp, perf, task):
    """ln N of a Performance, the cycles its task's TTPF takes (:func:`_task_cycles`),
    floored at CYCLES_FLOOR. ``xp``: the array namespace."""
    return xp.log(xp.maximum(_task_cycles(task, perf.n_sampled, perf.n_johnson), CYCLES_FLOOR))


def _log_cycles_at(model, x, *, grid):
    """ln N at R = e^x, shaped like x (see :func:`_at_log_ranges`)."""
    return _log_cycles(jnp, _at_log_ranges(model, x, grid=grid), model[3]).reshape(jnp.shape(x))


def _target_log_cycles(xp, task, p, measured):
    """ln N_p for each probability p (the search's target, :data:`RANGE_SCAN`): the cycles
    at which the task's TTPF gives p, chance removed first when p is ``measured`` (Eq 6.11);
    -UNREACHED_LOG_CYCLES where that leaves p <= 0 (every range reaches it) and
    +UNREACHED_LOG_CYCLES where it leaves p >= 1 (none does)."""
    v50 = xp.asarray(task.v50)
    q = remove_chance(p, xp.asarray(task.p_chance), task.mistakes) if measured else p
    ok = (q > 0.0) & (q < 1.0)
    n = ttpf_cycles(xp.where(ok, q, 0.5), v50, task.ttpf, xp=xp)
    return xp.where(ok, xp.log(n), xp.where(q <= 0.0, -1.0, 1.0) * UNREACHED_LOG_CYCLES)


def _scan_bounds(r_min, r_max):
    """The search's bracket in ln R from its ranges (km)."""
    return float(np.log(r_min)), float(np.log(r_max))


def _scan_points(xp, bounds):
    """The shared scan's RANGE_SCAN points in ln R, evenly over ``bounds``."""
    return xp.linspace(bounds[0], bounds[1], RANGE_SCAN)


def _scan_start(xp, target, bounds, at_scan):
    """The shared scan: for each of the [k] targets (ln N_p), the bracket [lo, hi] around its
    first crossing with the residuals there, and the residuals at r_min and r_max (whether
    it is bracketed at all), none converged yet; the carry of :func:`_bracket_step`.
    ``at_scan``: ln N at the scan points (:func:`_scan_points`)."""
    xs = _scan_points(xp, bounds)
    d = at_scan[None, :] - target[:, None]
    k = xp.clip(xp.argmax(d < 0.0, axis=1), 1, RANGE_SCAN - 1)
    return xs[k - 1], xs[k], xp.take_along_axis(d, k[:, None] - 1, axis=1)[:, 0], \
        xp.take_along_axis(d, k[:, None], axis=1)[:, 0], xp.zeros_like(d[:, 0]), d[:, 0], \
        d[:, -1], xp.zeros_like(d[:, 0], dtype=bool)


def _chord(xp, lo, hi, d_lo, d_hi):
    """The root of the chord through (lo, d_lo), (hi, d_hi), clipped to [lo, hi]."""
    x = lo + (hi - lo) * d_lo / xp.where(d_lo != d_hi, d_lo - d_hi, 1.0)
    return xp.clip(x, lo, hi)


def _bracket_step(xp, target, residual_at, carry):
    """One Anderson-Bjorck step for every target (ln N_p): evaluate at the chord's root and
    keep the sign change; when the new point replaces the previous one (the same end moves
    twice in a row), the residual of the end kept is scaled by m = 1 - d_new/d_replaced
    (0.5 where m <= 0: the Illinois factor), so both ends converge. ``side`` remembers
    which end was kept last: -1 lo, +1 hi, 0 neither. A residual of exactly 0 moves lo
    onto the root. A target already converged (``done``) keeps its bracket; one is
    converged when |ln N - ln N_p| <= ROOT_TOL at the new point or its bracket is narrower
    than ROOT_X_TOL in ln R. ``residual_at``: ln N at ln R."""
    lo, hi, d_lo, d_hi, side, first_lo, first_hi, done = carry
    x = _chord(xp, lo, hi, d_lo, d_hi)
    d = residual_at(x) - target
    new_hi = d < 0.0  # the root lies below x
    replaced = xp.where(new_hi, d_hi, d_lo)
    m = 1.0 - d / xp.where(replaced != 0.0, replaced, 1.0)
    m = xp.where(m > 0.0, m, 0.5)
    d_lo = xp.where(new_hi & (side < 0), m * d_lo, d_lo)  # lo kept twice
    d_hi = xp.where(~new_hi & (side > 0), m * d_hi, d_hi)  # hi kept twice
    lo, d_lo = xp.where(new_hi, lo, x), xp.where(new_hi, d_lo, d)
    hi, d_hi = xp.where(new_hi, x, hi), xp.where(new_hi, d, d_hi)
    side = xp.where(new_hi, -1.0, 1.0)
    new = tuple(xp.where(done, old, n) for old, n in zip(carry, (lo, hi, d_lo, d_hi, side)))
    done = done | (xp.abs(d) <= ROOT_TOL) | (new[1] - new[0] <= ROOT_X_TOL)
    return (*new, first_lo, first_hi, done)


def _scan_root(xp, carry, bounds):
    """ln R from the last bracket by a chord, or outside ``bounds`` by 1 when p is not
    bracketed there: below when P < p already at r_min, above when P > p at r_max."""
    lo, hi, d_lo, d_hi, _, first_lo, first_hi, _ = carry
    x_lo, x_hi = bounds
    bracketed = (first_hi < 0.0) & (first_lo >= 0.0)
    outside = xp.where(first_lo < 0.0, x_lo - 1.0, x_hi + 1.0)
    return xp.where(bracketed, _chord(xp, lo, hi, d_lo, d_hi), outside)


@eqx.filter_custom_jvp
def _log_range_root(model, p, at_scan, *, grid, bounds, measured):
    """ln R where P(R) = p for each of the [k] probabilities p: the shared scan (``at_scan``,
    ln N at its points), then Anderson-Bjorck steps on ln N(R) - ln N_p (see
    :data:`RANGE_SCAN`)."""
    target = _target_log_cycles(jnp, model[3], p, measured)

    def residual_at(xs):
        return _log_cycles_at(model, xs, grid=grid)

    def more(loop):
        step, carry = loop
        return (step < ROOT_MAX_STEPS) & ~jnp.all(carry[-1])

    _, carry = jax.lax.while_loop(
        more, lambda loop: (loop[0] + 1, _bracket_step(jnp, target, residual_at, loop[1])),
        (0, _scan_start(jnp, target, bounds, at_scan)))
    return _scan_root(jnp, carry, bounds)


@_log_range_root.def_jvp
def _log_range_root_jvp(primals, tangents, *, grid, bounds, measured):
    """Implicit function theorem: dx = -(dF/dtheta . dtheta) / (dF/dx) at each root; 0 where
    p is not bracketed (the end is returned, whatever the design). The scan only brackets
    the roots: its tangent is not used.

    Both derivatives come from one linearisation of the residual at the root, so its
    derivative pieces (the TTP bands' cut intervals) are built once, not once per JVP."""
    x = _log_range_root(*primals, grid=grid, bounds=bounds, measured=measured)
    primals, tangents = primals[:2], tangents[:2]
    inside = (x >= bounds[0]) & (x <= bounds[1])
    xc = jnp.clip(x, *bounds)
    dyn, static = eqx.partition(primals, eqx.is_inexact_array)

    def residual(d, y):
        return _residual(*eqx.combine(d, static), y, grid=grid, measured=measured)

    _, linear = jax.linearize(residual, dyn, xc)
    # the tangents with their symbolic zeros (None) made explicit, in dyn's structure
    d_dyn = jax.tree.map(lambda d, t: None if d is None else jnp.zeros_like(d) if t is None
                         else t, dyn, tangents, is_leaf=lambda v: v is None)
    d_f = linear(d_dyn, jnp.zeros_like(xc))
    f_x = linear(jax.tree.map(jnp.zeros_like, dyn), jnp.ones_like(xc))
    ok = inside & (f_x != 0.0)
    return x, jnp.where(ok, -d_f / jnp.where(ok, f_x, 1.0), 0.0)


def _range_at_inline(imager, terms, target, task, p, atmosphere, enhancement, grid, limits,
                     r_min, r_max, measured, at_scan=None):
    """An in-line range_at_probability; ``at_scan``: ln N at the scan points, if the caller
    has evaluated it (:func:`_evaluate_with_scan`)."""
    # range-independent curves and SRRs (terms) are computed once, not in every round
    bounds = _scan_bounds(r_min, r_max)
    model = (imager, terms, target, task, atmosphere, enhancement, limits)
    if at_scan is None:
        at_scan = jax.lax.stop_gradient(_log_cycles_at(model, _scan_points(jnp, bounds),
                                                       grid=grid))
    x = _log_range_root(model, jnp.reshape(p, (-1,)), at_scan, grid=grid, bounds=bounds,
                        measured=measured)
    bracketed = (x >= bounds[0]) & (x <= bounds[1])
    return (jnp.exp(jnp.clip(x, *bounds)).reshape(jnp.shape(p)),
            bracketed.reshape(jnp.shape(p)))


def _range_at_eager(imager, terms, target, task, p, atmosphere, enhancement, grid, limits,
                    r_min, r_max, measured):
    """An eager range_at_probability: the same scan and steps run on the host, each one call
    of the compiled evaluation at RANGE_SCAN ranges (the executable that an eager evaluate
    of up to 32 ranges uses: no second model is compiled)."""
    bounds = _scan_bounds(r_min, r_max)
    shape = np.shape(p)
    p = np.reshape(np.asarray(p, float), (-1,))
    key, arrays = flatten(((imager, terms, target, task, atmosphere, enhancement, grid, limits),
                           np.ones(RANGE_SCAN)))

    def residual_at(xs):  # the ranges are the last array leaf (see _evaluate_compiled)
        x = np.reshape(xs, (-1,))
        out = np.empty(x.shape)
        for i in range(0, x.size, RANGE_SCAN):
            part = x[i:i + RANGE_SCAN]
            r = np.exp(np.pad(part, (0, RANGE_SCAN - part.size), "edge"))
            perf = _evaluate_compiled.flat(key, [*arrays[:-1], r])
            out[i:i + part.size] = _log_cycles(np, perf, task)[:part.size]
        return out.reshape(np.shape(xs))

    target = _target_log_cycles(np, task, p, measured)
    carry = _scan_start(np, target, bounds, residual_at(_scan_points(np, bounds)))
    for _ in range(ROOT_MAX_STEPS):
        if np.all(carry[-1]):
            break
        carry = _bracket_step(np, target, residual_at, carry)
    x = _scan_root(np, carry, bounds)
    return (jnp.asarray(np.exp(np.clip(x, *bounds)).reshape(shape)),
            jnp.asarray(((bounds[0] <= x) & (x <= bounds[1])).reshape(shape)))


def range_at_probability(
    imager,
    target: Target,
    task: Task,
    p,
    *,
    atmosphere: Atmosphere | None = None,
    enhancement: ContrastEnhancement | None = None,
    grid: FrequencyGrid | None = None,
    band_limit_h=None,
    band_limit_v=None,
    r_min_km=R_MIN_KM,
    r_max_km=R_MAX_KM,
    measured=False,
):
    """Range (km) at which the probability equals p, and whether [r_min, r_max] brackets it.

    ``p`` is a probability or an array of them (any shape; the ranges and flags have its
    shape); all are solved together, sharing every evaluation of the model. Over designs,
    vmap it. P(R) falls monotonically with range; its crossing of p, where the cycles on
    target reach the TTPF's N_p, is bracketed on one log scan of [r_min, r_max] and refined
    by Anderson-Bjorck steps on ln N(R) - ln N_p (:data:`RANGE_SCAN`). Its derivative with
    respect to any design leaf comes from the implicit function theorem (a custom JVP), not
    from unrolling.
    When p is not reached inside the bracket the nearer end is returned with
    ``bracketed = False``. ``measured=True`` solves for the probability with chance (and
    mistakes) put back.
    """
    _check_probabilities(p)
    if not (0.0 < r_min_km < r_max_km):
        raise ValueError(f"range bracket [{r_min_km}, {r_max_km}] km: need 0 < r_min < r_max")
    inline, (imager, terms, target, task, atmosphere, enhancement, grid, limits) = _model(
        imager, target, task, p, atmosphere, enhancement, grid, (band_limit_h, band_limit_v))
    return (_range_at_inline if inline else _range_at_eager)(
        imager, terms, target, task, as_float(p), atmosphere, enhancement, grid, limits,
        float(r_min_km), float(r_max_km), bool(measured))
