"""The Snakemake workflow: lint, DAGs, early refusal, a real run killed and resumed, figures, report.

Workflows run in temporary working directories (``snakemake --directory``), so the
repository's own ``results/`` is never touched. The real run uses the test grid
(``workflow/config/test.yaml``: three tiny heaps on two ranks).
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest
import yaml

from granmix.grids.cases import load_grid
from granmix.runs.runner import newest_complete_restart

REPO = Path(__file__).resolve().parents[2]
SNAKEMAKE = Path(sys.executable).with_name("snakemake")
CONFIGS = REPO / "workflow" / "config"
TEST_GRID = CONFIGS / "test.yaml"


def env() -> dict[str, str]:
    e = dict(os.environ)
    if os.geteuid() == 0:  # Open MPI refuses root unless told twice (the runner sets them too)
        e.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
        e.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    return e


def snakemake(workdir: Path, *args: object, config: Path = TEST_GRID, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    cmd = [SNAKEMAKE, "--snakefile", REPO / "Snakefile", "--directory", workdir]
    if config is not None:
        cmd += ["--configfile", config]
    return subprocess.run([str(c) for c in (*cmd, *args)], env=env(), text=True, timeout=timeout,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, check=False)


def job_counts(output: str) -> dict[str, int]:
    """The 'Job stats' table of a snakemake run or dry run."""
    counts: dict[str, int] = {}
    lines = output.splitlines()
    try:
        start = next(i for i, line in enumerate(lines) if line.startswith("Job stats:"))
    except StopIteration:
        return counts
    for line in lines[start + 3:]:
        m = re.match(r"^(\w+)\s+(\d+)$", line.strip())
        if not m:
            break
        counts[m.group(1)] = int(m.group(2))
    counts.pop("total", None)
    return counts


def test_lint_reports_nothing(tmp_path: Path) -> None:
    proc = snakemake(tmp_path, "--lint", config=None)
    assert proc.returncode == 0, proc.stdout
    assert "Congratulations, your workflow is in a good condition!" in proc.stdout, proc.stdout
    assert "Lints for" not in proc.stdout, proc.stdout


def test_paper_dry_run_builds_the_full_dag(tmp_path: Path) -> None:
    proc = snakemake(tmp_path, "-n", config=CONFIGS / "paper.yaml")
    assert proc.returncode == 0, proc.stdout
    assert job_counts(proc.stdout) == {"case": 62, "simulate": 62, "analyse": 62, "summary": 1, "offset_map": 2,
                                       "profiles": 2, "snapshot": 4, "equilibrium_map": 1, "all": 1}


def test_default_config_is_the_demo_grid(tmp_path: Path) -> None:
    proc = snakemake(tmp_path, "-n", config=None)
    assert proc.returncode == 0, proc.stdout
    counts = job_counts(proc.stdout)
    assert counts["simulate"] == len(load_grid(CONFIGS / "demo.yaml").cases) == 8


def _grid_warnings(config: Path) -> set[str]:
    """The warnings loading ``config`` raises, as the workflow shows them."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_grid(config)
    return {f"{w.category.__name__}: {w.message}" for w in caught}


def test_grid_warnings_are_shown_once_by_the_process_the_user_started(tmp_path: Path) -> None:
    """The demo grid warns of soft contacts for its large mass ratios. The Snakemake
    process the user started shows each warning once, without Python's echo of the
    source line; the processes Snakemake starts for jobs (``--mode remote``: every SLURM
    job), which parse the Snakefile again, show none."""
    expected = _grid_warnings(CONFIGS / "demo.yaml")
    assert expected, "the demo grid no longer warns; test this with a grid that does"
    for args in (["-n"], ["--lint"]):
        proc = snakemake(tmp_path, *args, config=None)
        assert proc.returncode == 0, proc.stdout
        shown = [line for line in proc.stdout.splitlines() if "Warning" in line]
        assert sorted(shown) == sorted(expected), (args, shown)
        assert "check(scene, label)" not in proc.stdout, proc.stdout
    job = snakemake(tmp_path, "-n", "--mode", "remote", config=None)
    assert job.returncode == 0, job.stdout
    assert "Warning" not in job.stdout, job.stdout


