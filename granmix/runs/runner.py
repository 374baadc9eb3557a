"""Run LIGGGHTS in a run directory: MPI launch, progress, failure detection, resume.

A run directory (``docs/run-directory.md``) is finished when ``run.json`` exists; it
is written last and atomically. A run fails with :class:`SimulationError`, carrying
the tail of the LIGGGHTS log, on any LIGGGHTS ``ERROR`` (lost atoms among them: the
templates set ``thermo_modify lost error``), a NaN or infinite thermo value, an
insertion that placed fewer particles than requested, or a non-zero exit.

Running again in a directory whose run was interrupted continues from the newest
restart file that is known to be complete (the log shows a thermo line at or after
its step, and LIGGGHTS writes restart files before the thermo line of that step).
"""

from __future__ import annotations

import collections
import math
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from granmix.core.errors import SimulationError
from granmix.core.io import atomic_file
from granmix.runs.segments import Controller, Decision, decided, saved_decisions
from granmix.runs.rundir import (
    INPUT,
    check_engine_outputs,
    run_storage_error,
    is_finished,
    load_run,
    read_run_record,
    read_segments,
    write_resume_input,
    write_run_record,
    write_segments,
)

#: Largest accepted shortfall of the inserted particles against those the feed requested.
#: It is counted in particles: LIGGGHTS fixes the number per insertion event and draws
#: each particle's species at random, so the inserted mass also carries the random
#: composition (R_d = 2, R_rho = 4, c_l = 0.1 in the stability battery: 0.12 % short in
#: particles, 4.5 % in mass).
MAX_INSERTION_SHORTFALL = 0.02
LOG_TAIL_LINES = 40

_THERMO = re.compile(r"^\s*(\d+)\s+(\d+)\s+(\S+)\s+(\S+)\s*$")
_INSERTED = re.compile(r"Particle insertion (\S+): inserted (\d+) particle templates \(mass (\S+)\) at step (\d+)")
_TOTAL = re.compile(r"a total of (\d+) particle templates \(mass (\S+)\) inserted so far")
_LOOP = re.compile(r"^Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms")
_SPLIT = re.compile(r"^(Pair|Neigh|Comm|Outpt|Modify|Other)\s+time \(%\) = (\S+)")
_DANGEROUS = re.compile(r"^Dangerous builds = (\d+)")
_RESTART = re.compile(r"^(restart|segment)\.(\d+)\.bin$")
_SEGMENT_END = re.compile(r"^granmix segment end (\d+)\s*$")


def launcher_command(ranks: int, mpi: str | None, liggghts: str, infile: str) -> list[str]:
    """Command line that starts LIGGGHTS on ``ranks`` MPI ranks.

    Parameters
    ----------
    ranks : int
        Number of MPI ranks; 1 runs the engine without a launcher unless ``mpi`` is given.
    mpi : str or None
        Launcher, e.g. ``"mpirun"``, ``"mpiexec"`` or ``"srun"`` (may carry options);
        ``None`` uses ``$GRANMIX_MPI`` or ``mpiexec`` (the command line's and the grid schema's default).
    liggghts : str
        The engine executable.
    infile : str
        Input script, relative to the run directory.
    """
    engine = [liggghts, "-in", infile, "-log", "none", "-echo", "none"]
    if mpi is None and ranks == 1:
        return engine
    launcher = shlex.split(mpi or os.environ.get("GRANMIX_MPI", "mpiexec"))
    return [*launcher, "-n", str(ranks), *engine]


def _mpi_env() -> dict[str, str]:
    env = dict(os.environ)
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        # Open MPI refuses to start as root unless told twice; other MPIs ignore these.
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    return env


def newest_complete_restart(rundir: Path, *, segments_only: bool = False) -> tuple[int, Path] | None:
    """The newest restart file known to be complete, or None.

    A periodic restart (``restart.<step>.bin``) is complete once the log has passed its
    step (LIGGGHTS writes it before the thermo line of that step); a segment's restart
    (``segment.<step>.bin``, :mod:`granmix.runs.segments`) once the log says
    ``granmix segment end <step>``, which the engine prints after writing it. A run in
    segments resumes from segment restarts only (``segments_only``), so every decision
    falls on a step its controller chose.
    """
    restarts = []
    for path in (rundir / "restart").glob("*.bin"):
        match = _RESTART.match(path.name)
        if match and (match.group(1) == "segment" or not segments_only):
            restarts.append((int(match.group(2)), match.group(1) == "segment", path))
    if not restarts:
        return None
    logged, ends = _logged_steps(rundir / "log.liggghts")
    for step, is_segment, path in sorted(restarts, key=lambda r: (r[0], r[1]), reverse=True):
        done = step in ends if is_segment else step <= logged
        if done and path.stat().st_size > 0:
            return step, path
    return None


