"""The shipped heap-calibrated set granmix-heap-v1: what it says of itself, and that it refits.

The set is data measured by granmix (docs/calibration.md, docs/validation.md); these
tests hold it to its own bins table and grid, the way the chute sets are held to theirs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from granmix.grids.cases import load_grid
from granmix.model.coefficients import SHIPPED_DIR, load_coefficients
from granmix.studies.calibration.heap import analyse_heap_table, assign_roles, build_heap_set, grid_feed_length
from granmix.studies.calibration.runs import read_table

REPO = Path(__file__).resolve().parents[2]
GRID = REPO / "workflow" / "config" / "heap-calibration.yaml"
NAME = "granmix-heap-v1"


def test_the_heap_set_says_where_it_comes_from_and_covers_its_grid() -> None:
    cs = load_coefficients(NAME)
    assert cs.name == NAME
    assert "heap-calibration.yaml" in cs.provenance["source"] and f"{NAME}.bins.csv" in cs.provenance["source"]
    assert "LIGGGHTS-PUBLIC 3.8.0" in cs.provenance["engine"]
    assert f"granmix calibrate fit-heap workflow/config/heap-calibration.yaml granmix/data/coefficients/{NAME}.bins.csv" \
        in cs.provenance["notes"]
    grid = load_grid(GRID)
    fitted = [c for s in grid.series if s.name.startswith("feed-") for c in s.cases]  # not the width checks
    R_d = [c.params["species.R_d"] for c in fitted]
    R_rho = [c.params["species.R_rho"] for c in fitted]
    assert cs.validity.R_d == (min(R_d), max(R_d)) and cs.validity.R_rho == (min(R_rho), max(R_rho))
    assert cs.has_errors
    # every fitted bin's case is a case of the grid, and the costs table names the same runs
    ids = set(grid.cases)
    bins = pd.read_csv(SHIPPED_DIR / f"{NAME}.bins.csv", dtype={"case": str}, usecols=["case"])
    costs = pd.read_csv(SHIPPED_DIR / f"{NAME}.costs.csv", dtype={"case": str})
    assert set(bins["case"]) <= ids and set(costs["case"]) == set(bins["case"])


def test_the_heap_set_refits_from_its_shipped_bins_table() -> None:
    cs = load_coefficients(NAME)
    grid = load_grid(GRID)
    bins = SHIPPED_DIR / f"{NAME}.bins.csv"
    table = assign_roles(grid, read_table(bins), source=str(bins))
    result = analyse_heap_table(table, x_min_m=grid_feed_length(grid))
    refit = build_heap_set(grid, result, name=NAME, bins_name=str(bins), date=cs.provenance["date"])
    for key in ("C_1", "C_2", "C_1_cov", "C_2_cov"):
        np.testing.assert_allclose(refit.surface[key], cs.surface[key], rtol=1e-6, atol=1e-12)
    assert refit.validity.c_l == cs.validity.c_l
