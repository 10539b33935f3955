"""Report figures (matplotlib, Agg canvas; no pyplot state): one shared style.

Every function returns a :class:`matplotlib.figure.Figure` with labelled axes and units;
:func:`save` writes it as PNG and/or PDF. Figures are built on
:class:`~matplotlib.backends.backend_agg.FigureCanvasAgg` directly, so they work headless
and never touch the user's interactive backend.

* :func:`probability_figure`: P vs range, one curve per design, R50/R80/R90 marked.
* :func:`uncertainty_figure`: P vs range with the Monte Carlo band shaded and the
  delta-method band as lines, the range-at-probability intervals marked.
* :func:`ctf_figure`: CTF_sys H and V against the target contrast line, each direction's
  TTP band hatched in its colour, the half-sample frequencies marked.
* :func:`mtf_budget_figure`: MTF of each named component and the product, H and V.
* :func:`sweep_figure`: 1-D line or 2-D map of a sweep with iso-lines, infeasible designs
  shaded, the best feasible one starred.
* :func:`convergence_figure`: objective vs iteration, and each parameter's iterates.
* :func:`pareto_figure`: a Pareto front (optimal objective vs a constraint's limit), the
  optimal design below.
* :func:`tornado_figure`: elasticities with their values, largest first, at a design.
* :func:`f_lambda_d_figure`: an objective against F lambda / d (one curve per family of
  designs), Holst's band shaded, a limit and the optimum marked.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ._files import atomic_write

STYLE = {
    "font.size": 10,
    "axes.titlesize": 11,
    "axes.labelsize": 10,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linestyle": "-",
    "legend.fontsize": 9,
    "legend.frameon": False,
    "lines.linewidth": 1.8,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "savefig.dpi": 150,
    "savefig.bbox": "tight",
}
COLORS = ("#1f4e79", "#c55a11", "#548235", "#7030a0", "#bf9000", "#2e75b6", "#a5a5a5",
          "#843c0c")
FIGSIZE = (6.4, 4.2)


def _style():
    return matplotlib.rc_context(STYLE)


def _figure(figsize=FIGSIZE):
    with _style():
        fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path, formats=None) -> list[Path]:
    """Write ``fig``; ``formats=("png", "pdf")`` writes path.png and path.pdf.

    Without ``formats`` the suffix of ``path`` decides (.png or .pdf). Each file is written
    whole or not at all (:func:`ttpjax._files.atomic_write`). Returns the paths.
    """
    path = Path(path)
    targets = [path.with_name(f"{path.name}.{f}") for f in formats] if formats else [path]
    with _style():
        for t in targets:
            fmt = t.suffix.lstrip(".").lower()
            atomic_write(t, lambda tmp, fmt=fmt: fig.savefig(tmp, format=fmt))
    return targets


#: The probabilities whose ranges :func:`probability_figure` marks, and their markers.
RANGE_MARKS = {0.5: "o", 0.8: "s", 0.9: "^"}


def range_at_level(range_km, probability, level):
    """The first range (km) where a sampled P(R) falls to ``level`` (linear between the
    samples), or None when the samples do not cross it."""
    r, p = np.asarray(range_km, float), np.asarray(probability, float)
    below = np.nonzero(p < level)[0]
    if below.size == 0 or below[0] == 0:
        return None
    i = below[0]
    return float(r[i - 1] + (r[i] - r[i - 1]) * (p[i - 1] - level) / (p[i - 1] - p[i]))


def probability_figure(curves: dict, task: str = "", title: str = "",
                       measured: dict | None = None,
                       ylabel: str = "probability of task performance",
                       marks: dict | None = None, levels=tuple(RANGE_MARKS)) -> Figure:
    """P vs range: ``curves = {label: (range_km, probability)}``; the task named in the title.

    Each curve's ranges at the probabilities ``levels`` (R50, R80, R90 by default; read
    off the plotted samples) are marked and listed in its legend entry. ``measured``:
    curves with chance put back, dashed; ``marks``: {label: range km or None}, a dotted
    vertical line in that curve's colour (e.g. an exact R50).
    """
    fig = _figure()
    with _style():
        ax = fig.add_subplot()
        for i, (label, (r, p)) in enumerate(curves.items()):
            color = COLORS[i % len(COLORS)]
            found = [(q, range_at_level(r, p, q)) for q in levels]
            found = [(q, x) for q, x in found if x is not None]
            ranges = ", ".join(f"R{round(100 * q)} {x:.3g}" for q, x in found)
            ax.plot(r, p, color=color, label=f"{label}: {ranges} km" if ranges else label)
            for q, x in found:
                ax.plot(x, q, RANGE_MARKS.get(q, "o"), color=color, mfc="white", mew=1.4,
                        ms=6, zorder=3)
            mark = (marks or {}).get(label)
            if mark is not None:
                ax.axvline(mark, color=color, lw=0.8, ls=":")
        for i, (label, (r, p)) in enumerate((measured or {}).items()):
            ax.plot(r, p, color=COLORS[i % len(COLORS)], ls="--", lw=1.2,
                    label=f"{label} (with chance)")
        for q in levels:
            ax.axhline(q, color="0.6", lw=0.7, ls=":")
        ax.set_xlabel("range (km)")
        ax.set_ylabel(ylabel)
        ax.set_ylim(0.0, 1.02)
        ax.set_xlim(left=0.0)
        ax.set_title(" - ".join(t for t in (title, task) if t))
        ax.legend(loc="upper right")
    return fig


def uncertainty_figure(res, title: str = "", task: str = "") -> Figure:
    """P vs range with its uncertainty bands, from a
    :class:`ttpjax.uncertainty.UncertaintyResult`.

    The Monte Carlo band between the outermost percentiles is shaded, inner pairs a shade
    darker, and its median dashed; P at the scenario's values is the solid line; the
    delta-method percentiles are dotted lines. At each probability p the Monte Carlo
    interval of R(p) (outermost percentiles) is a horizontal bar through R(p).
    """
    fig = _figure()
    r = np.asarray(res.range_km, float)
    q = list(np.asarray(res.percentiles, float))
    mc = np.asarray(res.probability_percentiles, float)
    color, delta_color = COLORS[0], COLORS[1]
    with _style():
        ax = fig.add_subplot()
        pairs = [(i, len(q) - 1 - i) for i in range(len(q) // 2)]
        for n, (lo, hi) in enumerate(pairs):
            ax.fill_between(r, mc[lo], mc[hi], color=color, alpha=0.18 + 0.12 * n, lw=0,
                            label=f"Monte Carlo {q[lo]:g}-{q[hi]:g} % ({res.n_samples} "
                                  "samples)")
        if len(q) % 2:
            mid = len(q) // 2
            ax.plot(r, mc[mid], color=color, lw=1.0, ls="--",
                    label=f"Monte Carlo {q[mid]:g} %")
        ax.plot(r, res.probability, color=color, label="at the scenario's values")
        if res.delta_percentiles is not None:
            # the delta method's median is P at the scenario's values: not drawn again
            drawn = [k for k in range(len(q)) if not (len(q) % 2 and k == len(q) // 2)]
            for k in drawn:
                ax.plot(r, res.delta_percentiles[k], color=delta_color, lw=1.2, ls=":",
                        label="delta method " + ", ".join(f"{q[i]:g}" for i in drawn) + " %"
                        if k == drawn[0] else None)
        if pairs:
            lo, hi = pairs[0]
            for j, p in enumerate(res.probabilities):
                x0, x1 = res.range_percentiles[lo, j], res.range_percentiles[hi, j]
                ax.plot([x0, x1], [p, p], color="0.2", lw=2.4, solid_capstyle="butt",
                        label=f"R{100 * p:g} {q[lo]:g}-{q[hi]:g} %: {x0:.3g}-{x1:.3g} km")
                ax.plot(res.range_at_probability[j], p, "o", color="0.2", mfc="white", ms=5,
                        zorder=3)
        ax.set_xlabel("range (km)")
        ax.set_ylabel("probability of task performance")
        ax.set_ylim(0.0, 1.02)
        ax.set_xlim(left=0.0)
        inputs = ", ".join(res.inputs)
        ax.set_title(" - ".join(t for t in (title, task) if t) + f"\nuncertain: {inputs}",
                     fontsize=9)
        ax.legend(loc="upper right")
    return fig


def _band(f, ctf, c):
    """Mask of the TTP band: frequencies where CTF_sys < C (Eq 6.4 integrand > 0)."""
    return np.asarray(ctf) < c


def ctf_figure(frequency, ctf_h, ctf_v, target_contrast: float, ctf_eye=None,
               title: str = "", half_sample=None) -> Figure:
    """CTF_sys H and V (log scale) with the target contrast line and each direction's TTP
    band shaded in its own colour and hatch; ``half_sample``: the half-sample frequency
    (cy/mrad; one value, or (H, V)) marked per direction. The legend sits beside the axes."""
    f = np.asarray(frequency)
    clip = 10.0 * max(1.0, target_contrast)  # CTF_sys reaches e^700 past the cutoff
    ctf_h, ctf_v = (np.minimum(np.asarray(x, float), clip) for x in (ctf_h, ctf_v))
    halves = (None, None) if half_sample is None else tuple(
        np.broadcast_to(np.asarray(half_sample, float), (2,)))
    fig = _figure((7.8, 4.2))
    with _style():
        ax = fig.add_subplot()
        for ctf, name, color, hatch, half in ((ctf_h, "H", COLORS[0], "///", halves[0]),
                                              (ctf_v, "V", COLORS[1], "\\\\\\", halves[1])):
            ax.plot(f, ctf, color=color, label=f"CTF$_{{sys}}$ {name}")
            band = _band(f, ctf, target_contrast)
            ax.fill_between(f, ctf, target_contrast, where=band, facecolor="none",
                            edgecolor=color, hatch=hatch, lw=0, alpha=0.6,
                            label=f"TTP band {name}")
            if half is not None:
                ax.axvline(half, color=color, lw=1.0, ls="-.",
                           label=f"half-sample {name} {half:.3g} cy/mrad")
        if ctf_eye is not None:
            ax.plot(f, np.asarray(ctf_eye), color="0.45", lw=1.0, ls="--",
                    label="eye CTF (at f / SMAG)")
        ax.axhline(target_contrast, color=COLORS[2], lw=1.4,
                   label=f"target contrast {target_contrast:.3g}")
        visible = np.nonzero(np.minimum(ctf_h, ctf_v) < max(1.0, target_contrast))[0]
        if visible.size:
            right = f[visible[-1]] * 1.15
            right = max([right] + [1.05 * h for h in halves if h is not None])
            ax.set_xlim(0.0, right)
        ax.set_yscale("log")
        lo = np.nanmin(np.minimum(ctf_h, ctf_v)[visible]) if visible.size else 1e-3
        ax.set_ylim(max(lo * 0.5, 1e-5), 1.5)
        ax.set_xlabel("spatial frequency (cy/mrad, object space)")
        ax.set_ylabel("contrast threshold / contrast")
        ax.set_title(title)
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    return fig


def _budget_axes(ax, f, budget, cmap_name="tab10"):
    """One direction's budget on ``ax``: the components (identities left out) and the
    total (the last entry) heavy; returns the legend handles' count."""
    items = list(budget.items())
    total_label, total = items[-1] if items else ("", np.zeros_like(f))
    parts = [(k, np.asarray(m, float)) for k, m in items[:-1]
             if np.nanmax(np.abs(np.asarray(m, float) - 1.0)) > 1e-9]
    cmap = matplotlib.colormaps[cmap_name if len(parts) <= 10 else "tab20"]
    for i, (label, m) in enumerate(parts):
        ax.plot(f, m, label=label, color=cmap(i % cmap.N), lw=1.3, ls=("--", "-.", ":")[i % 3])
    ax.plot(f, np.asarray(total), label=total_label, color="k", lw=2.4)
    above = np.nonzero(np.abs(np.asarray(total)) > 0.01)[0]
    if above.size:
        ax.set_xlim(0.0, f[above[-1]] * 1.1)
        shown = f <= f[above[-1]] * 1.1
    else:
        shown = np.ones(f.shape, bool)
    top = max([1.0] + [float(np.nanmax(m[shown])) for _, m in parts])
    ax.set_ylim(-0.05, 1.08 * top)
    ax.set_xlabel("spatial frequency (cy/mrad, object space)")
    ax.set_ylabel("MTF")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, fontsize=7)


