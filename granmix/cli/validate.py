"""``granmix validate``: the continuum model's offset against the DEM's, for analysed heap runs."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from granmix.cli.common import add_layer_cut_options, heap_selection, use_agg


def _validate(args: argparse.Namespace) -> int:
    use_agg()
    from granmix.studies.validation import rms_by_set, validate_runs, write_validation

    from granmix.model.coefficients import SHIPPED_DIR, load_coefficients, shipped_or_path

    sets = args.coefficients or sorted(q.stem for q in SHIPPED_DIR.glob("*.yaml"))
    if not args.run_dirs and not args.previous and not args.accuracy:
        from granmix.core.errors import ConfigError

        raise ConfigError("validate: nothing to predict; give analysed heap run directories, --previous CASES_CSV "
                          "and/or --accuracy STUDY_YAML ACCURACY_CSV")
    own = _own_fits(args.own_fit or [], args.own_fit_x_min, heap_selection(args, "own-fit-"))
    loaded = [load_coefficients(shipped_or_path(n)) for n in sets]
    records = _record_targets(args.record or [], sets, loaded)
    missing = [f for f in args.record_figure or [] if not Path(f).is_file()]
    if missing:
        from granmix.core.errors import ConfigError

        raise ConfigError(f"validate --record-figure {missing[0]}: no such file; allowed: a figure that exists")
    table = validate_runs(args.run_dirs, loaded, args.previous, args.profile or ["linear"],
                          accuracy=[tuple(pair) for pair in args.accuracy or []], own_fits=own)
    paths = write_validation(table, args.output, {cs.name: cs for cs in loaded})
    for _, r in rms_by_set(table).iterrows():
        print(f"{r['model']}: RMS(model - DEM) xbar_l = {r['rms']:.4f} over {r['cases']} case(s), "
              f"mean difference {r['mean_difference']:+.4f}")
    if records:
        _record(records, paths, args.record_figure or [])
    print(paths["cases"])
    return 0


def _record_targets(names: list[str], sets: list[str], loaded: list[Any]) -> list[tuple[Any, Any]]:
    """(set, file) of each ``--record`` value, refused unless the set is one this run validates."""
    from granmix.core.errors import ConfigError
    from granmix.model.coefficients import shipped_or_path

    out = []
    for name in names:
        path = shipped_or_path(name)
        match = [cs for n, cs in zip(sets, loaded) if shipped_or_path(n).resolve() == path.resolve()]
        if not match:
            raise ConfigError(f"validate --record {name}: not among the sets this run validates; allowed: "
                              f"{', '.join(sets)}")
        out.append((match[0], path))
    return out


def _record(records: list[tuple[Any, Any]], paths: dict[str, Any], figures: list[str]) -> None:
    """Write each recorded set's ``provenance.validation`` from this run's tables."""
    import datetime as dt

    import pandas as pd

    from granmix.model.coefficients import save_coefficients
    from granmix.studies.record import validation_record, with_validation

    rms, crossings = pd.read_csv(paths["rms"]), pd.read_csv(paths["crossings"])  # this run's own tables
    shown = {"scatter": paths["figure"], "cases": paths["cases"], "crossings": paths["crossings"],
             **{f"figure {k + 1}": f for k, f in enumerate(figures)}}
    for cs, path in records:
        text = validation_record(cs.name, rms, crossings, shown, dt.date.today().isoformat())
        save_coefficients(with_validation(cs, text), path)
        print(f"{path}: provenance.validation recorded")


def _own_fits(paths: list[str], x_min: float | None, analysis: dict[str, float]) -> dict[str, Any]:
    """Every case's own layer fit from the bins tables named (a case in two tables is refused)."""
    from granmix.core.errors import ConfigError
    from granmix.studies.calibration.heap import own_fit_sets
    from granmix.studies.calibration.runs import read_table

    out: dict[str, Any] = {}
    where: dict[str, str] = {}
    for path in paths:
        for case, cs in own_fit_sets(read_table(path), source=f"{path} (--own-fit-x-min)" if x_min is not None
                                     else path, x_min_m=x_min, analysis=analysis).items():
            if case in out:
                raise ConfigError(f"--own-fit {path}: case {case} is also in {where[case]}; allowed: each case's "
                                  "bins in one table")
            out[case], where[case] = cs, path
    return out


def register(subparsers: Any) -> None:
    """Add ``validate`` to the granmix command line."""
    p = subparsers.add_parser(
        "validate", help="the continuum model against analysed DEM heap runs: table, RMS and scatter figure",
        description="Predict each analysed heap run's deposit with the continuum model, using the flowing-layer "
                    "depth its analysis measured, for each coefficient set; write OUT/cases.csv, OUT/rms.csv and "
                    "OUT/validation.png (docs/validation.md).")
    p.add_argument("run_dirs", nargs="*", metavar="RUN_DIR", help="analysed heap run directories (others are named and left out)")
    p.add_argument("--accuracy", nargs=2, action="append", metavar=("STUDY_YAML", "ACCURACY_CSV"),
                   help="an accuracy study and its committed table (e.g. workflow/config/accuracy.yaml "
                        "docs/accuracy/accuracy.csv): each run at its longest analysed duration joins as a case, "
                        "with the model's own flowing-layer depth (repeatable)")
    p.add_argument("--previous", metavar="CASES_CSV", help="an earlier cases.csv: its cases are predicted again beside "
                   "the run directories' (a run directory of the same case wins); may be the output's own")
    from granmix.model.coefficients import SHIPPED_DIR

    shipped = ", ".join(sorted(q.stem for q in SHIPPED_DIR.glob("*.yaml")))
    p.add_argument("--coefficients", action="append", metavar="NAME|FILE",
                   help=f"a coefficient set, shipped ({shipped}) or a file; repeatable (default: every shipped set)")
    p.add_argument("--own-fit", action="append", metavar="BINS_CSV",
                   help="a heap bins table (`granmix calibrate measure-heap`): every case in it is also predicted "
                        "with its own layer's point fit of C_1 and C_2, the model 'own heap-layer fit' "
                        "(repeatable; docs/validation.md)")
    add_layer_cut_options(p, "own-fit-", x_min_default="the scene's default geometry.feed_length")
    from granmix.studies.validation import PROFILES

    p.add_argument("--profile", action="append", choices=PROFILES,
                   help="speed profile across the layer the model assumes; repeatable (default linear; exponential "
                        "takes its e-folding length from each run's surface speed and threshold)")
    p.add_argument("--record", action="append", metavar="NAME|FILE",
                   help="write what this validation found for the set (RMS per profile, all and 40 cm cases; "
                        "crossings at feed c_l 0.1; the figures) into its provenance.validation, rewriting its file "
                        "(a shipped set's is granmix/data/coefficients/NAME.yaml); repeatable")
    p.add_argument("--record-figure", action="append", metavar="PATH",
                   help="a further figure of the validation the --record text lists (e.g. docs/validation/map40.png)")
    p.add_argument("-o", "--output", required=True, help="output directory, e.g. docs/validation")
    p.set_defaults(func=_validate)
