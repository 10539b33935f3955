"""Checks of the numpy/scipy reference path (ttpjax/reference) against the report's public
numbers (docs/model.md section 9) and against brute-force integration; plus jax isolation."""

from __future__ import annotations

import ast
import math
import pathlib
import subprocess
import sys
import textwrap
from decimal import ROUND_HALF_UP, Decimal

import numpy as np
import pytest

import ttpjax.reference.model as refmodel
from ttpjax.reference import (
    ReferenceSystem,
    bandpass,
    barten_ctf,
    chance_correct,
    contrast_at_range,
    ctf_eye,
    eye_integration_time_s,
    eye_mtf,
    performance,
    pupil_diameter_mm,
    range_at_probability,
    report_4_5_spec,
    ttpf,
)

REF_DIR = pathlib.Path(refmodel.__file__).resolve().parent

# --------------------------------------------------------------------------- MTF factory
# ttpjax/reference/mtf.py is written elsewhere; until it exists, a tiny local fallback
# (gaussian, detector, boost only) stands in so that these tests still run.
try:
    from ttpjax.reference.mtf import from_spec as _from_spec  # noqa: F401

    HAVE_MTF = True
except ImportError:  # pragma: no cover - only before mtf.py exists
    HAVE_MTF = False


def _fallback_from_spec(spec):
    kind = spec["kind"]
    if kind == "gaussian":
        s = float(spec["sigma_mrad"])
        return lambda f: np.exp(-2.0 * np.pi**2 * s**2 * np.abs(f) ** 2)
    if kind == "detector":
        w = float(spec["width_mrad"])
        return lambda f: np.sinc(np.abs(f) * w)
    if kind == "boost":
        g, p = float(spec["gain"]), float(spec["pitch_mrad"])
        return lambda f: 1.0 + (g - 1.0) * np.sin(np.pi * p * np.abs(f)) ** 2
    raise ValueError(kind)


@pytest.fixture(autouse=True)
def _mtf_factory(monkeypatch):
    if not HAVE_MTF:
        monkeypatch.setattr(refmodel, "_MTF_FACTORY", _fallback_from_spec)
    yield


def printed(value, text):
    """Round value to the digits printed in text (e.g. '.0062', '5.9E-03', '0.90')."""
    quantum = Decimal(1).scaleb(Decimal(text).as_tuple().exponent)
    return Decimal(repr(float(value))).quantize(quantum, rounding=ROUND_HALF_UP)


def assert_printed(value, text, what=""):
    assert printed(value, text) == Decimal(text), f"{what}: {value!r} does not print as {text}"


# --------------------------------------------------------------------------- Table 4.1
# frequency, CTFsys, CTFeye, Heye, Hsys, Hpost, QH (TR-230.txt lines 1720-1745)
TABLE_4_1 = """
0.5 .0062 5.9E-03 0.90 0.98 0.99 .67
1 .0039 3.4E-03 0.80 0.93 0.97 .98
1.5 .0035 2.8E-03 0.72 0.85 0.92 1.04
2 .0037 2.7E-03 0.64 0.76 0.87 .97
2.5 .0044 2.7E-03 0.58 0.65 0.80 .83
3 .0057 2.9E-03 0.52 0.53 0.73 .68
3.5 .0078 3.2E-03 0.46 0.42 0.65 .54
4 .011 3.6E-03 0.41 0.33 0.57 .42
4.5 .017 4.1E-03 0.37 0.24 0.49 .32
5 .027 4.6E-03 0.33 0.17 0.42 .25
5.5 .043 5.1E-03 0.30 0.12 0.35 .19
6 .072 5.8E-03 0.27 0.08 0.28 .14
6.5 .13 6.5E-03 0.24 5.2E-02 0.23 .10
7 .23 7.3E-03 0.21 3.2E-02 0.18 .08
7.5 .42 8.2E-03 0.19 0.019 0.14 .06
"""


@pytest.fixture(scope="module")
def sys45():
    if not HAVE_MTF:  # module-scoped fixture cannot use monkeypatch
        return ReferenceSystem(report_4_5_spec(), mtf_factory=_fallback_from_spec)
    return ReferenceSystem(report_4_5_spec())


