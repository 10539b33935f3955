"""The curves of one design at one range: CTF_sys against frequency and the MTF budget.

What ``ttpjax curves`` prints and the demo plots: the system contrast threshold in both
directions next to the naked eye's (Eqs 4.14-4.15, with the contrast-enhancement state
at that range, Sections 8.5.3 and 9.3.3), the signal MTFs and noise bandwidths
(Eqs 4.3-4.8), and each component's MTF with their product (Sections 4.3-4.4). Object-space
frequency in cy/mrad, range in km.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._dispatch import flat_jit
from .atmosphere import Atmosphere, ContrastEnhancement
from .ctf import Curves, log_ctf_sys, system_curves
from .eye import observer_mtf
from .grids import FrequencyGrid, default_grid
from .performance import Target, arrayify, as_system, range_independent_curves
from .system import System


class RangeCurves(eqx.Module):
    """CTF_sys of one design at one range, on the frequency grid.

    curves: the range-independent curves (:class:`ttpjax.ctf.Curves`: frequency cy/mrad,
    naked-eye CTF, signal MTFs, noise bandwidths QH/QV in cy/mrad). ctf_sys_h, ctf_sys_v:
    the system contrast threshold at that range (Eq 4.14, its vertical analogue).
    contrast: the apparent target contrast C_TGT at that range (Eq 8.41/8.45).
    """

    curves: Curves
    ctf_sys_h: jnp.ndarray
    ctf_sys_v: jnp.ndarray
    contrast: jnp.ndarray


def system_at(imager, range_km) -> System:
    """The :class:`~ttpjax.system.System` of an imager at a range (km).

    A range-independent front end gives the same System at every range; one whose System
    changes with range (``range_dependent``, e.g. the laser range-gated imager) is built
    at ``range_km``.
    """
    return _system_at(arrayify(imager), jnp.asarray(range_km, float))


@eqx.filter_jit
def _system_at(imager, range_km):
    if getattr(imager, "range_dependent", False):
        return imager.system_at(range_km)
    return as_system(imager)


def ctf_at_range(imager, target: Target, range_km, *, atmosphere: Atmosphere | None = None,
                 enhancement: ContrastEnhancement | None = None,
                 grid: FrequencyGrid | None = None) -> RangeCurves:
    """CTF_sys (H and V) and the target's apparent contrast at one range (km).

    Args:
        imager: a System or a front end.
        target: the target (its zero-range contrast).
        range_km: the range, km (> 0).
        atmosphere: default none (no extinction); its turbulence, if any, is in the
            pre-noise chains at ``range_km`` (:meth:`ttpjax.atmosphere.Atmosphere.turbulent`).
        enhancement: default none (no contrast enhancement).
        grid: the frequency grid (default :func:`ttpjax.default_grid`).

    Returns:
        :class:`RangeCurves` on the grid nodes (cy/mrad, object space).
    """
    r = float(range_km)
    if not (np.isfinite(r) and r > 0.0):
        raise ValueError(f"range_km={range_km!r}: out of range; allowed: 0 < value (in km)")
    atmosphere = atmosphere if atmosphere is not None else Atmosphere()
    enhancement = enhancement if enhancement is not None else ContrastEnhancement()
    grid = grid if grid is not None else default_grid()
    target, r = arrayify(target), jnp.asarray(r, float)
    if getattr(imager, "range_dependent", False) or atmosphere.turbulence is not None:
        return _ctf_at_range(arrayify(imager), target, r, atmosphere, enhancement, grid)
    # the curves of evaluate's compiled terms: no second compile of the System's curves
    return _range_curves(range_independent_curves(imager, grid, enhancement), target, r,
                         atmosphere, enhancement)


@flat_jit
def _ctf_at_range(imager, target, range_km, atmosphere, enhancement, grid):
    curves = system_curves(_system_at(atmosphere.turbulent(imager), range_km), grid)
    return _range_curves(curves, target, range_km, atmosphere, enhancement)


@flat_jit
def _range_curves(curves, target, range_km, atmosphere, enhancement):
    """CTF_sys H and V and the apparent contrast at ``range_km`` from a design's curves."""
    c, kappa, scale = enhancement.apply(target.contrast, atmosphere, range_km,
                                        curves.contrast_gain)
    ctf_h = jnp.exp(log_ctf_sys(curves.log_eye_h, curves.noise_h, curves.gain, kappa, scale))
    ctf_v = jnp.exp(log_ctf_sys(curves.log_eye_v, curves.noise_v, curves.gain, kappa, scale))
    return RangeCurves(curves, ctf_h, ctf_v, c)


def component_name(component) -> str:
    """A readable label of an MTF component: its kind and first two parameters."""
    try:
        spec = component.spec()
    except (AttributeError, TypeError, ValueError):  # no plain spec: the class name will do
        return type(component).__name__
    kind = spec.get("kind", type(component).__name__)
    params = [f"{k} {v:.3g}" for k, v in spec.items()
              if k != "kind" and isinstance(v, (int, float)) and not isinstance(v, bool)]
    return f"{kind} ({', '.join(params[:2])})" if params else kind


def half_sample_frequencies(imager, range_km=1.0):
    """(H, V) half-sample frequencies 0.5 / sample pitch, cy/mrad object space, of a
    sampled imager's System at ``range_km``; None for an unsampled one."""
    system = system_at(imager, range_km)
    pitches = (system.sample_pitch_h_mrad, system.sample_pitch_v_mrad)
    if any(p is None for p in pitches):
        return None
    return tuple(0.5 / float(np.asarray(p, float)) for p in pitches)


def mtf_budget(imager, range_km, frequency, direction="h") -> dict[str, np.ndarray]:
    """Each component's MTF in one direction, the eye's and the product, at ``frequency``.

    Args:
        imager: a System or a front end.
        range_km: the range, km (only a range-dependent front end depends on it).
        frequency: object-space frequencies, cy/mrad.
        direction: ``"h"`` (the horizontal chains) or ``"v"`` (the vertical ones).

    Returns:
        ``{label: MTF(frequency)}``: ``"pre: ..."`` and ``"post: ..."`` per component of
        that direction's chains (repeated labels get primes), ``"eye (at f / SMAG)"`` and
        ``"system x eye"``.
    """
    if direction not in ("h", "v"):
        raise ValueError(f"mtf_budget(direction={direction!r}): use 'h' or 'v'")
    system = system_at(imager, range_km)
    components, eye = (np.asarray(v, float) for v in
                       _budget_values(system, jnp.asarray(frequency, float))[direction])
    out, total = {}, np.ones(eye.shape)
    labels = [f"{where}: {component_name(comp)}"
              for where, chain in zip(("pre", "post"), system.chains(direction))
              for comp in chain]
    for label, val in zip(labels, components):
        while label in out:
            label += "'"
        out[label] = val
        total = total * val
    out["eye (at f / SMAG)"] = eye
    out["system x eye"] = total * eye
    return out


@flat_jit
def _budget_values(system: System, f):
    """{direction: (each component's MTF stacked in chain order (pre, then post), the
    eye's MTF at f / SMAG)} for h and v: one compiled call for both directions, not an
    op-by-op one per component."""
    smag = jnp.asarray(system.magnification, float)
    eye = observer_mtf(system.observer, f / smag, jnp.asarray(system.luminance_fL, float))
    out = {}
    for direction in ("h", "v"):
        comps = [jnp.broadcast_to(comp(f), f.shape)
                 for chain in system.chains(direction) for comp in chain]
        out[direction] = (jnp.stack(comps) if comps else jnp.zeros((0,) + f.shape)), eye
    return out

