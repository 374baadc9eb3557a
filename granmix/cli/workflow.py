"""``granmix cases``, ``granmix case``, ``granmix summarize`` and ``granmix figure``.

The commands the workflow's rules call (``workflow/rules/*.smk``); each is usable by
hand on the same files (docs/workflow.md).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from granmix.core.errors import ConfigError


def register(subparsers: Any) -> None:
    """Add ``cases``, ``case``, ``summarize`` and ``figure``."""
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
    p.set_defaults(func=_cases)

    p = subparsers.add_parser(
        "case",
        help="write a case directory: case.json and the rendered LIGGGHTS run directory",
        description="Resolve a scene, write DIR/case.json (id and resolved scene) and render the run directory "
                    "into DIR. SCENE is a preset, a scene YAML file or the scene as a JSON mapping.",
    )
    p.add_argument("scene", metavar="SCENE", help="preset (paper, demo, tiny), scene YAML file, or JSON text '{...}'")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="case directory to write")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="override a field, e.g. species.R_rho=2")
    p.add_argument("--id", dest="expect_id", metavar="ID", help="refuse unless the resolved scene has this case id")
    p.add_argument("--scene-type", default="heap", choices=("heap", "chute"),
                   help="scene type of SCENE (default heap; a grid's scene_type)")
    p.set_defaults(func=_case)

    p = subparsers.add_parser(
        "summarize",
        help="one row per case: parameters, xbar_l, offset, uncertainty, class, times, particle count",
        description="Join the case.json, run.json and metrics.json of case directories into a CSV table.",
    )
    p.add_argument("case_dirs", nargs="+", metavar="CASE_DIR")
    p.add_argument("-o", "--output", required=True, metavar="CSV")
    p.set_defaults(func=_summarize)

    p = subparsers.add_parser("figure", help="workflow figures from case directories (PNG or PDF by suffix)")
    figs = p.add_subparsers(dest="figure", required=True, metavar="FIGURE")

    f = figs.add_parser("offset-map", help="measured xbar_l - 0.5 in the (R_rho, R_d) plane with the model curve")
    f.add_argument("case_dirs", nargs="+", metavar="CASE_DIR", help="analysed case directories of one feed")
    _coefficients(f)
    f.add_argument("--title", help="axes title")
    _outputs(f)
    f.set_defaults(func=_offset_map)

    f = figs.add_parser("profiles", help="deposited c_l,p against x/L, one line per case, centroid marked")
    f.add_argument("case_dirs", nargs="+", metavar="CASE_DIR")
    f.add_argument("--title", help="axes title")
    _outputs(f)
    f.set_defaults(func=_profiles)

    f = figs.add_parser("equilibrium-map", help="iso-c_l,eq curves of the model in the (R_rho, R_d) plane")
    _coefficients(f)
    f.add_argument("--R-rho-range", nargs=2, type=float, metavar=("MIN", "MAX"), help="R_rho axis")
    f.add_argument("--R-d-range", nargs=2, type=float, metavar=("MIN", "MAX"), help="R_d axis")
    _outputs(f)
    f.set_defaults(func=_equilibrium_map)

    f = figs.add_parser("snapshot", help="the heap seen through the gap, rendered off-screen (large purple, small grey)")
    f.add_argument("run_dir", metavar="RUN_DIR")
    f.add_argument("--dump", help="draw this dump file instead of the newest")
    f.add_argument("--pixels", type=int, default=1600, help="longest side of the rendering (default 1600)")
    _outputs(f)
    f.set_defaults(func=_snapshot)


def _coefficients(p: argparse.ArgumentParser) -> None:
    p.add_argument("--coefficients", metavar="FILE",
                   help="coefficient set whose model curve is drawn; without one the legend says none is configured")


def _outputs(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", action="append", required=True, metavar="FILE",
                   help="figure file, .png or .pdf (repeat for both)")


def _save(ax: Any, outputs: list[str]) -> int:
    from granmix.figures.plots import save_figure

    for out in outputs:
        print(f"wrote {save_figure(ax, out)}")
    return 0


def _agg() -> None:
    import matplotlib

    matplotlib.use("Agg")


def _load_coefficients(path: str | None) -> Any:
    if not path:
        return None
    from granmix.model.coefficients import load_coefficients

    return load_coefficients(path)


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
    if args.retire is not None and not args.plan:
        raise ConfigError("--retire INTERVAL DEPTH only changes what --plan prints; give --plan too")
    if args.plan:
        return _plan(grid, series, args.retire)
    for s in series:
        feed = s.feed()
        print(f"series {s.name}: {len(s.cases)} cases" + (f", feed c_l = {feed:g}" if feed is not None else ""))
        for c in s.cases:
            mark = "  snapshot" if c.id in s.snapshots else ""
            print(f"  {c.id}  {c.label()}  {grid.case_dir(c.id)}{mark}")
    return 0


def _plan(grid: Any, series: list[Any], retire: list[float] | None) -> int:
    """Core-hours of the grid's cases (each case once): as configured, plain, and retiring."""
    from granmix.core.schema import deep_merge
    from granmix.scenes.cost import estimate_cost

    def hours(scene: dict[str, Any]) -> float:
        return estimate_cost(scene, 1, scene_type=grid.scene_type).core_seconds / 3600.0

    def variants(scene: dict[str, Any]) -> dict[str, float]:
        run = {k: v for k, v in scene["run"].items() if k not in ("retire", "stop_when")}
        out = {"as configured": hours(scene), "plain": hours({**scene, "run": run})}
        if retire is not None:
            out["retiring"] = hours(deep_merge({**scene, "run": run},
                                               {"run": {"retire": {"interval": retire[0], "depth": retire[1]}}}))
        return out

    seen: set[str] = set()
    totals: dict[str, float] = {}
    for s in series:
        sums: dict[str, float] = {}
        for c in s.cases:
            if c.id in seen:
                continue
            seen.add(c.id)
            for k, v in variants(c.scene).items():
                sums[k] = sums.get(k, 0.0) + v
        for k, v in sums.items():
            totals[k] = totals.get(k, 0.0) + v
        print(f"series {s.name}: " + ", ".join(f"{k} {v:.1f} core-h" for k, v in sums.items()))
    print(f"all {len(seen)} cases: " + ", ".join(f"{k} {v:.1f} core-h" for k, v in totals.items())
          + " (5e6 particle-steps per core-second, granmix.scenes.cost; a self-stopping case costs at most this)")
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


