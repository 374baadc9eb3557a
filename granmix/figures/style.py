"""The one look of every granmix figure: palette, maths labels, legends off the data.

Every function that draws a figure -- the maps, profiles and snapshots of this stage,
the accuracy and calibration figures of :mod:`granmix.studies` -- runs inside
:func:`figure_style` (the :func:`styled` decorator) and takes its colours, labels and
legend placement from here:

* :data:`PALETTE` -- the Okabe-Ito colours, safe for the common colour-vision
  deficiencies; :data:`MARKERS` pairs each with a marker so that lines also differ
  in shape. Offsets use the diverging :data:`DIVERGING_CMAP` (ColorBrewer ``RdBu``,
  also colour-blind safe): red where large particles rise, blue where they sink.
* :data:`LABELS` -- axis labels in maths notation with their units.
* :func:`legend_below` and :func:`legend_outside` -- legends outside the axes, never
  on the data; :func:`place_labels` -- point labels placed where they overlap neither
  each other nor the points and their error bars.
* :data:`HATCH` -- the hatching of every region where a figure extrapolates.

Matplotlib is imported inside the functions.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, TypeVar

import numpy as np

__all__ = ["PALETTE", "MARKERS", "DIVERGING_CMAP", "RISE_FILL", "SINK_FILL", "GREY", "HATCH", "LABELS", "RC",
           "colour", "marker", "figure_style", "styled", "new_figure", "legend_below", "legend_outside",
           "place_labels"]

#: Okabe-Ito colours (Okabe and Ito 2008), in the order lines take them; yellow last,
#: as it is the faintest on white.
PALETTE: tuple[str, ...] = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442")
#: One marker per palette colour: the k-th line differs from the others in shape too.
MARKERS: tuple[str, ...] = ("o", "s", "^", "v", "D", "P", "X", "*")
#: Colour map of an offset (diverging about 0; positive, large rise, red).
DIVERGING_CMAP = "RdBu_r"
#: Fills of the regions where large particles always rise or always sink (from ``RdBu``).
RISE_FILL = "#f4a582"
SINK_FILL = "#92c5de"
#: Reference lines and annotations that are not data.
GREY = "0.35"
#: Hatch of every region where a figure extrapolates (outside a calibrated range).
HATCH = "///"

#: Axis labels, maths notation with units (every quantity here is dimensionless but time).
LABELS: dict[str, str] = {
    "R_rho": r"density ratio $R_\rho = \rho_l/\rho_s$",
    "R_d": r"size ratio $R_d = d_l/d_s$",
    "offset": r"offset $\bar{x}_l - 0.5$",
    "x_over_L": r"streamwise position $x/L$",
    "c_lp": r"deposited concentration $c_{l,p}$",
    "c_l": r"local concentration $c_l$",
    "w_scaled": r"scaled segregation velocity $w_l/(\dot\gamma\, d_s)$",
    "xbar": r"centroid $\bar{x}_l$",
    "cpu_time": r"CPU time of the run $t_\mathrm{CPU}$ (s)",
    "wall_time": r"wall time of the run $t_\mathrm{wall}$ (s)",
    "x_cm": r"$x$ (cm), feed wall at 0",
    "z_cm": r"$z$ (cm)",
}

#: The rcParams every figure is drawn with.
RC: dict[str, Any] = {
    "axes.titlesize": 10,
    "axes.labelsize": 9.5,
    "xtick.labelsize": 8.5,
    "ytick.labelsize": 8.5,
    "legend.fontsize": 8,
    "legend.title_fontsize": 8,
    "legend.frameon": True,
    "legend.framealpha": 0.92,
    "legend.edgecolor": "0.7",
    "legend.fancybox": False,
    "font.family": "DejaVu Sans",
    "mathtext.fontset": "dejavusans",
    "lines.linewidth": 1.4,
    "lines.markersize": 5.0,
    "errorbar.capsize": 2.5,
    "hatch.linewidth": 0.6,
    "image.cmap": "cividis",
    "figure.dpi": 100,
    "savefig.dpi": 150,
    "axes.spines.top": True,
    "axes.spines.right": True,
}

_F = TypeVar("_F", bound=Callable[..., Any])


def colour(k: int) -> str:
    """The ``k``-th colour of :data:`PALETTE` (cycling)."""
    return PALETTE[k % len(PALETTE)]


def marker(k: int) -> str:
    """The ``k``-th marker of :data:`MARKERS` (cycling)."""
    return MARKERS[k % len(MARKERS)]


def _rc() -> dict[str, Any]:
    from cycler import cycler

    return {**RC, "axes.prop_cycle": cycler(color=list(PALETTE))}


@contextmanager
def figure_style() -> Iterator[None]:
    """Draw inside this context to draw in the granmix style (:data:`RC`, the palette)."""
    import matplotlib

    rc: Any = _rc()
    with matplotlib.rc_context(rc):
        yield


def styled(func: _F) -> _F:
    """Decorator: run a figure function inside :func:`figure_style`."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with figure_style():
            return func(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def new_figure(nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float] = (6.0, 4.6),
               **kwargs: Any) -> tuple[Any, Any]:
    """A new figure in the granmix style with constrained layout: ``(figure, axes)``."""
    with figure_style():
        import matplotlib.pyplot as plt

        kwargs.setdefault("layout", "constrained")
        return plt.subplots(nrows, ncols, figsize=figsize, **kwargs)


