"""The schema door: JSON Schemas of every file granmix reads, their defaults, layering
and validation with messages that name the file, the field, the value and what is allowed.

The JSON Schemas in ``workflow/schemas/`` are the single definition of every field;
the Snakefile validates its configs against the same files. :func:`validate` is the one
door for numbers: NaN and infinities are refused anywhere (no range check can catch
them), an integral float in an integer field (``seed: 12.0``) becomes an ``int`` in the
data it returns, a fractional one is refused saying an integer is wanted, and every
range is checked. Files are read by :mod:`granmix.core.yamlio` (re-exported here:
:func:`read_yaml`, :func:`parse_value`, :class:`Loader`): YAML 1.2 numbers such as
``5e-4``, duplicate keys refused with their lines.

>>> validate({"species": {"R_d": 0.8}}, "scene", source="s.yaml")
Traceback (most recent call last):
...
granmix.core.errors.ConfigError: s.yaml: species.R_d = 0.8: must be >= 1 (the larger species is l, so R_d = d_l / d_s >= 1)
"""

from __future__ import annotations

import copy
import difflib
import functools
import math
import numbers
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from granmix.core.errors import ConfigError
from granmix.core.yamlio import YAML_FLOAT, Loader, parse_value, read_json_or_yaml, read_yaml, yaml11_spelling

__all__ = [
    "PACKAGE_DIR", "Loader", "check_finite", "deep_merge", "dotted_fields", "load_schema", "optional_block",
    "parse_value", "read_workflow_config", "read_yaml", "schema_defaults", "schema_dir", "suggest", "validate",
]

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
        return yaml.load(fh, Loader=Loader)  # noqa: S506 - Loader is a SafeLoader


def schema_defaults(schema: Mapping[str, Any]) -> dict[str, Any]:
    """Nested dictionary of the ``default`` of every property of an object schema.

    An object marked ``x-granmix-optional: true`` (a block added after case ids were
    first issued, such as ``run.retire``) is left out, so a scene that does not use it
    resolves, and hashes, as before; :func:`optional_block` fills its defaults where it
    is used.
    """
    out: dict[str, Any] = {}
    for key, sub in schema.get("properties", {}).items():
        if sub.get("x-granmix-optional"):
            continue
        if sub.get("type") == "object" and "properties" in sub:
            out[key] = schema_defaults(sub)
        elif "default" in sub:
            out[key] = copy.deepcopy(sub["default"])
    return out


def optional_block(schema_name: str, path: str, scene: Mapping[str, Any]) -> dict[str, Any] | None:
    """An optional block of a resolved scene with its defaults filled in; None when absent.

    >>> optional_block("scene", "run.retire", {"run": {"retire": {"interval": 1.0}}})["depth"]
    6
    >>> optional_block("scene", "run.retire", {"run": {}}) is None
    True
    """
    node: Any = scene
    sub: Any = load_schema(schema_name)
    for part in path.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
        sub = sub["properties"][part]
    return deep_merge(schema_defaults({"properties": {k: v for k, v in sub["properties"].items()}}), node)


def deep_merge(base: Mapping[str, Any], top: Mapping[str, Any]) -> dict[str, Any]:
    """Return ``base`` updated recursively by ``top`` (neither is modified)."""
    out = copy.deepcopy(dict(base))
    for key, value in top.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def field_path(parts: Sequence[Any]) -> str:
    """Dotted path of a field, list indices in brackets: ``series[0].points[1].species.R_d``."""
    out = ""
    for part in parts:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def _field_path(error: Any) -> str:
    return field_path(list(error.absolute_path))


#: Words in unknown field names that stand for the schema's symbols (``R_density``: ``R_rho``).
_ALIASES = {"density": "rho", "diameter": "d", "concentration": "c", "fraction": "c"}


