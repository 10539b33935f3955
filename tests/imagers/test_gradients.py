"""Exact gradients through every imager front end against the numpy reference path.

``jax.grad`` of P(task at R) through the whole pipeline (scenario config ->
front end -> System -> CTF_sys -> TTP -> SRR -> TTPF) agrees with central finite
differences of the *reference path* (``ttpjax/reference``: the numpy front ends
``imagers_thermal.thermal_system_spec`` / ``laser_gated_system_spec`` and
``imagers_reflective.system_spec``, then adaptive quadrature and brentq band edges) at
seeded random interior design points, for 2-4 physically relevant free parameters of every
imager type in ``ttpjax.imagers.REGISTRY``.

How the two sides are computed
    JAX: :func:`jax_outputs` builds the scenario from a config whose scalar floats are
    float64 arrays (one compile per imager type serves every design point and the property
    tests of tests/imagers/test_properties.py) and takes ``jax.jacfwd`` with respect to the
    free parameters, on a 2048-node grid (the default 384 nodes leave ~1e-5 in derivatives).
    Reference: :func:`reference_performance` maps the built scenario's ``imager.spec()``
    (plain floats: the physical inputs) through the numpy front end and evaluates with the
    reference quadrature tightened by the ``tight_reference`` fixture of tests/conftest.py.
    Central differences with a relative step of 1e-4: truncation ~h^2 = 1e-8, quadrature
    noise ~1e-13 / 1e-4 = 1e-9, both far below the asserted tolerances.

Tolerances: 1e-5 relative for every type (measured numbers: ``TOLERANCE``). The reflective
and image-intensifier front ends integrate the product of their piecewise-linear spectra
exactly on both sides (JAX: Gauss-Legendre points per interval; reference: polynomial
coefficients; tests/test_spectra.py), so no spectral quadrature error separates the
two paths.

The reference side is built per front end by :func:`reference_system` (range by range
for the laser-gated imager), not by ``design.reference_inputs``, which covers the
range-independent types only.

The reference path at 1e-13 is slow (seconds per P), so the default run differences one
parameter of one front end (lwir-staring's F#, with the Jacobian compile that
tests/imagers/test_properties.py shares); every other type and parameter, the Exp 25
thermal parameters and the sensitivity of a multi-task objective are ``slow``.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ttpjax  # noqa: F401  (x64)
import ttpjax.reference.model as rm
from ttpjax import design, scenarios
from ttpjax.ctf import ctf_sys, system_curves
from ttpjax.grids import make_grid
from ttpjax.imagers import REGISTRY
from ttpjax.performance import as_system, evaluate, range_at_probability
from ttpjax.reference import imagers_reflective as RR
from ttpjax.reference import imagers_thermal as RT
from ttpjax.system import system_spec

FINE = make_grid(2048)
STEP = 1e-4  # relative central-difference step

# --------------------------------------------------------------------------- configs


def ebccd_config():
    """An EBCCD camera (Section 8.4): the i2-ccd scenario's cathode, objective, CCD and
    display with the array inside the tube (no scenario file ships one)."""
    raw = scenarios.read("i2-ccd")
    im = {k: v for k, v in raw["imager"].items() if k not in (
        "tube_gain_fL_fc", "brightness_limit_fL", "coupling", "reduction_h",
        "coupling_transmission", "taper_fiber_pitch_um", "ccd_quantum_efficiency")}
    im.update(type="ebccd", electron_gain=150.0, noise_factor=1.2)
    raw = dict(raw, name="ebccd", imager=im)
    return scenarios.validate_config(raw)


def config_for(kind):
    return ebccd_config() if kind == "ebccd" else scenarios.load_config(CASES[kind]["scenario"])


# kind -> scenario, range (km) at which P is mid-range, free parameters (the Jacobian is
# taken with respect to all of them and the slow test differences all but skip_fd, to save
# reference time: their measured errors are in TOLERANCE; thermal's F# is the default run's
# DEFAULT_CASE).
CASES = {
    "generic": dict(scenario="report-4.5", range_km=2.75, params=[
        "imager.sample_pitch_h_mrad", "imager.display.magnification",
        "imager.h_post[0].coef_mrad2"]),
    "reflective": dict(scenario="vis-ccd-day", range_km=4.5, params=[
        "imager.f_number", "imager.pitch_h_um", "imager.fill_factor_h",
        "imager.display.luminance_fL"], skip_fd=["imager.pitch_h_um"]),
    "i2-direct": dict(scenario="i2-goggle-starlight", range_km=0.45, params=[
        "imager.f_number", "imager.focal_length_cm", "imager.eyepiece_sigma_mrad",
        "imager.tube_mtf_beta_cy_mm"]),
    "i2-ccd": dict(scenario="i2-ccd", range_km=2.0, params=[
        "imager.f_number", "imager.reduction_h", "imager.coupling_transmission",
        "imager.display.luminance_fL"], skip_fd=["imager.display.luminance_fL"]),
    "ebccd": dict(scenario=None, range_km=2.0, params=[
        "imager.electron_gain", "imager.f_number", "imager.pitch_h_um",
        "imager.read_noise_electrons"], skip_fd=["imager.f_number"]),
    "thermal": dict(scenario="lwir-staring", range_km=3.0, params=[
        "imager.f_number", "imager.pitch_um", "imager.dstar_cm_sqrtHz_per_W",
        "imager.display.luminance_fL"], skip_fd=["imager.f_number"]),
    "laser-gated": dict(scenario="lrg-speckle", range_km=3.0, params=[
        "imager.aperture_mm", "imager.detector_um", "imager.proximity_beta_cy_mrad",
        "imager.luminance_fL"], skip_fd=["imager.luminance_fL"]),
}
DEFAULT_CASE = ("thermal", ["imager.f_number"])
# Ranges of every JAX evaluation, range_km x RANGE_FACTORS, P differentiated at INDEX: the
# same shapes in tests/imagers/test_properties.py, so both files share one compile per type.
RANGE_FACTORS = (0.1, 0.3, 0.6, 1.0, 1.6, 2.5, 4.0, 8.0)
INDEX = 3


def ranges_for(kind):
    return CASES[kind]["range_km"] * np.asarray(RANGE_FACTORS)


# --------------------------------------------------------------------------- JAX side


def traced_config(config):
    """The design layer's conversion (``design.array_config``): scalar floats -> float64 arrays,
    dynamic under ``eqx.filter_jit`` (one compile per config structure); lists of numbers
    (wavelength grids, tables) -> Python floats, static; ``ranges`` stays Python."""
    return design.array_config(config)


def design_system(scenario, range_km):
    """The core System of a built scenario (at ``range_km`` for range-dependent imagers)."""
    im = scenario.imager
    return im.system_at(range_km) if getattr(im, "range_dependent", False) else as_system(im)


def _outputs(theta, cfg, paths, ranges, index, grid):
    """Differentiated outputs y and everything else as aux.

    y = [P, TTP, SRR_H, SRR_V] at ranges[index], ln CTFH_sys and ln CTFV_sys at the grid
    node nearest eye-space 0.3 cy/mrad (``OUTPUTS``). aux: y, the Performance over
    ``ranges``, CTF_sys (H, V), the naked-eye CTF and |Hsys|, |Vsys| on the grid and the
    display luminance (for a range-dependent imager, its system at ranges[index])."""
    for k, p in enumerate(paths):
        cfg = design.set_value(cfg, p, theta[k])
    sc = scenarios.build(cfg)
    perf = evaluate(sc.imager, sc.target, sc.task, ranges, atmosphere=sc.atmosphere,
                    enhancement=sc.enhancement, grid=grid)
    system = design_system(sc, ranges[index])
    curves = system_curves(system, grid)
    h, v = ctf_sys(curves)
    node = int(np.argmin(np.abs(np.log(np.asarray(grid.f_eye) / 0.3))))
    y = jnp.stack([perf.probability[index], perf.ttp[index], perf.srr_h[index],
                   perf.srr_v[index], jnp.log(h[node]), jnp.log(v[node])])
    return y, dict(y=y, perf=perf, ctf_h=h, ctf_v=v, ctf_eye=curves.ctf_eye,
                   mtf_h=jnp.abs(curves.mtf_h), mtf_v=jnp.abs(curves.mtf_v),
                   luminance_fL=system.luminance_fL)


# Forward mode: a handful of parameters; compiles faster than jacrev here (~25 s vs ~37 s).
_JAC = eqx.filter_jit(jax.jacfwd(_outputs, has_aux=True))
OUTPUTS = ("P", "TTP", "SRR_H", "SRR_V", "ln CTFH_sys", "ln CTFV_sys")


def jax_outputs(config, paths, theta, ranges=None, index=INDEX, grid=FINE):
    """(Jacobian d y / d theta (len(OUTPUTS) x len(paths)), aux) of :func:`_outputs` at
    physical values ``theta``; ``ranges`` defaults to :func:`ranges_for` the config's type.
    One compile per (imager type, paths, grid): every design with the same config
    structure reuses it."""
    if ranges is None:
        ranges = ranges_for(config["imager"]["type"])
    jac, aux = _JAC(jnp.asarray(theta, float), traced_config(config), tuple(paths),
                    jnp.asarray(ranges, float), index, grid)
    return np.asarray(jac), aux


def _r50(theta, cfg, paths, grid):
    for k, p in enumerate(paths):
        cfg = design.set_value(cfg, p, theta[k])
    sc = scenarios.build(cfg)
    return range_at_probability(sc.imager, sc.target, sc.task, 0.5, atmosphere=sc.atmosphere,
                                enhancement=sc.enhancement, grid=grid, r_min_km=1e-3,
                                r_max_km=1e3)[0]


_R50 = eqx.filter_jit(jax.value_and_grad(_r50))


def jax_r50(config, paths, theta, grid=FINE):
    """(R50 km, d R50 / d theta): the implicit-function derivative of range@0.5."""
    v, g = _R50(jnp.asarray(theta, float), traced_config(config), tuple(paths), grid)
    return float(v), np.asarray(g)


def reference_system(imager, range_km=None):
    """ReferenceSystem of a JAX front end from its plain ``spec()`` via the numpy front end.

    thermal -> imagers_thermal.thermal_system_spec; laser-gated -> laser_gated_system_spec at
    ``range_km`` (with its ``speckle_psd`` component factory); reflective and the
    intensifiers -> imagers_reflective.system_spec; generic (no front-end physics) ->
    ttpjax.system.system_spec of its System."""
    kind = type(imager).DOMAIN.name
    if kind == "thermal":
        return rm.ReferenceSystem(RT.thermal_system_spec(imager.spec()))
    if kind == "laser-gated":
        return rm.ReferenceSystem(RT.laser_gated_system_spec(imager.spec(), float(range_km)),
                                  mtf_factory=RT.mtf_factory)
    if kind == "generic":
        return rm.ReferenceSystem(system_spec(imager.system()))
    return rm.ReferenceSystem(RR.system_spec(imager.spec()))


def reference_conditions(scenario):
    """(target, atmosphere, enhancement, task) dicts; the task with chance removed."""
    f = float
    return ({"size_m": f(scenario.target.size_m), "contrast": f(scenario.target.contrast)},
            {"extinction_per_km": f(scenario.atmosphere.extinction_per_km),
             "sky_to_ground": f(scenario.atmosphere.sky_to_ground)},
            {"mode": scenario.enhancement.mode,
             "display_contrast": f(scenario.enhancement.display_contrast)},
            {"v50": f(scenario.task.v50), "ttpf": scenario.task.ttpf, "p_chance": 0.0,
             "mistakes": False, "direction": scenario.task.direction})


def reference_performance(config, ranges, v50=None):
    """Reference performance dict (arrays over ``ranges``) of a plain config."""
    sc = scenarios.build(design.plain_config(config))
    target, atm, enh, task = reference_conditions(sc)
    if v50 is not None:
        task = dict(task, v50=float(v50))
    shared = None if getattr(sc.imager, "range_dependent", False) else reference_system(
        sc.imager)
    rows = [rm.performance(shared or reference_system(sc.imager, r), target, atm, enh, task,
                           [float(r)]) for r in np.atleast_1d(ranges)]
    return {k: np.array([row[k][0] for row in rows]) for k in rows[0]}


def reference_objective(config, objective):
    """A probability objective (``probability@R`` terms, weighted, per-term tasks) on the
    reference path."""
    obj = design.parse_objective(objective)
    sc = scenarios.build(design.plain_config(config))
    total = 0.0
    for t in obj.terms:
        if t.kind != "probability":
            raise NotImplementedError(t.kind)
        v50 = float(design.term_task(t, sc.task).v50)
        total += t.weight * reference_performance(config, [t.a], v50)["probability"][0]
    return total


def central_difference(f, theta, i, rel=STEP):
    """(Second-order central difference of f along theta[i] with step rel |theta[i]|, and
    the mean of the two values: f(theta) to O(rel^2) = 1e-8, one evaluation saved)."""
    h = rel * abs(theta[i])
    e = np.zeros_like(theta)
    e[i] = h
    fp, fm = f(theta + e), f(theta - e)
    return (fp - fm) / (2.0 * h), 0.5 * (fp + fm)


def interior_point(config, paths, seed, spread=0.1):
    """theta = start x exp(U(-spread, spread)) (seeded), kept inside the validated domain
    (a draw that leaves it, e.g. fill factor > 1, is scaled back towards the start)."""
    start = np.array([float(design.get_value(config, p)) for p in paths])
    u = np.random.default_rng(seed).uniform(-spread, spread, start.shape)
    for shrink in (1.0, 0.5, 0.25, -0.5, 0.0):
        theta = start * np.exp(shrink * u)
        cfg = config
        for p, v in zip(paths, theta):
            cfg = design.set_value(cfg, p, float(v))
        try:
            scenarios.validate_config(cfg)
            return theta, cfg
        except ValueError:
            continue
    raise AssertionError("unreachable: the start is valid")


def with_values(config, paths, theta):
    for p, v in zip(paths, theta):
        config = design.set_value(config, p, float(v))
    return config


def check_gradient(kind, paths, seed, rtol, value_rtol=None, base=None, fd_paths=None,
                   range_km=None):
    """d P(range_km) / d theta by jax.jacfwd (all ``paths``) against reference central
    differences along ``fd_paths`` (default: all). Returns (value error, {path: error})."""
    base = config_for(kind) if base is None else base
    r = CASES[kind]["range_km"] if range_km is None else range_km
    theta, _ = interior_point(base, paths, seed)
    jac, aux = jax_outputs(base, paths, theta, r * np.asarray(RANGE_FACTORS))
    p_jax = float(aux["y"][0])

    def f(t):
        return reference_performance(with_values(base, paths, t), [r])["probability"][0]

    errors, p_ref = {}, None
    for i, path in enumerate(paths):
        if fd_paths is not None and path not in fd_paths:
            continue
        fd, mean = central_difference(f, theta, i)
        p_ref = mean if p_ref is None else p_ref
        g = jac[0, i]
        assert np.isfinite(g) and fd != 0.0, (path, g, fd)
        errors[path] = abs(g - fd) / abs(fd)
    assert 0.15 < p_ref < 0.85, f"{kind}: choose R with P mid-range (P = {p_ref})"
    value_err = abs(p_jax - p_ref) / p_ref
    print(f"{kind}: P(R={r} km) {p_ref:.6f}, value rel {value_err:.1e}; gradient rel "
          + ", ".join(f"{k.split('.')[-1]} {v:.1e}" for k, v in errors.items()))
    for path, err in errors.items():
        assert err < rtol, f"{kind} {path} at {theta}: relative gradient error {err:.2e}"
    if value_rtol is not None:
        assert value_err < value_rtol, (p_jax, p_ref)
    return value_err, errors


# --------------------------------------------------------------------------- tests

# kind -> (asserted relative tolerance of the gradient, reason with the measured worst error
# over the CASES parameters at seed 1; value = |P_jax / P_ref - 1| at that point).
TOLERANCE = {
    "generic": (1e-5, "measured 1.6e-6 (value 3e-9): the JAX grid only"),
    "thermal": (1e-5, "measured 2.8e-7 (value 2e-7): delta (Eq 9.9) is Gauss-Legendre in "
                "JAX and adaptive quad in the reference, both ~1e-12"),
    "laser-gated": (1e-5, "measured 1.7e-7 (value 2e-9)"),
    "reflective": (1e-5, "measured 2.6e-6 (value 6e-8): the JAX grid, as for generic"),
    # Intensifiers: both paths integrate the piecewise-linear spectra exactly, so the GaAs
    # cathode's sharp red cutoff costs nothing (tests/test_spectra.py); the trapezoid rule on
    # the 5 nm nodes would leave ~1e-4 in the photocurrents and 2e-5..9e-5 in dP/dtheta.
    "i2-direct": (1e-5, "measured 1.2e-8 (value 1e-9)"),
    "i2-ccd": (1e-5, "measured 3.0e-7 (value 1.8e-7)"),
    "ebccd": (1e-5, "measured 9.3e-7 (value 1.2e-7)"),
}
QUAD = pytest.mark.filterwarnings("ignore:reference quad:scipy.integrate.IntegrationWarning")


@pytest.mark.slow
@QUAD
def test_gradient_thermal_matches_reference_fd(tight_reference):
    """Default run: lwir-staring, d P(3 km) / d F# vs reference FD to 1e-5 (measured 2.8e-7;
    value 2e-7; the pitch, 2.3e-7, is differenced by the slow every-type test). The jacfwd
    compile is shared with the other thermal parameters and tests/imagers/test_properties.py."""
    kind, fd_paths = DEFAULT_CASE
    check_gradient(kind, CASES[kind]["params"], 1, 1e-5, value_rtol=1e-5, fd_paths=fd_paths)


@pytest.mark.slow
@QUAD
@pytest.mark.parametrize("kind", sorted(CASES))
def test_gradient_every_imager_type(kind, tight_reference):
    """Every REGISTRY type, its CASES parameters, at a seeded interior point."""
    paths = CASES[kind]["params"]
    fd = [p for p in paths if p not in CASES[kind].get("skip_fd", ())]
    check_gradient(kind, paths, 1, TOLERANCE[kind][0], fd_paths=fd)


def exp25_without_display_table():
    """exp25-mwir (MWIR staring, 2 replicate e-zoom stages) with fill factor 0.9, 10 ms
    integration and boost 1.5, but without the Table A1 display MTF: that piecewise-linear
    table makes every reference noise-bandwidth quadrature crawl over its kinks (~200 s per
    P at the default reference tolerance), so the Exp 25 table is left to the parity tests."""
    raw = scenarios.read("exp25-mwir")
    raw["imager"] = {k: v for k, v in raw["imager"].items()
                     if not k.startswith("display_mtf") and k != "detector_um"}
    raw["imager"].update(fill_factor=0.9, integration_time_s=0.01, boost_gain=1.5)
    return scenarios.validate_config(raw)


@pytest.mark.slow
@QUAD
def test_gradient_thermal_exp25_parameters(tight_reference):
    """F#, pitch, fill factor, boost gain, luminance and integration time at P(3.5 km) of the
    Exp 25 sensor: Jacobian in all six, differenced in the four that lwir-staring does not
    cover (pitch and luminance: measured 1.8e-6, 2.1e-6 here). Measured: F# 9.8e-7, fill
    9.2e-7, boost 1.4e-6, t_int 4.9e-8; value 1.7e-7."""
    params = ["imager.f_number", "imager.pitch_um", "imager.fill_factor", "imager.boost_gain",
              "imager.display.luminance_fL", "imager.integration_time_s"]
    check_gradient("thermal", params, 3, 1e-5, value_rtol=1e-5,
                   base=exp25_without_display_table(), range_km=3.5,
                   fd_paths=["imager.f_number", "imager.fill_factor", "imager.boost_gain",
                             "imager.integration_time_s"])


@pytest.mark.slow
@QUAD
def test_sensitivity_and_multi_task_objective(tight_reference):
    """design.sensitivity of a weighted two-task objective (lwir-staring): the elasticities
    d ln(obj) / d ln(theta) equal theta / obj x central differences of the same objective
    on the reference path, to 1e-5 relative."""
    cfg = config_for("thermal")
    objective = "0.4*probability@3[identify] + 0.6*probability@9[detect]"
    params = ["imager.f_number", "imager.pitch_um", "imager.display.luminance_fL"]
    rows = design.sensitivity(cfg, objective, params, grid=FINE)
    theta = np.array([float(design.get_value(cfg, p)) for p in params])

    def f(t):
        return reference_objective(with_values(cfg, params, t), objective)

    by_path = {r["path"]: r for r in rows}
    for i, p in enumerate(params):
        fd, obj = central_difference(f, theta, i)
        assert 0.15 < obj < 0.85 and rows[0]["objective"] == pytest.approx(obj, rel=1e-5)
        el_ref = theta[i] / obj * fd
        print(f"sensitivity {p}: elasticity {by_path[p]['elasticity']:.8f} vs reference "
              f"{el_ref:.8f} (rel {abs(by_path[p]['elasticity'] / el_ref - 1):.1e})")
        assert by_path[p]["elasticity"] == pytest.approx(el_ref, rel=1e-5), p
        assert by_path[p]["value"] == theta[i]


@pytest.mark.parametrize("kind", sorted(CASES))
def test_design_layer_traces_every_imager_type(kind):
    """design.Problem's traced config builds every front end (eval_shape: no compile),
    including those that read their spectral grid imager.wavelength_um with numpy."""
    cfg = config_for(kind)
    path = CASES[kind]["params"][0]
    prob = design.Problem(cfg, "probability@1.0", [path], check=False)

    def build(theta, config):
        return scenarios.build(design.design_config(theta, config, prob.spec)).imager

    out = eqx.filter_eval_shape(build, jnp.asarray(prob.start), prob._cfg)
    assert type(out) is REGISTRY[cfg["imager"]["type"]]
