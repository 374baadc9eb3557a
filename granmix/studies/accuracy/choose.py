"""The resolve rule and the settings it chooses.

On each axis the *reference row* of a point is its most expensive setting (longest
duration, finest step, largest heap), and a setting *resolves the band* when, for
every point of the axis::

    |offset - reference offset| + sigmas * uncertainty <= band        (band = 0.015)

(:func:`resolves`): a true offset at the band's edge is then told from the band at
``sigmas`` standard errors. :func:`choose_defaults` picks the cheapest setting that does
on each axis, :func:`duration_needed` extrapolates the duration whose uncertainty alone
would fit the band, and :func:`scaling_bias` states how far the smallest heap's offset
lies from the largest heap's.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from granmix.core.constants import CLASS_Z, MIXED_BAND
from granmix.studies.accuracy.study import AXES, Study

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["resolves", "axis_table", "choose_defaults", "duration_needed", "scaling_bias"]


def resolves(deviation: float, uncertainty: float, band: float = MIXED_BAND, sigmas: float = CLASS_Z) -> bool:
    """Whether a setting tells the ±band class: ``|deviation| + sigmas * uncertainty <= band``.

    >>> resolves(0.004, 0.005), resolves(0.004, 0.006), resolves(-0.02, 0.0)
    (True, False, False)
    """
    if deviation is None or uncertainty is None:
        return False
    if not (math.isfinite(deviation) and math.isfinite(uncertainty)):
        return False
    return abs(deviation) + sigmas * uncertainty <= band + 1e-12


def axis_table(df: "pd.DataFrame", *, band: float = MIXED_BAND, sigmas: float = CLASS_Z) -> "pd.DataFrame":
    """Add ``reference_offset``, ``deviation`` and ``resolves`` to one axis' rows.

    The reference of each point is its row with the largest ``rank`` (the most
    expensive setting: longest duration, finest step, largest heap). Rows are returned
    sorted by point and rank. ``deviation_se`` is the standard error of the deviation
    (the row's and the reference's uncertainties in quadrature) and ``consistent`` says
    the deviation lies within ``sigmas`` of it.
    """
    import numpy as np

    df = df.sort_values(["point", "rank"]).reset_index(drop=True).copy()
    ref, ref_se = {}, {}
    for point, g in df.groupby("point"):
        good = g[g["offset"].notna()]
        at = good["rank"].idxmax() if len(good) else None
        ref[point] = float(good.loc[at, "offset"]) if at is not None else float("nan")
        ref_se[point] = float(good.loc[at, "uncertainty"]) if at is not None else float("nan")
    df["reference_offset"] = [ref[p] for p in df["point"]]
    df["deviation"] = df["offset"].astype(float) - df["reference_offset"]
    df["resolves"] = [resolves(d, u, band, sigmas) for d, u in zip(df["deviation"], df["uncertainty"].astype(float))]
    # The shift against the reference and its standard error (the two in quadrature,
    # none for the reference itself): "consistent" when the shift is within sigmas of it.
    is_ref = df["deviation"] == 0
    se = df["uncertainty"].astype(float)
    df["deviation_se"] = np.where(is_ref, 0.0, np.hypot(se, [ref_se[p] for p in df["point"]]))
    df["consistent"] = (df["deviation"].abs() <= sigmas * df["deviation_se"]) | is_ref
    return df


def _entry(axis: str, setting: Any, g: "pd.DataFrame", reason: str, provisional: dict[str, Any] | None = None
           ) -> dict[str, Any]:
    """A chosen setting: its cost (the most expensive point's, s), points and reason; a
    provisional one (``provisional``: its shift bound) is not resolved; a time step is
    also given against the scene validation limit."""
    from granmix.scenes.limits import MIN_STEPS_PER_COLLISION

    entry: dict[str, Any] = {"setting": _plain(setting), "resolved": provisional is None,
                             **({"provisional": True} if provisional is not None else {}),
                             "points": sorted(g["point"]), "wall_s": float(g["wall_s"].max()),
                             "cpu_s": _max_or_none(g["cpu_s"]), **(provisional or {}), "reason": reason}
    if axis == "timestep":
        entry["validation_limit"] = MIN_STEPS_PER_COLLISION
        entry["default"] = max(int(setting), MIN_STEPS_PER_COLLISION)
    return entry


def _fmt(v: float) -> str:
    return f"{v if v == v else float('nan'):.4f}"


def _choose_axis(axis: str, sub: "pd.DataFrame", study: Study) -> dict[str, Any]:
    """The cheapest setting of one axis that resolves the band at every point (see :func:`choose_defaults`)."""
    settings = sorted(set(sub["setting"]), key=lambda s: _rank(axis, s, study))
    every = set(sub["point"])
    worst: list[str] = []
    for s in settings:
        g = sub[sub["setting"] == s]
        if set(g["point"]) != every:
            continue
        if bool(g["resolves"].all()):
            return _entry(axis, s, g, f"cheapest {axis} setting with |offset - reference| + {study.sigmas:g} se "
                                      f"<= {study.band:g} at every point")
        worst = [f"{r.point}: |dev| {_fmt(abs(r.deviation))} + {study.sigmas:g} x se {_fmt(r.uncertainty)}"
                 for r in g[~g["resolves"]].itertuples()]
    if axis != "duration":
        # Nothing resolves the band: the cheapest setting whose shift from the
        # reference is within the noise, with the bound on that shift.
        for s in settings:
            g = sub[sub["setting"] == s]
            if set(g["point"]) == every and bool(g["consistent"].all()) and g["offset"].notna().all():
                bound = float((g["deviation"].abs() + study.sigmas * g["deviation_se"]).max())
                return _entry(axis, s, g, f"no setting resolves ±{study.band:g}; the cheapest whose offset agrees "
                                          f"with the reference within {study.sigmas:g} standard errors of the "
                                          f"difference (shift bounded by {bound:.3f})", {"shift_bound": bound})
    return {"setting": None, "resolved": False,
            "reason": f"no setting resolves ±{study.band:g} for every point; at the most expensive "
                      f"one that failed: {'; '.join(worst)}"}


def choose_defaults(table: "pd.DataFrame", study: Study) -> dict[str, Any]:
    """Cheapest setting per axis that resolves the band for every point of the axis.

    Returns a mapping ``axis -> {"setting", "resolved", "wall_s", "cpu_s", "points",
    "reason"}`` (times in s); ``setting`` is None when no setting measured resolves the
    band (the reason says which point failed by how much). On the time-step and scale
    axes a setting that resolves nothing but agrees with the reference within the noise
    is reported as ``provisional`` with the bound on its shift (``shift_bound``). For
    the time step the chosen value is also reported against the scene validation limit.
    """
    out: dict[str, Any] = {}
    for axis in AXES:
        sub = table[table["axis"] == axis] if len(table) else table
        if sub.empty:
            out[axis] = {"setting": None, "resolved": False, "reason": "no rows measured"}
        else:
            out[axis] = _choose_axis(axis, sub, study)
    return out


def _rank(axis: str, setting: Any, study: Study) -> float:
    return float(study.heaps.index(setting)) if axis == "scale" else float(setting)


def _plain(value: Any) -> Any:
    return value.item() if hasattr(value, "item") else value


def _max_or_none(series: Any) -> float | None:
    vals = [float(v) for v in series if v is not None and v == v]
    return max(vals) if vals else None


def duration_needed(table: "pd.DataFrame", study: Study) -> list[dict[str, Any]]:
    """Extrapolated duration at which each duration point's uncertainty alone fits the band.

    The deposit after the start-up transient grows linearly in time, so its jackknife
    error falls as ``se = a / sqrt(T - t_s)`` with ``t_s`` the start of the measured
    deposit (s). ``a`` is the median of ``se * sqrt(T - t_s)`` over the point's rows in
    the later half of its end times that found a steady window; the duration needed is
    ``t_s + (sigmas * a / band)^2`` (``t_s`` of the longest row), and its CPU time the
    reference's times ``(T_needed / T_ref)^2`` (the heap fills linearly). Each entry
    also gives the measured ``a``.
    """
    import numpy as np

    sub = table[(table["axis"] == "duration") & table["uncertainty"].notna()] if len(table) else table
    out = []
    for point, g in sub.groupby("point"):
        g = g.assign(T=g["setting"].astype(float), ts=g["t_start_s"].astype(float),
                     se=g["uncertainty"].astype(float)).sort_values("T")
        late = g[(g["T"] >= g["T"].median()) & g["steady"].astype(bool) & (g["T"] > g["ts"])]
        if late.empty:
            continue
        a = float(np.median(late["se"].to_numpy() * np.sqrt((late["T"] - late["ts"]).to_numpy())))
        ref = g.iloc[-1]
        t_s = float(ref["ts"])
        need = t_s + (study.sigmas * a / study.band) ** 2
        cpu = ref["cpu_s"] if ref["cpu_s"] is not None and ref["cpu_s"] == ref["cpu_s"] else None
        scale = (need / float(ref["T"])) ** 2
        out.append({"point": point, "a": a, "t_start_s": t_s, "duration_needed_s": need,
                    "reference_duration_s": float(ref["T"]),
                    "cpu_needed_s": float(cpu) * scale if cpu is not None else None,
                    "wall_needed_s": float(ref["wall_s"]) * scale})
    return out


def scaling_bias(table: "pd.DataFrame", study: Study) -> list[dict[str, Any]]:
    """Offset of the smallest heap minus that of the largest heap run, per point.

    Each entry: point, heaps compared, the two offsets, the bias and its standard error
    (the two runs' uncertainties in quadrature), and whether the two classes agree.
    """
    sub = table[table["axis"] == "scale"] if len(table) else table
    out = []
    for point, g in sub.groupby("point"):
        g = g[g["offset"].notna()]
        if len(g) < 2:
            continue
        ranks = [study.heaps.index(h) for h in g["setting"]]
        small = g.iloc[int(min(range(len(ranks)), key=ranks.__getitem__))]
        large = g.iloc[int(max(range(len(ranks)), key=ranks.__getitem__))]
        se = math.hypot(float(small["uncertainty"]), float(large["uncertainty"]))
        out.append({"point": point, "small": small["setting"], "large": large["setting"],
                    "offset_small": float(small["offset"]), "offset_large": float(large["offset"]),
                    "bias": float(small["offset"]) - float(large["offset"]), "bias_se": se,
                    "classes": [small["class"], large["class"]],
                    "same_class": small["class"] == large["class"]})
    return out
