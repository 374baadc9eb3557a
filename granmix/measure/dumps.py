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
a missing column, a row with the wrong number of fields or a non-numeric value.
Frames before the defect have been returned whole; the defective frame is never
returned.
"""

from __future__ import annotations

import gzip
import io
import os
import re
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING

import numpy as np

from granmix.core.errors import DumpFormatError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = [
    "Frame",
    "read_frames",
    "dump_files",
    "CHUNK_BYTES",
]

#: Bytes read from the file at a time; the reader's working memory beyond the frame.
CHUNK_BYTES: int = 4 * 1024 * 1024

_DUMP_NAME = re.compile(r"^dump\.(\d+)\.liggghts(\.gz)?$")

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
    post = Path(run_dir) / "post"
    if not post.is_dir():
        return []
    found = []
    for p in post.iterdir():
        m = _DUMP_NAME.match(p.name)
        if m:
            found.append((int(m.group(1)), p.name, p))
    found.sort()
    return [p for _, _, p in found]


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


def _expect(stream: _Stream, item: str) -> bytes:
    line = stream.readline()
    if line is None:
        raise DumpFormatError(f"{stream.name}: line {stream.line + 1}: file ends where "
                              f"'ITEM: {item}' was expected (truncated frame)")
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
        try:
            while not stream.at_end():
                yield _read_frame(stream, wanted, optional, select is None or bool(select(index)), index)
                index += 1
        except (OSError, EOFError, gzip.BadGzipFile) as err:
            if isinstance(err, FileNotFoundError):
                raise
            raise DumpFormatError(f"{name}: line {stream.line + 1}: cannot read the file "
                                  f"({err}); a gzip stream may be truncated or corrupt") from err


def _read_frame(stream: _Stream, wanted: tuple[str, ...] | None, optional: tuple[str, ...], parse: bool,
                index: int) -> Frame | None:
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
            _check_field_count(block, k, len(names), name, first)
        return None
    # Fortran order: each column contiguous.
    data = np.empty((n, len(use)), dtype=np.float64, order="F")
    row = 0
    for block, k, first in stream.rows(n):
        for j, col in enumerate(_parse_block(block, k, names, use, name, first)):
            data[row:row + k, j] = col
        row += k
    return Frame(path=name, line=start_line, index=index, timestep=timestep, box=box,
                 columns=tuple(out_names), data=data)


def _int_line(stream: _Stream, what: str) -> int:
    """The integer on the next value line (the timestep, the atom count)."""
    text = _value_line(stream, what)
    try:
        return int(text.strip())
    except ValueError:
        raise DumpFormatError(f"{stream.name}: line {stream.line}: {what} must be an integer, "
                              f"found {text[:40].decode(errors='replace')!r}") from None


def _check_field_count(block: bytes, k: int, ncol: int, name: str, first: int) -> None:
    """Cheap structural check of a block that is not converted: the line count is
    exact by construction, and an ``ITEM:`` line inside the rows is caught here."""
    if b"ITEM:" in block:
        _locate_defect(block, [], ncol, name, first, check_values=False)


def _parse_block(block: bytes, k: int, names: tuple[str, ...], use: list[int], name: str,
                 first: int) -> list[np.ndarray]:
    """Convert k complete lines to len(use) (k,) float columns, or raise DumpFormatError.

    The fast path assumes single spaces (as LIGGGHTS writes); the last header column is
    always converted so that a short row shows up as an empty field.  Any failure falls
    back to a whitespace-tolerant parse that checks every line.
    """
    import pandas as pd

    ncol = len(names)
    parse = sorted(set(use) | {ncol - 1})
    pick = [parse.index(j) for j in use]
    try:
        df = pd.read_csv(io.BytesIO(block), sep=" ", header=None, usecols=parse, dtype=np.float64,
                         na_filter=False, skip_blank_lines=False, engine="c")
        if df.shape == (k, len(parse)):
            # one contiguous copy per column, straight into the frame's Fortran array
            return [df.iloc[:, i].to_numpy() for i in pick]
    except (ValueError, pd.errors.ParserError):
        pass
    values = _parse_block_whitespace(block, k, use, name, first, ncol)
    return [values[:, i] for i in range(values.shape[1])]


def _parse_block_whitespace(block: bytes, k: int, use: list[int], name: str, first: int,
                            ncol: int) -> np.ndarray:
    """Slower path: any whitespace between fields; every line checked for its field count."""
    import pandas as pd

    lines = block.split(b"\n")[:k]
    counts = [len(s.split()) for s in lines]
    if any(c != ncol for c in counts):
        _locate_defect(block, use, ncol, name, first, check_values=True)
    try:
        df = pd.read_csv(io.BytesIO(block), sep=r"\s+", header=None, usecols=use, dtype=np.float64,
                         na_filter=False, skip_blank_lines=False, engine="c")
        values = df.to_numpy()[:, np.argsort(np.argsort(use))]
    except (ValueError, pd.errors.ParserError):
        _locate_defect(block, use, ncol, name, first, check_values=True)
        raise  # pragma: no cover  (_locate_defect always raises)
    if values.shape[0] != k:  # pragma: no cover
        _locate_defect(block, use, ncol, name, first, check_values=True)
    return values


def _locate_defect(block: bytes, use: Iterable[int], ncol: int, name: str, first: int,
                   check_values: bool) -> None:
    """Find the first bad line of a block and raise DumpFormatError naming it."""
    use = list(use)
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
                try:
                    float(fields[j])
                except ValueError:
                    raise DumpFormatError(
                        f"{name}: line {lineno}: field {j + 1} is not a number: "
                        f"{fields[j][:40].decode(errors='replace')!r}") from None
    last = first + block.count(b"\n") - 1
    raise DumpFormatError(f"{name}: lines {first}-{last}: atom rows could not be parsed")
