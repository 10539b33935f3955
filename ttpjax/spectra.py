"""Spectral presets for reflected-light and image-intensifier front ends (Section 8, Figs 8.1-8.3).

Every function takes wavelength ``lam_um`` in micrometres (numpy array) and returns a numpy
array; this module imports numpy only, so presets are resolved once when a front end is
built (the arrays then become differentiable leaves).

ILLUSTRATIVE DATA. TR-230 shows illumination, atmospheric transmission and reflectance
spectra only as figures (Figs 8.1-8.3) and gives no photocathode or CCD response tables.
The curves below are smooth, clearly *illustrative* shapes with the basis of each stated in
its docstring; they are meant for examples and tests, not for design work. Users pass their
own arrays on the wavelength grid instead (``*_values`` / ``response_A_W`` /
``illumination_W_cm2_um`` keys of the front ends).

Units:

* illumination: spectral irradiance on the scene, W cm^-2 um^-1. Presets are *shapes*
  normalised to a photopic illuminance of 1 fc (:func:`illumination`), then scaled by the
  scenario's ``illuminance_fc`` (typical levels in :data:`TYPICAL_ILLUMINANCE_FC`);
* reflectance, transmission: dimensionless, 0..1;
* detector / photocathode response: A/W (= QE * lambda / 1.23984 with lambda in um).
"""

from __future__ import annotations

import numpy as np

LM_PER_W = 683.0  # lm/W at the photopic peak
LM_CM2_PER_FC = 1.0 / 929.0304  # 1 fc = 1 lm/ft^2
HC_UM_EV = 1.23984198  # h c in eV um: A/W = QE lambda[um] / 1.23984
H_PLANCK = 6.62607015e-34  # J s
C_LIGHT = 2.99792458e8  # m/s
K_BOLTZMANN = 1.380649e-23  # J/K
SUN_K = 5778.0
ILLUMINANT_A_K = 2856.0  # the "2856 K light" of photocathode responsivity and EBI specs

#: Fixed wavelength grid (um) for photopic integrals (V(lambda) is < 1e-4 outside it).
PHOTOPIC_GRID_UM = np.linspace(0.36, 0.83, 941)


def _lam(lam_um):
    return np.asarray(lam_um, dtype=float)


def _logistic(x):
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def _bump(lam, centre, width):
    return np.exp(-(((lam - centre) / width) ** 2))


# --------------------------------------------------------------------------- photometry
def photopic(lam_um):
    """CIE photopic luminous efficiency V(lambda), single-Gaussian fit.

    V = 1.019 exp(-285.4 (lambda - 0.559)^2), lambda in um (a standard one-term fit to the
    CIE 1931 table, within ~0.02 absolute of it). Used to normalise illumination shapes to
    an illuminance and to define lumens of 2856 K light.
    """
    lam = _lam(lam_um)
    return 1.019 * np.exp(-285.4 * (lam - 0.559) ** 2)


def planck_W_cm2_um(lam_um, temperature_K):
    """Blackbody spectral exitance, W cm^-2 um^-1 (Planck's law, lambda in um)."""
    lam_m = _lam(lam_um) * 1e-6
    x = H_PLANCK * C_LIGHT / (lam_m * K_BOLTZMANN * temperature_K)
    m_W_m3 = 2.0 * np.pi * H_PLANCK * C_LIGHT**2 / lam_m**5 / np.expm1(x)
    return m_W_m3 * 1e-4 * 1e-6  # per m^2 -> per cm^2, per m -> per um


def _trapz(y, x):
    y, x = np.asarray(y, float), np.asarray(x, float)
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


# ------------------------------------------------------- integrals of sampled spectra
def gauss_legendre_unit(n: int):
    """(t, w): the n-point Gauss-Legendre rule on [0, 1] (nodes t, weights w, sum w = 1).

    Exact for polynomials of degree <= 2n - 1.
    """
    x, w = np.polynomial.legendre.leggauss(int(n))
    return 0.5 * (x + 1.0), 0.5 * w


