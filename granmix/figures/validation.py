"""The model against the DEM: predicted against measured offsets, case by case."""

from __future__ import annotations

from typing import Any

from granmix.core.constants import MIXED_BAND
from granmix.figures.style import GREY, colour, legend_below, marker, new_figure, styled


@styled
def validation_scatter(table: Any, ax: Any = None, title: str | None = None) -> Any:
    """Predicted ``xbar_l - 0.5`` against the DEM's, one marker per model (coefficient set and profile).

    ``table`` has the columns of :func:`granmix.studies.validation.validate_runs`
    (``model``, ``xbar_l_dem``, ``xbar_l_dem_se``, ``xbar_l_model``; one marker per
    ``model``, a coefficient set with a speed profile, or per ``coefficients`` where the
    table has no ``model`` column). The DEM
    points carry 2-se bars, and the model's too where the table has ``xbar_l_model_se``
    (the set's own coefficient errors); the 1:1 line and the mixed band (grey) frame them;
    each set's RMS difference is in its legend entry.
    """
    import numpy as np

    if ax is None:
        _, ax = new_figure(figsize=(5.6, 5.2))
    dem = table["xbar_l_dem"].to_numpy(dtype=float) - 0.5
    model = table["xbar_l_model"].to_numpy(dtype=float) - 0.5
    finite = np.isfinite(dem) & np.isfinite(model)
    lim = 1.1 * max(0.05, float(np.max(np.abs(np.concatenate([dem[finite], model[finite]])))) if finite.any() else 0.05)
    ax.axhspan(-MIXED_BAND, MIXED_BAND, color=GREY, alpha=0.12, lw=0)
    ax.axvspan(-MIXED_BAND, MIXED_BAND, color=GREY, alpha=0.12, lw=0, label=rf"mixed band $\pm{MIXED_BAND:g}$")
    ax.plot([-lim, lim], [-lim, lim], color=GREY, lw=1.0, ls="--", label="1:1")
    key = "model" if "model" in table.columns else "coefficients"  # a table of one profile may name sets only
    for k, (name, part) in enumerate(table.groupby(key, sort=True)):
        d = part["xbar_l_dem"].to_numpy(dtype=float) - 0.5
        m = part["xbar_l_model"].to_numpy(dtype=float) - 0.5
        se = part["xbar_l_dem_se"].to_numpy(dtype=float)
        mse = part["xbar_l_model_se"].to_numpy(dtype=float) if "xbar_l_model_se" in part.columns else np.full(len(m), np.nan)
        ok = np.isfinite(d) & np.isfinite(m)
        rms = float(np.sqrt(np.mean((m[ok] - d[ok]) ** 2))) if ok.any() else float("nan")
        yerr = np.where(np.isfinite(mse[ok]), 2 * mse[ok], 0.0)
        ax.errorbar(d[ok], m[ok], xerr=2 * se[ok], yerr=yerr, fmt=marker(k), color=colour(k), ms=5, capsize=2, lw=1,
                    label=f"{name} (RMS {rms:.3f}, {int(ok.sum())} cases)")
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel(r"DEM offset $\bar{x}_l - 0.5$ (bars: 2 se)")
    ax.set_ylabel(r"model offset $\bar{x}_l - 0.5$ (bars: 2 se of the coefficients)")
    ax.set_title(title or "continuum model against the DEM heaps", fontsize=10)
    legend_below(ax, ncol=1)
    return ax


def draw_dem_crossings(ax: Any, crossings: Any) -> list[Any]:
    """Mark the DEM's crossings from rising to sinking on an equilibrium map; returns legend handles.

    ``crossings`` has the columns of ``crossings.csv`` (:mod:`granmix.studies.crossings`:
    ``R_d, c_l, width_m, R_rho_dem, R_rho_dem_lo, R_rho_dem_hi``; the rows of one DEM row
    repeated per model count once). A crossing at feed ``c_l`` is where the map's
    ``c_l,eq = c_l`` curve should pass if the model predicted the DEM: one marker per
    crossing at ``(R_rho_dem, R_d)`` with its 2-se interval as a horizontal bar (a side
    left open where the interval is), colour by ``c_l``, marker shape by heap width, the
    widths set a little apart in ``R_d`` so that they do not hide each other.
    """
    import numpy as np
    from matplotlib.lines import Line2D

    dem = crossings.drop_duplicates(["R_d", "c_l", "width_m"])
    dem = dem[np.isfinite(dem["R_rho_dem"].to_numpy(dtype=float))]
    feeds = sorted(dem["c_l"].unique())
    widths = sorted(dem["width_m"].unique())
    step = 0.025 * float(np.diff(ax.get_ylim())[0])
    handles: list[Any] = []
    for r in dem.itertuples():
        i, j = feeds.index(r.c_l), widths.index(r.width_m)
        mid = float(r.R_rho_dem)
        lo = mid - float(r.R_rho_dem_lo) if np.isfinite(r.R_rho_dem_lo) else 0.0
        hi = float(r.R_rho_dem_hi) - mid if np.isfinite(r.R_rho_dem_hi) else 0.0
        y = float(r.R_d) + (j - (len(widths) - 1) / 2) * step
        ax.errorbar([mid], [y], xerr=[[lo], [hi]], fmt=marker(j), color=colour(i), ms=6, capsize=2, lw=1.2,
                    mec="k", mew=0.6, zorder=5)
    for i, c in enumerate(feeds):
        handles.append(Line2D([], [], color=colour(i), lw=1.2, label=rf"DEM crossing, feed $c_l = {c:g}$ (bar: 2 se)"))
    for j, w in enumerate(widths):
        handles.append(Line2D([], [], color="k", ls="none", marker=marker(j), mfc="none", label=f"{100 * w:g} cm heap"))
    return handles
