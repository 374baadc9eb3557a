"""The stability battery: its scenes, indicators, tables, and the refusals it justifies."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from granmix.cli import build_parser
from granmix.scenes.layering import load_scene
from granmix.measure.dumps import dump_files, read_frames
from granmix.core.errors import ConfigError
from granmix.runs.rundir import load_run, read_scene_doc, render
from granmix.scenes.battery import SAMPLES_FILE, resolve_battery_scene
from granmix.studies.stability.cases import Thresholds, battery, scene_spec
from granmix.studies.stability.measure import SAMPLE_COLUMNS, Indicators, frame_overlaps, judge, read_samples, verdict_of
from granmix.studies.stability.report import markdown_table, propose_limits, read_table
from granmix.studies.stability.run import render_case
from granmix.scenes.limits import overlap_scale

REPO = Path(__file__).resolve().parents[2]
COMMITTED_TABLE = REPO / "docs" / "stability" / "battery.csv"
STABILITY_DOC = REPO / "docs" / "stability.md"


# ----------------------------------------------------------------------------- the cases


def test_cases_cover_the_issue_and_have_unique_names() -> None:
    cases = battery()
    names = [c.name for c in cases]
    assert len(names) == len(set(names))
    scenes = {c.name: resolve_battery_scene(c.spec) for c in cases}
    steps = sorted({s["run"]["steps_per_collision"] for n, s in scenes.items() if n.startswith("N")})
    assert steps[0] <= 4 and steps[-1] >= 40 and {8, 10, 12, 15, 20} <= set(steps)
    assert any(s["contacts"]["t_c"] == pytest.approx(5e-5) for s in scenes.values())
    assert any(s["species"]["R_d"] == 3 for s in scenes.values())
    assert {0.1, 10.0} <= {s["species"]["R_rho"] for s in scenes.values()}
    assert {0.0, 0.02, 0.98, 1.0} <= {s["feed"]["c_l"] for s in scenes.values()}
    narrowest_allowed = [s for s in scenes.values() if s["geometry"]["gap"] == pytest.approx(2.0 * 1.5 * 0.002)]
    assert narrowest_allowed, "the narrowest gap validation allows must be in the battery"


def test_quick_subset_is_short_and_has_a_safe_and_an_unsafe_case() -> None:
    quick = battery(quick=True)
    assert 2 <= len(quick) <= 4
    assert all(resolve_battery_scene(c.spec)["run"]["duration"] <= 0.25 for c in quick)
    steps = {resolve_battery_scene(c.spec)["run"]["steps_per_collision"] for c in quick}
    assert min(steps) <= 4 and max(steps) >= 20


def test_scenes_below_the_limits_resolve_only_through_the_battery() -> None:
    unsafe = next(c for c in battery() if c.name == "N4")
    scene = resolve_battery_scene(unsafe.spec)
    assert scene["run"]["steps_per_collision"] == 4
    assert scene["geometry"]["width"] == load_scene("tiny")["geometry"]["width"]
    with pytest.raises(ConfigError, match="steps_per_collision = 4"):
        load_scene(unsafe.spec)
    # The schema is still enforced on the battery's path.
    with pytest.raises(ConfigError, match="species.R_d = 0.5"):
        resolve_battery_scene({"preset": "tiny", "species": {"R_d": 0.5}})
    # The command takes no scene: nothing a user writes reaches the unchecked path.
    args = build_parser().parse_args(["check-stability", "-o", "out"])
    assert not {"scene", "set", "source"} & set(vars(args))


def test_battery_template_adds_only_the_measurements(tmp_path: Path) -> None:
    case = next(c for c in battery() if c.name == "N20")
    out = render_case(case, tmp_path / "case")
    text = (out / "in.liggghts").read_text()
    assert "compute         st_pair all pair/gran/local delta" in text
    assert SAMPLES_FILE in text
    normal = (render(load_scene(case.spec), tmp_path / "normal") / "in.liggghts").read_text()
    assert "pair/gran/local" not in normal and "ave/time" not in normal
    # Apart from the battery's block the two inputs are the same scene.
    extra = [line for line in text.splitlines() if line not in normal.splitlines()]
    assert extra and all(line.startswith(("compute", "variable", "fix             st_out", "#")) or not line.strip() for line in extra)
    _, derived = load_run(out)
    assert derived["dump_every"] % derived["stability"]["every"] == 0


def test_render_case_records_the_case_and_refuses_another_scene_in_its_directory(tmp_path: Path) -> None:
    cases = {c.name: c for c in battery()}
    out = render_case(cases["N20"], tmp_path / "case")
    doc = read_scene_doc(out)
    assert doc["scene_type"] == "heap" and doc["battery_case"]["name"] == "N20"
    assert (out / "meshes" / "bottom.stl").read_text().startswith("solid")
    assert render_case(cases["N20"], out) == out  # the same scene is rewritten in place
    with pytest.raises(ConfigError, match="already holds a different scene"):
        render_case(cases["N4"], out)
    assert read_scene_doc(out)["battery_case"]["name"] == "N20"


# ----------------------------------------------------------------------------- indicators


def test_frame_overlaps_pairs_and_walls() -> None:
    r = np.array([0.001, 0.0015, 0.001])
    pos = np.array([[0.010, 0.0030, 0.05], [0.01245, 0.0030, 0.05], [0.0595, 0.0035, 0.05]])
    pair, wall = frame_overlaps(pos, r, width=0.06, gap=0.007, angle_deg=0.0)
    assert pair == pytest.approx(0.0025 - 0.00245)
    assert wall == pytest.approx(0.001 - 0.0005)  # the third particle against the end wall
    tilted = np.array([[0.03, 0.0035, 0.03 * math.tan(math.radians(28)) * 1.0]])
    _, wall = frame_overlaps(tilted, np.array([0.001]), width=0.06, gap=0.007, angle_deg=28.0)
    assert wall == pytest.approx(0.001, rel=1e-9)  # centre on the bottom plane: overlap = radius
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        frame_overlaps(pos[:, :2], r, width=0.06, gap=0.007, angle_deg=0.0)


def test_read_samples_marks_empty_reductions_and_skips_torn_lines(tmp_path: Path) -> None:
    path = tmp_path / "stability.txt"
    empty = " ".join(["-1e+20"] * 7)
    path.write_text(
        "# Time-averaged data for fix st_out\n# TimeStep c_st_pmax ...\n"
        f"0 {empty} 0 0 0\n"
        "5 1e-05 2e-06 -0.01 -0.001 -0.002 -0.03 0.9 1e-07 4e-06 3e-07\n"
        "10 1e-05 2e-06\n"
    )
    data = read_samples(path)
    assert data.shape == (2, len(SAMPLE_COLUMNS))
    assert np.isnan(data[0, 1:8]).all() and data[1, 1] == pytest.approx(1e-5)
    assert read_samples(tmp_path / "absent.txt").shape == (0, len(SAMPLE_COLUMNS))


def test_judge_names_every_exceeded_threshold() -> None:
    good = Indicators(pair_overlap=0.05, wall_overlap=0.04, energy_ratio=0.8, speed_ratio=1.1, shortfall=0.01)
    assert judge(good) == []
    bad = Indicators(pair_overlap=0.2, wall_overlap=0.3, energy_ratio=1.5, speed_ratio=3.0, dangerous_builds=2,
                     lost=1, outside=2, shortfall=0.1)
    reasons = judge(bad, error="LIGGGHTS reported an error: ERROR: Lost atoms")
    text = "; ".join(reasons)
    for word in ("run failed", "pair overlap 20.0%", "wall overlap 30.0%", "energy ratio 1.5", "speed ratio 3",
                 "2 dangerous builds", "1 lost, 2 outside", "feed 10.0% short"):
        assert word in text
    assert judge(Indicators(pair_overlap=0.2), thresholds=Thresholds(pair_overlap=0.25)) == []


def test_overlap_scale_grows_with_softness_and_mass_ratio() -> None:
    base = overlap_scale(load_scene("tiny"))
    heavy = overlap_scale(resolve_battery_scene({"preset": "tiny", "species": {"R_rho": 10.0}}))
    stiff = overlap_scale(resolve_battery_scene({"preset": "tiny", "species": {"R_rho": 10.0}, "contacts": {"t_c": 2.5e-4}}))
    assert heavy == pytest.approx(base * math.sqrt(10.0))
    assert stiff == pytest.approx(heavy / 2)


# ----------------------------------------------------------------------------- the engine


@pytest.mark.liggghts
def test_quick_battery_runs_measures_and_records_failures(tmp_path: Path, liggghts_exe: str) -> None:
    out, work = tmp_path / "out", tmp_path / "runs"
    proc = subprocess.run(
        [sys.executable, "-m", "granmix.cli", "check-stability", "--quick", "-o", str(out), "--workdir", str(work),
         "--liggghts", liggghts_exe],
        capture_output=True, text=True, timeout=600, check=False,
    )
    assert proc.returncode == 0, proc.stderr
    table = read_table(out / "battery.csv")
    rows = {r["case"]: r for r in table.to_dict("records")}
    assert set(rows) == {c.name for c in battery(quick=True)}
    safe, unsafe = rows["N20"], rows["N4"]
    assert safe["verdict"] == "pass" and safe["particles"] > 200 and safe["dangerous_builds"] == 0
    assert 0 < safe["pair_overlap"] < 0.1 and 0 < safe["wall_overlap"] < 0.1
    assert 0 < safe["energy_ratio"] < 1 and safe["shortfall"] < 0.02
    # A run that blows up is a failing row with the engine's message, not a crash.
    assert unsafe["verdict"] == "fail" and "run failed" in unsafe["reasons"] and "Lost atoms" in unsafe["error"]
    assert unsafe["speed_ratio"] > 2 and unsafe["pair_overlap"] > safe["pair_overlap"]
    assert rows["c_l=1"]["verdict"] == "pass"
    assert markdown_table(table) in (out / "battery.md").read_text()
    assert "| N4 |" in proc.stdout
    # The engine's samplers agree with overlaps recomputed from the last dump.
    rundir = work / "N20"
    scene, derived = load_run(rundir)
    samples = read_samples(rundir / SAMPLES_FILE)
    *_, frame = read_frames(dump_files(rundir)[-1])
    last = samples[samples[:, 0] == frame.timestep]
    assert len(last) == 1
    diameter = {int(t): v["diameter"] for t, v in derived["types"].items()}
    radii = np.array([0.5 * diameter[int(t)] for t in frame["type"]])
    pos = np.column_stack([frame["x"], frame["y"], frame["z"]])
    g = scene["geometry"]
    pair, wall = frame_overlaps(pos, radii, width=g["width"], gap=g["gap"], angle_deg=g["bottom_angle"])
    assert pair == pytest.approx(last[0, 1], abs=2e-6)  # dump positions carry six digits
    assert wall == pytest.approx(np.nanmax(last[0, 2:7]), abs=2e-6)


# ----------------------------------------------------------------------------- the committed table


def committed_rows() -> list[dict]:
    if not COMMITTED_TABLE.exists():
        pytest.fail(f"{COMMITTED_TABLE} is missing: run `granmix check-stability -o docs/stability`")
    return read_table(COMMITTED_TABLE).to_dict("records")


def test_committed_table_is_the_full_battery_and_the_doc_shows_it() -> None:
    rows = committed_rows()
    assert [r["case"] for r in rows] == [c.name for c in battery()]
    assert {r["scene"] for r in rows} == {json.dumps(c.spec, sort_keys=True) for c in battery()}
    doc = STABILITY_DOC.read_text()
    table = markdown_table(read_table(COMMITTED_TABLE))
    assert table in doc, "docs/stability.md must show the table of docs/stability/battery.csv verbatim"
    assert "granmix check-stability -o docs/stability" in doc
    assert (COMMITTED_TABLE.parent / "battery.md").read_text().count(table) == 1


def unsafe_rows() -> list[dict]:
    return [r for r in committed_rows() if r["verdict"] == "fail"]


def warned_rows() -> list[dict]:
    return [r for r in committed_rows() if r["verdict"] == "warn"]


@pytest.mark.parametrize("row", unsafe_rows() if COMMITTED_TABLE.exists() else [], ids=lambda r: r["case"])
def test_every_scene_the_battery_marks_unsafe_is_refused_before_any_run(tmp_path: Path, row: dict) -> None:
    spec = scene_spec(row)
    out = tmp_path / "never"
    with pytest.raises(ConfigError) as info:
        render(spec, out)
    assert not out.exists(), "validation must refuse before a run directory is written"
    assert re.search(r"= \S+", str(info.value)), "the message names the field and its value"


@pytest.mark.parametrize("row", warned_rows() if COMMITTED_TABLE.exists() else [], ids=lambda r: r["case"])
def test_every_scene_the_battery_warns_about_warns_at_validation(row: dict) -> None:
    """A `warn` row (deep overlaps only) warns; or is refused for a limit measured on other rows."""
    import warnings

    from granmix.core.errors import SoftContactWarning

    assert all("overlap" in reason for reason in row["reasons"].split("; "))
    refused = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            load_scene(scene_spec(row))
        except ConfigError as err:
            refused = err
    if refused is None:
        assert any(issubclass(w.category, SoftContactWarning) and "contacts.t_c <= " in str(w.message) for w in caught)
    else:  # the mass-ratio limit comes from the rows that failed for other reasons
        assert "times as heavy as the lightest" in str(refused)


def test_verdicts() -> None:
    assert verdict_of([]) == "pass"
    assert verdict_of(["pair overlap 15.9% > 10%", "wall overlap 11.0% > 10%"]) == "warn"
    assert verdict_of(["pair overlap 15.9% > 10%", "3 lost, 0 outside the walls"]) == "fail"


def test_the_battery_has_unsafe_rows_and_a_safe_reference() -> None:
    rows = {r["case"]: r for r in committed_rows()}
    assert unsafe_rows(), "a battery that never fails has not found the limits"
    assert rows["N20"]["verdict"] == "pass"
    load_scene(scene_spec(rows["N20"]))  # the safe reference is accepted


def test_proposed_limits_separate_the_rows() -> None:
    table = read_table(COMMITTED_TABLE) if COMMITTED_TABLE.exists() else None
    if table is None:
        pytest.fail(f"{COMMITTED_TABLE} is missing")
    limits = propose_limits(table)
    rows = table.to_dict("records")
    assert limits["min_steps"] is not None and limits["first_unsafe_steps"] < limits["min_steps"]
    for r in rows:
        if r["N"] >= limits["min_steps"] and limits["max_overlap_scale"] is not None and r["overlap_scale"] <= limits["max_overlap_scale"]:
            assert r["verdict"] == "pass" or "overlap" not in r["reasons"], r["case"]