def test_the_default_profile_applies_to_every_run(tmp_path: Path) -> None:
    """A bare `snakemake` (and `make demo`) reads profiles/default, which keeps going past
    a failed case, reruns incomplete jobs and shows a failed job's log. It wins over a
    --profile key by key, so where it shares a key with workflow/profiles/local or slurm
    the two must agree (else that profile's value would silently be ignored)."""
    default = yaml.safe_load((REPO / "profiles" / "default" / "config.yaml").read_text())
    assert {k: default.get(k) for k in ("keep-going", "rerun-incomplete", "show-failed-logs")} == \
        {"keep-going": True, "rerun-incomplete": True, "show-failed-logs": True}
    for name in ("local", "slurm"):
        profile = yaml.safe_load((REPO / "workflow" / "profiles" / name / "config.yaml").read_text())
        differ = {k: (default[k], profile[k]) for k in default.keys() & profile.keys() if default[k] != profile[k]}
        assert not differ, f"profiles/default overrides workflow/profiles/{name} on {differ}"
    # Found next to the Snakefile, also when snakemake runs in another directory.
    proc = subprocess.run([str(SNAKEMAKE), "--snakefile", str(REPO / "Snakefile"), "-n"], cwd=tmp_path, env=env(),
                          text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=300, check=False)
    assert proc.returncode == 0, proc.stdout
    assert f"workflow specific profile {REPO / 'profiles' / 'default'} " in proc.stdout, proc.stdout


def test_the_report_has_a_front_page(tmp_path: Path) -> None:
    """snakemake --report opens with workflow/report/workflow.rst, which explains every
    category of figure the rules register (a report of the one figure that needs no
    simulation shows it)."""
    front = (REPO / "workflow" / "report" / "workflow.rst").read_text()
    rules = "".join(f.read_text() for f in sorted((REPO / "workflow" / "rules").glob("*.smk")))
    categories = set(re.findall(r'(?<![a-z])category="([^"]+)"', rules))
    assert categories >= {"Model", "Offset maps", "Profiles", "Snapshots"}, categories
    for category in categories:
        assert f"**{category}**" in front, f"the report's front page does not explain {category!r}"
    target = "results/test/figures/equilibrium-map.png"
    proc = snakemake(tmp_path, "--cores", "1", target)
    assert proc.returncode == 0, proc.stdout
    proc = snakemake(tmp_path, "--report", "report.html", target)
    assert proc.returncode == 0, proc.stdout
    assert front.split(",", 1)[0] in (tmp_path / "report.html").read_text()


def test_one_figure_runs_only_its_cases(tmp_path: Path) -> None:
    grid = load_grid(TEST_GRID)
    snap = grid.series[0].snapshots[0]
    proc = snakemake(tmp_path, "-n", f"results/test/figures/snapshot-{snap}.png")
    assert proc.returncode == 0, proc.stdout
    assert job_counts(proc.stdout) == {"case": 1, "simulate": 1, "snapshot": 1}
    assert f"wildcards: grid=test, id={snap}" in proc.stdout
    proc = snakemake(tmp_path, "-n", "results/test/figures/equilibrium-map.pdf")
    assert job_counts(proc.stdout) == {"equilibrium_map": 1}


BAD = [
    ({"colour": "red"}, "unknown key(s) 'colour' at top level"),
    ({"ranks": 0}, "ranks = 0: must be >= 1"),
    ({"coefficients": "missing/coefficients.yaml"}, "coefficients = 'missing/coefficients.yaml': no such file"),
    ({"series": [{"name": "s", "points": [{"species.R_rho": 50}]}]}, "species.R_rho = 50: must be <="),
    ({"series": [{"name": "s", "points": [{"species.R_density": 2}]}]},
     "unknown field 'species.R_density'; did you mean 'species.R_rho'?"),
    ({"series": [{"name": "s", "points": []}]}, "series[0] (s): the series yields no case"),
    ({"series": [{"name": "s", "product": {"feed.c_l": [0.1, 0.3]}}]}, "several feeds, feed.c_l = 0.1, 0.3"),
    ({"overrides": {"run": {"seed": float("nan")}}}, "overrides.run.seed = nan: must be a finite number"),
]


