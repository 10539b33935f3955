"""The report's published numbers, reproduced through the public JAX API.

Table 4.1 (Section 4.5), Table E-1 (pupil), Section 8.5.1 SGR check values (docs/model.md
section 6), TTPF values (docs/model.md section 9), Section 9.3.2 thermal contrast example.
"""

import jax.numpy as jnp
import numpy as np
import pytest

import ttpjax

# Table 4.1: frequency, CTFsys, CTFeye, Heye, Hsys, Hpost, QH (TR-230 p. 38-39)
TABLE_4_1 = [
    (0.5, ".0062", "5.9E-03", "0.90", "0.98", "0.99", ".67"),
    (1.0, ".0039", "3.4E-03", "0.80", "0.93", "0.97", ".98"),
    (1.5, ".0035", "2.8E-03", "0.72", "0.85", "0.92", "1.04"),
    (2.0, ".0037", "2.7E-03", "0.64", "0.76", "0.87", ".97"),
    (2.5, ".0044", "2.7E-03", "0.58", "0.65", "0.80", ".83"),
    (3.0, ".0057", "2.9E-03", "0.52", "0.53", "0.73", ".68"),
    (3.5, ".0078", "3.2E-03", "0.46", "0.42", "0.65", ".54"),
    (4.0, ".011", "3.6E-03", "0.41", "0.33", "0.57", ".42"),
    (4.5, ".017", "4.1E-03", "0.37", "0.24", "0.49", ".32"),
    (5.0, ".027", "4.6E-03", "0.33", "0.17", "0.42", ".25"),
    (5.5, ".043", "5.1E-03", "0.30", "0.12", "0.35", ".19"),
    (6.0, ".072", "5.8E-03", "0.27", "0.08", "0.28", ".14"),
    (6.5, ".13", "6.5E-03", "0.24", "5.2E-02", "0.23", ".10"),
    (7.0, ".23", "7.3E-03", "0.21", "3.2E-02", "0.18", ".08"),
    (7.5, ".42", "8.2E-03", "0.19", "0.019", "0.14", ".06"),
]


def _round_like(value, printed):
    """Round value the way the report printed ``printed`` (same decimals or sig. digits)."""
    if "E" in printed:
        mant, exp = printed.split("E")
        decimals = len(mant.split(".")[1]) if "." in mant else 0
        return f"{value:.{decimals}E}".replace("E-0", "E-0")
    decimals = len(printed.split(".")[1])
    return f"{value:.{decimals}f}"


def _same(value, printed):
    mine = _round_like(value, printed)
    return float(mine) == float(printed)


@pytest.fixture(scope="module")
def table_curves():
    imager = ttpjax.report_4_5_imager()
    system = imager.system()
    freqs = np.array([row[0] for row in TABLE_4_1])
    curves = ttpjax.system_curves(system, ttpjax.default_grid(), freqs)
    ctf_h, _ = ttpjax.ctf_sys(curves)
    heye = ttpjax.eye.observer_mtf(system.observer, freqs / system.magnification, 5.0)
    hpost = ttpjax.system.chain_mtf(system.h_post, freqs)
    return {
        "CTFsys": np.asarray(ctf_h),
        "CTFeye": np.asarray(curves.ctf_eye),
        "Heye": np.asarray(heye),
        "Hsys": np.asarray(curves.mtf_h),
        "Hpost": np.asarray(hpost),
        "QH": np.asarray(curves.qh),
        "QV": float(curves.qv_for_h),
    }


@pytest.mark.parametrize("column", ["CTFsys", "CTFeye", "Heye", "Hsys", "Hpost", "QH"])
def test_table_4_1_every_row(table_curves, column):
    # Every entry must equal the printed value after rounding to the printed digits.
    idx = ["CTFsys", "CTFeye", "Heye", "Hsys", "Hpost", "QH"].index(column) + 1
    bad = [
        (row[0], float(table_curves[column][i]), row[idx])
        for i, row in enumerate(TABLE_4_1)
        if not _same(float(table_curves[column][i]), row[idx])
    ]
    assert not bad, f"{column}: (xi, computed, printed) {bad}"


def test_table_4_1_qv(table_curves):
    assert f"{table_curves['QV']:.1f}" == "3.2"


def test_eq_4_22_psd():
    psd = ttpjax.imagers.report_4_5_psd()
    assert f"{float(jnp.sqrt(psd)):.4f}" == "0.0054"


