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
           "timestep": r"time step $N = t_c/\Delta t$", "scale": "heap size"}
#: What the label at each point of an axis gives.
_SETTING_NOTE = {"duration": r"labels: end time $t$ (s)", "timestep": r"labels: $N = t_c/\Delta t$",
                 "scale": "labels: heap"}


def plot_axis(table: "pd.DataFrame", axis: str, *, band: float = MIXED_BAND, sigmas: float = CLASS_Z,
              ax: Any = None) -> Any:
    """Offset and error against run time for one axis; return the two Axes.

    Top: ``xbar_l - 0.5`` with ``sigmas``-standard-error bars, the ±band shaded, one
    line per point (colour and marker from :mod:`granmix.figures.style`), each setting
    labelled where the label overlaps no other label, point or bar
    (:func:`granmix.figures.style.place_labels`); a run without an uncertainty is
    crossed out. Bottom: the deviation from the point's reference setting (filled) and
    the uncertainty (open, dashed), on logarithmic axes, with the band. The time axis
    is the CPU time of the run (s) when every row has one (on a shared machine it is
    what the run would take alone on its cores), else the wall time (s). Legends sit
    to the right of the axes.
    """
    from granmix.figures.style import figure_style

    with figure_style():
        return _plot_axis(table, axis, band, sigmas, ax)


def _plot_axis(table: "pd.DataFrame", axis: str, band: float, sigmas: float, ax: Any) -> Any:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from granmix.figures.style import GREY, LABELS, colour, legend_outside, marker, new_figure, place_labels

    if ax is None:
        _, ax = new_figure(2, 1, figsize=(8.2, 6.8), sharex=True)
    top, bottom = ax
    sub = table[(table["axis"] == axis) & table["offset"].notna()]
    use_cpu = len(sub) > 0 and bool(sub["cpu_s"].notna().all())
    time_col = "cpu_s" if use_cpu else "wall_s"
    top_handles: list[Any] = [Patch(color="0.85", label=f"mixed band ±{band:g}")]
    labels: list[tuple[float, float, str, str, float]] = []
    lines: list[tuple[list[float], list[float]]] = []
    crossed = False
    for k, (point, g) in enumerate(sub.groupby("point")):
        col, mk = colour(k), marker(k)
        w = g[time_col].astype(float)
        se = g["uncertainty"].astype(float)
        top.errorbar(w, g["offset"], yerr=sigmas * se, marker=mk, color=col, label=str(point))
        lines.append((list(w), list(g["offset"].astype(float))))
        for x, y, s, u in zip(w, g["offset"].astype(float), g["setting"], se):
            text = _setting_text(s)
            if not math.isfinite(u):  # e.g. a bed that never came to rest: no measurable deposit
                top.plot([x], [y], marker="x", ms=10, color="k", zorder=5)
                crossed = True
            labels.append((float(x), float(y), text, col, sigmas * float(u)))
        dev = g["deviation"].abs().astype(float).where(g["deviation"].abs() > 0)
        bottom.plot(w, dev, marker=mk, color=col)
        bottom.plot(w, se, marker=mk, ls="--", color=col, mfc="none")
    top.axhspan(-band, band, color="0.85", zorder=0)
    top.axhline(0, color="0.5", lw=0.5)
    top.set_ylabel(LABELS["offset"] + f" (bars: {sigmas:g} se)")
    top.set_title(_TITLES[axis])
    handles, _ = top.get_legend_handles_labels()
    top_handles = handles + top_handles
    if crossed:
        top_handles.append(Line2D([], [], marker="x", ms=8, ls="", color="k", label="no uncertainty"))
    top_handles.append(Line2D([], [], color="none", label=_SETTING_NOTE[axis]))
    legend_outside(top, top_handles, title="point")
    bottom.axhline(band, color="k", lw=0.8, ls=":")
    bottom_handles = [
        Line2D([], [], color=GREY, marker="o", label=r"$|\bar{x}_l - \bar{x}_{l,\mathrm{ref}}|$"),
        Line2D([], [], color=GREY, marker="o", mfc="none", ls="--", label="standard error"),
        Line2D([], [], color="k", lw=0.8, ls=":", label=f"band {band:g}"),
    ]
    if sigmas > 0:
        bottom.axhline(band / sigmas, color="k", lw=0.8, ls="-.")
        bottom_handles.append(Line2D([], [], color="k", lw=0.8, ls="-.",
                                     label=f"largest uncertainty {band / sigmas:g}"))
    bottom.set_xscale("log")
    bottom.set_yscale("log")
    ranks = sorted(set(int(r) for r in sub["ranks"])) if len(sub) else [1]
    cores = ", ".join(map(str, ranks))
    bottom.set_xlabel(LABELS["cpu_time" if use_cpu else "wall_time"] + f", {cores} core(s) per run")
    bottom.set_ylabel("error of " + r"$\bar{x}_l$")
    legend_outside(bottom, bottom_handles, title="colour: point")
    if labels:
        xs, ys, texts, cols, errs = zip(*labels)
        place_labels(top, xs, ys, texts, cols, yerr=errs, lines=lines)
    return top, bottom


def _setting_text(setting: Any) -> str:
    """A setting as its label: numbers (also read back from the CSV as text) by ``g``."""
    try:
        return f"{float(setting):g}"
    except (TypeError, ValueError):
        return str(setting)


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
