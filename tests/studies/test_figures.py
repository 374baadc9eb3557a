"""The study figures (accuracy axes, calibration fits) in the shared style, from synthetic data."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from matplotlib.container import ErrorbarContainer  # noqa: E402
from matplotlib.text import Annotation  # noqa: E402

from tests.figures.test_style import assert_styled  # noqa: E402


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def _accuracy_table() -> pd.DataFrame:
    """Four points analysed at seven end times, offsets close together: labels would collide."""
    rows = []
    rng = np.random.default_rng(5)
    for k, point in enumerate(("feed-0.6", "mixed", "rising", "sinking")):
        for j, t in enumerate((1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)):
            offset = 0.02 * (k - 1.5) + 0.01 * rng.normal()
            rows.append({"axis": "duration", "point": point, "setting": t, "offset": offset,
                         "uncertainty": math.nan if j == 0 and k == 2 else 0.03 / (1 + j),
                         "deviation": offset - 0.02 * (k - 1.5), "cpu_s": 10.0 * (1 + j) * (1 + 0.05 * k),
                         "wall_s": 10.0 * (1 + j), "ranks": 1})
    return pd.DataFrame(rows)


def test_accuracy_axis_labels_do_not_overlap() -> None:
    from granmix.studies.accuracy.report import plot_axis

    top, bottom = plot_axis(_accuracy_table(), "duration")
    fig = top.figure
    assert_styled(fig)
    assert "$" in top.get_ylabel() and "CPU" in bottom.get_xlabel() and "(s)" in bottom.get_xlabel()
    bars = [c for c in top.containers if isinstance(c, ErrorbarContainer)]
    assert len(bars) == 4 and all(c.has_yerr for c in bars)
    labels = [t for t in top.texts if isinstance(t, Annotation)]
    assert len(labels) == 28
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(r) for t in labels]
    clashes = [(labels[i].get_text(), labels[j].get_text()) for i in range(len(boxes)) for j in range(i)
               if boxes[i].overlaps(boxes[j])]
    assert clashes == []
    legend = [t.get_text() for t in top.get_legend().get_texts()]
    assert "no uncertainty" in legend and any("end time" in t for t in legend)


def test_calibration_fits_figure(tmp_path) -> None:
    from granmix.studies.calibration.build import analyse_table
    from granmix.studies.calibration.config import load_calibration
    from granmix.studies.calibration.report import fits_figure, plot_fits
    from tests.studies.test_calibration import _table_from_model

    cfg = load_calibration({"name": "synthetic", "fit": {"R_d": [1.5, 2.0], "R_rho": [1.0, 3.0]},
                            "held_out": [[1.75, 2.0]], "seed_repeat": {"points": [[1.5, 1.0]], "seeds": [2]}})
    result = analyse_table(cfg, _table_from_model(np.random.default_rng(11)))
    fig = fits_figure(result)
    assert_styled(fig)
    panels = [a for a in fig.axes if a.get_visible()]
    assert len(panels) == 6
    assert all("$" in a.get_title() for a in panels)
    assert all(any(isinstance(c, ErrorbarContainer) and c.has_yerr for c in a.containers) for a in panels)
    assert plot_fits(result, tmp_path / "fits.png").stat().st_size > 10_000
