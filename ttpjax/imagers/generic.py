"""The generic imager of Section 4.5: given signal MTFs, noise-filter MTFs and noise PSD.

The user supplies the pre-noise and post-noise MTF chains, the display noise power
spectral density rho (fL^2 s mrad^2, two-sided), the display luminance L (fL) and the
magnification; the noise density seen by the core is rho / L^2 (Eq 4.14, 4.23).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .. import mtf as _mtf
from .._numerics import as_float, concrete
from ..display import DISPLAY_DOMAIN, check_glare, display_from_config
from ..mtf import Gaussian
from ..params import Domain, Param, ParameterError
from ..system import NoiseSource, Observer, System, observer_from_config
from ._base import FrontEnd


def mtf_from_config(table: dict, path: str):
    """A component MTF from a scenario table ``{kind = ..., <fields>}``.

    ``gaussian`` also accepts ``coef_mrad2`` (exp(-coef f^2), as Eq 4.16 writes it) instead
    of ``sigma_mrad``.
    """
    body = dict(table)
    kind = body.pop("kind", None)
    if kind not in _mtf.KINDS:
        raise ParameterError(f"{path}.kind = {kind!r}: allowed: one of {', '.join(_mtf.KINDS)}")
    if kind == "gaussian" and "coef_mrad2" in body:
        return Gaussian.from_coefficient(body.pop("coef_mrad2"))
    cls = _mtf.KINDS[kind]
    try:
        return cls(**body)
    except TypeError as err:
        fields = [f for f in cls.__dataclass_fields__ if not f.startswith("_")]
        raise ParameterError(f"{path}: {err}; {kind} takes {', '.join(fields)}") from None
    except ValueError as err:
        raise ParameterError(f"{path}: {err}") from None


def _check_magnification(path, magnification):
    """The generic imager needs SMAG > 0: it has no field of view to derive it from."""
    m = concrete(magnification)
    if m is not None and not np.all(m > 0.0):
        raise ParameterError(f"{path} = {float(np.min(m))!r}: the generic imager needs a "
                             "magnification > 0 (it has no field of view to derive it)")


class GenericImager(FrontEnd):
    """Section 4.5 form: MTF chains + display noise PSD + display + observer."""

    DOMAIN = Domain(
        "generic",
        (
            Param("h_pre", "table-list", "", "horizontal pre-noise MTFs ([[imager.h_pre]])",
                  default=[]),
            Param("h_post", "table-list", "", "horizontal post-noise MTFs (no eye)", default=[]),
            Param("v_pre", "table-list", "", "vertical pre-noise MTFs", default=[]),
            Param("v_post", "table-list", "", "vertical post-noise MTFs (no eye)", default=[]),
            Param("noise_psd_fL2_s_mrad2", "float", "fL^2 s mrad^2",
                  "display noise PSD rho (two-sided, Eq 4.22)", low=0.0, high=1e6),
            Param("contrast_gain", "float", "", "contrast enhancement kappa", low=0.0,
                  low_open=True, high=1e6, default=1.0),
            Param("sample_pitch_h_mrad", "float", "mrad", "horizontal sample spacing (omit: "
                  "unsampled)", low=0.0, low_open=True, high=1e3, optional=True),
            Param("sample_pitch_v_mrad", "float", "mrad", "vertical sample spacing", low=0.0,
                  low_open=True, high=1e3, optional=True),
            Param("display", "table", "", "display: luminance_fL, magnification, glare_fL"),
            Param("observer", "table", "", "observer: field_deg, eyes, ctf/mtf models",
                  default={}),
        ),
    )

    @classmethod
    def check_config(cls, cfg):
        for chain in ("h_pre", "h_post", "v_pre", "v_post"):
            for i, table in enumerate(cfg[chain]):
                mtf_from_config(table, f"imager.{chain}[{i}]")
        d = cfg["display"]
        _check_magnification("imager.display.magnification", d["magnification"])
        check_glare("imager.display", d["glare_fL"], d["luminance_fL"])
        return cfg

    #: The display's luminance, magnification and glare are fields of this imager (and
    #: keys of its ``[imager.display]`` table); rho is ``noise_psd_fL2_s_mrad2``.
    FIELD_PARAMS = {"noise_psd": "noise_psd_fL2_s_mrad2",
                    "luminance_fL": DISPLAY_DOMAIN["luminance_fL"],
                    "magnification": DISPLAY_DOMAIN["magnification"],
                    "glare_fL": DISPLAY_DOMAIN["glare_fL"]}

    def check_consistency(self):
        _check_magnification("GenericImager.magnification", self.magnification)
        check_glare("GenericImager", self.glare_fL, self.luminance_fL)

    @classmethod
    def from_config(cls, cfg):
        """Build from a validated ``[imager]`` table (numeric values may be tracers)."""
        display = display_from_config(cfg["display"])
        chains = {
            c: tuple(mtf_from_config(t, f"imager.{c}[{i}]") for i, t in enumerate(cfg[c]))
            for c in ("h_pre", "h_post", "v_pre", "v_post")
        }
        return cls(
            **chains,
            noise_psd=cfg["noise_psd_fL2_s_mrad2"],
            luminance_fL=display.luminance_fL,
            magnification=display.magnification,
            observer=observer_from_config(cfg["observer"], 10.0),
            glare_fL=display.glare_fL,
            contrast_gain=cfg["contrast_gain"],
            sample_pitch_h_mrad=cfg.get("sample_pitch_h_mrad"),
            sample_pitch_v_mrad=cfg.get("sample_pitch_v_mrad"),
        )

    h_pre: tuple
    h_post: tuple
    v_pre: tuple
    v_post: tuple
    noise_psd: jnp.ndarray = eqx.field(converter=as_float)  # fL^2 s mrad^2
    luminance_fL: jnp.ndarray = eqx.field(converter=as_float)
    magnification: jnp.ndarray = eqx.field(converter=as_float)
    observer: Observer = eqx.field(default_factory=Observer)
    glare_fL: jnp.ndarray = eqx.field(converter=as_float, default=0.0)
    contrast_gain: jnp.ndarray = eqx.field(converter=as_float, default=1.0)
    sample_pitch_h_mrad: jnp.ndarray | None = None
    sample_pitch_v_mrad: jnp.ndarray | None = None

    def optics_pupil(self):
        """(wavelength_um, aperture_mm) of the one diffraction MTF (circular or obscured) of
        ``h_pre``; ParameterError when it has none or several."""
        optics = [c for c in self.h_pre
                  if isinstance(c, (_mtf.Diffraction, _mtf.ObscuredDiffraction))]
        if len(optics) != 1:
            raise ParameterError(
                f"atmosphere.turbulence: the generic imager's h_pre holds {len(optics)} "
                "diffraction MTFs; the turbulence MTF takes the wavelength and aperture of "
                "exactly one (kind 'diffraction' or 'obscured_diffraction')")
        return optics[0].wavelength_um, optics[0].aperture_mm

    def system(self) -> System:
        """The core System: one white display noise, filtered by the post-noise chains."""
        return System(
            h_pre=self.h_pre,
            h_post=self.h_post,
            v_pre=self.v_pre,
            v_post=self.v_post,
            noise=(NoiseSource(self.noise_psd / self.luminance_fL**2, self.h_post, self.v_post),),
            luminance_fL=self.luminance_fL,
            magnification=self.magnification,
            observer=self.observer,
            glare_fL=self.glare_fL,
            contrast_gain=self.contrast_gain,
            sample_pitch_h_mrad=self.sample_pitch_h_mrad,
            sample_pitch_v_mrad=self.sample_pitch_v_mrad,
        )


def report_4_5_psd(snr=8.0, luminance_fL=5.0, frame_rate_hz=60.0, pixels_per_mrad=15.0):
    """Eq 4.22: psd = ((L/SNR) sqrt(F n n) / (F n n))^2, fL^2 s mrad^2 (0.0054^2)."""
    samples = frame_rate_hz * pixels_per_mrad**2
    return ((luminance_fL / snr) * jnp.sqrt(samples) / samples) ** 2


def report_4_5_imager(sampled=False) -> GenericImager:
    """The Section 4.5 example: Hsys = exp(-0.07 xi^2), Hpost = exp(-0.035 xi^2), SMAG 10.

    5 fL display, SNR 8 per pixel, 60 frames/s, 15 pixels/mrad, eye CTF and MTF from the
    5 fL fits (Eqs 4.18-4.20). The pre-noise part is the remaining exp(-0.035 xi^2).
    ``sampled=True`` adds the 0.067 mrad sample pitch (half-sample 7.5 cy/mrad).
    """
    half = Gaussian.from_coefficient(0.035)
    pitch = jnp.asarray(1.0 / 15.0) if sampled else None
    return GenericImager(
        h_pre=(half,),
        h_post=(half,),
        v_pre=(half,),
        v_post=(half,),
        noise_psd=report_4_5_psd(),
        luminance_fL=5.0,
        magnification=10.0,
        observer=Observer(field_deg=10.0, eyes=2, ctf_model="fit-5fl", mtf_model="fit-5fl"),
        sample_pitch_h_mrad=pitch,
        sample_pitch_v_mrad=pitch,
    )