def mtf_budget_figure(frequency, budget: dict, title: str = "", budget_v=None) -> Figure:
    """MTF of each named component (``budget = {label: mtf}``, the last entry the total,
    drawn heavy); with ``budget_v`` the vertical budget in a second panel.

    Components that are 1 at every frequency are left out.
    """
    f = np.asarray(frequency)
    panels = [("horizontal", budget)] + ([("vertical", budget_v)] if budget_v else [])
    fig = _figure((6.4 * len(panels), 5.6))
    with _style():
        axes = fig.subplots(1, len(panels), squeeze=False)[0]
        for ax, (name, b) in zip(axes, panels):
            _budget_axes(ax, f, b)
            ax.set_title(f"{name} MTF budget")
        if title:
            fig.suptitle(title)
    return fig


def sweep_figure(keys, axes, z, zlabel: str = "range at P = 0.5 (km)",
                 title: str = "", feasible=None, labels=None) -> Figure:
    """1-D line or 2-D map of a sweep result ``z`` (shape of the axes) with labelled
    iso-lines of z; the best feasible design starred. ``feasible``: a bool array of z's
    shape (default: every design); infeasible designs are shaded grey and not starred.
    ``labels``: the axis labels (default the keys), e.g. words with units."""
    z = np.asarray(z, float)
    labels = list(labels) if labels is not None else list(keys)
    ok = np.ones(z.shape, bool) if feasible is None else np.asarray(feasible, bool)
    fig = _figure()
    with _style():
        ax = fig.add_subplot()
        finite = np.isfinite(z) & ok
        best = np.unravel_index(np.nanargmax(np.where(finite, z, -np.inf)), z.shape) \
            if finite.any() else None
        if len(keys) == 1:
            x = np.asarray(axes[0])
            ax.plot(x, z, color=COLORS[0], marker="o" if x.size <= 30 else None, ms=3)
            if not ok.all():  # each infeasible design's cell, half-way to its neighbours
                edges = np.concatenate([x[:1], 0.5 * (x[1:] + x[:-1]), x[-1:]])
                bad = np.flatnonzero(~ok)
                for i in bad:
                    ax.axvspan(edges[i], edges[i + 1], color="0.85", lw=0,
                               label="infeasible (a constraint is violated)"
                               if i == bad[0] else None)
            if best is not None:
                ax.plot(x[best[0]], z[best], "*", color=COLORS[1], ms=14,
                        label=f"best feasible {keys[0]} = {x[best[0]]:.4g}")
            if best is not None or not ok.all():
                ax.legend()
            ax.set_xlabel(labels[0])
            ax.set_ylabel(zlabel)
        else:
            x, y = np.asarray(axes[0]), np.asarray(axes[1])
            mesh = ax.pcolormesh(y, x, z, shading="nearest", cmap="viridis")
            fig.colorbar(mesh, ax=ax, label=zlabel)
            if min(z.shape) >= 2 and np.isfinite(z).sum() >= 4 \
                    and np.nanmax(z) > np.nanmin(z):
                lines = ax.contour(y, x, z, levels=6, colors="w", linewidths=0.8)
                ax.clabel(lines, fmt="%.3g", fontsize=7)
            if not ok.all():
                ax.pcolormesh(y, x, np.ma.masked_where(ok, np.ones(z.shape)), shading="nearest",
                              cmap=matplotlib.colors.ListedColormap(["0.85"]), alpha=0.9)
                ax.plot([], [], "s", color="0.85", mec="0.6", ms=10,
                        label="infeasible (a constraint is violated)")
            if best is not None:
                ax.plot(y[best[1]], x[best[0]], "*", color="w", mec="k", ms=16,
                        label=f"best feasible ({x[best[0]]:.4g}, {y[best[1]]:.4g})")
            if best is not None or not ok.all():  # below the axes: the map is all data
                ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2,
                          frameon=False)
            ax.set_xlabel(labels[1])
            ax.set_ylabel(labels[0])
            ax.grid(False)
        ax.set_title(title)
    return fig


