"""Where a row of heap cases crosses from rising to sinking: the DEM's and the model's density ratio.

Along a row of fixed ``R_d`` and feed ``c_l`` the deposit's offset ``xbar_l - 0.5``
falls as ``R_rho`` grows (large particles rise at low density ratio and sink at high).
:func:`dem_crossings` locates the density ratio at which the DEM's offset is zero by
linear interpolation between the two neighbouring cases whose offsets differ in sign,
and its interval from the curves ``offset +- 2 se`` drawn through the row the same way
(where such a curve does not reach zero inside the row's cases, that side of the
interval is open and left NaN). Several runs of one density ratio (e.g. a plain and a
retiring run of the same scene) are combined by their inverse-variance mean first.
:func:`model_crossing` finds the model's zero of the same offset with the continuum
model (:func:`granmix.model.continuum.solve_heap`), at the row's mean measured depth.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from granmix.core.errors import AnalysisError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from granmix.model.coefficients import CoefficientSet
    from granmix.model.profiles import SpeedProfile

__all__ = ["CROSSING_COLUMNS", "FIT_CROSSING_COLUMNS", "POINT_COLUMNS", "combine_repeats", "zero_of", "dem_points",
           "dem_crossings", "fit_crossings", "model_crossing", "crossings_table"]

#: Columns of ``crossings.csv``.
CROSSING_COLUMNS: tuple[str, ...] = ("R_d", "c_l", "width_m", "R_rho_dem", "R_rho_dem_lo", "R_rho_dem_hi",
                                     "R_rho_model", "model", "density_ratios", "note")


#: Columns of :func:`fit_crossings`.
FIT_CROSSING_COLUMNS: tuple[str, ...] = ("R_d", "c_l", "R_rho_fit", "R_rho_fit_lo", "R_rho_fit_hi", "density_ratios",
                                         "note")


def combine_repeats(R_rho: Sequence[float], offset: Sequence[float], se: Sequence[float]) -> tuple[np.ndarray, ...]:
    """One offset per density ratio, sorted: the inverse-variance mean of its runs and its error."""
    r, o, s = (np.asarray(v, dtype=float) for v in (R_rho, offset, se))
    keys = np.unique(r)
    mean, err = [], []
    for k in keys:
        w = 1.0 / s[r == k] ** 2
        mean.append(float(np.sum(w * o[r == k]) / np.sum(w)))
        err.append(float(math.sqrt(1.0 / np.sum(w))))
    return keys, np.array(mean), np.array(err)


def zero_of(x: np.ndarray, y: np.ndarray) -> float:
    """The first ``x`` where the piecewise-linear curve through ``(x, y)`` reaches zero from above (NaN if none)."""
    for k in range(len(x) - 1):
        if y[k] >= 0.0 > y[k + 1] or (y[k] > 0.0 >= y[k + 1]):
            return float(x[k] + (x[k + 1] - x[k]) * y[k] / (y[k] - y[k + 1]))
    return float("nan")


def _located(r: np.ndarray, v: np.ndarray, se: np.ndarray) -> tuple[float, float, float, str]:
    """The zero of ``v`` along ``r``, its interval from ``v -+ 2 se`` (NaN where open) and what was found."""
    mid = zero_of(r, v)
    lo, hi = zero_of(r, v - 2 * se), zero_of(r, v + 2 * se)
    if not math.isfinite(mid):
        note = "all rising" if np.all(v > 0) else "all sinking" if np.all(v < 0) else "no crossing from rising to sinking"
    elif math.isfinite(lo) and math.isfinite(hi):
        note = "bracketed"
    else:
        note = "crossing found; a side of its 2-se interval is open"
    return mid, lo, hi, note


#: Columns of :func:`dem_points` (``points.csv`` of ``granmix validate``).
POINT_COLUMNS: tuple[str, ...] = ("R_d", "R_rho", "c_l", "width_m", "runs", "offset", "offset_se", "class")


def dem_points(cases: "pd.DataFrame") -> "pd.DataFrame":
    """The DEM's offset map points: one per ``(R_d, R_rho, c_l, width_m)``, its runs combined
    as the crossings combine them (:func:`combine_repeats`), with the class their combined
    offset and error allow (:func:`granmix.core.classify.classify_offset`).

    ``cases`` has one row per DEM case with ``R_d, R_rho, c_l, width_m, xbar_l_dem,
    xbar_l_dem_se`` (extra rows of the same case, one per model, are ignored by case id).
    The result feeds ``granmix figure offset-map --points`` (dimensionless offsets).
    """
    import pandas as pd

    from granmix.core.classify import classify_offset

    dem = cases.drop_duplicates("case") if "case" in cases.columns else cases
    rows = []
    for (R_d, c_l, width), g in dem.groupby(["R_d", "c_l", "width_m"], sort=True):
        r, o, se = combine_repeats(g["R_rho"], g["xbar_l_dem"] - 0.5, g["xbar_l_dem_se"])
        runs = g.groupby("R_rho").size()
        for R_rho, off, err in zip(r, o, se):
            rows.append({"R_d": float(R_d), "R_rho": float(R_rho), "c_l": float(c_l), "width_m": float(width),
                         "runs": int(runs[R_rho]), "offset": float(off), "offset_se": float(err),
                         "class": classify_offset(float(off), float(err))})
    return pd.DataFrame(rows, columns=list(POINT_COLUMNS))


def dem_crossings(cases: "pd.DataFrame", *, min_width_m: float = 0.0) -> "pd.DataFrame":
    """The DEM crossing of every row (``R_d``, ``c_l``, ``width_m``) of at least two density ratios.

    Parameters
    ----------
    cases : pandas.DataFrame
        One row per DEM case with ``R_d, R_rho, c_l, width_m, xbar_l_dem, xbar_l_dem_se``
        (extra rows of the same case, one per model, are ignored by case id).
    min_width_m : float
        Leave out heaps narrower than this, m.

    Returns
    -------
    pandas.DataFrame
        ``R_d, c_l, width_m, R_rho_dem, R_rho_dem_lo, R_rho_dem_hi, density_ratios, note``.
    """
    import pandas as pd

    points = dem_points(cases)
    points = points[points["width_m"] >= min_width_m - 1e-12]
    rows = []
    for (R_d, c_l, width), g in points.groupby(["R_d", "c_l", "width_m"], sort=True):
        r, o, s = (g[k].to_numpy(float) for k in ("R_rho", "offset", "offset_se"))
        if len(r) < 2:
            continue
        mid, lo, hi, note = _located(r, o, s)
        rows.append({"R_d": float(R_d), "c_l": float(c_l), "width_m": float(width), "R_rho_dem": mid,
                     "R_rho_dem_lo": lo, "R_rho_dem_hi": hi,
                     "density_ratios": " ".join(f"{v:g}" for v in r), "note": note})
    return pd.DataFrame(rows, columns=[c for c in CROSSING_COLUMNS if c not in ("R_rho_model", "model")])


def fit_crossings(fits: "pd.DataFrame", c_l: float) -> "pd.DataFrame":
    """Where a calibration's point fits cross from rising to sinking at local ``c_l``, per size ratio.

    The model's deposit is uniform where the feed is the equilibrium concentration
    (``y(c_feed) = 0``, docs/validation.md), so a row's model crossing at feed ``c_l`` is the
    zero of ``y(c_l) = (1 - c)(C_1 + C_2 c)`` along ``R_rho``. Here it comes from the point
    fits themselves, with their errors, instead of the smoothed surfaces: the zero of the
    piecewise-linear curve through the fitted points' ``y(c_l)`` and its interval from the
    curves ``y +- 2 se`` (an open side NaN), exactly as :func:`dem_crossings` treats the
    DEM's offsets. ``fits`` is :func:`granmix.studies.calibration.fit.fit_table`'s table;
    only its ``fit`` role counts. Columns :data:`FIT_CROSSING_COLUMNS`.
    """
    import pandas as pd

    from granmix.studies.calibration.compare import point_y

    rows = []
    fit = fits[fits["role"] == "fit"].sort_values(["R_d", "R_rho"])
    for R_d, g in fit.groupby("R_d", sort=True):
        if len(g) < 2:
            continue
        r = g["R_rho"].to_numpy(dtype=float)
        ys = [point_y(row, c_l) for _, row in g.iterrows()]
        y, se = np.array([float(v[0]) for v in ys]), np.array([float(v[1]) for v in ys])
        mid, lo, hi, note = _located(r, y, se)
        rows.append({"R_d": float(R_d), "c_l": float(c_l), "R_rho_fit": mid, "R_rho_fit_lo": lo, "R_rho_fit_hi": hi,
                     "density_ratios": " ".join(f"{v:g}" for v in r), "note": note})
    return pd.DataFrame(rows, columns=list(FIT_CROSSING_COLUMNS))


def model_crossing(R_d: float, c_l: float, coefficients: "CoefficientSet", *, L: float, delta: float, d_s: float,
                   profile: "SpeedProfile | None" = None, bracket: tuple[float, float] = (0.5, 8.0)) -> float:
    """The ``R_rho`` at which the continuum model's offset is zero (NaN when it does not change sign in ``bracket``).

    Parameters
    ----------
    R_d, c_l : float
        Size ratio and feed concentration of the row.
    coefficients : CoefficientSet
        The set of ``C_1``, ``C_2``.
    L, delta, d_s : float
        Heap length, flowing-layer depth and small diameter, m.
    profile : SpeedProfile, optional
        The speed shape (default linear).
    bracket : (float, float)
        Density ratios searched.

    Raises
    ------
    AnalysisError
        When the bracket is not increasing and positive.
    """
    from scipy.optimize import brentq

    from granmix.model import continuum

    a, b = bracket
    if not 0.0 < a < b:
        raise AnalysisError(f"model crossing: bracket {bracket!r}; allowed: 0 < low < high")

    def offset(R_rho: float) -> float:
        sol = continuum.solve_heap(R_d, R_rho, c_l, coefficients, L=L, delta=delta, d_s=d_s, warn=False,
                                   profile=profile)
        return float(sol.offset[0])

    grid = np.geomspace(a, b, 7)
    values = [offset(float(v)) for v in grid]
    for k in range(len(grid) - 1):
        if values[k] > 0.0 >= values[k + 1]:
            return float(brentq(offset, float(grid[k]), float(grid[k + 1]), xtol=1e-3))
    return float("nan")


def crossings_table(table: "pd.DataFrame", coefficient_sets: dict[str, Any], *, min_width_m: float = 0.0) -> "pd.DataFrame":
    """``crossings.csv``: each row's DEM crossing beside every model's (set and profile) of the validation table.

    A model whose set is not in ``coefficient_sets`` (a case's own layer fit, valid at its
    point alone) has no curve along the row: its crossing is the zero of its cases'
    predicted offsets, interpolated along ``R_rho`` as the DEM's are (repeats combined by
    inverse variance), where it predicts two density ratios or more.
    """
    import pandas as pd

    from granmix.model.profiles import exponential, linear

    dem = dem_crossings(table, min_width_m=min_width_m)
    rows = []
    for _, row in dem.iterrows():
        part = table[(table["R_d"] == row["R_d"]) & (table["c_l"] == row["c_l"]) & (table["width_m"] == row["width_m"])]
        for name, g in part.groupby("model", sort=True):
            kind = str(g["profile"].iloc[0])
            decays = g["decay"].to_numpy(float)
            finite = decays[np.isfinite(decays)]  # cases without their speeds have none
            decay = float(finite.mean()) if kind == "exponential" and finite.size else float("nan")
            if kind == "exponential" and not math.isfinite(decay):
                continue
            cs = coefficient_sets.get(str(g["coefficients"].iloc[0]))
            if cs is None:  # a set per case (a run's own layer fit): the zero of its cases' predictions
                if g["R_rho"].nunique() >= 2:
                    se = g["xbar_l_model_se"].to_numpy(float)
                    r, o, _ = combine_repeats(g["R_rho"], g["xbar_l_model"] - 0.5, np.where(se > 0, se, 1.0).tolist())
                    rows.append({**row.to_dict(), "R_rho_model": zero_of(r, o), "model": name})
                continue
            profile = linear() if kind == "linear" else exponential(decay)
            R = model_crossing(float(row["R_d"]), float(row["c_l"]), cs, L=float(row["width_m"]),
                               delta=float(np.mean(g["delta_m"])), d_s=float(g["d_s_m"].iloc[0]), profile=profile)
            rows.append({**row.to_dict(), "R_rho_model": R, "model": name})
    return pd.DataFrame(rows, columns=list(CROSSING_COLUMNS))
