"""Imager front ends: physical sensor descriptions that reduce to a core System.

``REGISTRY`` maps a scenario's ``imager.type`` to its front-end class.
"""

from ._base import FrontEnd
from .generic import GenericImager, mtf_from_config, report_4_5_imager, report_4_5_psd

REGISTRY = {"generic": GenericImager}

__all__ = [
    "REGISTRY",
    "FrontEnd",
    "GenericImager",
    "mtf_from_config",
    "report_4_5_imager",
    "report_4_5_psd",
]
