"""Decisions between the segments of a heap run: retire the buried deposit.

A heap that retires its buried deposit (``run.retire``, docs/cost.md) runs in segments
(:mod:`granmix.runs.segments`). After each segment :class:`RetireController` reads the
dumps written so far with the deposit analysis' own criteria
(:mod:`granmix.measure.heap_input`, :mod:`granmix.measure.centroid`): a particle is
*deposited* once it stays slow from some dump on, and the flowing layer's bottom in each
streamwise bin is that of the last dump. Deposited particles deeper than ``depth`` large
diameters below that bottom are *retired*: written to ``control/retired.<step>.csv`` and
removed from the simulation; deposited particles between ``skin`` and ``depth`` are
*held* fixed (velocities zeroed, taken out of the integrated group) so the flowing layer
still runs over a rough granular bed whose contacts keep their constants. ``fix freeze`` is
not used: LIGGGHTS' granular pair style gives a contact with a frozen particle the moving
particle's mass as effective mass, so a large particle on frozen small ones met dashpots
about the mass ratio too strong, and one caged by many of them was integrated unstably
(it threw the particles around it out of the box at ``R_d = 2.5``, docs/cost.md). The
analysis puts the retired particles back, at rest, into every dump from their retirement
on (:mod:`granmix.measure.retired`), so a retiring run is measured like any other.

In a bin without a flowing layer in the newest dump (a heap's flow is intermittent) the
bottom is the free surface less the median depth of the bins that had one
(:func:`layer_bottom`).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from granmix.core.constants import GRAVITY
from granmix.core.errors import AnalysisError, ConfigError
from granmix.core.io import make_dirs, write_text_atomic
from granmix.measure.centroid import deposition_steps
from granmix.measure.dumps import dump_files, read_frames
from granmix.measure.heap_input import FinalFrame, FramePlan, Tracks, load_scene, track_frames
from granmix.measure.retired import read_retired, write_retired_table
from granmix.measure.parallel import Communicator
from granmix.measure.surface import bin_edges, bin_index
from granmix.runs.rundir import load_run
from granmix.runs.segments import CONTROL_DIR, Controller, Decision, saved_decision
from granmix.scenes.heap import INTEGRATED_GROUP

#: Streamwise bins of the flowing layer's bottom the retirement uses (as the analysis).
BINS = 20
#: Speed threshold factor ``f`` in ``v_th = f sqrt(g d_s)`` (as the analysis' default).
THRESHOLD_FACTOR = 0.1
#: At most this many id ranges per LIGGGHTS ``group`` command line.
RANGES_PER_LINE = 200

_DUMP_STEP = re.compile(r"^dump\.(\d+)\.liggghts(\.gz)?$")


def id_ranges(ids: np.ndarray) -> list[str]:
    """Sorted ids as LIGGGHTS ranges (``a:b`` for runs of consecutive ids).

    >>> id_ranges(np.array([7, 1, 2, 3, 5]))
    ['1:3', '5', '7']
    """
    ids = np.unique(np.asarray(ids, dtype=np.int64))
    if ids.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(ids) != 1)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [ids.size - 1]])
    return [f"{ids[a]}:{ids[b]}" if b > a else f"{ids[a]}" for a, b in zip(starts, ends)]


def group_commands(name: str, ids: np.ndarray) -> list[str]:
    """``group NAME id ...`` lines (a group grows with every line) for ``ids``."""
    ranges = id_ranges(ids)
    return [f"group           {name} id {' '.join(ranges[i:i + RANGES_PER_LINE])}"
            for i in range(0, len(ranges), RANGES_PER_LINE)]


class RetireController(Controller):
    """Cuts a heap run every ``run.retire.interval`` and retires its buried deposit.

    Parameters
    ----------
    derived : mapping
        The run's derived block with its ``retire`` settings
        (:func:`granmix.scenes.heap.retire_settings`).
    """

    def __init__(self, derived: dict[str, Any]) -> None:
        self.settings = dict(derived["retire"])
        self.every = int(self.settings["every"])
        self.dt = float(derived["dt"])

    def next_end(self, start: int, steps_total: int) -> int:
        """The next multiple of the retirement interval after ``start`` (at most ``steps_total``)."""
        return min(steps_total, (start // self.every + 1) * self.every)

    def decide(self, rundir: Path, step: int) -> Decision:
        """Choose the retired and held particles at ``step`` and write their files."""
        tracks, plan = _tracks_up_to(rundir, step)
        final = tracks.final
        retire, hold = buried(tracks, plan, depth=self.settings["depth_m"], skin=self.settings["skin_m"])
        # the frames hold the particles retired before, put back at rest: they are gone already
        gone = np.isin(final.ids, plan.retired.ids) if plan.retired is not None else np.zeros(final.ids.size, bool)
        retire &= ~gone
        hold &= ~gone
        control = Path(rundir) / CONTROL_DIR
        make_dirs(control)
        dep = deposition_steps(tracks.first_seen[final.ids], tracks.last_flow[0, final.ids], tracks.steps)
        _write_retired(control / f"retired.{step}.csv", rundir, step, final, retire, dep * self.dt, self.dt)
        lines = _commands(retire_ids=final.ids[retire], hold_ids=final.ids[hold])
        include = f"{CONTROL_DIR}/commands.{step}.liggghts"
        write_text_atomic(Path(rundir) / include, "\n".join(lines) + "\n")
        record = {"retired": int(retire.sum()), "held": int(hold.sum()),
                  "in_simulation": int(final.ids.size - gone.sum() - retire.sum())}
        return Decision(step=step, include=include, reason="retirement", record=record)


def buried(tracks: Tracks, plan: FramePlan, *, depth: float, skin: float) -> tuple[np.ndarray, np.ndarray]:
    """Masks over the last frame's particles: to retire (deeper than ``depth`` m below the
    flowing layer's bottom) and to hold (deeper than ``skin`` m, not retired); deposited only.

    Parameters
    ----------
    tracks : Tracks
        The frame pass up to the last dump (:func:`granmix.measure.heap_input.track_frames`).
    plan : FramePlan
        Its bins and thresholds (the first threshold decides what flows).
    depth, skin : float
        Depths below the flowing layer's bottom, m.
    """
    final = tracks.final
    dep = deposition_steps(tracks.first_seen[final.ids], tracks.last_flow[0, final.ids], tracks.steps)
    pbin = bin_index(final.x, plan.edges)
    z_bottom = layer_bottom(tracks.stats[-1].z_surface, tracks.stats[-1].z_bottom[0])
    below = np.full(final.ids.size, np.nan)
    inside = pbin >= 0
    known = np.isfinite(z_bottom)
    if known.any():
        # The bottom between bin centres, linearly: a bottom constant within each bin steps
        # down by a bin's width times the slope at every bin edge (1.2 cm, 4 d_l, in the
        # 40 cm heap), which left the retired space's flank beside free particles of the
        # next bin, and they fell in (docs/cost.md).
        centres = 0.5 * (plan.edges[1:] + plan.edges[:-1])
        below[inside] = np.interp(final.x[inside], centres[known], z_bottom[known]) - final.z[inside]
    deposited = (dep >= 0) & np.isfinite(below)
    retire = deposited & (below > depth)
    hold = deposited & (below > skin) & ~retire
    return retire, hold


def layer_bottom(z_surface: np.ndarray, z_bottom: np.ndarray) -> np.ndarray:
    """The flowing layer's bottom per bin, m, where the newest dump caught no flow estimated
    from the surface and the median depth of the bins that had one.

    A 40 cm heap flows intermittently: in the dump of a retirement many bins can be at rest
    (13 of 20 at 12 s in the source study's heap). Their buried deposit is still buried;
    measuring it from the free surface less the typical depth keeps the retirement going
    there. Bins without a surface stay NaN (nothing retired or held there).

    >>> layer_bottom(np.array([0.10, 0.12, np.nan]), np.array([0.08, np.nan, np.nan])).round(3).tolist()
    [0.08, 0.1, nan]
    """
    depth = z_surface - z_bottom
    known = np.isfinite(depth)
    if not known.any():
        return np.full_like(z_surface, np.nan)
    return np.where(np.isfinite(z_bottom), z_bottom, z_surface - float(np.median(depth[known])))


def _tracks_up_to(rundir: Path, step: int) -> tuple[Tracks, FramePlan]:
    """The frame pass over the dumps up to ``step``; the last one must be at ``step``."""
    files = [f for f in dump_files(rundir) if _dump_step(f) <= step]
    if not files or _dump_step(files[-1]) != step:
        raise AnalysisError(f"{rundir}: no dump at step {step}, where the run retires its deposit; "
                            "run.retire.interval must be a multiple of run.dump_interval")
    scene = load_scene(rundir)
    v_th = THRESHOLD_FACTOR * math.sqrt(GRAVITY * scene.d_small)
    plan = FramePlan.build(scene, bin_edges(scene.heap_length, BINS), v_th, retired=read_retired(rundir, up_to=step - 1))
    tracks = track_frames(rundir, files, plan, scene.dt, Communicator(None))
    assert tracks is not None  # serial: rank 0
    return tracks, plan


def _dump_step(path: Path) -> int:
    match = _DUMP_STEP.match(path.name)
    return int(match.group(1)) if match else -1


def _commands(*, retire_ids: np.ndarray, hold_ids: np.ndarray) -> list[str]:
    """LIGGGHTS commands that remove the retired particles and hold the skin fixed.

    A held particle is at rest and out of :data:`granmix.scenes.heap.INTEGRATED_GROUP`, the
    group the integrator and the feed use: forces still act on it and it acts on its
    neighbours with the contact constants of its pair, but it never moves. Groups are kept
    in restart files, so a resumed segment holds the skin without a command.
    """
    # A held particle stays held until it is retired: releasing one could let it fall into
    # the space a retired particle left (the held skin is the lid over the retired deposit).
    lines = ["# granmix: retire the buried deposit and hold the skin (granmix.measure.control)"]
    if retire_ids.size:
        lines += group_commands("retired", retire_ids)
        lines += ["delete_atoms    group retired compress no", "group           retired delete"]
    if hold_ids.size:
        lines += group_commands("held", hold_ids)
        lines += ["set             group held vx 0.0 vy 0.0 vz 0.0 omegax 0.0 omegay 0.0 omegaz 0.0",
                  f"group           {INTEGRATED_GROUP} subtract {INTEGRATED_GROUP} held"]
    return lines


def _write_retired(path: Path, rundir: Path, step: int, final: FinalFrame, retire: np.ndarray,
                   t_dep: np.ndarray, dt: float) -> None:
    """``control/retired.<step>.csv``: one row per retired particle (SI units)."""
    ids = final.ids[retire]
    y = _column_of(rundir, step, ids, "y")
    rows = [f"{int(i)},{int(t)},{r:.17g},{x:.17g},{yy:.17g},{z:.17g},{step * dt:.9g},{td:.9g}"
            for i, t, r, x, yy, z, td in zip(ids, final.types[retire], final.r[retire], final.x[retire], y,
                                             final.z[retire], t_dep[retire])]
    write_text_atomic(path, write_retired_table(path, rows))


def _column_of(rundir: Path, step: int, ids: np.ndarray, column: str) -> np.ndarray:
    """One dump column of the particles ``ids`` in the dump at ``step``."""
    files = [f for f in dump_files(rundir) if _dump_step(f) == step]
    frame = next(iter(read_frames(files[-1:], columns=("id", column))))
    values = dict(zip(frame["id"].astype(np.int64).tolist(), frame[column].tolist()))
    return np.array([values[int(i)] for i in ids], dtype=float)


def controller_for(rundir: str | Path) -> Controller | None:
    """The controller a run directory needs (None: it runs in one piece)."""
    _, derived = load_run(rundir)
    parts: list[Controller] = []
    if derived.get("retire"):
        if derived.get("integrated_group") != INTEGRATED_GROUP:
            # its input integrates every particle: the skin this controller holds would fall
            raise ConfigError(f"{rundir}: the run directory retires its deposit but its derived scene has no "
                              f"integrated_group {INTEGRATED_GROUP!r} (it was written by a granmix that held the "
                              "skin with fix freeze); write it again with `granmix render` or `granmix case`")
        parts.append(RetireController(derived))
    if derived.get("stop_when"):
        parts.append(StopController(derived))
    if not parts:
        return None
    return parts[0] if len(parts) == 1 else Controllers(parts)


class StopController(Controller):
    """Checks every ``run.stop_when.check_interval`` whether the run's answer is known.

    The deposit laid down so far is analysed as ``granmix analyse`` would
    (:func:`granmix.measure.deposit.analyse_run` on the dumps up to the check); the
    uncertainty of a decision is the jackknife standard error with ``se_floor`` added in
    quadrature (:func:`stop_rule`).
    """

    def __init__(self, derived: dict[str, Any]) -> None:
        self.rule = dict(derived["stop_when"])
        self.every = int(self.rule["every"])

    def next_end(self, start: int, steps_total: int) -> int:
        """The next check after ``start`` (at most ``steps_total``)."""
        return min(steps_total, (start // self.every + 1) * self.every)

    def decide(self, rundir: Path, step: int) -> Decision:
        """Analyse the deposit up to ``step``; stop when the rule says the answer is known."""
        from granmix.measure.deposit import analyse_run

        files = [f for f in dump_files(rundir) if _dump_step(f) <= step]
        try:
            result = analyse_run(rundir, require_finished=False, dumps=files)
        except AnalysisError as err:  # nothing deposited yet, say
            return Decision(step=step, reason=f"check: not measurable yet ({err})")
        assert result is not None  # serial
        m = result.metrics
        steady = bool((m.get("selection") or {}).get("steady"))
        label, se_used = stop_rule(m["offset"], m["xbar_l_se"], steady=steady, rule=self.rule)
        record = {"offset": m["offset"], "xbar_l_se": m["xbar_l_se"], "se_used": se_used, "class": label,
                  "steady": steady}
        streak = _streak(rundir, step, self.every, label) if label != "continue" else 0
        if label.startswith("se reached"):
            return Decision(step=step, stop=True, reason=label, record=record)
        if label in ("rising", "mixed", "sinking") and streak >= int(self.rule["confirm"]):
            return Decision(step=step, stop=True, reason=f"class decided: {label} at {self.rule['z']:g} standard errors "
                            f"on {streak} checks in a row", record=record)
        return Decision(step=step, reason="check", record=record)


def stop_rule(offset: float | None, se: float | None, *, steady: bool, rule: dict[str, Any]) -> tuple[str, float]:
    """What one check says: a class, ``se reached``, or ``continue``; and the uncertainty used.

    >>> stop_rule(0.10, 0.01, steady=True, rule={"z": 2, "se": None, "se_floor": 0.01})
    ('rising', 0.01414213562373095)
    >>> stop_rule(0.10, 0.01, steady=False, rule={"z": 2, "se": None, "se_floor": 0.01})[0]
    'continue'
    """
    from granmix.core.classify import class_kind, classify_offset

    if not steady or offset is None or se is None or not (math.isfinite(offset) and math.isfinite(se)):
        return "continue", float("nan")
    used = math.hypot(se, float(rule.get("se_floor", 0.0)))
    if rule.get("se") is not None and used <= float(rule["se"]):
        return f"se reached: {used:.4g} <= {float(rule['se']):g}", used
    kind = class_kind(classify_offset(offset, used, z=float(rule["z"])))
    return (kind if kind in ("rising", "mixed", "sinking") else "continue"), used


def _streak(rundir: Path, step: int, every: int, label: str) -> int:
    """How many checks in a row, ending at ``step``, gave ``label``."""
    count, at = 1, step - every
    while at > 0:
        previous = saved_decision(rundir, at)
        if previous is None or previous.record.get("class") != label:
            break
        count, at = count + 1, at - every
    return count


class Controllers(Controller):
    """Several controllers over one run: segments end at the earliest of their ends."""

    def __init__(self, parts: list[Controller]) -> None:
        self.parts = parts

    def next_end(self, start: int, steps_total: int) -> int:
        """The earliest end any part asks for."""
        return min(p.next_end(start, steps_total) for p in self.parts)

    def decide(self, rundir: Path, step: int) -> Decision:
        """Each part whose interval ends here decides, stopping parts first: a stop wins and
        the parts after it do not act (nothing is retired at the step a run stops)."""
        decisions: list[Decision] = []
        includes: list[str] = []
        for part in sorted(self.parts, key=lambda p: not isinstance(p, StopController)):
            if step % int(getattr(part, "every", 1)) == 0:
                d = part.decide(rundir, step)
                decisions.append(d)
                if d.include:
                    includes.append(d.include)
                if d.stop:
                    break
        stop = next((d for d in decisions if d.stop), None)
        record: dict[str, Any] = {}
        for d in decisions:
            record.update(d.record)
        reason = stop.reason if stop else "; ".join(d.reason for d in decisions if d.reason)
        return Decision(step=step, stop=stop is not None, reason=reason,
                        include=None if stop else next(iter(includes), None), record=record)
