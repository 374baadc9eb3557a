"""The fit report of a calibration: Markdown tables of every fit and check, and a figure of the fits.

:func:`report_text` writes the point fits with their form tests, the equilibrium
concentrations, the surfaces, the surface against every point, the seed repeats, the
sensitivity to the selection, the physics anchors and the cost; :func:`fits_figure` draws
one panel per point (:func:`plot_fits` writes it). Both read the result of
:func:`granmix.studies.calibration.build.analyse_table`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd


def _fmt(v: Any, nd: int = 4) -> str:
    if v is None:
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    return "nan" if not math.isfinite(f) else f"{f:.{nd}g}"


def _md_table(df: "pd.DataFrame", cols: Sequence[str]) -> str:
    head = "| " + " | ".join(cols) + " |\n| " + " | ".join("---" for _ in cols) + " |\n"
    body = "".join("| " + " | ".join(_fmt(r[c]) for c in cols) + " |\n" for _, r in df.iterrows())
    return head + body


#: Local concentrations at which :func:`crossing_table` locates the point fits' zero (dimensionless).
CROSSING_C_L: tuple[float, ...] = (0.1, 0.25)


def crossing_table(fits: "pd.DataFrame", c_levels: Sequence[float] = CROSSING_C_L) -> "pd.DataFrame":
    """:func:`granmix.studies.crossings.fit_crossings` of the point fits at each of ``c_levels``, one table."""
    import pandas as pd

    from granmix.studies.crossings import fit_crossings

    return pd.concat([fit_crossings(fits, c) for c in c_levels], ignore_index=True)


def report_text(cfg: Mapping[str, Any], result: Mapping[str, Any], costs: "pd.DataFrame | None" = None) -> str:
    """The fit report as Markdown: point fits, form test, surfaces, held-out and seed checks, anchors, cost."""
    import pandas as pd

    fits, checks, seeds = result["fits"], result["checks"], result["seeds"]
    s1, s2 = result["surfaces"]
    lines = [f"# Calibration {cfg['name']}\n"]
    lines.append("## Point fits: w_l/(gamma_dot d_s) = (1 - c_l)(C_1 + C_2 c_l)\n")
    lines.append("Errors are the weighted-least-squares ones scaled by `scale = sqrt(max(1, chi2/dof))`. "
                 "`C_3` is the coefficient of an added `(1 - c_l) c_l^2` term: where `|C_3|/C_3_se` is well above 2 "
                 "the quadratic form does not describe the data. `shear_trend` is the slope of the residuals against "
                 "ln gamma_dot: where it is well beyond its error, w_l is not proportional to the shear rate alone.\n")
    lines.append(_md_table(fits, ["role", "R_d", "R_rho", "n", "C_1", "C_1_se", "C_2", "C_2_se", "chi2_dof", "p_value",
                                  "c_min", "c_max", "C_3", "C_3_se", "shear_trend", "shear_trend_se"]))
    eq = []
    for _, r in fits.iterrows():
        ceq = -r["C_1"] / r["C_2"] if r["C_2"] != 0 else math.nan
        eq.append({"role": r["role"], "R_d": r["R_d"], "R_rho": r["R_rho"], "c_eq": ceq if 0 < ceq < 1 else math.nan,
                   "class": "bidirectional" if 0 < ceq < 1 else ("rising" if r["C_1"] > 0 else "sinking")})
    lines.append("\n## Equilibrium concentration per point (-C_1/C_2 where in (0, 1))\n")
    lines.append(_md_table(pd.DataFrame(eq), ["role", "R_d", "R_rho", "c_eq", "class"]))
    lines.append("\n## Where the point fits cross from rising to sinking (y(c_l) = 0 along R_rho, 2-se interval; "
                 "NaN: open)\n")
    lines.append("The model's heap deposit is uniform where the feed is at `c_l,eq`, so at feed `c_l` its mixed "
                 "density ratio is this zero. From the point fits with their errors, not the smoothed surfaces.\n\n")
    lines.append(_md_table(crossing_table(fits), ["R_d", "c_l", "R_rho_fit", "R_rho_fit_lo", "R_rho_fit_hi", "note"]))
    lines.append("\n## Surfaces\n")
    for name, s in (("C_1", s1), ("C_2", s2)):
        lines.append(f"- {name} = sum a_ij (ln R_d)^i (ln R_rho)^j, a = {np.array2string(s.a, precision=5)}, "
                     f"chi2 = {s.chi2:.3g} on {s.dof} dof\n")
    lines.append("\n## Surface against points (z: difference in combined errors; bins_chi2_n: measured bins against the surface's curve)\n")
    lines.append(_md_table(checks, ["role", "R_d", "R_rho", "C_1", "C_1_surface", "C_1_surface_se", "z_1", "C_2", "C_2_surface",
                                    "C_2_surface_se", "z_2", "bins", "bins_chi2_n"]))
    if not seeds.empty:
        lines.append("\n## Seed repeat (a: grid seeds, b: other seeds)\n")
        lines.append(_md_table(seeds, ["R_d", "R_rho", "C_1_a", "C_1_b", "z_1", "C_2_a", "C_2_b", "z_2"]))
    if "sensitivity" in result:
        lines.append("\n## Sensitivity of the point fits to the selection\n")
        lines.append(_md_table(result["sensitivity"], ["selection", "R_d", "R_rho", "n", "C_1", "C_1_se", "C_2", "C_2_se", "chi2_dof"]))
    lines.append("\n## Physics anchors (evaluated, not imposed)\n")
    lines.append(_md_table(pd.DataFrame(result["sanity"]).fillna("-"), ["check", "value", "error", "pass"]))
    if costs is not None and not costs.empty:
        lines.append("\n## Cost\n")
        lines.append(f"{len(costs)} runs, {costs['wall_time_s'].sum():.0f} s wall in total "
                     f"({costs['wall_time_s'].sum() / 3600:.2f} h), {costs['particles'].mean():.0f} particles and "
                     f"{costs['steps'].iloc[0]} steps per run on average; per run: median {costs['wall_time_s'].median():.0f} s, "
                     f"max {costs['wall_time_s'].max():.0f} s. Throughput "
                     f"{(costs['particles'] * costs['steps']).sum() / costs['wall_time_s'].sum():.3g} particle-steps per second per run.\n")
    return "".join(lines)


def plot_fits(result: Mapping[str, Any], path: str | Path, *, other: "pd.DataFrame | None" = None,
              other_label: str = "other calibration's point fit") -> Path:
    """Write :func:`fits_figure` to ``path`` (PNG or PDF) and close it."""
    import matplotlib

    matplotlib.use("agg")
    import matplotlib.pyplot as plt

    from granmix.figures.plots import save_figure

    fig = fits_figure(result, other=other, other_label=other_label)
    p = save_figure(fig.axes[0], path, dpi=110)
    plt.close(fig)
    return p


def fits_figure(result: Mapping[str, Any], *, other: "pd.DataFrame | None" = None,
                other_label: str = "other calibration's point fit") -> Any:
    """One panel per point: measured bins with errors, the point fit and the surface's curve.

    Drawn in the shared style (:mod:`granmix.figures.style`): ``w_l/(gamma_dot d_s)``
    against the local ``c_l`` with each bin's standard-error bar, the point fit and
    the surface's curve in two palette colours, one legend below the panels. ``other``
    (point fits of another calibration, :func:`~granmix.studies.calibration.fit.fit_table`'s
    columns) adds its ``fit`` point's curve to each panel of the same ``(R_d, R_rho)``,
    dotted, labelled ``other_label``. Returns the Figure.
    """
    from granmix.figures.style import figure_style

    with figure_style():
        return _fits_figure(result, other, other_label)


def _fits_figure(result: Mapping[str, Any], other: "pd.DataFrame | None", other_label: str) -> Any:
    from matplotlib.lines import Line2D

    from granmix.figures.style import GREY, LABELS, PALETTE, new_figure

    fits, sel = result["fits"], result["selected"]
    s1, s2 = result["surfaces"]
    n = len(fits)
    cols = min(4, n)
    rows = math.ceil(n / cols)
    fig, axes = new_figure(rows, cols, figsize=(3.2 * cols, 2.6 * rows + 0.5), squeeze=False, sharex=True)
    c = np.linspace(0, 1, 101)
    fit_colour, surface_colour, other_colour = PALETTE[1], PALETTE[0], PALETTE[2]
    for ax, (_, r) in zip(axes.ravel(), fits.iterrows()):
        g = sel[(sel["role"] == r["role"]) & (sel["R_d"] == r["R_d"]) & (sel["R_rho"] == r["R_rho"])]
        ax.errorbar(g["c_l"], g["y_fit"], yerr=g["y_se"], fmt=".", ms=3, lw=0.6, color=GREY, capsize=0)
        ax.plot(c, (1 - c) * (r["C_1"] + r["C_2"] * c), color=fit_colour)
        a1, _ = s1.predict(r["R_d"], r["R_rho"])
        a2, _ = s2.predict(r["R_d"], r["R_rho"])
        ax.plot(c, (1 - c) * (float(a1) + float(a2) * c), color=surface_colour, ls="--")
        if other is not None:
            o = other[(other["role"] == "fit") & np.isclose(other["R_d"], r["R_d"]) & np.isclose(other["R_rho"], r["R_rho"])]
            if len(o):
                ax.plot(c, (1 - c) * (o["C_1"].iloc[0] + o["C_2"].iloc[0] * c), color=other_colour, ls=":")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_title(rf"{r['role']}: $R_d = {r['R_d']:g}$, $R_\rho = {r['R_rho']:g}$", fontsize=8)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel(LABELS["c_l"])
    for ax in axes[:, 0]:
        ax.set_ylabel(r"$w_l/(\dot\gamma\, d_s)$")
    handles = [Line2D([], [], color=GREY, marker=".", ls="", label="measured bins (bars: 1 se)"),
               Line2D([], [], color=fit_colour, label=r"point fit $(1 - c_l)(C_1 + C_2 c_l)$"),
               Line2D([], [], color=surface_colour, ls="--", label=r"surface $C_1(R_d, R_\rho)$, $C_2(R_d, R_\rho)$")]
    if other is not None:
        handles.append(Line2D([], [], color=other_colour, ls=":", label=other_label))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles))
    return fig
