"""Parity registry: the JAX path against the independent numpy reference path.

One table of (quantity, tolerance, reason) checked on 200 seeded random generic designs
over the documented domain (Diffraction + detector + jitter before noise, display spot +
boost after it, Barten eye, sampled, glare, atmosphere with path radiance). The reference
integrates adaptively and solves band edges with brentq, so agreement checks the JAX grid,
kernel and band-edge discretisation rather than repeating them. The same quantities are
checked per range on designs seen through turbulence (the range-dependent chain).
"""

import dataclasses
import math

import jax.numpy as jnp
import numpy as np
import pytest

import ttpjax
import ttpjax.reference.model as ref
from ttpjax.mtf import Boost, Detector, Diffraction, Gaussian, Smear, Vibration
from ttpjax.reference import turbulence as ref_turbulence
from ttpjax.system import system_spec
from ttpjax.turbulence import TurbulencePath

N_DESIGNS = 200
CHUNKS = 8
# The default suite checks half of FAST (every 25th design and the two worst of the
# registry's reasons, 153: TTP, 144: SRR); `make test-slow` the other half and the other 190.
FAST = sorted({*range(0, N_DESIGNS, 25), 144, 153})

# name -> (relative tolerance, absolute tolerance, reason)
REGISTRY = {
    "ctf_sys_h": (1e-6, 0.0, "QH by trapezoid on the log grid (Gaussian kernel, ~11 nodes "
                  "per kernel width) is accurate to ~1e-9; quad epsrel 1e-9"),
    "ctf_sys_v": (1e-6, 0.0, "as ctf_sys_h"),
    "ttp": (5e-5, 0.0, "O(h^4) band integral on the 192-node default grid: typically "
            "~5e-6 (benchmarks/bench_grid.py), worst of the 200 designs 2.1e-5 (design 153, a "
            "small TTP); the project requirement is 1e-4; reference epsrel 1e-7"),
    "n_resolved": (5e-5, 0.0, "proportional to TTP"),
    "srr_h": (2e-4, 1e-6, "per-interval cubic rule, 48 nodes per nu, sign-change intervals "
              "split at their roots (ttpjax.sampling): worst of the 200 designs 2.8e-4 "
              "relative on a tiny SRR (design 144, 1.7e-5: 5e-9 absolute), 5.3e-5 wherever "
              "the error exceeds 1e-7, median 3.1e-6, worst absolute 4e-7 (the 1001-node "
              "trapezoid before it: 2.6e-4, typically ~1e-5); tiny SRRs judged absolutely"),
    "srr_v": (2e-4, 1e-6, "as srr_h"),
    "probability": (0.0, 2e-5, "dP = dN/N * O(1); N within 2e-5 and SRR within 2e-4"),
}


def _design(rng, index):
    """One random generic design over the documented domain (object-space units)."""
    pitch = rng.uniform(0.02, 0.2)  # mrad
    nyq = 0.5 / pitch
    f_eye_nyq = rng.uniform(0.3, 3.0)  # half-sample frequency at the eye, cy/mrad
    smag = nyq / f_eye_nyq
    wavelength = rng.uniform(0.5, 10.0)
    cutoff = rng.uniform(0.7, 3.0) / pitch  # optics cutoff D/lambda, cy/mrad
    aperture_mm = cutoff * wavelength
    lum = math.exp(rng.uniform(math.log(0.1), math.log(100.0)))
    h_pre = (Diffraction(wavelength, aperture_mm), Detector(pitch * rng.uniform(0.3, 1.0)),
             Gaussian(pitch * rng.uniform(0.0, 0.3)))
    v_pre = (Diffraction(wavelength, aperture_mm), Detector(pitch * rng.uniform(0.3, 1.0)),
             Gaussian(pitch * rng.uniform(0.0, 0.3)))
    h_post = (Gaussian(pitch * rng.uniform(0.2, 0.6)), Boost(rng.uniform(1.0, 3.0), pitch))
    v_post = (Gaussian(pitch * rng.uniform(0.2, 0.6)), Boost(rng.uniform(1.0, 2.0), pitch))
    density = math.exp(rng.uniform(math.log(1e-8), math.log(1e-4)))
    imager = ttpjax.GenericImager(
        h_pre=h_pre, h_post=h_post, v_pre=v_pre, v_post=v_post,
        noise_psd=density * lum**2, luminance_fL=lum, magnification=smag,
        observer=ttpjax.Observer(field_deg=rng.uniform(3.0, 20.0), eyes=1 + index % 2),
        glare_fL=lum * rng.uniform(0.0, 0.1),
        sample_pitch_h_mrad=pitch, sample_pitch_v_mrad=pitch * rng.uniform(1.0, 2.0),
    )
    target = {"size_m": rng.uniform(2.0, 5.0),
              "contrast": math.exp(rng.uniform(math.log(0.01), math.log(0.5)))}
    atmosphere = {"extinction_per_km": -math.log(rng.uniform(0.5, 0.95)),
                  "sky_to_ground": rng.uniform(1.0, 5.0)}
    task = {"v50": rng.uniform(5.0, 25.0), "ttpf": "default", "p_chance": 0.0,
            "mistakes": False}
    return imager, target, atmosphere, task, nyq


