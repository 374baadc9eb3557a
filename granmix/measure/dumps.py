"""Streaming reader for LIGGGHTS ``dump custom`` text files.

A dump file holds one or more frames, each made of::

    ITEM: TIMESTEP
    <step>
    ITEM: NUMBER OF ATOMS
    <n>
    ITEM: BOX BOUNDS <flags>
    <lo> <hi> [tilt]
    <lo> <hi> [tilt]
    <lo> <hi> [tilt]
    ITEM: ATOMS <name> <name> ...
    <n rows of numbers>

LIGGGHTS writes every value with ``%g`` (six significant digits) followed by one
space, so each row ends in a space before the newline.  Files may be gzipped
(``.gz``).  Columns are found by name from the ``ITEM: ATOMS`` header.

The reader streams: it holds the file in chunks (``CHUNK_BYTES``) and fills one
frame's array at a time, so its memory is the frame being built plus one chunk,
whatever the file size.  A frame the caller keeps while the next one is read makes
the total about two frames.

Rows are converted by pandas' C parser one chunk at a time, and only the requested
columns are converted to numbers; the other columns are counted (every row must
have as many fields as the header names) but their text is not checked.

Every defect raises :class:`granmix.core.errors.DumpFormatError` naming the file and the
1-based line: a truncated frame, a header whose atom count disagrees with the rows,
a missing column, a row with the wrong number of fields, a value that is not a finite
number (``nan``, ``inf``, letters; the message names the column), or a frame whose
step is not after the previous one in the same file.  Frames before the defect have
been returned whole; the defective frame is never returned.

:func:`check_dump_sequence` checks the sequence of a run's dump files against the
steps the run must have dumped at (docs/analysis.md): a missing frame, an empty file
or frames out of order is reported, naming the file, before anything is measured from
a sequence that is not whole.
"""

from __future__ import annotations

import gzip
import io
import math
import os
import re
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from granmix.core.errors import DumpFormatError, DumpSequenceError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = [
    "Frame",
    "read_frames",
    "dump_files",
    "DumpSequence",
    "check_dump_sequence",
    "first_timestep",
    "CHUNK_BYTES",
]

#: Bytes read from the file at a time; the reader's working memory beyond the frame.
CHUNK_BYTES: int = 4 * 1024 * 1024

#: A number as LIGGGHTS writes one (``%g``); and the spellings of a non-finite one.
_NUMBER = re.compile(rb"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_NON_FINITE = re.compile(rb"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)

PathLike = str | os.PathLike[str]


@dataclass(frozen=True)
class Frame:
    """One dump frame.

    Attributes
    ----------
    path : str
        The file the frame was read from.
    line : int
        1-based line of the frame's ``ITEM: TIMESTEP`` in ``path``.
    index : int
        Position of the frame in the sequence read (0-based, counting every frame of
        every file, including frames skipped by ``select``).
    timestep : int
        The LIGGGHTS step number of the frame.
    box : (3, 2) ndarray
        Lower and upper box bounds along x, y, z (m).
    columns : tuple of str
        Names of the columns held in ``data``, in order.
    data : (N, k) ndarray of float64
        One row per particle, one column per name in ``columns`` (Fortran order, so
        each column is contiguous).  Positions in m, velocities in m/s, radii in m.
    """

    path: str
    line: int
    index: int
    timestep: int
    box: np.ndarray
    columns: tuple[str, ...]
    data: np.ndarray = field(repr=False)

    def __len__(self) -> int:
        return int(self.data.shape[0])

    def __contains__(self, name: object) -> bool:
        return name in self.columns

    def __getitem__(self, name: str) -> np.ndarray:
        """Return column ``name`` as an (N,) view of ``data``."""
        try:
            j = self.columns.index(name)
        except ValueError:
            raise KeyError(f"frame of {self.path} (line {self.line}) has no column {name!r}; "
                           f"it holds {list(self.columns)}") from None
        return self.data[:, j]

    def ids(self) -> np.ndarray:
        """Particle ids as an (N,) int64 array (requires an ``id`` column)."""
        return self["id"].astype(np.int64)

    def to_pandas(self) -> "pd.DataFrame":
        """Return the frame as a pandas DataFrame with one column per name."""
        import pandas as pd

        return pd.DataFrame({name: self.data[:, j] for j, name in enumerate(self.columns)})


