"""NETD as the thermal front end's noise input (``netd_mK`` instead of D*).

Checks: the front end's NETD equals the textbook (datasheet) definition computed here (NETD
= 1/(SNR per kelvin) of one detector: NEP = sqrt(A_d df)/D*, signal pi tau A_d delta / (4
F#^2) per kelvin, df = 1/(2 t) for a detector integrating for t, delta by scipy quadrature
of Planck's law with CODATA constants), for a staring array (t = t_int) and a parallel scan
(t = the time a sample cell is integrated, summed over its TDI detectors), on the JAX and
the reference paths, and Gamma_det implies twice it (the 2 Hz of Eq 9.5, docs/model.md
section 7); the round trip netd_mK -> D* -> NETD to 1e-12 on both the JAX and the reference
paths; the D* a NETD implies is the scenario's D* when the NETD is the one that D* gives;
the exact derivative of that D* in netd_mK (D* ~ 1/NETD); exactly one of the two keys; and
the NETD that ``ttpjax evaluate`` reports.
"""

from __future__ import annotations

import math

import jax
import numpy as np
import pytest
from scipy import constants, integrate

import ttpjax  # noqa: F401  (x64)
from tests.imagers.test_motion import parallel_config
from ttpjax import scenarios
from ttpjax.config_paths import set_value
from ttpjax.imagers.thermal import ThermalImager, netd_mK
from ttpjax.params import ParameterError
from ttpjax.reference import imagers_thermal as RT
from ttpjax.report import netd_pairs


def _planck_dl_dt(lam_um, t_k=300.0):
    """dL/dT of Planck's law from h, c, k (CODATA, scipy.constants): W cm^-2 sr^-1 um^-1 K^-1."""
    h, c, k = constants.h, constants.c, constants.k
    lam = lam_um * 1e-6  # m
    x = h * c / (lam * k * t_k)
    radiance = 2 * h * c**2 / lam**5 / math.expm1(x)  # W m^-2 sr^-1 m^-1
    d_dt = radiance * x / t_k * math.exp(x) / math.expm1(x)
    return d_dt * 1e-4 * 1e-6  # per cm^2, per um


def _textbook_netd_K(band_um, f_number, transmission, detector_cm, dstar, t_s):
    """NEP / (dP/dT) of one square detector integrating for t_s (df = 1/(2 t_s)), K."""
    delta = integrate.quad(_planck_dl_dt, *band_um, epsabs=0.0, epsrel=1e-13)[0]
    area_cm2 = detector_cm**2
    nep_w = math.sqrt(area_cm2 / (2.0 * t_s)) / dstar
    return nep_w / (math.pi * transmission * area_cm2 * delta / (4.0 * f_number**2))


# The model's c2 is CODATA's hc/k rounded to 10 digits (3.5e-10 relative), which moves
# dL/dT at x = c2/(lambda T) ~ 5 by ~1e-9.
C2_ROUNDING = 5e-9


def test_netd_is_the_textbook_definition():
    im = scenarios.build(scenarios.load_config("lwir-staring")).imager
    # lwir-staring: F/2, tau 0.8, 15 um pixels (fill 1), D* 6e10, 8-12 um flat, t_int 2 ms
    textbook = _textbook_netd_K((8.0, 12.0), 2.0, 0.8, 15e-4, 6e10, 0.002)
    assert float(im.netd_K()) == pytest.approx(textbook, rel=C2_ROUNDING)
    assert RT.thermal_netd_K(im.spec()) == pytest.approx(textbook, rel=C2_ROUNDING)
    # Gamma_det (Eq 9.10, 2 Hz for one second) implies twice the datasheet NETD per pixel
    # and frame: 1/(SN_det sqrt(Omega_pix / T_CCD)), Omega_pix = (0.075 mrad)^2, 60 Hz
    model = 1.0 / (float(im.sn_det()) * math.sqrt(0.075**2 / 60.0))
    assert model == pytest.approx(2.0 * textbook, rel=C2_ROUNDING)


