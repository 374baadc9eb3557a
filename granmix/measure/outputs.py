"""The files a measurement leaves in its run directory.

:func:`write_outputs` writes ``profile.csv`` (and ``kinematics.csv`` when the layer
was measured) and then ``metrics.json``, all atomically and as one group
(:func:`granmix.core.io.write_files_atomic`): every file is replaced only once all
are written, and ``metrics.json`` comes last because its presence says the analysis
finished. A file system that refuses (read-only, full) leaves the old files as they
were (:class:`~granmix.core.errors.StorageError`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from granmix.runs.rundir import write_metrics


def write_outputs(run_dir: str | Path, result: Any) -> list[Path]:
    """Write the outputs of a :class:`granmix.measure.deposit.RunAnalysis`; return the paths."""
    out = Path(run_dir)
    files = {"profile.csv": result.profile.to_pandas().to_csv(index=False, float_format="%.9g")}
    if result.kinematics is not None:
        files["kinematics.csv"] = result.kinematics.to_pandas().to_csv(index=False, float_format="%.9g")
    metrics = write_metrics(out, result.metrics, with_files=files)
    return [out / name for name in files] + [metrics]