def nodes_for_factors(n_factors: int) -> int:
    """Gauss nodes per interval that integrate a product of ``n_factors`` linear factors
    exactly: the product has degree m = n_factors, and n = m // 2 + 1 nodes are exact to
    degree 2n - 1 >= m."""
    if n_factors < 1:
        raise ValueError("a spectral integral needs at least one factor")
    return n_factors // 2 + 1


def linear_product_rule(lam_um, n_factors: int):
    """(t, w) of the exact rule for a product of ``n_factors`` piecewise-linear spectra.

    On each grid interval [l_k, l_k+1] (um) every spectrum y is read as linear,
    y(l_k + t h_k) = (1 - t) y_k + t y_k+1, so a product of m of them is a polynomial of
    degree m in t, which :func:`nodes_for_factors` Gauss points integrate exactly:
    int prod y dl = sum_k sum_j w[k, j] prod_i ((1 - t_j) y_i[k] + t_j y_i[k+1]).
    Returns t (n,) and w (intervals, n) = h_k x unit weights, um.
    """
    lam = _lam(lam_um)
    t, w = gauss_legendre_unit(nodes_for_factors(n_factors))
    return t, np.diff(lam)[:, None] * w[None, :]


def piecewise_linear_integral(lam_um, *factors) -> float:
    """int prod_i y_i(l) dl (um x [y]) of spectra sampled on ``lam_um`` and read as linear
    between the nodes, exactly (Gauss-Legendre per interval, :func:`linear_product_rule`).

    One factor gives the trapezoid rule; this is the rule of the JAX front ends'
    ``spectral_integral`` (``ttpjax.imagers.reflective``), in numpy.
    """
    lam = _lam(lam_um)
    t, w = linear_product_rule(lam, len(factors))
    prod = np.ones_like(w)
    for y in factors:
        y = np.broadcast_to(np.asarray(y, float), lam.shape)
        prod = prod * (y[:-1, None] * (1.0 - t)[None, :] + y[1:, None] * t[None, :])
    return float(np.sum(w * prod))


#: Wavelength span (um) of the lumen integral of 2856 K light: V(lambda) of
#: :func:`photopic` is below 1e-15 outside it.
LUMEN_SPAN_UM = (0.2, 1.2)


def _smooth_integral(f, a, b, panels=200, nodes=8):
    """int_a^b f dl by composite Gauss-Legendre (``panels`` x ``nodes``), for the smooth
    analytic integrands of photometry (converged to ~1e-15 relative here)."""
    t, w = gauss_legendre_unit(nodes)
    edges = np.linspace(a, b, panels + 1)
    h = np.diff(edges)
    x = edges[:-1, None] + h[:, None] * t[None, :]
    return float(np.sum(h[:, None] * w[None, :] * f(x)))


def lumens_2856_per_W_cm2() -> float:
    """683 int P_2856(l) V(l) dl, lm/cm^2 per unit (W cm^-2 um^-1) Planck exitance at
    2856 K: the analytic Planck x :func:`photopic` integrand over :data:`LUMEN_SPAN_UM` by
    composite Gauss-Legendre (converged to ~1e-15; the numpy reference uses adaptive quad)."""
    return LM_PER_W * _smooth_integral(
        lambda x: planck_W_cm2_um(x, ILLUMINANT_A_K) * photopic(x), *LUMEN_SPAN_UM)


def illuminance_fc_of(shape_func) -> float:
    """Photopic illuminance (fc) of a spectral irradiance function (W cm^-2 um^-1).

    Trapezoid on :data:`PHOTOPIC_GRID_UM` (0.5 nm steps, within ~1e-6 of the full
    integral). It only normalises the ILLUSTRATIVE preset shapes, whose arrays are then the
    inputs of both the JAX and the reference front ends.
    """
    lam = PHOTOPIC_GRID_UM
    lm_cm2 = LM_PER_W * _trapz(shape_func(lam) * photopic(lam), lam)
    return lm_cm2 / LM_CM2_PER_FC


