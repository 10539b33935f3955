"""Laboratory figures of merit: MRC for 3-bar charts and MRT for 4-bar patterns.

Minimum Resolvable Contrast (Section 8.6, Eqs 8.52-8.55) and Minimum Resolvable
Temperature (Section 9.4, Eqs 9.25-9.29), both as functions of object-space spatial
frequency xi (cy/mrad), with bar width W = 1/(2 xi) (mrad).

The bar-pattern amplitude difference replaces the system MTF. For a pattern p(x) of bars of
width W with centres c_k, P(xi') = W sinc(W xi') sum_k cos(2 pi c_k xi'), and the displayed
value at x0 is int Hsys(xi') P(xi') cos(2 pi x0 xi') dxi' (all frequencies). Then:

* 3-bar (Eqs 8.52-8.53; centres 0, +-2W): A_center at x0 = 0, A_space at x0 = W;
  P = W HW(xi') [1 + 2 cos(4 pi W xi')]. Bar length L = 5 W.
* 4-bar (Eqs 9.25-9.27; centres +-W, +-3W): H_4bar(xi') = W HW [2 cos(2 pi W xi') +
  2 cos(6 pi W xi')], A_bar at x0 = W, A_space at x0 = 2 W. Bar length L = 7 W.
  The print puts another factor W in front of Eqs 9.26-9.27; it is read as a slip (the
  spectrum H_4bar already carries W, and with it A_bar = 1, A_space = 0 for a perfect
  imager, as for the 3-bar chart).
* S_L = L int Hsys(xi') Heye(xi'/SMAG) HL(xi') dxi' (Eqs 8.54, 9.28), HL = sinc(L xi'):
  the fraction of the bar intensity kept at the bar centre after blur along the bar
  length. The bars run perpendicular to the direction of measurement, so the MTF along the
  bar is the *other* direction's Hsys (Vsys for a horizontal MRC); the print writes Hsys,
  which is the same for a symmetric imager.

Then (Eqs 8.55, 9.29)

    MRC(xi) = Hsys(xi) CTF_sys(xi) / ((A_center - A_space) S_L)
    MRT(xi) = 2 SCN_TMP Hsys(xi) CTF_sys(xi) / ((A_bar - A_space) S_L)          [K]

Hsys CTF_sys = CTF(xi/SMAG)/M_dsp * sqrt(1/(kappa g)^2 + alpha^2 sum n QH QV) (the core's
eye/sensor split). The thermal MRT converts contrast to a bar-to-space temperature
difference with C = Delta T/(2 SCN_TMP) (Section 9.3); the printed Eq 9.29 shows no such
factor (it has the form of Eq 8.55), which would leave MRT dimensionless. The system's
noise density must be the one at that SCN_TMP (a ThermalImager's system() is).
``include_eye_term=False`` drops 1/kappa^2: the gain-optimised (SCN_TMP -> 0) MRT that
is limited by noise alone.

Integrals are taken in u = W xi' (or v = L xi') on a fixed uniform Simpson grid up to the
frequency where |Hsys| (times the eye, for S_L) has fallen below 1e-7 (found on a log scan
to 1e5 cy/mrad and held out of the gradient), at most ``MAX_CYCLES`` bar widths' worth of
fringes; ``LAB_NODES`` nodes resolve them. A chain that never falls below 1e-7 (an
unphysical, unblurred imager) is truncated there, with a Gibbs error of order
1/(pi MAX_CYCLES) ~ 0.2 % in the bar amplitudes.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._numerics import safe_div, safe_sinc
from .ctf import display_modulation, system_curves
from .eye import observer_mtf
from .grids import FrequencyGrid, default_grid
from .performance import arrayify, as_system
from .system import chain_mtf

LAB_NODES = 8193  # odd, for Simpson's rule
MTF_FLOOR = 1e-7
MAX_CYCLES = 150.0  # cap on u_max = W xi_top (fringes per integral)


@functools.lru_cache(maxsize=4)
def _simpson(n=LAB_NODES):
    t = np.linspace(0.0, 1.0, n)
    w = np.ones(n)
    w[1:-1:2] = 4.0
    w[2:-1:2] = 2.0
    return t, w / (3.0 * (n - 1))


@functools.lru_cache(maxsize=1)
def _search_grid():
    """Object-space frequencies (cy/mrad) scanned for the end of the MTF: 1e-3 .. 1e5."""
    return np.geomspace(1e-3, 1e5, 801)


def _top_frequency(values, freq):
    """Highest grid frequency where values > MTF_FLOOR (no gradient)."""
    above = values > MTF_FLOOR
    top = jnp.max(jnp.where(above, freq, 0.0))
    return jax.lax.stop_gradient(jnp.where(top > 0.0, top, freq[-1]))


def bar_modulation(system, frequency, bars=3, direction="h"):
    """(A_center - A_space, S_L) of a 3-bar (Eqs 8.52-8.54) or 4-bar (Eqs 9.25-9.28) pattern.

    frequency: object-space cy/mrad (1-D); W = 1/(2 xi), L = 5 W (3-bar) or 7 W (4-bar).
    jit-compiled once per system structure (shared with :func:`mrc` / :func:`mrt`).
    """
    if bars not in (3, 4):
        raise ValueError(f"bars={bars!r}: use 3 (MRC chart) or 4 (MRT pattern)")
    _, delta_a, s_l = _terms(system, frequency, None, 1.0, bars, direction, None, True)
    return delta_a, s_l


def _terms(system, frequency, kappa, scale, bars, direction, grid, include_eye_term):
    if direction not in ("h", "v"):
        raise ValueError(f"direction={direction!r}: use 'h' or 'v'")
    system = arrayify(as_system(system))
    kappa = system.contrast_gain if kappa is None else kappa
    return _lab_figure(system, _freq(frequency), jnp.asarray(kappa, float),
                       jnp.asarray(scale, float), bars, direction,
                       grid if grid is not None else default_grid(),
                       jnp.asarray(1.0 if include_eye_term else 0.0))


def _freq(frequency):
    return jnp.abs(jnp.atleast_1d(jnp.asarray(frequency, float)))


def _bar_modulation(system, xi, bars, direction):
    width = 0.5 / xi  # W, mrad
    length = (5.0 if bars == 3 else 7.0) * width
    (pre, post), (pre_o, post_o) = (system.chains(direction),
                                    system.chains("v" if direction == "h" else "h"))
    smag = jnp.asarray(system.magnification, float)
    lum = jnp.asarray(system.luminance_fL, float)

    f_search = jnp.asarray(_search_grid())
    eye_search = observer_mtf(system.observer, f_search / smag, lum)
    top = _top_frequency(jnp.abs(chain_mtf(pre, f_search) * chain_mtf(post, f_search)),
                         f_search)
    top_l = _top_frequency(
        jnp.abs(chain_mtf(pre_o, f_search) * chain_mtf(post_o, f_search)) * eye_search,
        f_search)

    t, w = (jnp.asarray(a) for a in _simpson())
    # pattern difference in u = W xi'
    u_max = jnp.minimum(width * top, MAX_CYCLES)  # (F,)
    u = u_max[:, None] * t[None, :]
    f_u = u / width[:, None]
    h = chain_mtf(pre, f_u) * chain_mtf(post, f_u)
    if bars == 3:
        pattern = safe_sinc(u) * (1.0 + 2.0 * jnp.cos(4.0 * jnp.pi * u))
        diff = 1.0 - jnp.cos(2.0 * jnp.pi * u)  # x0 = 0 minus x0 = W
    else:
        pattern = safe_sinc(u) * 2.0 * (jnp.cos(2.0 * jnp.pi * u) + jnp.cos(6.0 * jnp.pi * u))
        diff = jnp.cos(2.0 * jnp.pi * u) - jnp.cos(4.0 * jnp.pi * u)  # x0 = W minus 2W
    delta_a = 2.0 * u_max * jnp.sum(w[None, :] * h * pattern * diff, axis=-1)

    v_max = jnp.minimum(length * top_l, 2.0 * MAX_CYCLES)
    v = v_max[:, None] * t[None, :]
    f_v = v / length[:, None]
    h_o = chain_mtf(pre_o, f_v) * chain_mtf(post_o, f_v)
    eye = observer_mtf(system.observer, f_v / smag, lum)
    s_l = 2.0 * v_max * jnp.sum(w[None, :] * h_o * eye * safe_sinc(v), axis=-1)
    return delta_a, s_l


def _hsys_ctf_sys(system, xi, direction, grid, kappa, eye_weight):
    """Hsys(xi) CTF_sys(xi) = CTF(xi/SMAG)/M_dsp sqrt(w/(kappa g)^2 + noise) (Eqs 8.42-8.44).

    eye_weight w = 1 keeps the eye term, 0 drops it (the noise-limited figure)."""
    curves = system_curves(system, grid, frequency=xi)
    noise = curves.noise_h if direction == "h" else curves.noise_v
    k = kappa * curves.gain
    m_dsp = display_modulation(jnp.asarray(system.luminance_fL, float),
                               jnp.asarray(system.glare_fL, float))
    return curves.ctf_eye / m_dsp * jnp.sqrt(eye_weight / k**2 + noise)


def mrc(system, frequency, *, direction="h", grid: FrequencyGrid | None = None, kappa=None):
    """Minimum resolvable contrast of a 3-bar chart (Eq 8.55), dimensionless, vs xi (cy/mrad).

    Infinite where the blurred chart's centre-minus-space amplitude is <= 0 (unresolvable).
    ``kappa`` defaults to the system's contrast gain. jit-compiled per system structure.
    """
    return _terms(system, frequency, kappa, 1.0, 3, direction, grid, True)[0]


def mrt(system, frequency, scn_tmp_K, *, direction="h", grid: FrequencyGrid | None = None,
        include_eye_term=True):
    """Minimum resolvable temperature of a 4-bar pattern (Eq 9.29), K, vs xi (cy/mrad).

    MRT = 2 SCN_TMP Hsys CTF_sys / ((A_bar - A_space) S_L); ``system`` must carry the
    noise density Gamma_det/SCN_TMP^2 of that SCN_TMP (a ThermalImager with that scn_tmp_K,
    or its system()). With ``include_eye_term=False`` the result is the noise-limited MRT
    2 CTF alpha sqrt(Gamma QH QV)/(M_dsp dA S_L), independent of SCN_TMP.
    """
    scale = 2.0 * jnp.asarray(scn_tmp_K, float)
    return _terms(system, frequency, None, scale, 4, direction, grid, include_eye_term)[0]


@eqx.filter_jit
def _lab_figure(system, xi, kappa, scale, bars, direction, grid, eye_weight):
    """(figure, A_center - A_space, S_L) at xi."""
    delta_a, s_l = _bar_modulation(system, xi, bars, direction)
    num = scale * _hsys_ctf_sys(system, xi, direction, grid, kappa, eye_weight)
    den = delta_a * s_l
    return jnp.where(den > 0.0, safe_div(num, den, 1.0), jnp.inf), delta_a, s_l
