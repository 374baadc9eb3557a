"""The shared style: every figure type drawn from small synthetic data uses it.

Each figure is checked for what a reader sees: axis labels in maths notation, line
colours from the colour-blind-safe palette (or neutral greys), legends that do not sit
on any axes, error bars where the data has them and hatching where the model
extrapolates. The study figures are checked in ``tests/studies/test_figures.py``.
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_rgb  # noqa: E402
from matplotlib.container import ErrorbarContainer  # noqa: E402

from granmix.figures import plots, style  # noqa: E402
from granmix.model.coefficients import CoefficientSet, Validity, load_coefficients  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
PROV = {"source": "synthetic test set", "method": "closed form", "date": "2026-12-13", "engine": "none", "scene": "none"}
OKABE_ITO = {"#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442"}


def synthetic(mass_ratio: float = float("inf")) -> CoefficientSet:
    """C_1 = -0.05 + 0.5 ln R_d - 0.25 ln R_rho, C_2 = 0.5."""
    return CoefficientSet.polynomial([[-0.05, -0.25], [0.5, 0.0]], [[0.5]], PROV,
                                     Validity((1.0, 3.0), (0.1, 10.0), (0.0, 1.0), mass_ratio), name="syn")


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def assert_styled(fig) -> None:
    """Labels in maths notation, palette or neutral line colours, legends off every axes."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    axes = [a for a in fig.axes if a.get_visible()]
    for a in axes:
        for label in (a.get_xlabel(), a.get_ylabel()):
            assert not label or "$" in label, f"plain-text label {label!r}"
        for line in a.get_lines():
            rgb = to_rgb(line.get_color())
            neutral = max(rgb) - min(rgb) < 1e-6
            assert neutral or matplotlib.colors.to_hex(rgb).upper() in OKABE_ITO, line.get_color()
    legends = [a.get_legend() for a in axes if a.get_legend() is not None] + list(fig.legends)
    assert legends, "no legend"
    for leg in legends:
        box = leg.get_window_extent(renderer)
        for a in axes:
            frame = a.get_window_extent(renderer)
            assert not box.overlaps(frame), f"legend {[t.get_text() for t in leg.get_texts()]} on an axes"


def _legend_texts(ax) -> list[str]:
    return [t.get_text() for t in ax.get_legend().get_texts()]


def _hatches(ax) -> set[str]:
    found = set()
    for c in ax.collections:  # a filled contour set keeps one hatch per level
        found.update(h for h in [c.get_hatch(), *(getattr(c, "hatches", None) or [])] if h)
    return found


def test_palette_is_okabe_ito_and_the_context_applies_it() -> None:
    assert set(style.PALETTE) == OKABE_ITO and len(style.MARKERS) == len(style.PALETTE)
    default = matplotlib.rcParams["axes.prop_cycle"]
    with style.figure_style():
        assert matplotlib.rcParams["axes.prop_cycle"].by_key()["color"] == list(style.PALETTE)
        assert matplotlib.rcParams["legend.frameon"]
    assert matplotlib.rcParams["axes.prop_cycle"] == default  # restored afterwards
    _, ax = style.new_figure()
    (line,) = ax.plot([0, 1], [0, 1])
    assert line.get_color() == style.PALETTE[0]
    assert all("$" in v for k, v in style.LABELS.items())


def test_every_figure_function_runs_in_the_style() -> None:
    from granmix.figures import snapshots

    for f in (plots.equilibrium_map, plots.offset_map, plots.concentration_profiles, snapshots.snapshot_figure):
        assert getattr(f, "__wrapped__", None) is not None, f.__name__


def test_equilibrium_map() -> None:
    ax = plots.equilibrium_map(synthetic())
    assert_styled(ax.figure)
    texts = _legend_texts(ax)
    assert {"large always rise", "large always sink", r"$c_{l,eq} = 0$", r"$c_{l,eq} = 1$"} <= set(texts)


def test_equilibrium_map_lists_only_what_it_shows() -> None:
    # On R_rho 0.5..2, C_1 > -0.5 everywhere: no c_eq = 1 line and no region where large always sink.
    ax = plots.equilibrium_map(synthetic(), R_rho_range=(0.5, 2.0))
    texts = _legend_texts(ax)
    assert r"$c_{l,eq} = 0$" in texts and "large always rise" in texts
    assert r"$c_{l,eq} = 1$" not in texts and "large always sink" not in texts
    assert not any("not calibrated" in t for t in texts)


def test_equilibrium_map_hatches_the_uncalibrated_corner() -> None:
    ax = plots.equilibrium_map(load_coefficients("granmix-chute-v2"))
    assert_styled(ax.figure)
    assert style.HATCH in _hatches(ax)
    assert any("not calibrated" in t for t in _legend_texts(ax))


