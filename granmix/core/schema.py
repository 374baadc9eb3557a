"""The schema door: JSON Schemas of every file granmix reads, their defaults, layering
and validation with messages that name the file, the field, the value and what is allowed.

The JSON Schemas in ``workflow/schemas/`` are the single definition of every field;
the Snakefile validates its configs against the same files.

>>> validate({"species": {"R_d": 0.8}}, "scene", source="s.yaml")
Traceback (most recent call last):
...
granmix.core.errors.ConfigError: s.yaml: species.R_d = 0.8: must be >= 1 (the larger species is l, so R_d = d_l / d_s >= 1)
"""

from __future__ import annotations

import copy
import functools
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from granmix.core.errors import ConfigError

#: The installed package's directory (``granmix/``).
PACKAGE_DIR = Path(__file__).resolve().parent.parent

# Ranges set by the stability battery, said when they are exceeded.
_RANGE_HINTS = {
    "species.R_d": "the range the stability battery measured, docs/stability.md",
    "species.R_rho": "0.1 to 10 is the range the stability battery measured, docs/stability.md",
}
# A few fields have physical meanings worth repeating when they are violated.
_FIELD_HINTS = {
    "species.R_d": "the larger species is l, so R_d = d_l / d_s >= 1",
    "species.R_rho": "R_rho = rho_l / rho_s is a ratio of densities",
    "feed.c_l": "c_l is a volume fraction",
    "contacts.restitution": "restitution is in (0, 1]",
    "contacts.t_c": "t_c is a collision time in s",
}


def schema_dir() -> Path:
    """Directory holding the JSON Schemas (``workflow/schemas`` in a checkout)."""
    bundled = PACKAGE_DIR / "_schemas"
    if bundled.is_dir():
        return bundled
    return PACKAGE_DIR.parent / "workflow" / "schemas"


@functools.cache
def load_schema(name: str) -> dict[str, Any]:
    """Return the parsed schema ``<name>.schema.yaml``."""
    path = schema_dir() / f"{name}.schema.yaml"
    with path.open() as fh:
        return yaml.safe_load(fh)


def schema_defaults(schema: Mapping[str, Any]) -> dict[str, Any]:
    """Nested dictionary of the ``default`` of every property of an object schema."""
    out: dict[str, Any] = {}
    for key, sub in schema.get("properties", {}).items():
        if sub.get("type") == "object" and "properties" in sub:
            out[key] = schema_defaults(sub)
        elif "default" in sub:
            out[key] = copy.deepcopy(sub["default"])
    return out


def deep_merge(base: Mapping[str, Any], top: Mapping[str, Any]) -> dict[str, Any]:
    """Return ``base`` updated recursively by ``top`` (neither is modified)."""
    out = copy.deepcopy(dict(base))
    for key, value in top.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _field_path(error: Any) -> str:
    parts = [str(p) for p in error.absolute_path]
    return ".".join(parts) if parts else "(top level)"


def _describe(error: Any) -> str:
    """Turn a jsonschema error into 'field = value: what is allowed'."""
    field = _field_path(error)
    validator = error.validator
    value = error.instance
    hint = _FIELD_HINTS.get(field)
    suffix = f" ({hint})" if hint else ""
    if validator == "additionalProperties":
        allowed = sorted(error.schema.get("properties", {}))
        extra = sorted(set(value) - set(allowed)) if isinstance(value, Mapping) else []
        where = field if field != "(top level)" else "top level"
        return f"unknown key(s) {', '.join(map(repr, extra))} at {where}; allowed keys are: {', '.join(allowed)}"
    if validator == "type":
        return f"{field} = {value!r}: must be of type {error.validator_value}, not {type(value).__name__}"
    if validator == "minimum":
        if field == "species.R_rho":
            suffix = f" ({_RANGE_HINTS[field]})"
        return f"{field} = {value!r}: must be >= {error.validator_value}{suffix}"
    if validator == "exclusiveMinimum":
        return f"{field} = {value!r}: must be > {error.validator_value}{suffix}"
    if validator == "maximum":
        hint = _RANGE_HINTS.get(field)
        return f"{field} = {value!r}: must be <= {error.validator_value}" + (f" ({hint})" if hint else suffix)
    if validator == "exclusiveMaximum":
        return f"{field} = {value!r}: must be < {error.validator_value}{suffix}"
    if validator == "enum":
        return f"{field} = {value!r}: must be one of {', '.join(map(repr, error.validator_value))}"
    return f"{field} = {value!r}: {error.message}"


def validate(data: Mapping[str, Any], schema_name: str, *, source: str) -> None:
    """Check ``data`` against a granmix schema; raise :class:`ConfigError` on the first problem.

    Parameters
    ----------
    data : mapping
        The parsed file.
    schema_name : str
        ``scene``, ``grid`` or another name under ``workflow/schemas``.
    source : str
        The file name (or a label) to put in the message.
    """
    import jsonschema

    schema = load_schema(schema_name)
    validator_cls = jsonschema.validators.validator_for(schema)
    validator = validator_cls(schema)
    errors = sorted(validator.iter_errors(data), key=lambda e: (len(e.absolute_path), list(map(str, e.absolute_path))))
    if errors:
        raise ConfigError(f"{source}: {_describe(errors[0])}")


def read_yaml(path: Path) -> dict[str, Any]:
    """Read a YAML mapping; errors name the file."""
    try:
        with Path(path).open() as fh:
            data = yaml.safe_load(fh)
    except FileNotFoundError as err:
        raise ConfigError(f"{path}: no such file") from err
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not valid YAML: {err}") from err
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of fields, found {type(data).__name__}")
    return data
