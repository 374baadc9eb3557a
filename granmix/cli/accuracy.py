"""``granmix accuracy``: the error-against-run-time study (docs/accuracy.md).

    granmix accuracy plan STUDY.yaml              # the runs, with their axes and cost estimate
    granmix accuracy render STUDY.yaml RUN        # write one run directory
    granmix accuracy simulate STUDY.yaml RUN      # render if needed, run LIGGGHTS, record CPU time
    granmix accuracy measure STUDY.yaml RUN       # analyse the run (and each end time)
    granmix accuracy run STUDY.yaml [RUN ...]     # simulate + measure, one run after the other
    granmix accuracy report STUDY.yaml [-o DIR]   # table, figures, chosen defaults

Every subcommand takes ``-w/--workdir DIR`` (default ``results``): the run directories are
``DIR/<study>/runs/<id>``. ``--root`` is its former name, kept as a deprecated alias.
The workflow target ``snakemake accuracy`` calls the same subcommands, one job per run.
"""

from __future__ import annotations

import argparse
from typing import Any

from granmix.cli.common import add_liggghts_option, add_workdir_option, liggghts_executable

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add the ``accuracy`` command group to the top-level parser's subparsers."""
    p = subparsers.add_parser(
        "accuracy",
        help="error against run time: offset and uncertainty vs duration, time step and heap size",
        description="The cost-accuracy study: runs of a few points along three axes, their table, "
                    "figures and the cheapest settings that resolve the mixed band (docs/accuracy.md).",
    )
    sub = p.add_subparsers(dest="action", required=True, metavar="ACTION")

    def add(name: str, help_text: str, runs: str | None) -> argparse.ArgumentParser:
        q = sub.add_parser(name, help=help_text, description=help_text)
        q.add_argument("study", metavar="STUDY.yaml", help="a study file (workflow/schemas/accuracy.schema.yaml)")
        if runs == "one":
            q.add_argument("run_id", metavar="RUN", help="a run id (see `granmix accuracy plan`)")
        elif runs == "many":
            q.add_argument("run_ids", metavar="RUN", nargs="*", help="run ids (default: every run)")
        add_workdir_option(q, default="results", old="--root",
                           help_text="directory the study's run directories are written under, as DIR/<study>/runs/<id>")
        return q

    add("plan", "list the study's runs, the axes each belongs to and an estimate of their cost", None)
    add("render", "write one run directory", "one")
    for name, text in (("simulate", "render if needed and run LIGGGHTS; write cost.json with the CPU time"),
                       ("run", "simulate and measure runs one after the other")):
        q = add(name, text, "one" if name == "simulate" else "many")
        q.add_argument("--ranks", type=int, default=None, help="MPI ranks (default: the study's)")
        q.add_argument("--mpi", default=None, metavar="LAUNCHER", help="MPI launcher (default: the study file's mpi)")
        add_liggghts_option(q)
    m = add("measure", "analyse a finished run (and, for a reference run, each end time); write accuracy.json", "one")
    m.add_argument("--allow-unfinished", action="store_true",
                   help="measure a run stopped before its end as far as its dumps go (the record says so)")
    r = add("report", "write the table, one figure per axis and the chosen defaults; print the table", None)
    r.add_argument("-o", "--output", default=None, metavar="DIR", help="output directory (default WORKDIR/<study>)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``granmix accuracy``; returns the exit code."""
    from granmix.studies.accuracy.study import load_study

    study = load_study(args.study)
    if args.action == "plan":
        from granmix.scenes.cost import estimate_cost

        print(f"study {study.name}: {len(study.runs)} runs, reference N = {study.reference_steps}")
        for r in study.runs:
            c = estimate_cost(r.scene, study.run_ranks(r.id))
            flag = "  study only (N below the validation limit)" if r.study_only else ""
            if r.stop_time is not None:
                flag += f"  stops at {r.stop_time:g} s (compared there)"
            print(f"{r.id}  point {r.point}  heap {r.heap}  axes {','.join(r.axes)}  "
                  f"~{c.particles} particles, {c.steps} steps{flag}")
        return 0
    from granmix.studies.accuracy.measure import measure_run
    from granmix.studies.accuracy.runs import simulate, write_run_dir

    if args.action == "render":
        out = write_run_dir(study.run(args.run_id), study.run_dir(args.run_id, args.workdir))
        print(out)
        return 0
    if args.action == "simulate":
        info = simulate(study, args.run_id, root=args.workdir, ranks=args.ranks, mpi=args.mpi,
                        liggghts=liggghts_executable(args.liggghts))
        print(f"{args.run_id}: {info['simulated_time_s']:g} s simulated in {info['wall_time_s']:.0f} s "
              f"on {info['ranks']} rank(s), {info['particles']} particles")
        return 0
    if args.action == "measure":
        rec = measure_run(study, args.run_id, root=args.workdir, allow_unfinished=args.allow_unfinished)
        _print_record(rec)
        return 0
    if args.action == "run":
        ids = args.run_ids or [r.id for r in study.runs]
        for rid in ids:
            simulate(study, rid, root=args.workdir, ranks=args.ranks, mpi=args.mpi,
                     liggghts=liggghts_executable(args.liggghts))
            _print_record(measure_run(study, rid, root=args.workdir))
        return 0
    from granmix.studies.accuracy.report import report

    summary = report(study, root=args.workdir, outdir=args.output)
    print(summary["markdown"])
    print()
    _print_defaults(summary)
    return 0


def _print_record(rec: dict[str, Any]) -> None:
    w = rec["run"]
    se = w["uncertainty"]
    print(f"{w['run']}: offset {w['offset']:+.4f} +- {se:.4f} ({w['class']}), wall {w['wall_s']:.0f} s")
    for r in rec["duration"]:
        if r.get("offset") is None:
            print(f"  to {r['duration_s']:g} s: {r.get('error', 'undetermined')}")
        else:
            print(f"  to {r['duration_s']:g} s: offset {r['offset']:+.4f} +- {r['uncertainty']:.4f} "
                  f"(deposit from {r['t_start_s']:g} s{'' if r['steady'] else ', no steady window'})")


def _print_defaults(summary: dict[str, Any]) -> None:
    band, k = summary["band"], summary["sigmas"]
    print(f"Chosen settings (cheapest with |offset - reference| + {k:g} se <= {band:g} at every point):")
    for axis, d in summary["defaults"].items():
        if d.get("setting") is None:
            print(f"  {axis}: none measured resolves the band -- {d['reason']}")
            continue
        extra = ""
        if axis == "timestep":
            extra = f" (validation limit N >= {d['validation_limit']}: default N = {d['default']})"
        cpu = f", CPU {d['cpu_s']:.0f} s" if d.get("cpu_s") is not None else ""
        note = f" -- provisional: {d['reason']}" if d.get("provisional") else ""
        print(f"  {axis}: {d['setting']}{extra}; wall {d['wall_s']:.0f} s{cpu} per run{note}")
    for b in summary["scaling_bias"]:
        print(f"Scaling bias at {b['point']}: offset({b['small']}) - offset({b['large']}) = "
              f"{b['bias']:+.4f} +- {b['bias_se']:.4f} ({b['offset_small']:+.4f} vs {b['offset_large']:+.4f}; "
              f"classes {b['classes'][0]} / {b['classes'][1]})")
    for n in summary.get("duration_needed", []):
        cpu = f", about {n['cpu_needed_s']:.0f} CPU s per run" if n["cpu_needed_s"] is not None else ""
        print(f"Duration for {k:g} se <= {band:g} at {n['point']}: about {n['duration_needed_s']:.1f} s "
              f"(se = {n['a']:.4f} / sqrt(T - {n['t_start_s']:g} s){cpu})")
    for b in summary.get("beds_not_at_rest", []):
        print(f"Bed not at rest in {b['run']}: the lower half of the heap moves at {b['bed_speed_m_s']:.3g} m/s "
              f"(median; flowing threshold {b['threshold_m_s']:.3g} m/s), {b['deposited_particles']} of "
              f"{b['particles']} particles deposited")
    if summary["runs_missing"]:
        print(f"Runs not measured: {', '.join(summary['runs_missing'])}")
