"""Figures: equilibrium map, offset maps from a grid and from points, profiles, the plot command."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from granmix import cli

from granmix.figures import plots  # noqa: E402
from granmix.model.coefficients import CoefficientSet, Validity, save_coefficients  # noqa: E402
from granmix.core.errors import ConfigError  # noqa: E402

PROV = {"source": "synthetic test set", "method": "closed form", "date": "2026-12-13", "engine": "none", "scene": "none"}


def synthetic() -> CoefficientSet:
    return CoefficientSet.polynomial([[-0.05, -0.25], [0.5, 0.0]], [[0.5]], PROV, Validity((1.0, 3.0), (0.1, 10.0), (0.0, 1.0)), name="syn")


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def _legend_texts(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_equilibrium_map_png_and_pdf(tmp_path):
    ax = plots.equilibrium_map(synthetic())
    assert ax.get_xscale() == "log"
    assert "R_\\rho" in ax.get_xlabel() and "R_d" in ax.get_ylabel()
    texts = _legend_texts(ax)
    assert "large always rise" in texts and "large always sink" in texts
    png = plots.save_figure(ax, tmp_path / "eq.png")
    pdf = plots.save_figure(ax, tmp_path / "eq.pdf")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert pdf.read_bytes()[:4] == b"%PDF"


def test_equilibrium_map_hatches_beyond_the_calibrated_mass_ratio():
    from granmix.model.coefficients import load_coefficients

    ax = plots.equilibrium_map(load_coefficients("granmix-chute-v2"))
    assert "not calibrated ($R_\\rho R_d^3 > 62.5$)" in _legend_texts(ax)
    plt.close(ax.figure)
    assert not any("not calibrated" in t for t in _legend_texts(plots.equilibrium_map(synthetic())))


def test_equilibrium_map_marks_the_dem_crossings_with_their_intervals(tmp_path):
    import pandas as pd

    rows = [  # one DEM row repeated per model counts once; an open side draws no bar there
        {"R_d": 1.5, "c_l": 0.1, "width_m": 0.4, "R_rho_dem": 2.5, "R_rho_dem_lo": 2.4, "R_rho_dem_hi": 2.7, "model": "a"},
        {"R_d": 1.5, "c_l": 0.1, "width_m": 0.4, "R_rho_dem": 2.5, "R_rho_dem_lo": 2.4, "R_rho_dem_hi": 2.7, "model": "b"},
        {"R_d": 2.0, "c_l": 0.5, "width_m": 0.2, "R_rho_dem": 3.0, "R_rho_dem_lo": float("nan"), "R_rho_dem_hi": 3.2,
         "model": "a"},
        {"R_d": 2.5, "c_l": 0.1, "width_m": 0.4, "R_rho_dem": float("nan"), "R_rho_dem_lo": float("nan"),
         "R_rho_dem_hi": float("nan"), "model": "a"},  # no crossing: nothing drawn
    ]
    ax = plots.equilibrium_map(synthetic(), R_d_range=(1.0, 3.0), dem_crossings=pd.DataFrame(rows))
    marks = [line for line in ax.lines if line.get_marker() not in (None, "None", "", "|", "_")]  # not the caps
    centres = sorted((float(m.get_xdata()[0]), round(float(m.get_ydata()[0]), 3)) for m in marks)
    step = 0.025 * 2.0  # widths set apart by 2.5 % of the R_d range, centred on the crossing's R_d
    assert centres == [(2.5, round(1.5 + step / 2, 3)), (3.0, round(2.0 - step / 2, 3))]
    bars = [seg for c in ax.collections if hasattr(c, "get_segments") for seg in c.get_segments()
            if len(seg) == 2 and seg[0][1] == seg[1][1] and seg[0][0] != seg[1][0]]
    spans = sorted((round(float(min(s[:, 0])), 6), round(float(max(s[:, 0])), 6)) for s in bars)
    assert (2.4, 2.7) in spans and (3.0, 3.2) in spans  # the 2-se intervals; the open side stops at the crossing
    texts = _legend_texts(ax)
    assert "DEM crossing, feed $c_l = 0.1$ (bar: 2 se)" in texts and "DEM crossing, feed $c_l = 0.5$ (bar: 2 se)" in texts
    assert "20 cm heap" in texts and "40 cm heap" in texts


def test_the_figure_command_refuses_a_crossings_table_without_its_columns(tmp_path, capsys):
    bad = tmp_path / "crossings.csv"
    bad.write_text("R_d,c_l,R_rho_dem\n1.5,0.1,2.5\n")
    assert cli.main(["figure", "equilibrium-map", "--dem-crossings", str(bad), "-o", str(tmp_path / "eq.png")]) == 2
    assert ("crossings.csv: column(s) ['width_m', 'R_rho_dem_lo', 'R_rho_dem_hi'] missing; allowed: a crossings.csv "
            "of `granmix validate`") in capsys.readouterr().err
    assert not (tmp_path / "eq.png").exists()


@pytest.mark.parametrize("rng, labels", [((1.0, 4.0), ["1", "1.5", "2", "3", "4"]),
                                          ((0.1, 10.0), ["0.1", "0.2", "0.5", "1", "2", "5", "10"])])
def test_ratio_axis_labels_within_its_range(rng, labels):
    ax = plots.equilibrium_map(synthetic(), R_rho_range=rng)
    ax.figure.canvas.draw()
    lo, hi = ax.get_xlim()
    shown = [t.get_text() for t, v in zip(ax.get_xticklabels(), ax.get_xticks()) if lo <= v <= hi]
    assert shown == labels
    plt.close(ax.figure)


def test_offset_map_from_a_model_grid_is_centred_on_zero():
    RR, RD = np.meshgrid(np.geomspace(0.5, 4, 6), np.linspace(1.2, 2.5, 5))
    off = 0.1 * np.log(RD) - 0.05 * np.log(RR)
    ax = plots.offset_map(RR, RD, off, coefficients=synthetic(), c_feed=0.3)
    cbar_ax = [a for a in ax.figure.axes if a is not ax][0]
    assert "0.5" in cbar_ax.get_ylabel()
    norm = ax.collections[0].norm
    assert norm.vmin == -norm.vmax and norm.vcenter == 0.0
    assert any("c_{l,eq} = 0.3" in t for t in _legend_texts(ax))


def test_offset_map_from_scattered_points_without_coefficients():
    rng = np.random.default_rng(3)
    rr = np.exp(rng.uniform(np.log(0.5), np.log(4), 30))
    rd = rng.uniform(1.2, 2.5, 30)
    off = 0.1 * np.log(rd) - 0.05 * np.log(rr)
    ax = plots.offset_map(rr, rd, off)
    texts = _legend_texts(ax)
    assert "no coefficient set configured" in texts
    assert {"rising", "mixed", "sinking"} & set(texts)
    classes = np.where(off > 0, "rising", "sinking")
    ax2 = plots.offset_map(rr, rd, off, classes=classes, coefficients=synthetic(), c_feed=0.1)
    assert "mixed" not in _legend_texts(ax2)
    with pytest.raises(ConfigError, match="one entry per point"):
        plots.offset_map(rr, rd, off, classes=classes[:3])
    with pytest.raises(ConfigError, match="equal-shape"):
        plots.offset_map(rr, rd[:5], off)


def test_concentration_profiles_mark_the_centroid():
    x = (np.arange(20) + 0.5) / 20
    tables = {"R_rho = 1": {"x_over_L": x, "c_l": 0.1 + 0.2 * x}, "R_rho = 3": {"x_over_L": x, "c_l": 0.3 - 0.2 * x}}
    ax = plots.concentration_profiles(tables)
    assert len(ax.get_lines()) == 3  # a profile per case and x/L = 0.5
    strip = [a for a in ax.figure.axes if a is not ax][0]  # the centroids, one row per case, above
    xbar = float(np.sum(x * (0.1 + 0.2 * x)) / np.sum(0.1 + 0.2 * x))
    assert any(np.allclose(line.get_xdata(), [xbar]) for line in strip.get_lines())
    with pytest.raises(ConfigError, match="needs columns"):
        plots.concentration_profiles({"bad": {"x": x}})


def test_save_figure_refuses_other_formats(tmp_path):
    ax = plots.equilibrium_map(synthetic())
    with pytest.raises(ConfigError, match=".png or .pdf"):
        plots.save_figure(ax, tmp_path / "fig.svg")


def test_cli_plots(tmp_path, capsys):
    path = str(save_coefficients(synthetic(), tmp_path / "s.yaml"))
    out = tmp_path / "fig1.png"
    assert cli.main(["plot", "equilibrium-map", "--coefficients", path, "-o", str(out)]) == 0
    assert out.stat().st_size > 10_000
    out2 = tmp_path / "fig2.pdf"
    assert cli.main(["plot", "offset-map", "--coefficients", path, "--c-l", "0.3", "--L", "0.4", "--d-s", "0.002",
                     "--n-R-rho", "4", "--n-R-d", "3", "-o", str(out2)]) == 0
    assert out2.read_bytes()[:4] == b"%PDF"
    pts = tmp_path / "points.csv"
    pts.write_text("R_rho,R_d,offset,class\n1,1.5,0.1,rising\n2,1.5,0.0,mixed\n3,1.5,-0.1,sinking\n2,2.0,0.05,rising\n")
    out3 = tmp_path / "fig3.png"
    assert cli.main(["plot", "offset-map", "--points", str(pts), "--c-l", "0.1", "-o", str(out3)]) == 0
    assert out3.exists()
    assert cli.main(["plot", "equilibrium-map", "--coefficients", path, "-o", str(tmp_path / "x.svg")]) == 2
