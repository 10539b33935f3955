"""Uncertainty bands (ttpjax.uncertainty, the [uncertainty] section, the truncated laws).

Checked against: scipy.stats for the laws (quantiles, truncated moments); the closed form
of the TTPF (Eqs 6.6-6.7) for a V50-only band, where P at a fixed range is a monotone map
of V50, so the P percentiles are P at the V50 quantiles; the delta method for 1 % spreads;
central differences of the numpy reference path for the delta method's derivatives.

Monte Carlo tolerances come from the Dvoretzky-Kiefer-Wolfowitz inequality: the empirical
CDF F_n of n independent samples satisfies sup |F_n - F| <= eps with probability at least
1 - 2 exp(-2 n eps^2), so with eps = sqrt(ln(2 / alpha) / (2 n)) the empirical q-quantile
lies between the true quantiles at q - eps - 1/n and q + eps + 1/n (the 1/n: numpy's
interpolation between neighbouring order statistics) except with probability alpha
(1e-6 here). The draws are seeded, so each test is deterministic; the bound says the
seeded outcome is not a lucky one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, optimize, special, stats

import ttpjax
from ttpjax.distributions import Distribution
from ttpjax.params import ParameterError
from ttpjax.scenarios import build, load_config, validate_config

ALPHA = 1e-6  # failure probability of each DKW bound


def dkw_eps(n: int) -> float:
    """Half-width in probability of the DKW band of n samples at ALPHA, plus 1/n for the
    interpolation between order statistics."""
    return math.sqrt(math.log(2.0 / ALPHA) / (2.0 * n)) + 1.0 / n


def ttpf_closed_form(n, v50):
    """Eqs 6.6-6.7: P = (N/V50)^E / (1 + (N/V50)^E), E = 1.51 + 0.24 N/V50."""
    x = np.asarray(n, float) / np.asarray(v50, float)
    e = 1.51 + 0.24 * x
    return special.expit(e * np.log(x))  # x^E / (1 + x^E), no overflow for large x


# ----------------------------------------------------------------------------- the laws

LAWS = [
    # (Distribution, the same law in scipy.stats, its truncation bounds)
    (Distribution("normal", 3.0, 1.0, 0.0, 1000.0, True, False),
     stats.truncnorm(-3.0, 997.0, loc=3.0, scale=1.0)),
    (Distribution("normal", 20.0, 2.0), stats.norm(20.0, 2.0)),
    (Distribution("uniform", 0.1, 0.3, 0.0, 50.0), stats.uniform(0.1, 0.2)),
]


@pytest.mark.parametrize("law, ref", LAWS, ids=["truncnorm", "normal", "uniform"])
def test_law_quantiles_and_moments_match_scipy(law, ref):
    """Quantiles, mean and variance of the (truncated) laws equal scipy.stats' to 1e-12
    relative (both closed forms in float64)."""
    for q in (0.001, 0.05, 0.5, 0.95, 0.999):
        assert law.quantile(q) == pytest.approx(ref.ppf(q), rel=1e-12)
    assert law.mean() == pytest.approx(ref.mean(), rel=1e-12)
    assert law.variance() == pytest.approx(ref.var(), rel=1e-10)


def test_truncated_lognormal_moments_match_quadrature():
    """A lognormal truncated at its upper domain end: mean and variance against adaptive
    quadrature of scipy's lognormal density over the domain (epsrel 1e-12), and its cut
    mass against scipy's survival function."""
    law = Distribution("lognormal", 5.0, 0.5, 0.0, 10.0, True, False)
    ref = stats.lognorm(0.5, scale=5.0)
    mass = ref.cdf(10.0)
    m1 = integrate.quad(lambda x: x * ref.pdf(x), 0.0, 10.0, epsrel=1e-12)[0] / mass
    m2 = integrate.quad(lambda x: x * x * ref.pdf(x), 0.0, 10.0, epsrel=1e-12)[0] / mass
    assert law.truncated == pytest.approx(ref.sf(10.0), rel=1e-12)
    assert law.mean() == pytest.approx(m1, rel=1e-10)
    assert law.variance() == pytest.approx(m2 - m1**2, rel=1e-9)
    # the truncated law's quantile: F^-1(q F(10)) of the untruncated one
    assert law.quantile(0.9) == pytest.approx(ref.ppf(0.9 * mass), rel=1e-12)


