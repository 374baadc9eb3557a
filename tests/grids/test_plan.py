"""The grid plan: self-stopping estimates against the rule they stand for."""

from __future__ import annotations

import pytest

from granmix.core.constants import MIXED_BAND
from granmix.grids.cases import load_grid
from granmix.grids.plan import SE_STEADY, expected_stop, plan_grid
from granmix.scenes.layering import load_scene

RULE = {"check_interval": 2.0, "z": 2.0, "se": None, "se_floor": 0.01, "confirm": 2}


def test_a_case_stops_when_its_offset_clears_the_band_by_z_uncertainties() -> None:
    paper = load_scene("paper")
    u = (SE_STEADY**2 + 0.01**2) ** 0.5
    edge = MIXED_BAND + 2 * u
    assert expected_stop(paper, edge + 1e-3, RULE).decided
    assert expected_stop(paper, -(edge + 1e-3), RULE).time_s == 10.0  # 6 s transient + 2 s, then a second check
    # just inside: undecided, runs its whole duration; mixed cannot be claimed with this uncertainty
    assert expected_stop(paper, edge - 1e-3, RULE).time_s == paper["run"]["duration"]
    assert not expected_stop(paper, 0.0, RULE).decided
    # a looser rule decides mixed at zero offset
    loose = {**RULE, "z": 0.5, "se_floor": 0.0}
    assert expected_stop(paper, 0.0, loose).decided
    # a heap a quarter as wide is steady sooner
    demo = load_scene("paper", {"geometry": {"width": 0.1}, "run": {"duration": 40}})
    assert expected_stop(demo, 0.3, RULE).time_s < 10.0


def test_the_plan_orders_plain_retiring_and_stopping() -> None:
    grid = load_grid("workflow/config/demo.yaml")
    rows, totals = plan_grid(grid, list(grid.series), retire=[1.0, 4.0], stop_rule=RULE)
    assert rows and set(totals) == {"as configured", "plain", "retiring", "retiring + stopping"}
    assert totals["retiring + stopping"] <= totals["retiring"] <= totals["plain"] * (1 + 1e-12)
    assert sum(r[1]["plain"] for r in rows) == pytest.approx(totals["plain"])
