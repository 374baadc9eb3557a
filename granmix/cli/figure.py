"""``granmix figure``: every figure granmix draws, from the model or from analysed runs.

    granmix figure equilibrium-map [--coefficients NAME|FILE|none] -o map.png
    granmix figure offset-map RUN_DIR... -o map.png       # measured, with the model curve
    granmix figure offset-map --points points.csv -o map.png
    granmix figure offset-map --c-l 0.3 --scene demo -o map.png   # predicted by the continuum model
    granmix figure profiles RUN_DIR... -o profiles.png
    granmix figure snapshot RUN_DIR -o snapshot.png

PNG or PDF by the file's suffix; ``-o`` may be repeated to write both. ``granmix plot``
is the former name of this command group, kept as a deprecated alias. The figures need
the plots extra (``pip install 'granmix[plots]'``), the snapshot also the render extra.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from granmix.cli.common import add_coefficients_option, load_coefficients_option, require, use_agg
from granmix.core.errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add the ``figure`` command group (alias ``plot``, deprecated)."""
    from granmix.cli.model import geometry_options

    p = subparsers.add_parser(
        "figure", aliases=["plot"],
        help="figures: equilibrium map, offset map (measured or predicted), profiles, snapshot "
             "(`plot` is a deprecated alias)",
        description="Draw a figure as PNG or PDF (by the file's suffix; repeat -o for both). "
                    "Needs the plots extra: pip install 'granmix[plots]'.",
    )
    figs = p.add_subparsers(dest="figure", required=True, metavar="FIGURE")

    f = figs.add_parser("equilibrium-map", help="iso-c_l,eq curves of the model in the (R_rho, R_d) plane",
                        description="Iso-c_l,eq curves of the segregation model in the (R_rho, R_d) plane; "
                                    "the region outside the set's calibration is marked.")
    add_coefficients_option(f, figure=True)
    _plane_options(f)
    f.add_argument("--dem-crossings", metavar="CROSSINGS_CSV", default=None,
                   help="mark the DEM's crossings from rising to sinking (crossings.csv of `granmix validate`) "
                        "with their 2-se intervals; where the model predicts the DEM, each lies on the "
                        "c_l,eq curve of its feed")
    _outputs(f)
    f.set_defaults(func=_equilibrium_map)

    f = figs.add_parser(
        "offset-map", help="xbar_l - 0.5 in the (R_rho, R_d) plane: measured (RUN_DIR... or --points) or predicted",
        description="The centroid offset xbar_l - 0.5 in the (R_rho, R_d) plane with the model's c_l,eq = c_l "
                    "curve: measured, from analysed run directories of one feed (RUN_DIR...) or a CSV of points "
                    "(--points); or, with neither, predicted by the continuum heap model on a grid of ratios.",
    )
    f.add_argument("run_dirs", nargs="*", metavar="RUN_DIR",
                   help="analysed run directories of one feed, written by `granmix case` (with case.json)")
    f.add_argument("--points", metavar="CSV",
                   help="CSV of measured points (columns R_rho, R_d, offset[, class]) instead of run directories; "
                        "one with c_l and width_m columns (points.csv of `granmix validate`) is cut to --c-l and "
                        "--width")
    f.add_argument("--width", type=float, metavar="W",
                   help="heap width of the --points to draw, m (needed where the CSV holds several)")
    add_coefficients_option(f, figure=True)
    _plane_options(f)
    f.add_argument("--c-l", type=float, help="feed concentration of a predicted map or of --points (default: the scene's)")
    f.add_argument("--n-R-rho", type=int, default=12, help="grid points along R_rho of a predicted map (default 12)")
    f.add_argument("--n-R-d", type=int, default=9, help="grid points along R_d of a predicted map (default 9)")
    geometry_options(f, scene_default="demo", what="of a predicted map")
    f.add_argument("--title", help="axes title")
    _outputs(f)
    f.set_defaults(func=_offset_map)

    f = figs.add_parser("profiles", help="deposited c_l,p against x/L, one line per run, centroid marked")
    f.add_argument("run_dirs", nargs="+", metavar="RUN_DIR",
                   help="analysed run directories, written by `granmix case` (with case.json)")
    f.add_argument("--title", help="axes title")
    _outputs(f)
    f.set_defaults(func=_profiles)

    f = figs.add_parser("snapshot", help="the heap seen through the gap, rendered off-screen (large purple, small grey)",
                        description="Render a run's dump off-screen (needs the render extra as well).")
    f.add_argument("run_dir", metavar="RUN_DIR", help="a run directory with dumps")
    f.add_argument("--dump", help="draw this dump file instead of the newest")
    f.add_argument("--pixels", type=int, default=1600, help="longest side of the rendering (default 1600)")
    _outputs(f)
    f.set_defaults(func=_snapshot)


