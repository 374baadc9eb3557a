"""``granmix calibrate plan|run|measure|fit|report``: C_1 and C_2 from periodic-chute runs."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

from granmix.cli.common import (add_layer_cut_options, add_liggghts_option, add_mpi_option, add_workdir_option,
                                liggghts_executable, mpi_launcher)


def _shard(text: str) -> tuple[int, int]:
    from granmix.core.errors import ConfigError

    try:
        k, n = (int(v) for v in text.split("/"))
    except ValueError as err:
        raise ConfigError(f"--shard {text!r}: expected K/N, e.g. 0/2") from err
    return k, n


def _run(args: argparse.Namespace) -> int:
    from granmix.studies.calibration.config import load_calibration
    from granmix.studies.calibration.runs import run_cases

    cfg = load_calibration(args.config)
    res = run_cases(cfg, args.workdir, mpi=mpi_launcher(args.mpi, int(cfg["ranks"])),
                    liggghts=liggghts_executable(args.liggghts), progress=False, log=sys.stdout,
                    shard=_shard(args.shard), only=args.case or None)
    total = sum(r["wall_time_s"] for r in res)
    print(f"{len(res)} chute runs finished in {args.workdir} ({total:.0f} s of wall time recorded)")
    return 0


def _plan(args: argparse.Namespace) -> int:
    from granmix.studies.calibration.config import cases, load_calibration, plan

    cfg = load_calibration(args.config)
    if args.list:
        for c in cases(cfg):
            print(f"{c.id}\t{c.role}\tR_d={c.R_d:g}\tR_rho={c.R_rho:g}\tc_l={c.c_l:g}\tseed={c.seed}")
    p = plan(cfg, throughput=args.throughput, jobs=args.jobs)
    print(f"{p['runs']} runs, {p['particle_steps']:.3g} particle-steps (largest run {p['largest_run']} particles): "
          f"{p['hours']:.2f} h at {args.throughput:.3g} particle-steps/s per run with {args.jobs} run(s) side by side")
    return 0


def _measure(args: argparse.Namespace) -> int:
    from granmix.core.errors import ConfigError
    from granmix.studies.calibration.config import load_calibration
    from granmix.studies.calibration.runs import keep_previous, measure_cases, read_costs, read_table, run_costs, write_table

    cfg = load_calibration(args.config)
    if args.previous_costs and not (args.previous and args.costs):
        raise ConfigError("calibrate measure: --previous-costs needs --previous and --costs")
    # the earlier tables are read (and refused) before any run is measured
    previous = read_table(args.previous) if args.previous else None
    previous_costs = read_costs(args.previous_costs) if args.previous_costs else None
    table = measure_cases(cfg, args.workdir)
    measured = table["case"].nunique()
    if previous is not None:
        table = keep_previous(cfg, table, previous, source=args.previous)
    write_table(table, args.output)
    costs = run_costs(cfg, args.workdir)
    if previous_costs is not None:
        costs = keep_previous(cfg, costs, previous_costs, source=args.previous_costs)
    if args.costs:
        write_table(costs, args.costs)
    print(f"{args.output}: {len(table)} bins from {table['case'].nunique()} runs"
          + (f", {measured} measured now" if previous is not None else ""))
    return 0


def _measure_heap(args: argparse.Namespace) -> int:
    import pandas as pd

    from granmix.core.errors import ConfigError
    from granmix.measure.heap_layer import keep_previous_bins, measure_heap_run
    from granmix.measure.layer import select_bins
    from granmix.studies.calibration.runs import write_table

    if not args.run_dirs and not args.previous:
        raise ConfigError("calibrate measure-heap: nothing to measure; give finished heap run directories "
                          "and/or --previous BINS_CSV")
    tables = [measure_heap_run(d, t_start=args.t_start, along_bins=args.along_bins, normal_bins=args.normal_bins)
              for d in args.run_dirs]
    table = pd.concat(tables, ignore_index=True) if tables else None
    if args.previous:
        table = keep_previous_bins(table, args.previous)
    assert table is not None
    if args.previous_costs and not args.costs:
        raise ConfigError("calibrate measure-heap: --previous-costs needs --costs (the cost table to write)")
    costs = None
    if args.costs:
        from granmix.studies.calibration.heap_costs import heap_run_costs, keep_previous_costs

        costs = heap_run_costs(args.run_dirs)
        if args.previous_costs:
            costs = keep_previous_costs(costs, args.previous_costs)
    write_table(table, args.output)
    if costs is not None:
        write_table(costs, args.costs)
        ratio = costs["core_s"].sum() / costs["core_s_estimate"].sum() if len(costs) else float("nan")
        print(f"{args.costs}: {len(costs)} run(s), {costs['core_s'].sum() / 3600:.2f} core-hours, {ratio:.2f} times "
              "the cost model's estimate")
    used = select_bins(table)
    runs = f"{table['case'].nunique()} heap run(s)" + (f", {len(tables)} measured now" if args.previous else "")
    print(f"{args.output}: {len(table)} bins from {runs}, {len(used)} dense and sheared "
          f"(local c_l {used['c_l'].min():.3g} to {used['c_l'].max():.3g}, inertial number "
          f"{used['inertial_number'].min():.3g} to {used['inertial_number'].max():.3g})" if len(used) else
          f"{args.output}: {len(table)} bins from {runs}, none dense and sheared")
    return 0


def _balance_heap(args: argparse.Namespace) -> int:
    import pandas as pd

    from granmix.core.errors import ConfigError
    from granmix.core.io import keep_previous_cases
    from granmix.measure.heap_balance import SUMMARY_COLUMNS, layer_balance
    from granmix.studies.calibration.runs import write_table

    if not args.run_dirs and not args.previous:
        raise ConfigError("calibrate balance-heap: nothing to measure; give finished heap run directories "
                          "and/or --previous SUMMARY_CSV")
    results = [layer_balance(d, t_start=args.t_start, along_bins=args.along_bins, normal_bins=args.normal_bins,
                             min_shear_rate=args.min_shear_rate) for d in args.run_dirs]
    summary = pd.DataFrame([s for _, s in results], columns=list(SUMMARY_COLUMNS))
    if args.previous:
        summary = keep_previous_cases(summary, args.previous, SUMMARY_COLUMNS, what="earlier layer balance table",
                                      writer="a table `granmix calibrate balance-heap` wrote")
    write_table(summary, args.output)
    if args.bins and results:
        write_table(pd.concat([b for b, _ in results], ignore_index=True), args.bins)
    for _, s in results:
        print(f"{s['case']} (R_d {s['R_d']:g}, R_rho {s['R_rho']:g}, feed {s['c_l0']:g}): y direct "
              f"{s['y']:.3f} +- {s['y_se']:.3f}, from the balance {s['y_balance']:.3f} +- {s['y_balance_se']:.3f} "
              f"(z {s['z']:.1f}, {s['bins']} bins); large along-surface flux {s['u_l_over_u']:.3f} of the mixture's speed")
    print(f"{args.output}: {len(summary)} run(s)" + (f", {len(results)} measured now" if args.previous else ""))
    return 0


def _uptake_heap(args: argparse.Namespace) -> int:
    import pandas as pd

    from granmix.core.errors import ConfigError
    from granmix.core.io import keep_previous_cases
    from granmix.measure.heap_uptake import UPTAKE_COLUMNS, deposit_uptake
    from granmix.studies.calibration.runs import write_table

    if not args.run_dirs and not args.previous:
        raise ConfigError("calibrate uptake-heap: nothing to measure; give finished heap run directories "
                          "and/or --previous UPTAKE_CSV")
    tables = [deposit_uptake(d, t_start=args.t_start, t_end=args.t_end, along_bins=args.along_bins, band=args.band)
              for d in args.run_dirs]
    table = pd.concat(tables, ignore_index=True) if tables else None
    if args.previous:
        table = keep_previous_cases(table, args.previous, UPTAKE_COLUMNS, what="earlier deposit uptake table",
                                    writer="a table `granmix calibrate uptake-heap` wrote")
    assert table is not None
    write_table(table, args.output)
    for t in tables:
        r = t.iloc[0]
        cells = ", ".join(f"{d:+.3f} +- {e:.3f}" for d, e in zip(t["diff"], t["diff_se"]))
        print(f"{r['case']} (R_d {r['R_d']:g}, R_rho {r['R_rho']:g}, feed {r['c_l0']:g}): deposit minus layer "
              f"bottom, feed to end wall: {cells}; deposit minus layer mean: "
              + ", ".join(f"{d:+.3f}" for d in t["c_deposit"] - t["c_layer"]))
    print(f"{args.output}: {table['case'].nunique()} run(s), {len(table)} along bins"
          + (f", {len(tables)} run(s) measured now" if args.previous else ""))
    return 0


def _analyse(args: argparse.Namespace) -> tuple[Any, Any, Any]:
    import pandas as pd

    from granmix.studies.calibration.build import analyse_table
    from granmix.studies.calibration.config import load_calibration
    from granmix.studies.calibration.runs import read_table

    cfg = load_calibration(args.config)
    result = analyse_table(cfg, read_table(args.bins))
    costs = pd.read_csv(args.costs) if args.costs else None
    return cfg, result, costs


def _fit(args: argparse.Namespace) -> int:
    from granmix.model.coefficients import save_coefficients
    from granmix.studies.calibration.build import build_set
    from granmix.studies.calibration.runs import write_table

    cfg, result, costs = _analyse(args)
    cset = build_set(cfg, result, config_name=args.config_name or Path(args.config).as_posix(), costs=costs, date=args.date)
    save_coefficients(cset, args.output)
    if args.fits:
        write_table(result["fits"], args.fits)
    print(f"{args.output}: coefficient set {cset.name!r}, valid for {cset.validity.describe()}")
    return 0


def _report(args: argparse.Namespace) -> int:
    from granmix.core.io import make_dirs, write_text_atomic
    from granmix.studies.calibration.report import crossing_table, plot_fits, report_text
    from granmix.studies.calibration.runs import write_table

    cfg, result, costs = _analyse(args)
    out = make_dirs(args.output)
    write_text_atomic(out / "report.md", report_text(cfg, result, costs))
    write_table(result["fits"], out / "fits.csv")
    write_table(result["checks"], out / "surface-checks.csv")
    write_table(crossing_table(result["fits"]), out / "crossings.csv")
    plot_fits(result, out / "fits.png")
    print(out / "report.md")
    return 0


def _fit_heap(args: argparse.Namespace) -> int:
    from granmix.core.io import make_dirs
    from granmix.grids.cases import load_grid
    from granmix.model.coefficients import save_coefficients
    from granmix.studies.calibration.heap import (CHECK_SERIES, analyse_heap_table, assign_roles, build_heap_set,
                                                  grid_feed_length)
    from granmix.studies.calibration.report import crossing_table
    from granmix.studies.calibration.runs import read_table, write_table

    from granmix.cli.common import heap_selection

    analysis = heap_selection(args)
    grid = load_grid(args.grid)
    table = assign_roles(grid, read_table(args.bins), check_series=args.check_series or CHECK_SERIES,
                         source=args.bins)
    x_min = grid_feed_length(grid) if args.x_min is None else args.x_min
    result = analyse_heap_table(table, analysis=analysis, degree_R_d=args.degree_R_d, degree_R_rho=args.degree_R_rho,
                                x_min_m=x_min, source=f"{args.bins} (--x-min)")
    name = args.name or Path(args.output).stem
    cset = build_heap_set(grid, result, name=name, bins_name=args.bins, date=args.date)
    save_coefficients(cset, args.output)
    if args.report:
        out = make_dirs(args.report)
        write_table(result["fits"], out / "fits.csv")
        write_table(result["checks"], out / "surface-checks.csv")
        write_table(result["widths"], out / "width-checks.csv")
        write_table(crossing_table(result["fits"]), out / "crossings.csv")
    chute_note, chute_fits = "", None
    if args.chute:
        from granmix.studies.calibration.compare import compare_with_chute
        from granmix.studies.calibration.config import load_calibration

        config, bins = args.chute
        comparison = compare_with_chute(result, load_calibration(config), read_table(bins), source=bins)
        if args.report:
            write_table(comparison["points"], out / "chute-points.csv")
            write_table(comparison["inertial"], out / "chute-inertial.csv")
            chute_fits = comparison["chute_fits"]
        points = comparison["points"]
        chute_note = (f"; against the chute ({bins}): {int(points['agree'].sum())} of {len(points)} point(s) agree "
                      f"within 2 errors at local c_l {points['c_l'].iloc[0]:g}" if len(points) else
                      f"; against the chute ({bins}): no point fitted in both")
    if args.report:
        from granmix.studies.calibration.report import plot_fits

        plot_fits(result, out / "fits.png", other=chute_fits, other_label="chute point fit")
    widths = result["widths"]
    agree = int(widths["agree"].eq(True).sum()) if len(widths) else 0
    print(f"{args.output}: coefficient set {cset.name!r} from {int((result['fits']['role'] == 'fit').sum())} heap "
          f"points, valid for {cset.validity.describe()}; width check: {agree} of {len(widths)} full-width "
          f"point(s) agree within 2 errors{chute_note}")
    return 0


def _fit_deposits(args: argparse.Namespace) -> int:
    from granmix.model.coefficients import load_coefficients, save_coefficients, shipped_or_path
    from granmix.studies.calibration.deposits import (build_deposit_set, cross_validate, cv_rms, deposit_cases,
                                                      fit_deposits)
    from granmix.studies.calibration.runs import write_table

    import math

    from granmix.core.errors import ConfigError

    for flag, value in (("--degree-R-d", args.degree_R_d), ("--degree-R-rho", args.degree_R_rho)):
        if value < 0:
            raise ConfigError(f"calibrate fit-deposits {flag} = {value}; allowed: an integer >= 0")
    if not (math.isfinite(args.floor) and args.floor >= 0.0):
        raise ConfigError(f"calibrate fit-deposits --floor = {args.floor!r}; allowed: a finite value >= 0")
    for w in args.hold_out_width or []:
        if not (math.isfinite(w) and w > 0.0):
            raise ConfigError(f"calibrate fit-deposits --hold-out-width = {w!r}; allowed: a heap length > 0 m")
    for w in args.cross_validate_width or []:
        if not (math.isfinite(w) and w > 0.0):
            raise ConfigError(f"calibrate fit-deposits --cross-validate-width = {w!r}; allowed: a heap length > 0 m")
    if args.jobs < 1:
        raise ConfigError(f"calibrate fit-deposits --jobs = {args.jobs}; allowed: an integer >= 1")
    cases = deposit_cases(args.cases)
    start = load_coefficients(shipped_or_path(args.start))
    held = args.hold_out_width or []
    shape = (args.degree_R_d + 1, args.degree_R_rho + 1)
    fit = fit_deposits(cases, start, shape=shape, floor=args.floor, held_out_widths=held, source=args.cases,
                       fit_diffusion=args.fit_diffusion)
    cv_widths = args.cross_validate_width or []
    if cv_widths:
        table = cross_validate(cases, fit, widths=cv_widths, source=args.cases, jobs=args.jobs)
        fit = dataclasses.replace(fit, cases=table)
    name = args.name or Path(args.output).stem
    if args.cases_out:
        write_table(fit.cases, args.cases_out)
    cset = build_deposit_set(fit, name=name, cases_name=args.cases_out or args.cases, start_name=args.start,
                             held_out_widths=held, date=args.date)
    save_coefficients(cset, args.output)
    extra = "" if fit.A is None else f", A = {fit.A:.3f} +- {fit.A_se or 0.0:.3f}"
    if cv_widths:
        r, n = cv_rms(fit.cases)
        extra += f"; leave-one-point-out RMS {r:.4f} over {n} cases"
    print(f"fit-deposits: {len(fit.cases)} cases, chi2 {fit.chi2:.1f} over {fit.dof} dof, {fit.evaluations} solves; "
          f"RMS(model - DEM) train {fit.rms('train'):.4f}, held out {fit.rms('held-out'):.4f}{extra}; "
          f"wrote {args.output}")
    return 0


def _register_fit_deposits(sub: Any) -> None:
    """``calibrate fit-deposits``: the continuum model inverted on DEM heap deposits."""
    from granmix.studies.calibration.deposits import DEFAULT_FLOOR

    q = sub.add_parser("fit-deposits", help="fit C_1, C_2 surfaces so that the continuum model reproduces DEM heap "
                                            "deposits (the model inverted; docs/calibration.md)")
    q.add_argument("cases", help="a cases table: `granmix validate`'s cases.csv or this command's --cases-out")
    q.add_argument("-o", "--output", required=True, help="coefficient YAML to write")
    q.add_argument("--name", default=None, help="the set's name (default: the output file's stem)")
    q.add_argument("--start", default="granmix-heap-v1", metavar="NAME|FILE",
                   help="the set the search starts from, projected on the surfaces' basis (default granmix-heap-v1)")
    q.add_argument("--hold-out-width", action="append", type=float, metavar="M",
                   help="leave the cases of this heap length (m) out of the fit; they are only predicted (repeatable)")
    q.add_argument("--degree-R-d", type=int, default=1, help="highest power of ln R_d in the surfaces (default 1)")
    q.add_argument("--degree-R-rho", type=int, default=1, help="highest power of ln R_rho in the surfaces (default 1)")
    q.add_argument("--floor", type=float, default=DEFAULT_FLOOR,
                   help=f"model-error floor added in quadrature to each DEM xbar_l error (default {DEFAULT_FLOOR:g})")
    q.add_argument("--cases-out", metavar="CSV", default=None,
                   help="write the cases used, with their roles and both predictions; the set's provenance then "
                        "names this file (an input of this command)")
    q.add_argument("--fit-diffusion", action="store_true",
                   help="fit the diffusion constant A of D = A gamma_dot dbar^2 too (default: the model's 0.042); "
                        "the set carries it and every command uses it with the set")
    q.add_argument("--cross-validate-width", action="append", type=float, metavar="M",
                   help="leave each training mixture of this heap length (m) out in turn, refit and predict it; "
                        "the RMS goes into the provenance, the predictions into --cases-out (repeatable)")
    q.add_argument("--jobs", type=int, default=1, help="cross-validation folds fitted at once (default 1)")
    q.add_argument("--date", default=None, help="provenance date (default: today)")
    q.set_defaults(func=_fit_deposits)


def _heap_run_arguments(q: Any, rows: str, previous: str) -> None:
    """The run directories, output, earlier table and start time of a heap-layer check command."""
    q.add_argument("run_dirs", nargs="*", metavar="RUN_DIR", help="finished heap run directories")
    q.add_argument("-o", "--output", required=True, help=f"CSV table to write, {rows}")
    q.add_argument("--previous", metavar=previous, default=None,
                   help="an earlier table of this command: its runs not measured now keep their rows")
    q.add_argument("--t-start", type=float, default=None, metavar="S",
                   help="measure from this simulated time (s); default: each run's steady start")


def _register_balance_heap(sub: Any) -> None:
    """Add ``calibrate balance-heap``."""
    q = sub.add_parser("balance-heap", help="the large species' mass balance in the steady flowing layer of finished "
                                            "heap runs: the w_l the layer's evolution along the surface implies, "
                                            "against the w_l measured directly (docs/validation.md)")
    _heap_run_arguments(q, "one summary row per run", "SUMMARY_CSV")
    q.add_argument("--bins", metavar="BINS_CSV", default=None,
                   help="also write the per-bin table of the runs measured now (both estimates of w_l per "
                        "along pair and normal bin)")
    q.add_argument("--along-bins", type=int, default=4, help="bins along the surface over the heap length (default 4)")
    q.add_argument("--normal-bins", type=int, default=10,
                   help="bins normal to the surface, one large diameter each, from the surface down (default 10)")
    q.add_argument("--min-shear-rate", type=float, default=0.2, metavar="F",
                   help="the summary's bins: shear rate at least F times the largest (default 0.2)")
    q.set_defaults(func=_balance_heap)

    q = sub.add_parser("uptake-heap", help="what the bed of finished heap runs takes from the flowing layer: the "
                                           "deposit's large concentration per along bin against the layer's at its "
                                           "bottom and its flux mean (docs/validation.md)")
    _heap_run_arguments(q, "one row per run and along bin", "UPTAKE_CSV")
    q.add_argument("--t-end", type=float, default=None, metavar="S",
                   help="measure up to this simulated time (s); default: each run's last frame")
    q.add_argument("--along-bins", type=int, default=4, help="bins along the heap length (default 4)")
    q.add_argument("--band", type=float, default=0.5, metavar="D_L",
                   help="thickness of the layer's bottom band normal to the surface, in large diameters (default 0.5)")
    q.set_defaults(func=_uptake_heap)


def register(subparsers: Any) -> None:
    """Add ``calibrate`` with its sub-commands to the granmix command line."""
    p = subparsers.add_parser("calibrate", help="calibrate C_1, C_2 from periodic-chute runs (plan, run, measure, fit, report)")
    sub = p.add_subparsers(dest="calibrate_command", required=True, metavar="STEP")

    q = sub.add_parser("run", help="render and run every chute of a calibration grid (finished runs are skipped, stopped ones resume)")
    q.add_argument("config", help="calibration YAML (workflow/schemas/calibration.schema.yaml)")
    add_workdir_option(q, required=True, help_text="directory of the run directories, one per case id")
    q.add_argument("--shard", default="0/1", help="K/N: run only every N-th case starting at K (default 0/1: all)")
    q.add_argument("--case", action="append", default=[], metavar="ID", help="run only this case id (repeatable)")
    add_mpi_option(q)
    add_liggghts_option(q)
    q.set_defaults(func=_run)

    q = sub.add_parser("plan", help="list the cases of a calibration and the time they take at a given throughput")
    q.add_argument("config", help="calibration YAML")
    q.add_argument("--throughput", type=float, default=5.5e6,
                   help="particle-steps per second of one single-rank run (default 5.5e6: a 3,800-particle chute per CPU-second)")
    q.add_argument("--jobs", type=int, default=2, help="runs side by side (default 2)")
    q.add_argument("--list", action="store_true", help="print one line per case")
    q.set_defaults(func=_plan)

    q = sub.add_parser("measure", help="per-bin c_l, shear rate and w_l of every finished run into one CSV table")
    q.add_argument("config", help="calibration YAML")
    add_workdir_option(q, required=True, help_text="the directory given to `calibrate run`")
    q.add_argument("-o", "--output", required=True, help="CSV table of bins to write")
    q.add_argument("--costs", default=None, help="also write the per-run wall time and size to this CSV")
    q.add_argument("--previous", metavar="BINS_CSV", default=None,
                   help="an earlier bins table of this calibration's cases (e.g. a shipped set's *.bins.csv): its "
                        "cases not measured now keep their bins, so an extended calibration runs only its new cases")
    q.add_argument("--previous-costs", metavar="COSTS_CSV", default=None,
                   help="with --previous and --costs: the earlier cost table, kept likewise")
    q.set_defaults(func=_measure)

    q = sub.add_parser("measure-heap", help="per-bin c_l, shear rate, w_l and inertial number in the steady flowing "
                                            "layer of finished heap runs, in the table `calibrate measure` writes")
    q.add_argument("run_dirs", nargs="*", metavar="RUN_DIR", help="finished heap run directories")
    q.add_argument("-o", "--output", required=True, help="CSV table of bins to write")
    q.add_argument("--previous", metavar="BINS_CSV",
                   help="an earlier table of this command: its runs that are not measured now keep their bins "
                        "(runs of past sessions whose directories are gone); a run measured again replaces them")
    q.add_argument("--t-start", type=float, default=None, metavar="S",
                   help="measure from this simulated time (s); default: each run's steady start, as `granmix analyse` finds it")
    q.add_argument("--costs", metavar="COSTS_CSV", default=None,
                   help="also write each measured run's wall time and core-seconds beside the cost model's estimate")
    q.add_argument("--previous-costs", metavar="COSTS_CSV", default=None,
                   help="with --costs: an earlier cost table, whose runs not measured now keep their rows")
    q.add_argument("--along-bins", type=int, default=4, help="bins along the surface over the heap length (default 4)")
    q.add_argument("--normal-bins", type=int, default=10,
                   help="bins normal to the surface, one large diameter each, from the surface down (default 10)")
    q.set_defaults(func=_measure_heap)

    _register_balance_heap(sub)
    _register_fit_deposits(sub)

    q = sub.add_parser("fit-heap", help="fit the heap bins of `measure-heap` per point and as surfaces; write the "
                                        "heap-calibrated coefficient set")
    q.add_argument("grid", help="the heap grid the runs belong to, e.g. workflow/config/heap-calibration.yaml")
    q.add_argument("bins", help="CSV table written by `calibrate measure-heap`")
    q.add_argument("-o", "--output", required=True, help="coefficient YAML to write")
    q.add_argument("--name", default=None, help="the set's name (default: the output file's stem)")
    q.add_argument("--check-series", action="append", metavar="SERIES",
                   help="a series whose cases check the heap width instead of joining the fit (repeatable; "
                        "default: check-40cm and check-40cm-map)")
    q.add_argument("--degree-R-d", type=int, default=1, help="highest power of ln R_d in the surfaces (default 1)")
    q.add_argument("--degree-R-rho", type=int, default=1, help="highest power of ln R_rho in the surfaces (default 1)")
    q.add_argument("--min-solid-fraction", type=float, default=None, metavar="PHI",
                   help="use bins at least this solid (default: the calibration schema's 0.45; 0 admits the dilute "
                        "top of the layer)")
    add_layer_cut_options(q, x_min_default="the grid's geometry.feed_length")
    q.add_argument("--report", metavar="DIR", default=None,
                   help="also write fits.csv, surface-checks.csv, width-checks.csv, crossings.csv and fits.png "
                        "(bins, point fits and surfaces; with --chute also the chute's point fits) to this directory")
    q.add_argument("--chute", nargs=2, metavar=("CONFIG", "BINS"), default=None,
                   help="compare with a chute calibration: its YAML and its bins table (e.g. workflow/config/"
                        "calibration.yaml granmix/data/coefficients/granmix-chute-v2.bins.csv); with --report also "
                        "writes chute-points.csv (both fits at local c_l 0.1) and chute-inertial.csv (residuals "
                        "from the chute's fit by inertial number)")
    q.add_argument("--date", default=None, help="provenance date (default: today)")
    q.set_defaults(func=_fit_heap)

    for name, helptext, func in (("fit", "fit the points and the surfaces; write the coefficient set", _fit),
                                 ("report", "write report.md, fits.csv, surface-checks.csv and fits.png", _report)):
        q = sub.add_parser(name, help=helptext)
        q.add_argument("config", help="calibration YAML")
        q.add_argument("bins", help="CSV table written by `calibrate measure`")
        q.add_argument("-o", "--output", required=True, help="coefficient YAML to write" if name == "fit" else "report directory")
        q.add_argument("--costs", default=None, help="per-run cost CSV from `calibrate measure --costs`")
        if name == "fit":
            q.add_argument("--fits", default=None, help="also write the per-point fits to this CSV")
            q.add_argument("--date", default=None, help="provenance date (default: today), YYYY-MM-DD")
            q.add_argument("--config-name", default=None, help="how the provenance names the configuration (default: the path given)")
        q.set_defaults(func=func)
