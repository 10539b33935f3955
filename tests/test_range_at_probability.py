"""One range at probability: every entry point gives the same R(P) as
:func:`ttpjax.range_at_probability`, to 1e-12 relative, and that range is the root.

Entry points: ``range_at_probability`` with one p and with an array of them (eager, on the
host), the same inside ``jax.jit`` and ``vmap`` (traced), ``evaluate(probabilities=...)``,
``ttpjax.sweep.sweep(probabilities=...)``, ``ttpjax evaluate --json``, the ``range@p``
objective of the design layer (``objective_batch`` and ``design.gradient``). The default
run checks the generic scenario; every embedded scenario is checked under ``-m slow``.
"""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ttpjax
from ttpjax import design, scenarios
from ttpjax.cli import main
from ttpjax.sweep import sweep

PROBS = (0.5, 0.8, 0.9)
RTOL = 1e-12
DEFAULT = "report-4.5"
SLOW = [pytest.param(n, marks=pytest.mark.slow) for n in sorted(scenarios.available())
        if n != DEFAULT]


def _kw(sc):
    return {"atmosphere": sc.atmosphere, "enhancement": sc.enhancement}


@pytest.mark.parametrize("name", [DEFAULT, *SLOW])
def test_every_entry_point_gives_the_same_range(name, capsys):
    sc = scenarios.load(name)
    cfg = scenarios.load_config(name)
    r, ok = ttpjax.range_at_probability(sc.imager, sc.target, sc.task, np.asarray(PROBS),
                                        **_kw(sc))
    r, ok = np.asarray(r), np.asarray(ok)
    assert ok.all(), f"{name}: every p is bracketed in 0.01-100 km"
    # the root: P there is p
    p_at = ttpjax.probability(sc.imager, sc.target, sc.task, r, **_kw(sc))
    np.testing.assert_allclose(np.asarray(p_at), PROBS, rtol=0, atol=1e-12)

    found = {}
    found["one p at a time"] = [float(ttpjax.range_at_probability(
        sc.imager, sc.target, sc.task, q, **_kw(sc))[0]) for q in PROBS]
    traced = jax.jit(lambda im: ttpjax.range_at_probability(
        im, sc.target, sc.task, jnp.asarray(PROBS), **_kw(sc))[0])
    found["jit"] = traced(sc.imager)
    found["evaluate"] = ttpjax.evaluate(sc.imager, sc.target, sc.task, sc.range_km,
                                        **_kw(sc), probabilities=PROBS).range_at_probability
    swept = sweep(cfg, {"target.size_m": [cfg["target"]["size_m"]] * 2},
                  probabilities=PROBS, outputs=(), progress=False)
    found["sweep"] = swept["range_at_probability"][1]
    assert main(["evaluate", name, "--json"]) == 0
    at_p = json.loads(capsys.readouterr().out)["range_km_at_probability"]
    found["ttpjax evaluate"] = [at_p[f"{q:g}"] for q in PROBS]
    for where, value in found.items():
        np.testing.assert_allclose(np.asarray(value, float), r, rtol=RTOL,
                                   err_msg=f"{name}: {where}")
    # the design layer's range@0.5 objective (traced, inside its own compiled functions)
    size = cfg["target"]["size_m"]
    r50 = {"objective_batch": ttpjax.objective_batch(cfg, "range@0.5", ["target.size_m"],
                                                     [[size]])[0]}
    if name != DEFAULT:  # a reverse-mode compile: slow
        r50["design.gradient"] = design.gradient(cfg, "range@0.5", ["target.size_m"])["value"]
    for where, value in r50.items():
        np.testing.assert_allclose(float(value), r[0], rtol=RTOL, err_msg=f"{name}: {where}")


@pytest.mark.slow
def test_range_at_probability_vectorises_over_designs_and_keeps_the_root_derivative():
    """vmap over designs equals one design at a time; the implicit derivative equals the
    central difference of the eager (host-loop) solve."""
    sc = scenarios.load("report-4.5")

    def r_of(lum):
        im = eqx_set_luminance(sc.imager, lum)
        return ttpjax.range_at_probability(im, sc.target, sc.task, jnp.asarray([0.5, 0.9]),
                                           **_kw(sc))[0]

    lums = jnp.asarray([2.0, 5.0, 9.0])
    batch = jax.vmap(r_of)(lums)
    one = np.stack([np.asarray(r_of(float(v))) for v in lums])
    np.testing.assert_allclose(np.asarray(batch), one, rtol=RTOL)
    jac = np.asarray(jax.jacfwd(r_of)(5.0))
    h = 1e-4 * 5.0
    fd = (np.asarray(r_of(5.0 + h)) - np.asarray(r_of(5.0 - h))) / (2 * h)
    np.testing.assert_allclose(jac, fd, rtol=1e-6)
    assert np.all(jac > 0.0), "a brighter display reaches further"


def eqx_set_luminance(imager, lum):
    import equinox as eqx

    return eqx.tree_at(lambda m: m.luminance_fL, imager, lum)


def test_unbracketed_probability_returns_the_nearer_end():
    """p not reached inside [r_min, r_max]: the nearer end and bracketed False, per p."""
    sc = scenarios.load("report-4.5")
    r, ok = ttpjax.range_at_probability(sc.imager, sc.target, sc.task,
                                        np.asarray([0.5, 0.999999]), r_min_km=1.0,
                                        r_max_km=100.0, **_kw(sc))
    assert bool(ok[0]) and not bool(ok[1])
    assert float(r[1]) == pytest.approx(1.0)


@pytest.mark.parametrize("bad", [0.0, 1.0, -0.5, [0.5, 1.2], []])
def test_probability_outside_zero_one_is_an_error(bad):
    sc = scenarios.load("report-4.5")
    with pytest.raises(ValueError, match="strictly between 0 and 1"):
        ttpjax.range_at_probability(sc.imager, sc.target, sc.task, bad)
