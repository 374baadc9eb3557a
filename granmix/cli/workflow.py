"""``granmix cases``, ``granmix case`` and ``granmix summarise``.

The commands the workflow's rules call (``workflow/rules/*.smk``) besides ``run``,
``analyse`` and ``figure``; each is usable by hand on the same files (docs/workflow.md).
A case's directory is its run directory (``RUN_DIR``) with ``case.json`` beside the
engine's files. ``summarize`` is the former spelling of ``summarise``, kept as a
deprecated alias.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from granmix.core.errors import ConfigError


def register(subparsers: Any) -> None:
    """Add ``cases``, ``case`` and ``summarise`` (alias ``summarize``, deprecated)."""
    p = subparsers.add_parser(
        "cases",
        help="check a grid file and list its cases with their ids",
        description="Load a parameter grid (workflow/schemas/grid.schema.yaml), resolve every case's scene and "
                    "list the cases. Fails, naming the file and the field, on the first problem.",
    )
    p.add_argument("grid", metavar="GRID.yaml", help="a grid file, e.g. workflow/config/demo.yaml")
    p.add_argument("--ids", action="store_true", help="print only the case ids, one a line")
    p.add_argument("--series", help="only the cases of this series")
    p.add_argument("--plan", action="store_true",
                   help="print the expected core-hours per series and in all, as configured and as plain heaps "
                        "(no retirement); a self-stopping run costs at most its run.duration")
    p.add_argument("--retire", nargs=2, type=float, metavar=("INTERVAL", "DEPTH"),
                   help="with --plan: also the cost if every case retired its buried deposit (run.retire)")
    p.add_argument("--stop", action="store_true",
                   help="with --plan: also the cost if every case stopped itself (run.stop_when with its defaults), "
                        "each at the time the grid's coefficient set's predicted offset would be decided")
    p.set_defaults(func=_cases)

    p = subparsers.add_parser(
        "case",
        help="write a case's run directory: case.json and the rendered LIGGGHTS input",
        description="Resolve a scene, write RUN_DIR/case.json (id and resolved scene) and render the run directory "
                    "into RUN_DIR. SCENE is a preset, a scene YAML file or the scene as a JSON mapping.",
    )
    p.add_argument("scene", metavar="SCENE", help="preset (paper, demo, tiny), scene YAML file, or JSON text '{...}'")
    p.add_argument("-o", "--output", required=True, metavar="RUN_DIR",
                   help="run directory to write, with case.json (docs/run-directory.md)")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="override a field, e.g. species.R_rho=2")
    p.add_argument("--id", dest="expect_id", metavar="ID", help="refuse unless the resolved scene has this case id")
    p.add_argument("--scene-type", default="heap", choices=("heap", "chute"),
                   help="scene type of SCENE (default heap; a grid's scene_type)")
    p.set_defaults(func=_case)

    p = subparsers.add_parser(
        "summarise", aliases=["summarize"],
        help="one row per case: parameters, xbar_l, offset, uncertainty, class, times, particle count "
             "(`summarize` is a deprecated alias)",
        description="Join the case.json, run.json and metrics.json of run directories into a CSV table.",
    )
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR",
                   help="analysed run directories, written by `granmix case` (with case.json)")
    p.add_argument("-o", "--output", required=True, metavar="CSV", help="table to write")
    p.set_defaults(func=_summarise)


# ----------------------------------------------------------------------------- commands


def _cases(args: argparse.Namespace) -> int:
    from granmix.grids.cases import load_grid

    grid = load_grid(args.grid)
    series = [grid.series_named(args.series)] if args.series else list(grid.series)
    if args.ids:
        seen: set[str] = set()
        for s in series:
            for c in s.cases:
                if c.id not in seen:
                    seen.add(c.id)
                    print(c.id)
        return 0
    print(f"grid {grid.name} ({grid.source}): scene {grid.scene}, {len(grid.cases)} cases, "
          f"{grid.ranks} rank(s) each, launcher {grid.mpi!r}, coefficients {grid.coefficients or 'none'}")
    if (args.retire is not None or args.stop) and not args.plan:
        raise ConfigError("--retire INTERVAL DEPTH and --stop only change what --plan prints; give --plan too")
    if args.plan:
        return _plan(grid, series, args.retire, args.stop)
    for s in series:
        feed = s.feed()
        print(f"series {s.name}: {len(s.cases)} cases" + (f", feed c_l = {feed:g}" if feed is not None else ""))
        for c in s.cases:
            mark = "  snapshot" if c.id in s.snapshots else ""
            print(f"  {c.id}  {c.label()}  {grid.case_dir(c.id)}{mark}")
    return 0


def _plan(grid: Any, series: list[Any], retire: list[float] | None, stop: bool) -> int:
    """Core-hours of the grid's cases (each case once): as configured, plain, retiring, stopping."""
    from granmix.core.schema import optional_block
    from granmix.grids.plan import plan_grid
    from granmix.scenes.cost import THROUGHPUT_ANCHORS

    rule = None
    if stop:
        if not grid.coefficients:
            raise ConfigError(f"{grid.source}: --stop needs the grid's coefficients (a predicted offset per case)")
        rule = optional_block("scene", "run.stop_when", {"run": {"stop_when": {}}})
    rows, totals = plan_grid(grid, series, retire=retire, stop_rule=rule)
    for name, sums in rows:
        print(f"series {name}: " + ", ".join(f"{k} {v:.1f} core-h" for k, v in sums.items()))
    (n0, r0), (n1, r1) = THROUGHPUT_ANCHORS
    print(f"all {len({c.id for s in series for c in s.cases})} cases: "
          + ", ".join(f"{k} {v:.1f} core-h" for k, v in totals.items())
          + f" ({r0:.2g} particle-steps per core-second up to {n0:.0f} particles held, {r1:.2g} from {n1:.0f},"
            " granmix.scenes.cost; a self-stopping case costs at most its duration"
          + ("; stopping times from the model's offsets, granmix.grids.plan" if stop else "") + ")")
    return 0


def _case(args: argparse.Namespace) -> int:
    import json

    from granmix.grids.cases import read_case, write_case
    from granmix.cli.scene import _parse_set

    scene: Any = args.scene
    if scene.lstrip().startswith("{"):
        try:
            scene = json.loads(scene)
        except json.JSONDecodeError as err:
            raise ConfigError(f"SCENE: not valid JSON ({err})") from err
    out = write_case(scene, args.output, overrides=_parse_set(args.set), expect_id=args.expect_id,
                     scene_type=args.scene_type)
    print(f"case {read_case(out)['id']}: {out}")
    return 0


def _summarise(args: argparse.Namespace) -> int:
    from granmix.grids.summary import write_summary

    table = write_summary(args.run_dirs, args.output)
    counts = table["class"].value_counts().to_dict()
    print(f"wrote {args.output}: {len(table)} cases ({', '.join(f'{v} {k}' for k, v in sorted(counts.items()))})")
    return 0
