"""A coefficient set's validation against the heap DEM, written into its provenance.

``granmix validate --record SET`` puts what the validation found for ``SET`` into the
set's ``provenance.validation`` (docs/coefficients.md): the RMS of (model - DEM) ``xbar_l``
over all heap cases and over the 40 cm ones, per speed profile, the density ratio at
which the set's model and the DEM cross from rising to sinking at feed ``c_l = 0.1`` for
each size ratio and heap width, and the files of the figures. A set carries the evidence
of how well it predicts granmix's own heaps wherever it is used, and the record is
regenerated with the validation rather than written by hand.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from granmix.model.coefficients import CoefficientSet

__all__ = ["RECORD_C_L", "validation_record", "with_validation"]

#: Feed concentration whose crossings the record quotes (the source study's map, the 40 cm map).
RECORD_C_L = 0.1


def _bound(v: float) -> str:
    return f"{float(v):.2f}" if math.isfinite(float(v)) else "open"


def _interval(r: "pd.Series") -> str:
    """The DEM crossing's 2-se interval, an open side written as such."""
    return f"{_bound(r['R_rho_dem_lo'])}-{_bound(r['R_rho_dem_hi'])}"


def validation_record(name: str, rms: "pd.DataFrame", crossings: "pd.DataFrame",
                      figures: Mapping[str, str | Path], date: str) -> str:
    """The text of ``provenance.validation`` for set ``name`` from one validation's tables.

    Parameters
    ----------
    name : str
        The set's name as the validation tables give it (``coefficients`` column).
    rms : DataFrame
        ``rms.csv`` of :func:`granmix.studies.validation.write_validation` (RMS of
        ``xbar_l``, dimensionless; ``min_width_m`` in m).
    crossings : DataFrame
        ``crossings.csv`` of the same validation (density ratios, dimensionless).
    figures : mapping
        Label to path of the figures the validation drew (written as given).
    date : str
        ISO date of the validation.

    Returns
    -------
    str

    Raises
    ------
    ConfigError
        When the tables hold no row of set ``name`` (it was not validated).
    """
    from granmix.core.errors import ConfigError

    mine = rms[rms["coefficients"] == name]
    if mine.empty:
        raise ConfigError(f"validate --record {name}: the set was not validated in this run; allowed: "
                          f"{', '.join(sorted(set(rms['coefficients'])))}")
    parts = [f"granmix validate, {date}."]
    for profile, g in mine.groupby("profile", sort=True):
        cells = []
        for _, r in g.sort_values("min_width_m").iterrows():
            where = "all heap cases" if float(r["min_width_m"]) <= 0 else f"the {float(r['min_width_m']) * 100:g} cm cases"
            cells.append(f"{float(r['rms']):.3f} over {where} ({int(r['cases'])}, mean difference "
                         f"{float(r['mean_difference']):+.3f})")
        parts.append(f"RMS(model - DEM) xbar_l, {profile} profile: " + "; ".join(cells) + ".")
    from granmix.studies.validation import model_label

    rows = crossings[(crossings["model"] == model_label(name, "linear")) & (crossings["c_l"] == RECORD_C_L)]
    cells = []
    for _, r in rows.sort_values(["width_m", "R_d"]).iterrows():
        dem = (f"DEM {float(r['R_rho_dem']):.2f} ({_interval(r)})" if math.isfinite(float(r["R_rho_dem"]))
               else f"DEM {r['note']} (interval {_interval(r)})")
        model = f"{float(r['R_rho_model']):.2f}" if math.isfinite(float(r["R_rho_model"])) else "none"
        cells.append(f"R_d {float(r['R_d']):g} at {float(r['width_m']) * 100:g} cm: {dem}, set {model}")
    if cells:
        parts.append(f"Crossing density ratio at feed c_l = {RECORD_C_L:g} (linear profile): " + "; ".join(cells) + ".")
    parts.append("Figures: " + ", ".join(f"{k} {v}" for k, v in figures.items()) + ".")
    return " ".join(parts)


def with_validation(cs: "CoefficientSet", text: str) -> "CoefficientSet":
    """A copy of ``cs`` whose ``provenance.validation`` is ``text`` (the rest unchanged)."""
    import copy

    out = copy.copy(cs)
    out.provenance = {**cs.provenance, "validation": text}
    return out
