"""``granmix design`` and ``granmix predict``: the segregation model on the command line.

The model's figures are drawn by ``granmix figure`` (:mod:`granmix.cli.figure`), which
uses the geometry options and the notes of validity defined here.
"""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from granmix.cli.common import add_coefficients_option, load_coefficients_option
from granmix.core.errors import ConfigError, ValidityRangeWarning

#: Thickness of the flowing layer in units of d_l when none is given (physics brief §4).
DELTA_OVER_D_L = 5.0


def register(subparsers: Any) -> None:
    """Add the ``design`` and ``predict`` commands."""
    p = subparsers.add_parser(
        "design",
        help="invert the segregation model: the R_d, R_rho or c_l that keeps a mixture mixed",
        description=(
            "Give two of --R-d, --R-rho, --c-l. With --R-rho and --c-l: every R_d that keeps the mixture "
            "mixed; with --R-d and --c-l: every R_rho; with --R-d and --R-rho: c_l,eq and the direction. "
            "With a heap geometry (--scene or --L/--d-s) the robustness band of the feed is predicted too."
        ),
    )
    p.add_argument("--R-d", type=float, help="size ratio d_l/d_s (>= 1)")
    p.add_argument("--R-rho", type=float, help="density ratio rho_l/rho_s (> 0)")
    p.add_argument("--c-l", type=float, help="large-particle volume concentration of the feed, in [0, 1]")
    add_coefficients_option(p)
    p.add_argument("--range", nargs=2, type=float, metavar=("MIN", "MAX"),
                   help="interval of the ratio searched (default: the coefficient set's validity range)")
    geometry_options(p, scene_default=None)
    p.set_defaults(func=_design)

    p = subparsers.add_parser(
        "predict",
        help="continuum prediction of a bounded-heap deposit: c_dep(x), 20-bin profile and xbar_l",
        description="Solve the continuum heap model (physics brief §6) for one mixture in a scene's heap.",
    )
    p.add_argument("--R-d", type=float, help="size ratio d_l/d_s (default: the scene's)")
    p.add_argument("--R-rho", type=float, help="density ratio rho_l/rho_s (default: the scene's)")
    p.add_argument("--c-l", type=float, help="feed volume concentration of large particles (default: the scene's)")
    add_coefficients_option(p)
    geometry_options(p, scene_default="demo")
    p.add_argument("--nx", type=int, default=None, help="implicit steps along the heap (default: the solver's)")
    p.add_argument("--nz", type=int, default=None, help="finite volumes across the flowing layer (default: the solver's)")
    p.add_argument("-o", "--output", help="write the 20-bin profile as CSV (x_m, x_over_L, c_l) to this file")
    p.set_defaults(func=_predict)


# ------------------------------------------------------------------------ options


def geometry_options(p: argparse.ArgumentParser, scene_default: str | None, what: str = "") -> None:
    """``--scene``, ``--L``, ``--d-s``, ``--q``, ``--delta``: the heap a prediction is made for."""
    of = f" {what}" if what else ""
    p.add_argument("--scene", default=scene_default,
                   help=f"scene preset or YAML giving L (geometry.width), d_s and q{of}"
                        + (f" (default {scene_default})" if scene_default else ""))
    p.add_argument("--L", type=float, help="heap length, m (overrides the scene)")
    p.add_argument("--d-s", type=float, help="small-particle diameter, m (overrides the scene)")
    p.add_argument("--q", type=float, help="2D feed rate, m^2/s (overrides the scene; it cancels from the model)")
    p.add_argument("--delta", type=float, help=f"flowing-layer thickness, m (default {DELTA_OVER_D_L:g} d_l)")


def _load(args: argparse.Namespace) -> Any:
    return load_coefficients_option(args.coefficients)


