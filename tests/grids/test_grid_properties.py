"""Property-based: generated bad grid files are refused when the grid loads, clearly, writing nothing.

Each generated grid holds one bad entry: a bad value (non-finite, wrong type, fractional
integer, out of range; tests/bad_input.py) in a point, a product, the grid's or a series'
overrides; an unknown dotted field in a point (a near miss of a real one, or any name);
a bad grid setting (ranks); a duplicate key; a series that yields no case; or a series
with two feeds. ``granmix cases GRID.yaml`` must exit with 2 and one line naming the file
and the field (or line), without a traceback, and nothing may be written.
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from granmix.cli import main
from granmix.core.schema import dotted_fields
from tests.bad_input import Bad, bad_value, spell

PROPERTY = settings(max_examples=500, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
POINT_FIELDS = [f for f in dotted_fields("scene") if f.count(".") == 1 and not f.startswith("outputs.")]
HEAD = "grid: g\nscene: tiny\n"


def run_cases(path: Path) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["cases", str(path)])
    return code, err.getvalue()


def check(text: str, expect: tuple[str, ...]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "grid.yaml"
        path.write_text(text)
        here = os.getcwd()
        os.chdir(tmp)
        try:
            code, err = run_cases(path)
        finally:
            os.chdir(here)
        assert code == 2, (text, err)
        assert err.startswith(f"granmix cases: error: {path}: ") and err.count("\n") == 1, (text, err)
        assert "Traceback" not in err
        for part in expect:
            assert part in err, (part, text, err)
        assert sorted(p.name for p in Path(tmp).iterdir()) == ["grid.yaml"]  # nothing written


def _flat(bad: Bad) -> bool:
    return len(bad.path) == 2


@st.composite
def bad_in_a_point(draw: st.DrawFn) -> tuple[str, tuple[str, ...]]:
    bad = draw(bad_value("scene").filter(_flat))
    where = draw(st.sampled_from(["points", "product", "second point"]))
    other = "species.R_d: 1.25" if bad.dotted == "species.R_rho" else "species.R_rho: 2"
    if where == "points":
        body = f"    points:\n      - {{{bad.dotted}: {bad.text}}}\n"
    elif where == "second point":
        body = f"    points:\n      - {{{other}}}\n      - {{{other}, {bad.dotted}: {bad.text}}}\n"
    else:
        values = other.replace(": ", ": [") + "]"
        body = f"    product:\n      {values}\n      {bad.dotted}: [{bad.text}]\n"
    return HEAD + "series:\n  - name: s\n" + body, (bad.dotted, "series[0]")


@st.composite
def bad_in_overrides(draw: st.DrawFn) -> tuple[str, tuple[str, ...]]:
    bad = draw(bad_value("scene").filter(_flat))
    section, key = bad.path
    block = f"{{{section}: {{{key}: {bad.text}}}}}"
    if draw(st.booleans()):
        return HEAD + f"overrides: {block}\nseries:\n  - name: s\n    points: [{{species.R_rho: 2}}]\n", (bad.dotted,)
    return (HEAD + f"series:\n  - name: s\n    overrides: {block}\n    points: [{{species.R_rho: 2}}]\n",
            (bad.dotted, "series[0]"))


def _near_miss(name: str, data: st.DataObject) -> str:
    i = data.draw(st.integers(min_value=0, max_value=len(name) - 1))
    how = data.draw(st.sampled_from(["drop", "double", "swap", "replace"]))
    if how == "drop":
        return name[:i] + name[i + 1:]
    if how == "double":
        return name[:i] + name[i] + name[i:]
    if how == "swap" and i + 1 < len(name):
        return name[:i] + name[i + 1] + name[i] + name[i + 2:]
    return name[:i] + data.draw(st.sampled_from("abcdxyz_")) + name[i + 1:]


@st.composite
def unknown_point_field(draw: st.DrawFn) -> tuple[str, tuple[str, ...]]:
    data = draw(st.data())
    if draw(st.booleans()):
        name = _near_miss(draw(st.sampled_from(POINT_FIELDS)), data)
    else:
        name = draw(st.from_regex(r"[a-z][a-z_]{0,6}\.[A-Za-z][A-Za-z_]{0,6}", fullmatch=True))
    name = name.strip(".") or "x.y"
    if name in dotted_fields("scene") or "." not in name or name.startswith(".") or ".." in name:
        name = "zz." + name.replace(".", "_")
    where = draw(st.sampled_from(["points", "product", "snapshots"]))
    if where == "points":
        body = f"    points: [{{{name}: 1}}]\n"
    elif where == "product":
        body = f"    product: {{{name}: [1]}}\n"
    else:
        body = f"    points: [{{species.R_rho: 2}}]\n    snapshots: [{{{name}: 1}}]\n"
    return HEAD + "series:\n  - name: s\n" + body, (f"unknown field '{name}'", "series[0] (s)")


@st.composite
def bad_setting(draw: st.DrawFn) -> tuple[str, tuple[str, ...]]:
    value = draw(st.one_of(
        st.sampled_from([".nan", ".inf", "-.inf", "0", "-1", "4097", "'two'", "[2]", "true", "2.5", "1e9"]),
        st.floats(min_value=0.01, max_value=1e4).filter(lambda x: not x.is_integer()).flatmap(spell),
    ))
    return HEAD + f"ranks: {value}\nseries:\n  - name: s\n    points: [{{species.R_rho: 2}}]\n", ("ranks = ",)


@st.composite
def duplicate(draw: st.DrawFn) -> tuple[str, tuple[str, ...]]:
    where = draw(st.sampled_from(["top", "series", "point"]))
    if where == "top":
        return (HEAD + "ranks: 1\nranks: 2\nseries:\n  - name: s\n    points: [{species.R_rho: 2}]\n",
                ("line 4: duplicate key 'ranks' (first at line 3)",))
    if where == "series":
        return (HEAD + "series:\n  - name: s\n    points: [{species.R_rho: 2}]\n    name: t\n",
                ("line 6: duplicate key 'name' (first at line 4)",))
    field = draw(st.sampled_from(POINT_FIELDS))
    return (HEAD + f"series:\n  - name: s\n    points:\n      - {{{field}: 1, {field}: 2}}\n",
            (f"line 6: duplicate key '{field}' (first at line 6)",))


@st.composite
def no_case_or_two_feeds(draw: st.DrawFn) -> tuple[str, tuple[str, ...]]:
    name = draw(st.from_regex(r"[a-z][a-z0-9_-]{0,8}", fullmatch=True).filter(
        lambda n: n not in ("y", "n", "yes", "no", "on", "off", "true", "false", "null")))
    if draw(st.booleans()):
        body = draw(st.sampled_from(["    points: []\n", "    product: {}\n", "    points: []\n    product: {}\n", ""]))
        return HEAD + f"series:\n  - name: {name}\n" + body, (f"series[0] ({name})", "yields no case")
    a, b = draw(st.lists(st.sampled_from([0.05, 0.1, 0.2, 0.3, 0.5]), min_size=2, max_size=2, unique=True))
    return (HEAD + f"series:\n  - name: {name}\n    product: {{feed.c_l: [{a}, {b}]}}\n",
            (f"series[0] ({name})", "several feeds", "one series per feed"))


@PROPERTY
@given(case=st.one_of(bad_in_a_point(), bad_in_overrides(), unknown_point_field(), bad_setting(), duplicate(),
                      no_case_or_two_feeds()))
def test_bad_grid_files_are_refused_when_the_grid_loads(case: tuple[str, tuple[str, ...]]) -> None:
    text, expect = case
    check(text, expect)