@pytest.mark.parametrize("change, message", BAD)
def test_bad_grid_fails_before_any_job(tmp_path: Path, change: dict, message: str) -> None:
    data = yaml.safe_load(TEST_GRID.read_text())
    data.update(change)
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    work = tmp_path / "work"
    work.mkdir()
    proc = snakemake(work, "--cores", "1", config=bad)
    assert proc.returncode != 0
    assert str(bad) in proc.stdout and message in proc.stdout, proc.stdout
    assert not (work / "results").exists()


@pytest.mark.parametrize("text", ["{}\n", "# a grid, one day\n{}\n"])
def test_a_config_file_naming_no_field_is_refused_naming_it(tmp_path: Path, text: str) -> None:
    # (An empty or comment-only file Snakemake refuses itself, before the Snakefile is
    # read, naming no file: snakemake/snakemake#2439.)
    empty = tmp_path / "empty.yaml"
    empty.write_text(text)
    work = tmp_path / "work"
    work.mkdir()
    proc = snakemake(work, "-n", config=empty)
    assert proc.returncode != 0
    assert f"{empty}: the config file names no field; it must hold a parameter grid (`grid:` and `series:`" in proc.stdout, \
        proc.stdout
    assert "`study:`" in proc.stdout and "`fit:`" in proc.stdout
    assert not (work / "results").exists()


def test_the_workflow_reads_configs_as_granmix_does(tmp_path: Path) -> None:
    text = TEST_GRID.read_text().replace("series:\n", "overrides: {contacts: {t_c: 4e-4}}\nseries:\n", 1)
    spelled = tmp_path / "spelled.yaml"
    spelled.write_text(text)
    work = tmp_path / "work"
    work.mkdir()
    proc = snakemake(work, "-n", config=spelled)
    assert proc.returncode == 0, proc.stdout  # Snakemake's YAML 1.1 reads '4e-4', a string
    assert job_counts(proc.stdout)["simulate"] == 3
    twice = tmp_path / "twice.yaml"
    twice.write_text(TEST_GRID.read_text() + "ranks: 1\n")
    proc = snakemake(work, "-n", config=twice)
    assert proc.returncode != 0
    line = len(TEST_GRID.read_text().splitlines()) + 1
    first = next(i for i, t in enumerate(TEST_GRID.read_text().splitlines(), 1) if t.startswith("ranks:"))
    assert f"{twice}: line {line}: duplicate key 'ranks' (first at line {first})" in proc.stdout, proc.stdout


def _resumable_part_way(case_dir: Path) -> bool:
    """True once the case has a complete restart file short of its last step."""
    restart = newest_complete_restart(case_dir)
    if restart is None:
        return False
    total = json.loads((case_dir / "scene.json").read_text())["derived"]["steps_total"]
    return 0 < restart[0] < total


def _wait_for_kill_point(work: Path, proc: subprocess.Popen[str], ids: list[str], timeout: float) -> tuple[str, str]:
    """Wait until one case has finished and another has written a restart file; return (done, running)."""
    cases = work / "results" / "test" / "cases"
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if proc.poll() is not None:
            raise AssertionError(f"snakemake ended (exit {proc.returncode}) before it could be killed:\n"
                                 f"{proc.stdout.read() if proc.stdout else ''}")
        # finished: analysed, so Snakemake has recorded its simulation as complete
        done = [i for i in ids if (cases / i / "metrics.json").exists()]
        # part-way: not finished, with a restart file the runner would resume from (its
        # step is in the log). Any restart short of the end will do: on a fast machine
        # the cases that started beside the first finished one are already well into
        # their runs by the time it has been analysed.
        running = [i for i in ids if i not in done and (cases / i / "scene.json").exists()
                   and _resumable_part_way(cases / i)]
        if done and running:
            return done[0], running[0]
        time.sleep(0.02)
    raise AssertionError(f"no moment with one case finished and another part-way within {timeout} s")


