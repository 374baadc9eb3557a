"""The particles a run retired from its buried deposit (``control/retired.<step>.csv``).

A heap that retires its buried deposit (``run.retire``, :mod:`granmix.measure.control`)
removes deep deposited particles from the simulation and records them here. Their place
and their deposition are final, so the analysis puts them back, at rest where they were
retired, into every dump after their retirement (:class:`RetiredParticles`): a retired
run is then measured exactly as the same particles never removed would be.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Directory of a run's control records (:data:`granmix.runs.segments.CONTROL_DIR`).
CONTROL = "control"
#: Columns of ``control/retired.<step>.csv`` (SI units; ids and types as integers).
RETIRED_COLUMNS: tuple[str, ...] = ("id", "type", "radius", "x", "y", "z", "t_retired_s", "t_deposited_s")

_RETIRED_NAME = re.compile(r"^retired\.(\d+)\.csv$")


@dataclass(frozen=True)
class RetiredParticles:
    """The retired particles of a run, with the step each was retired at.

    Attributes
    ----------
    ids, types : (R,) ndarray of int64
        Particle ids and LIGGGHTS types.
    radius, x, y, z : (R,) ndarray
        Radius and centre where the particle was retired, m.
    step : (R,) ndarray of int64
        The step of its retirement: the dump of that step still holds it, no later one does.
    t_deposited : (R,) ndarray
        Its deposition time, s, as the retirement measured it.
    """

    ids: np.ndarray
    types: np.ndarray
    radius: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    step: np.ndarray
    t_deposited: np.ndarray

    @property
    def size(self) -> int:
        """Number of retired particles."""
        return int(self.ids.size)

    def at(self, timestep: int) -> np.ndarray:
        """Mask of the particles gone from the dump at ``timestep``: retired before it
        (the dump written at a retirement's step still holds the particles it retires)."""
        return self.step < timestep


def read_retired(rundir: str | Path, *, up_to: int | None = None) -> RetiredParticles:
    """Every particle a run retired (none for a run that retires nothing).

    Parameters
    ----------
    rundir : path
        The run directory.
    up_to : int, optional
        Only retirements at or before this step.
    """
    control = Path(rundir) / CONTROL
    rows: list[list[float]] = []
    steps: list[int] = []
    for path in sorted(control.glob("retired.*.csv")) if control.is_dir() else []:
        match = _RETIRED_NAME.match(path.name)
        if match is None or (up_to is not None and int(match.group(1)) > up_to):
            continue
        body = path.read_text().splitlines()[1:]
        rows += [[float(v) for v in line.split(",")] for line in body if line]
        steps += [int(match.group(1))] * len([line for line in body if line])
    table = np.array(rows, dtype=float).reshape(-1, len(RETIRED_COLUMNS))
    col = {name: table[:, k] for k, name in enumerate(RETIRED_COLUMNS)}
    return RetiredParticles(ids=col["id"].astype(np.int64), types=col["type"].astype(np.int64), radius=col["radius"],
                            x=col["x"], y=col["y"], z=col["z"], step=np.array(steps, dtype=np.int64),
                            t_deposited=col["t_deposited_s"])


def write_retired_table(path: Path, rows: list[str]) -> str:
    """The text of ``control/retired.<step>.csv`` from its data lines."""
    return "\n".join([",".join(RETIRED_COLUMNS), *rows]) + "\n"
