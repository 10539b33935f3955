"""Property-based robustness over every non-generic imager type.

tests/imagers/test_generic.py does this for the generic imager; here every other type in
``ttpjax.imagers.REGISTRY`` is drawn from its own documented domain: every non-zero scalar
float of the scenario's ``[imager]`` table, log-uniform over ``design.default_bounds``
(start / 10 .. start x 10 clipped to the front end's DOMAIN / display / observer Param
tables and the design layer's physical limits), narrowed where the endpoint alone fails
validation (e.g. SCN_TMP tied to the target). Designs that the validators reject, or whose
display luminance leaves the eye model's 0.001-1000 fL range, are discarded.

For every design (values over 8 ranges, Jacobian with respect to the type's CASES
parameters of tests/imagers/test_gradients.py, one jacfwd compile per type shared with the
gradient tests):

* P, TTP_H, TTP_V, N, SRR_H, SRR_V and CTF_sys are finite and so are the derivatives of P,
  TTP, SRR_H, SRR_V and ln CTF_sys (H, V) at a mid-range distance;
* 0 <= P <= 1 and P does not increase with range; TTP_H, TTP_V, SRR >= 0;
* CTF_sys >= naked-eye CTF / |MTF_sys| (H and V) wherever the system passes signal;
* more noise (the type's NOISE knob) never raises P;
* the first designs generated are checked against the numpy reference path.

R50 (range at P = 0.5, implicit-function derivative) is finite with a finite gradient and
P(R50) = 0.5, or, when P = 0.5 lies outside the range bracket, the nearer bracket end with
gradient 0: a separate compile per type, ``slow``, for three distinct code paths (the
report 4.5 imager's out-of-bracket case runs by default in tests/test_performance.py).

Measured parity on the generated designs (worst P absolute, TTP relative): reflective
2e-8, 2.5e-9; thermal 1.4e-7, 8e-9; laser-gated 1e-8, 2.5e-9; i2-direct 1e-8, 2.3e-8;
i2-ccd 1.7e-6, 2.9e-6; ebccd 2.1e-7, 1.6e-7 (tolerances: ``PARITY``).

The default run checks the thermal type, whose Jacobian compile the default gradient test
shares; the other types and R50 are ``slow``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from tests.imagers.test_gradients import (
    CASES,
    OUTPUTS,
    RANGE_FACTORS,
    config_for,
    jax_outputs,
    jax_r50,
    ranges_for,
    reference_performance,
)
from ttpjax import design, scenarios
from ttpjax.params import ParameterError
from ttpjax.performance import LUMINANCE_VALID_FL

KINDS = ("reflective", "i2-direct", "i2-ccd", "ebccd", "thermal", "laser-gated")
DEFAULT_KIND = "thermal"

# kind -> (path, sign): multiplying the value by k**sign (k > 1) adds noise and nothing else.
NOISE = {
    "reflective": ("imager.read_noise_electrons", 1),
    "i2-direct": ("imager.noise_factor", 1),
    "i2-ccd": ("imager.read_noise_electrons", 1),
    "ebccd": ("imager.read_noise_electrons", 1),
    "thermal": ("imager.dstar_cm_sqrtHz_per_W", -1),
    "laser-gated": ("imager.speckle_contrast", 1),
}

# JAX vs reference on generated designs: (P absolute, TTP relative) and why. The generic
# parity registry (tests/reference/test_parity.py) gives 2e-5 on P and 5e-5 on TTP for the
# core; the front ends add nothing measurable (the reflective and intensifier spectral
# integrals are exact on both paths and agree to rounding: tests/test_spectra.py).
PARITY = {
    "reflective": (2e-5, 5e-5, "core registry"),
    "thermal": (2e-5, 5e-5, "core registry"),
    "laser-gated": (2e-5, 5e-5, "core registry"),
    "i2-direct": (2e-5, 5e-5, "core registry"),
    "i2-ccd": (2e-5, 5e-5, "core registry"),
    "ebccd": (2e-5, 5e-5, "core registry"),
}
PARITY_DESIGNS = 2  # first generated designs per type checked against the reference
R50_BRACKET = (1e-3, 1e3)  # km, the range bracket of jax_r50


def domain(kind):
    """(base config, [(path, low, high)]): every positive scalar float of the imager
    section with its log-uniform draw range."""
    base = config_for(kind)
    out = []
    for path in design.numeric_paths(base):
        x0 = float(design.get_value(base, path))
        if not x0 > 0.0:
            continue  # a switch or a hard bound (0 = none / derived)
        lo, hi = design.default_bounds(base, path)
        lo, hi = _valid_end(base, path, x0, lo), _valid_end(base, path, x0, hi)
        if hi > lo:
            out.append((path, lo, hi))
    return base, out


def _valid_end(base, path, x0, end):
    """``end`` moved geometrically towards x0 until that change alone validates."""
    for _ in range(6):
        try:
            scenarios.validate_config(design.set_value(base, path, end))
            return end
        except ParameterError:
            end = math.sqrt(end * x0)
    return x0


def draw(base, table, us):
    cfg = base
    for (path, lo, hi), u in zip(table, us):
        cfg = design.set_value(cfg, path, lo * (hi / lo) ** u)
    return cfg


def noise_pair(cfg, kind, factor):
    """(quieter, noisier) configs differing only in the NOISE knob, both valid."""
    path, sign = NOISE[kind]
    x = float(design.get_value(cfg, path))
    for quiet, loud in ((x, x * factor ** sign), (x * factor ** -sign, x)):
        pair = [design.set_value(cfg, path, v) for v in (quiet, loud)]
        try:
            return tuple(scenarios.validate_config(c) for c in pair)
        except ParameterError:
            continue
    return None


def _theta(cfg, paths):
    return np.array([float(design.get_value(cfg, p)) for p in paths])


def _finite(a):
    return bool(np.all(np.isfinite(np.asarray(a, float))))


def check_properties(kind, cfg, factor, store=None):
    """Every property of the module docstring for one validated design."""
    paths = CASES[kind]["params"]
    jac, aux = jax_outputs(cfg, paths, _theta(cfg, paths))
    lum = float(aux["luminance_fL"])
    lo, hi = LUMINANCE_VALID_FL
    assume(lo <= lum <= hi)  # outside it the eye model is extrapolated (ModelValidityWarning)
    perf = aux["perf"]
    p = np.asarray(perf.probability)
    assert _finite(p) and np.all((p >= 0.0) & (p <= 1.0)), p
    assert np.all(np.diff(p) <= 1e-9), f"P increases with range: {p}"
    for name in ("ttp_h", "ttp_v", "ttp", "n_sampled", "srr_h", "srr_v"):
        a = np.asarray(getattr(perf, name))
        assert _finite(a) and np.all(a >= 0.0), (name, a)
    assert _finite(aux["y"]), dict(zip(OUTPUTS, np.asarray(aux["y"])))
    assert _finite(jac), {o: jac[i] for i, o in enumerate(OUTPUTS)}
    for d in ("h", "v"):
        ctf, h = np.asarray(aux[f"ctf_{d}"]), np.asarray(aux[f"mtf_{d}"])
        assert np.all(np.isfinite(ctf)) and np.all(ctf > 0.0)
        ok = (h > 1e-12) & (ctf < 1e300)
        naked = np.asarray(aux["ctf_eye"])[ok] / h[ok]
        assert np.all(ctf[ok] >= naked * (1.0 - 1e-12)), d
    pair = noise_pair(cfg, kind, factor)
    if pair is not None:
        quiet, loud = (np.asarray(jax_outputs(c, paths, _theta(c, paths))[1][
            "perf"].probability) for c in pair)
        assert np.all(loud <= quiet + 1e-12), (quiet, loud)
    if store is not None:
        store["checked"] += 1
        store["noise"] += pair is not None
        if len(store["parity"]) < PARITY_DESIGNS and np.any((p > 0.05) & (p < 0.95)):
            store["parity"].append((cfg, p, np.asarray(perf.ttp)))


def check_parity(kind, designs):
    """JAX P and TTP of generated designs against the reference path (default quadrature)
    at the two of the 8 ranges where P is nearest 0.5."""
    assert designs, "no generated design with P mid-range at any of the ranges"
    atol_p, rtol_ttp, _ = PARITY[kind]
    ranges = ranges_for(kind)
    for cfg, p, ttp in designs:
        idx = sorted(np.argsort(np.abs(p - 0.5))[:2])
        ref = reference_performance(cfg, ranges[idx])
        rel = np.abs(ttp[idx] - ref["ttp"]) / np.maximum(ref["ttp"], 1e-300)
        print(f"  parity: P {p[idx]} vs {ref['probability']}, TTP rel {np.max(rel):.1e}")
        np.testing.assert_allclose(p[idx], ref["probability"], atol=atol_p, rtol=0)
        np.testing.assert_allclose(ttp[idx], ref["ttp"], rtol=rtol_ttp, atol=1e-9)


def run(kind, examples):
    base, table = domain(kind)
    assert len(table) >= 8, table  # the draw covers the front end, not just a few keys
    store = {"checked": 0, "noise": 0, "parity": []}

    @settings(max_examples=examples, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    @given(st.lists(st.floats(0.0, 1.0), min_size=len(table), max_size=len(table)),
           st.floats(1.1, 10.0))
    def check(us, factor):
        try:
            cfg = scenarios.validate_config(draw(base, table, us))
        except ParameterError:
            assume(False)  # outside the documented domain (e.g. detector > pitch)
        check_properties(kind, cfg, factor, store)

    check()
    print(f"{kind}: {store['checked']} designs checked ({store['noise']} with the noise "
          f"pair), {len(store['parity'])} against the reference")
    assert store["checked"] >= examples // 2 and store["noise"] >= 1, store
    check_parity(kind, store["parity"])


@pytest.mark.slow
def test_properties_thermal():
    """Default run: the thermal type (lwir-staring's domain)."""
    run(DEFAULT_KIND, 6)


@pytest.mark.slow
@pytest.mark.parametrize("kind", [k for k in KINDS if k != DEFAULT_KIND])
def test_properties_every_imager_type(kind):
    run(kind, 8)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["thermal", "i2-ccd", "laser-gated"])
