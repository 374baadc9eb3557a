"""The workflow on a real SLURM cluster gives the same results as on one machine.

A single-node cluster is brought up from Debian's packages by ``tests/slurm/cluster.sh``
(slurm-wlm, munge, libpmix-dev; installed when missing). The workflow then runs twice from scratch,
once through ``workflow/profiles/slurm`` (every job an ``sbatch`` submission, the MPI
ranks started by ``srun``) and once through ``workflow/profiles/local`` (``mpiexec``),
and every ``results/<grid>/summary.csv`` must agree case by case. LIGGGHTS is
deterministic for a fixed input and rank count, so the values must be equal, not close.

Only the simulations are submitted: the analysis of a case goes into its simulation's
submission (job group ``case``) and every other rule is a local rule, so the SLURM run
submits one job per case. A dry run of the paper grid under the SLURM
profile, which needs no cluster, checks the same for the source study's 62 cases.

Nothing here is skipped: a cluster that does not come up fails the tests with the
daemons' logs. Select these tests with ``-m slurm``; ``tests/slurm/cluster.sh down``
stops a cluster left running by an interrupted session.
"""

from __future__ import annotations

import csv
import os
from collections import Counter
import re
import shlex
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

from granmix.grids.cases import load_grid

REPO = Path(__file__).resolve().parents[2]
CLUSTER = REPO / "tests" / "slurm" / "cluster.sh"
PROFILES = REPO / "workflow" / "profiles"
SNAKEMAKE = Path(sys.executable).with_name("snakemake")


@dataclass(frozen=True)
class Workflow:
    """A workflow to run under both profiles and what to compare in its summaries.

    ``targets`` are what both runs build (the summaries are all the test compares).
    In ``results/<grid>/summary.csv``, ``key`` names the case-id column and every
    other column must be equal between the runs except those in ``ignore`` (wall
    times); ``required`` columns must be there. ``engine_logs`` is a glob, relative to
    the working directory, matching the LIGGGHTS log of every case, which tells on
    how many ranks the case ran.
    """

    snakefile: Path
    configfile: Path
    targets: tuple[str, ...]
    key: str
    required: tuple[str, ...]
    ignore: tuple[str, ...]
    engine_logs: str
    timeout: float  # seconds, per run
    # SLURM submissions the run must make (one per simulation), or None not to check
    submissions: int | None = None


TOY = Workflow(
    snakefile=REPO / "tests" / "slurm" / "toy" / "Snakefile",
    configfile=REPO / "tests" / "slurm" / "toy" / "config.yaml",
    targets=("results/toy/summary.csv",),
    key="case",
    required=("zmean",),
    ignore=(),
    engine_logs="runs/*/liggghts.log",
    timeout=300,
)
PROJECT = Workflow(
    snakefile=REPO / "Snakefile",
    configfile=REPO / "workflow" / "config" / "test.yaml",
    # Every target (the table and the figures): the figures add nothing to compare but
    # show that the local rules run beside the executor; they add no submission.
    targets=("all",),
    key="id",
    required=("xbar_l", "ranks", "particles"),
    ignore=("wall_time_s",),
    engine_logs="**/log.liggghts",
    timeout=1200,
    submissions=len(load_grid(REPO / "workflow" / "config" / "test.yaml").cases),
)

# The workflow these tests submit: the project's test grid (three tiny heaps on two
# ranks). TOY, a one-second stand-in with the same shape, is kept for working on the
# cluster or the profiles without waiting for real heaps.
WORKFLOW = PROJECT

# Options only this test cluster needs, on top of the SLURM profile:
SLURM_TEST_OPTIONS = [
    # It has no accounting database, so `sacct` answers "accounting storage is
    # disabled"; `squeue` sees finished jobs for MinJobAge (600 s) seconds.
    "--slurm-status-command", "squeue",
    # Its jobs take seconds; the profile's default first status check after 40 s
    # (then every 10 s more while nothing finishes) would be most of the run time.
    "--slurm-init-seconds-before-status-checks", "2",
]