def test_table_4_1_every_row(sys45):
    s = sys45
    rows = [line.split() for line in TABLE_4_1.strip().splitlines()]
    assert len(rows) == 15
    for row in rows:
        xi = float(row[0])
        got = [
            s.ctf_sys_h(xi),
            s.naked_eye_ctf(xi),
            s.eye_mtf(xi),
            s.mtf_sys_h(xi),
            s.h_post(xi),
            s.qh(xi),
        ]
        for name, value, text in zip(["CTFsys", "CTFeye", "Heye", "Hsys", "Hpost", "QH"], got,
                                     row[1:]):
            assert_printed(value, text, f"xi={xi} {name}")
    assert_printed(s.qv(), "3.2", "QV")
    # symmetric example: the vertical CTF equals the horizontal one
    assert s.ctf_sys_v(3.0) == pytest.approx(s.ctf_sys_h(3.0), rel=1e-12)
    assert s.peak_gain() == 1.0


def test_table_4_1_qv_closed_form(sys45):
    # QV = 2 int_0^inf exp(-0.07 eta^2 - 0.44 eta) d eta, closed form via erfc
    from scipy.special import erfc

    a, b = 0.07, 0.44
    exact = 2.0 * 0.5 * math.sqrt(math.pi / a) * math.exp(b * b / (4 * a)) * erfc(
        b / (2 * math.sqrt(a)))
    assert sys45.qv() == pytest.approx(exact, rel=1e-9)


# --------------------------------------------------------------------------- eye
def test_pupil_table_e1():
    printed_mm = ["7.0", "6.2", "5.6", "4.9", "4.2", "3.6", "3.0", "2.5"]
    for logl, text in zip(range(-4, 4), printed_mm):
        d = pupil_diameter_mm(10.0**logl, eyes=1)
        if logl == -2:
            # The Appendix E formula gives 5.536 mm here, which prints as 5.5, not the
            # table's 5.6 (no reading of the constants fixes this row alone: with 12.23
            # every row is off by ~1 mm). Every other row reproduces to 0.1 mm.
            assert abs(d - 5.6) < 0.07
            continue
        assert_printed(d, text, f"log fL {logl}")
    assert pupil_diameter_mm(1.0, eyes=2) == pytest.approx(pupil_diameter_mm(1.0, eyes=1) - 0.5)


def test_eye_helpers():
    assert_printed(eye_integration_time_s(5.0), "0.0673", "t_eye")
    assert bandpass(1.0) == 1.0
    assert bandpass(math.e) == pytest.approx(math.exp(-2.2))
    assert bandpass(0.0) == 0.0
    f = np.array([0.05, 0.3, 1.0])
    assert np.allclose(ctf_eye(f, 10.0, 8.0, 1, "barten"),
                       math.sqrt(2.0) * ctf_eye(f, 10.0, 8.0, 2, "barten"))
    u, L, w = 5.0, 34.26, 8.0  # direct Appendix E evaluation, squared (1 + u/3) form
    a = 540 * (1 + 0.7 / L) ** -0.2 / (1 + 12 / (w * (1 + u / 3) ** 2))
    b = 0.3 * (1 + 100 / L) ** 0.15
    assert barten_ctf(u, L, w) == pytest.approx(1 / (a * u * math.exp(-b * u)
                                                      * math.sqrt(1 + 0.06 * math.exp(b * u))))
    assert ctf_eye(u / 17.453292519943295, 10.0, w, 2, "barten") == pytest.approx(
        barten_ctf(u, L, w))
    assert eye_mtf(0.5, 5.0, 2, "fit-5fl") == pytest.approx(math.exp(-1.1))
    m = eye_mtf(np.array([0.0, 0.5, 1.0, 2.0]), 5.0, 2, "appendix-e")
    assert m[0] == 1.0 and np.all(np.diff(m) < 0)


# --------------------------------------------------------------------------- atmosphere
def test_sgr_check_values():
    beta = -math.log(0.9)
    table = {1: ["0.9", "0.81", "0.590", "0.349"], 3: ["0.75", "0.587", "0.325", "0.151"],
             25: ["0.265", "0.146", "0.0545", "0.0210"]}
    for sgr, texts in table.items():
        for r, text in zip([1, 2, 5, 10], texts):
            assert_printed(contrast_at_range(1.0, r, beta, sgr), text, f"SGR {sgr} R {r}")