def luminous_responsivity_uA_lm(lam_um, response_A_W) -> float:
    """Photocathode responsivity to 2856 K light, uA/lm (how tube data sheets quote it).

    Resp = int P_2856(lambda) Rsp(lambda) dlambda / (683 int P_2856 V dlambda) * 1e6: the
    response integral on the given grid with the Planck curve sampled on it and both read
    as linear between the nodes (:func:`piecewise_linear_integral`, as the front ends do),
    the lumen integral of the analytic curves (:func:`lumens_2856_per_W_cm2`). For the
    illustrative presets: Gen III GaAs ~ 2.0e3 uA/lm, S-25 ~ 5e2.
    """
    lam = _lam(lam_um)
    amps = piecewise_linear_integral(lam, planck_W_cm2_um(lam, ILLUMINANT_A_K), response_A_W)
    return 1e6 * amps / lumens_2856_per_W_cm2()


# ------------------------------------------------------------------------ illumination
def sunlight(lam_um):
    """ILLUSTRATIVE sunlight at the ground, sun 60 deg from zenith (Fig 8.1 geometry), shape.

    Basis: a 5778 K blackbody times a two-term clear-sky extinction at air mass 2,
    exp(-2 (0.0088 lambda^-4.05 + 0.05 lambda^-1.3)) (Rayleigh plus a light aerosol),
    lambda in um; molecular absorption bands (0.76, 0.94 um ...) are left out. Relative
    units; use :func:`illumination` for absolute values.
    """
    lam = _lam(lam_um)
    ext = np.exp(-2.0 * (0.0088 * lam**-4.05 + 0.05 * lam**-1.3))
    return planck_W_cm2_um(lam, SUN_K) * ext


def moonlight(lam_um):
    """ILLUSTRATIVE moonlight: sunlight reddened by the lunar albedo, shape.

    Basis: :func:`sunlight` times a linear lunar-reflectance slope 0.07 + 0.08 (lambda -
    0.4) (the Moon's albedo roughly doubles from 0.4 to 1 um), lambda in um.
    """
    lam = _lam(lam_um)
    return sunlight(lam) * (0.07 + 0.08 * (lam - 0.4))


def starlight(lam_um):
    """ILLUSTRATIVE moonless night sky (starlight plus airglow), shape.

    Basis: Fig 8.1 and the report's note that most "starlight" is airglow and that the
    night sky is brightest in the near IR: a smooth exponential rise, about x6 from 0.55 to
    1.0 um (exp(4 (lambda - 0.55)), lambda in um), which stands for the OH airglow bands.
    Band structure is not modelled.
    """
    lam = _lam(lam_um)
    return 1e-9 * np.exp(4.0 * (lam - 0.55))


ILLUMINATION_SHAPES = {
    "sunlight": sunlight,
    "moonlight": moonlight,
    "starlight": starlight,
}

#: ILLUSTRATIVE typical photopic illuminances on the ground, fc (1 fc = 10.76 lux):
#: sun at 60 deg zenith ~ 5e3 fc; full moon ~ 1e-2 fc; quarter moon ~ 1e-3 fc;
#: clear starlight ~ 1e-4 fc; overcast starlight ~ 1e-5 fc (the usual night-vision table).
TYPICAL_ILLUMINANCE_FC = {
    "sunlight": 5.0e3,
    "overcast-day": 1.0e2,
    "full-moon": 1.0e-2,
    "quarter-moon": 1.0e-3,
    "starlight": 1.0e-4,
    "overcast-starlight": 1.0e-5,
}

#: Preset name -> (shape, typical illuminance key).
ILLUMINATION_PRESETS = {
    "sunlight": ("sunlight", "sunlight"),
    "overcast-day": ("sunlight", "overcast-day"),
    "full-moon": ("moonlight", "full-moon"),
    "quarter-moon": ("moonlight", "quarter-moon"),
    "starlight": ("starlight", "starlight"),
    "overcast-starlight": ("starlight", "overcast-starlight"),
}