def suggest(name: str, known: Sequence[str]) -> str | None:
    """The known name closest to ``name`` (difflib, after replacing the words of :data:`_ALIASES`), or None.

    >>> suggest("species.R_density", ["species.R_d", "species.R_rho", "feed.c_l"])
    'species.R_rho'
    >>> suggest("feed.cl", ["species.R_d", "feed.c_l"]), suggest("zzz", ["species.R_d"])
    ('feed.c_l', None)
    """
    plain = name
    for word, symbol in _ALIASES.items():
        plain = plain.replace(word, symbol)
    for candidate in dict.fromkeys((plain, name)):
        match = difflib.get_close_matches(candidate, list(known), n=1, cutoff=0.6)
        if match:
            return match[0]
    return None


def dotted_fields(schema_name: str) -> list[str]:
    """Every leaf field of a scene-type schema as a dotted name (``species.R_d``), in schema order."""
    def walk(schema: Mapping[str, Any], prefix: str) -> list[str]:
        out: list[str] = []
        for key, sub in schema.get("properties", {}).items():
            if sub.get("type") == "object" and "properties" in sub:
                out += walk(sub, f"{prefix}{key}.")
            else:
                out.append(f"{prefix}{key}")
        return out

    return walk(load_schema(schema_name), "")


def _wanted(types: Any) -> set[str]:
    return {types} if isinstance(types, str) else set(types)


def _describe_type(field: str, value: Any, types: Any) -> str:
    wanted = _wanted(types)
    if isinstance(value, float) and "integer" in wanted and "number" not in wanted:
        if value.is_integer():
            return f"{field} = {value!r}: must be an integer; {value!r} is too large to be one exactly"
        return f"{field} = {value!r}: must be an integer (type integer: a whole number such as {int(value)})"
    text = f"{field} = {value!r}: must be of type {types}, not {type(value).__name__}"
    if isinstance(value, str) and wanted & {"number", "integer"} and YAML_FLOAT.match(value.strip()):
        alt = yaml11_spelling(value)
        text += (f" ({value!r} is a number in YAML 1.2 but a string to a YAML 1.1 reader such as Snakemake's"
                 + (f"; write {alt}" if alt else "") + ")")
    return text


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
        close = suggest(str(extra[0]), allowed) if len(extra) == 1 else None
        mean = f" (did you mean {close!r}?)" if close else ""
        return f"unknown key(s) {', '.join(map(repr, extra))} at {where}{mean}; allowed keys are: {', '.join(allowed)}"
    if validator == "type":
        return _describe_type(field, value, error.validator_value)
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


def check_finite(data: Any, *, source: str, path: Sequence[Any] = (), unbounded: Collection[str] = ()) -> None:
    """Refuse NaN and infinities anywhere in ``data`` (mappings and lists are searched).

    Range checks cannot catch them (every comparison with NaN is false), so this runs
    before the schema. ``unbounded`` names the fields (as :func:`field_path` writes
    them, e.g. ``validity.R_d[1]``) where ``+inf`` means "no upper bound" and is allowed.

    >>> check_finite({"species": {"R_d": float("nan")}}, source="s.yaml")
    Traceback (most recent call last):
    ...
    granmix.core.errors.ConfigError: s.yaml: species.R_d = nan: must be a finite number
    """
    if isinstance(data, Mapping):
        for key, value in data.items():
            check_finite(value, source=source, path=[*path, key], unbounded=unbounded)
    elif isinstance(data, (list, tuple)):
        for i, value in enumerate(data):
            check_finite(value, source=source, path=[*path, i], unbounded=unbounded)
    elif isinstance(data, numbers.Real) and not isinstance(data, numbers.Integral) and not math.isfinite(data):
        where = field_path(path)
        if data == math.inf and where in unbounded:
            return
        more = " (or .inf for no upper bound)" if where in unbounded else ""
        raise ConfigError(f"{source}: {where} = {float(data)!r}: must be a finite number{more}")


def _plain_copy(data: Any) -> Any:
    """A copy with every mapping a dict and every list a list (the values the conversion may replace)."""
    if isinstance(data, Mapping):
        return {key: _plain_copy(value) for key, value in data.items()}
    if isinstance(data, list):
        return [_plain_copy(value) for value in data]
    return copy.deepcopy(data)