def bound_position(values, low: float, high: float) -> np.ndarray:
    """Where ``values`` lie between ``low`` (0) and ``high`` (1): in ln for positive bounds
    (as the design search scales its unit box), linear otherwise."""
    v = np.asarray(values, float)
    if low > 0.0 and high > 0.0:
        return (np.log(np.maximum(v, 1e-300)) - np.log(low)) / np.log(high / low)
    return (v - low) / (high - low)


def convergence_figure(history, title: str = "", ylabel: str = "objective",
                       xlabel: str = "objective evaluation", iterates=None, bounds=None,
                       labels=None) -> Figure:
    """Objective value at each step of the optimiser; ``history`` one sequence (with its
    best so far), or {label: sequence} for several searches.

    ``iterates``: {path: value per step} (one search): a second panel below, sharing the
    step axis, draws each parameter's position between its ``bounds`` ({path: (low,
    high)}, :func:`bound_position`), labelled with ``labels`` ({path: words with unit})
    and its bounds.
    """
    fig = _figure((FIGSIZE[0], 6.6) if iterates else FIGSIZE)
    with _style():
        if iterates:
            ax, ax2 = fig.subplots(2, 1, height_ratios=(3, 2))
        else:
            ax, ax2 = fig.add_subplot(), None
        if isinstance(history, dict):
            for i, (label, h) in enumerate(history.items()):
                h = np.asarray(list(h), float)
                ax.plot(np.arange(h.size), h, marker=".", color=COLORS[i % len(COLORS)],
                        label=label)
            if history:
                ax.legend()
        else:
            h = np.asarray(list(history), float)
            if h.size:
                ax.plot(np.arange(h.size), h, color=COLORS[0], marker="o", ms=3)
                best = np.maximum.accumulate(np.where(np.isfinite(h), h, -np.inf))
                ax.plot(np.arange(h.size), best, color=COLORS[1], lw=1.0, ls="--",
                        label="best so far")
                ax.legend(loc="lower right")
        ax.set_ylabel(ylabel)
        ax.set_xlabel(xlabel)
        ax.set_title(f"{title}: convergence" if title else "convergence")
        if ax2 is None:
            return fig
        _position_lines(ax2, None, iterates, bounds or {}, labels, end=True)
        ax2.set_ylim(-0.05, 1.05)
        ax2.set_xlim(ax.get_xlim())
        ax2.set_xlabel(xlabel)
        ax2.set_ylabel("position between bounds\n(0 low, 1 high; ln if positive)")
        ax2.legend(loc="upper center", bbox_to_anchor=(0.5, -0.28), ncol=1)
    return fig