def test_r50_and_its_gradient_are_finite(kind):
    """R50 and d R50 / d theta finite on generated designs (3; at least one must be
    bracketed; measured: 3, 3 and 2 of 3 for thermal, i2-ccd, laser-gated). Three code
    paths: a fixed System with no enhancement (thermal), the display-contrast mode whose
    kappa changes with range (i2-ccd), and a range-dependent System (laser-gated). R50 is
    cross-checked against P: P(R50) = 0.5 within the JAX model; outside the bracket it is
    the nearer end with gradient 0."""
    base, table = domain(kind)
    paths = CASES[kind]["params"]

    @settings(max_examples=3, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    @given(st.lists(st.floats(0.0, 1.0), min_size=len(table), max_size=len(table)))
    def check(us):
        try:
            cfg = scenarios.validate_config(draw(base, table, us))
        except ParameterError:
            assume(False)
        theta = _theta(cfg, paths)
        ends = np.geomspace(R50_BRACKET[0], R50_BRACKET[1], len(RANGE_FACTORS))
        p = np.asarray(jax_outputs(cfg, paths, theta, ranges=ends)[1]["perf"].probability)
        r50, g = jax_r50(cfg, paths, theta)
        assert math.isfinite(r50) and r50 > 0.0 and _finite(g), (r50, g)
        if not p[0] >= 0.5 > p[-1]:
            # P = 0.5 outside the bracket: the nearer end, gradient 0 (documented)
            end = R50_BRACKET[0] if p[0] < 0.5 else R50_BRACKET[1]
            assert r50 == pytest.approx(end, rel=1e-9) and np.all(g == 0.0), (r50, g)
            outside.append(r50)
            return
        _, aux = jax_outputs(cfg, paths, theta, ranges=np.full(len(RANGE_FACTORS), r50))
        assert float(aux["y"][0]) == pytest.approx(0.5, abs=1e-6)  # P(R50) = 0.5
        inside.append(r50)

    inside, outside = [], []
    check()
    print(f"{kind}: R50 = {inside} km (and {len(outside)} outside the bracket)")
    assert inside
