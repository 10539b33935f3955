"""Imager front ends: physical sensor descriptions that reduce to a core System."""

from .generic import GenericImager, report_4_5_imager, report_4_5_psd

__all__ = ["GenericImager", "report_4_5_imager", "report_4_5_psd"]
