"""Probability of task performance versus range, and range at a probability.

Pipeline (Sections 6.1, 8.5.3, 9.3.3): at each range R (km) the apparent contrast and
contrast-enhancement state give CTF_sys; the TTP metric in both directions gives
N_resolved = size sqrt(TTP_H TTP_V) / R (Eq 6.5/8.48/9.21), sampling artifacts reduce it
to N_sampled (Eq 7.5), and the TTPF gives P (Eqs 6.6-6.7). Everything that does not
depend on range is computed once per design.

An *imager* here is a :class:`~ttpjax.system.System` or any front end with a
``system()`` method; a front end whose system changes with range (e.g. the laser
range-gated imager, worked in eye space) sets ``range_dependent = True`` and provides
``system_at(range_km)``.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._dispatch import flat_jit, flatten
from ._numerics import as_float, materialise, safe_sqrt
from .atmosphere import Atmosphere, ContrastEnhancement
from .ctf import log_ctf_sys, system_curves
from .grids import FrequencyGrid, default_grid
from .metric import (
    TASK_PRESETS,
    TTPF_VARIANTS,
    VARIANT_V50,
    add_chance,
    band_eval,
    band_prep,
    ttpf,
)
from .sampling import sampling_factor, system_srr
from .system import System, specialise


class Target(eqx.Module):
    """A target: size (m, square root of the viewed area) and zero-range contrast.

    contrast: C_TGT0 (Eq 6.3) for reflected light, or Delta T0/(2 SCN_TMP) for thermal
    imagers (Section 9.3; see :meth:`thermal`).
    """

    size_m: jnp.ndarray = eqx.field(converter=as_float)
    contrast: jnp.ndarray = eqx.field(converter=as_float)

    @classmethod
    def thermal(cls, size_m, delta_t_K, scene_contrast_temperature_K):
        """Thermal target: C_TGT0 = Delta T0 / (2 SCN_TMP) (Section 9.3)."""
        return cls(size_m, jnp.asarray(delta_t_K, float) / (2.0 * scene_contrast_temperature_K))


class Task(eqx.Module):
    """A task: V50 (cycles, chance removed), TTPF variant, chance and mistake corrections."""

    v50: jnp.ndarray = eqx.field(converter=as_float)
    ttpf: str = eqx.field(static=True, default="default")
    p_chance: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    mistakes: bool = eqx.field(static=True, default=False)

    def __check_init__(self):
        if self.ttpf not in TTPF_VARIANTS:
            raise ValueError(f"task ttpf={self.ttpf!r}: use one of {', '.join(TTPF_VARIANTS)}")

    @classmethod
    def preset(cls, name, ttpf="default", mistakes=False):
        """A Table 6.2 task by name (see :data:`ttpjax.metric.TASK_PRESETS`)."""
        if name not in TASK_PRESETS:
            raise ValueError(f"task preset={name!r}: use one of {', '.join(TASK_PRESETS)}")
        row = TASK_PRESETS[name]
        return cls(row["v50"], ttpf, row["p_chance"], mistakes)

    @classmethod
    def variant(cls, ttpf, p_chance=0.0, mistakes=False):
        """A task at the V50 (or N50) that a TTPF variant was fitted with."""
        return cls(VARIANT_V50[ttpf], ttpf, p_chance, mistakes)


class Performance(eqx.Module):
    """Results over ranges (arrays with the shape of ``range_km``)."""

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


def as_system(imager) -> System:
    """The core :class:`System` of an imager (a System, or a front end with ``system()``)."""
    if isinstance(imager, System):
        return imager
    if hasattr(imager, "system"):
        return imager.system()
    raise TypeError(f"{type(imager).__name__} is neither a System nor has a system() method")


def _design_terms(imager, range_km, grid):
    """Curves and SRRs: once per design, or per range for range-dependent front ends."""
    if getattr(imager, "range_dependent", False):

        def one(r):
            sys = imager.system_at(r)
            return system_curves(sys, grid), system_srr(sys)

        return jax.vmap(one)(range_km)
    sys = as_system(imager)
    return system_curves(sys, grid), system_srr(sys)


def _bands(lnctf_h, lnctf_v, log_c, smag, grid, limits):
    """TTP and Johnson cutoff, H and V, at the levels log_c (scalar or one per range).

    The two curves go through one band evaluation (a batch of 2): one compiled instance
    instead of two. A missing band limit of one direction is +inf there (no cut).
    """
    # materialised: every interval's stencil reads the curves, which are not recomputed
    preps = jax.vmap(lambda lc: band_prep(lc, grid))(materialise(jnp.stack([lnctf_h, lnctf_v])))
    if limits[0] is None and limits[1] is None:
        ttp, f_j = jax.vmap(lambda p: band_eval(p, log_c, smag, grid))(preps)
    else:
        lim = jnp.stack([jnp.asarray(jnp.inf if x is None else x, float) for x in limits])
        ttp, f_j = jax.vmap(lambda p, x: band_eval(p, log_c, smag, grid, x))(preps, lim)
    return ttp[0], f_j[0], ttp[1], f_j[1]


def _at_ranges(curves, srr, target, task, range_km, atmosphere, enhancement, grid, limits):
    c, kappa, noise_scale = enhancement.apply(
        target.contrast, atmosphere, range_km, curves.contrast_gain
    )
    log_c = jnp.log(c)
    per_range = curves.log_eye_h.ndim == 2  # range-dependent front ends
    if not per_range and enhancement.mode == "none":
        # CTF_sys does not change with range: prepare each curve once, then only the
        # contrast-dependent part runs per range.
        lc_h = log_ctf_sys(curves.log_eye_h, curves.noise_h, curves.gain, curves.contrast_gain)
        lc_v = log_ctf_sys(curves.log_eye_v, curves.noise_v, curves.gain, curves.contrast_gain)
        # all ranges' levels go to one band evaluation
        ttp_h, fj_h, ttp_v, fj_v = _bands(lc_h, lc_v, log_c, curves.magnification, grid,
                                          limits)
    else:
        axis = 0 if per_range else None

        def one(log_eye_h, noise_h, log_eye_v, noise_v, gain, smag, lc, k, ns):
            lh = log_ctf_sys(log_eye_h, noise_h, gain, k, ns)
            lv = log_ctf_sys(log_eye_v, noise_v, gain, k, ns)
            return _bands(lh, lv, lc, smag, grid, limits)

        ttp_h, fj_h, ttp_v, fj_v = jax.vmap(one, in_axes=(axis,) * 6 + (0, 0, 0))(
            curves.log_eye_h, curves.noise_h, curves.log_eye_v, curves.noise_v, curves.gain,
            curves.magnification, log_c, kappa, noise_scale,
        )
    ttp = safe_sqrt(ttp_h * ttp_v)
    n_res = target.size_m * ttp / range_km
    srr_h, srr_v = (jnp.broadcast_to(x, range_km.shape) for x in srr)
    n_samp = n_res * sampling_factor(srr_h, srr_v)
    n_j = target.size_m * safe_sqrt(fj_h * fj_v) / range_km
    p = ttpf(n_j if task.ttpf == "johnson" else n_samp, task.v50, task.ttpf)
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
    not depend on the traced values (sweeps close over every unswept number).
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
    import warnings

    import numpy as np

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


def _check_ranges(range_km):
    if not isinstance(range_km, jax.core.Tracer):
        import numpy as np

        r = np.asarray(range_km, float)
        if r.size == 0 or not np.all(np.isfinite(r)) or np.any(r <= 0.0):
            raise ValueError(f"range_km={r.tolist()!r}: ranges must be finite and > 0 km")


@flat_jit
def _range_independent_terms(imager, grid):
    """Curves and SRRs of a range-independent imager: one executable that evaluate and
    range_at_probability share (called eagerly, the second finds it compiled)."""
    return _design_terms(imager, None, grid)


#: A front end's System, built in one compiled call (op by op it is ~5x slower).
_system_of = flat_jit(as_system)


def _eager_imager(imager, inline):
    """The imager an eager call compiles: a range-independent imager becomes its System,
    specialised on its concrete values (:func:`ttpjax.system.specialise`), so the compiled
    model leaves out the identity components and the peak searches that the values rule
    out, as the in-line trace does. The executable is shared by every design of the same
    specialised structure."""
    if inline or getattr(imager, "range_dependent", False):
        return imager
    return specialise(imager if isinstance(imager, System) else _system_of(imager))


def _model(imager, target, task, x, atmosphere, enhancement, grid, limits):
    """What evaluate and range_at_probability hand to the model (``x``: the ranges or p,
    only to tell whether the call is traced): whether it is traced in line, and
    (imager, terms, target, task, atmosphere, enhancement, grid, limits), with the
    defaults filled in and, for an eager call, the specialised System
    (:func:`_eager_imager`) and its precomputed terms."""
    imager = arrayify(imager)
    grid = grid if grid is not None else default_grid()
    atmosphere = atmosphere if atmosphere is not None else Atmosphere()
    enhancement = enhancement if enhancement is not None else ContrastEnhancement()
    inline = _inline(imager, target, task, x, atmosphere, enhancement, limits)
    imager = _eager_imager(imager, inline)
    return inline, (imager, _terms(imager, grid, inline), arrayify(target), arrayify(task),
                    atmosphere, enhancement, grid, limits)


def _terms(imager, grid, inline):
    """Precomputed design terms, or None for a range-dependent front end."""
    if getattr(imager, "range_dependent", False):
        return None
    return _design_terms(imager, None, grid) if inline else _range_independent_terms(imager, grid)


def _evaluate_inline(imager, terms, target, task, range_km, atmosphere, enhancement, grid,
                     limits):
    range_km = jnp.atleast_1d(jnp.asarray(range_km, float))
    curves, srr = _design_terms(imager, range_km, grid) if terms is None else terms
    return _at_ranges(curves, srr, target, task, range_km, atmosphere, enhancement, grid, limits)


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
) -> Performance:
    """Everything about task performance at each range (km): contrast, TTP, N, SRR, P.

    ``band_limit_h/v`` (cy/mrad) optionally cut the TTP bands (e.g. at the half-sample
    frequency, Appendix A). Called eagerly it is compiled once per structure of the
    specialised System (:func:`ttpjax.system.specialise`) and number of ranges (padded to
    a multiple of 32); inside a transformation it is traced in line; vmap-able over
    designs.
    """
    _check_ranges(range_km)
    check_validity(imager)
    inline, (imager, terms, target, task, atmosphere, enhancement, grid, limits) = _model(
        imager, target, task, range_km, atmosphere, enhancement, grid,
        (band_limit_h, band_limit_v))
    return (_evaluate_inline if inline else _evaluate_eager)(
        imager, terms, target, task, as_float(range_km), atmosphere, enhancement, grid, limits)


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


#: R(P = p) by rounds of RANGE_SCAN log-spaced ranges: the first spans [r_min, r_max], each
#: next one the sub-interval holding the first crossing (31x narrower), and after
#: RANGE_ROUNDS rounds a chord finishes it. ln(r_max/r_min) = ln(1e4) leaves a bracket of
#: 1e-8 in ln R, so the chord's error is ~1e-17. Every round evaluates P at all its ranges
#: in one call, so the search compiles one evaluation (the bisection it replaces compiled a
#: second, one-range one for its steps).
RANGE_SCAN = 32
RANGE_ROUNDS = 6


def _residual(model, p, x, *, grid, measured):
    """P(e^x) - p at any shape of x (one evaluation for all of them); model = (imager,
    terms, target, task, atmosphere, enhancement, band limits), terms None for
    range-dependent front ends. The band limits may be traced (a free pitch's half-sample
    frequency), so they are differentiated like the rest of the model."""
    imager, terms, target, task, atmosphere, enhancement, limits = model
    r = jnp.exp(jnp.atleast_1d(x))
    curves, srr = _design_terms(imager, r, grid) if terms is None else terms
    perf = _at_ranges(curves, srr, target, task, r, atmosphere, enhancement, grid, limits)
    out = perf.probability_measured if measured else perf.probability
    return out.reshape(jnp.shape(x)) - p


def _scan_round(xp, residual_at, i, carry):
    """One round of the range search (:data:`RANGE_ROUNDS`): scan [lo, hi] at RANGE_SCAN
    points and keep the sub-interval holding the first crossing; the first round also keeps
    the end residuals. ``xp`` is numpy (a host loop) or jax.numpy (a traced loop)."""
    lo, hi, d_lo, d_hi, first_lo, first_hi = carry
    xs = xp.linspace(lo, hi, RANGE_SCAN)
    d = residual_at(xs)
    k = xp.clip(xp.argmax(d < 0.0), 1, RANGE_SCAN - 1)
    start = i == 0
    return (xs[k - 1], xs[k], d[k - 1], d[k], xp.where(start, d[0], first_lo),
            xp.where(start, d[-1], first_hi))


def _scan_root(xp, carry, bounds):
    """ln R from the last round's bracket by a chord, or outside ``bounds`` by 1 when p is
    not bracketed there: below when P < p already at r_min, above when P > p at r_max."""
    lo, hi, d_lo, d_hi, first_lo, first_hi = carry
    x_lo, x_hi = bounds
    chord = lo + (hi - lo) * d_lo / xp.where(d_lo != d_hi, d_lo - d_hi, 1.0)
    bracketed = (first_hi < 0.0) & (first_lo >= 0.0)
    outside = xp.where(first_lo < 0.0, x_lo - 1.0, x_hi + 1.0)
    return xp.where(bracketed, xp.clip(chord, lo, hi), outside)


@eqx.filter_custom_jvp
def _log_range_root(model, p, *, grid, bounds, measured):
    """ln R where P(R) = p: rounds of scans, then a chord (see :data:`RANGE_ROUNDS`)."""
    def one_round(i, carry):
        return _scan_round(jnp, lambda xs: _residual(model, p, xs, grid=grid, measured=measured),
                           i, carry)

    zero = jnp.zeros(())
    start = (jnp.asarray(bounds[0], float), jnp.asarray(bounds[1], float), zero, zero, zero,
             zero)
    return _scan_root(jnp, jax.lax.fori_loop(0, RANGE_ROUNDS, one_round, start), bounds)


@_log_range_root.def_jvp
def _log_range_root_jvp(primals, tangents, *, grid, bounds, measured):
    """Implicit function theorem: dx = -(dF/dtheta . dtheta) / (dF/dx) at the root; 0 when
    p is not bracketed (the end is returned, whatever the design)."""
    model, p = primals
    x = _log_range_root(model, p, grid=grid, bounds=bounds, measured=measured)
    inside = (x >= bounds[0]) & (x <= bounds[1])
    xc = jnp.clip(x, *bounds)
    kw = dict(grid=grid, measured=measured)
    _, d_f = eqx.filter_jvp(lambda m, q: _residual(m, q, xc, **kw), primals, tangents)
    _, f_x = jax.jvp(lambda y: _residual(model, p, y, **kw), (xc,), (jnp.ones(()),))
    ok = inside & (f_x != 0.0)
    return x, jnp.where(ok, -d_f / jnp.where(ok, f_x, 1.0), 0.0)


def _range_at_inline(imager, terms, target, task, p, atmosphere, enhancement, grid, limits,
                     r_min, r_max, measured):
    # range-independent curves and SRRs (terms) are computed once, not in every round
    bounds = (float(np.log(r_min)), float(np.log(r_max)))
    x = _log_range_root((imager, terms, target, task, atmosphere, enhancement, limits),
                        jnp.asarray(p, float), grid=grid, bounds=bounds, measured=measured)
    bracketed = (x >= bounds[0]) & (x <= bounds[1])
    return jnp.exp(jnp.clip(x, *bounds)), bracketed


def _range_at_eager(imager, terms, target, task, p, atmosphere, enhancement, grid, limits,
                    r_min, r_max, measured):
    """An eager range_at_probability: the same rounds (:func:`_scan_round`) run on the host,
    each one call of the compiled evaluation at RANGE_SCAN ranges, the executable that an
    eager evaluate of up to 32 ranges uses (no second model is compiled)."""
    bounds = (float(np.log(r_min)), float(np.log(r_max)))
    p = float(p)
    key, arrays = flatten(((imager, terms, target, task, atmosphere, enhancement, grid, limits),
                           np.ones(RANGE_SCAN)))

    def residual_at(xs):  # the ranges are the last array leaf (see _evaluate_compiled)
        perf = _evaluate_compiled.flat(key, [*arrays[:-1], np.exp(xs)])
        return np.asarray(perf.probability_measured if measured else perf.probability) - p

    carry = (bounds[0], bounds[1], 0.0, 0.0, 0.0, 0.0)
    for i in range(RANGE_ROUNDS):
        carry = _scan_round(np, residual_at, i, carry)
    x = float(_scan_root(np, carry, bounds))
    return jnp.asarray(np.exp(np.clip(x, *bounds))), jnp.asarray(bounds[0] <= x <= bounds[1])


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
    r_min_km=0.01,
    r_max_km=100.0,
    measured=False,
):
    """Range (km) at which the probability equals p, and whether [r_min, r_max] brackets it.

    P(R) falls monotonically with range; the root of P(R) - p is bracketed on a log scan and
    refined by narrower scans, then a chord (:data:`RANGE_ROUNDS`). Its derivative with
    respect to any design leaf comes from the implicit function theorem
    (a custom JVP), not from unrolling.
    When p is not reached inside the bracket the nearer end is returned with
    ``bracketed = False``. ``measured=True`` solves for the probability with chance (and
    mistakes) put back.
    """
    if not isinstance(p, jax.core.Tracer) and not (0.0 < float(p) < 1.0):
        raise ValueError(f"probability p={p!r}: must lie strictly between 0 and 1")
    if not (0.0 < r_min_km < r_max_km):
        raise ValueError(f"range bracket [{r_min_km}, {r_max_km}] km: need 0 < r_min < r_max")
    inline, (imager, terms, target, task, atmosphere, enhancement, grid, limits) = _model(
        imager, target, task, p, atmosphere, enhancement, grid, (band_limit_h, band_limit_v))
    return (_range_at_inline if inline else _range_at_eager)(
        imager, terms, target, task, as_float(p), atmosphere, enhancement, grid, limits,
        float(r_min_km), float(r_max_km), bool(measured))
