"""File writing and reading shared by every stage.

Every file granmix writes goes through :func:`write_text_atomic` (or the JSON and
bytes forms built on it): the content is written to ``<name>.in_progress`` beside the
target and renamed over it only when complete, so a killed job never leaves a file
that looks finished. Readers name the file in every error.

Every :class:`OSError` of these writes and reads (read-only file system, full disk,
permission denied) becomes a :class:`~granmix.core.errors.StorageError` whose one
paragraph names the path, the operation and what is left on disk (:func:`storage_error`);
:func:`storage_guard` does the same for any other block of file operations, and
:func:`atomic_file` is the streaming form of the atomic write.

>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> write_json_atomic(d / "a.json", {"x": 1.5})
>>> read_json(d / "a.json")
{'x': 1.5}
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import shutil
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from granmix.core.errors import ConfigError, StorageError, StoragePathNotFound

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

#: Suffix of a file being written; renamed away when the write is complete.
IN_PROGRESS = ".in_progress"


def in_progress_path(path: str | Path) -> Path:
    """The temporary name a file is written under before it is renamed into place."""
    p = Path(path)
    return p.with_name(p.name + IN_PROGRESS)


def free_bytes(path: str | Path) -> int | None:
    """Free space (bytes) of the file system holding ``path`` (or its nearest existing parent)."""
    p = Path(path).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return shutil.disk_usage(p).free
    except OSError:
        return None


def _hint(err: OSError, path: Path | None) -> str:
    """What the error number means for the user."""
    code = err.errno
    if code in (errno.ENOSPC, getattr(errno, "EDQUOT", -1)):
        free = free_bytes(path) if path is not None else None
        left = f" ({free} bytes free)" if free is not None else ""
        return f"the file system holding it is full{left}; free some space and run the command again"
    if code == errno.EROFS:
        return "the file system holding it is read-only; write to another directory"
    if code in (errno.EACCES, errno.EPERM):
        return "permission denied; check the owner and mode of the file and its directory"
    if code == errno.ENOENT:
        return "its directory does not exist"
    return "the operating system refused it"


def storage_error(err: OSError, path: str | Path | None, operation: str, left: str) -> StorageError:
    """The :class:`StorageError` for ``err``, one paragraph.

    Parameters
    ----------
    err : OSError
        The error the file system raised.
    path : str or Path or None
        The file or directory concerned (None: not known; the message then names none).
    operation : str
        What granmix was doing, as a verb phrase: ``"write"``, ``"create the directory"``.
    left : str
        What is left on disk, e.g. ``"the old file is unchanged, no partial file is left"``.

    Examples
    --------
    >>> import errno
    >>> e = storage_error(OSError(errno.EROFS, "Read-only file system"), "/r/metrics.json",
    ...                   "write", "no file was written")
    >>> print(e)
    cannot write /r/metrics.json: Read-only file system [EROFS]; the file system holding it is read-only; write to another directory. Left on disk: no file was written.
    >>> e.errno == errno.EROFS, isinstance(e, OSError)
    (True, True)
    """
    if isinstance(err, StorageError):
        return err
    p = Path(path) if path is not None else None
    name = errno.errorcode.get(err.errno, "") if err.errno is not None else ""
    why = f"{err.strerror or err} [{name}]" if name else f"{err.strerror or err}"
    what = f"{operation} {p}" if p is not None else operation
    message = f"cannot {what}: {why}; {_hint(err, p)}. Left on disk: {left}."
    cls = StoragePathNotFound if err.errno == errno.ENOENT else StorageError
    return cls(message, path=str(p) if p is not None else None, errno=err.errno, left=left)


def restate_left(err: StorageError, left: str) -> StorageError:
    """``err`` with its "Left on disk" part replaced by ``left`` (a caller that knows more)."""
    tail = f" Left on disk: {err.left}."
    head = err.message[: -len(tail)] if err.message.endswith(tail) else err.message
    return type(err)(f"{head} Left on disk: {left}.", path=err.filename, errno=err.errno, left=left)


@contextlib.contextmanager
def storage_guard(operation: str, path: str | Path, left: str) -> Iterator[None]:
    """Turn an :class:`OSError` raised in the block into a :class:`StorageError` (see :func:`storage_error`).

    The path named is the error's own ``filename`` when it has one, else ``path``.
    """
    try:
        yield
    except StorageError:
        raise
    except OSError as err:
        raise storage_error(err, err.filename or path, operation, left) from err


def make_dirs(path: str | Path) -> Path:
    """Create a directory and its parents (nothing if it exists); a refusal is a :class:`StorageError`."""
    p = Path(path)
    with storage_guard("create the directory", p, "no file was written there"):
        p.mkdir(parents=True, exist_ok=True)
    return p


def _left_after_failure(target: Path, existed: bool, tmp: Path) -> str:
    """Remove the partial file; say what is left."""
    old = "the old file is unchanged" if existed else "no file was written"
    try:
        tmp.unlink(missing_ok=True)
    except OSError:
        pass
    if tmp.exists():
        return f"{old}; a partial file {tmp.name} is left beside it, remove it"
    return f"{old}, no partial file is left"


@contextlib.contextmanager
def atomic_file(path: str | Path) -> Iterator[IO[bytes]]:
    """Open ``<path>.in_progress`` for binary writing; rename it over ``path`` when the block ends.

    On any exception the partial file is removed and the old ``path`` (if any) stays; an
    :class:`OSError` becomes a :class:`StorageError` saying so.

    >>> import tempfile, pathlib, gzip
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_file(d / "a.gz") as fh, gzip.open(fh, "wb") as gz:
    ...     _ = gz.write(b"abc")
    >>> gzip.decompress((d / "a.gz").read_bytes()), sorted(p.name for p in d.iterdir())
    (b'abc', ['a.gz'])
    """
    target = Path(path)
    tmp = in_progress_path(target)
    existed = target.exists()
    try:
        with open(tmp, "wb") as fh:
            yield fh
        os.replace(tmp, target)
    except OSError as err:
        raise storage_error(err, target, "write", _left_after_failure(target, existed, tmp)) from err
    except BaseException:
        _left_after_failure(target, existed, tmp)
        raise


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename.

    Raises
    ------
    StorageError
        When the file system refuses; the old file is unchanged and no partial file is left.
    """
    with atomic_file(path) as fh:
        fh.write(data)


