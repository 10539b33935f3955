"""Differentiable sensor design: free parameters, objectives, constraints, gradients, searches.

A *design problem* is a validated scenario config (:func:`ttpjax.scenarios.load_config`),
a list of free parameters named by their config paths (:mod:`ttpjax.config_paths`:
``imager.display.luminance_fL``, ``imager.h_pre[0].sigma_mrad``), an objective, and
optionally couplings (derived parameters, e.g. focal length = F# x aperture at fixed
aperture), inequality constraints (e.g. a minimum field of view) and penalties. One module
per concept:

* :mod:`~ttpjax.design.parameters`: free parameters, physical limits, default bounds and
  the unit-box transforms;
* :mod:`~ttpjax.design.objectives`: the objective grammar (``range@0.5``,
  ``probability@2``, ``mean-probability@1:3``, weighted multi-task sums, band limits) and
  the objective's value for a built scenario (all maximised);
* :mod:`~ttpjax.design.constraints`: couplings, constraints, penalties and their
  constructors (:func:`fixed_aperture`, :func:`min_field_of_view`, ...);
* :mod:`~ttpjax.design.arrays`: the plain and array forms of a config;
* :mod:`~ttpjax.design.problem`: :class:`Problem` (value, exact gradient, batches,
  compiled once per problem structure) and :func:`objective_batch`;
* :mod:`~ttpjax.design.sensitivity`: :func:`gradient`, :func:`elasticities`,
  :func:`sensitivity` at one design;
* :mod:`~ttpjax.design.search`: :func:`optimize` (jaxopt and optimistix solvers, an
  augmented Lagrangian for constraints), :class:`OptimizeResult`, :func:`grid_search`;
* :mod:`~ttpjax.design.pareto`: Pareto fronts, the optimum against a constraint's limit
  (``ttpjax.pareto``), all searches in one batch;
* :mod:`~ttpjax.design.summary`: the task performance of designs that results report;
* :mod:`~ttpjax.design.demo`: the demo's design problem (``ttpjax demo``): a binding
  trade, its shadow prices and a brute-force check;
* :mod:`~ttpjax.design.numpy_reference`: the objectives on the numpy reference path.

Units: physical values and units throughout (the units of the config keys; P
dimensionless, ranges in km).

The searches and the reference-path objectives load on first use (PEP 562): they bring
the solvers, the figures and scipy, which a gradient or a batch of objectives never needs.
"""

import importlib

from ..config_paths import get_value, numeric_paths, parse_path, set_value
from .arrays import array_config, plain_config
from .constraints import (
    Constraint,
    Coupling,
    Penalty,
    aperture_penalty,
    bound_constraint,
    config_constraints,
    detector_within_pitch,
    feasibility,
    fixed_aperture,
    fixed_focal_length,
    max_aperture,
    max_array_for_field,
    max_array_size,
    max_f_number,
    max_pixels,
    min_field_of_view,
)
from .objectives import (
    HALF_SAMPLE,
    Objective,
    Term,
    band_limits,
    objective_label,
    objective_value,
    parse_objective,
    term_task,
)
from .parameters import (
    FreeParam,
    check_params,
    default_bounds,
    free_params,
    param_label,
    param_limits,
    unit_of,
)
from .problem import (
    BATCH_CHUNK,
    GRADIENT_VMAP_WIDTH,
    Problem,
    Spec,
    batch_map,
    constraint_values,
    design_config,
    design_scenario,
    design_structure,
    gradient_pass_width,
    in_gradient_passes,
    load_scenario,
    objective_batch,
)
from .sensitivity import elasticities, gradient, sensitivity
from .summary import (
    PROBABILITIES,
    performance_summary,
    probability_at,
    probability_curves,
    ranges_at,
    task_label,
)

__all__ = [
    "BATCH_CHUNK",
    "GRADIENT_VMAP_WIDTH",
    "HALF_SAMPLE",
    "PROBABILITIES",
    "SOLVERS",
    "STATUS",
    "Constraint",
    "Coupling",
    "FreeParam",
    "Objective",
    "OptimizeResult",
    "Penalty",
    "Problem",
    "Spec",
    "Term",
    "aperture_penalty",
    "array_config",
    "band_limits",
    "batch_map",
    "bound_constraint",
    "check_params",
    "check_solver",
    "config_constraints",
    "constraint_values",
    "default_bounds",
    "design_config",
    "design_scenario",
    "design_structure",
    "detector_within_pitch",
    "elasticities",
    "feasibility",
    "evaluation_count",
    "fixed_aperture",
    "fixed_focal_length",
    "free_params",
    "get_value",
    "gradient",
    "gradient_pass_width",
    "grid_search",
    "in_gradient_passes",
    "load_scenario",
    "max_aperture",
    "max_array_for_field",
    "max_array_size",
    "max_f_number",
    "max_pixels",
    "min_field_of_view",
    "numeric_paths",
    "objective_batch",
    "objective_label",
    "objective_value",
    "optimize",
    "param_label",
    "param_limits",
    "parse_objective",
    "parse_path",
    "performance_summary",
    "plain_config",
    "probability_at",
    "probability_curves",
    "ranges_at",
    "reference_inputs",
    "reference_objective",
    "sensitivity",
    "set_value",
    "task_label",
    "term_task",
    "unit_of",
]


#: Public names of the submodules that load on first use, and their module.
_LAZY = {
    **dict.fromkeys(("reference_inputs", "reference_objective"), "numpy_reference"),
    **dict.fromkeys(("SOLVERS", "STATUS", "OptimizeResult", "check_solver",
                     "evaluation_count", "grid_search", "optimize"), "search"),
}


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
