"""ttpjax: the NVESD Targeting Task Performance model (TR-230), differentiable in JAX.

Importing ttpjax turns on float64 in JAX (``jax_enable_x64``): the model needs it.
"""

import jax

jax.config.update("jax_enable_x64", True)

from . import atmosphere, ctf, eye, grids, metric, mtf, noise, sampling, units  # noqa: E402
from .atmosphere import Atmosphere, ContrastEnhancement  # noqa: E402
from .ctf import ctf_sys, system_curves  # noqa: E402
from .design import OptimizeResult, objective_batch, optimize  # noqa: E402
from .grids import FrequencyGrid, default_grid, make_grid  # noqa: E402
from .imagers import GenericImager, report_4_5_imager  # noqa: E402
from .metric import TASK_PRESETS, ttpf  # noqa: E402
from .performance import (  # noqa: E402
    Performance,
    Target,
    Task,
    evaluate,
    probability,
    range_at_probability,
)
from .system import NoiseSource, Observer, System  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "Atmosphere",
    "ContrastEnhancement",
    "FrequencyGrid",
    "GenericImager",
    "NoiseSource",
    "Observer",
    "OptimizeResult",
    "Performance",
    "System",
    "TASK_PRESETS",
    "Target",
    "Task",
    "atmosphere",
    "ctf",
    "ctf_sys",
    "default_grid",
    "evaluate",
    "eye",
    "grids",
    "make_grid",
    "metric",
    "mtf",
    "noise",
    "objective_batch",
    "optimize",
    "probability",
    "range_at_probability",
    "report_4_5_imager",
    "sampling",
    "system_curves",
    "ttpf",
    "units",
]
