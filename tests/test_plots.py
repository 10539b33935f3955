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
        "tornado": plots.tornado_figure({"a.b": 0.6, "c.d": -0.3, "e.f": 2.1, "g": np.nan}),
    }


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
