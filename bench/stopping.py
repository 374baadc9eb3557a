"""How often a run that stops itself once its class looks decided decides wrongly.

    python bench/stopping.py [--sequences 300] [--seed 1]

A heap run that stops itself (``run.stop_when``, docs/cost.md) checks after every few
dumps whether its class is decided, ``|offset| - z se > 0.015`` (rising or
sinking) or ``|offset| + z se <= 0.015`` (mixed), with the analysis' own uncertainty: the
delete-one-block jackknife over 8 time blocks of the steady deposit
(:func:`granmix.measure.centroid.jackknife_centroid`, called here on synthetic deposit
volumes). The offset of the deposit laid down in each dump interval is drawn as an AR(1)
sequence around a known truth ``mu`` (per-frame scatter ``sigma``, lag-one correlation
``phi``: ``phi = 0`` independent frames, ``phi = 0.9`` a correlation time of about 19
frames, the slow wandering ``docs/accuracy.md`` found in the demo heap). Each sequence
is checked from frame 24 (16 steady frames after an 8-frame transient) every 4 frames
up to frame 80; the first decision ends it. Printed for each rule: the fraction of
sequences decided wrongly (a class other than the truth's) and undecided at the end.

The rules compared: the jackknife uncertainty as it is; the same with the decision
required at two successive checks; that with a floor of 0.01 added in quadrature (the
rule ``run.stop_when`` uses by default, :func:`granmix.measure.control.stop_rule`); and,
for comparison, that with the jackknife error first enlarged by an
integrated-autocorrelation-time estimate (Sokal's automatic window). Nothing here is
timed; the figures are error rates.
"""

from __future__ import annotations

import argparse

import numpy as np

from granmix.core.classify import class_kind, classify_offset
from granmix.core.constants import MIXED_BAND
from granmix.measure.centroid import jackknife_centroid

CENTRES = np.array([0.25, 0.75])
TRANSIENT, FIRST, EVERY, FRAMES, BLOCKS = 8, 16, 4, 80, 8


def volumes(offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame large and total volume in two bins whose centroid is ``0.5 + offset``."""
    s = 4.0 * offsets
    v_large = np.stack([0.1 * (1 - s), 0.1 * (1 + s)], axis=1)
    return v_large, np.ones_like(v_large)


def ar1(n: int, phi: float, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """A stationary AR(1) sequence of standard deviation ``sigma``."""
    e = rng.normal(0.0, sigma * np.sqrt(1.0 - phi**2), n)
    x = np.empty(n)
    x[0] = rng.normal(0.0, sigma)
    for k in range(1, n):
        x[k] = phi * x[k - 1] + e[k]
    return x


def sokal_se(x: np.ndarray, c: float = 5.0) -> float:
    """Standard error of the mean with an integrated-autocorrelation-time estimate."""
    n = x.size
    d = x - x.mean()
    var = float(d.var())
    if n < 4 or var == 0.0:
        return float("nan")
    f = np.fft.rfft(d, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n]
    acf /= acf[0]
    tau = 1.0
    for w in range(1, n):
        tau = 1.0 + 2.0 * float(acf[1:w + 1].sum())
        if w >= c * tau:
            break
    return float(np.sqrt(var * max(tau, 1.0) / n))


def decide(offsets: np.ndarray, *, confirm: int, floor: float | None, tau: bool = False) -> str:
    """The class a self-stopping run would report for one sequence of frame offsets."""
    v_large, v_all = volumes(offsets)
    streak, count = None, 0
    for n in range(TRANSIENT + FIRST, FRAMES + 1, EVERY):
        chosen = np.arange(TRANSIENT, n)
        groups = [g for g in np.array_split(chosen, BLOCKS) if g.size]
        r = jackknife_centroid(np.array([v_large[g].sum(0) for g in groups]),
                               np.array([v_all[g].sum(0) for g in groups]), CENTRES, 1.0)
        se = r["xbar_l_se"]
        if tau:
            se = max(se, sokal_se(offsets[TRANSIENT:n]))
        if floor is not None:  # as granmix.measure.control.stop_rule
            kind = class_kind(classify_offset(r["xbar_l"] - 0.5, float(np.hypot(se, floor))))
        else:
            kind = class_kind(classify_offset(r["xbar_l"] - 0.5, se))
        if kind in ("rising", "mixed", "sinking"):
            count = count + 1 if streak == kind else 1
            streak = kind
            if count >= confirm:
                return kind
        else:
            streak, count = None, 0
    return "undecided"


def truth(mu: float) -> str:
    """The class of the true offset."""
    if abs(mu) <= MIXED_BAND:
        return "mixed"
    return "rising" if mu > 0 else "sinking"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sequences", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    rules = {"jackknife": dict(confirm=1, floor=None), "jackknife, 2 checks": dict(confirm=2, floor=None),
             "+ floor 0.01, 2 checks (stop_when default)": dict(confirm=2, floor=0.01),
             "tau-corrected + floor 0.01, 2 checks": dict(confirm=2, floor=0.01, tau=True)}
    print(f"{args.sequences} sequences per cell; wrong = decided class differs from the truth's")
    for phi in (0.0, 0.5, 0.8, 0.9):
        for name, rule in rules.items():
            cells = []
            for mu in (0.0, 0.01, 0.03, -0.03, 0.05):
                got = [decide(mu + ar1(FRAMES, phi, 0.03, rng), **rule) for _ in range(args.sequences)]  # type: ignore[arg-type]
                wrong = sum(g not in ("undecided", truth(mu)) for g in got) / len(got)
                undecided = sum(g == "undecided" for g in got) / len(got)
                cells.append(f"mu {mu:+.2f}: wrong {wrong:5.1%}, undecided {undecided:4.0%}")
            print(f"phi {phi:.1f} | {name:44s} | " + " | ".join(cells))


if __name__ == "__main__":
    main()