def _logged_steps(log: Path) -> tuple[int, set[int]]:
    """The largest thermo step of the log and the steps at which a segment ended."""
    best, ends = -1, set[int]()
    if not log.exists():
        return best, ends
    with log.open(errors="replace") as fh:
        for line in fh:
            match = _THERMO.match(line)
            if match:
                best = max(best, int(match.group(1)))
            elif (end := _SEGMENT_END.match(line)) is not None:
                ends.add(int(end.group(1)))
    return best, ends


class LogMonitor:
    """Reads LIGGGHTS screen output line by line and keeps what granmix checks.

    Attributes
    ----------
    failure : str or None
        Why the run must be failed, once a line shows it.
    step, atoms : int
        Step and particle count of the newest thermo line.
    thermo : list of tuple
        ``(step, atoms)`` of every thermo line.
    loop, split : dict
        The closing ``Loop time`` figures and the Pair/Neigh/Comm/Outpt/Other split (s).
    """

    def __init__(self, steps_total: int) -> None:
        self.steps_total = steps_total
        self.tail: collections.deque[str] = collections.deque(maxlen=LOG_TAIL_LINES)
        self.failure: str | None = None
        self.step = 0
        self.atoms = 0
        # A feed that rises inserts with one fix per stage, each counting its own total:
        # the latest total of each fix, in log order (a resumed process restores its
        # fix's total from the restart file; a stage re-done after a resume replaces it).
        self.inserted_by_fix: dict[str, tuple[int, float]] = {}
        self._inserting: str | None = None
        self.last_insert_step = -1
        self.loop: dict[str, float] = {}
        self.split: dict[str, float] = {}
        self.dangerous_builds = 0
        self.thermo: list[tuple[int, int]] = []

    @property
    def total_inserted(self) -> int:
        """Particles inserted by every insertion fix the log has seen."""
        return sum(n for n, _ in self.inserted_by_fix.values())

    @property
    def total_mass(self) -> float:
        """Mass inserted by every insertion fix the log has seen, kg."""
        return sum(m for _, m in self.inserted_by_fix.values())

    def feed(self, line: str) -> None:
        self.tail.append(line.rstrip("\n"))
        text = line.strip()
        if text.startswith("ERROR") and self.failure is None:
            self.failure = f"LIGGGHTS reported an error: {text}"
        elif "Less insertions than requested" in text and self.failure is None:
            self.failure = "the insertion placed fewer particles than requested (the feed region is blocked or too small)"
        match = _THERMO.match(line)
        if match:
            self.step = int(match.group(1))
            self.atoms = int(match.group(2))
            self.thermo.append((self.step, self.atoms))
            values = [match.group(3), match.group(4)]
            if self.failure is None and any(not math.isfinite(_to_float(v)) for v in values):
                self.failure = f"a thermo value is not finite at step {self.step}: {text}"
            return
        if (m := _INSERTED.search(text)) is not None:
            self._inserting = m.group(1).rstrip(":")
            self.last_insert_step = int(m.group(4))
        elif (m := _TOTAL.search(text)) is not None and self._inserting is not None:
            self.inserted_by_fix[self._inserting] = (int(m.group(1)), float(m.group(2)))
        elif (m := _LOOP.match(text)) is not None:
            self.loop = {"loop_time_s": float(m.group(1)), "procs": int(m.group(2)), "steps": int(m.group(3)), "atoms": int(m.group(4))}
        elif (m := _SPLIT.match(text)) is not None:
            self.split[m.group(1)] = float(m.group(2))
        elif (m := _DANGEROUS.match(text)) is not None:
            self.dangerous_builds += int(m.group(1))


def _to_float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def _progress_bar(total: int, initial: int, enabled: bool) -> Any:
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(total=total, initial=initial, unit="step", unit_scale=True, dynamic_ncols=True, file=sys.stderr, desc="LIGGGHTS")


