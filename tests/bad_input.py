"""Bad input for the property-based tests (hypothesis): a field of a schema, a value it refuses, its YAML.

Each strategy draws a :class:`Bad`: where the bad value goes (a dotted path), how it is
spelled in YAML, and what the refusal must say (the field, or the line of a duplicate
key). The values come from the schemas themselves (``workflow/schemas``), so a field
added there is tried too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from hypothesis import strategies as st

from granmix.core.schema import load_schema

NUMERIC = frozenset({"number", "integer"})


@dataclass(frozen=True)
class Bad:
    """A bad entry: ``path`` set to the YAML text ``text``; the message must contain every part of ``expect``."""

    kind: str
    path: tuple[str, ...]
    text: str
    expect: tuple[str, ...]
    duplicate: bool = False
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def dotted(self) -> str:
        return ".".join(self.path)


def _types(sub: dict[str, Any]) -> set[str]:
    t = sub.get("type", ())
    return {t} if isinstance(t, str) else set(t)


def leaves(schema_name: str) -> list[tuple[tuple[str, ...], dict[str, Any]]]:
    """Every leaf field of a schema, with its sub-schema, below the top level."""
    out: list[tuple[tuple[str, ...], dict[str, Any]]] = []

    def walk(schema: dict[str, Any], prefix: tuple[str, ...]) -> None:
        for key, sub in schema.get("properties", {}).items():
            if sub.get("type") == "object" and "properties" in sub:
                walk(sub, (*prefix, key))
            elif prefix:
                out.append(((*prefix, key), sub))

    walk(load_schema(schema_name), ())
    return out


def numeric_leaves(schema_name: str) -> list[tuple[tuple[str, ...], dict[str, Any]]]:
    return [(p, s) for p, s in leaves(schema_name) if _types(s) & NUMERIC]


def spell(value: float) -> st.SearchStrategy[str]:
    """YAML spellings of a finite number: repr (``1e-05``), exponent forms, fixed point."""
    options = [repr(value), f"{value:.7e}", f"{value:.7E}", f"{value:+.7e}"]
    if abs(value) >= 1e-3:
        options.append(f"{value:.9f}")
    return st.sampled_from(options)


def _outside(sub: dict[str, Any]) -> st.SearchStrategy[tuple[float | int, str]]:
    """A value outside the sub-schema's range, and the words of the bound it breaks."""
    integer = "integer" in _types(sub) and "number" not in _types(sub)
    bounds: list[st.SearchStrategy[tuple[float | int, str]]] = []
    step = st.floats(min_value=1e-3, max_value=1e3)
    for key, sign, words in (("maximum", 1, "must be <="), ("exclusiveMaximum", 1, "must be <"),
                             ("minimum", -1, "must be >="), ("exclusiveMinimum", -1, "must be >")):
        if key not in sub:
            continue
        bound = sub[key]
        exclusive = key.startswith("exclusive")
        if integer:
            bounds.append(st.integers(min_value=0 if exclusive else 1, max_value=10**6).map(
                lambda k, b=bound, s=sign, w=words: (int(b) + s * k, w)))
        else:
            bounds.append(step.map(lambda d, b=bound, s=sign, w=words, e=exclusive:
                                   ((b + s * d * (1 + abs(b))) if not (e and d < 2e-3) else b, w)))
    return st.one_of(bounds)


@st.composite
def bad_value(draw: st.DrawFn, schema_name: str) -> Bad:
    """A numeric field of ``schema_name`` set to a non-finite, wrongly typed, fractional or out-of-range value."""
    path, sub = draw(st.sampled_from(numeric_leaves(schema_name)))
    dotted = ".".join(path)
    kinds = ["non-finite", "type"]
    if any(k in sub for k in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum")):
        kinds.append("range")
    if "integer" in _types(sub) and "number" not in _types(sub):
        kinds.append("fraction")
    kind = draw(st.sampled_from(kinds))
    if kind == "non-finite":
        text, shown = draw(st.sampled_from([(".nan", "nan"), (".NaN", "nan"), (".inf", "inf"), ("+.inf", "inf"),
                                            ("-.inf", "-inf"), (".Inf", "inf")]))
        return Bad(kind, path, text, (f"{dotted} = {shown}: must be a finite number",))
    if kind == "type":
        text = draw(st.one_of(
            st.from_regex(r"[A-Za-z][A-Za-z0-9 _-]{0,8}", fullmatch=True).map(lambda s: repr(s.strip() or "x")),
            st.sampled_from(["[1, 2]", "{a: 1}", "[]", "{}", "true", "false", "'5e-4'", "'1.5'"]),
        ))
        return Bad(kind, path, text, (f"{dotted} = ", "must be of type"))
    if kind == "fraction":
        value = draw(st.floats(min_value=-1e6, max_value=1e6).filter(lambda x: not float(x).is_integer()))
        return Bad(kind, path, draw(spell(value)), (f"{dotted} = ", "must be"))
    value, words = draw(_outside(sub))
    text = str(value) if isinstance(value, int) else draw(spell(float(value)))
    assert math.isfinite(float(value))
    return Bad(kind, path, text, (f"{dotted} = ", words))


_IDENT = st.from_regex(r"[a-z][a-z_]{0,9}", fullmatch=True)


@st.composite
def unknown_key(draw: st.DrawFn, schema_name: str) -> Bad:
    """A key no section (or the top level) of the schema has."""
    schema = load_schema(schema_name)
    sections = [k for k, s in schema["properties"].items() if s.get("type") == "object" and "properties" in s]
    section = draw(st.sampled_from([None, *sections]))
    known = set((schema["properties"] if section is None else schema["properties"][section]["properties"]))
    key = draw(_IDENT.filter(lambda k: k not in known and k not in ("y", "n", "yes", "no", "on", "off", "true",
                                                                     "false", "null")))
    path = (key,) if section is None else (section, key)
    where = "top level" if section is None else section
    return Bad("unknown", path, "1", (f"unknown key(s) '{key}' at {where}",))


@st.composite
def duplicate_key(draw: st.DrawFn, schema_name: str) -> Bad:
    """A numeric field written twice (its default both times); the message names both lines."""
    path, sub = draw(st.sampled_from([(p, s) for p, s in numeric_leaves(schema_name) if len(p) == 2]))
    default = sub.get("default", 1)
    return Bad("duplicate", path, repr(default) if default is not None else "null", (), duplicate=True)


def scene_yaml(bad: Bad, head: str = "") -> tuple[str, tuple[str, ...]]:
    """The YAML text of a scene file holding ``bad`` after ``head``, and what the message must contain."""
    lines = head.splitlines()
    indent = ""
    for part in bad.path[:-1]:
        lines.append(f"{indent}{part}:")
        indent += "  "
    lines.append(f"{indent}{bad.path[-1]}: {bad.text}")
    expect = bad.expect
    if bad.duplicate:
        first = len(lines)
        lines.append(f"{indent}{bad.path[-1]}: {bad.text}")
        expect = (f"line {len(lines)}: duplicate key '{bad.path[-1]}' (first at line {first})",)
    return "\n".join(lines) + "\n", expect
