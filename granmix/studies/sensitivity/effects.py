"""Main effects of a screen with their errors, and the report.

With a two-level orthogonal design each factor's main effect at a point is the mean
response of its high rows less that of its low rows. Its error comes from the repeats
when there are any: the scatter of each row's repeats about their mean, pooled over
rows, ``s^2``, gives ``se(effect) = 2 s / sqrt(n)`` for ``n`` runs at the point (half the
runs at each level). Without repeats it comes from the runs' own measurement errors,
``se(effect) = 2 sqrt(sum se_i^2) / n`` (a lower bound: it leaves out seed-to-seed
scatter).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from granmix.core.io import make_dirs, write_text_atomic

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

RESPONSE = "w_l_over_gamma_dot_d_s"


def incomplete_points(table: "pd.DataFrame", design_rows: int) -> dict[tuple[float, float], int]:
    """Points whose runs do not yet cover every design row: ``(R_d, R_rho)`` -> rows covered.

    An incomplete two-level design is neither balanced nor orthogonal, so its main
    effects would mix the factors; such a point is reported without effects.
    """
    covered = table.groupby(["R_d", "R_rho"])["row"].nunique()
    return {(float(k[0]), float(k[1])): int(v) for k, v in covered.items() if int(v) < design_rows}


def main_effects(table: "pd.DataFrame", factors: list[str]) -> "pd.DataFrame":
    """One row per point and factor: ``effect`` (high - low), ``se``, ``z`` = effect / se, ``n`` runs, ``error_from``.

    ``table`` has the columns of :func:`granmix.studies.sensitivity.runs.collect`
    (``R_d``, ``R_rho``, ``row``, ``repeat``, ``<factor>_level``, the response and ``se``).

    >>> import pandas as pd
    >>> rows = [{"R_d": 1.5, "R_rho": 2.0, "row": r, "repeat": k, "a_level": a, "b_level": b,
    ...          RESPONSE: 0.05 + 0.01 * a + (0.002 if k else -0.002), "se": 0.001}
    ...         for r, (a, b) in enumerate([(-1, -1), (1, -1), (-1, 1), (1, 1)]) for k in (0, 1)]
    >>> eff = main_effects(pd.DataFrame(rows), ["a", "b"])
    >>> [round(v, 4) for v in eff["effect"]], [round(v, 4) for v in eff["se"]]
    ([0.02, 0.0], [0.002, 0.002])
    """
    import numpy as np
    import pandas as pd

    out = []
    for (R_d, R_rho), part in table.groupby(["R_d", "R_rho"], sort=True):
        y = part[RESPONSE].to_numpy(dtype=float)
        n = len(part)
        repeats = part.groupby("row")[RESPONSE]
        dof = int((repeats.count() - 1).clip(lower=0).sum())
        if dof > 0:
            resid = part[RESPONSE] - repeats.transform("mean")
            s = float(np.sqrt(np.sum(resid.to_numpy() ** 2) / dof))
            se = 2.0 * s / np.sqrt(n)
            source = "repeats"
        else:
            se = 2.0 * float(np.sqrt(np.sum(part["se"].to_numpy(dtype=float) ** 2))) / n
            source = "measurement errors"
        for name in factors:
            level = part[f"{name}_level"].to_numpy()
            effect = float(np.mean(y[level > 0]) - np.mean(y[level < 0]))
            out.append({"R_d": float(R_d), "R_rho": float(R_rho), "factor": name, "effect": effect, "se": se,
                        "z": effect / se if se > 0 else float("nan"), "n": n, "error_from": source})
    return pd.DataFrame(out, columns=["R_d", "R_rho", "factor", "effect", "se", "z", "n", "error_from"])


def report_markdown(cfg: Mapping[str, Any], table: "pd.DataFrame", effects: "pd.DataFrame") -> str:
    """The screen's report: the factors and their levels, the mean response per point and the effect table."""
    lines = [f"# Sensitivity screen `{cfg['name']}`", "",
             f"Two-level design of {cfg['runs']} rows, {cfg['repeats']} repeat(s), initial bed `c_l = {cfg['c_l']:g}`; "
             f"response `w_l / (gamma_dot d_s)` over the sheared bins with local `c_l` in "
             f"{list(cfg['analysis']['c_l_range'])}. {len(table)} runs measured, "
             f"{table['cpu_s'].sum() / 3600.0:.2f} CPU hours.", "",
             "| factor | field | low | high |", "| --- | --- | --- | --- |"]
    for name, f in cfg["factors"].items():
        lines.append(f"| {name} | `{f['field']}` | {f['low']} | {f['high']} |")
    lines += ["", "| R_d | R_rho | runs | mean response |", "| --- | --- | --- | --- |"]
    for (R_d, R_rho), part in table.groupby(["R_d", "R_rho"], sort=True):
        lines.append(f"| {R_d:g} | {R_rho:g} | {len(part)} | {part[RESPONSE].mean():.4f} |")
    for (R_d, R_rho), rows in incomplete_points(table, int(cfg["runs"])).items():
        lines += ["", f"Point `R_d = {R_d:g}`, `R_rho = {R_rho:g}`: {rows} of {cfg['runs']} design rows finished; "
                  "its effects are left out until every row has run (an incomplete design is not orthogonal)."]
    lines += ["", "Main effects (high - low) with their standard errors; |z| >= 2 marks an effect resolved "
              "from zero. Main effects are aliased with two-factor interactions (resolution III).", "",
              "| R_d | R_rho | factor | effect | se | z | error from |", "| --- | --- | --- | --- | --- | --- | --- |"]
    ranked = effects.assign(size=effects["effect"].abs()).sort_values(["R_d", "R_rho", "size"], ascending=[True, True, False])
    for _, r in ranked.iterrows():
        mark = " **resolved**" if abs(r["z"]) >= 2 else ""
        lines.append(f"| {r['R_d']:g} | {r['R_rho']:g} | {r['factor']} | {r['effect']:+.4f} | {r['se']:.4f} | "
                     f"{r['z']:+.1f}{mark} | {r['error_from']} |")
    return "\n".join(lines) + "\n"


def write_report(cfg: Mapping[str, Any], table: "pd.DataFrame", out_dir: str | Path) -> dict[str, Path]:
    """Write ``chute.csv`` (one row per run), ``effects.csv`` and ``report.md`` into ``out_dir``."""
    out = make_dirs(Path(out_dir))
    gaps = incomplete_points(table, int(cfg["runs"]))
    whole = table[[(float(a), float(b)) not in gaps for a, b in zip(table["R_d"], table["R_rho"])]]
    effects = main_effects(whole, list(cfg["factors"]))
    paths = {"table": out / "chute.csv", "effects": out / "effects.csv", "report": out / "report.md"}
    write_text_atomic(paths["table"], table.to_csv(index=False, float_format="%.6g"))
    write_text_atomic(paths["effects"], effects.to_csv(index=False, float_format="%.6g"))
    write_text_atomic(paths["report"], report_markdown(cfg, table, effects))
    return paths
