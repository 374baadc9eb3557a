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
    points carry 2-se bars; the 1:1 line and the mixed band (grey) frame them; each
    set's RMS difference is in its legend entry.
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
        ok = np.isfinite(d) & np.isfinite(m)
        rms = float(np.sqrt(np.mean((m[ok] - d[ok]) ** 2))) if ok.any() else float("nan")
        ax.errorbar(d[ok], m[ok], xerr=2 * se[ok], fmt=marker(k), color=colour(k), ms=5, capsize=2, lw=1,
                    label=f"{name} (RMS {rms:.3f}, {int(ok.sum())} cases)")
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel(r"DEM offset $\bar{x}_l - 0.5$ (bars: 2 se)")
    ax.set_ylabel(r"model offset $\bar{x}_l - 0.5$")
    ax.set_title(title or "continuum model against the DEM heaps", fontsize=10)
    legend_below(ax, ncol=1)
    return ax
