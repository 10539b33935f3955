"""The two forms of a scenario config in the design layer: plain and array.

A *plain* config holds Python floats (printing, validation, the numpy reference path); an
*array* config holds every scalar float as a float64 JAX array, a traced argument under
jit, so one compile serves every config of the same structure. Units: those of the keys.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

__all__ = ["array_config", "plain_config"]


def _arrayify(config):
    """Float leaves -> float64 arrays (traced under jit, so one compile per structure).

    ``ranges`` stays Python (``build`` makes a numpy linspace of it); ints, bools, strings
    stay static, and so do lists of numbers (spectral grids and tables, which front ends
    integrate with numpy): they become Python floats, never tracers. A free parameter inside
    such a list is still traced, because the design layer sets it after this conversion.
    """

    def conv(node, top=False):
        if isinstance(node, dict):
            return {k: (v if top and k == "ranges" else conv(v)) for k, v in node.items()}
        if isinstance(node, list) and node and all(
                isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
                for v in node):
            return [float(v) if isinstance(v, (float, np.floating)) else v for v in node]
        if isinstance(node, list):
            return [conv(v) for v in node]
        if isinstance(node, float):
            return jnp.asarray(node, float)
        return node

    return conv(config, True)


def plain_config(config) -> dict:
    """A config with every scalar array (traced values excepted) turned back into a Python
    float: for printing, validation and the numpy reference path."""
    if isinstance(config, dict):
        return {k: plain_config(v) for k, v in config.items()}
    if isinstance(config, list):
        return [plain_config(v) for v in config]
    if isinstance(config, (jnp.ndarray, np.ndarray)) and np.ndim(config) == 0:
        return float(config)
    return config


def array_config(config) -> dict:
    """The config as the design layer traces it: every scalar float leaf a float64 array
    (a traced argument under jit, so one compile serves every config of the same
    structure), strings, ints, bools, ``ranges`` and lists of numbers left as they are.

    For hand-written vmapped/jitted evaluations over designs: set free values into it with
    :func:`ttpjax.config_paths.set_value` inside the traced function and build it with
    ``ttpjax.scenarios.build`` (see ``studies/boost.py``).
    """
    return _arrayify(plain_config(config))
