"""The study's report: its table, one figure per axis and the chosen settings.

:func:`report` reads the runs' records, builds the table
(:func:`granmix.studies.accuracy.measure.collect`), plots each axis
(:func:`plot_axis`), chooses the defaults
(:func:`granmix.studies.accuracy.choose.choose_defaults`) and writes them with the
scaling bias, the extrapolated durations and the beds found not at rest.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from granmix.core.constants import CLASS_Z, GRAVITY, MIXED_BAND
from granmix.core.errors import AnalysisError
from granmix.studies.accuracy.choose import choose_defaults, duration_needed, scaling_bias
from granmix.studies.accuracy.measure import collect, read_records
from granmix.studies.accuracy.study import AXES, RECORD, Study

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["TABLE_COLUMNS", "plot_axis", "markdown_table", "report"]

#: Columns of ``accuracy.csv``, in order (those the table has).
TABLE_COLUMNS = ("axis", "point", "setting", "R_d", "R_rho", "c_l", "N", "heap", "width_m", "duration_s",
                 "t_start_s", "steady", "xbar_l", "offset", "uncertainty", "class", "deviation", "deviation_se",
                 "resolves", "consistent", "wall_s", "cpu_s", "ranks", "particles", "deposited_particles", "bed_speed_m_s",
                 "particle_steps", "study_only", "run")
#: A bed moving faster than this times ``sqrt(g d_s)`` is not at rest (the deposit
#: analysis' default flowing threshold factor).
FLOWING_FACTOR = 0.1

_TITLES = {"duration": "simulated duration (one run, analysed to each end time)",
           "timestep": "time step N = t_c / dt", "scale": "heap size"}


def plot_axis(table: "pd.DataFrame", axis: str, *, band: float = MIXED_BAND, sigmas: float = CLASS_Z,
              ax: Any = None) -> Any:
    """Offset and error against run time for one axis; return the two Axes.

    Top: ``xbar_l - 0.5`` with ``sigmas``-standard-error bars, the ±band shaded, one
    line per point, each setting labelled. Bottom: the deviation from the point's
    reference setting and the uncertainty, on logarithmic axes, with the band. The
    time axis is the CPU time of the run (s) when every row has one (on a shared machine
    it is what the run would take alone on its cores), else the wall time (s).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(2, 1, figsize=(6.4, 6.8), sharex=True)
    top, bottom = ax
    sub = table[(table["axis"] == axis) & table["offset"].notna()]
    use_cpu = len(sub) > 0 and bool(sub["cpu_s"].notna().all())
    time_col = "cpu_s" if use_cpu else "wall_s"
    for k, (point, g) in enumerate(sub.groupby("point")):
        colour = f"C{k}"
        w = g[time_col].astype(float)
        top.errorbar(w, g["offset"], yerr=sigmas * g["uncertainty"].astype(float), marker="o", color=colour,
                     capsize=3, label=point)
        se = g["uncertainty"].astype(float)
        for x, y, s, u in zip(w, g["offset"], g["setting"], se):
            text = f"{s:g}" if isinstance(s, (int, float)) else str(s)
            if not math.isfinite(u):  # e.g. a bed that never came to rest: no measurable deposit
                text += " (no uncertainty)"
                top.plot([x], [y], marker="x", ms=10, color="k", zorder=5)
            top.annotate(text, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7, color=colour)
        dev = g["deviation"].abs().astype(float).where(g["deviation"].abs() > 0)
        bottom.plot(w, dev, marker="o", color=colour, label=f"{point}: |offset - reference|")
        bottom.plot(w, g["uncertainty"].astype(float), marker="s", ls="--", color=colour, mfc="none",
                    label=f"{point}: uncertainty")
    top.axhspan(-band, band, color="0.85", zorder=0, label=f"mixed band ±{band:g}")
    top.axhline(0, color="0.5", lw=0.5)
    top.set_ylabel(f"xbar_l - 0.5 (bars: {sigmas:g} se)")
    top.set_title(_TITLES[axis], fontsize=9)
    top.legend(fontsize=7)
    bottom.axhline(band, color="k", lw=0.8, ls=":", label=f"band {band:g}")
    if sigmas > 0:
        bottom.axhline(band / sigmas, color="k", lw=0.8, ls="-.", label=f"largest uncertainty {band / sigmas:g}")
    bottom.set_xscale("log")
    bottom.set_yscale("log")
    ranks = sorted(set(int(r) for r in sub["ranks"])) if len(sub) else [1]
    what = "CPU time" if use_cpu else "wall time"
    bottom.set_xlabel(f"{what} of the run (s), {', '.join(map(str, ranks))} core(s) per run")
    bottom.set_ylabel("error measure")
    bottom.legend(fontsize=6, ncol=2)
    return top, bottom