def test_thermal_contrast_example_9_3_2():
    # 2 K target, SCN_TMP 10 K, tau 0.7 per km, 4 km: (0.7)^4 * 2 / 20 ~ 0.024
    c = contrast_at_range(2.0 / (2 * 10.0), 4.0, -math.log(0.7), 1.0)
    assert_printed(c, "0.024", "thermal contrast")
    # with enhancement SCN_TMP -> 5 x apparent temperature = 2.4 K, display contrast 0.1
    dt = 2.0 * 0.7**4
    assert_printed(5 * dt, "2.4", "SCN_TMP") and assert_printed(dt / (2 * 5 * dt), "0.1", "C")


# --------------------------------------------------------------------------- TTPF, chance
def test_ttpf_default_values():
    for x, text in [(0.5, "0.2442"), (1.0, "0.5"), (2.0, "0.7989")]:
        assert_printed(ttpf(x, "default"), text, f"TTPF({x})")
        assert_printed(ttpf(x * 14.5, "default", v50=14.5), text, f"TTPF({x}) v50")
    assert ttpf(20.8 + 2.6, "appendix-a", 20.8) == pytest.approx(0.5)
    assert ttpf(1.0, "appendix-a", 20.8) == 0.0
    assert ttpf(6.98 + 1.6, "johnson", 6.98) == pytest.approx(0.5)
    assert ttpf(28.0, "appendix-d", 28.0) == pytest.approx(0.5)
    r = 2.0  # appendix-d exponent 1.33 + 0.23 r
    assert ttpf(r, "appendix-d") == pytest.approx(r ** 1.79 / (1 + r ** 1.79))
    with pytest.raises(ValueError):
        ttpf(1.0, "nope")


def test_chance_correct():
    assert chance_correct(0.5, 0.25, True) == pytest.approx(0.5 * 0.65 + 0.25)
    assert chance_correct(0.5, 0.25, 0.1) == pytest.approx(0.5 * 0.65 + 0.25)
    assert chance_correct(0.5, 0.25, False) == pytest.approx(0.625)
    assert chance_correct(1.0, 1 / 12, 0.0) == pytest.approx(1.0)


# --------------------------------------------------------------------------- bands, TTP
def _noiseless_spec(**kw):
    spec = {
        "h_pre": [{"kind": "detector", "width_mrad": 0.5}], "h_post": [],
        "v_pre": [{"kind": "gaussian", "sigma_mrad": 0.1}], "v_post": [], "noise": [],
        "luminance_fL": 10.0, "glare_fL": 0.0, "magnification": 2.0, "contrast_gain": 1.0,
        "sample_pitch_h_mrad": None, "sample_pitch_v_mrad": None,
        "observer": {"field_deg": 10.0, "eyes": 2, "ctf_model": "barten",
                     "mtf_model": "appendix-e"},
    }
    spec.update(kw)
    return spec


def _brute_ttp(s, C, direction="h", top=40.0, n=2_000_001, band_limit=None):
    x = np.linspace(1e-7, top, n)
    h = s.mtf_sys_h(x) if direction == "h" else s.mtf_sys_v(x)
    with np.errstate(divide="ignore"):
        ctf = s.naked_eye_ctf(x) / (s.m_dsp * np.abs(h)) / (s.contrast_gain * s.peak_gain())
    ok = ctf < C
    if band_limit is not None:
        ok &= x <= band_limit
    return np.trapezoid(np.where(ok, np.sqrt(C / np.where(ok, ctf, 1.0)), 0.0), x)


