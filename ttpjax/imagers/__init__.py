"""Imager front ends: physical sensor descriptions that reduce to a core System.

``REGISTRY`` maps a scenario's ``imager.type`` to its front-end class.
"""

from ._base import FrontEnd
from .generic import GenericImager, mtf_from_config, report_4_5_imager, report_4_5_psd
from .speckle import LaserGatedImager
from .thermal import ThermalImager

REGISTRY = {
    "generic": GenericImager,
    "thermal": ThermalImager,
    "laser-gated": LaserGatedImager,
}

__all__ = [
    "REGISTRY",
    "FrontEnd",
    "GenericImager",
    "LaserGatedImager",
    "ThermalImager",
    "mtf_from_config",
    "report_4_5_imager",
    "report_4_5_psd",
]