def test_equilibrium_map_without_a_coefficient_set() -> None:
    ax = plots.equilibrium_map(None)
    assert_styled(ax.figure)
    assert _legend_texts(ax) == ["no coefficient set configured"]


def test_predicted_offset_map_is_smooth_and_hatched_where_it_extrapolates() -> None:
    # A coarse 6 x 5 grid over a plane reaching past the calibrated mass ratio 8.
    RR, RD = np.meshgrid(np.geomspace(0.5, 4, 6), np.linspace(1.2, 2.5, 5))
    off = 0.1 * np.log(RD) - 0.05 * np.log(RR)
    ax = plots.offset_map(RR, RD, off, coefficients=synthetic(mass_ratio=8.0), c_feed=0.3)
    assert_styled(ax.figure)
    filled = ax.collections[0]
    assert filled.norm.vmin == -filled.norm.vmax
    assert style.HATCH in _hatches(ax)
    assert any(t.startswith("extrapolated") for t in _legend_texts(ax))
    # inside the calibration nothing is hatched
    ax2 = plots.offset_map(RR, RD, off, coefficients=synthetic(), c_feed=0.3)
    assert style.HATCH not in _hatches(ax2)


def test_smooth_grid_interpolates_a_coarse_model_grid() -> None:
    def f(rr, rd):
        return 0.1 * np.sin(np.log(rr) * 1.5) * rd**2

    RR, RD = np.meshgrid(np.geomspace(1, 4, 12), np.linspace(1.25, 3, 9))
    fine_rr, fine_rd, fine = plots.smooth_grid(RR, RD, f(RR, RD))
    assert fine.shape == (plots.SMOOTH_POINTS, plots.SMOOTH_POINTS)
    assert np.max(np.abs(fine - f(fine_rr, fine_rd))) < 1e-3
    # a grid with a NaN is drawn as it is
    bad = f(RR, RD)
    bad[2, 3] = np.nan
    assert plots.smooth_grid(RR, RD, bad)[2].shape == RR.shape


def test_measured_offset_map() -> None:
    rr = np.array([1, 2, 3, 4, 1, 2, 3, 4.0])
    rd = np.array([1.5] * 4 + [2.0] * 4)
    off = np.array([0.12, 0.01, -0.06, -0.1, 0.2, 0.1, 0.03, -0.02])
    ax = plots.offset_map(rr, rd, off, coefficients=synthetic(), c_feed=0.1, uncertainty=np.full(8, 0.01),
                          title="DEM offset")
    assert_styled(ax.figure)
    texts = _legend_texts(ax)
    assert "rising" in texts and "sinking" in texts
    ax2 = plots.offset_map(rr, rd, off)
    assert_styled(ax2.figure)
    assert "no coefficient set configured" in _legend_texts(ax2)


def _profiles(n: int = 8) -> tuple[dict, dict]:
    x = (np.arange(20) + 0.5) / 20
    tables, centroids = {}, {}
    for k in range(n):
        c = np.clip(0.1 + 0.04 * (k - n / 2) * (x - 0.5), 0.0, 1.0)
        label = rf"$R_\rho = {k + 1}$"
        tables[label] = {"x_over_L": x, "c_l": c, "n_large": np.full(20, 30), "n_small": np.full(20, 300)}
        centroids[label] = (float(np.sum(x * c) / np.sum(c)), 0.01)
    return tables, centroids


def test_profiles_have_distinct_styles_error_bars_and_a_centroid_strip() -> None:
    tables, centroids = _profiles()
    ax = plots.concentration_profiles(tables, title="deposit profiles", centroids=centroids)
    fig = ax.figure
    assert_styled(fig)
    bars = [c for c in ax.containers if isinstance(c, ErrorbarContainer)]
    assert len(bars) == 8 and all(c.has_yerr for c in bars)
    styles = {(c.lines[0].get_color(), c.lines[0].get_marker()) for c in bars}
    assert len(styles) == 8 and {s[0] for s in styles} == OKABE_ITO
    strip = [a for a in fig.axes if a is not ax][0]
    # the title is the strip's, above the centroids; the strip is above the profiles
    assert strip.get_title() == "deposit profiles" and not ax.get_title()
    r = fig.canvas.get_renderer()
    assert strip.get_window_extent(r).y0 > ax.get_window_extent(r).y1
    marks = [c for c in strip.containers if isinstance(c, ErrorbarContainer)]
    assert len(marks) == 8 and all(c.has_xerr for c in marks)
    xbar = [float(c.lines[0].get_xdata()[0]) for c in marks]
    assert np.allclose(xbar, [v[0] for v in centroids.values()])
    rows = [float(c.lines[0].get_ydata()[0]) for c in marks]
    assert len(set(rows)) == 8  # one row each: the centroids do not sit on each other


