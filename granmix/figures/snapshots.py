"""Snapshots of a heap seen through the gap, rendered off-screen with pyvista.

Physics brief §6 item 2: the heap is drawn as seen through the transparent side plate
(looking along ``+y``), every particle a sphere of its own diameter, large particles
purple and small ones grey. :func:`snapshot_image` renders the scene with VTK without
a display and returns the pixels together with the world extent they cover, so that
:func:`snapshot_figure` can place them on Matplotlib axes in centimetres (and write
PNG and PDF from one rendering).

pyvista and Matplotlib are imported inside the functions. Without an X display,
rendering uses Mesa's off-screen OSMesa window (Debian package ``libosmesa6``) unless
``VTK_DEFAULT_OPENGL_WINDOW`` already names another (``vtkEGLRenderWindow`` also works
with ``libegl1``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from granmix.core.errors import AnalysisError
from granmix.figures.style import LABELS, legend_below, new_figure, styled

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

#: Colours of the two species (physics brief §6: large purple, small grey).
COLOURS: dict[str, str] = {"large": "#7b3294", "small": "#a6a6a6"}
#: Longest side of the rendered image, pixels.
DEFAULT_PIXELS = 1600
#: Above this many particles, spheres are drawn with fewer facets.
MANY_PARTICLES = 50_000


@dataclass(frozen=True)
class Snapshot:
    """A rendered frame.

    Attributes
    ----------
    image : (H, W, 3) ndarray of uint8
        The pixels.
    extent : (float, float, float, float)
        World coordinates ``(x_min, x_max, z_min, z_max)`` (m) the image covers.
    timestep : int
        LIGGGHTS step of the frame.
    time_s : float
        Simulated time of the frame, s.
    counts : dict
        Particles drawn per species.
    dump : str
        The dump file the frame was read from.
    """

    image: np.ndarray
    extent: tuple[float, float, float, float]
    timestep: int
    time_s: float
    counts: dict[str, int]
    dump: str


def _offscreen_backend() -> None:
    """Choose an off-screen OpenGL window when there is no display (before VTK renders)."""
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkOSOpenGLRenderWindow")


def _scene_json(run_dir: Path) -> dict[str, Any]:
    from granmix.core.errors import ConfigError
    from granmix.runs.rundir import read_scene_doc

    try:
        return read_scene_doc(run_dir)
    except ConfigError as err:
        raise AnalysisError(str(err)) from err


def _last_frame(run_dir: Path, dump: str | Path | None) -> Any:
    from granmix.measure.dumps import dump_files, read_frames

    files = [Path(dump)] if dump is not None else dump_files(run_dir)
    if not files:
        raise AnalysisError(f"{run_dir}: no dump files post/dump.<step>.liggghts[.gz] to draw")
    frame = None
    for frame in read_frames(files[-1:]):
        pass
    if frame is None:
        raise AnalysisError(f"{files[-1]}: holds no complete frame")
    return frame


def snapshot_image(
    run_dir: str | Path,
    *,
    dump: str | Path | None = None,
    pixels: int = DEFAULT_PIXELS,
    colours: Mapping[str, str] = COLOURS,
) -> Snapshot:
    """Render the last dump frame of a run directory as seen through the gap.

    Parameters
    ----------
    run_dir : str or Path
        A run directory (docs/run-directory.md) with ``scene.json`` and dumps.
    dump : str or Path, optional
        Draw the last frame of this dump file instead of the run's newest dump.
    pixels : int
        Longest side of the image, pixels.
    colours : mapping
        Colour per species (``"large"``, ``"small"``).

    Returns
    -------
    Snapshot
    """
    _offscreen_backend()
    import pyvista

    pyvista.OFF_SCREEN = True
    run_dir = Path(run_dir)
    data = _scene_json(run_dir)
    derived = data["derived"]
    frame = _last_frame(run_dir, dump)
    types = frame["type"].astype(int)
    xyz = np.column_stack([frame["x"], frame["y"], frame["z"]])
    radius_of = {int(t): 0.5 * float(info["diameter"]) for t, info in derived["types"].items()}
    species_of = {int(t): info["species"] for t, info in derived["types"].items()}
    if "radius" in frame:
        radius = np.asarray(frame["radius"], dtype=float)
    else:
        radius = np.array([radius_of.get(int(t), np.nan) for t in types])
    known = np.isfinite(radius)
    width = float(derived["heap_length"])
    bottom = derived["bottom"]
    z_lo = min(float(bottom["z_at_end"]), float(bottom["z_at_feed"]))
    z_top = float(np.max(xyz[known, 2] + radius[known])) if np.any(known) else float(bottom["z_at_feed"])
    pad = 0.02 * width
    x0, x1 = -pad, width + pad
    z0, z1 = z_lo - pad, max(z_top, float(bottom["z_at_feed"])) + pad
    aspect = (z1 - z0) / (x1 - x0)
    if aspect <= 1:
        size = (pixels, max(64, int(round(pixels * aspect))))
    else:
        size = (max(64, int(round(pixels / aspect))), pixels)
    facets = 8 if len(types) > MANY_PARTICLES else 14
    sphere = pyvista.Sphere(radius=1.0, theta_resolution=facets, phi_resolution=facets)
    plotter: Any = pyvista.Plotter(off_screen=True, window_size=list(size))
    plotter.set_background("white")
    counts: dict[str, int] = {}
    try:
        for t, sp in sorted(species_of.items()):
            sel = (types == t) & known
            counts[sp] = counts.get(sp, 0) + int(sel.sum())
            if not np.any(sel):
                continue
            cloud = pyvista.PolyData(xyz[sel])
            cloud["radius"] = radius[sel]
            glyphs = cloud.glyph(scale="radius", geom=sphere, orient=False)
            plotter.add_mesh(glyphs, color=colours.get(sp, "black"), smooth_shading=True, specular=0.2)
        gap = float(derived["geometry"]["gap"])
        cx, cz = 0.5 * (x0 + x1), 0.5 * (z0 + z1)
        plotter.camera.position = (cx, -10.0 * width, cz)
        plotter.camera.focal_point = (cx, 0.5 * gap, cz)
        plotter.camera.up = (0.0, 0.0, 1.0)
        plotter.enable_parallel_projection()
        plotter.camera.parallel_scale = 0.5 * (z1 - z0)
        plotter.camera.clipping_range = (1.0 * width, 20.0 * width)
        image = np.asarray(plotter.screenshot(return_img=True))[..., :3].copy()
    finally:
        plotter.close()
    dt = float(derived["dt"])
    return Snapshot(image=image, extent=(x0, x1, z0, z1), timestep=frame.timestep, time_s=frame.timestep * dt,
                    counts=counts, dump=frame.path)


@styled
def snapshot_figure(
    run_dir: str | Path,
    ax: Axes | None = None,
    *,
    dump: str | Path | None = None,
    title: str | None = None,
    pixels: int = DEFAULT_PIXELS,
) -> Axes:
    """Draw :func:`snapshot_image` on Matplotlib axes in cm, with the bottom and a legend.

    Parameters
    ----------
    run_dir : str or Path
        The run directory.
    ax : Axes, optional
        Where to draw; a new figure sized to the heap when omitted.
    dump : str or Path, optional
        A dump file to draw instead of the newest.
    title : str, optional
        Axes title (default: the scene's R_d, R_rho, c_l and the frame's time).
    pixels : int
        Longest side of the rendering, pixels.

    Returns
    -------
    Axes
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    snap = snapshot_image(run_dir, dump=dump, pixels=pixels)
    data = _scene_json(Path(run_dir))
    scene, derived = data["scene"], data["derived"]
    x0, x1, z0, z1 = (100.0 * v for v in snap.extent)
    if ax is None:
        aspect = (z1 - z0) / (x1 - x0)
        _, ax = new_figure(figsize=(7.0, max(2.6, 6.3 * aspect + 1.3)))
    ax.imshow(snap.image, extent=(x0, x1, z0, z1), origin="upper", interpolation="antialiased")
    b = derived["bottom"]
    W = 100.0 * float(derived["heap_length"])
    ax.plot([0.0, W], [100.0 * b["z_at_feed"], 100.0 * b["z_at_end"]], color="k", lw=0.8)
    ax.set_xlim(x0, x1)
    ax.set_ylim(z0, z1)
    ax.set_xlabel(LABELS["x_cm"])
    ax.set_ylabel(LABELS["z_cm"])
    sp = scene["species"]
    if title is None:
        title = (rf"$R_d = {sp['R_d']:g}$, $R_\rho = {sp['R_rho']:g}$, feed $c_l = {scene['feed']['c_l']:g}$; "
                 rf"$t = {snap.time_s:.2f}$ s, seen through the gap")
    ax.set_title(title)
    handles: list[Any] = [Patch(facecolor=COLOURS[k], edgecolor="k", lw=0.4, label=f"{k} ({snap.counts.get(k, 0)} particles)")
               for k in ("large", "small") if k in snap.counts]
    handles.append(Line2D([], [], color="k", lw=0.8, label="heap bottom"))
    legend_below(ax, handles)
    return ax