def dump_files(run_dir: PathLike) -> list[Path]:
    """List a run directory's dump files in timestep order.

    Parameters
    ----------
    run_dir : path
        A run directory (see docs/run-directory.md); dumps are
        ``post/dump.<step>.liggghts`` or ``post/dump.<step>.liggghts.gz``.

    Returns
    -------
    list of Path
        Sorted by the integer step in the name.
    """
    from granmix.runs.rundir import dump_paths

    return [p for _, p in dump_paths(Path(run_dir))]


# --------------------------------------------------------------------------- the sequence


#: Problems :func:`check_dump_sequence` reports, as written in ``metrics.json`` ``frames.missing``.
SEQUENCE_PROBLEMS: tuple[str, ...] = ("missing", "empty", "out of order", "no such file")


@dataclass(frozen=True)
class DumpSequence:
    """What :func:`check_dump_sequence` found.

    Attributes
    ----------
    files : tuple of Path
        The files to read, in order: those given, less empty files (an accepted
        in-progress one among them) and files that do not exist.
    expected : tuple of int
        The steps that must have a frame (empty when the dump interval is unknown).
    problems : tuple of dict
        One per defect, in step order: ``{"step": int or None, "file": str, "problem": str}``
        with ``problem`` one of :data:`SEQUENCE_PROBLEMS` (``file`` is where the frame
        should be; ``step`` None when the file's step is unknown), and ``"detail"`` when
        the message needs more.
    in_progress : Path or None
        A last file that is empty because the engine is still writing it (an unfinished
        run only); left out, not a problem.
    basis : str
        Where the expected steps come from, for messages.
    """

    files: tuple[Path, ...]
    expected: tuple[int, ...]
    problems: tuple[dict[str, Any], ...]
    in_progress: Path | None = None
    basis: str = ""

    @property
    def ok(self) -> bool:
        """Whether the sequence is whole."""
        return not self.problems

    def error(self, where: str, hint: str = "") -> DumpSequenceError:
        """The error refusing this sequence; ``where`` names the run, ``hint`` says how to accept it."""
        shown = [_describe(p, where) for p in self.problems[:10]]
        more = f" and {len(self.problems) - 10} more" if len(self.problems) > 10 else ""
        basis = f" (expected: {self.basis})" if self.basis else ""
        return DumpSequenceError(
            f"{where}: the dump sequence is not whole: {'; '.join(shown)}{more}{basis}; "
            f"a deposit measured without these frames would be wrong{hint}",
            [dict(p) for p in self.problems],
        )


def _describe(problem: dict[str, Any], where: str) -> str:
    step, path, what = problem["step"], problem["file"], problem["problem"]
    try:
        name = str(Path(path).relative_to(where))
    except ValueError:
        name = path
    if "detail" in problem:
        return f"{name}: {problem['detail']}"
    if what == "missing":
        return f"{name} is missing (no frame of step {step})"
    if what == "empty":
        return f"{name} is empty (0 bytes of frames)"
    if what == "no such file":
        return f"{name}: no such file"
    return f"{name}: frames out of order"


def _is_empty(path: Path) -> bool:
    """Whether a dump file holds no bytes (for ``.gz``: no bytes once decompressed)."""
    if path.stat().st_size == 0:
        return True
    if path.suffix != ".gz":
        return False
    try:
        with gzip.open(path, "rb") as fh:
            return fh.read(1) == b""
    except (OSError, EOFError):
        return False  # corrupt: the reader says where


def first_timestep(path: PathLike) -> int | None:
    """The step of a dump file's first frame (its first two lines), or None if they are not a frame header.

    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "dump.5.liggghts")
    >>> _ = open(p, "w").write("ITEM: TIMESTEP\\n5\\nITEM: NUMBER OF ATOMS\\n0\\n")
    >>> first_timestep(p)
    5
    """
    try:
        with _open(Path(path)) as fh:
            head = fh.read(256).split(b"\n")
    except (OSError, EOFError):
        return None
    if len(head) < 3 or not head[0].startswith(b"ITEM: TIMESTEP"):
        return None
    try:
        return int(head[1].strip())
    except ValueError:
        return None


