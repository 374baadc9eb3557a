"""What a run will cost before it runs: one cost model for every scene type.

A scene type states its expected work (:class:`granmix.scenes.protocol.Work`: particles
and particle-steps); this module turns work into CPU time, a scheduler wall-time limit
and a memory request, the same way for every type.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

#: Particle-steps per second on one core for small runs (physics brief §4: a
#: 2,300-particle heap filled for 1 s at t_c/20 took 8.4 s on one rank; the chute
#: sustained 5.5e6 per CPU second).
PARTICLE_STEPS_PER_CORE_S = 5.0e6
#: Measured throughput of large heaps, (mean particles held, particle-steps per core
#: second): the 40 cm heap filled for 16 s on one rank (docs/cost.md; 2.05e10
#: particle-steps in 5,476 and 5,455 CPU s, os.wait4, at R_rho = 1 and 3, 32,000 particles
#: held on average) runs slower per
#: particle than the small heaps, its neighbour lists and contact history no longer
#: fitting the caches. Between the two anchors the throughput is interpolated in
#: log(particles); beyond them it is held.
THROUGHPUT_ANCHORS: tuple[tuple[float, float], ...] = ((2.3e3, 5.0e6), (3.2e4, 3.75e6))


def throughput(mean_particles: float) -> float:
    """Particle-steps per core second of a run holding ``mean_particles`` on average.

    >>> throughput(1000), round(throughput(3.2e4)), round(throughput(1e5))
    (5000000.0, 3750000, 3750000)
    """
    (n0, r0), (n1, r1) = THROUGHPUT_ANCHORS
    if mean_particles <= n0:
        return r0
    if mean_particles >= n1:
        return r1
    f = math.log(mean_particles / n0) / math.log(n1 / n0)
    return float(math.exp(math.log(r0) + f * (math.log(r1) - math.log(r0))))
#: Parallel efficiency assumed per rank beyond the first (measured 0.86 on two ranks).
PARALLEL_EFFICIENCY = 0.8
#: Margin on the estimated run time before a scheduler kills the job.
RUNTIME_SAFETY = 2.0
#: Minutes added for start-up, MPI launch and file output.
RUNTIME_OVERHEAD_MIN = 5.0
#: Memory of one LIGGGHTS rank without particles (MB), and per particle (MB; atoms,
#: neighbour lists, ghosts and the contact history together stay below 2 kB).
MEM_BASE_MB_PER_RANK = 300.0
MEM_MB_PER_PARTICLE = 2.0e-3


@dataclass(frozen=True)
class Cost:
    """Size of a run and the resources its simulation asks for.

    Attributes
    ----------
    particles : int
        Particles at the end of the run.
    steps : int
        Time steps, duration / dt.
    particle_steps : float
        Work of the run (the scene type's :class:`~granmix.scenes.protocol.Work`).
    core_seconds : float
        particle_steps / :func:`throughput` of the mean particles held, s.
    runtime_min : int
        Wall-time limit for ``ranks`` ranks, minutes (see :func:`estimate_cost`).
    mem_mb : int
        Memory request, MB.
    """

    particles: int
    steps: int
    particle_steps: float
    core_seconds: float
    runtime_min: int
    mem_mb: int


def estimate_cost(scene: Mapping[str, Any], ranks: int = 1, attempt: int = 1, *, scene_type: str = "heap") -> Cost:
    """Estimate a run's particle count, work, run time and memory.

    The work comes from the scene type (for the heap ``particles * steps / 2``, it fills
    linearly; for the chute ``particles * steps``) at :func:`throughput` of the mean
    particles held (5e6 particle-steps per core second for small runs, 3.75e6 measured
    in the 40 cm heap);

        runtime_min = attempt * (RUNTIME_SAFETY * core_s / (1 + 0.8 (ranks - 1)) / 60 + 5)
        mem_mb      = 300 * ranks + 2e-3 * particles

    A job resubmitted after hitting its limit (``attempt`` 2, 3, ...) asks for
    proportionally more time and resumes from its newest restart file.

    >>> from granmix.scenes.layering import load_scene
    >>> c = estimate_cost(load_scene("demo"))
    >>> 5000 < c.particles < 12000, c.steps, c.runtime_min
    (True, 100000, 8)
    """
    from granmix.scenes.types import scene_type as lookup

    work = lookup(scene_type).work(scene)
    core_s = work.particle_steps / throughput(work.particle_steps / max(1, work.steps))
    speedup = 1.0 + PARALLEL_EFFICIENCY * (max(1, ranks) - 1)
    runtime = max(1, attempt) * (RUNTIME_SAFETY * core_s / speedup / 60.0 + RUNTIME_OVERHEAD_MIN)
    mem = MEM_BASE_MB_PER_RANK * max(1, ranks) + MEM_MB_PER_PARTICLE * work.particles
    return Cost(particles=work.particles, steps=work.steps, particle_steps=work.particle_steps, core_seconds=core_s,
                runtime_min=int(math.ceil(runtime)), mem_mb=int(math.ceil(mem)))
