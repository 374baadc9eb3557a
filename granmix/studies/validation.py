"""The continuum model against granmix's own DEM heaps, case by case (docs/validation.md).

:func:`validate_runs` reads each analysed heap run directory (its resolved scene and
``metrics.json``), predicts its deposit with the continuum model
(:func:`granmix.model.continuum.solve_heap`) for each coefficient set, using the
flowing-layer depth the analysis measured in that run (``flowing_layer.delta_m``; the
model's 5 ``d_l`` only where a run has none), and tabulates predicted against measured
``xbar_l``. :func:`rms_by_set` summarises the table; :func:`write_validation` writes
``cases.csv``, ``rms.csv`` and the scatter figure.

Run directories do not outlive the machine that ran them; the committed ``cases.csv``
does. :func:`previous_cases` reads the DEM side of its rows back (every row holds what a
prediction needs: ``d_s_m``, ``q_m2_s``, ``width_m``, the depth and where it came from),
so a later session predicts every earlier case again, for every set, next to its own runs.

Each case is predicted with the linear speed profile of physics brief §6 and, on
request, with an exponential one (:mod:`granmix.model.profiles`) whose e-folding length
follows from the run's own surface speed and the speed threshold its depth was measured
at (``l = 1 / ln(u_s / v_th)``); ``model`` names the pair (set, profile) a row belongs to.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from granmix.core.errors import AnalysisError, ConfigError
from granmix.core.io import make_dirs, read_csv_table, write_text_atomic

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from granmix.model.coefficients import CoefficientSet
    from granmix.model.profiles import SpeedProfile

#: Columns of the validation table, one row per heap case and coefficient set.
COLUMNS: tuple[str, ...] = ("case", "scene", "R_d", "R_rho", "c_l", "width_m", "duration_s", "xbar_l_dem",
                            "xbar_l_dem_se", "dem_class", "xbar_l_model", "xbar_l_model_se", "coefficients", "delta_m",
                            "delta_source",
                            "d_s_m", "q_m2_s", "surface_speed_m_s", "threshold_m_s", "profile", "decay", "model",
                            "run_dir")

#: Speed profiles :func:`validate_runs` can predict with.
PROFILES: tuple[str, ...] = ("linear", "exponential")

#: Columns :func:`previous_cases` needs of an earlier table (the DEM side of a case).
_DEM_COLUMNS: tuple[str, ...] = ("case", "scene", "R_d", "R_rho", "c_l", "width_m", "duration_s", "xbar_l_dem",
                                 "xbar_l_dem_se", "dem_class", "delta_m", "delta_source", "d_s_m", "q_m2_s", "surface_speed_m_s",
                                 "threshold_m_s", "run_dir")


def _dem_case(rundir: Path) -> dict[str, Any] | None:
    """The DEM side of one run directory, or None (said on stderr) when it is not an analysed heap."""
    from granmix.core.ids import case_id
    from granmix.runs.rundir import load_run, read_metrics, read_scene_doc

    try:
        scene, _ = load_run(rundir)
    except Exception as err:  # noqa: BLE001 - any unreadable directory is skipped, named
        print(f"validate: {rundir}: not a run directory ({err}); left out", file=sys.stderr)
        return None
    if read_scene_doc(rundir).get("scene_type", "heap") != "heap":
        print(f"validate: {rundir}: not a heap run; left out", file=sys.stderr)
        return None
    m = read_metrics(rundir, missing_ok=True)
    if not isinstance(m.get("xbar_l"), (int, float)):
        print(f"validate: {rundir}: no xbar_l in metrics.json (run `granmix analyse {rundir}`); left out", file=sys.stderr)
        return None
    layer = m.get("flowing_layer") or {}
    sp, geo, feed, run = scene["species"], scene["geometry"], scene["feed"], scene["run"]
    return {"case": case_id(scene), "scene": scene.get("name", ""), "R_d": float(sp["R_d"]), "R_rho": float(sp["R_rho"]),
            "c_l": float(feed["c_l"]), "width_m": float(geo["width"]), "duration_s": float(m.get("simulated_time_s", run["duration"])),
            "xbar_l_dem": float(m["xbar_l"]), "xbar_l_dem_se": float(m.get("xbar_l_se") or float("nan")),
            "dem_class": m.get("class", ""), "d_s_m": float(sp["d_s"]), "q_m2_s": float(feed["q"]),
            "delta_measured": layer.get("delta_m"), "surface_speed_m_s": layer.get("surface_speed_m_s", float("nan")),
            "threshold_m_s": layer.get("threshold_m_s", float("nan")), "run_dir": str(rundir)}


def previous_cases(path: str | Path) -> list[dict[str, Any]]:
    """The DEM side of every case of an earlier ``cases.csv``, one per case id, in table order.

    A depth the earlier table took from a measurement stays measured; a fallback depth
    is recomputed as such. Every column of a DEM case must be there.

    Raises
    ------
    ConfigError
        When the table cannot be read, lacks a column, or gives one case two DEM results.
    """
    import pandas as pd

    table = read_csv_table(path, _DEM_COLUMNS, what="earlier validation table",
                           writer="a cases.csv `granmix validate` wrote", dtype={"case": str})
    out: dict[str, dict[str, Any]] = {}
    for rec in table.to_dict("records"):
        c = {k: rec[k] for k in _DEM_COLUMNS}
        c["dem_class"] = "" if pd.isna(c["dem_class"]) else c["dem_class"]
        c["delta_measured"] = float(rec["delta_m"]) if rec["delta_source"] == "measured" else None
        old = out.get(c["case"])
        if old is not None and (old["xbar_l_dem"], old["delta_measured"]) != (c["xbar_l_dem"], c["delta_measured"]):
            raise ConfigError(f"{path}: case {c['case']}: xbar_l_dem is {c['xbar_l_dem']!r} in one row and "
                              f"{old['xbar_l_dem']!r} in another; allowed: one DEM result per case")
        out.setdefault(c["case"], c)
    return list(out.values())


#: Columns :func:`accuracy_cases` needs of an accuracy study's table.
_ACCURACY_COLUMNS: tuple[str, ...] = ("run", "heap", "duration_s", "xbar_l", "uncertainty", "class")


def accuracy_cases(study_file: str | Path, table_file: str | Path) -> list[dict[str, Any]]:
    """The DEM side of every run of an accuracy study's committed table (``docs/accuracy``).

    The accuracy study analyses each run at several end times; a case is a run at its
    longest analysed one, with the study's resolved scene (its size, feed and heap) from
    ``study_file``. The table carries no flowing-layer depth, so these cases are predicted
    with the model's own (``delta_source`` says so). Runs the study made below the scene
    limits (``study_only``, e.g. ``N = 10``) and rows without an ``xbar_l`` are left out.

    Raises
    ------
    ConfigError
        When the table cannot be read, lacks a column, or names a run the study does not have.
    """
    import math

    from granmix.core.ids import case_id
    from granmix.studies.accuracy.study import load_study

    study = load_study(study_file)
    table = read_csv_table(table_file, _ACCURACY_COLUMNS, what="accuracy table",
                           writer="an accuracy.csv `granmix accuracy report` wrote")
    out = []
    for run_name, rows in table[table["xbar_l"].notna()].groupby("run", sort=False):
        try:
            spec = study.run(str(run_name))
        except ConfigError as err:
            raise ConfigError(f"{table_file}: run {run_name!r} in column run: {err}") from None
        if spec.study_only:
            continue
        r = rows.loc[rows["duration_s"].idxmax()]
        sp, geo, feed = spec.scene["species"], spec.scene["geometry"], spec.scene["feed"]
        se = float(r["uncertainty"])
        out.append({"case": case_id(spec.scene), "scene": str(r["heap"]), "R_d": float(sp["R_d"]),
                    "R_rho": float(sp["R_rho"]), "c_l": float(feed["c_l"]), "width_m": float(geo["width"]),
                    "duration_s": float(r["duration_s"]), "xbar_l_dem": float(r["xbar_l"]),
                    "xbar_l_dem_se": se if math.isfinite(se) else float("nan"),
                    "dem_class": "" if not isinstance(r["class"], str) else r["class"],
                    "d_s_m": float(sp["d_s"]), "q_m2_s": float(feed["q"]), "delta_measured": None,
                    "surface_speed_m_s": float("nan"), "threshold_m_s": float("nan"),
                    "run_dir": f"{Path(table_file).as_posix()}: run {run_name} at {float(r['duration_s']):g} s (gone)"})
    return out


def model_label(set_name: str, profile: str) -> str:
    """The ``model`` of the validation tables: a coefficient set with the speed profile it was used with."""
    return f"{set_name}, {profile}"


def validate_runs(run_dirs: Sequence[str | Path], coefficient_sets: Sequence["str | CoefficientSet"],
                  previous: str | Path | None = None, profiles: Sequence[str] = ("linear",),
                  accuracy: Sequence[tuple[str | Path, str | Path]] = (),
                  own_fits: Mapping[str, "CoefficientSet"] | None = None) -> "pd.DataFrame":
    """One row per analysed heap run, coefficient set and speed profile (columns :data:`COLUMNS`).

    ``previous`` is an earlier ``cases.csv``: its cases join the table (predicted
    afresh) unless a run directory given holds the same case, which then wins.
    ``profiles`` are names of :data:`PROFILES`; an exponential prediction needs the
    run's surface speed and threshold (a case without them gets NaN, said on stderr).
    ``accuracy`` holds pairs (study file, its committed table): their runs join as cases
    (:func:`accuracy_cases`) unless a run directory or the earlier table has the case.
    ``coefficient_sets`` holds shipped names, paths or sets already loaded.
    ``own_fits`` maps case ids to their own flowing-layer fits
    (:func:`granmix.studies.calibration.heap.own_fit_sets`): each such case gets rows of
    that set too, after the named sets' rows.

    Raises
    ------
    AnalysisError
        When neither a directory nor the earlier table gives a case.
    """
    import pandas as pd

    from granmix.model.coefficients import load_coefficients, shipped_or_path
    from granmix.scenes.heap import FLOW_LAYER_DEPTH_D_L

    bad = [p for p in profiles if p not in PROFILES]
    if bad:
        raise ConfigError(f"validate: profile {bad[0]!r}; allowed: {', '.join(PROFILES)}")
    dem, seen = [], set()
    for c in (_dem_case(Path(d)) for d in run_dirs):
        if c is None:
            continue
        if c["case"] in seen:  # the same scene analysed twice (a copy or a link): count it once
            print(f"validate: {c['run_dir']}: case {c['case']} is already in the table; left out", file=sys.stderr)
            continue
        seen.add(c["case"])
        dem.append(c)
    earlier = previous_cases(previous) if previous is not None else []
    for c in earlier + [c for study, table in accuracy for c in accuracy_cases(study, table)]:
        if c["case"] not in seen:
            seen.add(c["case"])
            dem.append(c)
    if not dem:
        raise AnalysisError(f"none of the {len(run_dirs)} directories is an analysed heap run")
    rows = []
    sets = [n if not isinstance(n, str) else load_coefficients(shipped_or_path(n)) for n in coefficient_sets]
    own = own_fits or {}
    jobs = [(cs, k, c) for cs in sets for k in profiles for c in dem]
    jobs += [(own[c["case"]], k, c) for k in profiles for c in dem if c["case"] in own]
    for cs, kind, c in jobs:
        measured = c["delta_measured"]
        delta = float(measured) if isinstance(measured, (int, float)) and measured > 0 else FLOW_LAYER_DEPTH_D_L * c["R_d"] * c["d_s_m"]
        try:
            model, model_se, decay = _prediction(c, cs, kind, delta)
        except Exception as err:  # noqa: BLE001 - a point the model refuses is a row that says so
            print(f"validate: {c['run_dir']}: {cs.name} ({kind}) gives no prediction ({err})", file=sys.stderr)
            model = model_se = decay = float("nan")
        rows.append({**{k: c[k] for k in COLUMNS if k in c}, "xbar_l_model": model, "xbar_l_model_se": model_se,
                     "coefficients": cs.name,
                     "delta_m": delta, "delta_source": "measured" if delta == measured else f"{FLOW_LAYER_DEPTH_D_L:g} d_l",
                     "profile": kind, "decay": decay, "model": model_label(cs.name, kind)})
    return pd.DataFrame(rows, columns=list(COLUMNS))


def _prediction(case: dict[str, Any], cs: "CoefficientSet", kind: str, delta: float) -> tuple[float, float, float]:
    """The model's ``xbar_l`` of one case, its error from the set's coefficients, and the profile's decay.

    The error propagates the set's surface errors at the case's ratios
    (:meth:`~granmix.model.coefficients.CoefficientSet.evaluate_se`) by central
    differences: ``C_1`` and ``C_2`` each moved by one error, the two effects ``d_1``,
    ``d_2`` combined as ``sqrt(d_1^2 + d_2^2 + 2 rho d_1 d_2)`` with the set's correlation
    ``rho`` of ``C_1`` with ``C_2`` at the case's ratios
    (:meth:`~granmix.model.coefficients.CoefficientSet.evaluate_correlation`: 0 for surfaces
    fitted apart, whose cross-covariance is not known). NaN for a set without errors.
    """
    import numpy as np

    from granmix.model import continuum

    profile = _profile(kind, case)

    def xbar(coefficients: "CoefficientSet") -> float:
        sol = continuum.solve_heap(np.array([case["R_d"]]), np.array([case["R_rho"]]), np.array([case["c_l"]]),
                                   coefficients, L=case["width_m"], delta=delta, d_s=case["d_s_m"], q=case["q_m2_s"],
                                   warn=False, profile=profile)
        return 0.5 + float(sol.offset[0])

    model = xbar(cs)
    se = float("nan")
    if cs.has_errors:
        se_1, se_2 = (float(v) for v in cs.evaluate_se(case["R_d"], case["R_rho"]))
        d_1 = 0.5 * (xbar(cs.shifted(dC_1=se_1)) - xbar(cs.shifted(dC_1=-se_1)))
        d_2 = 0.5 * (xbar(cs.shifted(dC_2=se_2)) - xbar(cs.shifted(dC_2=-se_2)))
        rho = float(cs.evaluate_correlation(case["R_d"], case["R_rho"]))
        se = float(np.sqrt(max(d_1 * d_1 + d_2 * d_2 + 2.0 * rho * d_1 * d_2, 0.0)))
    return model, se, float("nan") if profile.decay is None else profile.decay


def _profile(kind: str, case: dict[str, Any]) -> "SpeedProfile":
    """The speed profile ``kind`` of one case (an exponential's length from its own speeds)."""
    from granmix.model.profiles import decay_from_threshold, exponential, linear

    if kind == "linear":
        return linear()
    return exponential(decay_from_threshold(float(case["surface_speed_m_s"]), float(case["threshold_m_s"])))


def rms_by_set(table: "pd.DataFrame", *, min_width_m: float = 0.0) -> "pd.DataFrame":
    """RMS of (model - DEM) ``xbar_l`` per model (set and profile) over the cases at least ``min_width_m`` wide."""
    import numpy as np
    import pandas as pd

    rows = []
    part = table[table["width_m"] >= min_width_m - 1e-12]
    for name, g in part.groupby("model", sort=True):
        diff = (g["xbar_l_model"] - g["xbar_l_dem"]).to_numpy(dtype=float)
        ok = np.isfinite(diff)
        rows.append({"model": name, "coefficients": g["coefficients"].iloc[0], "profile": g["profile"].iloc[0],
                     "cases": int(ok.sum()), "min_width_m": min_width_m,
                     "rms": float(np.sqrt(np.mean(diff[ok] ** 2))) if ok.any() else float("nan"),
                     "mean_difference": float(np.mean(diff[ok])) if ok.any() else float("nan")})
    return pd.DataFrame(rows)


def write_validation(table: "pd.DataFrame", out_dir: str | Path,
                     sets: Mapping[str, "CoefficientSet"] | None = None) -> dict[str, Path]:
    """Write ``cases.csv``, ``rms.csv`` (all cases, and the 40 cm ones), ``validation.png`` and
    ``crossings.csv`` (each row of two or more density ratios: the DEM's and each model's
    crossing, :mod:`granmix.studies.crossings`) into ``out_dir``.

    ``sets`` maps the table's ``coefficients`` names to the sets that made them (a set read
    from a file is named by its own ``name``, not by the path); a name it lacks is loaded
    as a shipped set or a path."""
    import pandas as pd

    from granmix.figures.plots import save_figure
    from granmix.figures.validation import validation_scatter

    from granmix.model.coefficients import load_coefficients, shipped_or_path
    from granmix.studies.crossings import crossings_table, dem_points

    out = make_dirs(Path(out_dir))
    paths = {"cases": out / "cases.csv", "rms": out / "rms.csv", "figure": out / "validation.png",
             "crossings": out / "crossings.csv", "points": out / "points.csv"}
    write_text_atomic(paths["cases"], table.to_csv(index=False, float_format="%.6g"))
    rms = pd.concat([rms_by_set(table), rms_by_set(table, min_width_m=0.4)], ignore_index=True)
    write_text_atomic(paths["rms"], rms.to_csv(index=False, float_format="%.6g"))
    save_figure(validation_scatter(table), paths["figure"])
    from granmix.studies.calibration.heap import OWN_FIT

    given = dict(sets or {})
    used = {n: given[n] if n in given else load_coefficients(shipped_or_path(n))
            for n in sorted(set(table["coefficients"]) - {OWN_FIT})}
    write_text_atomic(paths["crossings"], crossings_table(table, used).to_csv(index=False, float_format="%.4g"))
    write_text_atomic(paths["points"], dem_points(table).to_csv(index=False, float_format="%.6g"))
    return paths
