"""Line-of-sight motion of the front ends: Gaussian jitter, linear smear, sinusoidal vibration.

Every front end with an integration time (the reflected-light camera, the intensified CCD
cameras, the staring and scanning thermal imagers) takes the keys of
:data:`MOTION_PARAMS`; every front end takes :data:`JITTER_PARAM`. They become pre-noise
MTFs (motion blurs the scene, not the noise that enters after it; docs/model.md section
8), one set per axis:

* jitter, random: exp(-2 pi^2 sigma^2 f^2), sigma the one-axis rms (:func:`ttpjax.mtf.jitter`,
  both axes);
* smear, a constant angular rate v during the integration time t: sinc(v t f)
  (:class:`ttpjax.mtf.Smear`); t is the front end's own integration (or dwell) time;
* vibration, sinusoidal with amplitude a (zero-to-peak), fast compared with 1/t:
  J0(2 pi a f) (:class:`ttpjax.mtf.Vibration`).

All three are identically 1 at their default 0 (``MTF.is_identity``), so a scenario that
gives none of them compiles to the model it had without them.
"""

from __future__ import annotations

from ..mtf import Smear, Vibration, jitter
from ..params import Param

JITTER_PARAM = Param("jitter_rms_mrad", "float", "mrad", "line-of-sight jitter rms, one axis "
                     "(Gaussian)", low=0.0, high=1e3, default=0.0)

MOTION_PARAMS = (
    Param("smear_rate_h_mrad_per_s", "float", "mrad/s", "horizontal line-of-sight rate "
          "during the integration time (linear smear, sinc(v t f))", low=0.0, high=1e5,
          default=0.0),
    Param("smear_rate_v_mrad_per_s", "float", "mrad/s", "vertical line-of-sight rate during "
          "the integration time", low=0.0, high=1e5, default=0.0),
    Param("vibration_h_mrad", "float", "mrad", "horizontal sinusoidal vibration amplitude, "
          "zero-to-peak (J0(2 pi a f))", low=0.0, high=1e3, default=0.0),
    Param("vibration_v_mrad", "float", "mrad", "vertical sinusoidal vibration amplitude, "
          "zero-to-peak", low=0.0, high=1e3, default=0.0),
)

#: The motion keys, in the order of :data:`MOTION_PARAMS` (also the front ends' field names).
MOTION_KEYS = tuple(p.name for p in MOTION_PARAMS)


def motion_config(cfg) -> dict:
    """The :data:`MOTION_PARAMS` values of a validated ``[imager]`` table, by field name."""
    return {k: cfg[k] for k in MOTION_KEYS}


def motion_mtfs(imager, time_s):
    """(horizontal, vertical) pre-noise motion MTFs of ``imager``: jitter, smear over
    ``time_s`` (s) and vibration, from its ``jitter_rms_mrad`` and :data:`MOTION_KEYS`
    fields. Components at 0 are identities, which the core leaves out."""
    jit = jitter(imager.jitter_rms_mrad)
    h = (jit, Smear(imager.smear_rate_h_mrad_per_s, time_s),
         Vibration(imager.vibration_h_mrad))
    v = (jit, Smear(imager.smear_rate_v_mrad_per_s, time_s),
         Vibration(imager.vibration_v_mrad))
    return h, v
