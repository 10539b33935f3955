"""Batched objective evaluation (``Problem.value_batch``,
``ttpjax.objective_batch``, ``design.batch_map``), band-limited objective terms, and
constraint numbers as traced arguments (a constraint with other numbers reuses the compiled
model and search).

The fast tests compile only P-at-one-range models of report-4.5 (about 1 s each) or a toy
stand-in for the model; the real thermal search is ``slow``.
"""

import re

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ttpjax
import ttpjax.solvers as opt_module
from ttpjax import design
from ttpjax.params import ParameterError
from ttpjax.performance import range_at_probability
from ttpjax.scenarios import build, load_config

MAG = "imager.display.magnification"
LUM = "imager.display.luminance_fL"
PITCH_H = "imager.sample_pitch_h_mrad"


@pytest.fixture(scope="module")
def r45():
    return load_config("report-4.5")


_COMPILES = []
_LISTENING = []


def _backend_compiles():
    """The running list of XLA backend compile times (one entry per compile)."""
    if not _LISTENING:
        jax.monitoring.register_event_duration_secs_listener(
            lambda name, secs, **_: _COMPILES.append(secs)
            if name.endswith("backend_compile_duration") else None)
        _LISTENING.append(True)
    return _COMPILES


# --------------------------------------------------------------------------- batches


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

    monkeypatch.setattr(design, "_batch_values", no_compile)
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
    monkeypatch.setattr(opt_module, "Problem", no_compile)  # objective_batch: not even set up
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


# --------------------------------------------------------------------------- band limits


def test_band_limited_terms_match_evaluate(r45):
    """``band<=half-sample`` cuts the TTP bands at 0.5 / sample pitch (H and V each), as
    ``ttpjax.evaluate(band_limit_h, band_limit_v)``; a number cuts both at that frequency;
    the cut follows a free sample pitch, with an exact gradient."""
    cfg = design.set_value(r45, PITCH_H, 0.3)  # half-sample 1.67 cy/mrad: inside the band
    sc = build(cfg)
    hs_h, hs_v = 0.5 / 0.3, 0.5 / cfg["imager"]["sample_pitch_v_mrad"]
    kw = dict(atmosphere=sc.atmosphere, enhancement=sc.enhancement)

    def p_at_2km(**limits):
        return float(ttpjax.evaluate(sc.imager, sc.target, sc.task, jnp.array([2.0]), **kw,
                                     **limits).probability[0])

    free, cut = p_at_2km(), p_at_2km(band_limit_h=hs_h, band_limit_v=hs_v)
    assert cut < free - 0.01
    value = design.objective_value
    assert float(value(sc, "probability@2")) == pytest.approx(free, rel=1e-12)
    assert float(value(sc, "probability@2[band<=half-sample]")) == pytest.approx(cut, rel=1e-12)
    assert float(value(sc, "probability@2[band<=1000]")) == pytest.approx(free, rel=1e-12)
    assert float(value(sc, "probability@2[band<=1.2]")) < cut
    r_cut, ok = range_at_probability(sc.imager, sc.target, sc.task, 0.5, **kw,
                                     band_limit_h=hs_h, band_limit_v=hs_v)
    assert bool(ok)
    assert float(value(sc, "range@0.5[band<=half-sample]")) == pytest.approx(float(r_cut),
                                                                              rel=1e-10)
    prob = design.Problem(cfg, "probability@2[band<=half-sample]", [PITCH_H],
                          bounds={PITCH_H: (0.2, 0.45)})
    v, g = prob.value_and_grad()
    assert v == pytest.approx(cut, rel=1e-12)
    h = 1e-6
    fd = (prob.value([0.3 + h]) - prob.value([0.3 - h])) / (2 * h)
    assert np.isfinite(g[0]) and g[0] == pytest.approx(fd, rel=1e-4)
    # and through R(P = 0.5): the band limit is part of the implicit derivative's model
    prob = design.Problem(cfg, "range@0.5[band<=half-sample]", [PITCH_H],
                          bounds={PITCH_H: (0.2, 0.45)})
    v, g = prob.value_and_grad()
    assert v == pytest.approx(float(r_cut), rel=1e-10)
    fd = (prob.value([0.3 + h]) - prob.value([0.3 - h])) / (2 * h)
    assert np.isfinite(g[0]) and g[0] == pytest.approx(fd, rel=1e-4)


def test_half_sample_band_needs_one_sample_pitch(r45):
    """An unsampled or range-dependent imager has no half-sample frequency: a clear error
    when the problem is set up, not inside a trace; the reference path has no band limit."""
    with pytest.raises(ParameterError, match="not sampled"):
        design.Problem(load_config("i2-goggle-starlight"), "range@0.5[band<=half-sample]",
                       ["target.size_m"])
    with pytest.raises(ParameterError, match="range dependent"):
        design.Problem(load_config("lrg-speckle"), "probability@1[band<=half-sample]",
                       ["target.size_m"])
    with pytest.raises(ParameterError, match="has a band limit"):
        design.reference_objective(r45, "range@0.5[band<=3]")


# --------------------------------------------------------------------------- traced numbers


