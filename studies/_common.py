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


def plot_p_vs_range(curves, title, path, ylabel="P (recognise, chance removed)"):
    """One P-vs-range figure: ``curves`` maps a label to (range_km, probability)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for label, (r, p) in curves.items():
        ax.plot(r, p, label=label)
    ax.set_xlabel("range (km)")
    ax.set_ylabel(ylabel)
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