def check_dump_sequence(
    files: Sequence[PathLike],
    dump_every: int = 0,
    last_step: int | None = None,
    *,
    first_step: int | None = None,
    frame_steps: Iterable[int] | None = None,
    unfinished: bool = False,
    basis: str = "",
) -> DumpSequence:
    """Check a run's dump files against the steps it must have dumped at.

    The engine dumps at every multiple of ``dump_every``; the sequence must hold a frame
    at each of them from ``first_step`` (or, without it, the first frame present) up to
    ``last_step`` (or, without it, the last frame present), every file must hold at least
    one frame, and the files' first frames must come in increasing step order.

    Parameters
    ----------
    files : sequence of paths
        The dump files, in the order they are read (:func:`dump_files`).
    dump_every : int
        The dump interval in steps (``scene.json`` ``derived.dump_every``); 0: unknown,
        no frame can be missed.
    last_step : int, optional
        The last step that must have a frame: a finished run's ``run.json`` ``steps``.
    first_step : int, optional
        The first step that must have a frame: 0 for a run directory's own dumps (the
        engine dumps as its run starts).
    frame_steps : iterable of int, optional
        The steps of the frames read; default the first frame step of each file, exact
        for the engine's one frame per file.
    unfinished : bool
        The run is still going: an empty last file is the frame the engine is writing,
        left out and not a problem.
    basis : str
        Where ``dump_every`` and ``last_step`` come from, for the message.

    Returns
    -------
    DumpSequence
        ``files`` to read and the ``problems`` found; ``.error(where)`` refuses.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> for step in (0, 10, 30):
    ...     _ = (d / f"dump.{step}.liggghts").write_text(f"ITEM: TIMESTEP\\n{step}\\nITEM: NUMBER OF ATOMS\\n0\\n")
    >>> _ = (d / "dump.40.liggghts").write_text("")
    >>> seq = check_dump_sequence(sorted(d.iterdir(), key=lambda p: int(p.name.split(".")[1])), 10, 40)
    >>> [(p["step"], p["problem"]) for p in seq.problems]
    [(20, 'missing'), (40, 'empty')]
    """
    paths = [Path(f) for f in files]
    problems: list[dict[str, Any]] = []
    keep: list[Path] = []
    firsts: list[tuple[Path, int]] = []
    in_progress = None
    for i, path in enumerate(paths):
        named = _named_step(path)
        if not path.exists():
            problems.append({"step": named, "file": str(path), "problem": "no such file"})
        elif _is_empty(path):
            if unfinished and i == len(paths) - 1:
                in_progress = path
            else:
                problems.append({"step": named, "file": str(path), "problem": "empty"})
        else:
            keep.append(path)
            step = first_timestep(path)
            if step is not None:
                firsts.append((path, step))
    for (before, a), (after, b) in zip(firsts, firsts[1:]):
        if b <= a:
            problems.append({"step": b, "file": str(after), "problem": "out of order",
                             "detail": f"line 2: its first frame is of step {b}, not after step {a} of "
                                       f"{before.name} read before it (frames out of order)"})
    steps = sorted(set(frame_steps) if frame_steps is not None else {b for _, b in firsts})
    expected: tuple[int, ...] = ()
    if dump_every > 0 and steps:
        from granmix.runs.rundir import expected_dump_steps

        end = max(steps[-1], last_step) if last_step is not None else steps[-1]
        start = min(steps[0], first_step) if first_step is not None else steps[0]
        expected = tuple(expected_dump_steps(dump_every, start, end))
        problems += _missing(expected, set(steps), {p["step"] for p in problems}, paths, keep)
    problems.sort(key=lambda p: (p["step"] is None, p["step"] if p["step"] is not None else 0))
    return DumpSequence(files=tuple(keep), expected=expected, problems=tuple(problems), in_progress=in_progress,
                        basis=basis)


def _missing(expected: Sequence[int], have: set[int], flagged: set[int | None], paths: list[Path],
             keep: list[Path]) -> list[dict[str, Any]]:
    """A "missing" problem for every expected step without a frame (and not already flagged)."""
    by_name = {_named_step(p): p for p in paths}
    out = []
    for step in expected:
        if step in have or step in flagged:
            continue
        holder = by_name.get(step)
        entry: dict[str, Any] = {"step": step, "file": str(_where(step, holder, keep or paths)), "problem": "missing"}
        if holder is not None:
            entry["detail"] = f"holds no frame of step {step}, which its name says it holds"
        out.append(entry)
    return out


