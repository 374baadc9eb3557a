"""File systems that refuse writes, for the fault tests: a read-only bind mount and a small tmpfs.

Both need root and a kernel that lets the test mount (not every container does); each
helper skips the test with the reason otherwise. Every mount is undone when the
``with`` block ends, whatever happens in it.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest


def _need_root(what: str) -> None:
    if not hasattr(os, "geteuid") or os.geteuid() != 0:
        pytest.skip(f"{what} needs root (as root, chmod does not stop writes, so a mount is used)")
    if shutil.which("mount") is None or shutil.which("umount") is None:
        pytest.skip(f"{what} needs mount(8) and umount(8), which are not installed")


def _mount(args: list[str], what: str) -> None:
    proc = subprocess.run(["mount", *args], capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"{what}: mount is not permitted here ({proc.stderr.strip() or proc.returncode})")


def _umount(where: Path) -> None:
    proc = subprocess.run(["umount", str(where)], capture_output=True, text=True)
    if proc.returncode != 0:  # busy (a child still holds a file): detach it lazily
        subprocess.run(["umount", "-l", str(where)], capture_output=True, text=True)


@contextlib.contextmanager
def read_only(source: Path, where: Path) -> Iterator[Path]:
    """``source`` seen read-only at ``where`` (a bind mount remounted ``ro``)."""
    _need_root("a read-only directory")
    where.mkdir(parents=True, exist_ok=True)
    _mount(["--bind", str(source), str(where)], "a read-only bind mount")
    try:
        _mount(["-o", "remount,bind,ro", str(where)], "a read-only bind mount")
        yield where
    finally:
        _umount(where)


@contextlib.contextmanager
def small_disk(where: Path, size: str) -> Iterator[Path]:
    """A tmpfs of ``size`` (mount's syntax: ``400k``, ``4m``) mounted at ``where``."""
    _need_root("a full disk")
    where.mkdir(parents=True, exist_ok=True)
    _mount(["-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], "a small tmpfs")
    try:
        yield where
    finally:
        _umount(where)


def fill(where: Path, leave: int = 0) -> Path:
    """Fill the file system holding ``where`` with one file, then free ``leave`` bytes of it."""
    path = where / "filler"
    with path.open("wb", buffering=0) as fh:
        for chunk in (1 << 20, 1 << 16, 1 << 12, 1 << 9):
            try:
                while fh.write(b"\0" * chunk):
                    pass
            except OSError as err:
                if err.errno != errno.ENOSPC:
                    raise
    if leave:
        size = path.stat().st_size
        os.truncate(path, max(0, size - leave))
    return path
