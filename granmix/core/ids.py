"""Stable ids of resolved scenes: the first hex digits of a SHA-256 of canonical JSON.

One id function for every grid and study. Numbers are hashed as floats (``2`` and
``2.0`` are the same case) unless ``numbers="as-written"``, which the calibration uses:
its run directories and the shipped coefficient sets' tables (``*.bins.csv``,
``*.costs.csv``) are keyed on ids made before numbers were normalised, and a changed id
would rerun every calibration case.

>>> case_id({"a": 2, "name": "x"}) == case_id({"a": 2.0})
True
>>> case_id({"a": 2}, numbers="as-written") == case_id({"a": 2.0}, numbers="as-written")
False
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from typing import Any

#: Hex digits of an id (40 bits: a clash needs about a million cases).
ID_LENGTH = 10
#: Scene fields left out of the id: labels that no computation reads.
ID_EXCLUDED: tuple[str, ...] = ("name",)


def canonical(value: Any) -> Any:
    """Ints become floats so that ``2`` and ``2.0`` hash alike; booleans stay."""
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return float(value)
    if isinstance(value, Mapping):
        return {k: canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [canonical(v) for v in value]
    return value


def case_id(scene: Mapping[str, Any], *, numbers: str = "float") -> str:
    """Stable id of a resolved scene (fields in :data:`ID_EXCLUDED` left out).

    Parameters
    ----------
    scene : mapping
        A resolved scene.
    numbers : {"float", "as-written"}
        ``float`` hashes every number as a float; ``as-written`` keeps ints as ints.
    """
    if numbers not in ("float", "as-written"):
        raise ValueError(f"numbers = {numbers!r}: must be 'float' or 'as-written'")
    data: Any = {k: v for k, v in scene.items() if k not in ID_EXCLUDED}
    if numbers == "float":
        data = canonical(data)
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:ID_LENGTH]
