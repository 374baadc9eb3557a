"""The model against the DEM: predicted against measured offsets, case by case."""

from __future__ import annotations

from typing import Any

from granmix.core.constants import MIXED_BAND
from granmix.figures.style import GREY, colour, marker, new_figure, styled


@styled
def validation_scatter(table: Any, title: str | None = None) -> Any:
    """Predicted ``xbar_l - 0.5`` against the DEM's: one panel per coefficient set, one marker per speed profile.

    ``table`` has the columns of :func:`granmix.studies.validation.validate_runs`
    (``coefficients``, ``xbar_l_dem``, ``xbar_l_dem_se``, ``xbar_l_model``, and ``profile``
    where there is more than one; a table without ``coefficients`` is grouped by
    ``model``). The panels share their axes; each has the 1:1 line (dashed) and the mixed
    band (grey), the DEM points' 2-se bars and the model's where the table has
    ``xbar_l_model_se`` (the set's own coefficient errors), and each profile's RMS
    difference and case count in its title; one legend below the panels says the markers.
    Returns the first panel.
    """
    import math

    import numpy as np

    key = "coefficients" if "coefficients" in table.columns else "model"
    groups = list(table.groupby(key, sort=True))
    ncols = min(3, max(1, len(groups)))
    nrows = math.ceil(len(groups) / ncols)
    fig, axes = new_figure(nrows, ncols, figsize=(3.1 * ncols + 0.5, 3.0 * nrows + 0.9), sharex=True, sharey=True,
                           squeeze=False)
    dem_all = table["xbar_l_dem"].to_numpy(dtype=float) - 0.5
    model_all = table["xbar_l_model"].to_numpy(dtype=float) - 0.5
    finite = np.isfinite(dem_all) & np.isfinite(model_all)
    lim = 1.1 * max(0.05, float(np.max(np.abs(np.concatenate([dem_all[finite], model_all[finite]])))) if finite.any()
                    else 0.05)
    order = list(dict.fromkeys(table["profile"])) if "profile" in table.columns else [""]
    handles: dict[str, Any] = {}
    for ax, (name, part) in zip(axes.ravel(), groups):
        handles["band"] = ax.axhspan(-MIXED_BAND, MIXED_BAND, color=GREY, alpha=0.12, lw=0,
                                     label=rf"mixed band $\pm{MIXED_BAND:g}$")
        ax.axvspan(-MIXED_BAND, MIXED_BAND, color=GREY, alpha=0.12, lw=0)
        (handles["1:1"],) = ax.plot([-lim, lim], [-lim, lim], color=GREY, lw=1.0, ls="--", label="1:1")
        profiles = list(part.groupby("profile", sort=False)) if "profile" in part.columns else [("", part)]
        said = []
        for profile, pp in profiles:
            k = order.index(profile)
            d = pp["xbar_l_dem"].to_numpy(dtype=float) - 0.5
            m = pp["xbar_l_model"].to_numpy(dtype=float) - 0.5
            se = pp["xbar_l_dem_se"].to_numpy(dtype=float)
            mse = (pp["xbar_l_model_se"].to_numpy(dtype=float) if "xbar_l_model_se" in pp.columns
                   else np.full(len(m), np.nan))
            ok = np.isfinite(d) & np.isfinite(m)
            rms = float(np.sqrt(np.mean((m[ok] - d[ok]) ** 2))) if ok.any() else float("nan")
            yerr = np.where(np.isfinite(mse[ok]), 2 * mse[ok], 0.0)
            handles[str(profile)] = ax.errorbar(d[ok], m[ok], xerr=2 * se[ok], yerr=yerr, fmt=marker(k), color=colour(k),
                                                ms=4, capsize=1.5, lw=0.8,
                                                label=f"{profile} profile" if profile else "model")
            said.append(f"{profile + ' ' if profile else ''}{rms:.3f} ({int(ok.sum())})")
        ax.set_title(f"{name}\nRMS " + ", ".join(said), fontsize=8)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
    for ax in axes.ravel()[len(groups):]:
        ax.set_visible(False)
    for col in range(ncols):  # the lowest panel of each column carries its x tick labels
        shown = [a for a in axes[:, col] if a.get_visible()]
        if shown:
            shown[-1].xaxis.set_tick_params(labelbottom=True)
            shown[-1].set_xlabel(r"DEM offset $\bar{x}_l - 0.5$ (bars: 2 se)", fontsize=8)
    fig.supylabel(r"model offset $\bar{x}_l - 0.5$ (bars: 2 se of the coefficients)", fontsize=9)
    fig.suptitle(title or "continuum model against the DEM heaps (RMS of model - DEM, cases)", fontsize=10)
    keys = [p for p in order if p in handles] + ["1:1", "band"]
    fig.legend(handles=[handles[k] for k in keys], loc="outside lower center", ncol=len(keys), fontsize=8)
    return axes[0][0]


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
