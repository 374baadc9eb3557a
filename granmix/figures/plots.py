"""Figures of physics brief §6: equilibrium map, offset maps and streamwise profiles.

Every function takes an optional Matplotlib ``ax`` and returns the Axes it drew on;
Matplotlib is imported only inside the functions, and every figure is drawn in the
shared style (:mod:`granmix.figures.style`: colour-blind-safe colours, maths labels,
legends below the axes, hatching where the model extrapolates). The same functions
draw model predictions and DEM measurements:

* :func:`equilibrium_map` -- iso-``c_l,eq`` curves in the (``R_rho``, ``R_d``) plane
  with the two uni-directional regions shaded (or, without a coefficient set, the
  empty plane saying so);
* :func:`offset_map` -- ``xbar_l - 0.5`` as colour contours, from a model grid (2-D
  arrays, interpolated smoothly, hatched outside the set's calibrated range) or from
  scattered DEM points (1-D arrays, linearly interpolated on a Delaunay triangulation
  in (``ln R_rho``, ``R_d``)), with symbols by class and the model's
  ``c_l,eq = c_l`` curve when a coefficient set is given;
* :func:`concentration_profiles` -- ``c_l,p`` against ``x/L`` per case with error
  bars, and each centroid with its error bar in a strip above;
  :func:`case_profiles` draws it from analysed case directories;
* :func:`save_figure` -- PNG or PDF by suffix, written atomically.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from granmix.core.constants import CLASS_Z, MIXED_BAND
from granmix.core.errors import ConfigError
from granmix.core.io import make_dirs, write_bytes_atomic
from granmix.figures.style import (DIVERGING_CMAP, GREY, HATCH, LABELS, RISE_FILL, SINK_FILL, colour,
                                   figure_style, legend_below, marker, new_figure, styled)

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

    from granmix.model.coefficients import CoefficientSet

#: Marker of each class kind (:data:`granmix.core.classify.KINDS`).
_MARKERS = {"rising": "^", "mixed": "o", "sinking": "v", "undecided": "D", "undefined": "x"}
_LABEL_RRHO = LABELS["R_rho"]
_LABEL_RD = LABELS["R_d"]
#: Points per axis a model grid is interpolated onto before it is contoured.
SMOOTH_POINTS = 201
#: Colours of the lines bounding the uni-directional regions (from ``RdBu``).
_RISE_LINE = "#b2182b"
_SINK_LINE = "#2166ac"


def _log_ratio_axis(ax: Axes, lo: float, hi: float) -> None:
    """Log-scaled R_rho axis over ``[lo, hi]`` with plain-number tick labels.

    Within a decade the 1-2-5 ticks would leave one or two labels (1 and 2 on 1 to 4),
    so a narrower axis also labels 1.5, 3, 4, 6 and 8 of each decade.
    """
    from matplotlib.ticker import FuncFormatter, LogLocator

    ax.set_xscale("log")
    ax.set_xlim(lo, hi)
    subs = (1.0, 2.0, 5.0) if hi / lo >= 10.0 else (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0)
    ax.xaxis.set_major_locator(LogLocator(base=10.0, subs=subs))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    ax.xaxis.set_minor_formatter(FuncFormatter(lambda v, _pos: ""))


def _axes(ax: Axes | None, figsize: tuple[float, float] = (6.0, 5.2)) -> Axes:
    if ax is not None:
        return ax
    _, ax = new_figure(figsize=figsize)
    return ax


def _plane(
    coefficients: CoefficientSet | None,
    R_rho_range: tuple[float, float] | None,
    R_d_range: tuple[float, float] | None,
) -> tuple[tuple[float, float], tuple[float, float]]:
    rr, rd = R_rho_range, R_d_range
    if coefficients is not None:
        v = coefficients.validity
        if rr is None and np.all(np.isfinite(v.R_rho)) and v.R_rho[0] > 0:
            rr = v.R_rho
        if rd is None and np.all(np.isfinite(v.R_d)):
            rd = v.R_d
    return (rr or (0.1, 10.0)), (rd or (1.0, 3.0))


def _drawn(contours: Any) -> bool:
    """Whether a contour set drew any line."""
    return any(len(path.vertices) > 1 for path in contours.get_paths())


def _crosses(values: np.ndarray, level: float) -> bool:
    """Whether ``values`` take values on both sides of ``level`` (a contour there shows)."""
    finite = values[np.isfinite(values)]
    return bool(finite.size) and float(finite.min()) < level < float(finite.max())


@styled
def equilibrium_map(
    coefficients: CoefficientSet | None,
    ax: Axes | None = None,
    R_rho_range: tuple[float, float] | None = None,
    R_d_range: tuple[float, float] | None = None,
    levels: Sequence[float] = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9),
    n: int = 241,
    dem_crossings: Any = None,
) -> Axes:
    """Draw the equilibrium map: iso-``c_l,eq`` curves, uni-directional regions shaded.

    The legend, below the axes, lists only what the plane shows; beyond the set's
    calibrated mass ratio ``R_rho R_d^3`` the plane is hatched.

    Parameters
    ----------
    coefficients : CoefficientSet or None
        Source of ``C_1`` and ``C_2``; ``None`` draws the empty plane saying that no
        coefficient set is configured.
    ax : Axes, optional
        Where to draw; a new figure when omitted.
    R_rho_range, R_d_range : (float, float), optional
        Plane to draw (default: the set's validity range).
    levels : sequence of float
        ``c_l,eq`` values of the iso-curves, in ``(0, 1)``.
    n : int
        Evaluation points per axis.
    dem_crossings : pandas.DataFrame, optional
        DEM crossings (``crossings.csv`` of ``granmix validate``) to mark on the map
        (:func:`granmix.figures.validation.draw_dem_crossings`): where the model predicts
        the DEM, each lies on the ``c_l,eq`` curve of its feed.

    Returns
    -------
    Axes
    """
    import warnings

    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from granmix.core.errors import ValidityRangeWarning
    from granmix.model.segregation import classify_pair, equilibrium_ratio

    ax = _axes(ax)
    rr_rng, rd_rng = _plane(coefficients, R_rho_range, R_d_range)
    _log_ratio_axis(ax, *rr_rng)
    ax.set_ylim(*rd_rng)
    ax.set_xlabel(_LABEL_RRHO)
    ax.set_ylabel(_LABEL_RD)
    if coefficients is None:
        ax.set_title(r"equilibrium concentration $c_{l,eq}$")
        ax.text(0.5, 0.5, "no coefficient set configured:\nset `coefficients:` in the grid file to draw the map",
                transform=ax.transAxes, ha="center", va="center", color=GREY)
        legend_below(ax, [Line2D([], [], color="none", label="no coefficient set configured")])
        return ax
    RR, RD = np.meshgrid(np.geomspace(*rr_rng, n), np.linspace(*rd_rng, n))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityRangeWarning)
        ratio = equilibrium_ratio(RD, RR, coefficients, warn=False)
        pair = classify_pair(RD, RR, coefficients, warn=False)
        C1, C2 = coefficients.evaluate(RD, RR, warn=False)
    ceq = np.where(pair == "bidirectional", ratio, np.nan)
    rising = pair == "rising"
    sinking = pair == "sinking"
    handles: list[Any] = []
    shown = [lv for lv in levels if _crosses(ceq, float(lv))]
    if shown:
        cs = ax.contour(RR, RD, ceq, levels=shown, colors="k", linewidths=0.9)
        ax.clabel(cs, fmt="%.1f", fontsize=8)
        if _drawn(cs):
            handles.append(Line2D([], [], color="k", lw=0.9, label=r"iso-$c_{l,eq}$"))
    # boundaries of the uni-directional regions: c_eq = 0 (C_1 = 0) and c_eq = 1 (C_1 + C_2 = 0)
    if _crosses(C1, 0.0) and _drawn(ax.contour(RR, RD, C1, levels=[0.0], colors=_RISE_LINE, linewidths=1.6)):
        handles.append(Line2D([], [], color=_RISE_LINE, lw=1.6, label=r"$c_{l,eq} = 0$"))
    if _crosses(C1 + C2, 0.0) and _drawn(ax.contour(RR, RD, C1 + C2, levels=[0.0], colors=_SINK_LINE,
                                                   linewidths=1.6, linestyles="--")):
        handles.append(Line2D([], [], color=_SINK_LINE, lw=1.6, ls="--", label=r"$c_{l,eq} = 1$"))
    if np.any(rising):
        ax.contourf(RR, RD, rising.astype(float), levels=[0.5, 1.5], colors=[RISE_FILL], alpha=0.55)
        handles.append(Patch(facecolor=RISE_FILL, alpha=0.55, label="large always rise"))
    if np.any(sinking):
        ax.contourf(RR, RD, sinking.astype(float), levels=[0.5, 1.5], colors=[SINK_FILL], alpha=0.55)
        handles.append(Patch(facecolor=SINK_FILL, alpha=0.55, label="large always sink"))
    cap = coefficients.validity.mass_ratio
    mass = RR * RD**3
    if np.isfinite(cap) and np.any(mass > cap):
        # The set's calibrated region stops at a mass ratio R_rho R_d^3: hatch beyond it.
        ax.contourf(RR, RD, (mass > cap).astype(float), levels=[0.5, 1.5], colors="none", hatches=[HATCH])
        ax.contour(RR, RD, mass, levels=[cap], colors=GREY, linewidths=0.9, linestyles=":")
        handles.append(Patch(facecolor="none", edgecolor=GREY, hatch=HATCH,
                             label=rf"not calibrated ($R_\rho R_d^3 > {cap:g}$)"))
    if dem_crossings is not None and len(dem_crossings):
        from granmix.figures.validation import draw_dem_crossings

        handles += draw_dem_crossings(ax, dem_crossings)
    ax.set_title(rf"equilibrium concentration $c_{{l,eq}}$ ({coefficients.name})")
    legend_below(ax, handles)
    return ax


def _class_kinds(offset: np.ndarray, se: np.ndarray | None, classes: Any, band: float) -> np.ndarray:
    """The kind (rising, mixed, sinking, undecided, undefined) of every point's class."""
    from granmix.core.classify import class_kind, classify_offset

    if classes is None:
        errs = np.zeros_like(offset) if se is None else np.asarray(se, dtype=float)
        classes = [classify_offset(float(o), float(e), band=band) for o, e in zip(offset, errs)]
    return np.array([class_kind(str(c)) for c in classes])


@styled
def offset_map(
    R_rho: np.ndarray,
    R_d: np.ndarray,
    offset: np.ndarray,
    classes: Sequence[str] | np.ndarray | None = None,
    coefficients: CoefficientSet | None = None,
    c_feed: float | None = None,
    ax: Axes | None = None,
    vmax: float | None = None,
    title: str | None = None,
    band: float = MIXED_BAND,
    uncertainty: np.ndarray | None = None,
) -> Axes:
    """Draw ``xbar_l - 0.5`` as colour contours in the (``R_rho``, ``R_d``) plane.

    Parameters
    ----------
    R_rho, R_d : ndarray
        Either 2-D arrays of a model grid (same shape as ``offset``), or 1-D arrays of
        scattered points (DEM cases), which are interpolated linearly on a Delaunay
        triangulation in (``ln R_rho``, ``R_d``) and drawn as symbols. A rectilinear
        model grid without NaN (``numpy.meshgrid`` of the ratios) is interpolated
        with a bicubic spline in (``ln R_rho``, ``R_d``) onto :data:`SMOOTH_POINTS`
        per axis, so that a coarse grid gives smooth contours; with ``coefficients``
        the grid's points outside the set's calibrated range (ratios, mass ratio,
        ``c_feed``) are hatched as extrapolated.
    offset : ndarray
        ``xbar_l - 0.5`` at each point (dimensionless); NaN points are left out.
    classes : sequence of str, optional
        Class label per scattered point (:func:`granmix.core.classify.classify_offset`;
        default: from ``offset``, ``uncertainty`` and ``band``).
    coefficients : CoefficientSet, optional
        When given with ``c_feed``, the model's ``c_l,eq = c_feed`` curve is drawn
        (dotted where it leaves the calibrated range); when omitted the legend says
        "no coefficient set configured".
    c_feed : float, optional
        Feed concentration of the map.
    ax : Axes, optional
        Where to draw.
    vmax : float, optional
        Colour scale limit (symmetric about 0; default the largest ``|offset|``).
    title : str, optional
        Axes title.
    band : float
        Half-width of the mixed band, dimensionless.
    uncertainty : ndarray, optional
        Standard error of each offset, for the default classes (none: exact values).

    Returns
    -------
    Axes
    """
    from matplotlib.colors import TwoSlopeNorm

    rr = np.asarray(R_rho, dtype=float)
    rd = np.asarray(R_d, dtype=float)
    off = np.asarray(offset, dtype=float)
    if not (rr.shape == rd.shape == off.shape) or rr.ndim not in (1, 2):
        raise ConfigError(
            f"offset_map: R_rho, R_d and offset must be equal-shape 1-D (points) or 2-D (grid) arrays; "
            f"got {rr.shape}, {rd.shape}, {off.shape}"
        )
    ax = _axes(ax)
    finite = np.isfinite(off)
    if not np.any(finite):
        raise ConfigError("offset_map: no finite offset to draw")
    lim = _colour_limit(off, vmax, band)
    colours = _Colours(norm=TwoSlopeNorm(vmin=-lim, vcenter=0.0, vmax=lim), levels=np.linspace(-lim, lim, 21))
    handles: list[Any] = []
    if rr.ndim == 2:
        mappable, x_rng, y_rng = _draw_grid(ax, rr, rd, off, finite, colours, band, handles)
        if coefficients is not None:
            _hatch_extrapolated(ax, coefficients, c_feed, x_rng, y_rng, handles)
    else:
        se = None if uncertainty is None else np.asarray(uncertainty, dtype=float).ravel()
        kinds = _class_kinds(off, se, classes, band)
        if kinds.shape != off.shape:
            raise ConfigError(f"offset_map: classes must have one entry per point ({off.shape}); got {kinds.shape}")
        mappable, x_rng, y_rng = _draw_points(ax, rr[finite], rd[finite], off[finite], kinds[finite], colours, handles)
    if coefficients is not None and c_feed is not None:
        _draw_equilibrium_curve(ax, coefficients, float(c_feed), x_rng, y_rng, handles)
    elif coefficients is None:
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], color="none", label="no coefficient set configured"))
    _log_ratio_axis(ax, *x_rng)
    ax.set_ylim(*y_rng)
    ax.set_xlabel(_LABEL_RRHO)
    ax.set_ylabel(_LABEL_RD)
    if title is not None:
        ax.set_title(title)
    if mappable is not None:
        _offset_colorbar(ax, mappable, lim)
    legend_below(ax, handles)
    return ax


