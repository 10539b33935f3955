"""Helpers shared by the study scripts (run as ``python studies/NAME.py``)."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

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


def plot_p_vs_range(curves, title, path, ylabel="P (recognise, chance removed)", style="-"):
    """One P-vs-range figure: ``curves`` maps a label to (range_km, probability); ``style``:
    the matplotlib line format ("o-" for markers at the evaluated ranges)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for label, (r, p) in curves.items():
        ax.plot(r, p, style, label=label)
    ax.set_xlabel("range (km)")
    ax.set_ylabel(ylabel)
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def first_reach(x, y, level):
    """First x (log-x interpolation) at which the sampled curve y(x) reaches ``level``.

    None when y never reaches it; x[0] when y[0] already does.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    hit = np.nonzero(y >= level)[0]
    if hit.size == 0:
        return None
    i = int(hit[0])
    if i == 0:
        return float(x[0])
    lx0, lx1 = math.log(x[i - 1]), math.log(x[i])
    t = (level - y[i - 1]) / (y[i] - y[i - 1])
    return float(math.exp(lx0 + t * (lx1 - lx0)))


def peak(x, y):
    """(x, y) of the maximum of a sampled curve, refined by a parabola in ln x.

    At an end point of the sample the end point itself is returned.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    k = int(np.argmax(y))
    if k in (0, len(y) - 1):
        return float(x[k]), float(y[k])
    lx = np.log(x[k - 1:k + 2])
    a, b, c = np.polyfit(lx - lx[1], y[k - 1:k + 2], 2)
    if a >= 0.0:
        return float(x[k]), float(y[k])
    t = -b / (2.0 * a)
    return float(math.exp(lx[1] + t)), float(c - b * b / (4.0 * a))


