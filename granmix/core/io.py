"""File writing and reading shared by every stage.

Every file granmix writes goes through :func:`write_text_atomic` (or the JSON and
bytes forms built on it): the content is written to ``<name>.in_progress`` beside the
target and renamed over it only when complete, so a killed job never leaves a file
that looks finished. Readers name the file in every error.

>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> write_json_atomic(d / "a.json", {"x": 1.5})
>>> read_json(d / "a.json")
{'x': 1.5}
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from granmix.core.errors import ConfigError

#: Suffix of a file being written; renamed away when the write is complete.
IN_PROGRESS = ".in_progress"


def in_progress_path(path: str | Path) -> Path:
    """The temporary name a file is written under before it is renamed into place."""
    p = Path(path)
    return p.with_name(p.name + IN_PROGRESS)


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    target = Path(path)
    tmp = in_progress_path(target)
    try:
        tmp.write_bytes(data)
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    write_bytes_atomic(path, text.encode())


def json_ready(value: Any) -> Any:
    """``value`` with numpy scalars and arrays made plain and non-finite floats made ``None``."""
    if isinstance(value, Mapping):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return json_ready(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json_atomic(path: str | Path, data: Any, *, indent: int = 1, clean: bool = False) -> None:
    """Write ``data`` as JSON (a trailing newline) atomically.

    ``clean=True`` passes the data through :func:`json_ready` first (numpy values,
    NaN and infinities become plain numbers and ``null``).
    """
    payload = json_ready(data) if clean else data
    write_text_atomic(path, json.dumps(payload, indent=indent) + "\n")


def read_json(path: str | Path, *, what: str = "file") -> Any:
    """Parse a JSON file; a missing or broken file is a :class:`ConfigError` naming it."""
    p = Path(path)
    try:
        return json.loads(p.read_text())
    except FileNotFoundError as err:
        raise ConfigError(f"{p}: no such {what}") from err
    except json.JSONDecodeError as err:
        raise ConfigError(f"{p}: not valid JSON (line {err.lineno}, column {err.colno}): {err.msg}") from err