def test_multiple_bands_and_johnson():
    s = ReferenceSystem(_noiseless_spec())
    C = 0.5
    bands = s.bands("h", C)
    assert len(bands) == 2  # main lobe and first sinc side lobe (zero at 1/w = 2 cy/mrad)
    assert bands[0][1] < 2.0 < bands[1][0]
    assert bands[0][0] < 1e-3 * s.magnification  # lower edge below the 1e-3 eye-space scan
    for lo, hi in bands:
        for edge in (lo, hi):
            assert s.ctf_sys_h(edge) == pytest.approx(C, rel=1e-9)
    assert s.ttp_h(C) == pytest.approx(_brute_ttp(s, C), rel=2e-5)
    assert s.ttp_h(C, band_limit=1.0) == pytest.approx(_brute_ttp(s, C, band_limit=1.0),
                                                       rel=2e-5)
    assert s.johnson_h(C) == bands[-1][1]
    assert s.ttp_v(0.1) == pytest.approx(_brute_ttp(s, 0.1, "v"), rel=2e-5)
    # no band: TTP and F_J are zero
    assert s.bands("h", 1e-4) == [] and s.ttp_h(1e-4) == 0.0 and s.johnson_h(1e-4) == 0.0
    # glare and kappa enter as in Eq 4.12 / item 5
    g = ReferenceSystem(_noiseless_spec(glare_fL=1.0, contrast_gain=2.0))
    m = (10.0 - 1.0) / 11.0
    assert g.ctf_sys_h(0.7) == pytest.approx(s.ctf_sys_h(0.7) / (m * 2.0), rel=1e-12)


def test_peak_gain_boost():
    boost = {"kind": "boost", "gain": 3.0, "pitch_mrad": 0.2}
    spec = _noiseless_spec(h_post=[boost], h_pre=[{"kind": "gaussian", "sigma_mrad": 0.08}])
    s = ReferenceSystem(spec)
    f = np.linspace(0, 20, 2_000_001)
    p_h = np.max(np.abs(s.mtf_sys_h(f)))
    assert p_h > 1.2
    assert s.peak_gain() == pytest.approx(1.0 / p_h, rel=1e-9)


def _noisy_spec(**kw):
    g = {"kind": "gaussian", "sigma_mrad": 0.06}
    spec = {
        "h_pre": [{"kind": "detector", "width_mrad": 0.08}, {"kind": "gaussian",
                                                             "sigma_mrad": 0.04}],
        "v_pre": [{"kind": "detector", "width_mrad": 0.08}],
        "h_post": [g], "v_post": [g],
        "noise": [{"density": 3e-7, "h_filters": [g], "v_filters": [g]},
                  {"density": 1e-7, "h_filters": [], "v_filters": [g]}],
        "luminance_fL": 10.0, "glare_fL": 0.2, "magnification": 4.0, "contrast_gain": 1.0,
        "sample_pitch_h_mrad": 0.1, "sample_pitch_v_mrad": 0.1,
        "observer": {"field_deg": 8.0, "eyes": 2, "ctf_model": "barten",
                     "mtf_model": "appendix-e"},
    }
    spec.update(kw)
    return spec


@pytest.fixture(scope="module")
def noisy():
    if not HAVE_MTF:
        return ReferenceSystem(_noisy_spec(), mtf_factory=_fallback_from_spec)
    return ReferenceSystem(_noisy_spec())


def test_noise_bandwidth_bruteforce(noisy):
    s = noisy
    x = np.linspace(0.0, 400.0, 4_000_001)
    g = s.h_post(x) * s.eye_mtf(x)
    assert s.qh_vertical(0) == pytest.approx(2 * np.trapezoid(g**2, x), rel=1e-7)
    assert s.qh_vertical(1) == pytest.approx(2 * np.trapezoid(s.eye_mtf(x) ** 2, x), rel=1e-7)
    for xi in (0.3, 2.0, 9.0):
        with np.errstate(divide="ignore"):
            b = bandpass(x / xi)
        assert s.qh(xi, 0) == pytest.approx(2 * np.trapezoid((b * g) ** 2, x), rel=1e-6)
    # eye / sensor split (Eqs 8.42-8.44)
    xi = np.array([0.2, 1.0, 3.0])
    for d in ("h", "v"):
        sys_ = s.ctf_sys_h(xi) if d == "h" else s.ctf_sys_v(xi)
        e = s.ctf_eye_term_h(xi) if d == "h" else s.ctf_eye_term_v(xi)
        n = s.ctf_sensor_term_h(xi) if d == "h" else s.ctf_sensor_term_v(xi)
        assert np.allclose(e**2 + n**2, sys_**2, rtol=1e-12)