def _plane_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--R-rho-range", nargs=2, type=float, metavar=("MIN", "MAX"),
                   help="R_rho axis (default: the coefficient set's validity range)")
    p.add_argument("--R-d-range", nargs=2, type=float, metavar=("MIN", "MAX"),
                   help="R_d axis (default: the coefficient set's validity range)")


def _outputs(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", action="append", required=True, metavar="FILE",
                   help="figure file, .png or .pdf (repeat for both)")


def _rng(v: list[float] | None) -> tuple[float, float] | None:
    return None if v is None else (float(v[0]), float(v[1]))


def _save(ax: Any, outputs: list[str], suffix: str = "") -> int:
    from granmix.figures.plots import save_figure

    for out in outputs:
        print(f"wrote {save_figure(ax, out)}{suffix}")
    return 0


# ----------------------------------------------------------------------------- equilibrium map


def _dem_crossings(path: str) -> Any:
    """The DEM crossings table of `granmix validate`, its columns checked (naming the file)."""
    from granmix.core.io import read_csv_table

    columns = ("R_d", "c_l", "width_m", "R_rho_dem", "R_rho_dem_lo", "R_rho_dem_hi")
    return read_csv_table(path, columns, what="DEM crossings table", writer="a crossings.csv of `granmix validate`")


def _equilibrium_map(args: argparse.Namespace) -> int:
    from granmix.cli.model import print_notes, with_notes

    use_agg()
    from granmix.figures import plots

    cs = load_coefficients_option(args.coefficients, figure=True)
    rr, rd = _rng(args.R_rho_range), _rng(args.R_d_range)
    dem = _dem_crossings(args.dem_crossings) if args.dem_crossings else None
    notes: list[str] = []
    if cs is None:
        ax = plots.equilibrium_map(None, R_rho_range=rr, R_d_range=rd)
    else:
        ax, notes = with_notes(lambda: plots.equilibrium_map(cs, R_rho_range=rr, R_d_range=rd, dem_crossings=dem))
    _save(ax, args.output)
    print_notes(notes)
    return 0


def _offset_map(args: argparse.Namespace) -> int:
    use_agg()
    if args.run_dirs and args.points:
        raise ConfigError("give run directories or --points, not both")
    if args.run_dirs:
        return _measured_map(args)
    if args.points:
        return _points_map(args)
    return _predicted_map(args)


def _measured_map(args: argparse.Namespace) -> int:
    from granmix.figures import plots
    from granmix.grids.summary import collect

    table = collect(args.run_dirs)
    feeds = sorted(set(float(c) for c in table["c_l"]))
    if len(feeds) != 1:
        raise ConfigError(f"the cases have several feeds c_l = {feeds}; an offset map shows one feed")
    c_feed = feeds[0]
    cs = load_coefficients_option(args.coefficients, figure=True)
    title = args.title or f"DEM offset, feed $c_l = {c_feed:g}$ ({len(table)} cases)"
    ax = plots.offset_map(table["R_rho"].to_numpy(float), table["R_d"].to_numpy(float), table["offset"].to_numpy(float),
                          classes=table["class"].to_numpy(), coefficients=cs, c_feed=c_feed, title=title)
    return _save(ax, args.output)


def _points_map(args: argparse.Namespace) -> int:
    import pandas as pd

    from granmix.figures import plots

    cs = load_coefficients_option(args.coefficients, figure=True)
    try:
        table = pd.read_csv(args.points)
    except (OSError, ValueError) as err:
        raise ConfigError(f"{args.points}: cannot read the points CSV ({err})") from err
    missing = {"R_rho", "R_d", "offset"} - set(table.columns)
    if missing:
        raise ConfigError(f"{args.points}: missing column(s) {sorted(missing)}; need R_rho, R_d, offset[, class]")
    table = _cut_points(table, args.points, {"c_l": ("--c-l", args.c_l), "width_m": ("--width", args.width)})
    c_feed = args.c_l
    default_title = f"measured offset, $c_l = {c_feed:g}$" if c_feed is not None else "measured offset"
    ax = plots.offset_map(table["R_rho"].to_numpy(), table["R_d"].to_numpy(), table["offset"].to_numpy(),
                          classes=table["class"].to_numpy() if "class" in table.columns else None,
                          coefficients=cs, c_feed=c_feed, title=args.title or default_title)
    return _save(ax, args.output)


