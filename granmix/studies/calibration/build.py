"""From a measurement table to a coefficient set: analysis, sensitivity, physics anchors, provenance.

:func:`analyse_table` runs the whole fit of a calibration on its per-bin table (the
selection of :func:`granmix.measure.layer.select_bins`, the point fits and surfaces of
:mod:`granmix.studies.calibration.fit`, their checks, :func:`sensitivity` to the
selection and the physics brief's anchors, :func:`sanity_checks`); :func:`build_set`
turns the result into a :class:`granmix.model.coefficients.CoefficientSet` valid over
the calibrated range only, with its provenance.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from granmix.measure.layer import DIFFUSION_A, select_bins
from granmix.studies.calibration.config import fit_points
from granmix.studies.calibration.fit import Surface, fit_surfaces, fit_table, seed_checks, surface_checks

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

#: Prefactor of the size-only percolation anchor S = 0.26 d_s ln R_d (physics brief §3).
PERCOLATION_ANCHOR = 0.26


def analyse_table(cfg: Mapping[str, Any], table: "pd.DataFrame") -> dict[str, Any]:
    """Selection, per-point fits, surfaces and checks from a measurement table.

    Returns
    -------
    dict
        ``selected`` (rows used), ``fits`` (:func:`fit_table`), ``surfaces``
        (``(C_1, C_2)`` :class:`Surface`), ``checks`` (:func:`surface_checks`),
        ``seeds`` (:func:`seed_checks`) and ``sanity`` (:func:`sanity_checks`).
    """
    an, su = cfg["analysis"], cfg["surface"]
    sel = select_bins(table, min_solid_fraction=an["min_solid_fraction"], min_shear_rate=an["min_shear_rate"],
                      diffusion_correction=an["diffusion_correction"], flux_weights=an.get("flux_weights", False))
    fits = fit_table(sel)
    s1, s2 = fit_surfaces(fits, degree_R_d=su["degree_R_d"], degree_R_rho=su["degree_R_rho"])
    return {
        "selected": sel, "fits": fits, "surfaces": (s1, s2),
        "checks": surface_checks(fits, sel, s1, s2), "seeds": seed_checks(fits),
        "sanity": sanity_checks(fits, s1, s2),
        "sensitivity": sensitivity(table, an),
    }


def sensitivity(table: "pd.DataFrame", analysis: Mapping[str, Any]) -> "pd.DataFrame":
    """Point fits of the ``fit`` role under other selections: the chosen one, without the
    diffusion correction, and with the flowing-layer threshold raised to 0.25 of the
    largest shear rate (only the faster-sheared bins)."""
    import pandas as pd

    variants = [
        ("as configured", dict(analysis)),
        ("no diffusion correction", {**analysis, "diffusion_correction": False}),
        ("shear rate >= 0.25 of largest", {**analysis, "min_shear_rate": 0.25}),
    ]
    parts = []
    for label, an in variants:
        sel = select_bins(table[table["role"] == "fit"], min_solid_fraction=an["min_solid_fraction"],
                          min_shear_rate=an["min_shear_rate"], diffusion_correction=an["diffusion_correction"],
                          flux_weights=an.get("flux_weights", False))
        f = fit_table(sel)
        f.insert(0, "selection", label)
        parts.append(f)
    return pd.concat(parts, ignore_index=True)


def sanity_checks(fits: "pd.DataFrame", s1: Surface, s2: Surface) -> list[dict[str, Any]]:
    """The physics brief's qualitative anchors, evaluated (not imposed).

    - at ``R_rho = 1`` large particles rise at all concentrations: ``C_1 > 0`` and
      ``C_1 + C_2 > 0`` (per fitted point, with the number of errors);
    - size-only magnitude: ``C_1`` at ``R_rho = 1`` against ``0.26 ln R_d``;
    - ``R_d = 1.5``, ``c_l = 0.1``: rise at ``R_rho = 1``, near-mixed at 2, sink at 3,
      from the surfaces (value and error of ``w_l / (gamma_dot d_s)``).
    """
    out: list[dict[str, Any]] = []
    f = fits[(fits["role"] == "fit") & np.isclose(fits["R_rho"], 1.0)]
    for _, r in f.iterrows():
        s_sum = math.sqrt(r["C_1_se"] ** 2 + r["C_2_se"] ** 2 + 2 * r["cov_12"])
        anchor = PERCOLATION_ANCHOR * math.log(r["R_d"])
        out.append({"check": f"R_rho=1, R_d={r['R_d']:g}: C_1 > 0", "value": r["C_1"], "error": r["C_1_se"], "pass": bool(r["C_1"] > 0)})
        out.append({"check": f"R_rho=1, R_d={r['R_d']:g}: C_1 + C_2 > 0", "value": r["C_1"] + r["C_2"], "error": s_sum,
                    "pass": bool(r["C_1"] + r["C_2"] > 0)})
        out.append({"check": f"R_rho=1, R_d={r['R_d']:g}: C_1 / (0.26 ln R_d)", "value": r["C_1"] / anchor,
                    "error": r["C_1_se"] / anchor, "pass": None})
    c = 0.1
    for R_rho, want in ((1.0, "rising"), (2.0, "mixed"), (3.0, "sinking")):
        c1, e1 = (float(v) for v in s1.predict(1.5, R_rho))
        c2, e2 = (float(v) for v in s2.predict(1.5, R_rho))
        y = (1 - c) * (c1 + c2 * c)
        e = (1 - c) * math.hypot(e1, c * e2)
        if abs(y) <= 2 * e:
            got = "mixed"
        else:
            got = "rising" if y > 0 else "sinking"
        out.append({"check": f"R_d=1.5, c_l=0.1, R_rho={R_rho:g}: expect {want}", "value": y, "error": e, "pass": got == want, "got": got})
    return out


def relative_to_cwd(path: str | os.PathLike[str]) -> str:
    """``path`` relative to the working directory when it is absolute and inside it, else as given.

    A coefficient set's provenance names its inputs this way, so it names no directory of
    the machine it was made on.
    """
    p = os.fspath(path)
    if os.path.isabs(p) and not os.path.relpath(p).startswith(".."):
        return Path(os.path.relpath(p)).as_posix()
    return p


def build_set(cfg: Mapping[str, Any], result: Mapping[str, Any], *, config_name: str, costs: "pd.DataFrame | None" = None,
              date: str | None = None, engine: str = "LIGGGHTS-PUBLIC 3.8.0 (Debian package liggghts, Open MPI)") -> Any:
    """The coefficient set (:class:`granmix.model.coefficients.CoefficientSet`) with its provenance.

    The surfaces are the polynomial fits; the validity range is the calibrated one:
    the fit grid's ``R_d`` and ``R_rho`` span and the fitted local ``c_l`` span.
    ``config_name`` is recorded relative to the working directory when it lies inside
    it, so that a set carries no directory of the machine it was made on.
    """
    import datetime as dt

    config_name = relative_to_cwd(config_name)

    from granmix.scenes.chute import load_chute
    from granmix.model.coefficients import CoefficientSet, Validity

    s1, s2 = result["surfaces"]
    sel = result["selected"]
    fitsel = sel[sel["role"] == "fit"]
    # A grid without its excluded corner is valid only up to the largest fitted mass ratio.
    heaviest = max(float(b) * float(a) ** 3 for a, b in fit_points(cfg)) if cfg["fit"].get("exclude") else float("inf")
    validity = Validity(
        (float(min(cfg["fit"]["R_d"])), float(max(cfg["fit"]["R_d"]))),
        (float(min(cfg["fit"]["R_rho"])), float(max(cfg["fit"]["R_rho"]))),
        (round(float(fitsel["c_l"].min()), 3), round(float(fitsel["c_l"].max()), 3)),
        heaviest,
    )
    scene = load_chute(cfg["scene"])
    g, an = scene["geometry"], cfg["analysis"]
    fits = result["fits"]
    table = "; ".join(
        f"(R_d={r.R_d:g}, R_rho={r.R_rho:g}): C_1={r.C_1:.4f}+-{r.C_1_se:.4f}, C_2={r.C_2:.4f}+-{r.C_2_se:.4f}, chi2/dof={r.chi2_dof:.2f}"
        for r in fits[fits["role"] == "fit"].itertuples()
    )
    cost = ""
    if costs is not None and not costs.empty:
        cost = (f" {len(costs)} runs, {costs['wall_time_s'].sum() / 3600:.2f} h of wall time in total on "
                f"{int(costs['ranks'].max())} rank(s) each (median {costs['wall_time_s'].median():.0f} s per run).")
    prov = {
        "source": f"granmix calibration {cfg['name']} ({config_name})",
        "method": (
            "Per point: w_l/(gamma_dot d_s) against local c_l in bins normal to the base of periodic-chute runs "
            f"(bins of {an['bin_width']:g} d_l, windows of {an['window']:g} s from t = {an['t_start']:g} s, errors from "
            f"{an['block']:g} s blocks; bins with solid fraction >= {an['min_solid_fraction']:g} and shear rate >= "
            f"{an['min_shear_rate']:g} of the run's largest), fitted to (1 - c_l)(C_1 + C_2 c_l) by weighted linear least "
            "squares, errors scaled by sqrt(chi2/dof) where above 1"
            + (f", Fickian part A gamma_dot dbar^2 (dc/dz)/c with A = {DIFFUSION_A:g} added back" if an["diffusion_correction"] else "")
            + f". Surfaces: weighted polynomials of degree {cfg['surface']['degree_R_d']} in ln R_d and "
            f"{cfg['surface']['degree_R_rho']} in ln R_rho through the point values."
        ),
        "date": date or dt.date.today().isoformat(),
        "engine": engine,
        "scene": (
            f"granmix chute (templates/chute.liggghts.j2, workflow/schemas/chute.schema.yaml): periodic length "
            f"{g['length']:g} d_l, gap {g['gap']:g} d_l, bed {g['depth']:g} d_l on a base of frozen d_s spheres, "
            f"{g['angle']:g} degrees, d_s = {scene['species']['d_s']:g} m, rho_s = {scene['species']['rho_s']:g} kg/m^3, "
            f"t_c = {scene['contacts']['t_c']:g} s, e = {scene['contacts']['restitution']:g}, mu = {scene['contacts']['friction']:g}, "
            f"dt = t_c/{scene['run']['steps_per_collision']}, {scene['run']['duration']:g} s of flow per run"
        ),
        "notes": (
            f"Grid R_d {cfg['fit']['R_d']} x R_rho {cfg['fit']['R_rho']}"
            + (f" without {cfg['fit']['exclude']}" if cfg["fit"].get("exclude") else "")
            + f", initial c_l {cfg['c_l']}, seeds {cfg['seeds']}; "
            f"held out {cfg['held_out']}; seed repeat {cfg['seed_repeat'].get('points', [])} with seeds "
            f"{cfg['seed_repeat'].get('seeds', [])}.{cost} Regenerate: granmix calibrate run {config_name} -w WORKDIR && "
            f"granmix calibrate measure {config_name} -w WORKDIR -o {cfg['name']}.bins.csv && granmix calibrate fit "
            f"{config_name} {cfg['name']}.bins.csv -o {cfg['name']}.yaml (the fit alone from the shipped bins table needs "
            f"only the last step). Point fits: {table}."
        ),
    }
    return CoefficientSet.polynomial(s1.a, s2.a, prov, validity, name=cfg["name"], covariance=(s1.cov, s2.cov))