def _stream(proc: subprocess.Popen[str], log: Any, seg: LogMonitor, bar: Any, book: dict[str, Any]) -> None:
    last_save = 0.0
    assert proc.stdout is not None
    for line in proc.stdout:
        log.write(line)
        before = seg.step
        seg.feed(line)
        if bar is not None and seg.step > before:
            bar.update(seg.step - max(before, bar.n))
        now = time.monotonic()
        if now - last_save > 1.0:
            log.flush()
            book["current"].update(step=seg.step, wall_s=now - book["t0"])
            write_segments(book["rundir"], book["segments"] + [book["current"]])
            last_save = now
        if seg.failure is not None:
            proc.send_signal(signal.SIGTERM)
            break


def run(
    rundir: str | Path,
    *,
    ranks: int = 1,
    mpi: str | None = None,
    liggghts: str = "liggghts",
    progress: bool = True,
    controller: Controller | None = None,
) -> dict[str, Any]:
    """Run (or continue) the LIGGGHTS job of a run directory and check its output.

    Parameters
    ----------
    rundir : str or Path
        A directory written by :func:`granmix.runs.rundir.render`.
    ranks : int
        Number of MPI ranks.
    mpi : str, optional
        MPI launcher (see :func:`launcher_command`).
    liggghts : str
        LIGGGHTS executable.
    progress : bool
        Draw a progress bar with ETA on standard error.
    controller : Controller, optional
        Run in segments (:mod:`granmix.runs.segments`): the controller chooses where
        each segment ends and decides between segments (retire the buried deposit, stop
        once the answer is known). A scene that retires its deposit needs one
        (:func:`granmix.measure.control.controller_for`).

    Returns
    -------
    dict
        The content of ``run.json``: wall time (s), ranks, steps, inserted particles
        and mass (kg), expected mass, LIGGGHTS timing split; for a run in segments also
        ``control`` (the decisions taken) and ``stopped`` (why it ended early, if it did).

    Raises
    ------
    SimulationError
        When LIGGGHTS fails, with the tail of its log.
    """
    out = Path(rundir)
    if is_finished(out):
        return read_run_record(out)
    scene, derived = load_run(out)
    if ranks < 1:
        raise SimulationError(f"ranks = {ranks}: at least one MPI rank is needed")
    if controller is None and derived.get("retire"):
        raise SimulationError(
            f"{out}: the scene retires its buried deposit (run.retire), which needs the controller that decides what "
            "is buried: run it with `granmix run`, or pass controller=granmix.measure.control.controller_for(...)"
        )
    segments = read_segments(out)
    total = int(derived["steps_total"])
    decisions: list[Decision] = []
    seg: LogMonitor | None = None
    while True:
        start, restart = _restart_point(out, segmented=controller is not None)
        plan: dict[str, Any] | None = None
        if controller is not None:
            if start >= total:  # the last segment had ended: nothing is left to decide
                break
            decision = decided(out, controller, start) if start > 0 else None
            if decision is not None:
                decisions.append(decision)
            if decision is not None and decision.stop:
                break
            plan = {"end_step": controller.next_end(start, total), "include": decision.include if decision else None}
        seg = _segment(out, scene, derived, (start, restart), plan, ranks, mpi, liggghts, progress, segments)
        if plan is None or plan["end_step"] >= total:
            break
    return _finish_run(out, scene, derived, seg, segments, ranks, decisions)


def _restart_point(out: Path, *, segmented: bool) -> tuple[int, Path | None]:
    """The step the next segment starts at and its restart file (0 and None: a fresh start)."""
    resume = newest_complete_restart(out, segments_only=segmented)
    return (0, None) if resume is None else (resume[0], resume[1])


def _segment(out: Path, scene: dict[str, Any], derived: dict[str, Any], begin: tuple[int, Path | None],
             plan: dict[str, Any] | None, ranks: int, mpi: str | None, liggghts: str, progress: bool,
             segments: list[dict[str, Any]]) -> LogMonitor:
    """Run one engine segment from ``begin`` (its step and restart file; None: the start) and check it."""
    from granmix.scenes.engine import render_input

    start, restart = begin
    target = int(derived["steps_total"]) if plan is None else int(plan["end_step"])
    if restart is None and plan is None:
        infile = INPUT
    else:
        text = render_input(scene, derived, resume_from=None if restart is None else str(restart.relative_to(out)),
                            segment=plan, start_step=start)
        infile = write_resume_input(out, text).name
    cmd = launcher_command(ranks, mpi, liggghts, infile)
    seg = LogMonitor(target)
    book: dict[str, Any] = {
        "t0": time.monotonic(),
        "rundir": out,
        "segments": segments,
        "current": {"start_step": start, "step": start, "wall_s": 0.0, "ranks": ranks, "command": cmd},
    }
    try:
        cpu0 = children_cpu_s()
        code = _run_segment(out, cmd, seg, book, _progress_bar(target, start, progress))
        book["current"].update(step=seg.step, wall_s=time.monotonic() - book["t0"], cpu_s=children_cpu_s() - cpu0)
        segments.append(book["current"])
        if code == 0 and seg.failure is None:
            check_engine_outputs(out, seg.step)  # LIGGGHTS does not notice a full disk
        write_segments(out, segments)
    except OSError as err:  # the log, segments.json or the engine's outputs: the file system refused
        raise run_storage_error(out, err, seg.step) from err
    _check_segment(out, target, seg, code)
    return seg