def geometry(args: argparse.Namespace, R_d: float | None) -> dict[str, Any] | None:
    """L, d_s, q, delta and the scene (or None when no geometry is available)."""
    scene = None
    if args.scene:
        from granmix.scenes.layering import load_scene

        scene = load_scene(args.scene)
    if scene is None and (args.L is None or args.d_s is None):
        return None
    L = args.L if args.L is not None else float(scene["geometry"]["width"])  # type: ignore[index]
    d_s = args.d_s if args.d_s is not None else float(scene["species"]["d_s"])  # type: ignore[index]
    q = args.q if args.q is not None else (float(scene["feed"]["q"]) if scene else 2.0e-3)
    rd = R_d if R_d is not None else (float(scene["species"]["R_d"]) if scene else None)
    if args.delta is not None:
        delta = args.delta
        delta_note = "given"
    elif rd is not None:
        delta = DELTA_OVER_D_L * rd * d_s
        delta_note = f"{DELTA_OVER_D_L:g} d_l"
    else:
        delta, delta_note = None, ""
    for name, value in (("L", L), ("d-s", d_s), ("q", q), ("delta", delta)):
        if value is not None and not (np.isfinite(value) and value > 0):
            raise ConfigError(f"--{name} must be a positive length/rate; got {value!r}")
    return {"L": L, "d_s": d_s, "q": q, "delta": delta, "delta_note": delta_note, "scene": scene}