def _run(cmd: list[object], env: dict[str, str], timeout: float,
         cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(c) for c in cmd], env=env, cwd=cwd, text=True, timeout=timeout,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, check=False,
    )


def _cluster(action: str) -> subprocess.CompletedProcess[str]:
    # up may install packages first: apt-get update and install take a minute or more
    return subprocess.run(
        ["bash", str(CLUSTER), action], text=True, timeout=900,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, check=False,
    )


def _cluster_logs() -> str:
    return _cluster("logs").stdout


@dataclass(frozen=True)
class Cluster:
    env: dict[str, str]  # environment whose client commands reach the cluster
    seconds_to_start: float


@pytest.fixture(scope="session")
def slurm_cluster() -> Iterator[Cluster]:
    """The single-node cluster, up for the session; stopped after unless it was up before."""
    was_up = _cluster("status").returncode == 0
    t0 = time.monotonic()
    up = _cluster("up")
    elapsed = time.monotonic() - t0
    if up.returncode != 0:
        pytest.fail(
            f"{CLUSTER.relative_to(REPO)} up failed (exit {up.returncode}):\n"
            f"{up.stdout}\n{_cluster_logs()}",
            pytrace=False,
        )
    env = dict(os.environ)
    export = _cluster("env").stdout.strip()  # export SLURM_CONF=...
    name, _, value = export.removeprefix("export ").partition("=")
    env[name] = value
    print(f"\nSLURM test cluster up in {elapsed:.1f} s")
    try:
        yield Cluster(env=env, seconds_to_start=elapsed)
    finally:
        if not was_up:
            _cluster("down")


def _local_env() -> dict[str, str]:
    env = dict(os.environ)
    if os.geteuid() == 0:
        # Open MPI's mpiexec refuses to run as root unless both are set (CI runs as
        # root). `granmix run` sets them itself; the toy calls mpiexec directly.
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    return env


def _snakemake(workflow: Workflow, profile: str, workdir: Path, env: dict[str, str],
               extra: list[str]) -> tuple[subprocess.CompletedProcess[str], float]:
    cmd: list[object] = [
        SNAKEMAKE, "--snakefile", workflow.snakefile, "--profile", PROFILES / profile,
        "--configfile", workflow.configfile, "--directory", workdir, *extra,
        *workflow.targets,
    ]
    t0 = time.monotonic()
    proc = _run(cmd, env=env, timeout=workflow.timeout)
    return proc, time.monotonic() - t0


def _summaries(workdir: Path) -> dict[str, Path]:
    return {str(p.relative_to(workdir)): p for p in sorted(workdir.glob("results/*/summary.csv"))}


def _read_summary(path: Path, workflow: Workflow) -> dict[str, dict[str, str]]:
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise AssertionError(f"{path} has no cases")
    missing = [c for c in (workflow.key, *workflow.required) if c not in rows[0]]
    if missing:
        raise AssertionError(f"{path} lacks the column(s) {missing}; it has {list(rows[0])}")
    return {row[workflow.key]: {c: v for c, v in row.items() if c not in workflow.ignore}
            for row in rows}


def _ranks(workdir: Path) -> dict[str, list[int]]:
    """Ranks of every LIGGGHTS run segment, by engine log relative to ``workdir``."""
    loop = re.compile(r"^Loop time of \S+ on (\d+) procs", re.M)
    return {str(log.relative_to(workdir)): [int(n) for n in loop.findall(log.read_text())]
            for log in sorted(workdir.glob(WORKFLOW.engine_logs))}


def _failure(what: str, proc: subprocess.CompletedProcess[str], workdir: Path) -> str:
    logs = sorted(workdir.glob(".snakemake/slurm_logs/**/*.log"))
    text = [f"{what} failed (exit {proc.returncode}); its output ends:", proc.stdout[-8000:]]
    for log in logs[-3:]:
        text += [f"==> {log.relative_to(workdir)} <==", log.read_text(errors="replace")[-3000:]]
    return "\n".join(text)


