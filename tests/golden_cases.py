"""The scenes whose rendered LIGGGHTS inputs are kept as golden files in tests/data/golden."""

from __future__ import annotations

from typing import Any

GOLDEN: dict[str, tuple[str, dict[str, Any]]] = {
    "tiny-bidisperse": ("tiny", {}),
    "tiny-pure-small": ("tiny", {"feed": {"c_l": 0.0}}),
    "tiny-pure-large": ("tiny", {"feed": {"c_l": 1.0}, "species": {"R_rho": 3.0}}),
    "tiny-size-spread": ("tiny", {"species": {"size_spread": 0.1}}),
    "paper-Rrho2": ("paper", {"species": {"R_rho": 2.0}}),
}