@pytest.mark.liggghts
@pytest.mark.mpi
def test_killed_workflow_recomputes_only_unfinished_cases(tmp_path: Path) -> None:
    """Run the test grid, SIGKILL the whole workflow while a case is part-way, restart it;
    only unfinished cases run again, the part-way one resumes from its restart file, and
    the finished workflow has its table, every figure (PNG and PDF) and a report."""
    # The test grid with runs long enough (1 s simulated, five restart files) to be caught
    # part-way, on one rank each so that two run side by side.
    data = yaml.safe_load(TEST_GRID.read_text())
    data["overrides"] = {"run": {"duration": 1.0}}
    data["ranks"] = 1
    config = tmp_path / "test-long.yaml"
    config.write_text(yaml.safe_dump(data))
    grid = load_grid(config)
    ids = list(grid.cases)
    work = tmp_path / "work"
    work.mkdir()
    cmd = [str(SNAKEMAKE), "--snakefile", str(REPO / "Snakefile"), "--directory", str(work),
           "--configfile", str(config), "--cores", "2"]
    proc = subprocess.Popen(cmd, env=env(), text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)
    try:
        done, running = _wait_for_kill_point(work, proc, ids, timeout=1200)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    cases = work / "results" / "test" / "cases"
    finished = {i: (cases / i / "run.json").stat().st_mtime_ns for i in ids if (cases / i / "metrics.json").exists()}
    assert done in finished and running not in finished

    unlock = snakemake(work, "--unlock", config=config)
    assert unlock.returncode == 0, unlock.stdout
    again = snakemake(work, "--cores", "2", "--rerun-incomplete", config=config, timeout=900)
    assert again.returncode == 0, again.stdout
    counts = job_counts(again.stdout)
    # A case whose run.json was written just before the kill, but not yet recorded by
    # Snakemake, runs again too; it resumes from its last restart file at the end.
    assert 1 <= counts.get("simulate", 0) <= len(ids) - len(finished), again.stdout
    for i, mtime in finished.items():
        assert (cases / i / "run.json").stat().st_mtime_ns == mtime, f"finished case {i} was run again"
    segments = json.loads((cases / running / "segments.json").read_text())
    assert len(segments) >= 2 and segments[-1]["start_step"] > 0, segments
    for i in ids:
        run = json.loads((cases / i / "run.json").read_text())
        derived = json.loads((cases / i / "scene.json").read_text())["derived"]
        assert run["status"] == "complete" and run["steps"] == derived["steps_total"]
        stepped = sum(seg["step"] - seg["start_step"] for seg in run["segments"])
        # redone: at most the steps since the last restart file (1/5 of the run), not the whole run
        assert stepped < 1.5 * derived["steps_total"], (i, run["segments"])

    table = (work / "results" / "test" / "summary.csv").read_text().splitlines()
    assert table[0].startswith("id,R_d,R_rho,c_l,xbar_l,offset,uncertainty,class,simulated_time_s,wall_time_s")
    assert sorted(row.split(",")[0] for row in table[1:]) == sorted(ids)
    for name in grid.figure_files():
        path = work / name
        assert path.is_file() and path.stat().st_size > 1000, name
    assert (work / grid.figure_files()[0]).read_bytes()[:4] == b"\x89PNG"

    nothing = snakemake(work, "-n", config=config)
    assert "Nothing to be done" in nothing.stdout, nothing.stdout

    # A grown grid runs only its new case.
    data["series"][0]["points"].append({"species.R_d": 1.25, "species.R_rho": 1})
    grown = tmp_path / "grown.yaml"
    grown.write_text(yaml.safe_dump(data))
    dry = snakemake(work, "-n", config=grown)
    assert dry.returncode == 0, dry.stdout
    counts = job_counts(dry.stdout)
    assert counts["case"] == counts["simulate"] == counts["analyse"] == 1, dry.stdout

    report = snakemake(work, "--report", "report.html", config=config)
    assert report.returncode == 0, report.stdout
    assert (work / "report.html").stat().st_size > 10_000


def test_a_chute_grid_is_refused_by_the_heap_workflow_before_any_job(tmp_path: Path) -> None:
    chute = tmp_path / "chute.yaml"
    chute.write_text("mixture: {c_l: 0.5}\n")
    grid = tmp_path / "chute-grid.yaml"
    grid.write_text(yaml.safe_dump({"grid": "c", "scene_type": "chute", "scene": str(chute),
                                    "series": [{"name": "s", "points": [{"mixture.c_l": 0.3}]}]}))
    work = tmp_path / "work"
    work.mkdir()
    proc = snakemake(work, "--cores", "1", "-n", config=grid)
    assert proc.returncode != 0
    assert str(grid) in proc.stdout and "scene_type = 'chute': the grid workflow measures heap deposits" in proc.stdout
    assert not (work / "results").exists()