def illumination(name, lam_um, illuminance_fc=1.0):
    """Spectral irradiance (W cm^-2 um^-1) of an illumination preset at ``illuminance_fc``.

    The preset's shape is scaled so that its photopic illuminance is ``illuminance_fc``
    (683 lm/W, V(lambda) of :func:`photopic`, 1 fc = 1 lm/ft^2). ILLUSTRATIVE shapes.
    """
    shape_name = ILLUMINATION_PRESETS[name][0] if name in ILLUMINATION_PRESETS else name
    shape = ILLUMINATION_SHAPES[shape_name]
    return shape(_lam(lam_um)) * (illuminance_fc / illuminance_fc_of(shape))


def illumination_per_fc(name, lam_um):
    """Preset spectral irradiance normalised to 1 fc (W cm^-2 um^-1 per fc)."""
    return illumination(name, lam_um, 1.0)


# ------------------------------------------------------------------------- reflectance
def green_vegetation(lam_um):
    """ILLUSTRATIVE green vegetation reflectance.

    Basis: the textbook leaf spectrum: ~0.05 in the blue and red (chlorophyll absorption),
    a green peak ~0.12 at 0.55 um, the "red edge" near 0.715 um and a near-IR plateau
    ~0.5: 0.05 + 0.07 exp(-((lambda-0.55)/0.04)^2) + 0.45 logistic((lambda-0.715)/0.015).
    """
    lam = _lam(lam_um)
    return 0.05 + 0.07 * _bump(lam, 0.55, 0.04) + 0.45 * _logistic((lam - 0.715) / 0.015)


def olive_paint(lam_um):
    """ILLUSTRATIVE olive-drab military paint reflectance.

    Basis: dark green in the visible (~0.07, small green peak), a weaker and broader
    near-IR rise than vegetation to ~0.3 (Fig 8.3's foreign paint climbs similarly):
    0.06 + 0.03 exp(-((lambda-0.56)/0.05)^2) + 0.24 logistic((lambda-0.74)/0.03).
    """
    lam = _lam(lam_um)
    return 0.06 + 0.03 * _bump(lam, 0.56, 0.05) + 0.24 * _logistic((lam - 0.74) / 0.03)


def soil(lam_um):
    """ILLUSTRATIVE mixed soil reflectance (Fig 8.3 "soil": dull, slowly rising).

    Basis: 0.08 + 0.25 (1 - exp(-(lambda - 0.35)/0.45)), lambda in um: ~0.1 at 0.4 um,
    ~0.25 at 1 um, no absorption features.
    """
    lam = _lam(lam_um)
    return 0.08 + 0.25 * (1.0 - np.exp(-(lam - 0.35) / 0.45))


def sand(lam_um):
    """ILLUSTRATIVE dry sand reflectance (Fig 8.3 "sand": bright, rising through the visible).

    Basis: 0.15 + 0.30 (1 - exp(-(lambda - 0.35)/0.25)), lambda in um.
    """
    lam = _lam(lam_um)
    return 0.15 + 0.30 * (1.0 - np.exp(-(lam - 0.35) / 0.25))


def dead_grass(lam_um):
    """ILLUSTRATIVE dead (dry) grass (Fig 8.3 top curve): bright, rising red to near IR.

    Basis: 0.12 + 0.35 logistic((lambda - 0.62)/0.08), lambda in um.
    """
    lam = _lam(lam_um)
    return 0.12 + 0.35 * _logistic((lam - 0.62) / 0.08)


REFLECTANCE_PRESETS = {
    "green-vegetation": green_vegetation,
    "olive-paint": olive_paint,
    "soil": soil,
    "sand": sand,
    "dead-grass": dead_grass,
}


# --------------------------------------------------------------------------- responses
def qe_to_A_W(lam_um, qe):
    """Responsivity (A/W) of a quantum efficiency: QE lambda / 1.23984 (lambda in um)."""
    return np.asarray(qe, float) * _lam(lam_um) / HC_UM_EV


def silicon_ccd(lam_um):
    """ILLUSTRATIVE front-illuminated silicon CCD/CMOS response, A/W.

    Basis: a broad QE peak of 0.45 near 0.65 um falling in the blue (gate absorption) and
    to zero at the 1.1 um silicon band gap: QE = 0.45 exp(-((lambda-0.65)/0.3)^2)
    logistic((1.08 - lambda)/0.03) logistic((lambda - 0.40)/0.03).
    """
    lam = _lam(lam_um)
    qe = (0.45 * _bump(lam, 0.65, 0.3) * _logistic((1.08 - lam) / 0.03)
          * _logistic((lam - 0.40) / 0.03))
    return qe_to_A_W(lam, qe)


