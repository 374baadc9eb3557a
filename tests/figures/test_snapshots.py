"""Snapshots through the gap, rendered off-screen, against a deposit whose layout is known."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.synthetic import rising_heap_run

pytest.importorskip("pyvista")


def _run(tmp_path: Path) -> Path:
    heap = rising_heap_run(tmp_path / "run", n_particles=1500, n_frames=4, c_feed=0.3)
    doc = json.loads((heap.run_dir / "scene.json").read_text())
    doc["derived"]["geometry"] = {"gap": 0.01}
    doc["scene"] = {"species": {"R_d": 1.5, "R_rho": 1.0}, "feed": {"c_l": 0.3}}
    (heap.run_dir / "scene.json").write_text(json.dumps(doc))
    return heap.run_dir


def _mask(image: np.ndarray, colour: str) -> np.ndarray:
    rgb = np.array([int(colour[i : i + 2], 16) for i in (1, 3, 5)], dtype=float)
    return np.linalg.norm(image.astype(float) - rgb, axis=-1) < 60.0


def test_large_particles_are_drawn_purple_where_they_lie(tmp_path: Path) -> None:
    from granmix.figures.snapshots import COLOURS, snapshot_image

    snap = snapshot_image(_run(tmp_path), pixels=400)
    assert snap.image.ndim == 3 and snap.image.shape[2] == 3 and max(snap.image.shape[:2]) == 400
    assert snap.counts["large"] > 0 and snap.counts["small"] > 0
    assert snap.counts["large"] + snap.counts["small"] == 1500
    large, small = _mask(snap.image, COLOURS["large"]), _mask(snap.image, COLOURS["small"])
    assert large.sum() > 50 and small.sum() > 50
    cols = np.arange(snap.image.shape[1])
    x0, x1 = snap.extent[:2]
    x_of = x0 + (x1 - x0) * (cols + 0.5) / snap.image.shape[1]
    # the synthetic deposit puts the steady large particles in the last 30 % of the heap
    # and the small ones before it (the transient lands mixed in the downstream half)
    mean_large = float((large.sum(axis=0) * x_of).sum() / large.sum())
    mean_small = float((small.sum(axis=0) * x_of).sum() / small.sum())
    assert mean_large > mean_small + 0.15 * 0.1
    assert mean_large > 0.6 * 0.1


def test_snapshot_figure_has_the_legend_counts(tmp_path: Path) -> None:
    import matplotlib

    matplotlib.use("agg")
    from granmix.figures.snapshots import snapshot_figure

    ax = snapshot_figure(_run(tmp_path), pixels=300)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(lab.startswith("large (") for lab in labels) and any(lab.startswith("small (") for lab in labels)
    assert "seen through the gap" in ax.get_title()


def test_a_run_without_dumps_is_refused(tmp_path: Path) -> None:
    from granmix.core.errors import AnalysisError
    from granmix.figures.snapshots import snapshot_image

    run = _run(tmp_path)
    for f in (run / "post").iterdir():
        f.unlink()
    with pytest.raises(AnalysisError, match="no dump files"):
        snapshot_image(run)
