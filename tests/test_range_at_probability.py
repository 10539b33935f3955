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


@pytest.mark.parametrize("mistakes", [False, True])
def test_measured_probability_is_the_model_probability_with_chance_removed(mistakes):
    """Eq 6.11 (A-6 with mistakes): R at a measured p is R at the model probability
    (p - P_chance)/(top - P_chance); a measured p at or below chance is reached at every
    range (r_max, not bracketed), one at or above the ceiling at none (r_min)."""
    sc = scenarios.load("report-4.5")
    task = ttpjax.Task.preset("identify-9-target", mistakes=mistakes)  # chance 1/9
    top = 0.9 if mistakes else 1.0
    measured = np.asarray([0.3, 0.5, 0.8])
    model_p = (measured - 1.0 / 9.0) / (top - 1.0 / 9.0)
    r_m, ok_m = ttpjax.range_at_probability(sc.imager, sc.target, task, measured,
                                            measured=True, **_kw(sc))
    r, ok = ttpjax.range_at_probability(sc.imager, sc.target, task, model_p, **_kw(sc))
    assert np.all(np.asarray(ok_m)) and np.all(np.asarray(ok))
    np.testing.assert_allclose(np.asarray(r_m), np.asarray(r), rtol=RTOL)
    unreachable = [0.05, 0.95] if mistakes else [0.05]  # below chance; above 0.9
    r_x, ok_x = ttpjax.range_at_probability(sc.imager, sc.target, task,
                                            np.asarray(unreachable), measured=True,
                                            r_min_km=0.1, r_max_km=50.0, **_kw(sc))
    assert not np.any(np.asarray(ok_x))
    np.testing.assert_allclose(np.asarray(r_x), [50.0, 0.1][:len(unreachable)], rtol=1e-12)


def test_without_extinction_one_step_reaches_the_root(monkeypatch):
    """With no extinction the apparent contrast, so TTP, does not change with range, and
    ln N(R) - ln N_p is linear in ln R (Eq 6.5): the first chord step of the search is
    the root (ttpjax.performance.RANGE_SCAN)."""
    from ttpjax import performance

    sc = scenarios.load("exp25-mwir")
    assert float(sc.atmosphere.extinction_per_km) == 0.0
    args = (sc.imager, sc.target, sc.task, np.asarray(PROBS))
    r, ok = ttpjax.range_at_probability(*args, **_kw(sc))
    monkeypatch.setattr(performance, "ROOT_MAX_STEPS", 1)
    r_one, ok_one = ttpjax.range_at_probability(*args, **_kw(sc))
    assert np.all(np.asarray(ok)) and np.all(np.asarray(ok_one))
    np.testing.assert_allclose(np.asarray(r_one), np.asarray(r), rtol=1e-14)