def _summarize(args: argparse.Namespace) -> int:
    from granmix.grids.summary import write_summary

    table = write_summary(args.case_dirs, args.output)
    counts = table["class"].value_counts().to_dict()
    print(f"wrote {args.output}: {len(table)} cases ({', '.join(f'{v} {k}' for k, v in sorted(counts.items()))})")
    return 0


def _offset_map(args: argparse.Namespace) -> int:
    _agg()
    from granmix.figures import plots
    from granmix.grids.summary import collect

    table = collect(args.case_dirs)
    feeds = sorted(set(float(c) for c in table["c_l"]))
    if len(feeds) != 1:
        raise ConfigError(f"granmix figure offset-map: the cases have several feeds c_l = {feeds}; an offset map shows one feed")
    c_feed = feeds[0]
    cs = _load_coefficients(args.coefficients)
    title = args.title or f"DEM offset, feed $c_l = {c_feed:g}$ ({len(table)} cases)"
    ax = plots.offset_map(table["R_rho"].to_numpy(float), table["R_d"].to_numpy(float), table["offset"].to_numpy(float),
                          classes=table["class"].to_numpy(), coefficients=cs, c_feed=c_feed, title=title)
    return _save(ax, args.output)


def _profiles(args: argparse.Namespace) -> int:
    _agg()
    import pandas as pd

    from granmix.figures import plots
    from granmix.grids.cases import read_case

    tables = {}
    for d in args.case_dirs:
        case = read_case(d)
        p = case["params"]
        label = rf"$R_d$ {p['species.R_d']:g}, $R_\rho$ {p['species.R_rho']:g}"
        path = Path(d) / "profile.csv"
        try:
            tables[label] = pd.read_csv(path)
        except FileNotFoundError as err:
            raise ConfigError(f"{path}: no such file; run `granmix analyse {d}` first") from err
    feeds = sorted({read_case(d)["params"]["feed.c_l"] for d in args.case_dirs})
    title = args.title or ("deposit profiles, feed $c_l = " + ", ".join(f"{f:g}" for f in feeds) + "$")
    ax = plots.concentration_profiles(tables, title=title)
    return _save(ax, args.output)


def _equilibrium_map(args: argparse.Namespace) -> int:
    _agg()
    from granmix.figures import plots

    cs = _load_coefficients(args.coefficients)
    rr = tuple(args.R_rho_range) if args.R_rho_range else None
    rd = tuple(args.R_d_range) if args.R_d_range else None
    if cs is not None:
        ax = plots.equilibrium_map(cs, R_rho_range=rr, R_d_range=rd)
    else:
        ax = _no_coefficients_map(rr or (0.1, 10.0), rd or (1.0, 3.0))
    return _save(ax, args.output)


def _no_coefficients_map(rr: tuple[float, float], rd: tuple[float, float]) -> Any:
    """The equilibrium-map axes without a coefficient set: empty, and saying why."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    _, ax = plt.subplots(figsize=(6.0, 4.6), layout="constrained")
    ax.set_xscale("log")
    ax.set_xlim(*rr)
    ax.set_ylim(*rd)
    ax.set_xlabel(r"density ratio $R_\rho = \rho_l/\rho_s$")
    ax.set_ylabel(r"size ratio $R_d = d_l/d_s$")
    ax.set_title(r"equilibrium concentration $c_{l,eq}$", fontsize=10)
    ax.text(0.5, 0.5, "no coefficient set configured:\nset `coefficients:` in the grid file to draw the map",
            transform=ax.transAxes, ha="center", va="center", fontsize=9, color="0.3")
    ax.legend(handles=[Line2D([], [], color="none", label="no coefficient set configured")], fontsize=8, loc="upper right")
    return ax


def _snapshot(args: argparse.Namespace) -> int:
    _agg()
    from granmix.figures.snapshots import snapshot_figure

    ax = snapshot_figure(args.run_dir, dump=args.dump, pixels=args.pixels)
    return _save(ax, args.output)
