"""Shared fixtures. Tests that run LIGGGHTS are marked ``liggghts`` and always run."""

from __future__ import annotations

import os
import shutil

import pytest

os.environ.setdefault("MPLBACKEND", "agg")


@pytest.fixture(scope="session")
def liggghts_exe() -> str:
    """Path of the LIGGGHTS executable; its absence is an error, not a skip."""
    exe = shutil.which("liggghts")
    if exe is None:
        pytest.fail("liggghts is not installed: run `make setup` (the tests need the real engine)")
    return exe
