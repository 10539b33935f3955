"""Every figure of ttpjax.plots renders to non-empty PNG and PDF, with labelled axes."""

import numpy as np
import pytest

from ttpjax import plots

PNG = b"\x89PNG\r\n\x1a\n"
PDF = b"%PDF"


def _figures():
    r = np.linspace(0.25, 8.0, 32)
    f = np.geomspace(0.01, 12.0, 200)
    mtf = np.exp(-0.07 * f**2)
    ctf = 0.003 * (1 + 0.05 / f) / np.maximum(mtf, 1e-300)  # reaches huge values: clipped
    budget = {"pre: gaussian": np.exp(-0.035 * f**2), "post: gaussian": np.exp(-0.035 * f**2),
              "eye": np.exp(-0.2 * f), "system x eye": mtf * np.exp(-0.2 * f)}
    x, y = np.linspace(1, 4, 7), np.linspace(10, 30, 5)
    z = -(x[:, None] - 2.5) ** 2 - 0.01 * (y[None, :] - 20) ** 2
    return {
        "p_vs_range": plots.probability_figure(
            {"before": (r, 1 / (1 + (r / 2.7) ** 3)), "after": (r, 1 / (1 + (r / 3.9) ** 3))},
            task="identify-12-target, V50 = 23.3 cycles", title="demo"),
        "ctf": plots.ctf_figure(f, ctf, 1.1 * ctf, 0.05, ctf_eye=0.003 * (1 + 0.05 / f),
                                title="ctf"),
        "mtf_budget": plots.mtf_budget_figure(f, budget, title="budget"),
        "sweep_2d": plots.sweep_figure(["imager.f_number", "imager.pitch_um"], [x, y], z),
        "sweep_1d": plots.sweep_figure(["imager.f_number"], [x], z[:, 2]),
        "convergence": plots.convergence_figure([2.7, 3.5, 3.9, 3.95, 3.97], title="opt",
                                                ylabel="range at P = 0.5 (km)"),
        "convergence_iterates": plots.convergence_figure(
            [2.7, 3.5, 3.9], ylabel="range at P = 0.5 (km)", iterates=_ITERATES,
            bounds=_BOUNDS, labels={"imager.f_number": "F-number"}),
        "pareto": plots.pareto_figure(
            [10.0, 20.0, 30.0], [4.0, 3.0, 2.0], active=[False, True, True],
            feasible=[True, True, False], designs=_ITERATES, bounds=_BOUNDS,
            xlabel="minimum horizontal field of view (deg)", ylabel="range at P = 0.5 (km)",
            units={"imager.pitch_um": "um"}),
        "tornado": plots.tornado_figure({"a.b": 0.6, "c.d": -0.3, "e.f": 2.1, "g": np.nan}),
        "f_lambda_d": plots.f_lambda_d_figure(
            {"pitch 5 um": (x / 4, -(x - 2.5) ** 2), "pitch 10 um": (x / 8, [np.nan] + [
                -1.0] * 6)}, (0.62, 0.0, "optimum"), limit=0.9, limit_label="array limit"),
    }


_ITERATES = {"imager.f_number": [2.0, 3.0, 6.0], "imager.pitch_um": [30.0, 40.0, 28.0]}
_BOUNDS = {"imager.f_number": (1.0, 6.0), "imager.pitch_um": (28.0, 60.0)}


def test_convergence_with_iterates_has_a_parameter_panel():
    """Below the objective, one line per parameter: its position between its bounds (ln,
    both bounds positive), 0 at the low bound and 1 at the high one, labelled with its
    words and bounds."""
    fig = _figures()["convergence_iterates"]
    top, low = fig.axes
    assert top.get_ylabel() == "range at P = 0.5 (km)" and len(top.lines) == 2
    assert "between bounds" in low.get_ylabel() and low.get_xlabel() == top.get_xlabel()
    f_line, pitch_line = low.lines
    assert f_line.get_label().startswith("F-number: 1 to 6")
    assert pitch_line.get_label().startswith("imager.pitch_um: 28 to 60")
    np.testing.assert_allclose(f_line.get_ydata(), np.log([2.0, 3.0, 6.0]) / np.log(6.0))
    assert pitch_line.get_ydata()[-1] == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_array_equal(f_line.get_xdata(), [0, 1, 2])