@functools.cache
def _validator(schema_name: str) -> Any:
    """A validator of the schema whose ``integer`` refuses floats, so that 12.0 is found (and converted)."""
    import jsonschema

    schema = load_schema(schema_name)
    base = jsonschema.validators.validator_for(schema)
    checker = base.TYPE_CHECKER.redefine(
        "integer", lambda _checker, value: isinstance(value, int) and not isinstance(value, bool))
    return jsonschema.validators.extend(base, type_checker=checker)(schema)


def _all_errors(errors: Sequence[Any]) -> list[Any]:
    out: list[Any] = []
    for err in errors:
        out.append(err)
        out += _all_errors(list(err.context or []))
    return out


def _integral_float(err: Any) -> bool:
    value = err.instance
    return (err.validator == "type" and "integer" in _wanted(err.validator_value) and isinstance(value, float)
            and value.is_integer() and abs(value) <= 2.0**53)


def _assign(data: Any, path: Sequence[Any], value: Any) -> bool:
    node = data
    for part in path[:-1]:
        node = node[part]
    if not isinstance(node, (dict, list)):
        return False
    node[path[-1]] = value
    return True


def validate(data: Mapping[str, Any], schema_name: str, *, source: str) -> dict[str, Any]:
    """Check ``data`` against a granmix schema; return it with integral floats made integers.

    The one door for every number of every file granmix reads: NaN and infinities are
    refused anywhere (:func:`check_finite`), an integral float where the schema wants an
    integer (``seed: 12.0``) becomes that integer in the returned copy (a non-integral one
    is refused saying an integer is wanted), and every range of the schema is checked.

    Parameters
    ----------
    data : mapping
        The parsed file; it is not modified.
    schema_name : str
        ``scene``, ``grid`` or another name under ``workflow/schemas``.
    source : str
        The file name (or a label) to put in the message.

    Returns
    -------
    dict
        A copy of ``data`` in which every integer field holds an ``int``.

    Raises
    ------
    ConfigError
        On the first problem: ``source: field = value: what is allowed``.

    >>> validate({"run": {"seed": 12.0}}, "scene", source="s.yaml")
    {'run': {'seed': 12}}
    """
    out = _plain_copy(data)
    check_finite(out, source=source)
    validator = _validator(schema_name)
    errors = list(validator.iter_errors(out))
    for _ in range(16):  # each pass converts every integral float it finds; nested anyOf may need another
        fixes = [e for e in _all_errors(errors) if _integral_float(e)]
        if not fixes or not all([_assign(out, list(e.absolute_path), int(e.instance)) for e in fixes]):
            break
        errors = list(validator.iter_errors(out))
    errors.sort(key=lambda e: (len(e.absolute_path), list(map(str, e.absolute_path))))
    if errors:
        raise ConfigError(f"{source}: {_describe(errors[0])}")
    return out  # type: ignore[no-any-return]


#: What a workflow config file must hold, said when it holds nothing.
WORKFLOW_CONFIG_KINDS = ("a parameter grid (`grid:` and `series:`, docs/workflow.md), a cost-accuracy study "
                         "(`study:`, docs/accuracy.md) or a calibration (`fit:`, docs/calibration.md)")


def read_workflow_config(paths: Sequence[str | Path], overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The workflow's config as granmix reads it: the files merged in order, then ``overrides``.

    The Snakefile re-reads the config files Snakemake was given with :func:`read_yaml`
    (YAML 1.2 numbers, duplicate keys refused, errors naming file and line) instead of
    taking Snakemake's YAML 1.1 parse, so the workflow sees the values ``granmix cases``
    sees. ``overrides`` are the ``--config KEY=VALUE`` pairs. A file that names no field
    is refused naming it and saying what it must hold.
    """
    config: dict[str, Any] = {}
    for path in paths:
        data = read_json_or_yaml(path)
        if not data:
            raise ConfigError(f"{path}: the config file names no field; it must hold {WORKFLOW_CONFIG_KINDS}")
        config = deep_merge(config, data)
    return deep_merge(config, dict(overrides or {}))