@dataclass(frozen=True)
class _Colours:
    """The diverging colour scale of an offset map: ``norm`` about 0 and the contour ``levels``."""

    norm: Any
    levels: np.ndarray
    cmap: str = DIVERGING_CMAP


def _colour_limit(off: np.ndarray, vmax: float | None, band: float) -> float:
    """Colour-scale limit: ``vmax``, or the largest ``|offset|`` (at least twice the band)
    rounded up to a tidy colour-bar value."""
    lim = float(vmax) if vmax is not None else max(float(np.nanmax(np.abs(off))), 2.0 * band)
    if vmax is None:  # round up to a tidy colour-bar limit
        step = 0.05 if lim > 0.1 else 0.01
        lim = float(np.ceil(lim / step - 1e-9) * step)
    return lim


def smooth_grid(rr: np.ndarray, rd: np.ndarray, off: np.ndarray,
                points: int = SMOOTH_POINTS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A model grid interpolated by a bicubic spline in (``ln R_rho``, ``R_d``).

    Parameters
    ----------
    rr, rd, off : (M, N) ndarray
        ``numpy.meshgrid(R_rho_values, R_d_values)`` and the offset on it.
    points : int
        Points per axis of the interpolated grid.

    Returns
    -------
    (RR, RD, OFF) : (points, points) ndarrays
        The finer grid; the input unchanged when it is not rectilinear, has NaN, or is
        already at least ``points`` per axis (the spline is of degree ``min(3, n - 1)``
        along an axis of ``n`` points).
    """
    from scipy.interpolate import RectBivariateSpline

    rho, d = rr[0, :], rd[:, 0]
    rectilinear = (np.allclose(rr, rho[None, :]) and np.allclose(rd, d[:, None]) and np.all(rho > 0)
                   and np.all(np.diff(rho) > 0) and np.all(np.diff(d) > 0))
    if not rectilinear or not np.all(np.isfinite(off)) or min(off.shape) >= points:
        return rr, rd, off
    spline = RectBivariateSpline(d, np.log(rho), off, kx=min(3, d.size - 1), ky=min(3, rho.size - 1))
    d_f = np.linspace(d[0], d[-1], points)
    rho_f = np.geomspace(rho[0], rho[-1], points)
    RR, RD = np.meshgrid(rho_f, d_f)
    return RR, RD, spline(d_f, np.log(rho_f))


def _draw_grid(ax: Axes, rr: np.ndarray, rd: np.ndarray, off: np.ndarray, finite: np.ndarray,
               colours: _Colours, band: float,
               handles: list[Any]) -> tuple[Any, tuple[float, float], tuple[float, float]]:
    """Filled contours of a model grid (smoothed) and the mixed band; the mappable and the plane drawn."""
    from matplotlib.lines import Line2D

    RR, RD, OFF = smooth_grid(rr, rd, np.where(finite, off, np.nan))
    mappable = ax.contourf(RR, RD, OFF, levels=colours.levels, cmap=colours.cmap, norm=colours.norm, extend="both")
    if (_crosses(OFF, -band) or _crosses(OFF, band)) and _drawn(
            ax.contour(RR, RD, OFF, levels=[-band, band], colors=GREY, linewidths=0.8, linestyles="--")):
        handles.append(Line2D([], [], color=GREY, lw=0.8, ls="--", label=rf"$|\bar{{x}}_l - 0.5| = {band:g}$"))
    x_rng = (float(np.nanmin(rr)), float(np.nanmax(rr)))
    y_rng = (float(np.nanmin(rd)), float(np.nanmax(rd)))
    return mappable, x_rng, y_rng


def _hatch_extrapolated(ax: Axes, coefficients: CoefficientSet, c_feed: float | None, x_rng: tuple[float, float],
                        y_rng: tuple[float, float], handles: list[Any]) -> None:
    """Hatch the part of a predicted map outside the set's calibrated range."""
    from matplotlib.patches import Patch

    RR, RD = np.meshgrid(np.geomspace(*x_rng, SMOOTH_POINTS), np.linspace(*y_rng, SMOOTH_POINTS))
    outside = ~coefficients.validity.contains(RD, RR, None if c_feed is None else np.full(RR.shape, c_feed))
    if not np.any(outside):
        return
    ax.contourf(RR, RD, outside.astype(float), levels=[0.5, 1.5], colors="none", hatches=[HATCH])
    if not np.all(outside):
        ax.contour(RR, RD, outside.astype(float), levels=[0.5], colors=GREY, linewidths=0.9, linestyles=":")
    handles.append(Patch(facecolor="none", edgecolor=GREY, hatch=HATCH,
                         label=f"extrapolated: outside {coefficients.name}'s calibration"))


def _draw_points(ax: Axes, x: np.ndarray, y: np.ndarray, z: np.ndarray, kinds: np.ndarray, colours: _Colours,
                 handles: list[Any]) -> tuple[Any, tuple[float, float], tuple[float, float]]:
    """Scattered points (finite offsets only): interpolated contours when at least three
    of them span a plane (not one row of a single size ratio, not one line), symbols by
    class kind; the mappable and the plane drawn."""
    import matplotlib.tri as mtri
    from matplotlib.lines import Line2D

    # leave a margin so that symbols on the edge of the sampled region show whole
    lx = np.log(x)
    pad_x = 0.06 * max(float(lx.max() - lx.min()), 0.1)
    pad_y = 0.06 * max(float(y.max() - y.min()), 0.05)
    x_rng = (float(np.exp(lx.min() - pad_x)), float(np.exp(lx.max() + pad_x)))
    y_rng = (float(y.min() - pad_y), float(y.max() + pad_y))
    mappable: Any = None
    if x.size >= 3 and np.linalg.matrix_rank(np.column_stack([np.log(x), y, np.ones_like(y)]), tol=1e-9) == 3:
        base = mtri.Triangulation(np.log(x), y)
        tri = mtri.Triangulation(x, y, triangles=base.triangles)
        mappable = ax.tricontourf(tri, z, levels=colours.levels, cmap=colours.cmap, norm=colours.norm, extend="both")
    for name, mark in _MARKERS.items():
        sel = kinds == name
        if np.any(sel):
            sc = ax.scatter(x[sel], y[sel], c=z[sel], cmap=colours.cmap, norm=colours.norm, marker=mark, s=46,
                            edgecolors="k", linewidths=0.7, zorder=3)
            if mappable is None:
                mappable = sc
            handles.append(Line2D([], [], marker=mark, ls="", mfc="w", mec="k", label=name))
    return mappable, x_rng, y_rng


def _draw_equilibrium_curve(ax: Axes, coefficients: CoefficientSet, c_feed: float, x_rng: tuple[float, float],
                            y_rng: tuple[float, float], handles: list[Any]) -> None:
    """The model's ``c_l,eq = c_feed`` curve (``C_1 + C_2 c_feed = 0``) over the plane drawn:
    solid inside the set's calibrated range, dotted where it extrapolates."""
    import warnings

    from matplotlib.lines import Line2D

    from granmix.core.errors import ValidityRangeWarning

    RR, RD = np.meshgrid(np.geomspace(*x_rng, 200), np.linspace(*y_rng, 200))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityRangeWarning)
        C1, C2 = coefficients.evaluate(RD, RR, warn=False)
    f = C1 + C2 * c_feed
    if not _crosses(f, 0.0):
        handles.append(Line2D([], [], color="none",
                              label=rf"model $c_{{l,eq}} = {c_feed:g}$: not in this plane ({coefficients.name})"))
        return
    inside = coefficients.validity.contains(RD, RR, np.full(RR.shape, c_feed))
    label = rf"model $c_{{l,eq}} = {c_feed:g}$ ({coefficients.name})"
    if np.any(inside) and _drawn(ax.contour(RR, RD, np.where(inside, f, np.nan), levels=[0.0], colors="k",
                                            linewidths=1.8)):
        handles.append(Line2D([], [], color="k", lw=1.8, label=label))
        label = "model curve, extrapolated"
    if np.any(~inside) and _drawn(ax.contour(RR, RD, np.where(inside, np.nan, f), levels=[0.0], colors="k",
                                             linewidths=1.4, linestyles=":")):
        handles.append(Line2D([], [], color="k", lw=1.4, ls=":", label=label))