def test_pareto_figure_marks_active_inactive_and_infeasible_points():
    """The front's points: filled where the constraint is active, hollow where not,
    crossed where infeasible; below, the design with its values written in their unit."""
    fig = _figures()["pareto"]
    top, low = fig.axes
    assert "(deg)" in top.get_xlabel() and "(deg)" in low.get_xlabel()
    by_label = {ln.get_label(): ln for ln in top.lines}
    assert list(by_label["constraint active"].get_xdata()) == [20.0]
    assert list(by_label["constraint inactive"].get_xdata()) == [10.0]
    assert by_label["constraint inactive"].get_markerfacecolor() == "none"
    assert list(by_label["infeasible (constraint not met)"].get_xdata()) == [30.0]
    assert len(low.lines) == 2
    texts = [t.get_text() for t in low.texts]
    assert "30 um" in texts and "28 um" in texts and "2" in texts


@pytest.mark.parametrize("name", list(_figures()))
def test_figure_png_pdf(name, tmp_path):
    fig = _figures()[name]
    for ax in fig.axes:
        if ax.get_label() == "<colorbar>":
            continue
        assert ax.get_xlabel() and ax.get_ylabel(), name
    paths = plots.save(fig, tmp_path / name, formats=("png", "pdf"))
    assert [p.suffix for p in paths] == [".png", ".pdf"]
    for p in paths:
        data = p.read_bytes()
        assert data.startswith(PNG if p.suffix == ".png" else PDF)
        assert len(data) > 3000


def test_save_by_suffix(tmp_path):
    fig = plots.convergence_figure([1.0, 2.0])
    (path,) = plots.save(fig, tmp_path / "c.pdf")
    assert path.read_bytes().startswith(PDF)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.pdf"]  # no temporary file left


def test_save_interrupted_leaves_no_file(tmp_path, monkeypatch):
    """A figure is written whole or not at all: an interrupt mid-write leaves nothing."""
    fig = plots.convergence_figure([1.0, 2.0])
    real = fig.savefig

    def half(path, **kw):
        real(path, **kw)
        raise KeyboardInterrupt

    monkeypatch.setattr(fig, "savefig", half)
    with pytest.raises(KeyboardInterrupt):
        plots.save(fig, tmp_path / "c", formats=("png",))
    assert list(tmp_path.iterdir()) == []


def test_units_in_labels():
    figs = _figures()
    assert "(km)" in figs["p_vs_range"].axes[0].get_xlabel()
    assert "cy/mrad" in figs["ctf"].axes[0].get_xlabel()
    assert "cy/mrad" in figs["mtf_budget"].axes[0].get_xlabel()
    assert "23.3" in figs["p_vs_range"].axes[0].get_title()


def _legend_texts(ax):
    legend = ax.get_legend()
    return [t.get_text() for t in legend.get_texts()] if legend else []


def test_range_at_level_interpolates_the_first_crossing():
    r = np.array([1.0, 2.0, 3.0, 4.0])
    assert plots.range_at_level(r, [1.0, 0.8, 0.4, 0.1], 0.5) == pytest.approx(2.75)
    assert plots.range_at_level(r, [0.4, 0.3, 0.2, 0.1], 0.5) is None  # starts below
    assert plots.range_at_level(r, [0.9, 0.8, 0.7, 0.6], 0.5) is None  # never reaches it


def test_probability_figure_marks_r50_r80_r90():
    """P = 1 / (1 + (R / R0)^3): R at P = q is R0 (1/q - 1)^(1/3)."""
    r = np.linspace(0.05, 12.0, 400)
    fig = plots.probability_figure({"design": (r, 1 / (1 + (r / 2.7) ** 3))})
    ax = fig.axes[0]
    (label,) = _legend_texts(ax)
    assert label.startswith("design: R50 2.7") and "R80" in label and "R90" in label
    marks = {ln.get_marker(): (ln.get_xdata()[0], ln.get_ydata()[0]) for ln in ax.lines
             if ln.get_marker() in plots.RANGE_MARKS.values()}
    for q, m in plots.RANGE_MARKS.items():
        x, y = marks[m]
        assert y == q and x == pytest.approx(2.7 * (1 / q - 1) ** (1 / 3), rel=1e-3)


