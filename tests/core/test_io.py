"""Atomic writes, JSON reading, schema layering and ids of the shared core."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from granmix.core import io
from granmix.core.errors import ConfigError
from granmix.core.ids import case_id
from granmix.core.schema import deep_merge, read_yaml, schema_defaults, validate


def test_atomic_write_leaves_no_partial_file_when_it_fails(tmp_path: Path) -> None:
    target = tmp_path / "a.json"
    io.write_json_atomic(target, {"x": 1})

    with pytest.raises(TypeError):
        io.write_json_atomic(target, {"x": object()})
    assert io.read_json(target) == {"x": 1}  # the old content stays
    assert not list(tmp_path.glob("*.in_progress"))
    with pytest.raises(FileNotFoundError):
        io.write_text_atomic(tmp_path / "missing" / "b.txt", "x")
    assert not list((tmp_path).rglob("*.in_progress"))


def test_json_ready_makes_numpy_plain_and_non_finite_null() -> None:
    data = {"a": np.float64(1.5), "b": np.arange(3), "c": float("nan"), "d": (np.int64(2), math.inf)}
    assert io.json_ready(data) == {"a": 1.5, "b": [0, 1, 2], "c": None, "d": [2, None]}


def test_read_json_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"x.json: no such file"):
        io.read_json(tmp_path / "x.json")
    (tmp_path / "x.json").write_text('{"a": 1,\n "b": }')
    with pytest.raises(ConfigError, match=r"x.json: not valid JSON \(line 2, column 7\)"):
        io.read_json(tmp_path / "x.json")


def test_layering_helpers() -> None:
    base = {"a": {"b": 1, "c": 2}, "d": 3}
    top = {"a": {"c": 5}, "e": 6}
    assert deep_merge(base, top) == {"a": {"b": 1, "c": 5}, "d": 3, "e": 6}
    assert base == {"a": {"b": 1, "c": 2}, "d": 3}  # not modified
    schema = {"properties": {"s": {"type": "object", "properties": {"x": {"default": 1}, "y": {}}}, "z": {"default": [1]}}}
    assert schema_defaults(schema) == {"s": {"x": 1}, "z": [1]}


def test_validate_and_read_yaml_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"^f.yaml: unknown key\(s\) 'colour' at top level"):
        validate({"colour": 1}, "scene", source="f.yaml")
    (tmp_path / "s.yaml").write_text("- a\n- b\n")
    with pytest.raises(ConfigError, match="the top level must be a mapping"):
        read_yaml(tmp_path / "s.yaml")
    with pytest.raises(ConfigError, match="no such file"):
        read_yaml(tmp_path / "none.yaml")


def test_case_id_normalises_numbers_unless_asked_not_to() -> None:
    assert case_id({"a": {"b": 2}}) == case_id({"a": {"b": 2.0}})
    assert case_id({"a": True}) != case_id({"a": 1.0})
    assert case_id({"a": 1, "name": "x"}) == case_id({"a": 1, "name": "y"})
    assert case_id({"a": 2}, numbers="as-written") != case_id({"a": 2.0}, numbers="as-written")
    assert len(case_id({})) == 10
    with pytest.raises(ValueError):
        case_id({}, numbers="int")


def test_replace_rows_keeps_the_earlier_rows_a_new_measurement_does_not_replace() -> None:
    import pandas as pd

    # R_rho 2 read as an integer in one table and 2.0 in the other is the same row
    old = pd.DataFrame({"label": ["a", "a", "b"], "R_rho": [1, 2, 2], "x": [0.1, 0.2, 0.3], "old_only": [1, 2, 3]})
    new = pd.DataFrame({"label": ["a", "c"], "R_rho": [2.0, 1.0], "x": [0.9, 0.8], "new_only": [7, 8]})
    merged = io.replace_rows(old, new, ["label", "R_rho"])
    assert list(zip(merged["label"], merged["x"])) == [("a", 0.1), ("b", 0.3), ("a", 0.9), ("c", 0.8)]
    assert set(merged.columns) == {"label", "R_rho", "x", "old_only", "new_only"}  # the union, gaps empty
    assert merged["new_only"].isna().tolist() == [True, True, False, False]
    picked = io.replace_rows(old, new, ["label", "R_rho"], ["x", "label"])
    assert list(picked.columns) == ["x", "label"] and len(picked) == 4
    # nothing measured now: the earlier table as it was (its selected columns)
    assert io.replace_rows(old, None, ["label"], ["x"])["x"].tolist() == [0.1, 0.2, 0.3]
    assert io.replace_rows(old, new.iloc[:0], ["label"]).equals(old)