def test_samples_stay_inside_an_open_domain():
    """u = 0 (jax.random.uniform can return it) maps to the domain's open end: the sample
    is moved strictly inside."""
    law = Distribution("normal", 0.05, 0.02, 0.0, 10.0, True, False)
    x = np.asarray(law.sample(np.array([0.0, 0.5, 1.0 - 2.0**-53])))
    assert x[0] > 0.0 and x[1] == pytest.approx(law.quantile(0.5)) and x[2] < 10.0


# ----------------------------------------------------------------------------- bad input

BAD = [
    ("uncertainty.v5={dist='normal',sd=1.0}", "uncertainty.v5: unknown key. did you mean 'v50'"),
    ("uncertainty.v50={dist='gauss',sd=1.0}", "uncertainty.v50.dist = 'gauss': unknown"),
    ("uncertainty.v50={dist='normal',sd=-1.0}", "uncertainty.v50.sd = -1.0 cycles: out of "
                                               "range; allowed: 0 < value"),
    ("uncertainty.v50={dist='normal',sigma=0.2}", "dist = 'normal' takes sd or rel_sd; got "
                                                  "sigma"),
    ("uncertainty.v50={dist='normal',sd=1.0,rel_sd=0.1}", "takes sd or rel_sd; got sd, rel_sd"),
    ("uncertainty.v50={dist='lognormal'}", "takes sigma; got none of them"),
    ("uncertainty.v50={dist='lognormal',sigma=5.0}", "uncertainty.v50.sigma = 5.0: out of "
                                                     "range; allowed: 0 < value <= 3"),
    ("uncertainty.v50={dist='uniform',low=25.0,high=30.0}", "must contain the scenario's value "
                                                            "task.v50 = 20 cycles"),
    ("uncertainty.v50={dist='uniform',low=0.0,high=30.0}", "leaves the domain of task.v50: "
                                                           "0 < value <= 1000 cycles"),
    ("uncertainty.v50={dist='uniform',low=30.0,high=10.0}", "low = 30.0 must be < high = 10.0"),
    ("uncertainty.size_m={dist='normal',sd=1.5}", "outside the domain of target.size_m "
                                                  "(0 < value <= 1000 m); at most 0.01"),
    ("uncertainty.delta_t_K={dist='normal',sd=0.5}", "the scenario's target gives no delta_t_K "
                                                     "(it gives contrast)"),
    ("uncertainty.v50=3.0", "uncertainty.v50 = 3.0: expected a table"),
    ("uncertainty.cn2_m23={dist='lognormal',sigma=1.0}", "uncertainty.cn2_m23: needs a "
                                                         "turbulent horizontal path"),
]


@pytest.mark.parametrize("override, message", BAD, ids=[b[0] for b in BAD])
def test_bad_uncertainty_input_names_the_key_and_range(override, message):
    with pytest.raises(ParameterError) as err:
        load_config("report-4.5", [override])
    assert message in str(err.value)


def test_relative_law_of_a_zero_value_is_refused():
    """An extinction of 0 has no relative spread: the message asks for absolute ones."""
    with pytest.raises(ParameterError, match="atmosphere.extinction_per_km = 0.0 1/km: give "
                                             "absolute ones"):
        load_config("exp25-mwir", ["uncertainty.extinction_per_km={dist='lognormal',"
                                   "sigma=0.1}"])


def test_preset_and_transmission_are_read_as_v50_and_extinction():
    """A preset task's V50 (Table 6.2) and a transmission's extinction -ln(tau) are the
    values the laws centre on."""
    from ttpjax.metric import TASK_PRESETS
    from ttpjax.scenarios.uncertainty import input_distributions

    cfg = load_config("i2-ccd", ["uncertainty.v50={dist='lognormal',sigma=0.1}",
                                 "uncertainty.extinction_per_km={dist='normal',rel_sd=0.1}"])
    laws = input_distributions(cfg)
    assert laws["task.v50"].loc == TASK_PRESETS[cfg["task"]["preset"]]["v50"]
    assert laws["atmosphere.extinction_per_km"].loc == pytest.approx(
        -math.log(cfg["atmosphere"]["transmission_per_km"]), rel=1e-15)