def with_notes(func: Callable[[], Any]) -> tuple[Any, list[str]]:
    """Call ``func``; return its result and the distinct validity-range warnings it raised."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ValidityRangeWarning)
        out = func()
    notes = sorted({str(w.message) for w in caught if issubclass(w.category, ValidityRangeWarning)})
    return out, notes


def print_notes(notes: list[str]) -> None:
    """Print each note as ``note: ...``."""
    for n in notes:
        print(f"note: {n}")


# ------------------------------------------------------------------------ design


def _design(args: argparse.Namespace) -> int:
    from granmix.model import design

    given = [k for k in ("R_d", "R_rho", "c_l") if getattr(args, k) is not None]
    if len(given) != 2:
        raise ConfigError(
            "give exactly two of --R-d, --R-rho, --c-l "
            f"(got {', '.join('--' + g.replace('_', '-') for g in given) or 'none'})"
        )
    cs = _load(args)
    search = tuple(args.range) if args.range else None
    print(f"coefficients: {cs.name} ({cs.origin}); validity {cs.validity.describe()}")
    if set(given) == {"R_d", "R_rho"}:
        eq, notes = with_notes(lambda: design.equilibrium_for(args.R_d, args.R_rho, cs))
        print(f"R_d = {args.R_d:g}, R_rho = {args.R_rho:g}: C_1 = {eq.C_1:.6g}, C_2 = {eq.C_2:.6g}")
        if eq.pair_class == "bidirectional":
            print(f"c_l,eq = {eq.c_eq:.6f}  (bidirectional)")
            print(f"large particles are {eq.below} for c_l < c_l,eq and {eq.above} for c_l > c_l,eq")
            if eq.C_2 < 0:
                print("note: C_2 < 0 here, the opposite of the orientation the source study found")
        elif eq.pair_class == "neutral":
            print("no segregation at any c_l (C_1 = C_2 = 0)")
        else:
            print(f"no equilibrium in (0, 1) (-C_1/C_2 = {eq.ratio:.4g}): uni-directional, large particles always {eq.pair_class}")
        print_notes(notes)
        return 0
    if set(given) == {"R_rho", "c_l"}:
        inv, notes = with_notes(lambda: design.size_ratio_for(args.R_rho, args.c_l, cs, search=search))
    else:
        inv, notes = with_notes(lambda: design.density_ratio_for(args.R_d, args.c_l, cs, search=search))
    fixed = ", ".join(f"{k} = {v:g}" for k, v in inv.fixed.items())
    rng = inv.search_range
    print(f"{inv.quantity} with c_l,eq = c_l for {fixed}, searched over [{rng[0]:g}, {rng[1]:g}]:")
    if inv.solutions.size == 0:
        print(f"no solution: {inv.reason}")
        print_notes(notes)
        return 0
    for k, (value, orient) in enumerate(zip(inv.solutions, inv.orientation)):
        print(f"  solution {k + 1}: {inv.quantity} = {value:.6f}  ({orient})")
    rd_list = inv.solutions if inv.quantity == "R_d" else np.full(inv.solutions.size, args.R_d)
    rr_list = inv.solutions if inv.quantity == "R_rho" else np.full(inv.solutions.size, args.R_rho)
    for rd, rr in zip(rd_list, rr_list):
        geo = geometry(args, float(rd))
        if geo is None:
            print("  robustness band: give --scene NAME or --L and --d-s to predict it with the continuum model")
            break
        band, more = with_notes(
            lambda: design.robustness_band(float(rd), float(rr), args.c_l, cs, L=geo["L"], delta=geo["delta"], d_s=geo["d_s"])
        )
        notes += more
        where = f"L = {geo['L']:g} m, d_s = {geo['d_s']:g} m, delta = {geo['delta']:.4g} m ({geo['delta_note']})"
        if band.reason:
            print(f"  robustness band at R_d = {rd:.4f}, R_rho = {rr:.4f} ({where}): {band.reason}")
        else:
            print(
                f"  robustness band at R_d = {rd:.4f}, R_rho = {rr:.4f} ({where}): |xbar_l - 0.5| <= {band.band:g} "
                f"for c_l in [{band.c_low:.4f}, {band.c_high:.4f}] (drift -{band.drift_down:.4f} / +{band.drift_up:.4f})"
            )
    print_notes(sorted(set(notes)))
    return 0


# ------------------------------------------------------------------------ predict


def _predict(args: argparse.Namespace) -> int:
    from granmix.model import continuum
    from granmix.scenes.layering import load_scene

    cs = _load(args)
    scene = load_scene(args.scene) if args.scene else None
    R_d = args.R_d if args.R_d is not None else (float(scene["species"]["R_d"]) if scene else None)
    R_rho = args.R_rho if args.R_rho is not None else (float(scene["species"]["R_rho"]) if scene else None)
    c_l = args.c_l if args.c_l is not None else (float(scene["feed"]["c_l"]) if scene else None)
    if R_d is None or R_rho is None or c_l is None:
        raise ConfigError("give --R-d, --R-rho and --c-l, or a --scene that sets them")
    geo = geometry(args, R_d)
    if geo is None or geo["delta"] is None:
        raise ConfigError("give --scene NAME, or --L and --d-s (and optionally --q, --delta)")
    grid = {"nx": int(args.nx or continuum.DEFAULT_NX), "nz": int(args.nz or continuum.DEFAULT_NZ)}
    sol, notes = with_notes(
        lambda: continuum.solve_heap(R_d, R_rho, c_l, cs, L=geo["L"], delta=geo["delta"], d_s=geo["d_s"], q=geo["q"],
                                     nx=grid["nx"], nz=grid["nz"])
    )
    print(f"continuum heap prediction, coefficients {cs.name} ({cs.origin})")
    print(f"  R_d = {R_d:g}, R_rho = {R_rho:g}, feed c_l = {c_l:g}")
    print(f"  L = {geo['L']:g} m, d_s = {geo['d_s']:g} m, q = {geo['q']:g} m^2/s, delta = {geo['delta']:.4g} m ({geo['delta_note']})")
    A_note = f"A = {continuum.diffusion_constant(cs):.4g}" + (", the set's own" if cs.diffusion else "")
    print(f"  L d_s/delta^2 = {sol.segregation_number[0]:.4g}, A L d_s^2/delta^3 = {sol.diffusion_number[0]:.4g} "
          f"({A_note}); grid nx = {grid['nx']}, nz = {grid['nz']}")
    print("  bin  x/L     c_l,p")
    for p, (x, c) in enumerate(zip(sol.bin_centres / geo["L"], sol.c_bins[0])):
        print(f"  {p + 1:3d}  {x:.3f}  {c:.4f}")
    off = float(sol.offset[0])
    from granmix.core.classify import classify_offset
    from granmix.core.constants import MIXED_BAND

    cls = classify_offset(off, 0.0)
    print(f"xbar_l = {sol.xbar_binned[0]:.4f} (20 bins), {sol.xbar[0]:.4f} (continuous)")
    print(f"offset xbar_l - 0.5 = {off:+.4f}: {cls} (mixed band +-{MIXED_BAND:g}; a model value, no uncertainty)")
    print(f"mass balance: mean c_dep = {sol.mean_deposit[0]:.9f}, feed {c_l:.9f}, error {sol.mass_balance_error[0]:.2e}")
    print(f"bounds: min c = {sol.c_min[0]:.3g}, max c = {sol.c_max[0]:.6g}")
    if args.output:
        _write_bins_csv(args.output, sol.bin_centres, geo["L"], sol.c_bins[0])
        print(f"wrote {args.output}")
    print_notes(notes)
    return 0


def _write_bins_csv(path: str, centres: np.ndarray, L: float, c: np.ndarray) -> None:
    from granmix.core.io import write_text_atomic

    lines = ["x_m,x_over_L,c_l"] + [f"{x:.6g},{x / L:.6g},{v:.9g}" for x, v in zip(centres, c)]
    write_text_atomic(path, "\n".join(lines) + "\n")
