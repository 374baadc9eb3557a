"""Figures of physics brief §6: equilibrium map, offset maps and streamwise profiles.

Every function takes an optional Matplotlib ``ax`` and returns the Axes it drew on;
Matplotlib is imported only inside the functions.  The same functions draw model
predictions and DEM measurements:

* :func:`equilibrium_map` -- iso-``c_l,eq`` curves in the (``R_rho``, ``R_d``) plane
  with the two uni-directional regions shaded;
* :func:`offset_map` -- ``xbar_l - 0.5`` as colour contours, from a model grid (2-D
  arrays) or from scattered DEM points (1-D arrays, linearly interpolated on a
  Delaunay triangulation in (``ln R_rho``, ``R_d``)), with symbols by class and the
  model's ``c_l,eq = c_l`` curve when a coefficient set is given;
* :func:`concentration_profiles` -- ``c_l,p`` against ``x/L`` per case with the
  centroid marked;
* :func:`save_figure` -- PNG or PDF by suffix, written atomically.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from granmix.core.constants import MIXED_BAND
from granmix.core.errors import ConfigError
from granmix.core.io import make_dirs, write_bytes_atomic

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

    from granmix.model.coefficients import CoefficientSet

#: Marker of each class kind (:data:`granmix.core.classify.KINDS`).
_MARKERS = {"rising": "^", "mixed": "o", "sinking": "v", "undecided": "D", "undefined": "x"}
_LABEL_RRHO = r"density ratio $R_\rho = \rho_l/\rho_s$"
_LABEL_RD = r"size ratio $R_d = d_l/d_s$"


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


def _axes(ax: Axes | None) -> Axes:
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    _, ax = plt.subplots(figsize=(6.0, 4.6), layout="constrained")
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


def equilibrium_map(
    coefficients: CoefficientSet,
    ax: Axes | None = None,
    R_rho_range: tuple[float, float] | None = None,
    R_d_range: tuple[float, float] | None = None,
    levels: Sequence[float] = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9),
    n: int = 241,
) -> Axes:
    """Draw the equilibrium map: iso-``c_l,eq`` curves, uni-directional regions shaded.

    Parameters
    ----------
    coefficients : CoefficientSet
        Source of ``C_1`` and ``C_2``.
    ax : Axes, optional
        Where to draw; a new figure when omitted.
    R_rho_range, R_d_range : (float, float), optional
        Plane to draw (default: the set's validity range).
    levels : sequence of float
        ``c_l,eq`` values of the iso-curves, in ``(0, 1)``.
    n : int
        Evaluation points per axis.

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
    RR, RD = np.meshgrid(np.geomspace(*rr_rng, n), np.linspace(*rd_rng, n))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityRangeWarning)
        ratio = equilibrium_ratio(RD, RR, coefficients, warn=False)
        pair = classify_pair(RD, RR, coefficients, warn=False)
        C1, C2 = coefficients.evaluate(RD, RR, warn=False)
    ceq = np.where(pair == "bidirectional", ratio, np.nan)
    rising = (pair == "rising").astype(float)
    sinking = (pair == "sinking").astype(float)
    ax.contourf(RR, RD, rising, levels=[0.5, 1.5], colors=["#f4a582"], alpha=0.55)
    ax.contourf(RR, RD, sinking, levels=[0.5, 1.5], colors=["#92c5de"], alpha=0.55)
    cs = ax.contour(RR, RD, ceq, levels=list(levels), colors="k", linewidths=0.9)
    ax.clabel(cs, fmt="%.1f", fontsize=8)
    # boundaries of the uni-directional regions: c_eq = 0 (C_1 = 0) and c_eq = 1 (C_1 + C_2 = 0)
    ax.contour(RR, RD, C1, levels=[0.0], colors="#b2182b", linewidths=1.6)
    ax.contour(RR, RD, C1 + C2, levels=[0.0], colors="#2166ac", linewidths=1.6)
    _log_ratio_axis(ax, *rr_rng)
    ax.set_ylim(*rd_rng)
    ax.set_xlabel(_LABEL_RRHO)
    ax.set_ylabel(_LABEL_RD)
    ax.set_title(rf"equilibrium concentration $c_{{l,eq}}$ ({coefficients.name})", fontsize=10)
    handles = [
        Line2D([], [], color="k", lw=0.9, label=r"iso-$c_{l,eq}$"),
        Line2D([], [], color="#b2182b", lw=1.6, label=r"$c_{l,eq} = 0$"),
        Line2D([], [], color="#2166ac", lw=1.6, label=r"$c_{l,eq} = 1$"),
        Patch(facecolor="#f4a582", alpha=0.55, label="large always rise"),
        Patch(facecolor="#92c5de", alpha=0.55, label="large always sink"),
    ]
    cap = coefficients.validity.mass_ratio
    mass = RR * RD**3
    if np.isfinite(cap) and np.any(mass > cap):
        # The set's calibrated region stops at a mass ratio R_rho R_d^3: hatch beyond it.
        ax.contourf(RR, RD, (mass > cap).astype(float), levels=[0.5, 1.5], colors="none", hatches=["///"])
        ax.contour(RR, RD, mass, levels=[cap], colors="0.35", linewidths=0.9, linestyles=":")
        handles.append(Patch(facecolor="none", edgecolor="0.35", hatch="///",
                             label=rf"not calibrated ($R_\rho R_d^3 > {cap:g}$)"))
    ax.legend(handles=handles, fontsize=8, loc="best", framealpha=0.85)
    return ax