def gaas_gen3(lam_um):
    """ILLUSTRATIVE GaAs (Gen III) photocathode response, A/W.

    Basis: the typical Gen III shape: QE ~0.35 flat from the green to ~0.85 um, a blue
    roll-off below 0.5 um (window/film) and a sharp cutoff near 0.9 um (GaAs band gap):
    QE = 0.35 logistic((lambda - 0.48)/0.025) logistic((0.885 - lambda)/0.012).
    Responsivity to 2856 K light ~ 2.0e3 uA/lm (data sheets: 1200-2200).
    """
    lam = _lam(lam_um)
    qe = 0.35 * _logistic((lam - 0.48) / 0.025) * _logistic((0.885 - lam) / 0.012)
    return qe_to_A_W(lam, qe)


def s25_gen2(lam_um):
    """ILLUSTRATIVE S-25 (extended-red multialkali, Gen II) photocathode response, A/W.

    Basis: QE ~0.2 in the blue falling roughly linearly to ~0.03 at 0.85 um and cutting off
    near 0.9 um: QE = (0.22 - 0.22 (lambda - 0.4)/0.55) clipped at 0.01, times
    logistic((lambda-0.36)/0.02) logistic((0.90 - lambda)/0.015). ~ 5e2 uA/lm at 2856 K
    (data sheets: 300-700).
    """
    lam = _lam(lam_um)
    qe = np.maximum(0.22 - 0.22 * (lam - 0.4) / 0.55, 0.01)
    qe = qe * _logistic((lam - 0.36) / 0.02) * _logistic((0.90 - lam) / 0.015)
    return qe_to_A_W(lam, qe)


RESPONSE_PRESETS = {
    "silicon-ccd": silicon_ccd,
    "gaas-gen3": gaas_gen3,
    "s25-gen2": s25_gen2,
}


# ---------------------------------------------------------------------- transmissions
def unity(lam_um):
    """Transmission 1 at every wavelength (e.g. the zero-range atmosphere of Eq 8.1: range
    effects are applied by Eq 8.41, Section 8.5.1 assumption b)."""
    return np.ones_like(_lam(lam_um))


def clear_path_1km(lam_um):
    """ILLUSTRATIVE clear-air transmission over a 1 km horizontal path (Fig 8.2), smooth.

    Basis: Rayleigh plus aerosol extinction exp(-(0.0088 lambda^-4.05 + 0.1 lambda^-1.3))
    with the 0.94 um water band as a Gaussian dip of depth 0.3: about 0.8 at 0.5 um and
    0.9 at 1 um.
    """
    lam = _lam(lam_um)
    t = np.exp(-(0.0088 * lam**-4.05 + 0.1 * lam**-1.3))
    return t * (1.0 - 0.3 * _bump(lam, 0.94, 0.02))


TRANSMISSION_PRESETS = {
    "unity": unity,
    "clear-1km": clear_path_1km,
}


def default_grid_um(start=0.40, stop=1.00, num=121):
    """The default static wavelength grid, um (5 nm steps over 0.4-1.0 um)."""
    return np.round(np.linspace(start, stop, num), 6)


__all__ = [
    "ILLUMINATION_PRESETS",
    "REFLECTANCE_PRESETS",
    "RESPONSE_PRESETS",
    "TRANSMISSION_PRESETS",
    "TYPICAL_ILLUMINANCE_FC",
    "default_grid_um",
    "illumination",
    "illumination_per_fc",
    "gauss_legendre_unit",
    "illuminance_fc_of",
    "linear_product_rule",
    "lumens_2856_per_W_cm2",
    "luminous_responsivity_uA_lm",
    "nodes_for_factors",
    "photopic",
    "piecewise_linear_integral",
    "planck_W_cm2_um",
    "qe_to_A_W",
]
