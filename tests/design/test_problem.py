"""Design problems (ttpjax.design.problem): values and exact gradients of batches against
single designs and central differences, input checks before any compile, batch_map,
the two config forms, the gradient passes, and a constraint's other numbers reusing the
compiled model.

The tests compile only P-at-one-range models of report-4.5 or no model at all.
"""

import dataclasses
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ttpjax
import ttpjax.design.problem as problem_module
from ttpjax import design
from ttpjax.config_paths import set_value
from ttpjax.params import ParameterError
from ttpjax.scenarios import load_config

MAG = "imager.display.magnification"
LUM = "imager.display.luminance_fL"


@pytest.fixture(scope="module")
def r45():
    return load_config("report-4.5")


@pytest.mark.slow
def test_value_batch_matches_value_and_objective_batch(r45):
    prob = design.Problem(r45, "probability@2.0", [MAG], bounds={MAG: (2.0, 40.0)})
    mags = np.array([4.0, 10.0, 20.0])
    v = prob.value_batch(mags, chunk_size=2)  # two chunks, the second padded
    assert v.shape == (3,) and v.dtype == np.float64
    assert v == pytest.approx([prob.value([m]) for m in mags], rel=1e-12)
    assert np.all(np.diff(v) > 0)  # more magnification helps at 2 km
    assert np.array_equal(prob.value_batch(mags[:, None], chunk_size=2), v)
    assert np.array_equal(prob.value_batch({MAG: mags.tolist()}, chunk_size=2), v)
    assert prob.value_batch(mags, chunk_size=8) == pytest.approx(v, rel=1e-12)
    # the public entry point: scenario name, objective, params, designs
    ob = ttpjax.objective_batch("report-4.5", "probability@2.0", MAG, mags, chunk_size=2)
    assert np.array_equal(ob, v)


@pytest.mark.slow
def test_value_and_grad_batch_matches_single_designs(r45):
    """The batched gradients (chunks of 2, the second padded; GRADIENT_VMAP_WIDTH designs
    per reverse pass) equal value_and_grad design by design, and central differences of
    the objective."""
    prob = design.Problem(r45, "probability@2.0", [MAG, LUM],
                          bounds={MAG: (2.0, 40.0), LUM: (1.0, 100.0)})
    thetas = np.array([[4.0, 10.0], [10.0, 5.0], [20.0, 30.0]])
    v, g = prob.value_and_grad_batch(thetas, chunk_size=2)
    assert v.shape == (3,) and g.shape == (3, 2) and g.dtype == np.float64
    for i, theta in enumerate(thetas):
        v1, g1 = prob.value_and_grad(theta)
        assert v[i] == pytest.approx(v1, rel=1e-12)
        assert g[i] == pytest.approx(g1, rel=1e-10)
        for j in range(2):
            h = 1e-5 * theta[j]
            up, dn = theta.copy(), theta.copy()
            up[j] += h
            dn[j] -= h
            fd = (prob.value(up) - prob.value(dn)) / (2.0 * h)
            assert g[i, j] == pytest.approx(fd, rel=1e-5, abs=1e-9)
    assert np.all(g[:, 0] > 0.0)  # more magnification helps at 2 km
    with pytest.raises(ParameterError, match="designs"):
        prob.value_and_grad_batch(np.ones((2, 3)))