def test_table_e1_pupil():
    printed = [7.0, 6.2, 5.6, 4.9, 4.2, 3.6, 3.0, 2.5]
    logs = np.arange(-4, 4)
    d = np.asarray(ttpjax.eye.pupil_diameter_mm(10.0**logs, eyes=1))
    # Seven of eight entries equal the printed value rounded to 0.1 mm; at log fL = -2 the
    # Appendix E formula gives 5.536 mm where the table prints 5.6, so the tolerance is the
    # table's own spread, 0.07 mm (the printed 12.23 of Eq D.21 would be off by > 1 mm).
    assert np.sum(np.round(d, 1) == printed) == 7, d
    np.testing.assert_allclose(d, printed, rtol=0, atol=0.07)
    # Two eyes: 0.5 mm smaller (Appendix E).
    d2 = np.asarray(ttpjax.eye.pupil_diameter_mm(10.0**logs, eyes=2))
    np.testing.assert_allclose(d - d2, 0.5, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "sgr, printed",
    [(1.0, [0.9, 0.81, 0.590, 0.349]), (3.0, [0.75, 0.587, 0.325, 0.151]),
     (25.0, [0.265, 0.146, 0.0545, 0.0210])],
)
def test_sgr_check_values(sgr, printed):
    atm = ttpjax.Atmosphere.from_transmission(0.9, sgr)
    c = np.asarray(atm.contrast(1.0, jnp.array([1.0, 2.0, 5.0, 10.0])))
    for value, p in zip(c, printed):
        sig = len(str(p).replace("0.", "").lstrip("0"))
        assert float(f"{value:.{sig}g}") == p, (sgr, value, p)


def test_ttpf_default_values():
    p = np.asarray(ttpjax.ttpf(jnp.array([0.5, 1.0, 2.0]), 1.0))
    assert [f"{x:.4f}" for x in p] == ["0.2442", "0.5000", "0.7989"]


@pytest.mark.parametrize("variant", ["appendix-a", "appendix-d", "johnson"])
def test_ttpf_variants_at_half_one_two(variant):
    # Independent evaluation of, D.24, A-5 in plain Python.
    shift = {"appendix-a": 2.6, "appendix-d": 0.0, "johnson": 1.6}[variant]
    slope = {"appendix-a": 0.33, "appendix-d": 0.23, "johnson": 0.23}[variant]
    v50 = 20.0
    for ratio in (0.5, 1.0, 2.0):
        n = ratio * v50
        x = max(n - shift, 0.0) / v50
        e = 1.33 + slope * x
        want = x**e / (1 + x**e)
        got = float(ttpjax.ttpf(n, v50, variant))
        assert got == pytest.approx(want, rel=1e-14)
    # P = 0.5 exactly when the shifted N equals V50.
    assert float(ttpjax.ttpf(v50 + shift, v50, variant)) == pytest.approx(0.5, abs=1e-15)


def test_chance_and_mistakes_round_trip():
    m = ttpjax.metric
    p = jnp.linspace(0.0, 1.0, 11)
    for mistakes in (False, True):
        back = m.remove_chance(m.add_chance(p, 1 / 12, mistakes), 1 / 12, mistakes)
        np.testing.assert_allclose(back, p, atol=1e-15)
    # Eq A-6: measured 0.9 with mistakes is model probability 1.
    assert float(m.remove_chance(0.9, 1 / 12, True)) == pytest.approx(1.0)


def test_table_6_1_example_v50():
    # Section 6.4: tank-truck-APC N50 3 -> 5.37 -> 14.5; ID N50 6 (6 choices) -> 19.9.
    assert ttpjax.metric.v50_from_johnson_n50(3.0, 3) == pytest.approx(14.5, abs=0.05)
    assert ttpjax.metric.v50_from_johnson_n50(6.0, 6) == pytest.approx(19.9, abs=0.05)


def test_section_9_3_2_thermal_contrast():
    # 0.7/km transmission, 2 K at 4 km (docs/model.md section 6): 2 K zero-range, tau^4,
    # SCN_TMP 10 K -> 0.024
    atm = ttpjax.Atmosphere.from_transmission(0.7)
    dt = 2.0 * float(atm.transmission(4.0))
    assert dt / (2 * 10.0) == pytest.approx(0.024, abs=0.0005)


def test_eye_integration_time_at_5fl():
    assert float(ttpjax.eye.eye_integration_time_s(5.0)) == pytest.approx(0.0673, abs=5e-5)