def _offset_colorbar(ax: Axes, mappable: Any, lim: float) -> None:
    """The offset colour bar, ticks only inside ``[-lim, lim]``."""
    from matplotlib.ticker import MaxNLocator

    # Ticks only inside [-lim, lim]: one beyond it would sit on the extension arrow.
    ticks = [t for t in MaxNLocator(9, symmetric=True).tick_values(-lim, lim) if abs(t) <= lim * (1 + 1e-9)]
    cb = ax.figure.colorbar(mappable, ax=ax, ticks=ticks)
    cb.set_label(LABELS["offset"] + " (+: large rise to the end wall)")


def bin_errors(table: Any) -> np.ndarray | None:
    """Standard error of each bin's ``c_l``, or ``None`` when the table cannot give one.

    A column ``c_l_se`` is taken as it is; otherwise, from the particle counts
    ``n_large`` and ``n_small`` of ``profile.csv``, the counting error
    ``c (1 - c) sqrt(1/n_l + 1/n_s)`` (a binomial count of large among the bin's
    particles carried to the volume fraction). Particles deposit in avalanches, so the
    counting error is a lower bound. NaN where a bin lacks either species.
    """
    try:
        if "c_l_se" in table:
            return np.asarray(table["c_l_se"], dtype=float)
        if "n_large" in table and "n_small" in table:
            c = np.asarray(table["c_l"], dtype=float)
            n_l = np.asarray(table["n_large"], dtype=float)
            n_s = np.asarray(table["n_small"], dtype=float)
            with np.errstate(divide="ignore", invalid="ignore"):
                se = c * (1.0 - c) * np.sqrt(1.0 / n_l + 1.0 / n_s)
            return np.where((n_l > 0) & (n_s > 0), se, np.nan)
    except TypeError:
        return None
    return None


