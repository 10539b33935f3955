"""JAX settings that every JAX-using module of ttpjax imports first: float64 on.

The model needs float64 (``jax_enable_x64``): the noise terms span many decades and the
range search and its implicit derivative lose digits in float32. Every module that uses
JAX imports this one (directly or through :mod:`ttpjax._elementary` /
:mod:`ttpjax._numerics`), so ``from ttpjax import mtf`` turns float64 on as
``import ttpjax; ttpjax.evaluate`` does; ``tests/test_layers.py`` checks that.
"""

import jax

jax.config.update("jax_enable_x64", True)