def test_profile_bin_errors_from_the_counts() -> None:
    se = plots.bin_errors({"c_l": np.array([0.5, 0.0]), "n_large": np.array([10, 0]), "n_small": np.array([10, 5])})
    assert se is not None
    assert se[0] == pytest.approx(0.25 * np.sqrt(0.2)) and np.isnan(se[1])
    assert plots.bin_errors({"c_l": [0.1], "x_over_L": [0.5]}) is None


def test_case_profiles_read_the_measured_centroid(tmp_path: Path) -> None:
    import pandas as pd

    x = (np.arange(20) + 0.5) / 20
    dirs = []
    for k, rho in enumerate((1.0, 3.0)):
        d = tmp_path / f"case{k}"
        d.mkdir()
        (d / "case.json").write_text(json.dumps({"id": f"c{k}", "params": {"species.R_d": 1.5, "species.R_rho": rho,
                                                                          "feed.c_l": 0.1}}))
        c = 0.1 + (0.1 if k else -0.1) * (x - 0.5)
        pd.DataFrame({"x_over_L": x, "c_l": c, "n_large": 20, "n_small": 200}).to_csv(d / "profile.csv", index=False)
        (d / "metrics.json").write_text(json.dumps({"xbar_l": 0.4 + 0.2 * k, "xbar_l_se": 0.02}))
        dirs.append(d)
    ax = plots.case_profiles(dirs)
    assert_styled(ax.figure)
    strip = [a for a in ax.figure.axes if a is not ax][0]
    assert "c_l = 0.1" in strip.get_title()
    marks = [c for c in strip.containers if isinstance(c, ErrorbarContainer)]
    assert sorted(float(c.lines[0].get_xdata()[0]) for c in marks) == pytest.approx([0.4, 0.6])


def test_snapshot(tmp_path: Path) -> None:
    pytest.importorskip("pyvista")
    from granmix.figures.snapshots import snapshot_figure
    from tests.synthetic import rising_heap_run

    heap = rising_heap_run(tmp_path / "run", n_particles=600, n_frames=2, c_feed=0.3)
    doc = json.loads((heap.run_dir / "scene.json").read_text())
    doc["derived"]["geometry"] = {"gap": 0.01}
    doc["scene"] = {"species": {"R_d": 1.5, "R_rho": 1.0}, "feed": {"c_l": 0.3}}
    (heap.run_dir / "scene.json").write_text(json.dumps(doc))
    ax = snapshot_figure(heap.run_dir, pixels=300)
    assert_styled(ax.figure)
    assert "$t = " in ax.get_title()


def _creates_figures(path: Path) -> list[str]:
    """Calls that make a figure outside the style: ``subplots(...)`` and ``pyplot.figure(...)``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            base = node.func.value
            name = base.id if isinstance(base, ast.Name) else getattr(base, "attr", "")
            if node.func.attr == "subplots" or (node.func.attr == "figure" and name in ("plt", "pyplot")):
                found.append(f"{path.relative_to(REPO)}:{node.lineno}")
    return found


def test_only_the_style_module_makes_figures() -> None:
    """Every figure of the figures stage, the studies, the command line and the benches starts in the style."""
    files = [p for sub in ("figures", "studies", "cli") for p in (REPO / "granmix" / sub).rglob("*.py")]
    files += list((REPO / "bench").glob("*.py"))
    found = [hit for p in files if p.name != "style.py" for hit in _creates_figures(p)]
    assert found == []


def test_validation_scatter_is_styled_with_error_bars_and_the_one_to_one_line() -> None:
    import pandas as pd

    from granmix.figures.validation import validation_scatter

    table = pd.DataFrame({"coefficients": ["a", "a", "b", "b", "c"], "xbar_l_dem": [0.8, 0.45, 0.8, 0.45, 0.6],
                          "xbar_l_dem_se": [0.01, 0.02, 0.01, 0.02, 0.01], "xbar_l_model": [0.77, 0.5, 0.7, 0.4, 0.6],
                          "profile": ["linear", "linear", "linear", "exponential", "linear"]})
    ax = validation_scatter(table)
    assert_styled(ax.figure)
    shown = [a for a in ax.figure.axes if a.get_visible()]
    # a panel per set on shared axes, each profile's RMS and cases in its title
    assert [a.get_title() for a in shown] == ["a\nRMS linear 0.041 (2)", "b\nRMS linear 0.100 (1), exponential 0.050 (1)",
                                              "c\nRMS linear 0.000 (1)"]
    assert all(a.get_xlim() == ax.get_xlim() for a in shown)
    assert [t.get_text() for t in ax.figure.legends[0].get_texts()] == ["linear profile", "exponential profile", "1:1",
                                                                        r"mixed band $\pm0.015$"]
    assert len(shown[1].containers) == 2  # one errorbar container per profile
    x, y = ax.get_lines()[0].get_data()  # the 1:1 line
    assert list(x) == list(y)