def _finish_run(out: Path, scene: dict[str, Any], derived: dict[str, Any], seg: LogMonitor | None,
                segments: list[dict[str, Any]], ranks: int, decisions: list[Decision]) -> dict[str, Any]:
    """Check the feed, compress the dumps and write ``run.json``; return its content."""
    # the feed's totals come from the whole log: a rising feed's earlier stages were
    # counted by earlier engine processes (and after a resume, the last segment is
    # read again)
    whole = LogMonitor(int(derived["steps_total"]))
    for line in read_log_lines(out):
        whole.feed(line)
    if seg is None:
        seg = whole
    decisions = saved_decisions(out) if decisions else decisions  # those of earlier invocations too
    stopped = next((d for d in decisions if d.stop), None)
    expected = _check_feed(out, derived, whole)
    if scene["outputs"]["compress_dumps"]:
        compress_dumps(out / "post")
    result: dict[str, Any] = {
        "status": "complete" if stopped is None else "stopped",
        "wall_time_s": sum(s["wall_s"] for s in segments),
        "ranks": ranks,
        "steps": seg.step,
        "simulated_time_s": seg.step * derived["dt"],
        "segments": segments,
        "particles": seg.atoms,
        "inserted_particles": whole.total_inserted,
        "inserted_mass_kg": whole.total_mass,
        "expected_mass_kg": expected,
        "dangerous_builds": seg.dangerous_builds,
        "last_segment": {**seg.loop, "split_percent": seg.split},
        "command": segments[-1].get("command") if segments else None,
    }
    if decisions:
        result["control"] = [{"step": d.step, "reason": d.reason, **d.record} for d in decisions]
    if stopped is not None:
        result["stopped"] = {"step": stopped.step, "time_s": stopped.step * derived["dt"], "reason": stopped.reason}
    write_run_record(out, result)
    return result


def children_cpu_s() -> float:
    """CPU seconds (user and system) of this process's finished, waited-for child processes so far.

    The difference across one engine segment is what its launcher and the ranks it
    waited for used, whatever else shares the machine: the work a run needs, where its
    wall time also holds the waits for a busy core. Ranks on other hosts are not counted.
    """
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return float(r.ru_utime + r.ru_stime)


def _run_segment(out: Path, cmd: list[str], seg: LogMonitor, book: dict[str, Any], bar: Any) -> int:
    """Launch one engine segment, stream its log through the monitor; return the exit code."""
    with (out / "log.liggghts").open("a") as log:
        log.write(f"# granmix run: {' '.join(cmd)} (from step {book['current']['start_step']})\n")
        log.flush()
        try:
            proc = subprocess.Popen(cmd, cwd=out, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                    encoding="utf-8", errors="replace", env=_mpi_env(), bufsize=1)
        except FileNotFoundError as err:
            raise SimulationError(f"cannot start {cmd[0]!r}: {err}; run `make setup` to install LIGGGHTS and Open MPI, "
                                  "or name the engine with --liggghts PATH or GRANMIX_LIGGGHTS (docs/cluster.md)") from err
        try:
            _stream(proc, log, seg, bar, book)
        except BaseException:
            proc.send_signal(signal.SIGTERM)  # do not wait 30 s for an engine still running
            raise
        finally:
            try:
                code = proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                code = proc.wait()
            if bar is not None:
                bar.close()
    return code


def _check_segment(out: Path, target: int, seg: LogMonitor, code: int) -> None:
    """Raise :class:`SimulationError` unless the segment reached ``target`` cleanly."""
    tail = "\n".join(seg.tail)
    if seg.failure is not None:
        raise SimulationError(f"{out}: {seg.failure}", tail)
    if code != 0:
        raise SimulationError(f"{out}: LIGGGHTS exited with code {code}", tail)
    if not seg.loop or seg.step < target:
        raise SimulationError(f"{out}: LIGGGHTS stopped at step {seg.step} of {target} without an error message", tail)


