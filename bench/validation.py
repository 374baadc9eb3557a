"""What the model's error bars cost ``granmix validate``.

A case's prediction with errors solves the heap five times: once with the set, and
once with each of ``C_1`` and ``C_2`` moved up and down by its error. This script
predicts the same cases twice in one run, with the shipped sets as they are and with
copies of them that carry no covariance (so no error is propagated), and prints the
time of each, the ratio, and that the predicted ``xbar_l`` agree.

    .venv/bin/python bench/validation.py                       # the cases of docs/validation/cases.csv
    .venv/bin/python bench/validation.py --sets granmix-chute-v2 --repeat 3

The cases come from an earlier ``cases.csv`` (their run directories need not exist).
Run on one core (thread pools are limited to 1 here); other load makes both times
larger, and the ratio is what to read.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from granmix.model.coefficients import CoefficientSet, load_coefficients, save_coefficients, shipped_or_path  # noqa: E402
from granmix.studies.validation import validate_runs  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def _without_errors(name: str, out_dir: Path) -> str:
    """A copy of set ``name`` without its surfaces' covariance, written under ``out_dir``; its path."""
    cs = load_coefficients(shipped_or_path(name))
    doc = cs.to_dict()
    doc["surface"] = {k: v for k, v in doc["surface"].items() if not k.endswith("_cov")}
    bare = CoefficientSet.from_dict(doc)
    assert not bare.has_errors
    return str(save_coefficients(bare, out_dir / f"{name}.yaml"))


def _timed(sets: list[str], previous: Path, repeat: int) -> tuple[float, pd.DataFrame]:
    best, table = float("inf"), pd.DataFrame()
    for _ in range(repeat):
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            table = validate_runs([], sets, previous=previous)
        best = min(best, time.perf_counter() - t0)
    return best, table


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=Path, default=ROOT / "docs" / "validation" / "cases.csv",
                    help="an earlier cases.csv (default: docs/validation/cases.csv)")
    ap.add_argument("--sets", nargs="+", default=["granmix-chute-v1", "granmix-chute-v2"])
    ap.add_argument("--repeat", type=int, default=2, help="timings per side; the best is printed")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        bare = [_without_errors(n, Path(tmp)) for n in args.sets]
        t_bare, plain = _timed(bare, args.cases, args.repeat)
        t_err, full = _timed(args.sets, args.cases, args.repeat)
    n = len(full)
    same = np.allclose(full["xbar_l_model"].to_numpy(), plain["xbar_l_model"].to_numpy(), equal_nan=True)
    have = int(np.isfinite(full["xbar_l_model_se"].to_numpy()).sum())
    print(f"cases x sets: {n} rows ({len(full['case'].unique())} cases, {len(args.sets)} sets); load average "
          f"{os.getloadavg()[0]:.2f}")
    print(f"without errors: {t_bare:.2f} s ({1e3 * t_bare / n:.1f} ms a row)")
    print(f"with errors:    {t_err:.2f} s ({1e3 * t_err / n:.1f} ms a row; {have} rows with an error)")
    print(f"ratio: {t_err / t_bare:.2f} (five solves a row against one: at most 5)")
    print(f"predicted xbar_l the same on both sides: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