def write_files_atomic(files: Sequence[tuple[str | Path, bytes]]) -> None:
    """Write several files so that each is replaced only once every one is written.

    Each goes to its ``*.in_progress`` name first; the renames follow, in the order
    given (put the file whose presence says "finished" last). A refusal while writing
    leaves every old file unchanged and no partial file.

    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> write_files_atomic([(d / "a.csv", b"x\\n"), (d / "done.json", b"{}\\n")])
    >>> sorted(p.name for p in d.iterdir())
    ['a.csv', 'done.json']
    """
    items = [(Path(p), in_progress_path(p), data) for p, data in files]
    names = ", ".join(p.name for p, _, _ in items)
    written: list[Path] = []
    try:
        for target, tmp, data in items:
            with open(tmp, "wb") as fh:
                written.append(tmp)
                fh.write(data)
    except BaseException as err:
        for tmp in written:
            with contextlib.suppress(OSError):
                tmp.unlink()
        if isinstance(err, OSError):
            left = [t.name for t in written if t.exists()]
            tail = f"partial files {', '.join(left)} are left, remove them" if left else "no partial file is left"
            raise storage_error(err, target, "write", f"the old {names} unchanged, {tail}") from err
        raise
    for target, tmp, _ in items:
        with storage_guard("rename into place", target, f"{tmp.name} beside it, complete; rename it to {target.name}"):
            os.replace(tmp, target)


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename (see :func:`write_bytes_atomic`)."""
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
    except OSError as err:
        raise storage_error(err, p, "read", "nothing was changed") from err
    except json.JSONDecodeError as err:
        raise ConfigError(f"{p}: not valid JSON (line {err.lineno}, column {err.colno}): {err.msg}") from err


def read_csv_table(path: str | os.PathLike[str], columns: Sequence[str], *, what: str, writer: str,
                   dtype: Mapping[str, Any] | None = None) -> "pd.DataFrame":
    """Read a CSV table granmix wrote earlier and check that it has ``columns``.

    ``what`` names the table in the errors ("earlier heap table"), ``writer`` says which
    table is allowed ("a table `granmix sensitivity heap40` wrote"). A missing, empty or
    malformed file and a missing column are :class:`ConfigError` naming the file.

    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "t.csv"
    >>> _ = p.write_text("case,x\\n0a1,2.5\\n")
    >>> read_csv_table(p, ["case", "x"], what="table", writer="any", dtype={"case": str})["case"][0]
    '0a1'
    >>> read_csv_table(p, ["case", "y"], what="table", writer="a table with y")
    Traceback (most recent call last):
    ...
    granmix.core.errors.ConfigError: ...: column(s) ['y'] missing; allowed: a table with y
    """
    import pandas as pd

    p = Path(path)
    try:
        table = pd.read_csv(p, dtype=dict(dtype) if dtype else None)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read the {what} ({exc})") from None
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise ConfigError(f"{p}: column(s) {missing} missing; allowed: {writer}")
    return table


def replace_rows(old: "pd.DataFrame", new: "pd.DataFrame | None", key: Sequence[str],
                 columns: Sequence[str] | None = None) -> "pd.DataFrame":
    """The rows of an earlier table that ``new`` does not measure again, then ``new``'s rows.

    A row of ``old`` is dropped when a row of ``new`` has the same values in ``key``
    (numbers compared as floats, so ``2`` read from one table matches ``2.0`` of the
    other; anything else as text); the kept rows keep their order. ``columns`` selects
    and orders the result's columns (default: every column of either table, a row's
    missing ones empty). ``new`` may be ``None``.

    >>> import pandas as pd
    >>> old = pd.DataFrame({"case": ["a", "b"], "x": [1.0, 2.0]})
    >>> replace_rows(old, pd.DataFrame({"case": ["b", "c"], "x": [5.0, 6.0]}), ["case"])["x"].tolist()
    [1.0, 5.0, 6.0]
    """
    import pandas as pd

    if new is None or new.empty:
        return (old[list(columns)] if columns is not None else old).reset_index(drop=True)

    def keys(t: "pd.DataFrame") -> "pd.Series":
        parts = [t[k].astype(float).map(repr) if pd.api.types.is_numeric_dtype(t[k]) else t[k].astype(str)
                 for k in key]
        return pd.concat(parts, axis=1).agg("\x1f".join, axis=1)

    kept = old[~keys(old).isin(set(keys(new)))]
    if columns is not None:
        kept, new = kept[list(columns)], new[list(columns)]
    return pd.concat([kept, new], ignore_index=True)


def keep_previous_cases(table: "pd.DataFrame | None", path: str | os.PathLike[str], columns: Sequence[str], *,
                        what: str, writer: str, dtype: Mapping[str, Any] | None = None,
                        check: "Callable[[pd.DataFrame], None] | None" = None) -> "pd.DataFrame":
    """``table`` with the rows of an earlier table at ``path`` for the cases it does not hold.

    The earlier table is read with :func:`read_csv_table` (``columns``, ``what``, ``writer``;
    ``case`` read as text, with ``dtype`` for other columns), given to ``check`` (which
    raises on a table that must not join), and merged by :func:`replace_rows` on ``case``:
    its rows first, a case of ``table`` replacing its own. ``table`` may be ``None``.

    >>> import tempfile, pathlib, pandas as pd
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "t.csv"
    >>> _ = p.write_text("case,x\\n0a1,2.5\\n0b2,1.0\\n")
    >>> keep_previous_cases(pd.DataFrame({"case": ["0b2"], "x": [7.0]}), p, ["case", "x"], what="t", writer="any")["x"].tolist()
    [2.5, 7.0]
    """
    old = read_csv_table(path, columns, what=what, writer=writer, dtype={"case": str, **dict(dtype or {})})
    if check is not None:
        check(old)
    new = None if table is None else table.astype({"case": str})
    return replace_rows(old, new, ["case"], columns)