def test_value_batch_input_errors_before_any_compile(r45, monkeypatch):
    """Wrong shapes, unknown or missing parameters, non-numbers and values outside the
    physical limits raise ParameterError naming the design and parameter, before the
    batched model is reached (it is replaced by a function that fails)."""

    def no_compile(*a, **k):
        raise AssertionError("reached the compiled model")

    monkeypatch.setattr(problem_module, "_batch_values", no_compile)
    prob = design.Problem(r45, "probability@2.0", [MAG, LUM])
    cases = [
        (np.ones((3, 3)), "designs: shape (3, 3); expected (n, 2)"),
        (np.ones(3), "expected (n, 2)"),
        (np.ones((0, 2)), "no designs"),
        ([[10.0, 5.0], [10.0]], "rectangular array of numbers"),
        ([["a", "b"]], "expected numbers"),
        (np.array([[True, False]]), "expected numbers"),
        ([[10.0, 5.0], [np.nan, 5.0]], f"designs[1] {MAG} = nan"),
        ([[10.0, 5.0], [10.0, -5.0], [10.0, 0.0]],
         f"designs[1] {LUM} = -5.0: outside its physical limits (0, 10000] or not finite "
         "(2 designs out of range)"),
        ({MAG: [10.0], "imager.display.luminence_fL": [5.0]},
         f"unknown parameter(s) imager.display.luminence_fL; missing {LUM}"),
        ({MAG: [10.0, 12.0], LUM: [5.0]}, "all of one length"),
    ]
    for designs, needle in cases:
        with pytest.raises(ParameterError, match=re.escape(needle)):
            prob.value_batch(designs)
    with pytest.raises(ParameterError, match="chunk_size=0"):
        prob.value_batch([[10.0, 5.0]], chunk_size=0)
    monkeypatch.setattr(problem_module, "Problem", no_compile)  # objective_batch: not set up
    for kw, needle in [
        (dict(params=["imager.display.magnificaton"]), f"did you mean {MAG}"),
        (dict(objective="range@1.5"), "range@p needs 0 < p < 1"),
        (dict(chunk_size=1.5), "chunk_size=1.5"),
        (dict(scenario="no-such-scenario"), "no-such-scenario"),
    ]:
        args = dict(scenario="report-4.5", objective="range@0.5", params=[MAG])
        args.update(kw)
        with pytest.raises(ParameterError, match=re.escape(needle)):
            ttpjax.objective_batch(args.pop("scenario"), args.pop("objective"),
                                   args.pop("params"), [10.0], **args)


def test_batch_map_chunks_and_compiles_once():
    traces = []

    def one(x, y):
        traces.append(1)  # runs while tracing only
        return {"sum": x + y, "prod": x * y}

    f = design.batch_map(one, chunk_size=4)
    x, y = np.arange(10.0), np.arange(10.0) ** 2
    out = f(x, y)  # chunks of 4, 4, 2 (+2 padding)
    assert np.array_equal(out["sum"], x + y) and np.array_equal(out["prod"], x * y)
    assert f(x[:3], y[:3])["sum"].tolist() == [0.0, 2.0, 6.0]
    assert len(traces) == 1
    with pytest.raises(ParameterError, match="common, non-zero leading length"):
        f(x, y[:5])
    with pytest.raises(ParameterError, match="chunk_size"):
        design.batch_map(one, chunk_size=0)


def test_array_config_and_plain_config(r45):
    a = design.array_config(r45)
    lum = a["imager"]["display"]["luminance_fL"]
    assert isinstance(lum, jax.Array) and lum.dtype == jnp.float64 and lum.ndim == 0
    assert a["name"] == r45["name"] and a["ranges"] == r45["ranges"]
    assert design.plain_config(a) == r45


@pytest.mark.slow
def test_other_constraint_numbers_reuse_the_compiled_model(r45):
    """Two problems that differ only in a coupling's and a constraint's numbers: the second
    traces nothing (value_batch and value), and its own numbers are the ones used."""
    traces = []

    def lum_follows(get, k):
        traces.append(k)  # runs while tracing only
        return k * get(MAG)

    def problem(k, lo):
        return design.Problem(r45, "probability@2.0", [MAG], bounds={MAG: (2.0, 40.0)},
                              constraints=[design.Coupling("L = k SMAG", LUM, lum_follows,
                                                           (MAG,), (k,)),
                                           design.bound_constraint(MAG, lo, 30.0)])

    a, b = problem(0.5, 2.0), problem(0.8, 3.0)
    assert a.spec.constraints[0].describe != b.spec.constraints[0].describe
    mags = [5.0, 10.0]
    va = a.value_batch(mags, chunk_size=2)
    n = len(traces)
    vb = b.value_batch(mags, chunk_size=2)
    assert n >= 1 and len(traces) == n  # b ran a's executable
    pa = a.value([10.0])
    n = len(traces)
    pb = b.value([10.0])
    assert len(traces) == n
    assert pa == pytest.approx(va[1], rel=1e-12) and pb == pytest.approx(vb[1], rel=1e-12)
    assert not np.allclose(va, vb)  # L = 0.8 SMAG is brighter than 0.5 SMAG
    # b's coupling numbers are the ones used: the same as a fixed luminance of 0.8 x 10 fL
    fixed = design.Problem(set_value(r45, LUM, 8.0), "probability@2.0", [MAG],
                           bounds={MAG: (2.0, 40.0)})
    assert fixed.value([10.0]) == pytest.approx(pb, rel=1e-12)


