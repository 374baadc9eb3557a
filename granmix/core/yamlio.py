"""Reading user YAML: numbers as YAML 1.2 spells them, duplicate keys refused, errors on one line.

PyYAML resolves plain scalars by YAML 1.1, where ``5e-4`` (no dot, no exponent sign)
is a string. :class:`Loader` is :class:`yaml.SafeLoader` with the float resolver of the
YAML 1.2 core schema (``5e-4``, ``-5e-4``, ``1E3``, ``.5``, ``+1.5e+2``; ``.nan`` and
``.inf`` stay floats, refused later by the finite check of
:func:`granmix.core.schema.validate`), and it refuses a key that a mapping repeats
(PyYAML keeps the last). Every user file granmix parses goes through it:
:func:`read_yaml` for files, :func:`parse_value` for ``--set FIELD=VALUE``.

>>> parse_value("5e-4", source="--set contacts.t_c")
0.0005
>>> parse_value("{a: 1, a: 2}", source="--set x")
Traceback (most recent call last):
...
granmix.core.errors.ConfigError: --set x: line 1: duplicate key 'a' (first at line 1)
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import yaml

from granmix.core.errors import ConfigError

FLOAT_TAG = "tag:yaml.org,2002:float"
MERGE_TAG = "tag:yaml.org,2002:merge"

#: Plain scalars read as floats: the YAML 1.2 core schema's numbers with a dot or an
#: exponent (``1.5``, ``.5``, ``5.``, ``5e-4``, ``1E3``, ``+1.5e+2``), its ``.inf`` and
#: ``.nan``, and the YAML 1.1 forms PyYAML already read (``1_000.5``, ``1:30.0``).
YAML_FLOAT = re.compile(
    r"""^(?:
        [-+]?[0-9][0-9_]*\.[0-9_]*(?:[eE][-+]?[0-9]+)?
      | [-+]?\.[0-9][0-9_]*(?:[eE][-+]?[0-9]+)?
      | [-+]?[0-9][0-9_]*[eE][-+]?[0-9]+
      | [-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+\.[0-9_]*
      | [-+]?\.(?:inf|Inf|INF)
      | \.(?:nan|NaN|NAN)
    )$""",
    re.X,
)


class DuplicateKeyError(yaml.YAMLError):
    """A mapping names one key twice (lines counted from 1)."""

    def __init__(self, key: Any, line: int, first: int) -> None:
        self.key, self.line, self.first = key, line, first
        super().__init__(f"line {line}: duplicate key {key!r} (first at line {first})")


class Loader(yaml.SafeLoader):
    """:class:`yaml.SafeLoader` with YAML 1.2 floats that refuses duplicate keys."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:  # type: ignore[override]
        """The mapping of ``node``; :class:`DuplicateKeyError` when a key is repeated.

        Keys merged in with ``<<`` may be overridden; only the keys written in the
        mapping itself are compared.
        """
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == MERGE_TAG:
                    continue
                key = self.construct_object(key_node, deep=True)
                line = key_node.start_mark.line + 1
                try:
                    first = seen.get(key)
                except TypeError:  # an unhashable key: the constructor says so
                    continue
                if first is not None:
                    raise DuplicateKeyError(key, line, first)
                seen[key] = line
        return super().construct_mapping(node, deep=deep)


def _float_resolvers() -> dict[Any, list[tuple[str, Any]]]:
    """SafeLoader's implicit resolvers with the float resolver replaced, in its place."""
    out: dict[Any, list[tuple[str, Any]]] = {}
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items():
        out[first] = [(tag, YAML_FLOAT if tag == FLOAT_TAG else rx) for tag, rx in resolvers]
    for first in "-+0123456789.":
        if not any(tag == FLOAT_TAG for tag, _ in out.setdefault(first, [])):
            out[first].insert(0, (FLOAT_TAG, YAML_FLOAT))
    return out


Loader.yaml_implicit_resolvers = _float_resolvers()


def _one_line(err: yaml.YAMLError) -> str:
    """A YAML error as ``line N, column M: problem`` on one line."""
    if isinstance(err, DuplicateKeyError):
        return str(err)
    if isinstance(err, yaml.MarkedYAMLError) and err.problem_mark is not None:
        mark = err.problem_mark
        what = err.problem or "not valid YAML"
        context = f" ({err.context})" if err.context else ""
        return f"line {mark.line + 1}, column {mark.column + 1}: not valid YAML: {what}{context}"
    return "not valid YAML: " + " ".join(str(err).split())


def load_yaml_text(text: str, *, source: str) -> Any:
    """Parse YAML ``text`` with :class:`Loader`; a :class:`ConfigError` names ``source``."""
    try:
        return yaml.load(text, Loader=Loader)  # noqa: S506 - Loader is a SafeLoader
    except yaml.YAMLError as err:
        raise ConfigError(f"{source}: {_one_line(err)}") from err


def read_text(path: str | Path) -> str:
    """Text of a user file; a :class:`ConfigError` names the file when it cannot be read."""
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except FileNotFoundError as err:
        raise ConfigError(f"{path}: no such file") from err
    except IsADirectoryError as err:
        raise ConfigError(f"{path}: is a directory, not a file") from err
    except UnicodeDecodeError as err:
        raise ConfigError(f"{path}: not UTF-8 text (byte {err.start}); a YAML file is text") from err
    except PermissionError as err:
        raise ConfigError(f"{path}: cannot be read (permission denied)") from err


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping with :class:`Loader`; errors name the file (and the line).

    An empty file (or one holding only comments) is an empty mapping; the callers that
    need fields refuse it with their own message.
    """
    data = load_yaml_text(read_text(path), source=str(path))
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of fields, found {type(data).__name__}")
    return data


def parse_value(raw: str, *, source: str) -> Any:
    """The value of ``--set FIELD=VALUE`` text, read as a YAML scalar (or flow collection).

    >>> parse_value("1E3", source="--set x"), parse_value("12", source="--set x"), parse_value("paper", source="--set x")
    (1000.0, 12, 'paper')
    """
    return load_yaml_text(raw, source=source)


def yaml11_spelling(text: str) -> str | None:
    """A spelling of the number ``text`` that a YAML 1.1 reader also takes as a float, or None.

    >>> yaml11_spelling("5e-4"), yaml11_spelling("1E3"), yaml11_spelling("-.5"), yaml11_spelling("abc")
    ('5.0e-4', '1.0E+3', '-0.5', None)
    """
    m = re.fullmatch(r"\s*([-+]?)([0-9]*)(?:\.([0-9]*))?(?:([eE])([-+]?)([0-9]+))?\s*", text)
    if m is None or not YAML_FLOAT.match(text.strip()) or not (m.group(2) or m.group(3)):
        return None
    sign, whole, frac, e, esign, exp = m.groups()
    out = f"{sign}{whole or '0'}.{frac or '0'}"
    return out + (f"{e}{esign or '+'}{exp}" if e else "")


def read_json_or_yaml(path: str | Path) -> dict[str, Any]:
    """A config file that is JSON or YAML (as Snakemake takes them), read as a mapping."""
    text = read_text(path)
    if str(path).endswith(".json"):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise ConfigError(f"{path}: line {err.lineno}, column {err.colno}: not valid JSON: {err.msg}") from err
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: the top level must be a mapping of fields, found {type(data).__name__}")
        return data
    return read_yaml(path)