def markdown_table(table: "pd.DataFrame") -> str:
    """The cost-accuracy table as Markdown (the text the report prints)."""
    head = ("| axis | point | setting | deposit from | offset | uncertainty | deviation | resolves | wall s | CPU s |"
            " cores | particles | deposited |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    lines = [head]

    def f(v: Any, fmt: str) -> str:
        return "n/a" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)

    for r in table.itertuples():
        setting = f"{r.setting:g} s" if r.axis == "duration" else (f"N = {r.setting}" if r.axis == "timestep"
                                                                  else str(r.setting))
        if r.axis == "timestep" and bool(r.study_only):
            setting += " (study only)"
        start = f(getattr(r, "t_start_s", None), "g")
        start = f"{start} s" + ("" if bool(getattr(r, "steady", True)) else " (no steady window)")
        lines.append(f"| {r.axis} | {r.point} | {setting} | {start} | {f(r.offset, '+.4f')} | {f(r.uncertainty, '.4f')} | "
                     f"{f(r.deviation, '+.4f')} | {'yes' if r.resolves else 'no'} | {f(r.wall_s, '.0f')} | "
                     f"{f(r.cpu_s, '.0f')} | {r.ranks} | {f(r.particles, '.0f')} | "
                     f"{f(getattr(r, 'deposited_particles', None), '.0f')} |")
    return "\n".join(lines)


def _figures(table: "pd.DataFrame", study: Study, out: Path) -> list[str]:
    """Write ``accuracy-<axis>.png`` and ``.pdf`` for each axis with rows; return their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from granmix.figures.plots import save_figure

    figures = []
    for axis in AXES:
        if not ((table["axis"] == axis) & table["offset"].notna()).any():
            continue
        top, _ = plot_axis(table, axis, band=study.band, sigmas=study.sigmas)
        fig = top.figure
        fig.tight_layout()
        for ext in ("png", "pdf"):
            path = out / f"accuracy-{axis}.{ext}"
            save_figure(top, path, dpi=150)
            figures.append(str(path))
        plt.close(fig)
    return figures


def _beds_not_at_rest(study: Study, records: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """Runs whose lower half still moved faster than the flowing threshold (m/s) at the end."""
    moving = []
    for r in study.runs:
        whole = records.get(r.id, {}).get("run", {})
        speed = whole.get("bed_speed_m_s")
        limit = FLOWING_FACTOR * math.sqrt(GRAVITY * float(r.scene["species"]["d_s"]))
        if speed is not None and speed == speed and speed > limit:
            moving.append({"run": r.id, "bed_speed_m_s": speed, "threshold_m_s": limit,
                           "deposited_particles": whole.get("deposited_particles"),
                           "particles": whole.get("particles")})
    return moving


def report(study: Study, *, root: str | Path = "results", outdir: str | Path | None = None) -> dict[str, Any]:
    """Write the study's table, figures and chosen defaults; return the summary.

    Files in ``outdir`` (default ``<root>/<study>/``): ``accuracy.csv`` (every row),
    ``accuracy-<axis>.png`` and ``.pdf`` (one figure per axis with rows),
    ``accuracy.md`` (the printed table) and ``defaults.json`` (chosen settings and the
    scaling bias).
    """
    from granmix.core.io import make_dirs, write_json_atomic, write_text_atomic

    out = make_dirs(Path(outdir) if outdir is not None else Path(root) / study.name)
    records = read_records(study, root)
    table = collect(study, records)
    if table.empty:
        raise AnalysisError(f"{study.source}: no run of study {study.name} has been measured yet "
                            f"(no {RECORD} under {Path(root) / study.name / 'runs'})")
    cols = [c for c in TABLE_COLUMNS if c in table.columns]
    write_text_atomic(out / "accuracy.csv", table[cols].to_csv(index=False, float_format="%.6g"))
    figures = _figures(table, study, out)
    summary = {"study": study.name, "band": study.band, "sigmas": study.sigmas,
               "defaults": choose_defaults(table, study), "scaling_bias": scaling_bias(table, study),
               "duration_needed": duration_needed(table, study),
               "beds_not_at_rest": _beds_not_at_rest(study, records), "runs_measured": sorted(records),
               "runs_missing": [r.id for r in study.runs if r.id not in records], "figures": figures}
    write_json_atomic(out / "defaults.json", summary, clean=True)
    text = markdown_table(table)
    write_text_atomic(out / "accuracy.md", text + "\n")
    return {"table": table, "markdown": text, **summary}
