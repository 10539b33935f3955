"""Reference (numpy) specs of the line-of-sight motion MTFs of a front end (no jax import).

Jitter exp(-2 pi^2 sigma^2 f^2), smear sinc(v t f) over the front end's integration time t,
vibration J0(2 pi a f) (built by :mod:`ttpjax.reference.mtf`; the JAX side is
:mod:`ttpjax.imagers._motion`). The keys are those of a front end's ``spec()``.
"""

from __future__ import annotations


def jitter_spec(s) -> dict:
    """The Gaussian jitter component of a front-end spec."""
    return {"kind": "gaussian", "sigma_mrad": float(s["jitter_rms_mrad"])}


def motion_specs(s, time_s) -> tuple[list, list]:
    """(horizontal, vertical) component specs: jitter, smear over ``time_s`` (s), vibration."""
    out = []
    for axis in ("h", "v"):
        out.append([jitter_spec(s),
                    {"kind": "smear", "rate_mrad_per_s": float(s[f"smear_rate_{axis}_mrad_per_s"]),
                     "time_s": float(time_s)},
                    {"kind": "vibration", "amplitude_mrad": float(s[f"vibration_{axis}_mrad"])}])
    return out[0], out[1]
