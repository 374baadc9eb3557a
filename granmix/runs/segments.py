"""Runs in segments: the engine stops at chosen steps so granmix can act between them.

A run that retires its buried deposit (``run.retire``) or stops itself once its answer
is known runs as a sequence of engine segments. Each segment ends at a step the
:class:`Controller` chooses, writes ``restart/segment.<step>.bin`` and prints
``granmix segment end <step>`` (only then is that restart complete); between two
segments the controller looks at the run directory and returns a :class:`Decision`:
stop here, or continue, with a file of LIGGGHTS commands the next segment applies
after its setup (removing retired particles, holding the skin fixed).

The runner (:func:`granmix.runs.runner.run`) owns the loop and the engine; a controller
owns the decisions and is written by a later stage (the measurement that decides what
is buried, :mod:`granmix.measure.control`), so this module only states the protocol.
A decision is written to ``control/decision.<step>.json`` before the next segment starts,
so a killed run resumes with the same decisions.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

from granmix.core.io import make_dirs, read_json, write_json_atomic

#: Directory of the decisions taken between segments.
CONTROL_DIR = "control"


@dataclass(frozen=True)
class Decision:
    """What happens after the segment that ended at ``step``.

    Attributes
    ----------
    step : int
        The step the segment ended at.
    stop : bool
        End the run here (its answer is known, or it cannot go on).
    reason : str
        Why (recorded in ``run.json``).
    include : str or None
        Commands file (relative to the run directory) the next segment applies.
    record : dict
        Whatever the controller wants kept (counts of retired and held particles, the
        measured offset, ...), copied into ``run.json``'s ``control`` list.
    """

    step: int
    stop: bool = False
    reason: str = ""
    include: str | None = None
    record: dict[str, Any] = field(default_factory=dict)


class Controller(Protocol):
    """Decides where segments end and what happens between them."""

    def next_end(self, start: int, steps_total: int) -> int:
        """The step the segment starting at ``start`` ends at (at most ``steps_total``)."""

    def decide(self, rundir: Path, step: int) -> Decision:
        """Look at the run directory after the segment that ended at ``step``; decide."""


def decision_path(rundir: str | Path, step: int) -> Path:
    """``control/decision.<step>.json`` of a run directory."""
    return Path(rundir) / CONTROL_DIR / f"decision.{step}.json"


def saved_decision(rundir: str | Path, step: int) -> Decision | None:
    """The decision already taken at ``step`` (a resumed run), or None."""
    path = decision_path(rundir, step)
    if not path.exists():
        return None
    return Decision(**read_json(path))


def save_decision(rundir: str | Path, decision: Decision) -> None:
    """Keep a decision (written atomically, after the files it names)."""
    path = decision_path(rundir, decision.step)
    make_dirs(path.parent)
    write_json_atomic(path, asdict(decision), clean=True)


def saved_decisions(rundir: str | Path) -> list[Decision]:
    """Every decision taken in a run directory so far, by step."""
    folder = Path(rundir) / CONTROL_DIR
    found = []
    for path in folder.glob("decision.*.json") if folder.is_dir() else []:
        found.append(Decision(**read_json(path)))
    return sorted(found, key=lambda d: d.step)


def decided(rundir: str | Path, controller: Controller, step: int) -> Decision:
    """The decision at ``step``: the saved one, else the controller's (then saved)."""
    done = saved_decision(rundir, step)
    if done is not None:
        return done
    decision = controller.decide(Path(rundir), step)
    save_decision(rundir, decision)
    return decision


def every_steps(every: int) -> Controller:
    """A controller that only cuts the run every ``every`` steps and never acts (for tests)."""

    class _Every:
        def next_end(self, start: int, steps_total: int) -> int:
            return min(steps_total, (start // every + 1) * every)

        def decide(self, rundir: Path, step: int) -> Decision:
            return Decision(step=step)

    return _Every()
