"""The heap calibration beside the chute one: the same point at matched ``c_l`` and inertial number.

The heap-model issue asks whether the chute's coefficients hold where the model is used.
Two comparisons answer it from the two bins tables alone:

- :func:`point_comparison`: per ``(R_d, R_rho)`` point fitted in both, the fitted
  ``y = (1 - c)(C_1 + C_2 c)`` of each at the same local ``c`` (by default 0.1, where the
  study's anchors and the 40 cm map are fed) with the errors of each fit, and their
  difference in combined errors;
- :func:`inertial_comparison`: per point and range of the inertial number ``I``, the
  weighted mean residual of the heap's used bins from the *chute's* point fit at each
  bin's own ``c_l`` (so ``c_l`` is matched bin by bin), beside the chute bins' residual
  from the same fit in the same range of ``I``. A chute that described the heap would
  give the same residual in both; a residual that moves with ``I`` in both says that
  ``w_l / (gamma_dot d_s)`` depends on the inertial number, which the model lacks.

The chute table has no inertial number of its own; :func:`chute_inertial_number` gives it
the heap table's definition (:mod:`granmix.measure.heap_layer`): ``I = |gamma_dot| dbar /
sqrt(phi g cos(theta) h)`` with ``h`` the bin centre's depth below the nominal bed
surface of its case's scene and ``phi`` :data:`~granmix.measure.heap_layer.PRESSURE_SOLID_FRACTION`.

Examples
--------
>>> import pandas as pd
>>> r = pd.Series({"C_1": 0.1, "C_2": 0.2, "C_1_se": 0.0, "C_2_se": 0.0, "cov_12": 0.0})
>>> [round(float(v), 4) for v in point_y(r, 0.1)]
[0.108, 0.0]
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from granmix.core.constants import GRAVITY
from granmix.core.errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["INERTIAL_EDGES", "COMPARE_C_L", "point_y", "chute_inertial_number", "point_comparison",
           "inertial_comparison"]

#: Edges of the inertial-number ranges of :func:`inertial_comparison` (dimensionless):
#: quasi-static to slow (below 0.03), the dense inertial range and the fast surface.
INERTIAL_EDGES: tuple[float, ...] = (0.0, 0.03, 0.1, 0.3, math.inf)
#: The local ``c_l`` at which :func:`point_comparison` compares the fits (dimensionless).
COMPARE_C_L = 0.1


def point_y(fit: Any, c: "float | np.ndarray") -> tuple[np.ndarray, np.ndarray]:
    """A point fit's ``y = (1 - c)(C_1 + C_2 c)`` at local ``c`` and its error from the fit's covariance.

    ``fit`` is a row of :func:`granmix.studies.calibration.fit.fit_table` (``C_1``,
    ``C_2``, their errors and ``cov_12``); ``y`` is dimensionless.
    """
    c = np.asarray(c, dtype=float)
    y = (1 - c) * (fit["C_1"] + fit["C_2"] * c)
    var = fit["C_1_se"] ** 2 + (c * fit["C_2_se"]) ** 2 + 2 * c * fit["cov_12"]
    return y, (1 - c) * np.sqrt(np.maximum(var, 0.0))


def chute_inertial_number(table: "pd.DataFrame", scenes: Mapping[str, Mapping[str, Any]], *,
                          source: str = "chute bins table") -> "pd.Series":
    """The inertial number of every chute bin, as the heap table defines it (dimensionless).

    ``scenes`` maps a case id to its resolved chute scene
    (:func:`granmix.studies.calibration.config.cases`): ``species.d_s`` (m),
    ``species.R_d``, ``geometry.depth`` (the settled bed, in large diameters) and
    ``geometry.angle`` (degrees). A bin at or above the nominal bed surface gets NaN.

    Raises
    ------
    ConfigError
        When a case of the table has no scene (naming the table and the case).
    """
    import pandas as pd

    from granmix.measure.heap_layer import PRESSURE_SOLID_FRACTION

    cases = table["case"].astype(str)
    stray = sorted(set(cases) - set(scenes))
    if stray:
        raise ConfigError(f"{source}: case {stray[0]!r} is not a case of the chute calibration given; allowed: the "
                          "bins of that calibration's runs (`granmix calibrate measure CONFIG`)")
    d_s = cases.map({k: float(s["species"]["d_s"]) for k, s in scenes.items()}).to_numpy(float)
    d_l = d_s * table["R_d"].to_numpy(float)
    bed = cases.map({k: float(s["geometry"]["depth"]) for k, s in scenes.items()}).to_numpy(float) * d_l
    cos_t = np.cos(np.radians(cases.map({k: float(s["geometry"]["angle"]) for k, s in scenes.items()}).to_numpy(float)))
    c = table["c_l"].to_numpy(float)
    dbar = c * d_l + (1 - c) * d_s
    depth = bed - table["z_d_l"].to_numpy(float) * d_l
    with np.errstate(invalid="ignore", divide="ignore"):
        inertial = np.abs(table["shear_rate"].to_numpy(float)) * dbar / np.sqrt(
            PRESSURE_SOLID_FRACTION * GRAVITY * cos_t * depth)
    return pd.Series(np.where(depth > 0, inertial, np.nan), index=table.index, name="inertial_number")


def point_comparison(heap_fits: "pd.DataFrame", chute_fits: "pd.DataFrame", c_l: float = COMPARE_C_L) -> "pd.DataFrame":
    """Heap against chute point fits at local ``c_l``, one row per point fitted in both.

    Columns: ``R_d, R_rho, c_l``; ``y_heap``, ``y_heap_se``, ``y_chute``, ``y_chute_se``
    (dimensionless); ``z`` the difference heap − chute in combined errors; ``agree``
    (``|z| <= 2``); the local ``c_l`` span of each fit's bins (``heap_c_min``,
    ``heap_c_max``). Only the ``fit`` role of either table takes part.
    """
    import pandas as pd

    chute = {(r["R_d"], r["R_rho"]): r for _, r in chute_fits[chute_fits["role"] == "fit"].iterrows()}
    rows = []
    for _, h in heap_fits[heap_fits["role"] == "fit"].iterrows():
        ch = chute.get((h["R_d"], h["R_rho"]))
        if ch is None:
            continue
        yh, eh = (float(v) for v in point_y(h, c_l))
        yc, ec = (float(v) for v in point_y(ch, c_l))
        z = (yh - yc) / math.hypot(eh, ec) if math.hypot(eh, ec) > 0 else math.nan
        rows.append({"R_d": h["R_d"], "R_rho": h["R_rho"], "c_l": c_l, "y_heap": yh, "y_heap_se": eh,
                     "y_chute": yc, "y_chute_se": ec, "z": z, "agree": bool(abs(z) <= 2),
                     "heap_c_min": h["c_min"], "heap_c_max": h["c_max"]})
    columns = ["R_d", "R_rho", "c_l", "y_heap", "y_heap_se", "y_chute", "y_chute_se", "z", "agree",
               "heap_c_min", "heap_c_max"]
    return pd.DataFrame(rows, columns=columns)


def _mean_residual(r: np.ndarray, se: np.ndarray) -> tuple[float, float]:
    """Inverse-variance mean of residuals and its error, scaled by ``sqrt(chi2/dof)`` where above 1."""
    if r.size == 0:
        return math.nan, math.nan
    w = 1.0 / se**2
    m = float(np.sum(w * r) / np.sum(w))
    err = float(np.sum(w) ** -0.5)
    if r.size > 1:
        chi2 = float(np.sum(w * (r - m) ** 2))
        err *= math.sqrt(max(1.0, chi2 / (r.size - 1)))
    return m, err


def inertial_comparison(heap_bins: "pd.DataFrame", chute_bins: "pd.DataFrame", chute_fits: "pd.DataFrame",
                        edges: Sequence[float] = INERTIAL_EDGES) -> "pd.DataFrame":
    """Residuals from the chute's point fit of heap and chute bins, per point and range of ``I``.

    ``heap_bins`` and ``chute_bins`` are the *used* bins (``select_bins``: ``y_fit``,
    ``y_se``, ``c_l``) with an ``inertial_number`` column; only the ``fit`` role of each
    counts. One row per point fitted in the chute and range holding a bin of either:
    ``R_d, R_rho, I_lo, I_hi``; ``n_heap``, ``c_l_heap`` (mean local ``c_l``),
    ``heap_residual``, ``heap_residual_se``; ``n_chute``, ``c_l_chute``,
    ``chute_residual``, ``chute_residual_se`` (the residuals dimensionless, as ``y``); ``z``
    the heap residual minus the chute's in combined errors.
    """
    import pandas as pd

    fits = {(r["R_d"], r["R_rho"]): r for _, r in chute_fits[chute_fits["role"] == "fit"].iterrows()}
    parts = {"heap": heap_bins[heap_bins["role"] == "fit"], "chute": chute_bins[chute_bins["role"] == "fit"]}
    rows = []
    for (R_d, R_rho), fit in sorted(fits.items()):
        for lo, hi in zip(edges[:-1], edges[1:]):
            row: dict[str, Any] = {"R_d": R_d, "R_rho": R_rho, "I_lo": lo, "I_hi": hi}
            for name, t in parts.items():
                inertial = t["inertial_number"].to_numpy(float)
                g = t[(t["R_d"] == R_d) & (t["R_rho"] == R_rho) & (inertial >= lo) & (inertial < hi)]
                c = g["c_l"].to_numpy(float)
                m, e = _mean_residual(g["y_fit"].to_numpy(float) - point_y(fit, c)[0], g["y_se"].to_numpy(float))
                row.update({f"n_{name}": len(g), f"c_l_{name}": float(c.mean()) if c.size else math.nan,
                            f"{name}_residual": m, f"{name}_residual_se": e})
            if row["n_heap"] or row["n_chute"]:
                err = math.hypot(row["heap_residual_se"], row["chute_residual_se"])
                row["z"] = (row["heap_residual"] - row["chute_residual"]) / err if err > 0 else math.nan
                rows.append(row)
    columns = ["R_d", "R_rho", "I_lo", "I_hi", "n_heap", "c_l_heap", "heap_residual", "heap_residual_se",
               "n_chute", "c_l_chute", "chute_residual", "chute_residual_se", "z"]
    return pd.DataFrame(rows, columns=columns)


def compare_with_chute(heap_result: Mapping[str, Any], chute_cfg: Mapping[str, Any], chute_table: "pd.DataFrame", *,
                       source: str = "chute bins table", c_l: float = COMPARE_C_L) -> dict[str, "pd.DataFrame"]:
    """Both comparisons of a heap calibration's result with a chute calibration's bins.

    ``heap_result`` is :func:`granmix.studies.calibration.heap.analyse_heap_table`'s;
    the chute bins are fitted by their own calibration's selection
    (:func:`granmix.studies.calibration.build.analyse_table` with ``chute_cfg``) and given
    their inertial number from the scenes of that calibration's cases. Returns
    ``points`` (:func:`point_comparison`), ``inertial`` (:func:`inertial_comparison`) and
    ``chute_fits`` (the chute's point fits).
    """
    from granmix.studies.calibration.build import analyse_table
    from granmix.studies.calibration.config import cases

    chute = analyse_table(chute_cfg, chute_table)
    sel = chute["selected"].copy()
    sel["inertial_number"] = chute_inertial_number(sel, {c.id: c.scene for c in cases(chute_cfg)}, source=source)
    return {"points": point_comparison(heap_result["fits"], chute["fits"], c_l),
            "inertial": inertial_comparison(heap_result["selected"], sel, chute["fits"]), "chute_fits": chute["fits"]}