def test_srr_bruteforce(noisy):
    s = noisy
    nu = 10.0
    x = np.linspace(0.0, 2.5 * nu, 2_500_001)
    hpe = s.h_post(x) * s.eye_mtf(x)
    rep = np.sqrt(sum(s.h_pre(x - n * nu) ** 2 for n in (-2, -1, 1, 2))) * np.abs(hpe)
    num = np.trapezoid(np.where(x >= nu / 2, rep, 0.0), x)
    den = np.trapezoid(np.abs(s.h_pre(x) * hpe), x)
    assert s.srr_h() == pytest.approx(num / den, rel=1e-5)
    f = math.sqrt(1 - 0.58 * s.srr_h()) * math.sqrt(1 - 0.58 * s.srr_v())
    assert s.sampling_factor() == pytest.approx(f)
    assert ReferenceSystem(_noiseless_spec()).srr_h() == 0.0


TARGET = {"size_m": 3.0, "contrast": 0.2}
ATMOS = {"extinction_per_km": 0.2, "sky_to_ground": 3.0}
TASK = {"v50": 14.5, "ttpf": "default", "p_chance": 0.0, "mistakes": 0.0}


def test_performance_consistency(noisy):
    s = noisy
    R = np.array([1.0, 3.0, 30.0])
    out = performance(s, TARGET, ATMOS, {"mode": "none"}, TASK, R)
    keys = {"contrast", "kappa", "ttp_h", "ttp_v", "ttp", "n_resolved", "n_sampled",
            "n_johnson", "srr_h", "srr_v", "probability"}
    assert set(out) == keys and all(v.shape == R.shape for v in out.values())
    c = contrast_at_range(0.2, R, 0.2, 3.0)
    assert np.allclose(out["contrast"], c)
    assert out["ttp_h"][0] == pytest.approx(s.ttp_h(c[0]))
    assert np.allclose(out["ttp"], np.sqrt(out["ttp_h"] * out["ttp_v"]))
    assert np.allclose(out["n_resolved"], 3.0 * out["ttp"] / R)
    assert np.allclose(out["n_sampled"], out["n_resolved"] * s.sampling_factor())
    fj = [math.sqrt(s.johnson_h(ci) * s.johnson_v(ci)) for ci in c]
    assert np.allclose(out["n_johnson"], 3.0 * np.array(fj) / R)
    assert np.allclose(out["probability"], ttpf(out["n_sampled"], "default", 14.5))
    assert out["ttp"][-1] == 0.0 and out["probability"][-1] == 0.0  # no band at 30 km
    assert np.all(np.diff(out["probability"]) < 0)

    # display enhancement: kappa = C_dsp / C(R)
    d = performance(s, TARGET, ATMOS, {"mode": "display", "display_contrast": 0.5}, TASK, R[:2])
    assert np.allclose(d["kappa"], 0.5 / c[:2])
    assert d["ttp_h"][1] == pytest.approx(s.ttp_h(c[1], kappa=0.5 / c[1]))
    # thermal gain: C fixed at C0, noise scaled by exp(2 beta R)
    t = performance(s, TARGET, ATMOS, {"mode": "thermal-gain"}, TASK, R[1:2])
    assert t["contrast"][0] == 0.2
    assert t["ttp_v"][0] == pytest.approx(s.ttp_v(0.2, noise_scale=math.exp(0.4 * R[1])))
    # Johnson TTPF and chance/mistakes
    tj = dict(TASK, ttpf="johnson", v50=6.98, p_chance=0.25, mistakes=0.1)
    j = performance(s, TARGET, ATMOS, {"mode": "none"}, tj, R[:1])
    assert j["probability"][0] == pytest.approx(
        chance_correct(ttpf(j["n_johnson"][0], "johnson", 6.98), 0.25, 0.1))


def test_range_at_probability(noisy):
    r50 = range_at_probability(noisy, TARGET, ATMOS, {"mode": "none"}, TASK, 0.5)
    assert 0.5 < r50 < 30
    p = performance(noisy, TARGET, ATMOS, {"mode": "none"}, TASK, [r50])["probability"][0]
    assert p == pytest.approx(0.5, abs=1e-9)
    assert math.isnan(range_at_probability(noisy, TARGET, ATMOS, {"mode": "none"},
                                           dict(TASK, mistakes=0.1), 0.95))
    # p reachable but beyond the search limits
    assert math.isnan(range_at_probability(noisy, TARGET, ATMOS, {"mode": "none"}, TASK, 0.5,
                                           r_min_km=0.01, r_max_km=0.5))


