"""The generic imager of Section 4.5: given signal MTFs, noise-filter MTFs and noise PSD.

The user supplies the pre-noise and post-noise MTF chains, the display noise power
spectral density rho (fL^2 s mrad^2, two-sided), the display luminance L (fL) and the
magnification; the noise density seen by the core is rho / L^2 (Eq 4.14, 4.23).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from ..mtf import Gaussian
from ..system import NoiseSource, Observer, System


def _asfloat(x):
    return jnp.asarray(x, float)


class GenericImager(eqx.Module):
    """Section 4.5 form: MTF chains + display noise PSD + display + observer."""

    h_pre: tuple
    h_post: tuple
    v_pre: tuple
    v_post: tuple
    noise_psd: jnp.ndarray = eqx.field(converter=_asfloat)  # fL^2 s mrad^2
    luminance_fL: jnp.ndarray = eqx.field(converter=_asfloat)
    magnification: jnp.ndarray = eqx.field(converter=_asfloat)
    observer: Observer = Observer()
    glare_fL: jnp.ndarray = eqx.field(converter=_asfloat, default=0.0)
    contrast_gain: jnp.ndarray = eqx.field(converter=_asfloat, default=1.0)
    sample_pitch_h_mrad: jnp.ndarray | None = None
    sample_pitch_v_mrad: jnp.ndarray | None = None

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