def _class_kinds(offset: np.ndarray, se: np.ndarray | None, classes: Any, band: float) -> np.ndarray:
    """The kind (rising, mixed, sinking, undecided, undefined) of every point's class."""
    from granmix.core.classify import class_kind, classify_offset

    if classes is None:
        errs = np.zeros_like(offset) if se is None else np.asarray(se, dtype=float)
        classes = [classify_offset(float(o), float(e), band=band) for o, e in zip(offset, errs)]
    return np.array([class_kind(str(c)) for c in classes])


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
        triangulation in (``ln R_rho``, ``R_d``) and drawn as symbols.
    offset : ndarray
        ``xbar_l - 0.5`` at each point (dimensionless); NaN points are left out.
    classes : sequence of str, optional
        Class label per scattered point (:func:`granmix.core.classify.classify_offset`;
        default: from ``offset``, ``uncertainty`` and ``band``).
    coefficients : CoefficientSet, optional
        When given with ``c_feed``, the model's ``c_l,eq = c_feed`` curve is drawn; when
        omitted the legend says "no coefficient set configured".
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
        ax.set_title(title, fontsize=10)
    if mappable is not None:
        _offset_colorbar(ax, mappable, lim)
    ax.legend(handles=handles, fontsize=8, loc="best", framealpha=0.85)
    return ax


@dataclass(frozen=True)
class _Colours:
    """The diverging colour scale of an offset map: ``norm`` about 0 and the contour ``levels``."""

    norm: Any
    levels: np.ndarray
    cmap: str = "RdBu_r"


def _colour_limit(off: np.ndarray, vmax: float | None, band: float) -> float:
    """Colour-scale limit: ``vmax``, or the largest ``|offset|`` (at least twice the band)
    rounded up to a tidy colour-bar value."""
    lim = float(vmax) if vmax is not None else max(float(np.nanmax(np.abs(off))), 2.0 * band)
    if vmax is None:  # round up to a tidy colour-bar limit
        step = 0.05 if lim > 0.1 else 0.01
        lim = float(np.ceil(lim / step - 1e-9) * step)
    return lim


def _draw_grid(ax: Axes, rr: np.ndarray, rd: np.ndarray, off: np.ndarray, finite: np.ndarray,
               colours: _Colours, band: float,
               handles: list[Any]) -> tuple[Any, tuple[float, float], tuple[float, float]]:
    """Filled contours of a model grid and the mixed band; the mappable and the plane drawn."""
    from matplotlib.lines import Line2D

    mappable = ax.contourf(rr, rd, np.where(finite, off, np.nan), levels=colours.levels, cmap=colours.cmap,
                           norm=colours.norm, extend="both")
    ax.contour(rr, rd, off, levels=[-band, band], colors="0.35", linewidths=0.7, linestyles="--")
    handles.append(Line2D([], [], color="0.35", lw=0.7, ls="--", label=rf"$|\bar x_l - 0.5| = {band:g}$"))
    x_rng = (float(np.nanmin(rr)), float(np.nanmax(rr)))
    y_rng = (float(np.nanmin(rd)), float(np.nanmax(rd)))
    return mappable, x_rng, y_rng


def _draw_points(ax: Axes, x: np.ndarray, y: np.ndarray, z: np.ndarray, kinds: np.ndarray, colours: _Colours,
                 handles: list[Any]) -> tuple[Any, tuple[float, float], tuple[float, float]]:
    """Scattered points (finite offsets only): interpolated contours when there are at
    least three, symbols by class kind; the mappable and the plane drawn."""
    import matplotlib.tri as mtri
    from matplotlib.lines import Line2D

    # leave a margin so that symbols on the edge of the sampled region show whole
    lx = np.log(x)
    pad_x = 0.06 * max(float(lx.max() - lx.min()), 0.1)
    pad_y = 0.06 * max(float(y.max() - y.min()), 0.05)
    x_rng = (float(np.exp(lx.min() - pad_x)), float(np.exp(lx.max() + pad_x)))
    y_rng = (float(y.min() - pad_y), float(y.max() + pad_y))
    mappable: Any = None
    if x.size >= 3:
        base = mtri.Triangulation(np.log(x), y)
        tri = mtri.Triangulation(x, y, triangles=base.triangles)
        mappable = ax.tricontourf(tri, z, levels=colours.levels, cmap=colours.cmap, norm=colours.norm, extend="both")
    for name, marker in _MARKERS.items():
        sel = kinds == name
        if np.any(sel):
            sc = ax.scatter(x[sel], y[sel], c=z[sel], cmap=colours.cmap, norm=colours.norm, marker=marker, s=46,
                            edgecolors="k", linewidths=0.7, zorder=3)
            if mappable is None:
                mappable = sc
            handles.append(Line2D([], [], marker=marker, ls="", mfc="w", mec="k", label=name))
    return mappable, x_rng, y_rng


