"""The run-directory layer: the only code that reads or writes the JSON records of a
run directory (``docs/run-directory.md``).

A run directory holds the scene (``scene.yaml``, ``scene.json``), the LIGGGHTS input and
the scene type's extra files (meshes), the engine's output (``post/``, ``restart/``,
``log.liggghts``) and the records granmix keeps beside them:

============== ======================================= ==============================
file           what it records                         written by
============== ======================================= ==============================
scene.json     the resolved scene, its derived numbers :func:`write_run_directory`
               and notes (study-only, stop time, ...)
case.json      a grid case's id, key fields and scene  :func:`write_case_record`
segments.json  one entry per engine segment (resumes)  :func:`write_segments`
run.json       the finished run's checks and timing    :func:`write_run_record`
metrics.json   the deposit (or layer) measurement      :func:`write_metrics`
============== ======================================= ==============================

Every write is atomic (:mod:`granmix.core.io`), every reader names the file and says
what would have written it. A file system that refuses a write (read-only, full,
permission denied) raises :class:`~granmix.core.errors.StorageError`; a render that fails
so removes the directory it created, so nothing half-written looks rendered.

The engine's dumps are ``post/dump.<step>.liggghts`` (``.gz`` once compressed), one
frame each, at every multiple of ``derived["dump_every"]`` from step 0
(:func:`dump_paths`, :func:`expected_dump_steps`); :func:`check_engine_outputs` is what
the runner checks before it calls a run finished.
"""

from __future__ import annotations

import re
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from granmix.core.errors import ConfigError, StorageError
from granmix.core.io import (
    free_bytes,
    json_ready,
    make_dirs,
    read_json,
    restate_left,
    storage_guard,
    write_files_atomic,
    write_json_atomic,
    write_text_atomic,
)

SCENE_JSON = "scene.json"
SCENE_YAML = "scene.yaml"
CASE_JSON = "case.json"
RUN_JSON = "run.json"
SEGMENTS_JSON = "segments.json"
METRICS_JSON = "metrics.json"
INPUT = "in.liggghts"
#: Subdirectories every run directory has: dumps and restart files.
SUBDIRS: tuple[str, ...] = ("post", "restart")
#: Name of a dump file: ``dump.<step>.liggghts`` or ``dump.<step>.liggghts.gz``.
DUMP_NAME = re.compile(r"^dump\.(\d+)\.liggghts(\.gz)?$")
#: Name of a restart file: periodic (``restart.<step>.bin``) or a segment's (``segment.<step>.bin``).
RESTART_NAME = re.compile(r"^(restart|segment)\.(\d+)\.bin$")
#: Suffix given to a restart file :func:`check_engine_outputs` cannot trust.
INCOMPLETE = ".incomplete"
#: How a storage error of a run begins its "Left on disk" part.
_NOT_FINISHED = "the run directory without run.json, so the run does not look finished"


def _scene_yaml(scene: Mapping[str, Any]) -> str:
    import yaml

    return yaml.safe_dump(dict(scene), sort_keys=False)


def write_run_directory(
    outdir: str | Path,
    scene: Mapping[str, Any],
    derived: Mapping[str, Any],
    *,
    scene_type: str,
    files: Mapping[str, str] | None = None,
    notes: Mapping[str, Any] | None = None,
) -> Path:
    """Write (or bring up to date) the run directory of a scene.

    Parameters
    ----------
    outdir : str or Path
        Directory to create. One that already holds a different scene is refused, so a
        finished run is never silently overwritten; the same scene is rewritten in place
        (a changed stop time, say).
    scene, derived : mapping
        The resolved scene and its derived block (``derived["template"]`` names the input).
    scene_type : str
        Name of the scene type (:mod:`granmix.scenes.types`), recorded in ``scene.json``.
    files : mapping, optional
        The scene type's own files, relative path to text (the heap's ``meshes/bottom.stl``).
    notes : mapping, optional
        Further top-level entries of ``scene.json`` (a battery case, a study-only reason).

    Returns
    -------
    Path
        The run directory.
    """
    from granmix.scenes.engine import render_input

    out = Path(outdir)
    scene_yaml = _scene_yaml(scene)
    if (out / SCENE_YAML).exists() and (out / SCENE_YAML).read_text() != scene_yaml:
        raise ConfigError(
            f"{out}: the directory already holds a different scene (scene.yaml); choose another directory or remove it"
        )
    text = render_input(scene, derived)
    doc = {"scene": dict(scene), "derived": dict(derived), "scene_type": scene_type, **dict(notes or {})}
    created = not out.exists()
    try:
        make_dirs(out)
        for rel, content in (files or {}).items():
            make_dirs((out / rel).parent)
            write_text_atomic(out / rel, content)
        for sub in SUBDIRS:
            make_dirs(out / sub)
        write_text_atomic(out / INPUT, text)
        write_text_atomic(out / SCENE_YAML, scene_yaml)
        write_json_atomic(out / SCENE_JSON, doc)  # last: it marks the directory as rendered
    except StorageError as err:
        raise _render_failed(err, out, created) from err
    return out