def _check_feed(out: Path, derived: dict[str, Any], seg: LogMonitor) -> float:
    """Raise :class:`SimulationError` when the feed fell short; return the expected mass, kg."""
    expected = expected_inserted_mass(derived, seg.last_insert_step)
    requested = expected_inserted_particles(derived, seg.last_insert_step)
    shortfall = feed_shortfall(derived, seg.total_inserted, seg.last_insert_step)
    if shortfall > MAX_INSERTION_SHORTFALL:
        raise SimulationError(
            f"{out}: the feed fell short: {seg.total_inserted} particles inserted of {requested:.1f} requested "
            f"({shortfall:.1%} short, at most {MAX_INSERTION_SHORTFALL:.0%} allowed)",
            "\n".join(seg.tail),
        )
    return expected


def compress_dumps(post: Path) -> list[Path]:
    """Gzip every finished ``dump.*.liggghts`` in ``post`` (atomically, one by one)."""
    import gzip
    import shutil

    written = []
    for path in sorted(post.glob("dump.*.liggghts")):
        target = path.with_name(path.name + ".gz")
        with path.open("rb") as src, atomic_file(target) as fh, gzip.open(fh, "wb", compresslevel=3) as dst:
            shutil.copyfileobj(src, dst)
        path.unlink()
        written.append(target)
    return written


def expected_inserted_mass(derived: dict[str, Any], last_insert_step: int) -> float:
    """Mass the feed should have inserted up to and including ``last_insert_step``, kg.

    LIGGGHTS inserts at steps ``1, 1 + k, 1 + 2k, ...`` (``k = insert_every``), each
    event carrying ``massrate * k * dt``.
    """
    if last_insert_step < 0:
        return 0.0
    k = derived["insert_every"]
    events = (last_insert_step - 1) // k + 1
    return derived["feed_mass_rate"] * k * derived["dt"] * events


def feed_shortfall(derived: dict[str, Any], inserted: int, last_insert_step: int) -> float:
    """Fraction of the requested particles the feed did not insert, up to ``last_insert_step``.

    LIGGGHTS rounds each event's particle count and carries the remainder to the next
    event of the same fix; a rising feed (``derived["feed_stages"]``) starts a new fix
    at every stage, so each stage begun may insert up to one particle fewer than its
    share without anything being wrong. That many are forgiven.

    >>> d = {"insert_every": 10, "dt": 1.0, "feed_mass_rate": 0.1, "species": [
    ...     {"density": 1.0, "templates": [{"radius": 0.5 * (6 / 3.141592653589793) ** (1 / 3), "mass_fraction": 1.0}]}],
    ...     "feed_stages": [{"start_step": 0}, {"start_step": 20}]}
    >>> [round(feed_shortfall(d, n, 31), 6) for n in (4, 3, 2)]
    [0.0, 0.0, 0.25]
    """
    requested = expected_inserted_particles(derived, last_insert_step)
    if requested <= 0:
        return 0.0
    begun = sum(1 for st in derived.get("feed_stages") or [] if int(st["start_step"]) < last_insert_step)
    return max(0.0, 1.0 - (inserted + max(0, begun - 1)) / requested)


def expected_inserted_particles(derived: dict[str, Any], last_insert_step: int) -> float:
    """Number of particles the feed requested up to and including ``last_insert_step``.

    ``fix insert/rate/region`` divides each event's mass ``massrate * k * dt`` by the
    distribution's expected particle mass ``1 / sum(w_i / m_i)`` (mass fractions ``w_i``
    and masses ``m_i`` of the templates).
    """
    if last_insert_step < 0:
        return 0.0
    inverse = sum(
        t["mass_fraction"] / (s["density"] * math.pi / 6.0 * (2.0 * t["radius"]) ** 3)
        for s in derived["species"] for t in s["templates"]
    )
    k = derived["insert_every"]
    events = (last_insert_step - 1) // k + 1
    return derived["feed_mass_rate"] * k * derived["dt"] * inverse * events


def read_log_lines(rundir: str | Path) -> Iterable[str]:
    """Lines of a run directory's LIGGGHTS log (all segments)."""
    with (Path(rundir) / "log.liggghts").open(errors="replace") as fh:
        yield from fh