def test_ctf_figure_shows_each_direction_and_the_half_sample_frequency():
    f = np.linspace(0.01, 8.0, 400)
    ctf = 0.003 * np.exp(0.5 * f)
    fig = plots.ctf_figure(f, ctf, 1.3 * ctf, 0.05, ctf_eye=0.003 + 0 * f,
                           half_sample=(3.0, 2.5))
    ax = fig.axes[0]
    texts = _legend_texts(ax)
    for want in ("TTP band H", "TTP band V", "half-sample H 3 cy/mrad",
                 "half-sample V 2.5 cy/mrad", "eye CTF (at f / SMAG)", "target contrast 0.05"):
        assert want in texts, (want, texts)
    hatches = {c.get_label(): c.get_hatch() for c in ax.collections}
    assert hatches["TTP band H"] and hatches["TTP band V"]
    assert hatches["TTP band H"] != hatches["TTP band V"]
    verticals = {round(float(ln.get_xdata()[0]), 6) for ln in ax.lines
                 if ln.get_label().startswith("half-sample")}
    assert verticals == {3.0, 2.5}
    assert ax.get_legend().get_bbox_to_anchor().x0 > ax.bbox.x1 - 1  # beside the axes


def test_mtf_budget_figure_names_the_components_in_both_directions():
    f = np.linspace(0.0, 10.0, 100)
    h = {"pre: optics": np.exp(-0.02 * f**2), "post: display": np.exp(-0.05 * f),
         "post: unity": np.ones_like(f), "system x eye": np.exp(-0.07 * f**2)}
    v = {**h, "pre: optics": np.exp(-0.03 * f**2)}
    fig = plots.mtf_budget_figure(f, h, title="t", budget_v=v)
    assert [ax.get_title() for ax in fig.axes] == ["horizontal MTF budget",
                                                   "vertical MTF budget"]
    for ax in fig.axes:
        assert _legend_texts(ax) == ["pre: optics", "post: display", "system x eye"]


def test_sweep_map_has_iso_lines_shading_and_the_best_feasible_star():
    x, y = np.linspace(1, 4, 7), np.linspace(10, 30, 5)
    z = -(x[:, None] - 2.5) ** 2 - 0.01 * (y[None, :] - 20) ** 2
    feasible = x[:, None] + 0 * y[None, :] < 2.4  # the unconstrained best (2.5, 20) is not
    fig = plots.sweep_figure(["a", "b"], [x, y], z, feasible=feasible,
                             labels=["alpha (um)", "beta (cm)"])
    ax = fig.axes[0]
    assert (ax.get_ylabel(), ax.get_xlabel()) == ("alpha (um)", "beta (cm)")
    assert any(type(c).__name__.endswith("ContourSet") for c in ax.collections)
    assert ax.texts and all(float(t.get_text()) < 0 for t in ax.texts)  # their z labels
    texts = _legend_texts(ax)
    assert any(t.startswith("infeasible") for t in texts)
    (star,) = [ln for ln in ax.lines if ln.get_marker() == "*"]
    i, j = np.unravel_index(np.argmax(np.where(feasible, z, -np.inf)), z.shape)
    assert (star.get_xdata()[0], star.get_ydata()[0]) == (y[j], x[i])
    assert x[i] < 2.4


def test_tornado_bars_carry_their_values_and_the_design():
    fig = plots.tornado_figure({"p.a": 0.62, "p.b": -0.3}, labels={"p.a": "aperture (cm)"},
                               design={"p.a": 11.0, "p.b": 2.0}, objective="at R = 4 km")
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["p.b = 2", "aperture (cm) = 11"]
    assert sorted(t.get_text() for t in ax.texts) == ["+0.62", "-0.3"]
    assert "at R = 4 km" in ax.get_title()


def test_f_lambda_d_figure_shades_holst_band_and_marks_limit_and_optimum():
    fig = _figures()["f_lambda_d"]
    (ax,) = fig.axes
    assert ax.get_xscale() == "log" and "lambda" in ax.get_xlabel()
    labels = [h.get_label() for h in ax.get_legend().legend_handles]
    assert any("0.41" in s and "1" in s for s in labels)  # Holst's band
    assert "array limit" in labels and "optimum" in labels
    star = next(ln for ln in ax.lines if ln.get_label() == "optimum")
    assert list(star.get_xdata()) == [0.62]