def test_bad_call_arguments():
    for kwargs, message in [({"n_samples": 1}, "n_samples = 1: an integer from 2"),
                            ({"n_samples": 10, "percentiles": (0, 50)}, "percentiles"),
                            ({"n_samples": 10, "probabilities": (1.0,)}, "probabilities"),
                            ({"n_samples": 10, "seed": -1}, "seed = -1")]:
        with pytest.raises(ParameterError, match=message):
            ttpjax.uncertainty("report-4.5", inputs={"v50": {"dist": "lognormal",
                                                              "sigma": 0.1}}, **kwargs)
    with pytest.raises(ParameterError, match="no uncertain inputs"):
        ttpjax.uncertainty("report-4.5", 10)


# ----------------------------------------------------------------------------- Monte Carlo

V50_ONLY = {"v50": {"dist": "lognormal", "sigma": 0.2}}
N_CLOSED = 4000


@pytest.fixture(scope="module")
def v50_band():
    """report-4.5 with a lognormal V50 (median 20 cycles, sigma 0.2) the only uncertain
    input; P only (no range solve, no delta method: the cheapest compiled model)."""
    return ttpjax.uncertainty("report-4.5", N_CLOSED, seed=3, percentiles=(5, 50, 95),
                              probabilities=(), inputs=V50_ONLY, delta_method=False)


def _n_cycles(p, v50):
    """N from P = ttpf(N, V50), the closed form inverted (brentq)."""
    return optimize.brentq(lambda n: ttpf_closed_form(n, v50) - p, 1e-6, 1e3 * v50,
                           xtol=1e-14, rtol=1e-15)


def test_v50_band_against_the_closed_form(v50_band):
    """With V50 alone uncertain, N at each range does not change: every sample's P is the
    TTPF closed form at its V50 (to 1e-12), the V50 samples follow the lognormal (DKW
    band against scipy's CDF), and the P percentiles lie between P at the V50 quantiles
    1 - q -+ eps (P falls as V50 grows)."""
    res = v50_band
    mid = np.nonzero((res.probability > 0.02) & (res.probability < 0.98))[0]
    assert mid.size >= 10
    v = res.samples[:, 0]
    eps = dkw_eps(res.n_samples)
    ref = stats.lognorm(0.2, scale=20.0)
    xs = np.sort(v)
    f_n = np.arange(1, xs.size + 1) / xs.size
    assert np.max(np.abs(f_n - ref.cdf(xs))) < eps
    for i in mid:
        n_cyc = _n_cycles(res.probability[i], 20.0)
        np.testing.assert_allclose(res.probability_samples[:, i], ttpf_closed_form(n_cyc, v),
                                   rtol=1e-12, atol=1e-15)
        for k, q in enumerate(res.percentiles / 100.0):
            lo = ttpf_closed_form(n_cyc, ref.ppf(min(1.0 - q + eps, 1.0 - 1e-12)))
            hi = ttpf_closed_form(n_cyc, ref.ppf(max(1.0 - q - eps, 1e-12)))
            assert lo <= res.probability_percentiles[k, i] <= hi


def test_same_seed_same_numbers_other_seed_other_numbers(v50_band):
    again = ttpjax.uncertainty("report-4.5", N_CLOSED, seed=3, probabilities=(),
                               inputs=V50_ONLY, delta_method=False)
    np.testing.assert_array_equal(again.samples, v50_band.samples)
    np.testing.assert_array_equal(again.probability_percentiles,
                                  v50_band.probability_percentiles)
    other = ttpjax.uncertainty("report-4.5", N_CLOSED, seed=4, probabilities=(),
                               inputs=V50_ONLY, delta_method=False)
    assert not np.array_equal(other.samples, v50_band.samples)