def md_table(headers, rows, fmt="{:.4g}"):
    """A GitHub markdown table; floats formatted with ``fmt``, other cells with str()."""

    def cell(v):
        if isinstance(v, float):
            return "n/a" if not math.isfinite(v) else fmt.format(v)
        return "n/a" if v is None else str(v)

    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def write_results(out_dir, name, markdown, data):
    """Write ``NAME.md`` and ``NAME.json`` (NaN/inf written as null) into ``out_dir``."""

    def clean(v):
        if isinstance(v, dict):
            return {str(k): clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if isinstance(v, np.ndarray):
            return clean(v.tolist())
        if isinstance(v, (np.floating, float)):
            return float(v) if math.isfinite(v) else None
        if isinstance(v, np.integer):
            return int(v)
        if isinstance(v, np.bool_):
            return bool(v)
        return v

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.md").write_text(markdown.rstrip() + "\n")
    (out / f"{name}.json").write_text(json.dumps(clean(data), indent=1) + "\n")


def active_constraints(result, tol=1e-4):
    """Names of a solver result's inequality constraints with |g| <= tol (active)."""
    return [n for n, g in result.constraints.items() if abs(g) <= tol]


def active_bounds(result, rtol=1e-6):
    """'path = low/high' for each free parameter that ends on a bound (within rtol)."""
    out = []
    for p, v in result.optimal.items():
        lo, hi = result.bounds[p]
        if abs(v - lo) <= rtol * max(abs(lo), 1e-300):
            out.append(f"{p} = lower bound {lo:g}")
        elif abs(v - hi) <= rtol * max(abs(hi), 1e-300):
            out.append(f"{p} = upper bound {hi:g}")
    return out


def run_variants(scenario, variants, details):
    """Evaluate an embedded scenario under each set of overrides (P vs range, R50, R80).

    ``variants``: {label: [override, ...]}; ``details(imager)``: the study's own per-variant
    quantities (a dict, written after the target contrast). Returns (rows, curves, seconds):
    one JSON-ready row per variant, {label: (range_km, probability)}.
    """
    from ttpjax import scenarios

    rows, curves = [], {}
    t0 = time.time()
    for label, overrides in variants.items():
        sc = scenarios.load(scenario, overrides)
        perf = scenarios.evaluate(sc)
        cam = sc.imager
        rng = np.asarray(perf.range_km)
        p = np.asarray(perf.probability)
        curves[label] = (rng, p)
        rows.append({
            "variant": label,
            "overrides": overrides,
            "target_contrast_from_reflectances": float(cam.target_contrast()),
            **details(cam),
            "r50_km": r_at(rng, p, 0.5),
            "r80_km": r_at(rng, p, 0.8),
            "range_km": rng.tolist(),
            "probability": p.tolist(),
        })
    return rows, curves, time.time() - t0


def _km(x):
    return "beyond range" if x is None else f"{x:.2f}"


def write_variants(out, name, scenario, rows, curves, elapsed, *, title, intro, columns):
    """Write ``NAME.png`` (P vs range), ``NAME.json`` and ``NAME.md`` of :func:`run_variants`.

    ``intro``: the lines under the heading; ``columns``: (header, row key, format) of the
    study's own table columns, between the target contrast and R50/R80.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plot_p_vs_range(curves, title, out / f"{name}.png")
    (out / f"{name}.json").write_text(json.dumps({"scenario": scenario, "variants": rows},
                                                 indent=1))
    headers = ["variant", "C_TGT0", *(h for h, _, _ in columns), "R50 (km)", "R80 (km)"]
    lines = [f"# {name}: P vs range, scenario `{scenario}`", "", *intro,
             f"Computed in {elapsed:.1f} s. P: model probability, chance removed (Eq 6.6).", "",
             "| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    for r in rows:
        cells = [r["variant"], f"{r['target_contrast_from_reflectances']:.3f}",
                 *(fmt.format(r[key]) for _, key, fmt in columns),
                 _km(r["r50_km"]), _km(r["r80_km"])]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", f"![P vs range]({name}.png)", ""]
    (out / f"{name}.md").write_text("\n".join(lines))


def variant_study(out, name, scenario, variants, details, **table):
    """:func:`run_variants` then :func:`write_variants` (``table``: title, intro, columns)."""
    rows, curves, elapsed = run_variants(scenario, variants, details)
    write_variants(out, name, scenario, rows, curves, elapsed, **table)
    print(f"wrote {Path(out) / name}.png/.md/.json")
    return rows


#: Readings of Table A1's frequency axis (cy/mrad at the eye, no viewing distance given):
#: (key, label). "viewing-distance": at the viewing distance of the scenario's display
#: (the scenarios' default); "15-in": at the 15 in from which the black/white display was
#: typically viewed (Appendix A), rescaled to the scenario's distance; "none": Table A1
#: left out of Hpost (not the report's Hpost = Helec Hdsp Heye, shown for comparison).
TABLE_A1_READINGS = (("viewing-distance", "Table A1 at the viewing distance"),
                     ("15-in", "Table A1 at 15 in"),
                     ("none", "no Table A1"))


def table_a1_overrides(cfg, reading):
    """Scenario overrides that put a validated config's Table A1 display MTF in ``reading``
    (a key of :data:`TABLE_A1_READINGS`).

    Eye frequency scales with viewing distance D (f_eye = f_display D), so a table given
    at eye frequencies f_15 for D = 15 in holds at f_15 D / 15 in at the scenario's D.
    """
    im = cfg["imager"]
    freq = [float(f) for f in im["display_mtf_freq_eye_cy_mrad"]]
    if reading == "viewing-distance":
        return []
    if reading == "15-in":
        scale = float(im["display"]["viewing_distance_cm"]) / (15 * 2.54)
        return [("imager.display_mtf_freq_eye_cy_mrad", [f * scale for f in freq])]
    if reading == "none":
        return [("imager.display_mtf_h", [1.0] * len(freq)),
                ("imager.display_mtf_v", [1.0] * len(freq))]
    raise ValueError(f"Table A1 reading {reading!r}: use one of "
                     f"{[k for k, _ in TABLE_A1_READINGS]}")


def table_a1_reading_rows(rows) -> list[str]:
    """Markdown table lines: each row's sampling factor per Table A1 reading
    (``sampling_factor_by_table_a1_reading``) next to its Table A3 value."""
    lines = ["| line | " + " | ".join(lab for _, lab in TABLE_A1_READINGS) + " | Table A3 |",
             "|---|" + "---|" * (len(TABLE_A1_READINGS) + 1)]
    for r in rows:
        lines.append(f"| {r['line']} | " + " | ".join(
            f"{r['sampling_factor_by_table_a1_reading'][k]:.3f}" for k, _ in TABLE_A1_READINGS)
            + f" | {r['table_a3']:.2f} |")
    return lines


def sampling_factor_of(scenario):
    """(SRR_H, SRR_V, sampling factor) of a built scenario's imager (Eqs 7.3-7.5)."""
    import ttpjax

    h, v = ttpjax.sampling.system_srr(scenario.imager.system())
    return float(h), float(v), float(ttpjax.sampling.sampling_factor(h, v))