def _position_lines(ax, x, series, bounds, labels, end=False):
    """One line per parameter of ``series`` ({path: values}) at ``x`` (None: the index),
    as its position between its ``bounds`` (:func:`bound_position`); the legend names the
    parameter (``labels``), its bounds and, with ``end``, its last value. Returns
    [(path, values, positions, colour)]."""
    out = []
    for i, (path, v) in enumerate(series.items()):
        v = np.asarray(v, float)
        low, high = bounds[path]
        pos = bound_position(v, low, high)
        color = COLORS[(i + 2) % len(COLORS)]
        name = (labels or {}).get(path, path)
        label = f"{name}: {low:.4g} to {high:.4g}" + (f", end {v[-1]:.4g}" if end else "")
        ax.plot(np.arange(v.size) if x is None else x, pos, marker=".",
                ms=3 if x is None else None, color=color, label=label)
        out.append((path, v, pos, color))
    return out


def pareto_figure(limits, values, active, feasible, designs, bounds, xlabel: str,
                  ylabel: str, labels=None, units=None, title: str = "") -> Figure:
    """A Pareto front: the optimal objective against a constraint's limit (top), points
    where the constraint is active filled, inactive ones hollow, infeasible ones crossed;
    below, each free parameter of the optimal design (``designs``: {path: value per
    limit}) as its position between its ``bounds`` (:func:`bound_position`), its value in
    its unit (``units``: {path: unit}) written at the first, middle and last limits.
    ``labels``: {path: words with unit} for the legend."""
    x = np.asarray(limits, float)
    y = np.asarray(values, float)
    active = np.asarray(active, bool)
    feasible = np.asarray(feasible, bool)
    fig = _figure((FIGSIZE[0], 7.0))
    with _style():
        ax, ax2 = fig.subplots(2, 1, height_ratios=(3, 2))
        ax.plot(x, y, color=COLORS[6], lw=1.0, zorder=1)
        on, off = feasible & active, feasible & ~active
        ax.plot(x[on], y[on], "o", color=COLORS[0], ms=6, label="constraint active")
        ax.plot(x[off], y[off], "s", mfc="none", mec=COLORS[1], ms=6,
                label="constraint inactive")
        if np.any(~feasible):
            ax.plot(x[~feasible], y[~feasible], "x", color="#c00000", ms=7,
                    label="infeasible (constraint not met)")
        ax.set_ylabel(ylabel)
        ax.set_xlabel(xlabel)
        ax.set_title(f"{title}: Pareto front" if title else "Pareto front")
        ax.legend(loc="best")
        marks = sorted({0, x.size // 2, x.size - 1})
        for i, (path, v, pos, color) in enumerate(_position_lines(ax2, x, designs, bounds,
                                                                   labels)):
            unit = (units or {}).get(path, "")
            for k in marks:
                ax2.annotate(f"{v[k]:.3g}{' ' + unit if unit else ''}", (x[k], pos[k]),
                             textcoords="offset points", xytext=(0, 5 + 9 * (i % 2)),
                             ha="center", fontsize=7, color=color)
        ax2.set_ylim(-0.1, 1.15)
        ax2.set_xlim(ax.get_xlim())
        ax2.set_xlabel(xlabel)
        ax2.set_ylabel("optimal design: position\nbetween bounds (ln if positive)")
        ax2.legend(loc="upper center", bbox_to_anchor=(0.5, -0.3), ncol=1)
    return fig


def tornado_figure(elasticity: dict, title: str = "", labels=None, design=None,
                   objective: str = "") -> Figure:
    """Horizontal bars of elasticities ((dJ/J)/(dp/p)), largest magnitude on top, each
    with its value.

    ``labels``: {key: words with units} for the tick labels (default the keys);
    ``design``: {key: value} of the design the elasticities are taken at, shown with each
    label; ``objective``: the objective's value there, in the subtitle.
    """
    items = sorted(((k, float(v)) for k, v in elasticity.items() if np.isfinite(v)),
                   key=lambda kv: abs(kv[1]))
    fig = _figure((8.4, 0.9 + 0.38 * max(len(items), 2)))
    with _style():
        ax = fig.add_subplot()
        names = []
        for k, _ in items:
            name = (labels or {}).get(k, k)
            if design and k in design:
                name += f" = {design[k]:.4g}"
            names.append(name)
        vals = np.array([v for _, v in items])
        colors = [COLORS[0] if v >= 0 else COLORS[1] for v in vals]
        bars = ax.barh(np.arange(len(items)), vals, color=colors)
        ax.bar_label(bars, labels=[f"{v:+.3g}" for v in vals], padding=3, fontsize=8)
        span = float(np.max(np.abs(vals))) if vals.size else 1.0
        ax.set_xlim(min(0.0, float(vals.min(initial=0.0))) - 0.4 * span,
                    max(0.0, float(vals.max(initial=0.0))) + 0.4 * span)
        ax.set_yticks(np.arange(len(items)), names)
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlabel("elasticity (% change of objective per % change of parameter)")
        ax.set_ylabel("parameter at the design")
        ax.set_title("\n".join(t for t in (title, objective) if t))
        ax.grid(axis="y", visible=False)
    return fig


def f_lambda_d_figure(curves: dict, optimum, band=(0.41, 1.0), limit=None,
                      limit_label: str = "limit", title: str = "",
                      ylabel: str = "range at P = 0.5 (km)") -> Figure:
    """An objective against F lambda / d (log axis): ``curves = {label: (x, y)}``, one line
    per family of designs (NaN where a design is infeasible); ``optimum``: (x, y, label),
    starred; ``band``: Holst's transition band (Opt. Eng. 46(10) 103204, 2007), shaded;
    ``limit``: an F lambda / d no feasible design passes, a dashed line (``limit_label``).
    """
    fig = _figure((6.8, 4.4))
    with _style():
        ax = fig.add_subplot()
        ax.axvspan(*band, color="0.9", zorder=0,
                   label=f"Holst's band {band[0]:g} < F$\\lambda$/d < {band[1]:g}")
        for i, (label, (x, y)) in enumerate(curves.items()):
            ax.plot(x, y, marker="o", ms=3, color=COLORS[i % len(COLORS)], label=label)
        if limit is not None:
            ax.axvline(limit, color="k", lw=1.0, ls="--", label=limit_label)
        x, y, label = optimum
        ax.plot(x, y, "*", color=COLORS[1], ms=14, mec="k", mew=0.6, zorder=4, label=label)
        ax.set_xscale("log")
        ticks = [t for t in (0.05, 0.1, 0.2, 0.3, 0.5, 1.0, 2.0, 3.0, 5.0)
                 if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
        ax.set_xticks([], minor=True)
        ax.set_xlabel("F$\\lambda$/d (F-number x wavelength / detector pitch)")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.legend(loc="lower right", fontsize=8)
    return fig