SMALL = {"v50": {"dist": "lognormal", "sigma": 0.01},
         "size_m": {"dist": "normal", "rel_sd": 0.01},
         "contrast": {"dist": "uniform", "rel_half_width": 0.01 * math.sqrt(3.0)},
         "extinction_per_km": {"dist": "normal", "rel_sd": 0.01}}
N_SMALL = 4000


@pytest.fixture(scope="module")
def small_band():
    """report-4.5 with 1 % spreads (sd) of V50, size, contrast and extinction."""
    return ttpjax.uncertainty("report-4.5", N_SMALL, seed=1, inputs=SMALL)


@pytest.mark.slow
def test_small_spreads_monte_carlo_matches_the_delta_method(small_band):
    """For 1 % spreads P is linear in the inputs to ~1 % of its spread, so the Monte Carlo
    sd equals the delta method's within the sample sd's error (relative standard error
    1/sqrt(2 (n - 1)) = 1.1 % for a near-normal P; 5 of them) plus 1 % for the curvature;
    each MC percentile lies within the delta band's quantiles at q -+ eps (DKW), widened
    by that 1 %. The same for R50."""
    res = small_band
    tol = 5.0 / math.sqrt(2.0 * (res.n_samples - 1)) + 0.01
    eps = dkw_eps(res.n_samples)
    live = res.delta_sd > 1e-4  # ranges where P moves at all (not pinned at 1)
    assert live.sum() >= 20
    np.testing.assert_allclose(res.probability_sd[live], res.delta_sd[live], rtol=tol)
    np.testing.assert_allclose(res.range_samples.std(axis=0, ddof=1), res.range_delta_sd,
                               rtol=tol)
    for k, q in enumerate(res.percentiles / 100.0):
        z_lo, z_hi = stats.norm.ppf(q - eps), stats.norm.ppf(q + eps)
        slack = 0.01 * res.delta_sd[live]
        band = res.probability_percentiles[k, live]
        assert np.all(band >= res.probability[live] + z_lo * res.delta_sd[live] - slack)
        assert np.all(band <= res.probability[live] + z_hi * res.delta_sd[live] + slack)
        r = res.range_percentiles[k, 0]
        r_slack = 0.01 * res.range_delta_sd[0]
        assert res.range_at_probability[0] + z_lo * res.range_delta_sd[0] - r_slack <= r
        assert r <= res.range_at_probability[0] + z_hi * res.range_delta_sd[0] + r_slack


@pytest.mark.slow
def test_delta_method_derivatives_match_the_reference_path(small_band, tight_reference):
    """dP/dtheta at a mid range and dR50/dtheta against central differences (relative step
    1e-4) of the numpy reference path. Tolerance 1e-4: the JAX model runs on the 192-node
    default grid (TTP within 4e-6 to 2.4e-5 of the reference, benchmarks/RESULTS.md), its
    derivatives through the band integral a few times that (worst measured 1.9e-5, the
    contrast and the extinction); truncation ~1e-8, reference noise ~1e-9."""
    from ttpjax.config_paths import get_value, set_value
    from ttpjax.design import reference_objective
    from ttpjax.scenarios.uncertainty import nominal_config

    res = small_band
    cfg = nominal_config(load_config("report-4.5", []), list(SMALL))
    i = int(np.argmin(np.abs(res.probability - 0.5)))
    r_mid = float(res.range_km[i])
    for k, path in enumerate(res.inputs):
        x0 = float(get_value(cfg, path))
        h = 1e-4 * x0

        def at(x, objective, path=path):
            return reference_objective(set_value(cfg, path, x), objective)

        for objective, exact in ((f"probability@{r_mid}", res.gradient_probability[i, k]),
                                 ("range@0.5", res.gradient_range[0, k])):
            fd = (at(x0 + h, objective) - at(x0 - h, objective)) / (2.0 * h)
            assert exact == pytest.approx(fd, rel=1e-4), (path, objective)


