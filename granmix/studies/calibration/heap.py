"""A coefficient set fitted where the model is used: in the flowing layers of bounded heaps.

Physics brief §7: the published calibration measures ``w_l / (gamma_dot d_s)`` against the
local ``c_l`` inside the heap's steady flowing layer. ``granmix calibrate measure-heap``
writes those bins (:func:`granmix.measure.heap_layer.measure_heap_run`) in the chute
table's columns; this module fits them exactly as the chute calibration does
(:func:`granmix.studies.calibration.build.analyse_table`: bin selection, the per-point
weighted fit of ``(1 - c_l)(C_1 + C_2 c_l)``, the polynomial surfaces in
``(ln R_d, ln R_rho)``, the surface, seed and sanity checks) and writes the set with its
provenance (:func:`build_heap_set`). The bins under the feed are left out first
(:func:`downstream_of`): the feed stream crosses the layer there.

The grid file (``workflow/config/heap-calibration.yaml``) says which case belongs to
which series; the bins of a case carry its id. Cases of the *check* series (by default
``check-40cm`` and ``check-40cm-map``: fitted points in the full-width heap) are not fitted into the surfaces;
:func:`width_checks` compares each with the fit of its point, because the grid's heaps are
half the source study's width and that choice has to be shown harmless.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from granmix.core.errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from granmix.grids.cases import Grid

__all__ = ["CHECK_SERIES", "WIDTH_CHECK_C_L", "OWN_FIT", "assign_roles", "feed_length_default", "grid_feed_length",
           "downstream_of", "analyse_heap_table", "width_checks", "own_fit_sets", "build_heap_set"]

#: The series whose cases check the grid's heap width instead of joining the fit: a case
#: run for the check alone, and two the 40 cm map shares (same overrides, same ids).
CHECK_SERIES: tuple[str, ...] = ("check-40cm", "check-40cm-map")

#: The local large-particle concentration at which :func:`width_checks` compares the
#: two widths' ``y = w_l / (gamma_dot d_s)`` (dimensionless): the feed the study's
#: anchors and the 40 cm map use, and where the full-width check's bins lie.
WIDTH_CHECK_C_L = 0.1

#: The name of every set :func:`own_fit_sets` makes: a case's own flowing-layer fit.
OWN_FIT = "own heap-layer fit"


def assign_roles(grid: "Grid", table: "pd.DataFrame", *, check_series: Sequence[str] = CHECK_SERIES,
                 source: str = "bins table") -> "pd.DataFrame":
    """The bins with ``role`` ``fit`` (a case of a fitted series) or ``check`` (a check series' case).

    Raises
    ------
    ConfigError
        When a check series is not in the grid, or a case of the table is not one of the
        grid's (naming the table, the case and the grid).
    """
    names = [s.name for s in grid.series]
    unknown = [s for s in check_series if s not in names]
    if unknown:
        raise ConfigError(f"{grid.source}: check series {unknown[0]!r} is not in the grid; allowed: {', '.join(names)}")
    role: dict[str, str] = {}
    for series in grid.series:
        for case in series.cases:
            role.setdefault(case.id, "check" if series.name in check_series else "fit")
    cases = table["case"].astype(str)
    stray = sorted(set(cases) - set(role))
    if stray:
        raise ConfigError(f"{source}: case {stray[0]!r} is not a case of grid {grid.name} ({grid.source}); "
                          "allowed: the bins of that grid's runs (`granmix cases GRID --ids`)")
    out = table.copy()
    out["role"] = cases.map(role)
    return out


def feed_length_default() -> float:
    """The scene schema's default ``geometry.feed_length`` (m): where the feed lands, by default."""
    from granmix.core.schema import load_schema, schema_defaults

    return float(schema_defaults(load_schema("scene"))["geometry"]["feed_length"])


def grid_feed_length(grid: "Grid") -> float:
    """The longest ``geometry.feed_length`` (m) of the grid's cases: the feed region to leave out."""
    return max(float(case.get("geometry.feed_length")) for series in grid.series for case in series.cases)


def downstream_of(table: "pd.DataFrame", x_min_m: float, *, source: str = "bins table") -> "pd.DataFrame":
    """The bins whose along-surface bin starts at or beyond ``x_min_m`` (m from the feed wall).

    The feed stream lands on the first centimetres of the heap (the scene's
    ``geometry.feed_length``, 0.02 m by default) and passes through the flowing layer
    there, so the normal velocities of the bins it crosses carry the arrival as well as
    the segregation. ``x_min_m = 0`` keeps every bin.

    Raises
    ------
    ConfigError
        When ``x_min_m`` is negative or leaves no along bin of the table (naming the table,
        the value and the allowed range).
    """
    x_lo = table["x_lo_m"].astype(float)
    starts = sorted(set(x_lo.round(9)))
    if not (x_min_m >= 0 and x_min_m <= starts[-1]):
        raise ConfigError(f"{source}: the along-bin cut x_min = {x_min_m!r} m leaves no along-surface bin; allowed: 0 to {starts[-1]:g} m "
                          f"(the start of the table's last along bin; its bins start at "
                          f"{', '.join(f'{s:g}' for s in starts)} m)")
    return table[x_lo >= x_min_m - 1e-9]


def analyse_heap_table(table: "pd.DataFrame", *, analysis: Mapping[str, Any] | None = None,
                       degree_R_d: int = 1, degree_R_rho: int = 1, x_min_m: float = 0.0,
                       source: str = "bins table") -> dict[str, Any]:
    """:func:`~granmix.studies.calibration.build.analyse_table` on heap bins with roles, plus ``widths``.

    ``analysis`` holds the bin selection (``min_solid_fraction``, ``min_shear_rate``,
    ``diffusion_correction``); default: the calibration schema's defaults. ``x_min_m``
    (m) leaves out the along bins that start nearer the feed wall (:func:`downstream_of`);
    the result's ``analysis`` records it as ``x_min_m``.
    """
    from granmix.core.schema import load_schema, schema_defaults
    from granmix.studies.calibration.build import analyse_table

    defaults = schema_defaults(load_schema("calibration"))["analysis"]
    cfg = {"analysis": {**defaults, **(analysis or {})},
           "surface": {"degree_R_d": degree_R_d, "degree_R_rho": degree_R_rho}}
    result = analyse_table(cfg, downstream_of(table, x_min_m, source=source))
    result["widths"] = width_checks(result["fits"])
    result["analysis"] = {**cfg["analysis"], "x_min_m": float(x_min_m)}
    return result


def width_checks(fits: "pd.DataFrame", c_l: float = WIDTH_CHECK_C_L) -> "pd.DataFrame":
    """Each ``check`` point fit against the ``fit`` of the same point, at local ``c_l``.

    One row per check point: ``y = (1 - c)(C_1 + C_2 c)`` of each fit at ``c = c_l`` with
    its error from the fit's covariance (``y_fit``, ``y_fit_se``, ``y_check``,
    ``y_check_se``; dimensionless), the difference in combined errors ``z`` and ``agree``
    (``|z| <= 2``). A check point without a fit point is listed with ``agree`` empty.
    """
    import pandas as pd

    from granmix.studies.calibration.compare import point_y

    def y_at(r: Any) -> tuple[float, float]:
        y, se = point_y(r, c_l)
        return float(y), float(se)

    base = {(r["R_d"], r["R_rho"]): r for _, r in fits[fits["role"] == "fit"].iterrows()}
    rows = []
    for _, r in fits[fits["role"] == "check"].iterrows():
        yc, ec = y_at(r)
        row: dict[str, Any] = {"R_d": r["R_d"], "R_rho": r["R_rho"], "c_l": c_l, "y_check": yc, "y_check_se": ec,
                               "y_fit": math.nan, "y_fit_se": math.nan, "z": math.nan, "agree": None}
        b = base.get((r["R_d"], r["R_rho"]))
        if b is not None:
            yf, ef = y_at(b)
            z = (yc - yf) / math.hypot(ec, ef)
            row.update(y_fit=yf, y_fit_se=ef, z=z, agree=bool(abs(z) <= 2))
        rows.append(row)
    columns = ["R_d", "R_rho", "c_l", "y_fit", "y_fit_se", "y_check", "y_check_se", "z", "agree"]
    return pd.DataFrame(rows, columns=columns)


def own_fit_sets(table: "pd.DataFrame", *, analysis: Mapping[str, Any] | None = None,
                 source: str = "bins table", x_min_m: float | None = None) -> dict[str, Any]:
    """Each case's own point fit of its heap bins, as a constant coefficient set with its errors.

    The bins of one run (``granmix calibrate measure-heap``), selected as :func:`analyse_heap_table`
    selects them (the calibration schema's ``analysis`` defaults unless ``analysis`` says
    otherwise) and fitted to ``(1 - c_l)(C_1 + C_2 c_l)`` as one calibration point is
    (:func:`~granmix.studies.calibration.fit.fit_point`, ``c_l`` errors carried). The set
    is a degree-0 polynomial named :data:`OWN_FIT` whose covariance is the fit's, the
    cross term of ``C_1`` with ``C_2`` included (scaled by ``sqrt(chi2/dof)`` where above 1), valid at the case's own ``R_d`` and
    ``R_rho`` over its fitted bins' ``c_l``. With it the continuum model predicts a heap
    from what its own layer measured: a miss then lies in the model's picture of the
    heap (depth, profile, feed zone), not in coefficients carried over from elsewhere.
    A case with fewer than three selected bins gets no set (said on stderr). The bins of
    the feed region are left out as the heap calibration leaves them out
    (:func:`downstream_of`): ``x_min_m`` (m) defaults to the scene schema's
    ``geometry.feed_length`` (:func:`feed_length_default`); 0 keeps every bin.
    """
    import datetime as dt
    import sys

    import numpy as np

    from granmix.core.schema import load_schema, schema_defaults
    from granmix.measure.layer import select_bins
    from granmix.model.coefficients import CoefficientSet, Validity
    from granmix.studies.calibration.fit import fit_point

    an = {**schema_defaults(load_schema("calibration"))["analysis"], **(analysis or {})}
    x_min = feed_length_default() if x_min_m is None else float(x_min_m)
    sel = select_bins(downstream_of(table, x_min, source=source), min_solid_fraction=an["min_solid_fraction"],
                      min_shear_rate=an["min_shear_rate"], diffusion_correction=an["diffusion_correction"],
                      flux_weights=an["flux_weights"])
    out: dict[str, Any] = {}
    for case in dict.fromkeys(table["case"].astype(str)):
        g = sel[sel["case"].astype(str) == case]
        if len(g) < 3:
            print(f"{source}: case {case}: {len(g)} bin(s) pass the selection, a fit needs 3; no own fit",
                  file=sys.stderr)
            continue
        f = fit_point(g["c_l"].to_numpy(), g["y_fit"].to_numpy(), g["y_fit_se"].to_numpy(), g["c_l_se"].to_numpy())
        R_d, R_rho = float(g["R_d"].iloc[0]), float(g["R_rho"].iloc[0])
        prov = {"source": f"{source}, case {case}",
                "method": f"one point fit of the case's own heap bins ({f.n} bins, chi2/dof {f.chi2_dof:.2f}"
                          + (f", along-surface bins from {x_min:g} m" if x_min > 0 else "")
                          + (", weighted by flux as well as error" if an["flux_weights"] else "") + ")",
                "date": dt.date.today().isoformat(), "engine": "the run's", "scene": f"the heap run of case {case}"}
        validity = Validity((R_d, R_d), (R_rho, R_rho), (float(f.c_range[0]), float(f.c_range[1])))
        out[case] = CoefficientSet.polynomial([[f.C_1]], [[f.C_2]], prov, validity, name=OWN_FIT,
                                              covariance=(np.array([[f.C_1_se**2]]), np.array([[f.C_2_se**2]]),
                                                          np.array([[f.cov[0, 1] * f.scale**2]])))
    return out


def _fit_options(an: Mapping[str, Any], degree_R_d: int, degree_R_rho: int, x_min_default: float) -> str:
    """The ``fit-heap`` options that reproduce a fit's selection and surface degrees (empty for the defaults)."""
    from granmix.core.schema import load_schema, schema_defaults

    defaults = schema_defaults(load_schema("calibration"))["analysis"]
    opts = ""
    if an["min_solid_fraction"] != defaults["min_solid_fraction"]:
        opts += f" --min-solid-fraction {an['min_solid_fraction']:g}"
    if an["min_shear_rate"] != defaults["min_shear_rate"]:
        opts += f" --min-shear-rate {an['min_shear_rate']:g}"
    if not math.isclose(an.get("x_min_m", 0.0), x_min_default, abs_tol=1e-12):
        opts += f" --x-min {an.get('x_min_m', 0.0):g}"
    if an.get("flux_weights", False):
        opts += " --flux-weights"
    if degree_R_d != 1:
        opts += f" --degree-R-d {degree_R_d}"
    if degree_R_rho != 1:
        opts += f" --degree-R-rho {degree_R_rho}"
    return opts


def build_heap_set(grid: "Grid", result: Mapping[str, Any], *, name: str, bins_name: str,
                   date: str | None = None,
                   engine: str = "LIGGGHTS-PUBLIC 3.8.0 (Debian package liggghts, Open MPI)") -> Any:
    """The heap-calibrated :class:`~granmix.model.coefficients.CoefficientSet` with its provenance.

    The validity range is the fitted points' ``R_d`` and ``R_rho`` span and the fitted
    bins' local ``c_l`` span. ``grid.source`` and ``bins_name`` are recorded relative to
    the working directory when they lie inside it, so the set names no directory of the
    machine it was made on.
    """
    import datetime as dt

    from granmix.model.coefficients import CoefficientSet, Validity
    from granmix.studies.calibration.build import relative_to_cwd

    s1, s2 = result["surfaces"]
    fits, sel = result["fits"], result["selected"]
    fit_rows, fit_bins = fits[fits["role"] == "fit"], sel[sel["role"] == "fit"]
    validity = Validity(
        (float(fit_rows["R_d"].min()), float(fit_rows["R_d"].max())),
        (float(fit_rows["R_rho"].min()), float(fit_rows["R_rho"].max())),
        (round(float(fit_bins["c_l"].min()), 3), round(float(fit_bins["c_l"].max()), 3)),
        float("inf"),
    )
    grid_name, bins = relative_to_cwd(grid.source), relative_to_cwd(bins_name)
    an = result["analysis"]
    points = "; ".join(
        f"(R_d={r.R_d:g}, R_rho={r.R_rho:g}): C_1={r.C_1:.4f}+-{r.C_1_se:.4f}, C_2={r.C_2:.4f}+-{r.C_2_se:.4f}, "
        f"chi2/dof={r.chi2_dof:.2f}, {r.n} bins" for r in fit_rows.itertuples())
    widths = "; ".join(
        f"(R_d={r.R_d:g}, R_rho={r.R_rho:g}): y={r.y_check:.4f}+-{r.y_check_se:.4f} against {r.y_fit:.4f}+-{r.y_fit_se:.4f}"
        f" (z={r.z:+.1f})" for r in result["widths"].itertuples()) or "none"
    s1_deg, s2_deg = s1.a.shape[0] - 1, s1.a.shape[1] - 1
    prov = {
        "source": f"granmix heap calibration {grid.name} ({grid_name}), bins {bins}",
        "method": (
            "Per point: w_l/(gamma_dot d_s) against local c_l in bins along and normal to the fitted free surface "
            "of the steady flowing layer of bounded heaps (granmix calibrate measure-heap: bins one large diameter "
            "deep from the surface, from each run's steady start, errors from time blocks), both feeds of a point "
            f"pooled; bins with solid fraction >= {an['min_solid_fraction']:g} and shear rate >= "
            f"{an['min_shear_rate']:g} of the run's largest"
            + (f", in along-surface bins starting {an['x_min_m']:g} m or more from the feed wall (the feed region "
               "left out)" if an.get("x_min_m", 0.0) > 0 else ", in every along-surface bin")
            + ", fitted to (1 - c_l)(C_1 + C_2 c_l) by weighted linear least squares"
            + (" (weights: the bin's error and its share of the along flux, solid fraction times speed)"
               if an.get("flux_weights", False) else "")
            + ", errors scaled by sqrt(chi2/dof) where above 1"
            + (", diffusion part added back" if an["diffusion_correction"] else "")
            + f". Surfaces: weighted polynomials of degree {s1_deg} in ln R_d and {s2_deg} in ln R_rho."
        ),
        "date": date or dt.date.today().isoformat(),
        "engine": engine,
        "scene": f"granmix heap preset {grid.scene} with the grid's overrides ({grid_name})",
        "notes": (
            f"Width check at local c_l = {WIDTH_CHECK_C_L:g}, full-width heap against the fit: {widths}. "
            f"Regenerate: the runs and measure-heap as the header of {grid_name} gives them (series by series, so "
            f"that a check case another grid shares runs once, in that grid's results), then "
            f"granmix calibrate fit-heap {grid_name} {bins} -o {name}.yaml{_fit_options(an, s1_deg, s2_deg, grid_feed_length(grid))} "
            f"(the fit alone from the committed bins table needs only this last step). Point fits: {points}."
        ),
    }
    return CoefficientSet.polynomial(s1.a, s2.a, prov, validity, name=name, covariance=(s1.cov, s2.cov))