def _designs():
    rng = np.random.default_rng(20041230)
    return [_design(rng, i) for i in range(N_DESIGNS)]


DESIGNS = _designs()
ENH = {"mode": "none", "display_contrast": 0.5}


def _jax(imager, target, atmosphere, task, nyq):
    tgt = ttpjax.Target(target["size_m"], target["contrast"])
    tsk = ttpjax.Task(task["v50"])
    atm = ttpjax.Atmosphere(atmosphere["extinction_per_km"], atmosphere["sky_to_ground"])
    r50, ok = ttpjax.range_at_probability(imager, tgt, tsk, 0.5, atmosphere=atm,
                                          r_min_km=1e-3, r_max_km=1e3)
    ranges = jnp.asarray([0.5, 1.3]) * r50
    perf = ttpjax.evaluate(imager, tgt, tsk, ranges, atmosphere=atm)
    freqs = jnp.asarray([0.1, 0.3, 0.7]) * nyq
    curves = ttpjax.system_curves(imager.system(), ttpjax.default_grid(), freqs)
    h, v = ttpjax.ctf_sys(curves)
    return {
        "ranges": np.asarray(ranges), "freqs": np.asarray(freqs), "ok": bool(ok),
        "ctf_sys_h": np.asarray(h), "ctf_sys_v": np.asarray(v),
        "ttp": np.asarray(perf.ttp), "n_resolved": np.asarray(perf.n_resolved),
        "srr_h": float(perf.srr_h[0]), "srr_v": float(perf.srr_v[0]),
        "probability": np.asarray(perf.probability),
    }


def _reference(imager, target, atmosphere, task, got):
    spec = system_spec(imager.system())
    rs = ref.ReferenceSystem(spec)
    perf = ref.performance(rs, target, atmosphere, ENH, task, got["ranges"])
    return {
        "ctf_sys_h": rs.ctf_sys_h(got["freqs"]), "ctf_sys_v": rs.ctf_sys_v(got["freqs"]),
        "ttp": perf["ttp"], "n_resolved": perf["n_resolved"],
        "srr_h": perf["srr_h"][0], "srr_v": perf["srr_v"][0],
        "probability": perf["probability"],
    }


def _with_motion(design, rng):
    """A design with line-of-sight smear (length up to one pitch over a 1/60 s field) and
    vibration (amplitude up to 0.3 pitch) before noise, drawn from ``rng`` (the designs'
    own draws are untouched)."""
    imager, *rest = design
    nyq = rest[-1]
    pitch = 0.5 / nyq
    t = 1.0 / 60.0

    def motion():
        return (Smear(rng.uniform(0.0, 1.0) * pitch / t, t),
                Vibration(rng.uniform(0.0, 0.3) * pitch))

    moved = dataclasses.replace(imager, h_pre=imager.h_pre + motion(),
                                v_pre=imager.v_pre + motion())
    return (moved, *rest)


#: The FAST designs with motion (tests/imagers/test_motion.py checks the front ends' own).
MOTION_DESIGNS = [_with_motion(DESIGNS[i], np.random.default_rng(1000 + i)) for i in FAST]


def _check(indices, designs=DESIGNS):
    failures = []
    for i in indices:
        imager, target, atmosphere, task, nyq = designs[i]
        got = _jax(imager, target, atmosphere, task, nyq)
        assert got["ok"], f"design {i}: P = 0.5 not bracketed in 1 m .. 1000 km"
        want = _reference(imager, target, atmosphere, task, got)
        for name, (rtol, atol, _reason) in REGISTRY.items():
            a, b = np.asarray(got[name], float), np.asarray(want[name], float)
            if not np.allclose(a, b, rtol=rtol, atol=atol):
                err = np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))
                failures.append(f"design {i} {name}: jax {a} ref {b} (rel {err:.2e})")
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize("chunk", [0, pytest.param(1, marks=pytest.mark.slow)])
def test_parity_registry(chunk):
    """The FAST designs, in two halves (the second with make test-slow)."""
    _check(FAST[chunk::2])


