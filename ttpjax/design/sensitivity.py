"""Exact derivatives of a design objective at one design: gradients, elasticities, tables' rows.

The derivative is reverse mode through the whole pipeline (band edges, the range at P by
the implicit function theorem, :func:`ttpjax.performance.range_at_probability`). An
elasticity is d ln(objective) / d ln(theta) = theta / objective x d objective / d theta
(dimensionless); gradients are in objective units (P, or km) per unit of the parameter.
:func:`gradient` and :func:`elasticities` compile once per problem structure (the free
parameters and the config's structure), so a call at another design of the same scenario
(another config value) compiles nothing.
"""

from __future__ import annotations

import math

from ..config_paths import get_value, numeric_paths, parse_path
from .arrays import plain_config
from .parameters import _param_table
from .problem import Problem

__all__ = ["elasticities", "gradient", "sensitivity"]


def gradient(config, objective, params, *, grid=None, constraints=None) -> dict:
    """Objective value, d objective / d theta and elasticities at the config's design.

    Returns ``dict(value=float, gradient={path: float}, elasticity={path: float},
    unit=str)``; elasticity = d ln(objective) / d ln(theta) = theta/objective x gradient
    (0 for a parameter whose value is 0). Exact reverse-mode derivative through the whole
    pipeline (band edges, range-at-P by the implicit function theorem).
    """
    prob = Problem(config, objective, params, constraints=constraints, grid=grid,
                   check=False, bounds={p: (-math.inf, math.inf) for p in
                                        ([params] if isinstance(params, str) else params)})
    v, g = prob.value_and_grad()
    paths = prob.paths
    el = {p: (float(prob.start[i] * g[i] / v) if v != 0 else 0.0) for i, p in enumerate(paths)}
    return dict(value=v, gradient={p: float(g[i]) for i, p in enumerate(paths)},
                elasticity=el, unit=prob.objective.unit)


def sensitivity(config, objective="range@0.5", params=None, *, grid=None) -> list[dict]:
    """Gradient and elasticity of the objective for every parameter (table rows).

    ``params=None``: every non-zero scalar float leaf of the imager section (zero leaves are
    switches or sit on a hard bound, where an elasticity is undefined). Rows, sorted by
    |elasticity|: {"path", "value", "unit", "gradient", "elasticity"}; the objective value
    is in every row as "objective".
    """
    config = plain_config(config)
    if params is None:
        params = [p for p in numeric_paths(config, "imager") if get_value(config, p) != 0.0]
    res = gradient(config, objective, params, grid=grid)
    rows = []
    for p in params:
        par = _param_table(config, parse_path(p))
        rows.append({"path": p, "value": float(get_value(config, p)),
                     "unit": par.unit if par is not None else "",
                     "gradient": res["gradient"][p], "elasticity": res["elasticity"][p],
                     "objective": res["value"]})
    rows.sort(key=lambda r: -abs(r["elasticity"]))
    return rows


def elasticities(config, params, objective="range@0.5", *, grid=None) -> dict:
    """Elasticities d ln(objective) / d ln(x) of each of ``params`` at ``config``'s design.

    Args:
        config: a validated scenario config.
        params: config paths of the parameters x (numeric keys).
        objective: a :func:`~ttpjax.design.objectives.parse_objective` string, e.g.
            ``"range@0.5"`` (the range R50, km) or ``"probability@2"`` (P at 2 km).
        grid: the model's frequency grid (default :func:`ttpjax.default_grid`).

    Returns:
        ``{path: {"value": x, "elasticity": e}}`` in the order of ``params`` (x in the
        parameter's unit, e dimensionless; 0 for a parameter whose value is 0).
    """
    res = gradient(config, objective, params, grid=grid)
    return {p: {"value": float(get_value(config, p)), "elasticity": res["elasticity"][p]}
            for p in res["elasticity"]}