def _named_step(path: Path) -> int | None:
    """The step in a dump file's name (``dump.<step>.liggghts[.gz]``), or None."""
    from granmix.runs.rundir import DUMP_NAME

    m = DUMP_NAME.match(path.name)
    return int(m.group(1)) if m else None


def _where(step: int, named: Path | None, neighbours: Sequence[Path]) -> Path:
    """Where the frame of ``step`` should be: the file of that name, else beside the others."""
    if named is not None:
        return named
    ref = neighbours[0]
    return ref.with_name(f"dump.{step}.liggghts" + (".gz" if ref.suffix == ".gz" else ""))


def read_frames(
    paths: PathLike | Sequence[PathLike],
    columns: Sequence[str] | None = None,
    select: Callable[[int], bool] | None = None,
    chunk_bytes: int = CHUNK_BYTES,
    optional_columns: Sequence[str] = (),
) -> Iterator[Frame]:
    """Iterate over the frames of one or more dump files.

    Parameters
    ----------
    paths : path or sequence of paths
        Dump files, read in the order given; ``.gz`` files are decompressed.
    columns : sequence of str, optional
        Columns to return, in this order.  Every one must be in each frame's
        ``ITEM: ATOMS`` header, else DumpFormatError.  Default: all header columns.
    select : callable, optional
        ``select(index) -> bool`` on the 0-based frame index (counted over all files);
        frames for which it is false are checked for their row count but not
        converted, and not yielded.  Used to share frames among MPI ranks.
    chunk_bytes : int, optional
        Bytes read at a time.
    optional_columns : sequence of str, optional
        With ``columns``: further columns returned (after ``columns``) when a frame's
        header has them, e.g. ``radius``.

    Yields
    ------
    Frame
        Each complete frame.

    Raises
    ------
    DumpFormatError
        On any malformed, truncated or incomplete frame, naming file and line.
    FileNotFoundError
        If a path does not exist.

    Examples
    --------
    >>> import tempfile, os
    >>> text = ("ITEM: TIMESTEP\\n100\\nITEM: NUMBER OF ATOMS\\n2\\n"
    ...         "ITEM: BOX BOUNDS ff ff ff\\n0 1\\n0 1\\n0 1\\n"
    ...         "ITEM: ATOMS id type x z \\n1 1 0.5 0.25 \\n2 2 0.75 0.125 \\n")
    >>> d = tempfile.mkdtemp(); p = os.path.join(d, "dump.100.liggghts")
    >>> _ = open(p, "w").write(text)
    >>> [f.timestep for f in read_frames(p)]
    [100]
    >>> next(read_frames(p, columns=["z", "id"])).data.tolist()
    [[0.25, 1.0], [0.125, 2.0]]
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    if chunk_bytes < 1024:
        raise ValueError(f"chunk_bytes must be at least 1024, got {chunk_bytes}")
    wanted = None if columns is None else tuple(columns)
    optional = tuple(optional_columns)
    if wanted is None and optional:
        raise ValueError("optional_columns needs columns (without columns every column is returned)")
    if wanted is not None and len(set(wanted + optional)) != len(wanted + optional):
        raise ValueError(f"columns must not repeat a name, got {list(wanted + optional)}")
    index = 0
    for p in paths:
        for frame_or_none in _read_file(Path(p), wanted, optional, select, index, chunk_bytes):
            index += 1
            if frame_or_none is not None:
                yield frame_or_none


# --------------------------------------------------------------------------- internals


class _Stream:
    """Line-oriented view of a binary file, keeping only one chunk in memory."""

    def __init__(self, fh: IO[bytes], name: str, chunk_bytes: int) -> None:
        self.fh = fh
        self.name = name
        self.chunk = chunk_bytes
        self.buf = b""
        self.pos = 0
        self.line = 0  # lines consumed so far; the next line is self.line + 1
        self.eof = False
        self.unterminated = False  # the last line returned had no newline: the file ends mid-line

    def _fill(self) -> bool:
        """Append one chunk to the unread part of the buffer; False at end of file."""
        if self.eof:
            return False
        data = self.fh.read(self.chunk)
        if not data:
            self.eof = True
            return False
        self.buf = self.buf[self.pos:] + data
        self.pos = 0
        return True

    def at_end(self) -> bool:
        while self.pos >= len(self.buf):
            if not self._fill():
                return True
        return False

    def readline(self) -> bytes | None:
        """Return the next line without its newline; None at end of file.

        A last line without a newline is returned as is (the caller decides whether
        that is a truncation).
        """
        while True:
            nl = self.buf.find(b"\n", self.pos)
            if nl >= 0:
                out = self.buf[self.pos:nl]
                self.pos = nl + 1
                self.line += 1
                return out.rstrip(b"\r")
            if not self._fill():
                if self.pos < len(self.buf):
                    out = self.buf[self.pos:]
                    self.pos = len(self.buf)
                    self.line += 1
                    self.unterminated = True
                    return out
                return None

    def rows(self, n: int) -> Iterator[tuple[bytes, int, int]]:
        """Yield ``(block, k, first_line)``: blocks of complete lines, n lines in all.

        Raises DumpFormatError if the file ends first.
        """
        remaining = n
        while remaining > 0:
            if self.pos >= len(self.buf) and not self._fill():
                raise self.truncated(n, n - remaining)
            k = self.buf.count(b"\n", self.pos)
            if k == 0:
                # a partial line only: read more, or the file ends mid-line
                if not self._fill():
                    raise self.truncated(n, n - remaining, partial=True)
                continue
            if k <= remaining:
                end = self.buf.rfind(b"\n") + 1
            else:
                view = np.frombuffer(self.buf, dtype=np.uint8, offset=self.pos)
                nl = np.flatnonzero(view == 10)
                end = self.pos + int(nl[remaining - 1]) + 1
                k = remaining
            block = self.buf[self.pos:end]
            first = self.line + 1
            self.pos = end
            self.line += k
            remaining -= k
            yield block, k, first

    def truncated(self, n: int, got: int, partial: bool = False) -> DumpFormatError:
        where = "mid-line " if partial else ""
        return DumpFormatError(
            f"{self.name}: line {self.line + 1}: file ends {where}after {got} of the {n} atom rows "
            f"that the frame header announces (truncated frame)"
        )


def _open(path: Path) -> IO[bytes]:
    if path.suffix == ".gz":
        return gzip.GzipFile(path, "rb")  # type: ignore[return-value]
    return open(path, "rb")


def _cut_short(stream: _Stream, what: str) -> DumpFormatError:
    """The error for a header line without its newline: the file ends inside it."""
    return DumpFormatError(f"{stream.name}: line {stream.line}: file ends mid-line where the {what} was "
                           f"expected, without the newline that ends every line LIGGGHTS writes (truncated frame)")


def _expect(stream: _Stream, item: str) -> bytes:
    line = stream.readline()
    if line is None:
        raise DumpFormatError(f"{stream.name}: line {stream.line + 1}: file ends where "
                              f"'ITEM: {item}' was expected (truncated frame)")
    if stream.unterminated:
        raise _cut_short(stream, f"'ITEM: {item}' line")
    if not line.startswith(b"ITEM: " + item.encode()):
        hint = ""
        if item == "TIMESTEP" and line[:1].isdigit():
            hint = " (the previous frame holds more atom rows than its header announces)"
        raise DumpFormatError(f"{stream.name}: line {stream.line}: expected 'ITEM: {item}', "
                              f"found {line[:80].decode(errors='replace')!r}{hint}")
    return line


def _value_line(stream: _Stream, what: str) -> bytes:
    line = stream.readline()
    if line is None:
        raise DumpFormatError(f"{stream.name}: line {stream.line + 1}: file ends where the {what} "
                              f"was expected (truncated frame)")
    if stream.unterminated:
        raise _cut_short(stream, what)
    return line


def _read_file(
    path: Path,
    wanted: tuple[str, ...] | None,
    optional: tuple[str, ...],
    select: Callable[[int], bool] | None,
    first_index: int,
    chunk_bytes: int,
) -> Iterator[Frame | None]:
    name = str(path)
    if not path.exists():
        raise FileNotFoundError(f"dump file not found: {name}")
    with _open(path) as fh:
        stream = _Stream(fh, name, chunk_bytes)
        index = first_index
        previous: int | None = None
        try:
            while not stream.at_end():
                step, line, frame = _read_frame(stream, wanted, optional, select is None or bool(select(index)),
                                                index)
                if previous is not None and step <= previous:
                    raise DumpFormatError(f"{name}: line {line + 1}: the frame of step {step} follows the frame "
                                          f"of step {previous} in the same file (frames out of order)")
                previous = step
                yield frame
                index += 1
        except (OSError, EOFError, gzip.BadGzipFile) as err:
            if isinstance(err, FileNotFoundError):
                raise
            raise DumpFormatError(f"{name}: line {stream.line + 1}: cannot read the file "
                                  f"({err}); a gzip stream may be truncated or corrupt") from err


def _read_frame(stream: _Stream, wanted: tuple[str, ...] | None, optional: tuple[str, ...], parse: bool,
                index: int) -> tuple[int, int, Frame | None]:
    """``(step, line of ITEM: TIMESTEP, frame)``; the frame is None when not ``parse``d."""
    name = stream.name
    _expect(stream, "TIMESTEP")
    start_line = stream.line
    timestep = _int_line(stream, "timestep")
    _expect(stream, "NUMBER OF ATOMS")
    n = _int_line(stream, "number of atoms")
    if n < 0:
        raise DumpFormatError(f"{name}: line {stream.line}: number of atoms must be >= 0, found {n}")
    _expect(stream, "BOX BOUNDS")
    box = np.empty((3, 2))
    for k in range(3):
        text = _value_line(stream, "box bounds")
        parts = text.split()
        try:
            if len(parts) not in (2, 3):
                raise ValueError
            box[k] = [float(parts[0]), float(parts[1])]
        except ValueError:
            raise DumpFormatError(f"{name}: line {stream.line}: box bounds must be 'lo hi' or "
                                  f"'lo hi tilt', found {text[:80].decode(errors='replace')!r}") from None
    header = _expect(stream, "ATOMS")
    header_line = stream.line
    names = tuple(s.decode(errors="replace") for s in header[len(b"ITEM: ATOMS"):].split())
    if not names:
        raise DumpFormatError(f"{name}: line {header_line}: 'ITEM: ATOMS' names no columns")
    if len(set(names)) != len(names):
        raise DumpFormatError(f"{name}: line {header_line}: a column name repeats in {list(names)}")
    if wanted is None:
        out_names = names
    else:
        missing = [c for c in wanted if c not in names]
        if missing:
            raise DumpFormatError(f"{name}: line {header_line}: column(s) {missing} missing from the "
                                  f"'ITEM: ATOMS' header, which names {list(names)}")
        out_names = wanted + tuple(c for c in optional if c in names)
    use = [names.index(c) for c in out_names]
    if not parse:
        for block, k, first in stream.rows(n):
            _check_field_count(block, k, names, name, first)
        return timestep, start_line, None
    # Fortran order: each column contiguous.
    data = np.empty((n, len(use)), dtype=np.float64, order="F")
    row = 0
    for block, k, first in stream.rows(n):
        for j, col in enumerate(_parse_block(block, k, names, use, name, first)):
            data[row:row + k, j] = col
        row += k
    return timestep, start_line, Frame(path=name, line=start_line, index=index, timestep=timestep, box=box,
                                       columns=tuple(out_names), data=data)


def _int_line(stream: _Stream, what: str) -> int:
    """The integer on the next value line (the timestep, the atom count)."""
    text = _value_line(stream, what)
    try:
        return int(text.strip())
    except ValueError:
        raise DumpFormatError(f"{stream.name}: line {stream.line}: {what} must be an integer, "
                              f"found {text[:40].decode(errors='replace')!r}") from None


def _check_field_count(block: bytes, k: int, names: tuple[str, ...], name: str, first: int) -> None:
    """Cheap structural check of a block that is not converted: the line count is
    exact by construction, and an ``ITEM:`` line inside the rows is caught here."""
    if b"ITEM:" in block:
        _locate_defect(block, [], names, name, first, check_values=False)


def _parse_block(block: bytes, k: int, names: tuple[str, ...], use: list[int], name: str,
                 first: int) -> list[np.ndarray]:
    """Convert k complete lines to len(use) (k,) float columns, or raise DumpFormatError.

    The fast path assumes single spaces (as LIGGGHTS writes); the last header column is
    always converted so that a short row shows up as an empty field.  Any failure falls
    back to a whitespace-tolerant parse that checks every line.  A value that is not
    finite (``nan``, ``inf``) is a defect.
    """
    import pandas as pd

    ncol = len(names)
    parse = sorted(set(use) | {ncol - 1})
    pick = [parse.index(j) for j in use]
    cols = None
    try:
        df = pd.read_csv(io.BytesIO(block), sep=" ", header=None, usecols=parse, dtype=np.float64,
                         na_filter=False, skip_blank_lines=False, engine="c")
        if df.shape == (k, len(parse)):
            # one contiguous copy per column, straight into the frame's Fortran array
            cols = [df.iloc[:, i].to_numpy() for i in pick]
    except (ValueError, pd.errors.ParserError):
        pass
    if cols is not None:
        if all(np.isfinite(c).all() for c in cols):
            return cols
        _locate_defect(block, use, names, name, first, check_values=True)
    values = _parse_block_whitespace(block, k, use, name, first, names)
    return [values[:, i] for i in range(values.shape[1])]


def _parse_block_whitespace(block: bytes, k: int, use: list[int], name: str, first: int,
                            names: tuple[str, ...]) -> np.ndarray:
    """Slower path: any whitespace between fields; every line checked for its field count."""
    import pandas as pd

    lines = block.split(b"\n")[:k]
    counts = [len(s.split()) for s in lines]
    if any(c != len(names) for c in counts):
        _locate_defect(block, use, names, name, first, check_values=True)
    try:
        df = pd.read_csv(io.BytesIO(block), sep=r"\s+", header=None, usecols=use, dtype=np.float64,
                         na_filter=False, skip_blank_lines=False, engine="c")
        values = df.to_numpy()[:, np.argsort(np.argsort(use))]
    except (ValueError, pd.errors.ParserError):
        _locate_defect(block, use, names, name, first, check_values=True)
        raise  # pragma: no cover  (_locate_defect always raises)
    if values.shape[0] != k or not np.isfinite(values).all():
        _locate_defect(block, use, names, name, first, check_values=True)
    return values


def _locate_defect(block: bytes, use: Iterable[int], names: tuple[str, ...], name: str, first: int,
                   check_values: bool) -> None:
    """Find the first bad line of a block and raise DumpFormatError naming it (and the column)."""
    use = list(use)
    ncol = len(names)
    nlines = block.count(b"\n")
    for i, raw in enumerate(block.split(b"\n")[:nlines]):
        raw = raw.rstrip(b"\r")
        lineno = first + i
        if raw.startswith(b"ITEM:"):
            raise DumpFormatError(f"{name}: line {lineno}: found {raw[:40].decode(errors='replace')!r} "
                                  f"among the atom rows: the frame header announces more atoms "
                                  f"than the frame holds")
        fields = raw.split()
        if len(fields) != ncol:
            if not fields:
                what = "an empty line"
            else:
                what = f"{len(fields)} fields"
            raise DumpFormatError(f"{name}: line {lineno}: expected {ncol} fields as the "
                                  f"'ITEM: ATOMS' header names, found {what}")
        if check_values:
            for j in use:
                text = fields[j][:40].decode(errors="replace")
                if _NUMBER.fullmatch(fields[j]) is None and not _NON_FINITE.fullmatch(fields[j]):
                    raise DumpFormatError(f"{name}: line {lineno}: column {names[j]!r} (field {j + 1}) "
                                          f"is not a number: {text!r}")
                value = float(fields[j])
                if not math.isfinite(value):
                    raise DumpFormatError(f"{name}: line {lineno}: column {names[j]!r} (field {j + 1}) "
                                          f"is not a finite number: {text!r}")
    last = first + block.count(b"\n") - 1
    raise DumpFormatError(f"{name}: lines {first}-{last}: atom rows could not be parsed as numbers "
                          f"in the columns {[names[j] for j in use]}")
