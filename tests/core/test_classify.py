"""The class rule: a class is claimed only where the uncertainty allows it."""

from __future__ import annotations

import math

import pytest

from granmix.core.classify import DECIDED, KINDS, UNDEFINED, class_kind, classify_offset, side
from granmix.core.constants import MIXED_BAND


@pytest.mark.parametrize(
    ("offset", "se", "expected"),
    [
        (0.119, 0.029, "rising"),  # 0.119 - 0.058 > 0.015
        (-0.035, 0.009, "sinking"),  # 0.035 - 0.018 > 0.015
        (0.021, 0.017, "undecided (leans rising)"),  # the demo's R_rho = 2 point
        (0.0, 0.0075, "mixed"),  # 0 + 0.015 <= 0.015: on the edge, mixed
        (0.0, 0.0076, "undecided (leans mixed)"),
        (0.016, 0.0, "rising"),  # an exact value outside the band
        (0.015, 0.0, "mixed"),  # an exact value on the band's edge
        (-0.0151, 0.0, "sinking"),
        (0.01, float("nan"), "undecided (leans mixed)"),
        (0.3, None, "undecided (leans rising)"),
        (float("nan"), 0.01, UNDEFINED),
        (None, None, UNDEFINED),
    ],
)
def test_classify_offset(offset: float | None, se: float | None, expected: str) -> None:
    assert classify_offset(offset, se) == expected


def test_rule_against_its_definition_on_a_grid() -> None:
    """Every decided class satisfies its inequality; every undecided one satisfies neither."""
    for offset in [k * 0.0025 for k in range(-40, 41)]:
        for se in [k * 0.002 for k in range(0, 20)]:
            label = classify_offset(offset, se)
            lo, hi = abs(offset) - 2 * se, abs(offset) + 2 * se
            if label in ("rising", "sinking"):
                assert lo > MIXED_BAND and math.copysign(1, offset) == (1 if label == "rising" else -1)
            elif label == "mixed":
                assert hi <= MIXED_BAND
            else:
                assert not lo > MIXED_BAND and not hi <= MIXED_BAND
                assert label == f"undecided (leans {side(offset)})"


def test_z_and_band_are_parameters() -> None:
    assert classify_offset(0.03, 0.01, z=1.0) == "rising"
    assert classify_offset(0.03, 0.01, z=2.0) == "undecided (leans rising)"
    assert classify_offset(0.03, 0.0, band=0.05) == "mixed"


def test_kinds() -> None:
    assert set(DECIDED) < set(KINDS)
    assert class_kind("undecided (leans rising)") == "undecided"
    assert class_kind(UNDEFINED) == "undefined"
    with pytest.raises(ValueError, match="not one granmix writes"):
        class_kind("wobbly")
