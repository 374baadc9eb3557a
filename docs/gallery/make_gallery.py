"""Draw the README gallery: each figure type of the workflow, by the functions the workflow uses.

    .venv/bin/python docs/gallery/make_gallery.py      # from the repository root; a few seconds

Writes ``docs/gallery/*.png`` (100 dpi, 256 colours). The equilibrium map and the predicted offset map
are the model's own figures (the default coefficient set, the demo grid's, ``granmix-deposit-v2``).
The measured figures -- offset map, profiles, snapshot -- need DEM runs, which this
script does not start; it draws them from synthetic data instead, and their titles say
so: the offsets and profiles are the continuum model's at the demo grid's eight points
(feed ``c_l = 0.1``, the 10 cm demo heap) with stated uncertainties, and the snapshot is
the synthetic deposit of ``tests/synthetic.py``. ``make demo`` draws the same figure
types from real runs into ``results/demo/figures/``.
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
OUT = Path(__file__).resolve().parent
sys.path.insert(0, str(REPO))  # tests.synthetic, for the snapshot's deposit

from granmix.core.errors import ValidityRangeWarning  # noqa: E402
from granmix.figures import plots  # noqa: E402
from granmix.figures.snapshots import snapshot_figure  # noqa: E402
from granmix.model import continuum  # noqa: E402
from granmix.model.coefficients import DEFAULT_COEFFICIENTS, load_coefficients  # noqa: E402
from granmix.scenes.layering import load_scene  # noqa: E402

DPI = 100
FEED = 0.1
#: The demo grid (workflow/config/demo.yaml).
R_D = (1.5, 2.0)
R_RHO = (1.0, 2.0, 3.0, 4.0)
#: Flowing-layer thickness of the continuum model, in large diameters (the CLI's default).
DELTA_OVER_D_L = 5.0
#: Stated uncertainties of the synthetic measurements: the demo's centroid error at
#: c_l = 0.1 is 0.01 to 0.03 (docs/accuracy.md), and a demo deposit holds about 5,000
#: particles, 250 a bin.
SE = 0.015
PER_BIN = 250


def _save(ax: object, name: str) -> None:
    """Save at :data:`DPI`, then to 256 colours (the rendered spheres would take 300 kB)."""
    from PIL import Image

    path = plots.save_figure(ax, OUT / name, dpi=DPI)  # type: ignore[arg-type]
    plt.close("all")
    with Image.open(path) as im:
        small = im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT)
    small.save(path, optimize=True)
    print(f"{path.relative_to(REPO)}: {path.stat().st_size / 1000:.0f} kB")


def _solve(cs: object, RD: np.ndarray, RR: np.ndarray, L: float, d_s: float) -> object:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityRangeWarning)
        return continuum.solve_heap(RD.ravel(), RR.ravel(), FEED, cs, L=L, delta=DELTA_OVER_D_L * RD.ravel() * d_s,
                                    d_s=d_s, warn=False)


def main() -> None:
    cs = load_coefficients(DEFAULT_COEFFICIENTS)
    scene = load_scene("demo")
    L, d_s = float(scene["geometry"]["width"]), float(scene["species"]["d_s"])

    _save(plots.equilibrium_map(cs), "equilibrium-map.png")

    RR, RD = np.meshgrid(np.geomspace(*cs.validity.R_rho, 12), np.linspace(*cs.validity.R_d, 9))
    sol = _solve(cs, RD, RR, L, d_s)
    ax = plots.offset_map(RR, RD, sol.offset.reshape(RR.shape), coefficients=cs, c_feed=FEED,  # type: ignore[attr-defined]
                          title=rf"predicted offset, $c_l = {FEED:g}$, $L = {L:g}$ m, $\delta = 5 d_l$")
    _save(ax, "predicted-offset-map.png")

    rr, rd = (a.ravel() for a in np.meshgrid(R_RHO, R_D))
    pts = _solve(cs, rd, rr, L, d_s)
    ax = plots.offset_map(rr, rd, pts.offset, coefficients=cs, c_feed=FEED, uncertainty=np.full(rr.size, SE),  # type: ignore[attr-defined]
                          title=rf"synthetic: model offsets at the demo grid, se {SE:g}, feed $c_l = {FEED:g}$")
    _save(ax, "offset-map.png")

    tables, centroids = {}, {}
    v_s, v_l = d_s**3, np.asarray(rd) ** 3 * d_s**3
    for k, (a, b) in enumerate(zip(rd, rr)):
        c = np.asarray(pts.c_bins[k], dtype=float)  # type: ignore[attr-defined]
        x = np.asarray(pts.bin_centres, dtype=float) / L  # type: ignore[attr-defined]
        frac = (c / v_l[k]) / (c / v_l[k] + (1.0 - c) / v_s)  # number fraction of large in a bin
        n_l = np.round(PER_BIN * frac)
        label = rf"$R_d = {a:g}$, $R_\rho = {b:g}$"
        tables[label] = {"x_over_L": x, "c_l": c, "n_large": n_l, "n_small": PER_BIN - n_l}
        centroids[label] = (float(np.sum(x * c) / np.sum(c)), SE)
    ax = plots.concentration_profiles(tables, centroids=centroids,
                                      title=rf"synthetic: model profiles at the demo grid, feed $c_l = {FEED:g}$")
    _save(ax, "profiles.png")

    from tests.synthetic import rising_heap_run

    work = Path(tempfile.mkdtemp(prefix="granmix-gallery-"))
    try:
        heap = rising_heap_run(work / "run", n_particles=1500, n_frames=4, c_feed=0.3)
        doc = json.loads((heap.run_dir / "scene.json").read_text())
        doc["derived"]["geometry"] = {"gap": 0.01}
        doc["scene"] = {"species": {"R_d": 1.5, "R_rho": 1.0}, "feed": {"c_l": 0.3}}
        (heap.run_dir / "scene.json").write_text(json.dumps(doc))
        ax = snapshot_figure(heap.run_dir, pixels=700,
                             title=r"synthetic deposit (tests/synthetic.py), $R_d = 1.5$, feed $c_l = 0.3$, $t = 4$ s")
        _save(ax, "snapshot.png")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