# --------------------------------------------------------------------------- isolation
FORBIDDEN = {"jax", "jaxlib", "equinox", "optimistix", "jaxopt", "lineax", "jaxtyping"}


def test_reference_sources_do_not_import_jax():
    files = sorted(REF_DIR.glob("*.py"))
    assert {"__init__.py", "eye.py", "model.py"} <= {f.name for f in files}
    for path in files:
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                # relative imports may only reach siblings: `from .. import x` would import
                # the parent package ttpjax (which may import jax)
                assert node.level <= 1, f"{path.name}: parent-package import"
                names = [node.module or ""] if node.level == 0 else []
            elif (isinstance(node, ast.Call) and getattr(node.func, "attr", None)
                  == "import_module") or (isinstance(node, ast.Call)
                                          and getattr(node.func, "id", None) == "__import__"):
                names = [a.value for a in node.args if isinstance(a, ast.Constant)]
            else:
                continue
            for n in names:
                assert n.split(".")[0] not in FORBIDDEN, f"{path.name} imports {n}"


def test_reference_loads_without_jax_by_file_path():
    code = textwrap.dedent(f"""
        import importlib, importlib.util, sys
        ref = {str(REF_DIR)!r}
        spec = importlib.util.spec_from_file_location(
            "_ttpref_iso", ref + "/__init__.py", submodule_search_locations=[ref])
        mod = importlib.util.module_from_spec(spec)
        sys.modules["_ttpref_iso"] = mod
        spec.loader.exec_module(mod)
        model = importlib.import_module("_ttpref_iso.model")
        importlib.import_module("_ttpref_iso.eye")
        try:
            importlib.import_module("_ttpref_iso.mtf")
        except ImportError:
            model._MTF_FACTORY = lambda s: (lambda f, s=s: __import__("numpy").exp(
                -2 * 3.141592653589793**2 * s["sigma_mrad"]**2 * f**2))
        s = model.ReferenceSystem(model.report_4_5_spec())
        assert abs(s.ctf_sys_h(3.0) - 0.0057) < 5e-5
        bad = sorted(m for m in sys.modules if m.split(".")[0] in {sorted(FORBIDDEN)!r})
        assert not bad, bad
        assert not any(m == "ttpjax" or m.startswith("ttpjax.") for m in sys.modules)
        print("ok")
    """)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd="/", timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "ok"


def test_component_scalar_paths_equal_array_paths():
    """The one-abscissa (scalar float) paths of the reference MTFs that the quadrature
    integrands take (math sinc, math disc overlap) give the array paths' values."""
    from ttpjax.reference.mtf import from_spec

    f = np.concatenate([[0.0], np.geomspace(1e-3, 200.0, 301)])
    for spec in ({"kind": "detector", "width_mrad": 0.075},
                 {"kind": "obscured_diffraction", "wavelength_um": 1.57, "aperture_mm": 125.0,
                  "obscuration": 0.3125},
                 {"kind": "obscured_diffraction", "wavelength_um": 4.0, "aperture_mm": 100.0,
                  "obscuration": 0.0}):
        m = from_spec(spec)
        scalar = np.array([float(m(float(x))) for x in f])
        np.testing.assert_allclose(scalar, m(f), rtol=1e-13, atol=1e-15, err_msg=spec["kind"])


def test_range_at_probability_of_a_range_dependent_system(noisy):
    """A callable range -> system (the laser range-gated imager's per-range system) gives
    the fixed system's range when it returns that system at every range."""
    task = {"v50": 20.0, "ttpf": "default", "p_chance": 0.0, "mistakes": False}
    target, atm = {"size_m": 3.0, "contrast": 0.2}, {"extinction_per_km": 0.1}
    r_fixed = range_at_probability(noisy, target, atm, None, task, 0.5)
    seen = []

    def at(r):
        seen.append(r)
        return noisy

    assert range_at_probability(at, target, atm, None, task, 0.5) == r_fixed
    assert len(set(seen)) > 3  # asked at every range of the solve