def _below_offset_points(ax: Any) -> float:
    """Distance (points) from the bottom of ``ax`` to below its x tick labels and label."""
    import matplotlib as mpl
    from matplotlib.font_manager import FontProperties

    def size(value: Any) -> float:
        return float(FontProperties(size=value).get_size_in_points())

    tick = float(mpl.rcParams["xtick.major.size"]) + float(mpl.rcParams["xtick.major.pad"])
    ticklabels = 1.25 * size(mpl.rcParams["xtick.labelsize"]) if ax.xaxis.get_visible() else 0.0
    label = ax.xaxis.label
    label_h = 1.25 * label.get_size() * (label.get_text().count("\n") + 1) if label.get_text() else 0.0
    return tick + ticklabels + float(mpl.rcParams["axes.labelpad"]) + label_h + 4.0


def legend_below(ax: Any, handles: Sequence[Any] | None = None, *, ncol: int | None = None,
                 **kwargs: Any) -> Any:
    """A framed legend centred below ``ax``'s x label, off the data; return it.

    ``ncol`` defaults to three columns (fewer with fewer entries). Constrained layout
    makes room for it.
    """
    from matplotlib.transforms import offset_copy

    if handles is None:
        handles, _ = ax.get_legend_handles_labels()
    n = len(handles)
    if ncol is None:  # as many columns as the longest label leaves room for, at most three
        longest = max((len(_plain(h.get_label())) for h in handles), default=0)
        ncol = max(1, min(n, 3 if longest <= 24 else 2 if longest <= 40 else 1))
    below = offset_copy(ax.transAxes, fig=ax.figure, y=-_below_offset_points(ax), units="points")
    return ax.legend(handles=list(handles), loc="upper center", bbox_to_anchor=(0.5, 0.0), bbox_transform=below,
                     ncol=ncol, borderaxespad=0.0, **kwargs)


def _plain(label: str) -> str:
    """A label roughly as long as it is drawn: maths markup dropped."""
    import re

    return re.sub(r"\\[A-Za-z]+|[${}_^]", "", label)


def legend_outside(ax: Any, handles: Sequence[Any] | None = None, **kwargs: Any) -> Any:
    """A framed legend to the right of ``ax``, top-aligned, off the data; return it."""
    if handles is None:
        handles, _ = ax.get_legend_handles_labels()
    return ax.legend(handles=list(handles), loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
                     **kwargs)


#: Where a label may go around its point, as (dx, dy) multiples of (text width,
#: text height) plus a gap: above-right, below-right, above-left, below-left, above,
#: below, right, left; then twice as far.
_CANDIDATES = ((0.0, 0.1), (0.0, -1.1), (-1.0, 0.1), (-1.0, -1.1), (-0.5, 0.45), (-0.5, -1.45),
               (0.0, -0.5), (-1.0, -0.5))