def _defined_rules(snakefile: Path) -> set[str]:
    """Names of the rules in ``snakefile`` and ``workflow/rules/*.smk`` next to it,
    including rules defined only for some configurations."""
    rule = re.compile(r"^\s*(?:local)?rule\s+(\w+)\s*:", re.M)
    files = [snakefile, *sorted((snakefile.parent / "workflow" / "rules").glob("*.smk"))]
    return {name for f in files for name in rule.findall(f.read_text())}


def _local_rules(snakefile: Path) -> set[str]:
    """Rules that run in the Snakemake process itself and are never submitted: those
    declared ``localrule: True`` and those with nothing to run (targets such as ``all``)."""
    header = re.compile(r"^\s*(?:local)?rule\s+(\w+)\s*:", re.M)
    action = re.compile(r"^\s+(?:shell|run|script|wrapper|notebook|cwl|template_engine)\s*:", re.M)
    local: set[str] = set()
    files = [snakefile, *sorted((snakefile.parent / "workflow" / "rules").glob("*.smk"))]
    for f in files:
        text = f.read_text()
        heads = list(header.finditer(text))
        for head, following in zip(heads, [*heads[1:], None]):
            body = text[head.end():following.start() if following else len(text)]
            if re.search(r"^\s+localrule\s*:\s*True\b", body, re.M) or not action.search(body):
                local.add(head.group(1))
    return local


def _dry_run_submissions(output: str, local: set[str]) -> list[tuple[str, ...]]:
    """What ``snakemake -n`` under the SLURM executor would submit: per submission, the
    rules of its jobs (one for a single job, every member for a group job). A dry run
    prints a group job as a "Group job" line with its members indented below it, and
    does not say which jobs are local, so jobs of ``local`` rules are left out here."""
    job = re.compile(r"^(\s*)(?:local)?(?:rule|checkpoint) (\w+):$")
    submissions: list[list[str]] = []
    group: list[str] | None = None
    for line in output.splitlines():
        if re.search(r"\bGroup job \S+ ", line):
            group = []
            submissions.append(group)
            continue
        m = job.match(line)
        if not m:
            continue
        if m.group(1) and group is not None:
            group.append(m.group(2))
        else:
            group = None
            if m.group(2) not in local:
                submissions.append([m.group(2)])
    return [tuple(sorted(s)) for s in submissions]


@pytest.mark.filterwarnings("ignore::granmix.core.errors.SoftContactWarning")
def test_the_paper_grid_submits_one_job_per_simulation(tmp_path: Path) -> None:
    """Under the SLURM profile only simulations are submitted, each with the analysis of
    its case; rendering, the table and the figures run on the login node. (Before job
    groups and local rules the paper grid made 196 submissions.)"""
    paper = REPO / "workflow" / "config" / "paper.yaml"
    proc = _run([SNAKEMAKE, "--snakefile", REPO / "Snakefile", "--profile", PROFILES / "slurm",
                 "--configfile", paper, "--directory", tmp_path, "-n"],
                env=dict(os.environ), timeout=300)
    assert proc.returncode == 0, proc.stdout[-8000:]
    submissions = _dry_run_submissions(proc.stdout, _local_rules(REPO / "Snakefile"))
    assert len(load_grid(paper).cases) == 62
    assert Counter(submissions) == {("analyse", "simulate"): 62}, Counter(submissions)


def test_profiles_name_rules_of_the_workflow() -> None:
    """A `set-resources` entry for a rule that does not exist is silently ignored by
    Snakemake, which would leave the simulations with the local launcher on SLURM."""
    rules = _defined_rules(REPO / "Snakefile") | _defined_rules(TOY.snakefile)
    assert {"simulate", "summary"} <= rules, f"rules found: {sorted(rules)}"
    for profile in ("local", "slurm"):
        config = yaml.safe_load((PROFILES / profile / "config.yaml").read_text()) or {}
        for section in ("set-resources", "set-threads"):
            unknown = set(config.get(section) or {}) - rules
            assert not unknown, (
                f"workflow/profiles/{profile}/config.yaml: {section} names {sorted(unknown)}, "
                f"which no rule file defines; the rules are {sorted(rules)}")


