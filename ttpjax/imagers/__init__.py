"""Imager front ends: physical sensor descriptions that reduce to a core System.

``REGISTRY`` maps a scenario's ``imager.type`` to its front-end class.
"""

from ._base import FrontEnd
from .generic import GenericImager, mtf_from_config, report_4_5_imager, report_4_5_psd
from .intensifier import DirectViewI2, EBCCDCamera, I2CCDCamera
from .reflective import ReflectiveCamera
from .speckle import LaserGatedImager
from .thermal import ThermalImager

REGISTRY = {
    "generic": GenericImager,
    "reflective": ReflectiveCamera,
    "i2-direct": DirectViewI2,
    "i2-ccd": I2CCDCamera,
    "ebccd": EBCCDCamera,
    "thermal": ThermalImager,
    "laser-gated": LaserGatedImager,
}

__all__ = [
    "REGISTRY",
    "FrontEnd",
    "DirectViewI2",
    "EBCCDCamera",
    "GenericImager",
    "I2CCDCamera",
    "ReflectiveCamera",
    "LaserGatedImager",
    "ThermalImager",
    "mtf_from_config",
    "report_4_5_imager",
    "report_4_5_psd",
]