@styled
def concentration_profiles(
    tables: Mapping[str, Any],
    ax: Axes | None = None,
    title: str | None = None,
    centroids: Mapping[str, tuple[float, float]] | None = None,
    sigmas: float = CLASS_Z,
) -> Axes:
    """Draw streamwise deposit profiles ``c_l,p`` against ``x/L``, one line per case.

    Each case has its own colour and marker (:mod:`granmix.figures.style`), its bins
    ``sigmas``-standard-error bars (:func:`bin_errors`), and its centroid with its
    error bar in a strip above the axes, one row per case, so that neither the
    centroids nor the title sit on each other or on the profiles.

    Parameters
    ----------
    tables : mapping of str to table
        Case label -> a table (``pandas.DataFrame`` or mapping of arrays) with columns
        ``"x_over_L"`` (bin centres divided by the heap length) and ``"c_l"`` (deposited
        large-particle volume concentration per bin); optionally ``"c_l_se"`` or the
        counts ``"n_large"`` and ``"n_small"`` of ``profile.csv`` for the error bars.
    ax : Axes, optional
        Where to draw.
    title : str, optional
        Title, above the centroid strip.
    centroids : mapping of str to (float, float), optional
        Case label -> the measured ``(xbar_l, se)`` (``metrics.json``); a case without
        one has its centroid ``xbar_l = sum(x c) / sum(c)`` from the bins, without an
        error bar.
    sigmas : float
        Length of the error bars in standard errors.

    Returns
    -------
    Axes
        The profiles' Axes (the centroid strip is a second Axes above it in a new
        figure, an inset Axes above a given ``ax``).
    """
    from matplotlib.lines import Line2D

    if not tables:
        raise ConfigError("concentration_profiles: no table given")
    rows = []
    for label, table in tables.items():
        try:
            x = np.asarray(table["x_over_L"], dtype=float)
            c = np.asarray(table["c_l"], dtype=float)
        except (KeyError, IndexError) as err:
            raise ConfigError(f"concentration_profiles: table {label!r} needs columns 'x_over_L' and 'c_l'") from err
        if x.shape != c.shape or x.ndim != 1:
            raise ConfigError(f"concentration_profiles: table {label!r}: x_over_L and c_l must be equal-length 1-D")
        rows.append((label, x, c, bin_errors(table)))
    n = len(rows)
    strip_height = min(0.35, 0.045 * n + 0.06)  # of the profiles' height
    if ax is None:
        _, (strip, ax) = new_figure(2, 1, figsize=(6.4, 5.0 + 0.12 * n), sharex=True,
                                    gridspec_kw={"height_ratios": [strip_height, 1.0]})
    else:  # above the caller's axes: the caller leaves room for it
        strip = ax.inset_axes((0.0, 1.03, 1.0, strip_height), sharex=ax)
    widths = [float(np.nanmedian(np.diff(x))) if x.size > 1 else 0.05 for _, x, _, _ in rows]
    dodge = 0.25 * min(widths) / max(n - 1, 1)  # bars of neighbouring cases side by side within a bin
    have_bars = False
    for k, (label, x, c, se) in enumerate(rows):
        col, mk = colour(k), marker(k)
        shift = (k - 0.5 * (n - 1)) * dodge
        yerr = None if se is None else sigmas * se
        have_bars = have_bars or (yerr is not None and bool(np.any(np.isfinite(yerr))))
        bars = ax.errorbar(x + shift, c, yerr=yerr, color=col, marker=mk, ms=4, lw=1.3, elinewidth=0.6, capsize=0,
                           label=label)
        for b in bars.lines[2]:  # the bars lighter than the profile they belong to
            b.set_alpha(0.45)
        given = (centroids or {}).get(label)
        if given is not None:
            xbar, xse = float(given[0]), float(given[1])
        else:
            total = np.nansum(c)
            xbar, xse = (float(np.nansum(x * c) / total), float("nan")) if total > 0 else (float("nan"), float("nan"))
        if np.isfinite(xbar):
            strip.errorbar([xbar], [n - 1 - k], xerr=[sigmas * xse] if np.isfinite(xse) else None, color=col,
                           marker=mk, ms=5, lw=0, elinewidth=1.0, capsize=2.0)
    for a in (ax, strip):
        a.axvline(0.5, color=GREY, lw=0.7, ls=":")
    ax.set_xlim(0.0, 1.0)
    ax.set_ylim(0.0, _profile_top(rows, sigmas))
    ax.set_xlabel(LABELS["x_over_L"])
    ax.set_ylabel(LABELS["c_lp"])
    strip.set_ylim(-0.7, n - 0.3)
    strip.set_yticks([])
    strip.tick_params(axis="x", labelbottom=False)
    strip.set_ylabel(r"$\bar{x}_l$", rotation=0, ha="right", va="center")
    if title is not None:
        strip.set_title(title)
    handles, _ = ax.get_legend_handles_labels()
    note = (rf"bars: {sigmas:g} se (bins: counting, a lower bound; $\bar{{x}}_l$: jackknife)" if have_bars
            else rf"$\bar{{x}}_l$ bars: {sigmas:g} se (jackknife)")
    handles.append(Line2D([], [], color="none", label=note))
    handles.append(Line2D([], [], color=GREY, lw=0.7, ls=":", label=r"$x/L = 0.5$ (mixed)"))
    legend_below(ax, handles, ncol=2 if n > 2 else 1)
    return ax


