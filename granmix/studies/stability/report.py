"""The battery's tables and the validation limits read off them.

:func:`write_tables` writes ``battery.csv``, ``collisions.csv`` and ``battery.md``
(the files of ``granmix check-stability -o DIR``; docs/stability.md shows the
committed ones); :func:`read_table` reads ``battery.csv`` back; :func:`propose_limits`
and :func:`limits_text` state the limits that refuse every failing row.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from granmix.core.io import make_dirs, write_text_atomic
from granmix.studies.stability.cases import THRESHOLDS, Thresholds
from granmix.studies.stability.collision import collision_markdown

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["propose_limits", "limits_text", "markdown_table", "thresholds_text", "write_tables", "read_table"]


def propose_limits(table: "pd.DataFrame") -> dict[str, Any]:
    """Validation limits that refuse every failing row, read off the battery table.

    Taken in turn, each limit explains the failures the previous ones leave:

    - ``min_steps``: the smallest ``N`` such that every time-step and stiff-contact row
      with at least that ``N`` passed; ``first_unsafe_steps`` is the largest ``N`` that
      failed (``first_unsafe_case`` and its reasons are cited).
    - ``max_mass_ratio``: among the rows with ``N >= min_steps`` (gap rows aside), the
      largest :func:`granmix.scenes.limits.mass_ratio` that passed below the smallest
      one that failed for a reason other than overlap (overlaps a shorter ``t_c`` cures).
    - ``max_overlap_scale``: among the rows left (mass ratio within its limit), the
      largest :func:`granmix.scenes.limits.overlap_scale` that passed below the
      smallest one that failed.
    - ``narrowest_safe_gap`` and ``widest_unsafe_gap``: ``gap / d_max`` of the gap rows.

    Returns
    -------
    dict
        Plain data; an entry is None where the table gives no value.
    """
    rows = table.to_dict("records")
    out: dict[str, Any] = {key: None for key in (
        "min_steps", "first_unsafe_steps", "first_unsafe_case", "first_unsafe_reasons",
        "max_overlap_scale", "max_overlap_scale_case", "min_unsafe_overlap_scale", "min_unsafe_overlap_scale_case",
        "min_unsafe_overlap_scale_reasons", "max_mass_ratio", "max_mass_ratio_case", "min_unsafe_mass_ratio",
        "min_unsafe_mass_ratio_case", "min_unsafe_mass_ratio_reasons", "narrowest_safe_gap", "widest_unsafe_gap",
        "widest_unsafe_gap_reasons")}
    stepped = [r for r in rows if r["group"] in ("time step", "stiff contacts")]
    candidates = sorted({int(r["N"]) for r in stepped}, reverse=True)
    for n in candidates:
        if all(r["verdict"] == "pass" for r in stepped if int(r["N"]) >= n):
            out["min_steps"] = n
    if out["min_steps"] is None:
        return out
    unsafe = [r for r in stepped if int(r["N"]) < out["min_steps"] and r["verdict"] != "pass"]
    if unsafe:
        worst = max(unsafe, key=lambda r: (int(r["N"]), float(r["t_c_s"])))
        out.update(first_unsafe_steps=int(worst["N"]), first_unsafe_case=worst["case"], first_unsafe_reasons=worst["reasons"])
    resolved = [r for r in rows if int(r["N"]) >= out["min_steps"] and r["group"] != "gap"]

    def bracket(rows_in: list[dict[str, Any]], key: str, fails: list[dict[str, Any]]) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
        bad = min(fails, key=lambda r: float(r[key])) if fails else None
        ok = [r for r in rows_in if r["verdict"] == "pass" and (bad is None or float(r[key]) < float(bad[key]))]
        return (max(ok, key=lambda r: float(r[key])) if ok else None), bad

    # Mass ratio first, from the failures that are not overlaps (a shorter t_c cures those).
    good, bad = bracket(resolved, "mass_ratio", [r for r in resolved if r["verdict"] != "pass" and "overlap" not in r["reasons"]])
    if good is not None:
        out.update(max_mass_ratio=float(good["mass_ratio"]), max_mass_ratio_case=good["case"])
    if bad is not None:
        out.update(min_unsafe_mass_ratio=float(bad["mass_ratio"]), min_unsafe_mass_ratio_case=bad["case"],
                   min_unsafe_mass_ratio_reasons=bad["reasons"])
    limit = out["max_mass_ratio"]
    left = [r for r in resolved if limit is None or float(r["mass_ratio"]) <= limit]
    good, bad = bracket(left, "overlap_scale", [r for r in left if r["verdict"] != "pass"])
    if good is not None:
        out.update(max_overlap_scale=float(good["overlap_scale"]), max_overlap_scale_case=good["case"])
    if bad is not None:
        out.update(min_unsafe_overlap_scale=float(bad["overlap_scale"]), min_unsafe_overlap_scale_case=bad["case"],
                   min_unsafe_overlap_scale_reasons=bad["reasons"])
    gaps = [r for r in rows if r["group"] == "gap"]
    safe = [float(r["gap_over_d_max"]) for r in gaps if r["verdict"] == "pass"]
    failing = [r for r in gaps if r["verdict"] != "pass"]
    out["narrowest_safe_gap"] = min(safe) if safe else None
    if failing:
        widest = max(failing, key=lambda r: float(r["gap_over_d_max"]))
        out.update(widest_unsafe_gap=float(widest["gap_over_d_max"]), widest_unsafe_gap_reasons=widest["reasons"])
    return out


def _bracket_text(limits: Mapping[str, Any], key: str, label: str, fmt: str) -> str:
    """A bullet of a bracketed limit: the largest value that passed and the smallest that failed."""
    text = f"- {label} <= {limits[f'max_{key}']:{fmt}} (largest that passed: {limits[f'max_{key}_case']})"
    if limits[f"min_unsafe_{key}"] is not None:
        text += (f"; the smallest that failed was {limits[f'min_unsafe_{key}']:{fmt}} "
                 f"({limits[f'min_unsafe_{key}_case']}: {limits[f'min_unsafe_{key}_reasons']})")
    return text


def limits_text(limits: Mapping[str, Any]) -> str:
    """The proposed limits (:func:`propose_limits`) as Markdown bullet points."""
    lines = []
    if limits["min_steps"] is not None:
        text = f"- time step: N = t_c/dt >= {limits['min_steps']}"
        if limits["first_unsafe_steps"] is not None:
            text += f" (N = {limits['first_unsafe_steps']} failed in {limits['first_unsafe_case']}: {limits['first_unsafe_reasons']})"
        lines.append(text)
    if limits["max_mass_ratio"] is not None:
        lines.append(_bracket_text(limits, "mass_ratio", "mass ratio heaviest/lightest", ".4g"))
    if limits["max_overlap_scale"] is not None:
        lines.append(_bracket_text(limits, "overlap_scale", "overlap scale", ".3g"))
    if limits["narrowest_safe_gap"] is not None:
        text = f"- gap: no instability down to {limits['narrowest_safe_gap']:.3g} largest diameters"
        if limits["widest_unsafe_gap"] is not None:
            text += f"; {limits['widest_unsafe_gap']:.3g} failed: {limits['widest_unsafe_gap_reasons']}"
        lines.append(text)
    return "\n".join(lines) + "\n"


def _pct(value: float) -> str:
    return "n/a" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{100 * value:.2f}"


def _num(value: float, fmt: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    return format(value, fmt)


def markdown_table(table: "pd.DataFrame") -> str:
    """The battery table in Markdown, as docs/stability.md shows it.

    Overlaps are in % of the smallest diameter; ``E ratio`` is the kinetic energy over
    its supply, ``v ratio`` the speed over the free-fall speed; ``lost`` counts lost and
    outside particles; ``short`` the feed shortfall in %.
    """
    head = ("case", "what", "N", "particles", "pair ovl %", "wall ovl %", "E ratio", "v ratio",
            "dang.", "lost", "short %", "wall s", "verdict")
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(" --- " for _ in head) + "|"]
    for r in table.to_dict("records"):
        verdict = r["verdict"] if not r["reasons"] else f"{r['verdict']}: {r['reasons']}"
        if r["error"]:
            verdict += f" ({'runner: ' if r['verdict'] == 'pass' else ''}{r['error']})"
        cells = [
            r["case"], r["what"], str(r["N"]), str(r["particles"]),
            _pct(r["pair_overlap"]), _pct(r["wall_overlap"]) + (f" ({r['worst_wall']})" if r["worst_wall"] else ""),
            _num(r["energy_ratio"], ".3f"), _num(r["speed_ratio"], ".2f"),
            str(r["dangerous_builds"]), str(int(r["lost"]) + int(r["outside"])), _pct(r["shortfall"]),
            f"{r['wall_time_s']:.1f}", verdict.replace("|", "/"),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def thresholds_text(thresholds: Thresholds = THRESHOLDS) -> str:
    """One line per threshold, for the markdown output."""
    t = thresholds
    return "\n".join([
        f"- largest pair overlap <= {t.pair_overlap:.0%} of the smallest diameter",
        f"- largest wall overlap <= {t.wall_overlap:.0%} of the smallest diameter",
        f"- kinetic energy <= {t.energy_ratio:g} x what gravity and the inlet can have supplied",
        f"- largest speed <= {t.speed_ratio:g} x the free-fall speed from the top of the feed region",
        f"- dangerous neighbour-list builds <= {t.dangerous_builds}",
        f"- particles lost or outside the walls <= {t.lost}",
        f"- feed shortfall (particles placed against requested) <= {t.shortfall:.0%}",
        "- the run finishes without a LIGGGHTS error",
    ]) + "\n"


def write_tables(
    table: "pd.DataFrame",
    outdir: str | Path,
    *,
    command: str,
    collisions: "pd.DataFrame | None" = None,
    thresholds: Thresholds = THRESHOLDS,
) -> list[Path]:
    """Write ``battery.csv``, ``collisions.csv`` (if given) and ``battery.md``; return the paths.

    Files are written atomically. The Markdown is made from the CSV files as written,
    so both show the same rounded figures.
    """
    import pandas as pd

    out = make_dirs(outdir)
    csv_path, md_path = out / "battery.csv", out / "battery.md"
    write_text_atomic(csv_path, table.to_csv(index=False, float_format="%.6g"))
    table = read_table(csv_path)
    paths = [csv_path]
    text = (
        "# Stability battery\n\n"
        f"Produced by `{command}`.\n\n"
        "Thresholds:\n\n" + thresholds_text(thresholds) + "\n" + markdown_table(table)
        + "\nProposed validation limits:\n\n" + limits_text(propose_limits(table))
    )
    if collisions is not None:
        col_path = out / "collisions.csv"
        write_text_atomic(col_path, collisions.to_csv(index=False, float_format="%.6g"))
        paths.append(col_path)
        text += ("\nBinary collisions in LIGGGHTS, worst error over contact phases:\n\n"
                 + collision_markdown(pd.read_csv(col_path)))
    write_text_atomic(md_path, text)
    return [*paths, md_path]


def read_table(path: str | Path) -> "pd.DataFrame":
    """Read a ``battery.csv`` written by :func:`write_tables` (text columns stay text)."""
    import pandas as pd

    table = pd.read_csv(path, keep_default_na=False, na_values={c: ["", "nan", "NaN"] for c in (
        "pair_overlap", "wall_overlap", "last_dump_pair_overlap", "last_dump_wall_overlap", "energy_ratio", "speed_ratio", "shortfall", "mass_shortfall")})
    return table
