"""Property-based tests: generated corrupt dump sequences are refused clearly.

A valid synthetic run laid out as the engine's (:func:`tests.synthetic.rising_heap_run`
with ``engine_layout``: 9 dump files, a frame every 5000 steps from step 0 to 40000,
run.json) is damaged in one way per example: truncated at a random byte, frames
deleted, files emptied, a bad value (non-finite, letters, a malformed number) in a
column the analysis reads, or a row with too few columns. Every example must give
``granmix analyse`` (in-process, :func:`granmix.cli.main`) exit code 2, one paragraph
naming the damaged file (and the line, where there is one), no traceback, and no
metrics.json or profile.csv.

Values in the columns the analysis does not read (``y``) are counted but not parsed, by
design (granmix.measure.dumps), so they are not generated here.
"""

from __future__ import annotations

import io
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager, redirect_stderr
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from granmix.cli import main
from granmix.measure.dumps import dump_files

from tests.synthetic import rising_heap_run

#: Examples per property: 5 properties, about 0.05 s an example, well under a minute in all
#: (``GRANMIX_PROPERTY_EXAMPLES`` sets another number, for a longer search).
EXAMPLES = int(os.environ.get("GRANMIX_PROPERTY_EXAMPLES", "40"))
PROPERTY = settings(max_examples=EXAMPLES, deadline=None, derandomize=False,
                    suppress_health_check=[HealthCheck.too_slow])

_TEMPLATE: Path | None = None
#: Columns analyse reads, and their fields (1-based) in the synthetic dump's rows.
READ_COLUMNS = {"id": 1, "type": 2, "x": 3, "z": 5, "vx": 6, "vz": 7, "radius": 8}
HEADER_LINES = 9


def template() -> Path:
    """The valid run every example starts from (built once)."""
    global _TEMPLATE
    if _TEMPLATE is None:
        _TEMPLATE = Path(tempfile.mkdtemp(prefix="granmix-props-")) / "run"
        rising_heap_run(_TEMPLATE, n_particles=300, n_frames=8, seed=4, engine_layout=True)
    return _TEMPLATE


@contextmanager
def fresh_run() -> Iterator[Path]:
    where = Path(tempfile.mkdtemp(prefix="granmix-example-"))
    try:
        run = where / "run"
        shutil.copytree(template(), run)
        yield run
    finally:
        shutil.rmtree(where, ignore_errors=True)


def test_the_template_is_valid() -> None:
    with fresh_run() as run:
        code, err = analyse(run)
        assert code == 0, err
        assert [p.name for p in dump_files(run)] == [f"dump.{s}.liggghts" for s in range(0, 40001, 5000)]


def analyse(run: Path) -> tuple[int, str]:
    """``granmix analyse RUN`` in-process: exit code and standard error."""
    err = io.StringIO()
    with redirect_stderr(err):
        code = main(["analyse", str(run)])
    return code, err.getvalue()


def assert_refused(run: Path, *needles: str) -> str:
    code, err = analyse(run)
    assert code == 2, err
    assert err.startswith("granmix analyse: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err and "internal error" not in err, err
    for needle in needles:
        assert needle in err, (needle, err)
    assert not (run / "metrics.json").exists() and not (run / "profile.csv").exists()
    return err


def edit_row(run: Path, index: int, row: int, change: Callable[[list[str]], str]) -> tuple[Path, int]:
    """Replace an atom row (``row`` modulo their number) of the ``index``-th dump by ``change(its fields)``.

    Returns the file and the 1-based line changed.
    """
    f = dump_files(run)[index]
    lines = f.read_text().split("\n")
    k = HEADER_LINES + row % int(lines[3])
    lines[k] = change(lines[k].split())
    f.write_text("\n".join(lines), encoding="utf-8")
    return f, k + 1


def line_named(err: str, name: str) -> int:
    """The line number the message gives for file ``name``."""
    m = re.search(re.escape(name) + r": line (\d+)", err)
    assert m is not None, err
    return int(m.group(1))


@PROPERTY
@given(index=st.integers(0, 8), where=st.floats(0.0, 1.0, exclude_max=True))
def test_a_file_truncated_at_any_byte_is_refused(index: int, where: float) -> None:
    with fresh_run() as run:
        f = dump_files(run)[index]
        data = f.read_bytes()
        cut = int(where * len(data))
        f.write_bytes(data[:cut])
        if cut == 0:
            assert_refused(run, f"post/{f.name} is empty")
        else:
            err = assert_refused(run, f"post/{f.name}: line ", "truncated")
            assert 1 <= line_named(err, f.name) <= data[:cut].count(b"\n") + 2  # the line cut, or the one expected next


@PROPERTY
@given(gone=st.sets(st.integers(0, 8), min_size=1, max_size=8))
def test_missing_frames_are_refused_naming_each(gone: set[int]) -> None:
    with fresh_run() as run:
        files = dump_files(run)
        for i in gone:
            files[i].unlink()
        assert_refused(run, *(f"post/{files[i].name} is missing" for i in sorted(gone)))


@PROPERTY
@given(emptied=st.sets(st.integers(0, 8), min_size=1), gz=st.booleans())
def test_empty_files_are_refused_naming_each(emptied: set[int], gz: bool) -> None:
    import gzip

    with fresh_run() as run:
        files = dump_files(run)
        for i in emptied:
            if gz:  # a compressed file that holds nothing
                files[i].unlink()
                files[i] = files[i].with_name(files[i].name + ".gz")
                files[i].write_bytes(gzip.compress(b""))
            else:
                files[i].write_bytes(b"")
        assert_refused(run, *(f"post/{files[i].name} is empty" for i in sorted(emptied)))


#: Spellings that are not a finite number, beside generated letters.
SPECIAL = ["nan", "NaN", "-nan", "inf", "-inf", "+Inf", "Infinity", "1.2.3", "--1", "1e", "e5", "0x10",
           "1_0", "\u0661", "1,5", "."]
BAD_VALUE = st.one_of(st.sampled_from(SPECIAL),
                      st.text(alphabet="bcdghjkmopqrsuvwxz0123456789.+-", min_size=1, max_size=8)
                      .filter(lambda t: re.search("[a-z]", t) is not None))


@PROPERTY
@given(index=st.integers(1, 8), row=st.integers(0, 10_000), column=st.sampled_from(sorted(READ_COLUMNS)),
       bad=BAD_VALUE)
def test_a_bad_value_names_the_file_line_and_column(index: int, row: int, column: str, bad: str) -> None:
    def put(fields: list[str]) -> str:
        fields[READ_COLUMNS[column] - 1] = bad
        return " ".join(fields)

    with fresh_run() as run:
        f, line = edit_row(run, index, row, put)
        err = assert_refused(run, f"post/{f.name}: line {line}: column {column!r}")
        assert "not a number" in err or "not a finite number" in err


@PROPERTY
@given(index=st.integers(1, 8), row=st.integers(0, 10_000), drop=st.integers(1, 8), how_many=st.integers(1, 3))
def test_a_row_with_too_few_columns_is_refused(index: int, row: int, drop: int, how_many: int) -> None:
    left = 8 - len(range(8)[drop - 1:drop - 1 + how_many])

    def cut(fields: list[str]) -> str:
        return " ".join(fields[:drop - 1] + fields[drop - 1 + how_many:]) + " "

    with fresh_run() as run:
        f, line = edit_row(run, index, row, cut)
        assert_refused(run, f"post/{f.name}: line {line}: expected 8 fields", f"found {left} fields")
