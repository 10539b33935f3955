"""The design objectives computed by the numpy reference path (:mod:`ttpjax.reference`).

For checks of the JAX objectives and their gradients against an independent
implementation (finite differences of the reference path): :func:`reference_inputs`
turns a built scenario into the reference path's plain dicts, :func:`reference_system_at`
gives its reference system at a range (per range for a range-dependent front end),
:func:`reference_objective` evaluates an objective string with them (P, or km for range
terms, chance removed).
"""

from __future__ import annotations

import importlib

import numpy as np

from .. import reference
from ..atmosphere import optics_pupil
from ..params import ParameterError
from ..reference import imagers_thermal
from ..reference import turbulence as reference_turbulence
from ..scenarios import build
from ..system import system_spec
from .arrays import plain_config
from .objectives import MEAN_NODES, parse_objective, term_task

__all__ = ["reference_conditions", "reference_inputs", "reference_objective",
           "reference_system_at"]


def reference_inputs(scenario):
    """(system_spec, target, atmosphere, enhancement, task) plain dicts for ttpjax.reference.

    The system spec comes from ``ttpjax.reference.imagers*.<type>_system_spec(imager.spec())``
    when that numpy front end exists (e.g. ``imagers_thermal.thermal_system_spec``), else
    from ``ttpjax.system.system_spec(imager.system())`` (front-end physics in JAX, core in
    numpy). The task has chance removed (p_chance 0, no
    mistakes), matching the model probability the objectives use.
    """
    imager = scenario.imager
    spec = None
    domain = getattr(type(imager), "DOMAIN", None)
    if getattr(imager, "range_dependent", False):
        raise ParameterError(
            f"reference objective: the {getattr(domain, 'name', type(imager).__name__)} front "
            "end is range dependent; its reference system is built per range "
            "(reference_system_at)")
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
    return (spec, *reference_conditions(scenario))


def reference_conditions(scenario):
    """(target, atmosphere, enhancement, task) plain dicts for ttpjax.reference; the task
    with chance removed (p_chance 0, no mistakes), as in the objectives."""
    f = float
    target = {"size_m": f(scenario.target.size_m), "contrast": f(scenario.target.contrast)}
    atmosphere = {"extinction_per_km": f(scenario.atmosphere.extinction_per_km),
                  "sky_to_ground": f(scenario.atmosphere.sky_to_ground)}
    enhancement = {"mode": scenario.enhancement.mode,
                   "display_contrast": f(scenario.enhancement.display_contrast)}
    task = {"v50": f(scenario.task.v50), "ttpf": scenario.task.ttpf, "p_chance": 0.0,
            "mistakes": False, "direction": scenario.task.direction}
    return target, atmosphere, enhancement, task


def reference_system_at(scenario):
    """range_km -> ReferenceSystem of a scenario's imager: one shared system for a
    range-independent front end (:func:`reference_inputs`), built per range for the laser
    range-gated imager (``imagers_thermal.laser_gated_system_spec``, Appendix D, with its
    speckle noise component from ``imagers_thermal.mtf_factory``) and with turbulence (the
    ``turbulence`` component of each range appended to both pre-noise chains,
    ``reference.turbulence.with_turbulence``; the wavelength and aperture are the front
    end's, :func:`ttpjax.atmosphere.optics_pupil`)."""
    imager = scenario.imager
    if getattr(imager, "range_dependent", False):
        spec = imager.spec()

        def base(range_km):
            return imagers_thermal.laser_gated_system_spec(spec, float(range_km))
        factory = imagers_thermal.mtf_factory
    else:
        fixed = reference_inputs(scenario)[0]

        def base(range_km):
            return fixed
        factory = None
    path = scenario.atmosphere.turbulence
    if path is None:
        if factory is None:
            system = reference.ReferenceSystem(fixed)
            return lambda range_km: system
        return lambda range_km: reference.ReferenceSystem(base(range_km), mtf_factory=factory)
    wavelength_um, aperture_mm = optics_pupil(imager)
    factory = reference_turbulence.mtf_factory(factory)

    def at(range_km):
        turb = path.mtf(wavelength_um, aperture_mm, float(range_km)).spec()
        return reference.ReferenceSystem(
            reference_turbulence.with_turbulence(base(range_km), turb), mtf_factory=factory)
    return at


def reference_objective(config, objective, task_override=None):
    """The objective computed by the numpy reference path (for gradient checks).

    A band-limited term (``band<=F``) raises ParameterError: the reference path's
    ``performance`` has no band-limit argument (its ``ReferenceSystem.ttp_h/ttp_v`` do).
    """
    obj = parse_objective(objective)
    for t in obj.terms:
        if t.band is not None:
            raise ParameterError(f"reference objective: term {t.label()!r} has a band limit, "
                                 "which ttpjax.reference.performance does not take")
    sc = build(plain_config(config))
    target, atm, enh, task = reference_conditions(sc)
    system_at = reference_system_at(sc)
    total = 0.0
    for t in obj.terms:
        tk = task
        if t.task is not None:
            tt = term_task(t, sc.task)
            tk = dict(task, v50=float(tt.v50))
        if t.kind == "probability":
            v = float(reference.performance(system_at(t.a), target, atm, enh, tk,
                                            [t.a])["probability"][0])
        elif t.kind == "range":
            v = reference.range_at_probability(system_at, target, atm, enh, tk, t.a)
        else:
            x, w = np.polynomial.legendre.leggauss(MEAN_NODES)
            r = 0.5 * (t.a + t.b) + 0.5 * (t.b - t.a) * x
            p = [reference.performance(system_at(ri), target, atm, enh, tk, [ri])[
                "probability"][0] for ri in r]
            v = 0.5 * float(np.sum(w * np.asarray(p)))
        total += t.weight * v
    return total
