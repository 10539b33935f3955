"""What the core model needs from any imager: MTF chains, noise sources, display, observer.

Every imager front end (:mod:`ttpjax.imagers`) reduces to a :class:`System`; the core
(:mod:`ttpjax.ctf`, :mod:`ttpjax.performance`) knows nothing else. Physical numbers are
pytree leaves (differentiable); formula choices are static fields.

Chains (docs/model.md sections 1, 3, 5):

* ``h_pre``/``v_pre``: components *before* the point where noise enters (optics,
  detector aperture, jitter). They blur the signal only.
* ``h_post``/``v_post``: components *after* it (electronics, boost, display spot,
  reconstruction). They filter signal and noise alike. The eye is not in the chain: the
  core adds it from the :class:`Observer`.

Signal MTF Hsys = prod(pre) * prod(post), peak-normalised (Section 4.4).
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax.numpy as jnp

from ._numerics import as_float
from .mtf import MTF
from .params import Domain, Param, check_fields, params_by_name


def _kept(components: tuple[MTF, ...]) -> tuple[bool, ...]:
    """Per component of a chain: whether it is not identically 1 (``MTF.is_identity``)."""
    # unbound: equinox builds a module for every bound-method lookup
    return tuple(not type(c).is_identity(c) for c in components)


def active(components: tuple[MTF, ...]) -> tuple[MTF, ...]:
    """The components of a chain that are not identically 1 (see ``MTF.is_identity``)."""
    return tuple(c for c, keep in zip(components, _kept(components)) if keep)


def chain_mtf(components: tuple[MTF, ...], f):
    """Product of component MTFs at frequency f (cy/mrad); 1 for an empty chain.

    Components that are identically 1 for their concrete values (a Gaussian of zero
    width, a boost of gain 1) are not evaluated.
    """
    out = jnp.ones_like(jnp.asarray(f, dtype=float))
    for c in active(components):
        out = out * c(f)
    return out


class Observer(eqx.Module):
    """The human observer: naked-eye CTF and eye MTF model (Appendix E, Eqs 4.18-4.20).

    field_deg: square root of the picture area in degrees (Barten's w).
    eyes: 1 (monocular display: CTF x sqrt(2), larger pupil) or 2.
    ctf_model: "barten" (Appendix E, (1+u/3)^2 form) or "fit-5fl" (Eqs 4.19-4.20).
    mtf_model: "appendix-e" (pupil-based, Eqs D.15-D.21) or "fit-5fl" (Eq 4.18).
    Concrete values are checked against :data:`OBSERVER_DOMAIN` (field in (0, 180] deg);
    tracers pass.
    """

    field_deg: jnp.ndarray = eqx.field(converter=as_float, default=10.0)
    eyes: int = eqx.field(static=True, default=2)
    ctf_model: str = eqx.field(static=True, default="barten")
    mtf_model: str = eqx.field(static=True, default="appendix-e")

    def __check_init__(self):
        check_fields("Observer", {"field_deg": self.field_deg, "eyes": self.eyes,
                                  "ctf_model": self.ctf_model, "mtf_model": self.mtf_model},
                     _OBSERVER_FIELDS)


class NoiseSource(eqx.Module):
    """One noise that enters after ``pre`` and is filtered by its own post-noise MTFs.

    density: noise power spectral density over signal squared, s*mrad^2 (two-sided); it
      plays the role of rho/L^2 in Eq 4.14, Enoise/Eav^2 in Eqs 8.10-8.11, and
      Gamma_det/SCN_TMP^2 in Eqs 9.11-9.12. The core multiplies it by alpha^2 QH QV.
    h_filters, v_filters: the MTFs this noise passes through (eye excluded), cy/mrad.
      A non-white noise spectrum S(f) is expressed by a component returning sqrt(S(f)).
    """

    density: jnp.ndarray
    h_filters: tuple
    v_filters: tuple


class System(eqx.Module):
    """Everything the core needs to compute CTF_sys, TTP and SRR for one design.

    luminance_fL: average display luminance, fL. glare_fL: display glare, fL (Eq 4.12).
    magnification: angular magnification SMAG (Eq 4.2): f_eye = f / SMAG.
    contrast_gain: kappa, contrast enhancement (Eq 4.9); 1 for none.
    sample_pitch_h_mrad, sample_pitch_v_mrad: sample spacing in mrad (1/nu), or None for an
      unsampled imager (SRR = 0).
    peak_search: static (H, V) pair saying whether each signal chain needs the Section 4.4
      peak search, or None (default) to decide from the components (a traced table counts
      as possibly above 1). :func:`specialise` fixes it from concrete values.
    """

    h_pre: tuple
    h_post: tuple
    v_pre: tuple
    v_post: tuple
    noise: tuple
    luminance_fL: jnp.ndarray
    magnification: jnp.ndarray
    observer: Observer = eqx.field(default_factory=Observer)
    glare_fL: jnp.ndarray = 0.0
    contrast_gain: jnp.ndarray = 1.0
    sample_pitch_h_mrad: jnp.ndarray | None = None
    sample_pitch_v_mrad: jnp.ndarray | None = None
    peak_search: tuple[bool, bool] | None = eqx.field(static=True, default=None)

    def chains(self, direction: str) -> tuple[tuple, tuple]:
        """(pre-sampling, post-sampling) MTF chain of ``direction``, ``"h"`` or ``"v"``."""
        if direction == "h":
            return self.h_pre, self.h_post
        if direction == "v":
            return self.v_pre, self.v_post
        raise ValueError(f"direction={direction!r}: use 'h' or 'v'")


def may_exceed_one(pre: tuple[MTF, ...], post: tuple[MTF, ...]) -> bool:
    """Whether the signal chain pre + post can peak above 1 (Section 4.4): only when one of
    its remaining components can (``MTF.may_exceed_one``)."""
    return any(c.may_exceed_one for c in active(pre + post))


#: The chains of a System, in the order of a :func:`structure`'s masks.
CHAINS = ("h_pre", "h_post", "v_pre", "v_post")


def _select(components, mask):
    return tuple(c for c, keep in zip(components, mask, strict=True) if keep)


def structure(system: System) -> tuple:
    """The static structure of ``system``: which components of each chain and of each
    noise's filters are kept (those not identically 1 for their concrete values; a traced
    component is kept) and whether each signal chain needs the Section 4.4 peak search.

    A hashable tuple ``(masks of CHAINS, noise masks, (peak H, peak V))``, decided once
    from the values that are concrete (e.g. a design problem's fixed numbers) and applied
    by :func:`with_structure` to every System of the same layout, whose other leaves may
    then be traced: the structure does not depend on them.
    """
    masks = tuple(_kept(getattr(system, k)) for k in CHAINS)
    noise = tuple((_kept(n.h_filters), _kept(n.v_filters)) for n in system.noise)
    return masks, noise, (may_exceed_one(system.h_pre, system.h_post),
                          may_exceed_one(system.v_pre, system.v_post))


def with_structure(system: System, struct: tuple) -> System:
    """``system`` with :func:`structure` ``struct`` applied: the components it leaves out
    removed and the peak search fixed (:attr:`System.peak_search`). ``system`` must have
    the layout ``struct`` was taken from (same chains, same lengths; ValueError otherwise).
    The result computes the same curves: a removed component is identically 1, and a
    chain bounded by 1 has peak gain 1."""
    masks, noise, peak = struct
    lengths = tuple(len(getattr(system, k)) for k in CHAINS)
    if lengths != tuple(len(m) for m in masks) or len(system.noise) != len(noise):
        raise ValueError(f"with_structure: a System with chains of {lengths} components and "
                         f"{len(system.noise)} noise source(s) does not have the layout of "
                         "the structure")
    return dataclasses.replace(
        system, **{k: _select(getattr(system, k), m) for k, m in zip(CHAINS, masks)},
        noise=tuple(NoiseSource(n.density, _select(n.h_filters, a), _select(n.v_filters, b))
                    for n, (a, b) in zip(system.noise, noise)),
        peak_search=peak)


def common_structure(structs) -> tuple:
    """The smallest :func:`structure` that keeps every component any of ``structs`` keeps,
    with the peak search of each chain wherever one needs it: applied to each of their
    Systems (:func:`with_structure`) it gives one compiled model for designs whose own
    structures differ (a boost of gain 1 and one of gain 3), with the same curves.
    ValueError when the structures are of different layouts."""
    structs = list(structs)
    first = structs[0]

    def layout(s):
        masks, noise, _ = s
        return tuple(map(len, masks)), tuple((len(a), len(b)) for a, b in noise)

    if any(layout(s) != layout(first) for s in structs):
        raise ValueError("common_structure: Systems of different layouts (chain lengths or "
                         "noise sources) have no common structure")

    def union(*flags):
        return tuple(any(f) for f in zip(*flags, strict=True))

    masks = tuple(union(*(s[0][k] for s in structs)) for k in range(len(CHAINS)))
    noise = tuple((union(*(s[1][i][0] for s in structs)), union(*(s[1][i][1] for s in structs)))
                  for i in range(len(first[1])))
    return masks, noise, union(*(s[2] for s in structs))


def specialise(system: System) -> System:
    """``system`` with the structure of its own concrete values (:func:`structure`), for a
    compiled call that traces every leaf: components that are identically 1 are removed
    and the peak search (:attr:`System.peak_search`) is decided, as the in-line trace
    decides them. The values must be concrete. A System whose structure is already fixed
    (its peak search set, as :func:`with_structure` sets it) is returned as it is: its
    structure was chosen for it (e.g. one for several designs, :func:`common_structure`)."""
    if system.peak_search is not None:
        return system
    return with_structure(system, structure(system))


OBSERVER_DOMAIN = Domain(
    "observer",
    (
        Param("field_deg", "float", "deg", "square root of the picture area at the eye "
              "(default: from the display geometry)", low=0.0, low_open=True, high=180.0,
              optional=True),
        Param("eyes", "int", "", "1 (monocular) or 2", low=1, high=2, default=2),
        Param("ctf_model", "str", "", "naked-eye CTF", choices=("barten", "fit-5fl"),
              default="barten"),
        Param("mtf_model", "str", "", "eye MTF", choices=("appendix-e", "fit-5fl"),
              default="appendix-e"),
    ),
)


_OBSERVER_FIELDS = params_by_name(OBSERVER_DOMAIN)


def observer_from_config(cfg: dict, default_field_deg=10.0) -> Observer:
    """An Observer from a validated ``[imager.observer]`` table."""
    return Observer(
        field_deg=cfg.get("field_deg", default_field_deg),
        eyes=int(cfg.get("eyes", 2)),
        ctf_model=cfg.get("ctf_model", "barten"),
        mtf_model=cfg.get("mtf_model", "appendix-e"),
    )


def _plain(x):
    return None if x is None else float(jnp.asarray(x))


def system_spec(system: System) -> dict:
    """The plain-dict description of a System that the numpy reference path rebuilds.

    Format: docs/architecture.md ("System spec"). Values must be concrete (not traced).
    """
    return {
        "h_pre": [c.spec() for c in system.h_pre],
        "h_post": [c.spec() for c in system.h_post],
        "v_pre": [c.spec() for c in system.v_pre],
        "v_post": [c.spec() for c in system.v_post],
        "noise": [
            {
                "density": _plain(n.density),
                "h_filters": [c.spec() for c in n.h_filters],
                "v_filters": [c.spec() for c in n.v_filters],
            }
            for n in system.noise
        ],
        "luminance_fL": _plain(system.luminance_fL),
        "glare_fL": _plain(system.glare_fL),
        "magnification": _plain(system.magnification),
        "contrast_gain": _plain(system.contrast_gain),
        "sample_pitch_h_mrad": _plain(system.sample_pitch_h_mrad),
        "sample_pitch_v_mrad": _plain(system.sample_pitch_v_mrad),
        "observer": {
            "field_deg": _plain(system.observer.field_deg),
            "eyes": int(system.observer.eyes),
            "ctf_model": system.observer.ctf_model,
            "mtf_model": system.observer.mtf_model,
        },
    }
