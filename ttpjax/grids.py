"""Fixed, static-shaped frequency grids with quadrature weights (docs/model.md section 1).

The model grid is logarithmic in *eye-space* frequency, f_eye = exp(s), s uniform on
[ln f_min, ln f_max]; object-space nodes are xi = SMAG f_eye. Two things follow:

* the eye MTF on the grid depends on luminance only, not on magnification;
* Barten's bandpass filter B(xi'/xi)^2 = exp(-4.4 (s' - s)^2) depends on s' - s only, so
  the horizontal noise bandwidth QH(xi_i) of Eq 4.3 is one fixed matrix (the eye-filter
  kernel) applied to the squared post-noise MTF: a batch of designs is one matrix product.

Integrals use the trapezoid rule in s (dxi = SMAG e^s ds), exact to many digits for the
smooth, log-Gaussian integrands of the model. The interval [0, xi_min] below the grid is
added analytically (integrand constant there) where it matters (QV, Eq 4.4).

The default size was chosen by the convergence study in ``benchmarks/bench_grid.py``
(TTP and R50 within 1e-4 relative of the adaptive-quadrature reference path).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

DEFAULT_SIZE = 192
F_EYE_MIN = 1e-5  # cy/mrad at the eye (1.7e-4 cy/deg): below every band edge (Barten CTF > 20)
F_EYE_MAX = 10.0  # cy/mrad at the eye (175 cy/deg): every eye MTF is < 1e-18 there


@dataclass(frozen=True, eq=False)
class FrequencyGrid:
    """A static log-frequency grid. Hashable by (size, f_min, f_max) for jit."""

    size: int
    f_min: float
    f_max: float
    s: np.ndarray = field(repr=False)  # ln f_eye at the nodes
    step: float = field(repr=False)  # ds
    weights: np.ndarray = field(repr=False)  # trapezoid weights in s
    kernel: np.ndarray = field(repr=False)  # QH kernel: 2 exp(-4.4 (s_j - s_i)^2) w_j e^{s_j}

    def __hash__(self):
        return hash((self.size, self.f_min, self.f_max))

    def __eq__(self, other):
        return isinstance(other, FrequencyGrid) and (self.size, self.f_min, self.f_max) == (
            other.size,
            other.f_min,
            other.f_max,
        )

    @property
    def f_eye(self) -> np.ndarray:
        """Eye-space node frequencies, cy/mrad."""
        return np.exp(self.s)

    def object_frequency(self, magnification):
        """Object-space node frequencies xi = SMAG f_eye, cy/mrad."""
        return magnification * self.f_eye


@functools.lru_cache(maxsize=16)
def make_grid(size: int = DEFAULT_SIZE, f_min: float = F_EYE_MIN, f_max: float = F_EYE_MAX):
    """Build (and cache) a log grid of ``size`` nodes on eye frequencies [f_min, f_max]."""
    if int(size) != size or size < 16:
        raise ValueError(f"grid size={size!r}: use an integer >= 16")
    if not (0.0 < f_min < f_max):
        raise ValueError(f"grid f_min={f_min!r}, f_max={f_max!r}: need 0 < f_min < f_max")
    s = np.linspace(np.log(f_min), np.log(f_max), int(size))
    step = float(s[1] - s[0])
    w = np.full(size, step)
    w[0] = w[-1] = 0.5 * step
    diff = s[None, :] - s[:, None]
    kernel = 2.0 * np.exp(-4.4 * diff**2) * (w * np.exp(s))[None, :]
    for arr in (s, w, kernel):
        arr.setflags(write=False)
    return FrequencyGrid(int(size), float(f_min), float(f_max), s, step, w, kernel)


def default_grid() -> FrequencyGrid:
    """The documented default grid (``DEFAULT_SIZE`` nodes over F_EYE_MIN..F_EYE_MAX)."""
    return make_grid(DEFAULT_SIZE)
