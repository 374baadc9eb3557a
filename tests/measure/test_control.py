"""Retiring the buried deposit: the real engine, the analysis' merge, resume and mass balance."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from granmix.measure.control import RetireController, controller_for, group_commands, id_ranges
from granmix.measure.retired import read_retired
from granmix.measure.deposit import analyse_run
from granmix.measure.dumps import dump_files, read_frames
from granmix.runs.rundir import read_run_record, render
from granmix.runs.runner import run
from granmix.runs.segments import Decision
from tests.synthetic import write_frame

#: A held band two large diameters thick, as the heap calibration's (depth 4, skin 2); one
#: diameter thick let 5 of 878 particles through its holes in this scene.
RETIRE = {"run": {"duration": 1.2, "retire": {"interval": 0.2, "depth": 3, "skin": 1}}}


def test_id_ranges_and_group_lines() -> None:
    assert id_ranges(np.array([4, 2, 3, 9])) == ["2:4", "9"]
    assert id_ranges(np.array([], dtype=int)) == []
    lines = group_commands("g", np.arange(1, 1000, 2))  # 500 single ids
    assert len(lines) == 3 and all(line.startswith("group           g id ") for line in lines)
    assert sum(len(line.split()) - 3 for line in lines) == 500


@pytest.fixture(scope="module")
def retired_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = render("tiny", tmp_path_factory.mktemp("retire") / "run", RETIRE)
    run(out, progress=False, controller=controller_for(out))
    return out


@pytest.mark.liggghts
def test_a_retiring_run_retires_several_times_and_balances_its_mass(retired_run: Path) -> None:
    record = read_run_record(retired_run)
    retirements = [c for c in record["control"] if c["retired"] > 0]
    assert len(retirements) >= 2
    retired = read_retired(retired_run)
    assert retired.size == sum(c["retired"] for c in record["control"])
    assert np.unique(retired.ids).size == retired.size  # nobody is retired twice
    # every particle fed is either still simulated or retired, exactly
    assert record["particles"] + retired.size == record["inserted_particles"]
    last = next(iter(read_frames(dump_files(retired_run)[-1:])))
    assert not np.intersect1d(last["id"].astype(int), retired.ids).size
    # a retired particle was deposited before it was retired
    dt = json.loads((retired_run / "scene.json").read_text())["derived"]["dt"]
    assert np.all(retired.t_deposited <= retired.step * dt + 1e-12)


@pytest.mark.liggghts
def test_nothing_falls_into_the_space_retired_particles_left(retired_run: Path) -> None:
    """After retirement the held skin seals the retired space: at the last dump no simulated
    particle sits where a retired one was (centre closer than half a small diameter). With
    the flowing layer's bottom taken constant within each bin, the retirement level stepped
    at every bin edge and the deposit slumped into the retired space (6 % of it in the
    demo heap, 46 % in the 40 cm heap; docs/cost.md)."""
    from scipy.spatial import cKDTree

    retired = read_retired(retired_run)
    last = next(iter(read_frames(dump_files(retired_run)[-1:])))
    d_s = json.loads((retired_run / "scene.json").read_text())["scene"]["species"]["d_s"]
    tree = cKDTree(np.column_stack([last["x"], last["y"], last["z"]]))
    gone = retired.step < last.timestep  # a dump still holds the particles retired at its step
    dist, _ = tree.query(np.column_stack([retired.x, retired.y, retired.z])[gone])
    assert int(gone.sum()) > 100 and int((dist < 0.5 * d_s).sum()) == 0


@pytest.mark.liggghts
def test_the_analysis_of_a_retired_run_equals_that_of_the_same_particles_never_removed(
        retired_run: Path, tmp_path: Path) -> None:
    """Put the retired particles back, at rest where they were retired, into every later dump
    of a copy without the retirement records: the deposit table must be the same."""
    copy = tmp_path / "unretired"
    shutil.copytree(retired_run, copy, ignore=shutil.ignore_patterns("control"))
    retired = read_retired(retired_run)
    for path in dump_files(copy):
        frame = next(iter(read_frames([path])))
        back = retired.step < frame.timestep
        if not np.any(back):
            continue
        n = int(back.sum())
        ids = np.concatenate([frame["id"], retired.ids[back]]).astype(int)
        types = np.concatenate([frame["type"], retired.types[back]]).astype(int)
        cols = {c: np.concatenate([frame[c], getattr(retired, c)[back]]) for c in ("x", "y", "z")}
        cols.update({c: np.concatenate([frame[c], np.zeros(n)]) for c in ("vx", "vz")})
        with path.open("w") as fh:
            write_frame(fh, frame.timestep, ids, types, cols)
    a = analyse_run(retired_run)
    b = analyse_run(copy)
    assert a is not None and b is not None
    assert a.metrics["deposit"]["n_particles"] == b.metrics["deposit"]["n_particles"]
    pa, pb = a.profile.to_pandas(), b.profile.to_pandas()
    assert pa.equals(pb)
    np.testing.assert_equal([a.metrics["xbar_l"], a.metrics["xbar_l_se"]], [b.metrics["xbar_l"], b.metrics["xbar_l_se"]])


class _Interrupted(RetireController):
    """Stops the run (as a kill would) at its second decision."""

    calls = 0

    def decide(self, rundir: Path, step: int) -> Decision:
        type(self).calls += 1
        if type(self).calls == 2:
            raise KeyboardInterrupt
        return super().decide(rundir, step)


@pytest.mark.liggghts
def test_a_retiring_run_resumes_from_its_restart_files(retired_run: Path, tmp_path: Path) -> None:
    out = render("tiny", tmp_path / "run", RETIRE)
    derived = json.loads((out / "scene.json").read_text())["derived"]
    with pytest.raises(KeyboardInterrupt):
        run(out, progress=False, controller=_Interrupted(derived))
    assert not (out / "run.json").exists()
    resumed = run(out, progress=False, controller=controller_for(out))
    whole = read_run_record(retired_run)
    assert len(resumed["segments"]) > len(whole["segments"]) - 1
    assert [c["retired"] for c in resumed["control"]] == [c["retired"] for c in whole["control"]]
    assert resumed["particles"] == whole["particles"]


def test_runner_refuses_a_retiring_scene_without_its_controller(tmp_path: Path) -> None:
    from granmix.core.errors import SimulationError

    out = render("tiny", tmp_path / "run", RETIRE)
    with pytest.raises(SimulationError, match="retires its buried deposit"):
        run(out, progress=False)


def test_a_retiring_run_directory_that_held_its_skin_with_fix_freeze_is_refused(tmp_path: Path) -> None:
    """Written before the skin left the integrated group, its input integrates every
    particle: resumed, the held skin would fall. It is refused before anything runs."""
    from granmix.core.errors import ConfigError

    out = render("tiny", tmp_path / "run", RETIRE)
    record = json.loads((out / "scene.json").read_text())
    del record["derived"]["integrated_group"]
    (out / "scene.json").write_text(json.dumps(record))
    with pytest.raises(ConfigError, match=r"run.*no integrated_group 'free'.*granmix render"):
        controller_for(out)


def test_stop_rule_uses_the_floor_and_waits_for_a_steady_deposit() -> None:
    from granmix.measure.control import stop_rule

    rule = {"z": 2, "se": None, "se_floor": 0.01}
    assert stop_rule(0.05, 0.005, steady=True, rule=rule)[0] == "rising"
    assert stop_rule(0.03, 0.005, steady=True, rule=rule)[0] == "continue"  # 0.03 - 2 * 0.0112 < 0.015
    assert stop_rule(0.03, 0.005, steady=True, rule={**rule, "se_floor": 0.0})[0] == "rising"
    # with a floor of 0.01 at z = 2 the mixed band can never be claimed: 2 * 0.01 > 0.015
    assert stop_rule(0.0, 0.0, steady=True, rule=rule)[0] == "continue"
    assert stop_rule(0.0, 0.002, steady=True, rule={**rule, "se_floor": 0.005})[0] == "mixed"
    assert stop_rule(0.5, 0.001, steady=False, rule=rule)[0] == "continue"
    # the se target is met by the uncertainty the rule uses, floor included
    assert stop_rule(0.0, 0.004, steady=True, rule={**rule, "se": 0.005})[0] == "continue"
    assert stop_rule(0.0, 0.004, steady=True, rule={**rule, "se": 0.005, "se_floor": 0.0})[0].startswith("se reached")
    assert stop_rule(None, None, steady=True, rule=rule)[0] == "continue"


@pytest.mark.liggghts
def test_a_run_stops_itself_once_its_class_is_decided(tmp_path: Path) -> None:
    stop = {"check_interval": 0.2, "z": 1, "se_floor": 0.0, "confirm": 1}
    out = render("tiny", tmp_path / "run", {"run": {"duration": 1.6, "stop_when": stop}})
    record = run(out, progress=False, controller=controller_for(out))
    assert record["status"] == "stopped" and record["steps"] < 64000
    last = record["control"][-1]
    assert record["stopped"]["reason"].startswith(f"class decided: {last['class']}")
    assert abs(last["offset"]) - stop["z"] * last["se_used"] > 0.015
    assert all(c["class"] == "continue" for c in record["control"][:-1])
    metrics = analyse_run(out)
    assert metrics is not None and metrics.metrics["frames"]["n"] == record["steps"] // 4000 + 1


def test_a_scene_with_both_controls_gets_both(tmp_path: Path) -> None:
    from granmix.measure.control import Controllers

    out = render("tiny", tmp_path / "run", {"run": {"duration": 1.2, "retire": {"interval": 0.2},
                                                    "stop_when": {"check_interval": 0.4}}})
    ctl = controller_for(out)
    assert isinstance(ctl, Controllers) and ctl.next_end(0, 48000) == 8000 and ctl.next_end(8000, 48000) == 16000


@pytest.mark.liggghts
def test_the_held_skin_stays_put_through_segments_that_only_check_the_stop(tmp_path: Path) -> None:
    """Segments end at the stop checks (every 0.2 s) and retire every 0.4 s: a segment that
    starts without a retirement gets no command, and its held particles still never move
    (the integrated group comes back with the restart file)."""
    stop = {"check_interval": 0.2, "z": 10, "se_floor": 0.1, "confirm": 3}  # never decides
    out = render("tiny", tmp_path / "run", {"run": {"duration": 1.2, "stop_when": stop,
                                                    "retire": {"interval": 0.4, "depth": 3, "skin": 1}}})
    run(out, progress=False, controller=controller_for(out))
    record = read_run_record(out)
    steps = [c["step"] for c in record["control"]]
    held_at = {c["step"]: c for c in record["control"] if c.get("held", 0) > 0}
    assert len(steps) >= 5 and len(held_at) >= 2 and set(steps) - set(held_at)  # stop-check-only segments ran
    frames = {f.timestep: f for f in read_frames(dump_files(out))}
    last = frames[max(frames)]
    where = {int(i): (x, z) for i, x, z in zip(last["id"], last["x"], last["z"])}
    checked = 0
    for step in held_at:
        held = np.concatenate([np.arange(int(a), int(b) + 1) if ":" in tok else [int(tok)]
                               for line in (out / "control" / f"commands.{step}.liggghts").read_text().splitlines()
                               if line.startswith("group           held id")
                               for tok in line.split()[3:] for a, b in [(tok.split(":") + [tok])[:2]]])
        then = {int(i): (x, z) for i, x, z in zip(frames[step]["id"], frames[step]["x"], frames[step]["z"])}
        for i in held:
            if i in where:  # not retired since
                assert where[i] == pytest.approx(then[i], abs=1e-12)
                checked += 1
    assert checked > 50


def test_a_run_in_segments_resumes_only_from_segment_restarts(tmp_path: Path) -> None:
    from granmix.runs.runner import newest_complete_restart

    (tmp_path / "restart").mkdir()
    for name in ("segment.8000.bin", "restart.12000.bin"):
        (tmp_path / "restart" / name).write_bytes(b"x")
    (tmp_path / "log.liggghts").write_text("granmix segment end 8000\n  12000 100 0.1 1.0\n")
    assert newest_complete_restart(tmp_path)[0] == 12000
    assert newest_complete_restart(tmp_path, segments_only=True)[0] == 8000


class _Fixed:
    """A stand-in controller: acts every ``every`` steps, stopping or including as told."""

    def __init__(self, every: int, *, stop: bool = False, include: str | None = None) -> None:
        self.every, self.stop, self.include, self.calls = every, stop, include, 0

    def next_end(self, start: int, steps_total: int) -> int:
        return min(steps_total, (start // self.every + 1) * self.every)

    def decide(self, rundir: Path, step: int) -> Decision:
        self.calls += 1
        return Decision(step=step, stop=self.stop, include=self.include, reason="fixed")


def test_a_stop_wins_and_nothing_else_acts_at_that_step(tmp_path: Path) -> None:
    from granmix.measure.control import Controllers, StopController

    class _Stop(_Fixed, StopController):  # counted as a stopping part
        pass

    retire = _Fixed(10, include="control/commands.10.liggghts")
    stop = _Stop.__new__(_Stop)
    _Fixed.__init__(stop, 10, stop=True)
    both = Controllers([retire, stop])
    decision = both.decide(tmp_path, 10)
    assert decision.stop and decision.include is None and retire.calls == 0


@pytest.mark.liggghts
@pytest.mark.parametrize("held", ["small", "large"])
def test_a_held_particle_stays_put_and_keeps_its_pairs_contact_constants(
        liggghts_exe: str, tmp_path: Path, held: str) -> None:
    """A free particle bouncing off a held one is a mass on the pair's spring and dashpot
    against a fixed point: the rebound is the closed-form ``e = exp(-pi zeta / sqrt(1 -
    zeta^2))`` with ``zeta = gamma_n m_eff / (2 sqrt(k_n m))``, ``m_eff`` the pair's and
    ``m`` the free particle's mass. ``fix freeze`` would have put ``m`` for ``m_eff``: a
    large particle on a frozen small one is then overdamped and does not bounce at all."""
    import math
    import subprocess

    from granmix.measure.control import _commands
    from granmix.scenes.heap import INTEGRATED_GROUP, derive
    from granmix.scenes.layering import load_scene

    scene = load_scene("paper", {"species": {"R_d": 2.5}, "feed": {"c_l": 0.5}})
    d = derive(scene)
    kinds = {s["species"]: s for s in d["species"]}
    fixed, moving = kinds[held], kinds["small" if held == "large" else "large"]
    mass = {k: s["density"] * math.pi * s["diameter"] ** 3 / 6 for k, s in kinds.items()}
    contact = d["contacts"][fixed["type"] - 1][moving["type"] - 1]
    m_eff = mass["small"] * mass["large"] / (mass["small"] + mass["large"])
    m = mass["small" if held == "large" else "large"]
    zeta = contact["gamma_n"] * m_eff / (2 * math.sqrt(contact["k_n"] * m))
    expected = math.exp(-math.pi * zeta / math.sqrt(1 - zeta * zeta))
    t_c = math.pi / math.sqrt(contact["k_n"] / m * (1 - zeta * zeta))
    gap, speed = 0.05 * moving["diameter"], 0.1
    x1 = 0.5 * (fixed["diameter"] + moving["diameter"]) + gap
    dt = t_c / 400
    steps = int((gap / speed + 3 * t_c) / dt)
    rows = [" ".join(f"{c[k]:.10g}" for row in d["contacts"] for c in row) for k in ("k_n", "k_t", "gamma_n", "gamma_t")]
    lines = ["atom_style granular", "atom_modify map array", "boundary f f f", "newton off", "communicate single vel yes",
             "units si", "region domain block -0.02 0.03 -0.01 0.01 -0.01 0.01 units box", f"create_box {d['n_types']} domain",
             "neighbor 0.001 bin", "neigh_modify delay 0",
             *(f"fix m_{n} all property/global {n} peratomtypepair {d['n_types']} {r}"
               for n, r in zip(("kn", "kt", "gamman", "gammat"), rows)),
             f"fix m_mu all property/global coefficientFriction peratomtypepair {d['n_types']} "
             + " ".join("0.5" for _ in range(d["n_types"] ** 2)),
             "pair_style gran model hooke/stiffness tangential history", "pair_coeff * *", f"timestep {dt:.10g}",
             f"create_atoms {fixed['type']} single 0.0 0.0 0.0 units box",
             f"create_atoms {moving['type']} single {x1:.10g} 0.0 0.0 units box",
             f"group {INTEGRATED_GROUP} type 1 2", f"fix integr {INTEGRATED_GROUP} nve/sphere",
             f"set atom 1 diameter {fixed['diameter']:.10g} density {fixed['density']:.10g}",
             f"set atom 2 diameter {moving['diameter']:.10g} density {moving['density']:.10g} vx {-speed}",
             "run 0 post no", *_commands(retire_ids=np.array([], int), hold_ids=np.array([1])),
             "variable x1 equal x[1]", "variable v2 equal vx[2]",
             "thermo_style custom step v_x1 v_v2", "thermo_modify format float %.12g", f"thermo {steps}",
             f"run {steps}"]
    (tmp_path / "in.hold").write_text("\n".join(lines) + "\n")
    out = subprocess.run([liggghts_exe, "-in", "in.hold", "-log", "none"], cwd=tmp_path, capture_output=True,
                         text=True, check=True).stdout
    last = [ln.split() for ln in out.splitlines() if ln.split()[:1] == [str(steps)]][-1]
    assert float(last[1]) == 0.0  # the held particle never moved
    assert float(last[2]) / speed == pytest.approx(expected, rel=0.02)