def test_gradient_passes_are_equal_and_padding_is_dropped(monkeypatch):
    monkeypatch.setattr(problem_module, "GRADIENT_VMAP_WIDTH", 4)
    assert [design.gradient_pass_width(n) for n in (1, 4, 5, 9, 10, 12)] == [1, 4, 3, 3, 4, 4]
    seen = []

    def fn(x):
        seen.append(x.shape)  # traced once per pass shape
        return {"v": jnp.sum(x**2), "g": 2.0 * x}

    xs = jnp.arange(30.0).reshape(10, 3)
    out = jax.jit(design.in_gradient_passes(fn))(xs)
    assert out["v"].shape == (10,) and out["g"].shape == (10, 3)
    np.testing.assert_array_equal(np.asarray(out["v"]), np.sum(np.asarray(xs) ** 2, axis=1))
    np.testing.assert_array_equal(np.asarray(out["g"]), 2.0 * np.asarray(xs))
    assert seen == [(3,)]  # one vmapped body: no separate remainder pass


def _boost_kept(spec):
    """Whether the Boost component of each post-noise chain survives the structure."""
    from ttpjax.mtf import Boost
    from ttpjax.system import CHAINS

    sc = problem_module.design_scenario(
        problem_module.design_config(jnp.asarray([2.0]), load_config("exp25-mwir"), spec),
        dataclasses.replace(spec, structure=None))
    system = ttpjax.performance.as_system(sc.imager)
    masks = dict(zip(CHAINS, spec.structure[0]))
    return [masks[k][i] for k in ("h_post", "v_post")
            for i, c in enumerate(getattr(system, k)) if isinstance(c, Boost)]


def test_structure_keeps_what_the_free_parameters_touch():
    """exp25-mwir has boost gain 1 and no jitter: with the F-number free, the boost and the
    jitter leave the traced model and no peak search is needed; with the boost gain free
    (even at its start of 1) the boost stays and both chains get the peak search."""
    cfg = load_config("exp25-mwir")
    fixed = design.Problem(cfg, "range@0.5", ["imager.f_number"]).spec
    assert _boost_kept(fixed) == [False, False] and fixed.structure[2] == (False, False)
    free = design.Problem(cfg, "range@0.5", ["imager.boost_gain"],
                          bounds={"imager.boost_gain": (1.0, 4.0)}).spec
    assert free.structure[2] == (True, True)
    masks = dict(zip(("h_pre", "h_post", "v_pre", "v_post"), free.structure[0]))
    assert sum(masks["h_post"]) == sum(fixed.structure[0][1]) + 1


@pytest.mark.slow
def test_gradient_at_an_identity_start_matches_central_differences():
    """d R50 / d boost gain at gain 1 (where the boost is identically 1 but its derivative is
    not 0) against central differences of the objective."""
    cfg = load_config("exp25-mwir")
    prob = design.Problem(cfg, "range@0.5", ["imager.boost_gain"],
                          bounds={"imager.boost_gain": (1.0, 4.0)})
    v, g = prob.value_and_grad([1.0])
    h = 1e-4
    fd = (prob.value([1.0 + h]) - v) / h  # one-sided: the gain cannot go below 1
    assert g[0] != 0.0 and g[0] == pytest.approx(fd, rel=2e-3)
