"""The files a measurement leaves in its run directory.

:func:`write_outputs` writes ``profile.csv`` (and ``kinematics.csv`` when the layer
was measured) and then ``metrics.json``, all atomically; ``metrics.json`` comes last
because its presence says the analysis finished.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from granmix.core.io import write_text_atomic
from granmix.runs.rundir import write_metrics


def write_outputs(run_dir: str | Path, result: Any) -> list[Path]:
    """Write the outputs of a :class:`granmix.measure.deposit.RunAnalysis`; return the paths."""
    out = Path(run_dir)
    written = []
    prof = result.profile.to_pandas().to_csv(index=False, float_format="%.9g")
    write_text_atomic(out / "profile.csv", prof)
    written.append(out / "profile.csv")
    if result.kinematics is not None:
        kin = result.kinematics.to_pandas().to_csv(index=False, float_format="%.9g")
        write_text_atomic(out / "kinematics.csv", kin)
        written.append(out / "kinematics.csv")
    written.append(write_metrics(out, result.metrics))
    return written