def test_constraint_numbers_are_not_part_of_the_structure():
    """Same constructor and paths, other numbers: the same static part (the jit cache key)
    and pytree structure, different array leaves."""
    pairs = [(design.min_field_of_view(30.0), design.min_field_of_view(35.0)),
             (design.max_array_size(1024), design.max_array_size(2048)),
             (design.max_aperture(10.0), design.max_aperture(12.0)),
             (design.fixed_aperture(11.0), design.fixed_aperture(12.0)),
             (design.fixed_focal_length(20.0), design.fixed_focal_length(25.0)),
             (design.aperture_penalty(0.1), design.aperture_penalty(0.3)),
             (design.bound_constraint("imager.f_number", 1.0, 4.0),
              design.bound_constraint("imager.f_number", 1.5, 3.0))]
    for a, b in pairs:
        (dyn_a, static_a), (dyn_b, static_b) = (eqx.partition(c, eqx.is_array) for c in (a, b))
        assert static_a == static_b and hash(static_a) == hash(static_b), a.name
        assert jax.tree_util.tree_structure(a) == jax.tree_util.tree_structure(b)
        leaves_a, leaves_b = jax.tree.leaves(dyn_a), jax.tree.leaves(dyn_b)
        assert leaves_a and not all(np.array_equal(x, y) for x, y in zip(leaves_a, leaves_b))
    assert design.min_field_of_view(35.0).describe.endswith(">= 35 mrad")
    assert design.bound_constraint("imager.f_number", 1.5, 3.0).describe == \
        "1.5 <= imager.f_number <= 3"
    other_path = design.min_field_of_view(30.0, pixels="imager.pixels_h")
    assert eqx.partition(other_path, eqx.is_array)[1] != \
        eqx.partition(design.min_field_of_view(30.0), eqx.is_array)[1]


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
    fixed = design.Problem(design.set_value(r45, LUM, 8.0), "probability@2.0", [MAG],
                           bounds={MAG: (2.0, 40.0)})
    assert fixed.value([10.0]) == pytest.approx(pb, rel=1e-12)


def test_other_constraint_numbers_reuse_the_compiled_search(monkeypatch):
    """Through ttpjax.optimize with the model replaced by a toy (maximise the focal length;
    F# free at a fixed 11 cm aperture, so the minimum-FOV constraint is active at
    F# = 256 x 30 um x 0.1 / (11 cm x FOV)): a second search with another minimum FOV and
    another aperture traces neither the model nor the search loop, and finds its own
    optimum (the augmented Lagrangian ends within ~3e-4 of the constraint here)."""
    model_traces, loop_traces = [], []

    def toy_objective(cfg, objective, grid):
        model_traces.append(1)
        return cfg["imager"]["focal_length_cm"] / 22.0

    run_one = opt_module._run_one

    def counted_run_one(*a, **k):
        loop_traces.append(1)
        return run_one(*a, **k)

    monkeypatch.setattr(opt_module, "_build", lambda cfg: cfg)
    monkeypatch.setattr(opt_module, "objective_value", toy_objective)
    monkeypatch.setattr(opt_module, "_run_one", counted_run_one)
    monkeypatch.setattr(opt_module, "_EXECUTABLES", {})  # the toy's, dropped afterwards
    cfg = load_config("exp25-mwir")
    counts = []
    # an objective no real test uses: the toy's traces are cached under its own key
    for fov, d in ((30.0, 11.0), (36.0, 10.0)):
        r = ttpjax.optimize(cfg, "probability@9.87654", ["imager.f_number"],
                            bounds={"imager.f_number": (0.8, 6.0)},
                            constraints=[design.fixed_aperture(d), design.min_field_of_view(fov)])
        assert r.converged, r.status
        assert r.optimal["imager.f_number"] == pytest.approx(768.0 / (d * fov), rel=1e-3)
        assert abs(r.constraints["minimum field of view"]) < 1e-3
        counts.append((len(model_traces), len(loop_traces)))
    assert counts[0][0] >= 1 and counts[0][1] >= 1
    assert counts[1] == counts[0], counts


@pytest.mark.slow
def test_thermal_search_with_another_fov_compiles_nothing():
    """The real model: R50 of exp25-mwir over F# at a fixed 11 cm aperture, minimum FOV 30
    then 33 mrad (active: F# = 768 / (11 FOV)): the second search compiles nothing."""
    compiles = _backend_compiles()
    cfg = load_config("exp25-mwir")
    new = []
    for fov in (30.0, 33.0):
        n0 = len(compiles)
        r = ttpjax.optimize(cfg, "range@0.5", ["imager.f_number"],
                            bounds={"imager.f_number": (0.8, 6.0)}, max_steps=30,
                            constraints=[design.fixed_aperture(11.0),
                                         design.min_field_of_view(fov)])
        new.append(len(compiles) - n0)
        assert r.converged, r.status
        assert r.optimal["imager.f_number"] == pytest.approx(768.0 / (11.0 * fov), rel=1e-4)
    assert new[0] > 0 and new[1] == 0, new


def test_gradient_passes_are_equal_and_padding_is_dropped(monkeypatch):
    monkeypatch.setattr(design, "GRADIENT_VMAP_WIDTH", 4)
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