def place_labels(ax: Any, x: Sequence[float], y: Sequence[float], texts: Sequence[str],
                 colours: Sequence[str] | str = "k", *, yerr: Sequence[float] | None = None,
                 lines: Sequence[tuple[Sequence[float], Sequence[float]]] = (),
                 fontsize: float = 7.0, gap: float = 4.0) -> list[Any]:
    """Label points so that no label overlaps another, a point, an error bar or a line.

    Each label takes, in turn, the first of eight places around its point
    (above-right, below-right, above-left, below-left, above, below, right, left; then
    twice as far) with the least overlap with the labels already placed, every point
    (a marker-sized box), the vertical error bars ``y +- yerr``, the ``lines`` drawn
    through the points and the outside of the axes -- a greedy version of what
    ``adjustText`` does, measured with the renderer after the layout is done.

    Parameters
    ----------
    ax : Axes
        Axes holding the points (their transform is read after a layout pass).
    x, y : sequence of float
        Data coordinates of the points; every label's anchor.
    texts : sequence of str
        One label per point.
    colours : str or sequence of str
        Text colour (one or one per point).
    yerr : sequence of float, optional
        Half-length of each point's vertical error bar, data units (NaN: none).
    lines : sequence of (x, y)
        Polylines (data coordinates) the labels should not cover.
    fontsize : float
        Label size, points.
    gap : float
        Distance from the point to its label, points.

    Returns
    -------
    list of Annotation
    """
    fig = ax.figure
    xs = np.asarray(x, dtype=float)
    ys = np.asarray(y, dtype=float)
    n = len(texts)
    cols = [colours] * n if isinstance(colours, str) else list(colours)
    errs = np.full(n, np.nan) if yerr is None else np.asarray(yerr, dtype=float)
    if n == 0:
        return []
    fig.draw_without_rendering()  # the layout, so that the transforms are final
    renderer = fig.canvas.get_renderer()
    px = fig.dpi / 72.0  # pixels per point
    anchor = ax.transData.transform(np.column_stack([xs, ys]))
    ok = np.all(np.isfinite(anchor), axis=1)
    frame = ax.get_window_extent(renderer)
    half = 4.0 * px  # half a marker
    obstacles: list[tuple[float, float, float, float]] = [
        (ax_ - half, ay - half, ax_ + half, ay + half) for (ax_, ay), good in zip(anchor, ok) if good]
    for xi, yi, e in zip(xs, ys, errs):
        if np.isfinite(e) and e > 0:
            (bx, b0), (_, b1) = ax.transData.transform([(xi, yi - e), (xi, yi + e)])
            if np.all(np.isfinite([bx, b0, b1])):
                obstacles.append((bx - 1.5 * px, min(b0, b1), bx + 1.5 * px, max(b0, b1)))
    for lx, ly in lines:
        pts = ax.transData.transform(np.column_stack([np.asarray(lx, dtype=float), np.asarray(ly, dtype=float)]))
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        for a, b in zip(pts[:-1], pts[1:]):  # a segment as small boxes every 3 points
            steps = max(1, int(np.hypot(*(b - a)) / (3.0 * px)))
            for t in np.linspace(0.0, 1.0, steps + 1):
                qx, qy = a + t * (b - a)
                obstacles.append((qx - 1.0 * px, qy - 1.0 * px, qx + 1.0 * px, qy + 1.0 * px))
    placed: list[tuple[float, float, float, float]] = []
    out = []
    probe = ax.text(0, 0, "", fontsize=fontsize)
    for i, text in enumerate(texts):
        if not ok[i]:
            continue
        probe.set_text(text)
        bb = probe.get_window_extent(renderer)
        w, h = bb.width, bb.height
        best: tuple[float, float] | None = None
        best_cost = np.inf
        for scale in (1.0, 2.2):
            for fx, fy in _CANDIDATES:
                g = gap * px * scale
                dx = fx * w + (g if fx == 0.0 else -g if fx == -1.0 else 0.0)
                dy = fy * h + (g if fy > 0.0 else -g if fy < -1.0 else 0.0)
                x0, y0 = anchor[i, 0] + dx, anchor[i, 1] + dy
                box = (x0, y0, x0 + w, y0 + h)
                cost = sum(_overlap(box, o) for o in placed) * 4.0 + sum(_overlap(box, o) for o in obstacles)
                cost += w * h - _overlap(box, (frame.x0, frame.y0, frame.x1, frame.y1))  # outside the axes
                cost += 1e-3 * (abs(dx) + abs(dy))  # nearer is better among equals
                if cost < best_cost - 1e-9:
                    best_cost, best = cost, (dx, dy)
            if best_cost < 1.0:
                break
        assert best is not None
        dx, dy = best
        placed.append((anchor[i, 0] + dx, anchor[i, 1] + dy, anchor[i, 0] + dx + w, anchor[i, 1] + dy + h))
        ann = ax.annotate(text, (xs[i], ys[i]), xytext=(dx / px, dy / px), textcoords="offset points",
                          ha="left", va="bottom", fontsize=fontsize, color=cols[i], annotation_clip=False)
        ann.set_in_layout(False)
        out.append(ann)
    probe.remove()
    return out


def _overlap(a: tuple[float, float, float, float], b: tuple[float, float, float, float]) -> float:
    """Area shared by two boxes ``(x0, y0, x1, y1)``."""
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    return w * h if w > 0 and h > 0 else 0.0
