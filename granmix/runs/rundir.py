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
what would have written it.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from granmix.core.errors import ConfigError
from granmix.core.io import read_json, write_json_atomic, write_text_atomic

SCENE_JSON = "scene.json"
SCENE_YAML = "scene.yaml"
CASE_JSON = "case.json"
RUN_JSON = "run.json"
SEGMENTS_JSON = "segments.json"
METRICS_JSON = "metrics.json"
INPUT = "in.liggghts"
#: Subdirectories every run directory has: dumps and restart files.
SUBDIRS: tuple[str, ...] = ("post", "restart")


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
    out.mkdir(parents=True, exist_ok=True)
    for rel, text in (files or {}).items():
        target = out / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(target, text)
    for sub in SUBDIRS:
        (out / sub).mkdir(exist_ok=True)
    write_text_atomic(out / INPUT, render_input(scene, derived))
    doc = {"scene": dict(scene), "derived": dict(derived), "scene_type": scene_type, **dict(notes or {})}
    write_json_atomic(out / SCENE_JSON, doc)
    write_text_atomic(out / SCENE_YAML, scene_yaml)
    return out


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


def write_segments(rundir: str | Path, segments: list[dict[str, Any]]) -> None:
    """Write ``segments.json``: one entry per engine segment of the run so far."""
    write_json_atomic(Path(rundir) / SEGMENTS_JSON, list(segments))


def read_segments(rundir: str | Path) -> list[dict[str, Any]]:
    """Content of ``segments.json`` (empty before the first segment)."""
    path = Path(rundir) / SEGMENTS_JSON
    return list(read_json(path)) if path.exists() else []


# ----------------------------------------------------------------------------- metrics.json


def write_metrics(rundir: str | Path, metrics: Mapping[str, Any]) -> Path:
    """Write ``metrics.json`` (numpy values made plain, NaN as null); return its path."""
    path = Path(rundir) / METRICS_JSON
    write_json_atomic(path, dict(metrics), indent=2, clean=True)
    return path


def read_metrics(rundir: str | Path, *, missing_ok: bool = False) -> dict[str, Any]:
    """Content of ``metrics.json`` (``{}`` when absent and ``missing_ok``)."""
    path = Path(rundir) / METRICS_JSON
    if not path.exists():
        if missing_ok:
            return {}
        raise ConfigError(f"{path}: no such file; the run has not been analysed (`granmix analyse {rundir}`)")
    return dict(read_json(path))