def _profile_top(rows: Sequence[tuple[str, np.ndarray, np.ndarray, np.ndarray | None]], sigmas: float) -> float:
    """Top of the concentration axis: the highest bar or bin, rounded up to a tenth, at most 1."""
    tops = [np.nanmax(np.where(np.isfinite(se), c + sigmas * se, c)) if se is not None else np.nanmax(c)
            for _, _, c, se in rows if np.any(np.isfinite(c))]
    high = max((float(t) for t in tops if np.isfinite(t)), default=1.0)
    return float(min(1.0, max(0.2, np.ceil(10.0 * high * 1.05) / 10.0)))


def case_profiles(case_dirs: Sequence[str | Path], ax: Axes | None = None, title: str | None = None) -> Axes:
    """Draw :func:`concentration_profiles` of analysed case directories.

    Reads each directory's ``case.json`` (the label, ``R_d`` and ``R_rho``),
    ``profile.csv`` (the bins and their counts) and ``metrics.json`` (the measured
    centroid ``xbar_l`` and its jackknife error ``xbar_l_se``).

    Parameters
    ----------
    case_dirs : sequence of path
        Case directories written by ``granmix case`` and analysed.
    ax : Axes, optional
        Where to draw.
    title : str, optional
        Title (default: the feeds of the cases).

    Returns
    -------
    Axes
    """
    import pandas as pd

    from granmix.grids.cases import read_case
    from granmix.runs.rundir import read_metrics

    tables: dict[str, Any] = {}
    centroids: dict[str, tuple[float, float]] = {}
    feeds = set()
    for d in case_dirs:
        p = read_case(d)["params"]
        feeds.add(float(p["feed.c_l"]))
        label = rf"$R_d = {p['species.R_d']:g}$, $R_\rho = {p['species.R_rho']:g}$"
        path = Path(d) / "profile.csv"
        try:
            tables[label] = pd.read_csv(path)
        except FileNotFoundError as err:
            raise ConfigError(f"{path}: no such file; run `granmix analyse {d}` first") from err
        m = read_metrics(d, missing_ok=True)
        xbar, se = m.get("xbar_l"), m.get("xbar_l_se")
        if isinstance(xbar, (int, float)) and isinstance(se, (int, float)):
            centroids[label] = (float(xbar), float(se))
    if title is None:
        title = "deposit profiles, feed $c_l = " + ", ".join(f"{f:g}" for f in sorted(feeds)) + "$"
    return concentration_profiles(tables, ax=ax, title=title, centroids=centroids)


def save_figure(ax: Axes, path: str | Path, dpi: int = 150) -> Path:
    """Save the figure holding ``ax`` as PNG or PDF (by suffix), atomically.

    Parameters
    ----------
    ax : Axes
        Any Axes of the figure.
    path : str or Path
        Output file ending in ``.png`` or ``.pdf``.
    dpi : int
        Resolution of PNG output.

    Returns
    -------
    Path
    """
    p = Path(path)
    fmt = p.suffix.lower().lstrip(".")
    if fmt not in ("png", "pdf"):
        raise ConfigError(f"{p}: figure output must end in .png or .pdf; got {p.suffix or 'no suffix'!r}")
    make_dirs(p.parent)
    import io

    buf = io.BytesIO()
    fig: Any = ax.figure
    with figure_style():
        fig.savefig(buf, format=fmt, dpi=dpi)
    write_bytes_atomic(p, buf.getvalue())
    return p