@pytest.mark.slow
def test_delta_method_of_a_range_that_is_not_reached():
    """Without extinction report-4.5's P at 100 km is ~4e-3 (N ~ 0.55 cycles: N ~ 1/R from
    20 cycles at 2.7 km), so P = 1e-3 is not reached in 0.01-100 km: its R is the 100 km end,
    unbracketed, and its delta-method derivative and sigma are 0 (the end does not move with
    the inputs); R50 is bracketed, its derivative finite and the sd positive."""
    cfg = load_config("report-4.5", ["atmosphere.transmission_per_km=1.0"])
    res = ttpjax.uncertainty(cfg, 16, seed=1, probabilities=(0.5, 1e-3),
                             inputs={"v50": {"dist": "lognormal", "sigma": 0.01}})
    np.testing.assert_array_equal(res.range_bracketed, [True, False])
    assert res.range_at_probability[1] == pytest.approx(100.0, rel=1e-12)
    assert res.gradient_range[1, 0] == 0.0 and res.range_delta_sd[1] == 0.0
    assert np.isfinite(res.gradient_range[0, 0]) and res.gradient_range[0, 0] < 0.0
    assert res.range_delta_sd[0] > 0.0


@pytest.mark.slow
def test_cli_evaluate_uncertainty_json_table_and_plot(tmp_path, capsys):
    """evaluate --uncertainty N --seed S --json carries the bands; --plot writes the PNG;
    the text table lists the inputs and the range interval."""
    import json

    from ttpjax.cli import main

    law = "uncertainty.v50={dist='lognormal',sigma=0.1}"
    assert main(["evaluate", "report-4.5", "--set", law, "--uncertainty", "300", "--seed",
                 "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)["uncertainty"]
    assert out["n_samples"] == 300 and out["seed"] == 2
    assert set(out["probability_percentiles"]) == {"5", "50", "95"}
    assert len(out["probability_percentiles"]["5"]) == len(out["ranges_km"])
    r50 = out["range_km_at_probability"]["0.5"]
    assert r50["percentiles"]["5"] < r50["nominal"] < r50["percentiles"]["95"]
    png = tmp_path / "band.png"
    assert main(["evaluate", "report-4.5", "--set", law, "--uncertainty", "300",
                 "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "lognormal(median 20, sigma 0.1)" in text and "range at P = 0.5" in text
    assert png.stat().st_size > 10_000


def test_cli_uncertainty_errors_before_computing(capsys):
    from ttpjax.cli import main

    assert main(["evaluate", "report-4.5", "--seed", "1"]) == 2
    assert "--seed: only with --uncertainty N" in capsys.readouterr().err
    assert main(["evaluate", "report-4.5", "--uncertainty", "100"]) == 2
    assert "no uncertain inputs" in capsys.readouterr().err


@pytest.mark.slow
def test_cn2_band_of_a_turbulent_path():
    """Cn^2 uncertain on a turbulent horizontal path (lwir-staring, short exposure): P at
    every range falls as Cn^2 grows (a stronger turbulence blurs more), each sample's P is
    the P that ``ttpjax.evaluate`` gives at that sample's Cn^2 (checked at the smallest,
    the median and the largest draw), and the Cn^2 samples follow their lognormal (DKW)."""
    cfg = load_config("lwir-staring", ["atmosphere.turbulence=short",
                                       "atmosphere.cn2_m23=1e-14"])
    res = ttpjax.uncertainty(cfg, 64, seed=1, probabilities=(),
                             inputs={"cn2_m23": {"dist": "lognormal", "sigma": 1.0}},
                             delta_method=False)
    cn2, p = res.samples[:, 0], res.probability_samples
    order = np.argsort(cn2)
    assert np.all(np.diff(p[order], axis=0) <= 1e-12)
    xs = np.sort(cn2)
    f_n = np.arange(1, xs.size + 1) / xs.size
    assert np.max(np.abs(f_n - stats.lognorm(1.0, scale=1e-14).cdf(xs))) < dkw_eps(xs.size)
    for i in (order[0], order[xs.size // 2], order[-1]):
        sc = build(validate_config(cfg | {"atmosphere": cfg["atmosphere"]
                                          | {"cn2_m23": float(cn2[i])}}))
        want = ttpjax.evaluate(sc.imager, sc.target, sc.task, sc.range_km,
                               atmosphere=sc.atmosphere, enhancement=sc.enhancement)
        np.testing.assert_allclose(p[i], np.asarray(want.probability), rtol=1e-10, atol=1e-14)
