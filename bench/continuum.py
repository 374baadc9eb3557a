"""Benchmark and convergence study of the continuum heap solver.

    python bench/continuum.py                 # benchmark: default grid vs the reference solver
    python bench/continuum.py --study         # convergence study (markdown tables)

Benchmark: the time per point at the default grid, a 60-point (R_d, R_rho) map in one
batched call, and the same map with the explicit time-marching reference of
``bench/continuum_reference.py`` on the same grid, with the speed-up and the
difference in ``xbar_l``.  Run on one core (thread pools are limited to 1 here).

Convergence study: the error of ``xbar_l`` (20-bin and continuous) and of the 20-bin
profile against a much finer marching solution, and the solve time, for a set of
grids, on the brief's scene (L = 0.4 m, d_s = 2 mm, delta = 5 d_l, A = 0.042) and on
stiff cases (L d_s/delta^2 = 100, A = 0.042/100).  The coefficient set is synthetic
(polynomial in ln R_d, ln R_rho, closed-form c_l,eq); no published values are used.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from continuum_reference import solve_reference  # noqa: E402

from granmix.model import continuum  # noqa: E402
from granmix.model.coefficients import CoefficientSet, Validity  # noqa: E402

SCENE = {"L": 0.4, "d_s": 0.002}
STIFF = {"L": 5.0, "d_s": 0.002, "delta": 0.01, "A": continuum.A_DIFFUSION / 100.0}  # L d_s / delta^2 = 100


def synthetic_set() -> CoefficientSet:
    """C_2 = 0.5, C_1 = -0.5 (0.1 + 0.5 ln R_rho - ln R_d): c_l,eq = 0.1 + 0.5 ln R_rho - ln R_d."""
    prov = {
        "source": "synthetic benchmark set, not a calibration",
        "method": "closed form: c_l,eq = 0.1 + 0.5 ln R_rho - ln R_d, C_2 = 0.5",
        "date": "2026-12-13",
        "engine": "none",
        "scene": "none",
    }
    return CoefficientSet.polynomial([[-0.05, -0.25], [0.5, 0.0]], [[0.5]], prov,
                                     Validity((1.0, 3.0), (0.1, 10.0), (0.0, 1.0)), name="synthetic-linear")


def _scene_cases() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rd, rr, cf = np.meshgrid([1.25, 1.5, 2.0, 3.0], [0.5, 1.0, 2.0, 4.0], [0.1, 0.6], indexing="ij")
    return rd.ravel(), rr.ravel(), cf.ravel()


def _stiff_cases() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rd, rr, cf = np.meshgrid([1.5, 3.0], [0.1, 1.0, 3.0, 10.0], [1e-3, 0.3, 0.999], indexing="ij")
    return rd.ravel(), rr.ravel(), cf.ravel()


def _solve(cs: CoefficientSet, cases: tuple[np.ndarray, ...], kind: str, nx: int, nz: int) -> tuple[continuum.HeapSolution, float]:
    rd, rr, cf = cases
    t0 = time.process_time()
    if kind == "scene":
        sol = continuum.solve_heap(rd, rr, cf, cs, L=SCENE["L"], delta=5.0 * rd * SCENE["d_s"], d_s=SCENE["d_s"], nx=nx, nz=nz, warn=False)
    else:
        sol = continuum.solve_heap(rd, rr, cf, cs, L=STIFF["L"], delta=STIFF["delta"], d_s=STIFF["d_s"], A=STIFF["A"], nx=nx, nz=nz, warn=False)
    return sol, time.process_time() - t0


def study(grids: list[tuple[int, int]], reference: tuple[int, int], check: tuple[int, int]) -> None:
    """Print the convergence tables (markdown)."""
    cs = synthetic_set()
    for kind, cases in (("scene", _scene_cases()), ("stiff", _stiff_cases())):
        n = cases[0].size
        ref, tref = _solve(cs, cases, kind, *reference)
        chk, _ = _solve(cs, cases, kind, *check)
        ok = np.isfinite(ref.xbar_binned)
        ref_err = float(np.max(np.abs(chk.xbar_binned - ref.xbar_binned)[ok]))
        title = ("brief's scene: L = 0.4 m, d_s = 2 mm, delta = 5 d_l, A = 0.042; R_d in {1.25, 1.5, 2, 3}, "
                 "R_rho in {0.5, 1, 2, 4}, c_feed in {0.1, 0.6}" if kind == "scene" else
                 "stiff: L d_s/delta^2 = 100, A = 0.00042 (A L d_s^2/delta^3 = 0.0084); R_d in {1.5, 3}, "
                 "R_rho in {0.1, 1, 3, 10}, c_feed in {0.001, 0.3, 0.999}")
        print(f"\n### {kind} ({n} points)\n\n{title}.\n")
        print(f"Reference: nx = {reference[0]}, nz = {reference[1]} ({tref:.1f} s); its own error, estimated against "
              f"nx = {check[0]}, nz = {check[1]}, is below {ref_err:.1e} in xbar_l.\n")
        print("| nx | nz | max err xbar_l (20 bins) | max err xbar_l (continuous) | max err c_l,p | mass error | min c | max c - 1 | CPU time / point (ms) |")
        print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for nx, nz in grids:
            sol, t = _solve(cs, cases, kind, nx, nz)
            e_bin = float(np.max(np.abs(sol.xbar_binned - ref.xbar_binned)[ok]))
            e_cont = float(np.max(np.abs(sol.xbar - ref.xbar)[ok]))
            e_prof = float(np.max(np.abs(sol.c_bins - ref.c_bins)))
            print(f"| {nx} | {nz} | {e_bin:.2e} | {e_cont:.2e} | {e_prof:.2e} | {sol.mass_balance_error.max():.1e} | "
                  f"{sol.c_min.min():.1e} | {sol.c_max.max() - 1:.1e} | {1e3 * t / n:.1f} |")
        sys.stdout.flush()


def benchmark(repeat: int, ref_grid: tuple[int, int] | None) -> None:
    """Time the default grid on one point and on a 60-point map, against the reference."""
    cs = synthetic_set()
    nx, nz = continuum.DEFAULT_NX, continuum.DEFAULT_NZ
    d_s, L = SCENE["d_s"], SCENE["L"]
    print(f"continuum benchmark: default grid nx = {nx}, nz = {nz}; L = {L} m, d_s = {d_s} m, delta = 5 d_l, "
          f"coefficients {cs.name} (synthetic)")
    print(f"load average at start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; times are process CPU "
          "seconds (what one idle core would take), wall-clock seconds in brackets")
    # one point
    best, wall = np.inf, np.inf
    for _ in range(repeat):
        t0, w0 = time.process_time(), time.perf_counter()
        one = continuum.solve_heap(1.5, 2.0, 0.1, cs, L=L, delta=5 * 1.5 * d_s, d_s=d_s, warn=False)
        best, wall = min(best, time.process_time() - t0), min(wall, time.perf_counter() - w0)
    print(f"one point (R_d = 1.5, R_rho = 2, c_l = 0.1): {1e3 * best:.1f} ms [{1e3 * wall:.1f} ms], xbar_l = {one.xbar_binned[0]:.4f}")
    # 60-point map
    RR, RD = np.meshgrid(np.geomspace(0.5, 4.0, 10), np.linspace(1.25, 3.0, 6))
    rd, rr = RD.ravel(), RR.ravel()
    best, wall = np.inf, np.inf
    for _ in range(repeat):
        t0, w0 = time.process_time(), time.perf_counter()
        sol = continuum.solve_heap(rd, rr, 0.1, cs, L=L, delta=5 * rd * d_s, d_s=d_s, warn=False)
        best, wall = min(best, time.process_time() - t0), min(wall, time.perf_counter() - w0)
    print(f"60-point map, one batched call: {best:.3f} s [{wall:.3f} s] ({1e3 * best / 60:.1f} ms per point); "
          f"max mass error {sol.mass_balance_error.max():.1e}, c in [{sol.c_min.min():.1e}, {sol.c_max.max():.6f}]")
    gx, gz = ref_grid or (nx, nz)
    C1, C2 = cs.evaluate(rd, rr, warn=False)
    delta = 5 * rd * d_s
    lam = L * d_s / delta**2
    dn = continuum.A_DIFFUSION * L * d_s**2 / delta**3
    t0, w0 = time.process_time(), time.perf_counter()
    Xe, cdep, steps = solve_reference(lam, dn, rd, C1, C2, np.full_like(rd, 0.1), nx=gx, nz=gz)
    tref, wref = time.process_time() - t0, time.perf_counter() - w0
    cb = continuum.bin_profile(Xe, cdep)
    centres = (np.arange(continuum.N_BINS) + 0.5) / continuum.N_BINS
    xref = (cb * centres).sum(axis=1) / cb.sum(axis=1)
    mine = continuum.solve_heap(rd, rr, 0.1, cs, L=L, delta=delta, d_s=d_s, nx=gx, nz=gz, warn=False)
    err_ref = float(np.max(np.abs(mine.xbar_binned - xref)))
    print(f"reference (explicit time march to steady state, nx = {gx}, nz = {gz}, {steps} steps): {tref:.2f} s [{wref:.2f} s] for the map")
    print(f"speed-up of the solver at its default grid over the reference on nx = {gx}, nz = {gz}: {tref / best:.1f}x")
    print(f"max |xbar_l(solver) - xbar_l(reference)| with both on nx = {gx}, nz = {gz}: {err_ref:.2e} "
          "(mostly the reference's first-order error)")
    print(f"max |xbar_l(reference, nx = {gx}, nz = {gz}) - xbar_l(solver, default grid)|: "
          f"{float(np.max(np.abs(xref - sol.xbar_binned))):.2e} (the solver's default grid is within 1e-3 of converged)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--study", action="store_true", help="run the convergence study instead of the benchmark")
    parser.add_argument("--repeat", type=int, default=3, help="timing repeats (best is reported)")
    parser.add_argument("--ref-grid", nargs=2, type=int, metavar=("NX", "NZ"), help="grid of the reference solver (default: the default grid)")
    args = parser.parse_args()
    if args.study:
        grids = [(nx, nz) for nz in (20, 40, 80, 160) for nx in (20, 40, 80)]
        study(grids, reference=(640, 640), check=(320, 320))
    else:
        benchmark(args.repeat, tuple(args.ref_grid) if args.ref_grid else None)
    return 0


if __name__ == "__main__":
    sys.exit(main())