@pytest.mark.slurm
@pytest.mark.liggghts
@pytest.mark.mpi
def test_srun_starts_open_mpi_ranks(slurm_cluster: Cluster, tmp_path: Path) -> None:
    """The SLURM profile's launcher wires Debian's Open MPI up under srun."""
    profile = yaml.safe_load((PROFILES / "slurm" / "config.yaml").read_text())
    launcher = profile["set-resources"]["simulate"]["mpi"]
    script = REPO / "tests" / "slurm" / "toy" / "fall.liggghts.in"
    proc = _run([*shlex.split(launcher), "-n", 2, "liggghts", "-var", "GRAVITY", 9.81,
                 "-in", script, "-log", "none"], env=slurm_cluster.env, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, f"{launcher} -n 2 liggghts failed:\n{proc.stdout}\n{_cluster_logs()}"
    assert "on 2 procs for 100 steps" in proc.stdout, proc.stdout


@pytest.mark.slurm
@pytest.mark.liggghts
@pytest.mark.mpi
def test_slurm_run_equals_local_run(slurm_cluster: Cluster, tmp_path: Path) -> None:
    """The grid submitted through the SLURM executor gives the local run's results."""
    on_slurm, local = tmp_path / "slurm", tmp_path / "local"
    on_slurm.mkdir()
    local.mkdir()

    proc, slurm_seconds = _snakemake(WORKFLOW, "slurm", on_slurm, slurm_cluster.env,
                                     SLURM_TEST_OPTIONS)
    assert proc.returncode == 0, _failure("the SLURM run", proc, on_slurm) + "\n" + _cluster_logs()
    submitted = proc.stdout.count("has been submitted with SLURM jobid")
    assert submitted > 0, f"the SLURM run submitted no jobs:\n{proc.stdout[-8000:]}"
    if WORKFLOW.submissions is not None:
        # One per simulation: analyses and snapshots ride in their simulation's job.
        assert submitted == WORKFLOW.submissions, (
            f"the SLURM run submitted {submitted} jobs, not one per simulation "
            f"({WORKFLOW.submissions}):\n{proc.stdout[-8000:]}")

    proc, local_seconds = _snakemake(WORKFLOW, "local", local, _local_env(), [])
    assert proc.returncode == 0, _failure("the local run", proc, local)
    print(f"\nSLURM run: {submitted} jobs in {slurm_seconds:.1f} s; "
          f"local run: {local_seconds:.1f} s")

    # The comparison means something only if both ran the engine on the same number
    # of ranks, and more than one (the SLURM plugin rejects MPI jobs of one task).
    slurm_ranks, local_ranks = _ranks(on_slurm), _ranks(local)
    assert local_ranks, f"no LIGGGHTS logs match {WORKFLOW.engine_logs} in the local run"
    assert slurm_ranks == local_ranks, f"ranks per case (slurm, local): {slurm_ranks}, {local_ranks}"
    single = {log: ranks for log, ranks in slurm_ranks.items() if min(ranks, default=0) < 2}
    assert not single, f"cases that ran on fewer than 2 ranks (or never finished a run): {single}"

    slurm_tables, local_tables = _summaries(on_slurm), _summaries(local)
    assert local_tables, "the local run wrote no results/<grid>/summary.csv"
    assert sorted(slurm_tables) == sorted(local_tables)
    for name, path in local_tables.items():
        expected = _read_summary(path, WORKFLOW)
        got = _read_summary(slurm_tables[name], WORKFLOW)
        assert sorted(got) == sorted(expected), f"{name}: case ids differ"
        differ = {case: (got[case], expected[case]) for case in expected
                  if got[case] != expected[case]}
        assert not differ, f"{name}: SLURM and local results differ (slurm, local): {differ}"
