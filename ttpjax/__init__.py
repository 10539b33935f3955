"""ttpjax: the NVESD Targeting Task Performance model (TR-230), differentiable in JAX.

The public names below load on first use (PEP 562), so ``import ttpjax`` and the
``ttpjax --help`` command start without JAX. Whichever module is imported first, every
JAX-using module of ttpjax turns on float64 in JAX (``jax_enable_x64``, see
:mod:`ttpjax._jax`): the model needs it.
"""

import importlib

__version__ = "0.1.0"

#: Public name -> the module that defines it (relative to ``ttpjax``); a name that maps to
#: itself is a submodule.
_PUBLIC = {
    # submodules
    "atmosphere": "atmosphere",
    "ctf": "ctf",
    "design": "design",
    "display": "display",
    "eye": "eye",
    "grids": "grids",
    "imagers": "imagers",
    "lab": "lab",
    "metric": "metric",
    "mtf": "mtf",
    "noise": "noise",
    "params": "params",
    "performance": "performance",
    "plots": "plots",
    "reference": "reference",
    "report": "report",
    "sampling": "sampling",
    "scenarios": "scenarios",
    "config_paths": "config_paths",
    "curves": "curves",
    "distributions": "distributions",
    "spectra": "spectra",
    "sweep": "sweep",
    "system": "system",
    "uncertainty": "uncertainty",
    "units": "units",
    # classes and functions
    "Atmosphere": "atmosphere",
    "ContrastEnhancement": "atmosphere",
    "ctf_sys": "ctf",
    "system_curves": "ctf",
    "FrequencyGrid": "grids",
    "default_grid": "grids",
    "make_grid": "grids",
    "GenericImager": "imagers",
    "report_4_5_imager": "imagers",
    "TASK_PRESETS": "metric",
    "ttpf": "metric",
    "Performance": "performance",
    "Target": "performance",
    "Task": "performance",
    "evaluate": "performance",
    "probability": "performance",
    "range_at_probability": "performance",
    "OptimizeResult": "design.search",
    "objective_batch": "design",
    "optimize": "design.search",
    "ParetoResult": "design.pareto",
    "pareto": "design.pareto",
    "NoiseSource": "system",
    "Observer": "system",
    "System": "system",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name):
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'ttpjax' has no attribute {name!r}")
    value = importlib.import_module(f".{module}", __name__)
    if module != name:
        value = getattr(value, name)
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__():
    return sorted(set(globals()) | set(_PUBLIC))