def _draw_equilibrium_curve(ax: Axes, coefficients: CoefficientSet, c_feed: float, x_rng: tuple[float, float],
                            y_rng: tuple[float, float], handles: list[Any]) -> None:
    """The model's ``c_l,eq = c_feed`` curve (``C_1 + C_2 c_feed = 0``) over the plane drawn."""
    import warnings

    from matplotlib.lines import Line2D

    from granmix.core.errors import ValidityRangeWarning

    RR, RD = np.meshgrid(np.geomspace(*x_rng, 200), np.linspace(*y_rng, 200))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityRangeWarning)
        C1, C2 = coefficients.evaluate(RD, RR, warn=False)
    ax.contour(RR, RD, C1 + C2 * c_feed, levels=[0.0], colors="k", linewidths=1.8)
    handles.append(Line2D([], [], color="k", lw=1.8, label=rf"model $c_{{l,eq}} = {c_feed:g}$ ({coefficients.name})"))


def _offset_colorbar(ax: Axes, mappable: Any, lim: float) -> None:
    """The offset colour bar, ticks only inside ``[-lim, lim]``."""
    from matplotlib.ticker import MaxNLocator

    # Ticks only inside [-lim, lim]: one beyond it would sit on the extension arrow.
    ticks = [t for t in MaxNLocator(9, symmetric=True).tick_values(-lim, lim) if abs(t) <= lim * (1 + 1e-9)]
    cb = ax.figure.colorbar(mappable, ax=ax, ticks=ticks)
    cb.set_label(r"offset $\bar x_l - 0.5$ (+: large rise to the end wall)")


def concentration_profiles(
    tables: Mapping[str, Any],
    ax: Axes | None = None,
    title: str | None = None,
) -> Axes:
    """Draw streamwise deposit profiles ``c_l,p`` against ``x/L``, one line per case.

    Parameters
    ----------
    tables : mapping of str to table
        Case label -> a table (``pandas.DataFrame`` or mapping of arrays) with columns
        ``"x_over_L"`` (bin centres divided by the heap length) and ``"c_l"`` (deposited
        large-particle volume concentration per bin).  The centroid
        ``xbar_l = sum(x c) / sum(c)`` is drawn as a vertical dashed line with a marker.
    ax : Axes, optional
        Where to draw.
    title : str, optional
        Axes title.

    Returns
    -------
    Axes
    """
    ax = _axes(ax)
    if not tables:
        raise ConfigError("concentration_profiles: no table given")
    for label, table in tables.items():
        try:
            x = np.asarray(table["x_over_L"], dtype=float)
            c = np.asarray(table["c_l"], dtype=float)
        except (KeyError, IndexError) as err:
            raise ConfigError(f"concentration_profiles: table {label!r} needs columns 'x_over_L' and 'c_l'") from err
        if x.shape != c.shape or x.ndim != 1:
            raise ConfigError(f"concentration_profiles: table {label!r}: x_over_L and c_l must be equal-length 1-D")
        (line,) = ax.plot(x, c, marker=".", lw=1.3, label=label)
        total = np.nansum(c)
        if total > 0:
            xbar = float(np.nansum(x * c) / total)
            ax.axvline(xbar, color=line.get_color(), ls="--", lw=0.9)
            ax.plot([xbar], [1.02], marker="v", color=line.get_color(), clip_on=False, transform=ax.get_xaxis_transform())
    ax.set_xlim(0.0, 1.0)
    ax.set_ylim(0.0, 1.0)
    ax.set_xlabel(r"streamwise position $x/L$")
    ax.set_ylabel(r"deposited concentration $c_{l,p}$")
    if title is not None:
        # pad: clear of the centroid markers drawn just above the axes
        ax.set_title(title, fontsize=10, pad=10)
    ax.legend(fontsize=8, title=r"dashed: centroid $\bar x_l$", title_fontsize=8)
    return ax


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
    fig.savefig(buf, format=fmt, dpi=dpi)
    write_bytes_atomic(p, buf.getvalue())
    return p
