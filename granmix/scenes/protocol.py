"""What a scene type provides: the protocol every kind of simulated flow implements.

A *scene type* is one kind of LIGGGHTS scene granmix can build: the bounded heap of
the source study (:mod:`granmix.scenes.heap`), the periodic chute the calibration
uses (:mod:`granmix.scenes.chute`). Everything downstream (the run-directory layer,
the runner, the grids, the workflow) works through this protocol and never asks which
type it holds. A scene type provides:

``name``
    Its name in grid files (``scene_type: heap``) and in ``scene.json``.
``schema``
    The JSON Schema of its scene files (``workflow/schemas/<schema>.schema.yaml``).
``load(source, overrides)``
    Layering (defaults, preset, file, overrides; :func:`granmix.scenes.layering.resolve`)
    and the type's cross-field checks; returns the full scene.
``derive(scene)``
    Every number the engine needs, as plain data; ``derived["template"]`` names the
    Jinja2 child of ``templates/base.liggghts.j2`` that places them, and
    ``derived["steps_total"]``, ``derived["dt"]`` are what the runner checks against.
``files(scene, derived)``
    The extra files its run directory needs, relative path to text (the heap's STL
    bottom); written by :func:`granmix.runs.rundir.write_run_directory`.
``work(scene)``
    Its expected cost in particle-steps and its particle count at the end
    (:class:`Work`), from which :func:`granmix.scenes.cost.estimate_cost` derives
    wall time and memory requests.
``analysis``
    Which measurement applies to its dumps: ``"deposit"`` (the heap's segregated
    deposit, :mod:`granmix.measure.deposit`) or ``"layer"`` (the chute's flowing
    layer kinematics, :mod:`granmix.measure.layer`).
``key_fields``
    The dotted scene fields that identify a case in tables (``species.R_d``, ...).

A new scene type adds one module under ``granmix/scenes/`` defining its
:class:`SceneType`, one schema, one template, and one line in
:data:`granmix.scenes.types.SCENE_TYPES`; ``docs/architecture.md`` lists the exact
files a rotating tumbler would add.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

Source = str | Path | Mapping[str, Any]

#: Analyses a scene type may name.
ANALYSES: tuple[str, ...] = ("deposit", "layer")


@dataclass(frozen=True)
class Work:
    """Expected size of a run, before it runs.

    Attributes
    ----------
    particles : int
        Particles in the simulation at the end of the run.
    steps : int
        Time steps of the run.
    particle_steps : float
        Particle-steps over the whole run (the sum of the particle count over steps).
    """

    particles: int
    steps: int
    particle_steps: float


@dataclass(frozen=True)
class SceneType:
    """One kind of scene: how to load, derive, write and cost it (see the module docstring)."""

    name: str
    schema: str
    load: Callable[[Source, Mapping[str, Any] | None], dict[str, Any]]
    derive: Callable[[Mapping[str, Any]], dict[str, Any]]
    files: Callable[[Mapping[str, Any], Mapping[str, Any]], dict[str, str]]
    work: Callable[[Mapping[str, Any]], Work]
    analysis: str
    key_fields: tuple[str, ...]

    def __post_init__(self) -> None:
        if self.analysis not in ANALYSES:
            raise ValueError(f"scene type {self.name}: analysis = {self.analysis!r}: must be one of {', '.join(ANALYSES)}")


def no_files(scene: Mapping[str, Any], derived: Mapping[str, Any]) -> dict[str, str]:
    """``files`` of a scene type whose run directory needs nothing beyond its input."""
    return {}