def _render_failed(err: StorageError, out: Path, created: bool) -> StorageError:
    """The render's StorageError, saying what is left: a directory the render created is removed."""
    made = created and out.exists()
    if made:
        shutil.rmtree(out, ignore_errors=True)
    if created and out.exists():
        left = f"an incomplete run directory {out} without scene.json; remove it and render again"
    elif made:
        left = f"nothing, the run directory {out} is removed"
    elif created:
        left = f"nothing, the run directory {out} was not created"
    else:
        left = (f"{out} as it was before, apart from files of this render written in full before the failure; "
                f"scene.json, written last, is not replaced")
    return restate_left(err, left)


def render(
    source: str | Path | Mapping[str, Any],
    outdir: str | Path,
    overrides: Mapping[str, Any] | None = None,
    *,
    scene_type: str = "heap",
    notes: Mapping[str, Any] | None = None,
) -> Path:
    """Resolve a scene of any type and write its run directory.

    Parameters
    ----------
    source : str, Path or mapping
        Preset name, scene YAML path or mapping (the scene type's ``load``).
    outdir : str or Path
        Run directory to create; one that already holds a different scene is refused.
    overrides : mapping, optional
        Nested fields applied on top of the scene.
    scene_type : str
        ``heap`` (default) or another name of :data:`granmix.scenes.types.SCENE_TYPES`.
    notes : mapping, optional
        Further top-level entries of ``scene.json``.

    Returns
    -------
    Path
        The run directory; run it with :func:`granmix.runs.runner.run`.
    """
    from granmix.scenes.types import scene_type as lookup

    kind = lookup(scene_type)
    scene = kind.load(source, overrides)
    derived = kind.derive(scene)
    return write_run_directory(outdir, scene, derived, scene_type=kind.name, files=kind.files(scene, derived), notes=notes)


def read_scene_doc(rundir: str | Path) -> dict[str, Any]:
    """The whole ``scene.json`` of a run directory: ``scene``, ``derived``, ``scene_type`` and notes.

    Directories written before the scene type was recorded get it from their template.
    """
    path = Path(rundir) / SCENE_JSON
    if not path.exists():
        raise ConfigError(f"{path}: no such file; is {rundir} a run directory made by `granmix render`?")
    doc = read_json(path)
    if not isinstance(doc, dict) or not isinstance(doc.get("derived"), dict):
        raise ConfigError(f"{path}: has no 'derived' block; not a scene record written by granmix")
    template = str(doc["derived"].get("template", ""))
    doc.setdefault("scene_type", "chute" if template.startswith("chute") else "heap")
    return doc


def has_scene_doc(rundir: str | Path) -> bool:
    """Whether the run directory has been written (``scene.json`` exists)."""
    return (Path(rundir) / SCENE_JSON).exists()


