"""Helpers shared by the study scripts (run as ``python studies/NAME.py``)."""

from __future__ import annotations

import numpy as np


def r_at(range_km, p, level=0.5):
    """Range (km) where P falls through ``level`` (log-range interpolation), or None."""
    r, p = np.asarray(range_km), np.asarray(p)
    below = np.nonzero(p < level)[0]
    if below.size == 0 or below[0] == 0:
        return None
    i = below[0]
    x0, x1 = np.log(r[i - 1]), np.log(r[i])
    return float(np.exp(x0 + (level - p[i - 1]) * (x1 - x0) / (p[i] - p[i - 1])))