def test_parallel_scan_netd_is_the_textbook_definition():
    im = scenarios.build(parallel_config()).imager
    # 960 detectors (240 rows x 4 TDI), scan efficiency 0.6, 48 x 18 mrad at 60 Hz, cells
    # of 0.075 mrad: each cell is crossed by 4 detectors, each integrating it for one
    # output sample, 0.075 mrad of a 48 mrad line swept in 0.6/60 s
    t_s = 4 * 0.6 / 60.0 * 0.075 / 48.0
    textbook = _textbook_netd_K((8.0, 12.0), 2.0, 0.8, 15e-4, 6e10, t_s)
    assert float(im.netd_K()) == pytest.approx(textbook, rel=C2_ROUNDING)
    assert RT.thermal_netd_K(im.spec()) == pytest.approx(textbook, rel=C2_ROUNDING)


@pytest.mark.parametrize("config", [lambda: scenarios.load_config("lwir-staring"),
                                    lambda: scenarios.load_config("exp25-mwir"),
                                    parallel_config])
def test_netd_round_trip_and_implied_dstar(config):
    cfg = config()
    given = scenarios.build(cfg).imager
    netd = 1e3 * float(given.netd_K())
    im_cfg = {k: v for k, v in cfg["imager"].items() if k != "dstar_cm_sqrtHz_per_W"}
    by_netd = scenarios.validate_config(dict(cfg, imager=dict(im_cfg, netd_mK=netd)))
    im = scenarios.build(by_netd).imager
    assert im.dstar_cm_sqrtHz_per_W is None
    # the D* that gives this NETD is the scenario's D*
    assert float(im.dstar()) == pytest.approx(float(given.dstar_cm_sqrtHz_per_W), rel=1e-12)
    assert RT.thermal_dstar(im.spec()) == pytest.approx(float(given.dstar_cm_sqrtHz_per_W),
                                                        rel=1e-12)
    for value in (netd, 25.0, 100.0):
        im = scenarios.build(set_value(by_netd, "imager.netd_mK", value)).imager
        assert netd_mK(im) == pytest.approx(value, rel=1e-12)
        assert 1e3 * RT.thermal_netd_K(im.spec()) == pytest.approx(value, rel=1e-12)


def test_dstar_derivative_in_netd():
    cfg = scenarios.load_config("lwir-staring")
    im_cfg = {k: v for k, v in cfg["imager"].items() if k != "dstar_cm_sqrtHz_per_W"}
    by_netd = scenarios.validate_config(dict(cfg, imager=dict(im_cfg, netd_mK=40.0)))

    def dstar(netd):
        return scenarios.build(set_value(by_netd, "imager.netd_mK", netd)).imager.dstar()

    d = float(jax.jit(jax.grad(dstar))(40.0))
    assert d == pytest.approx(-float(dstar(40.0)) / 40.0, rel=1e-12)  # D* = k / NETD


@pytest.mark.parametrize("keys", [{"netd_mK": 30.0}, {}], ids=["both", "neither"])
def test_exactly_one_of_dstar_and_netd(keys):
    raw = scenarios.read("lwir-staring")
    im = dict(raw["imager"], **keys)
    if not keys:
        del im["dstar_cm_sqrtHz_per_W"]
    with pytest.raises(ParameterError, match=r"imager\.dstar_cm_sqrtHz_per_W / "
                                             r"imager\.netd_mK: give exactly one"):
        scenarios.validate_config(dict(raw, imager=im))
    base = scenarios.build(scenarios.load_config("lwir-staring")).imager
    with pytest.raises(ParameterError, match="dstar_cm_sqrtHz_per_W.*netd_mK"):
        ThermalImager(**{f: getattr(base, f) for f in ("f_number", "focal_length_cm",
                                                       "pitch_h_um", "pitch_v_um",
                                                       "detector_h_um", "detector_v_um",
                                                       "fov_h_mrad", "fov_v_mrad", "display")})
    bad = set_value(raw, "imager.netd_mK", -5.0, create=True)
    with pytest.raises(ParameterError, match=r"imager\.netd_mK.*0 < value"):
        scenarios.validate_config(bad)


def test_netd_report_line():
    assert netd_pairs(None) == []
    assert netd_pairs(18.3952) == [("NETD", "18.4 mK (per pixel, per frame, datasheet "
                                           "definition)")]
    generic = scenarios.build(scenarios.load_config("report-4.5")).imager
    assert netd_mK(generic) is None
    assert np.isfinite(netd_mK(scenarios.build(scenarios.load_config("exp25-mwir")).imager))
