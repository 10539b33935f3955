"""Independent numpy/scipy reference path of the TTP model core (no jax import).

See :mod:`ttpjax.reference.model` (system CTF, TTP, Johnson, SRR, performance) and
:mod:`ttpjax.reference.eye` (human vision). Component MTFs come from
:mod:`ttpjax.reference.mtf` (``from_spec``), imported lazily when a system is built.
:mod:`ttpjax.reference.speckle_eye_space` writes Appendix D in eye space, in the report's
own variables, instead of through the object-space system.
"""

from .eye import (
    bandpass,
    barten_ctf,
    ctf_eye,
    eye_integration_time_s,
    eye_mtf,
    fit5fl_ctf,
    pupil_diameter_mm,
)
from .model import (
    ALPHA,
    ReferenceSystem,
    chance_correct,
    contrast_at_range,
    performance,
    range_at_probability,
    report_4_5_spec,
    ttpf,
)

__all__ = [
    "ALPHA",
    "ReferenceSystem",
    "bandpass",
    "barten_ctf",
    "chance_correct",
    "contrast_at_range",
    "ctf_eye",
    "eye_integration_time_s",
    "eye_mtf",
    "fit5fl_ctf",
    "performance",
    "pupil_diameter_mm",
    "range_at_probability",
    "report_4_5_spec",
    "ttpf",
]