def load_run(rundir: str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(scene, derived)`` from ``scene.json`` of a run directory."""
    doc = read_scene_doc(rundir)
    if not isinstance(doc.get("scene"), dict):
        raise ConfigError(f"{Path(rundir) / SCENE_JSON}: has no 'scene' block; not a scene record written by granmix")
    return doc["scene"], doc["derived"]


def write_resume_input(rundir: str | Path, text: str, name: str = "in.resume.liggghts") -> Path:
    """Write the input that continues a run from a restart file; return its path."""
    path = Path(rundir) / name
    write_text_atomic(path, text)
    return path


# ----------------------------------------------------------------------------- the engine's outputs


def dump_paths(rundir: str | Path) -> list[tuple[int, Path]]:
    """``(step, path)`` of every ``post/dump.<step>.liggghts[.gz]``, by step (then name)."""
    post = Path(rundir) / "post"
    if not post.is_dir():
        return []
    found = [(int(m.group(1)), p.name, p) for p in post.iterdir() if (m := DUMP_NAME.match(p.name))]
    return [(step, p) for step, _, p in sorted(found)]


def dump_schedule(rundir: str | Path) -> tuple[int, int]:
    """``(dump_every, steps_total)`` of the run's scene (``scene.json`` derived; 0 where not recorded)."""
    derived = read_scene_doc(rundir)["derived"]

    def whole(key: str) -> int:
        value = derived.get(key)
        return int(value) if isinstance(value, (int, float)) and value > 0 else 0

    return whole("dump_every"), whole("steps_total")


def expected_dump_steps(dump_every: int, first: int, last: int) -> range:
    """The steps the engine dumps at from ``first`` to ``last``: every multiple of ``dump_every``.

    >>> list(expected_dump_steps(4000, 0, 24000))
    [0, 4000, 8000, 12000, 16000, 20000, 24000]
    >>> list(expected_dump_steps(2500, 2500, 9000))
    [2500, 5000, 7500]
    """
    if dump_every <= 0:
        raise ValueError(f"dump_every must be > 0, got {dump_every}")
    start = -(-first // dump_every) * dump_every
    return range(start, last + 1, dump_every)


def _dump_fault(path: Path) -> str | None:
    """Why a dump file the engine wrote is incomplete: ``"empty"``, ``"cut short"``, or None."""
    size = path.stat().st_size
    if size == 0:
        return "empty"
    if path.suffix == ".liggghts":
        with path.open("rb") as fh:
            fh.seek(size - 1)
            if fh.read(1) != b"\n":
                return "cut short"
    return None


def engine_output_faults(rundir: str | Path, last_step: int) -> list[tuple[int, str, str]]:
    """``(step, file, fault)`` of every dump and restart file the engine left incomplete.

    A dump is due at every multiple of ``dump_every`` up to ``last_step`` (from step 0);
    one that is absent, empty or does not end in a newline is a fault, and so is an
    empty restart file. A short restart file cannot be recognised by itself: see
    :func:`check_engine_outputs`.
    """
    out = Path(rundir)
    every, _ = dump_schedule(out)
    faults: list[tuple[int, str, str]] = []
    present = {step: path for step, path in dump_paths(out)}
    with storage_guard("read the outputs in", out, "nothing was changed"):
        if every > 0:
            for step in expected_dump_steps(every, 0, last_step):
                path = present.get(step)
                fault = "missing" if path is None else _dump_fault(path)
                if fault is not None:
                    name = path.name if path is not None else f"dump.{step}.liggghts"
                    faults.append((step, f"post/{name}", fault))
        for path in sorted((out / "restart").glob("*.bin")):
            match = RESTART_NAME.match(path.name)
            if match and path.stat().st_size == 0:
                faults.append((int(match.group(2)), f"restart/{path.name}", "empty"))
    return sorted(faults)


def check_engine_outputs(rundir: str | Path, last_step: int) -> None:
    """Raise :class:`StorageError` if the engine left an incomplete dump or restart file.

    For the runner, after an engine segment and before ``segments.json`` and ``run.json``
    are written: LIGGGHTS ignores a full disk, exits normally and leaves empty dumps and
    short restart files behind. Restart files written from the last complete dump before
    the first fault on cannot be trusted (a short one looks like any other); they are
    renamed ``*.bin.incomplete`` so that a resume starts from a trusted one, and the
    message says which.

    Parameters
    ----------
    rundir : str or Path
        The run directory.
    last_step : int
        The step the engine reached (the last thermo line).
    """
    out = Path(rundir)
    faults = engine_output_faults(out, last_step)
    if not faults:
        return
    listed = ", ".join(f"{name} ({fault})" for _, name, fault in faults[:8])
    more = f" and {len(faults) - 8} more" if len(faults) > 8 else ""
    free = free_bytes(out)
    space = f"; {free} bytes are free on its file system" if free is not None else ""
    left = _left_by_engine(out, faults, listed=False)
    raise StorageError(
        f"{out}: LIGGGHTS ended without an error but left incomplete output: {listed}{more}{space} "
        f"(a full disk, or a write the file system refused). Left on disk: {left}.",
        path=str(out / faults[0][1]), errno=None, left=left,
    )


def run_storage_error(rundir: str | Path, err: OSError, last_step: int) -> StorageError:
    """The :class:`StorageError` of a run the file system stopped (for the runner).

    ``err`` is what a write of the runner raised (the LIGGGHTS log, ``segments.json``);
    the paragraph names its path and says what the engine left: on a full disk, the
    incomplete outputs, with the restart files it cannot trust set aside as in
    :func:`check_engine_outputs`; always, that ``run.json`` is not written.

    Parameters
    ----------
    rundir : str or Path
        The run directory.
    err : OSError
        The refused write (a :class:`StorageError` or a plain :class:`OSError`).
    last_step : int
        The step the engine reached (the last thermo line read).
    """
    import errno as codes

    from granmix.core.io import storage_error

    out = Path(rundir)
    if isinstance(err, StorageError) and err.left.startswith(_NOT_FINISHED):
        return err  # already says what the run left (check_engine_outputs, or this function)
    if err.filename:
        base = storage_error(err, err.filename, "write", "")
    else:  # a write to an open file: the log or a record
        base = storage_error(err, out, "write the LIGGGHTS log or a record in", "")
    if base.errno in (codes.EROFS, codes.EACCES, codes.EPERM):
        left = f"{_NOT_FINISHED}, as it was before (nothing of this run could be written)"
    else:
        try:
            last = max([last_step] + [step for step, _ in dump_paths(out)])
            faults = engine_output_faults(out, last)
        except StorageError:
            faults = []
        left = _left_by_engine(out, faults)
    return restate_left(base, left)


def _left_by_engine(out: Path, faults: list[tuple[int, str, str]], listed: bool = True) -> str:
    """What an engine stopped by the file system left: no run.json, untrusted restart files set aside."""
    first = faults[0][0] if faults else None
    complete = [step for step, p in dump_paths(out) if (first is None or step < first) and _safe_fault(p) is None]
    below = max(complete) if complete else -1
    moved, stuck = [], []
    for path in sorted((out / "restart").glob("*.bin")) if (out / "restart").is_dir() else []:
        match = RESTART_NAME.match(path.name)
        if match and int(match.group(2)) >= below:
            try:
                path.rename(path.with_name(path.name + INCOMPLETE))
                moved.append(f"restart/{path.name}")
            except OSError:
                stuck.append(f"restart/{path.name}")
    text = _NOT_FINISHED
    if faults and listed:
        text += "; incomplete: " + ", ".join(f"{name} ({fault})" for _, name, fault in faults[:8])
    if moved:
        text += f"; the restart files it cannot trust are renamed *{INCOMPLETE}: {', '.join(moved)}"
    if stuck:
        text += f"; restart files it cannot trust but could not rename (remove them): {', '.join(stuck)}"
    return text + f"; free space and run `granmix run {out}` again to resume from the newest trusted restart file"


def _safe_fault(path: Path) -> str | None:
    try:
        return _dump_fault(path)
    except OSError:
        return "unreadable"


# ----------------------------------------------------------------------------- case.json


def write_case_record(case_dir: str | Path, record: Mapping[str, Any]) -> None:
    """Write ``case.json`` (a grid case's id, key fields and resolved scene)."""
    import json

    write_text_atomic(Path(case_dir) / CASE_JSON, json.dumps(dict(record), indent=1, sort_keys=True) + "\n")


def read_case_record(case_dir: str | Path) -> dict[str, Any]:
    """Content of ``<case_dir>/case.json``."""
    path = Path(case_dir) / CASE_JSON
    if not path.exists():
        raise ConfigError(f"{path}: no such file; is {case_dir} a case directory written by `granmix case`?")
    return dict(read_json(path))


def has_case_record(case_dir: str | Path) -> bool:
    """Whether ``case.json`` exists in ``case_dir``."""
    return (Path(case_dir) / CASE_JSON).exists()


# ----------------------------------------------------------------------------- run.json, segments.json


def is_finished(rundir: str | Path) -> bool:
    """Whether the run's engine job completed (``run.json`` exists)."""
    return (Path(rundir) / RUN_JSON).exists()


def write_run_record(rundir: str | Path, record: Mapping[str, Any]) -> None:
    """Write ``run.json``: the record of a finished and checked engine run."""
    write_json_atomic(Path(rundir) / RUN_JSON, dict(record))


def read_run_record(rundir: str | Path, *, missing_ok: bool = False) -> dict[str, Any]:
    """Content of ``run.json`` (``{}`` when absent and ``missing_ok``)."""
    path = Path(rundir) / RUN_JSON
    if not path.exists():
        if missing_ok:
            return {}
        raise ConfigError(f"{path}: no such file; the run has not finished (`granmix run {rundir}`)")
    return dict(read_json(path))


def core_seconds(record: Mapping[str, Any]) -> float:
    """Core-seconds a finished run's engine took: each segment's wall time times its ranks.

    A run resumed with another rank count is counted segment by segment; a record
    without segments counts ``wall_time_s`` times ``ranks``.
    """
    segments = record.get("segments") or []
    if segments:
        return float(sum(float(s["wall_s"]) * int(s.get("ranks", 1)) for s in segments))
    return float(record["wall_time_s"]) * int(record.get("ranks", 1))


def cpu_seconds(record: Mapping[str, Any]) -> float:
    """CPU seconds the engine's processes used over a finished run's segments; NaN unless
    every segment recorded its ``cpu_s`` (runs of earlier granmix versions did not)."""
    segments = record.get("segments") or []
    values = [s.get("cpu_s") for s in segments]
    if not values or any(not isinstance(v, (int, float)) for v in values):
        return float("nan")
    return float(sum(values))


def write_segments(rundir: str | Path, segments: list[dict[str, Any]]) -> None:
    """Write ``segments.json``: one entry per engine segment of the run so far."""
    write_json_atomic(Path(rundir) / SEGMENTS_JSON, list(segments))


def read_segments(rundir: str | Path) -> list[dict[str, Any]]:
    """Content of ``segments.json`` (empty before the first segment)."""
    path = Path(rundir) / SEGMENTS_JSON
    return list(read_json(path)) if path.exists() else []


# ----------------------------------------------------------------------------- metrics.json


def write_metrics(rundir: str | Path, metrics: Mapping[str, Any], *, with_files: Mapping[str, str] | None = None) -> Path:
    """Write ``metrics.json`` (numpy values made plain, NaN as null); return its path.

    ``with_files`` (name in the run directory to text, e.g. ``profile.csv``) are the
    measurement's other outputs: all are written as one group
    (:func:`granmix.core.io.write_files_atomic`), ``metrics.json`` last, so the
    directory never holds a new profile beside an old metrics.json.
    """
    import json

    out = Path(rundir)
    text = json.dumps(json_ready(dict(metrics)), indent=2) + "\n"
    group = [(out / name, body.encode()) for name, body in (with_files or {}).items()]
    write_files_atomic([*group, (out / METRICS_JSON, text.encode())])
    return out / METRICS_JSON


def read_metrics(rundir: str | Path, *, missing_ok: bool = False) -> dict[str, Any]:
    """Content of ``metrics.json`` (``{}`` when absent and ``missing_ok``)."""
    path = Path(rundir) / METRICS_JSON
    if not path.exists():
        if missing_ok:
            return {}
        raise ConfigError(f"{path}: no such file; the run has not been analysed (`granmix analyse {rundir}`)")
    return dict(read_json(path))