def _cut_points(table: "pd.DataFrame", source: str, cuts: dict[str, tuple[str, float | None]]) -> "pd.DataFrame":
    """The points of one feed and one width: each column of ``cuts`` the CSV has is cut to
    its option's value, which must be given where the CSV holds several values and must
    be one of them."""
    for column, (option, value) in cuts.items():
        if column not in table.columns:
            continue
        held = sorted(set(float(v) for v in table[column]))
        if value is None:
            if len(held) > 1:
                raise ConfigError(f"{source}: the points have several {column} {held}; an offset map shows one: "
                                  f"give {option}")
            continue
        keep = np.isclose(table[column].to_numpy(float), value)
        if not keep.any():
            raise ConfigError(f"{source}: no point has {column} = {value:g}; the CSV holds {held}")
        table = table[keep]
    return table


def _predicted_map(args: argparse.Namespace) -> int:
    from granmix.cli.model import DELTA_OVER_D_L, geometry, print_notes, with_notes
    from granmix.figures import plots
    from granmix.model import continuum
    from granmix.model.design import DEFAULT_R_D_RANGE, DEFAULT_R_RHO_RANGE

    cs = load_coefficients_option(args.coefficients, figure=True)
    if cs is None:
        raise ConfigError("a predicted map needs a coefficient set (--coefficients NAME|FILE, not none); "
                          "give run directories or --points to draw measured offsets")
    geo = geometry(args, None)
    if geo is None:
        raise ConfigError("a predicted map needs a heap: give --scene NAME, or --L and --d-s")
    c_feed = args.c_l if args.c_l is not None else (float(geo["scene"]["feed"]["c_l"]) if geo["scene"] else None)
    if c_feed is None:
        raise ConfigError("a predicted map needs the feed: give --c-l")
    if args.n_R_rho < 2 or args.n_R_d < 2:
        raise ConfigError("--n-R-rho and --n-R-d must be >= 2")
    valid = cs.validity
    rr_rng: tuple[float, float] = _rng(args.R_rho_range) or (
        valid.R_rho if np.all(np.isfinite(valid.R_rho)) and valid.R_rho[0] > 0 else DEFAULT_R_RHO_RANGE)
    rd_rng: tuple[float, float] = _rng(args.R_d_range) or (
        valid.R_d if np.all(np.isfinite(valid.R_d)) else DEFAULT_R_D_RANGE)
    RR, RD = np.meshgrid(np.geomspace(*rr_rng, args.n_R_rho), np.linspace(*rd_rng, args.n_R_d))
    delta = geo["delta"] if args.delta is not None else DELTA_OVER_D_L * RD.ravel() * geo["d_s"]
    sol, notes = with_notes(
        lambda: continuum.solve_heap(RD.ravel(), RR.ravel(), c_feed, cs, L=geo["L"], delta=delta, d_s=geo["d_s"], q=geo["q"])
    )
    off = sol.offset.reshape(RR.shape)
    dnote = f"delta = {args.delta:g} m" if args.delta is not None else rf"$\delta = {DELTA_OVER_D_L:g} d_l$"
    title = args.title or f"predicted offset, $c_l = {c_feed:g}$, $L = {geo['L']:g}$ m, {dnote}"
    ax = plots.offset_map(RR, RD, off, coefficients=cs, c_feed=c_feed, title=title)
    _save(ax, args.output, suffix=f" ({RR.size} continuum solutions)")
    print_notes(notes)
    return 0


# ----------------------------------------------------------------------------- profiles, snapshot


def _profiles(args: argparse.Namespace) -> int:
    use_agg()
    from granmix.figures import plots

    ax = plots.case_profiles(args.run_dirs, title=args.title)
    return _save(ax, args.output)


def _snapshot(args: argparse.Namespace) -> int:
    use_agg()
    require("pyvista")
    from granmix.figures.snapshots import snapshot_figure

    ax = snapshot_figure(args.run_dir, dump=args.dump, pixels=args.pixels)
    return _save(ax, args.output)