@pytest.mark.slow
def test_parity_registry_with_motion():
    """The FAST designs with smear and vibration (sinc and J0 lobes in the band)."""
    _check(range(len(MOTION_DESIGNS)), MOTION_DESIGNS)


@pytest.mark.slow
@pytest.mark.parametrize("chunk", range(CHUNKS))
def test_parity_registry_all_200(chunk):
    """The other 190 designs: with the default run's FAST, all 200."""
    _check([i for i in range(N_DESIGNS) if i not in FAST][chunk::CHUNKS])


# --------------------------------------------------------------------------- turbulence

# The turbulence MTF makes the chain range dependent: CTF_sys, the Section 4.4 peak and the
# SRR are evaluated per range by JAX (vmapped) and rebuilt per range by the reference
# (ttpjax.reference.turbulence: its own r0, quadrature for HV 5/7, the literal bracket).
N_TURBULENT = 8


def _turbulence_path(rng, index):
    exposure, field = (("long", "near"), ("short", "near"), ("short", "far"))[index % 3]
    if index % 4 == 3:
        return TurbulencePath(exposure, profile="hv57", field=field,
                              zenith_deg=rng.uniform(60.0, 90.0),
                              sensor_height_m=rng.uniform(0.0, 30.0))
    cn2 = math.exp(rng.uniform(math.log(1e-15), math.log(2e-13)))
    return TurbulencePath(exposure, cn2, field=field)


TURBULENT = [_turbulence_path(np.random.default_rng(230 + i), i) for i in range(N_TURBULENT)]


def _check_turbulent(index):
    imager, target, atmosphere, task, nyq = DESIGNS[index]
    path = TURBULENT[index]
    tgt = ttpjax.Target(target["size_m"], target["contrast"])
    tsk = ttpjax.Task(task["v50"])
    atm = ttpjax.Atmosphere(atmosphere["extinction_per_km"], atmosphere["sky_to_ground"], path)
    r50, ok = ttpjax.range_at_probability(imager, tgt, tsk, 0.5, atmosphere=atm,
                                          r_min_km=1e-3, r_max_km=1e3)
    assert bool(ok), f"turbulent design {index}: P = 0.5 not bracketed"
    ranges = np.asarray([0.5, 1.3]) * float(r50)
    perf = ttpjax.evaluate(imager, tgt, tsk, jnp.asarray(ranges), atmosphere=atm)
    turbulent = atm.turbulent(imager)
    freqs = jnp.asarray([0.1, 0.3, 0.7]) * nyq
    factory = ref_turbulence.mtf_factory()
    failures = []
    for j, r in enumerate(ranges):
        system = turbulent.system_at(r)
        h, v = ttpjax.ctf_sys(ttpjax.system_curves(system, ttpjax.default_grid(), freqs))
        spec = ref_turbulence.with_turbulence(system_spec(imager.system()),
                                              system.h_pre[-1].spec())
        rs = ref.ReferenceSystem(spec, mtf_factory=factory)
        want = ref.performance(rs, target, atmosphere, ENH, task, [r])
        got = {"ctf_sys_h": h, "ctf_sys_v": v, "ttp": perf.ttp[j],
               "n_resolved": perf.n_resolved[j], "srr_h": perf.srr_h[j],
               "srr_v": perf.srr_v[j], "probability": perf.probability[j]}
        want = {"ctf_sys_h": rs.ctf_sys_h(np.asarray(freqs)),
                "ctf_sys_v": rs.ctf_sys_v(np.asarray(freqs)),
                **{k: want[k][0] for k in ("ttp", "n_resolved", "srr_h", "srr_v",
                                           "probability")}}
        for name, (rtol, atol, _reason) in REGISTRY.items():
            a, b = np.asarray(got[name], float), np.asarray(want[name], float)
            if not np.allclose(a, b, rtol=rtol, atol=atol):
                err = np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))
                failures.append(f"turbulent design {index} at {r:.4g} km {name}: jax {a} "
                                f"ref {b} (rel {err:.2e})")
    assert not failures, "\n".join(failures)


@pytest.mark.slow
@pytest.mark.parametrize("index", range(N_TURBULENT))
def test_parity_registry_turbulent(index):
    """Designs of the registry seen through turbulence, the registry's quantities per range:
    long and short exposure, near and far field, constant Cn^2 and HV 5/7 slant paths (each
    compiles a range-dependent model: slow)."""
    _check_turbulent(index)
