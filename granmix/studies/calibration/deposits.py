"""Coefficients inferred from heap deposits: the continuum model inverted (docs/calibration.md).

The heap calibration (:mod:`granmix.studies.calibration.heap`) measures ``w_l`` in the
flowing layer and fits ``C_1``, ``C_2`` to it; the chute sets do the same in a periodic
chute. Both predict the deposits of granmix's own heaps less sorted than the DEM makes
them (docs/validation.md). This module asks the inverse question: which polynomial
surfaces ``C_1(R_d, R_rho)``, ``C_2(R_d, R_rho)`` make the continuum model
(:func:`granmix.model.continuum.solve_heap`, linear speed profile, each case's measured
flowing-layer depth) reproduce the DEM deposits' ``xbar_l`` of a set of training cases?

:func:`fit_deposits` minimises ``sum ((xbar_model - xbar_dem) / sigma)^2`` over the
surfaces' coefficients (:func:`scipy.optimize.least_squares`, forward differences),
with ``sigma^2 = se_dem^2 + floor^2``: the floor (dimensionless, an ``xbar_l`` error)
stands for the model's own structural error, so that no case with a tiny DEM error
decides the fit alone. The covariance is ``(J^T J)^-1`` scaled by ``chi2/dof`` where
that exceeds 1. Cases of the held-out widths do not enter the fit; they are its test.

With ``fit_diffusion`` the constant ``A`` of the mixture diffusion ``D = A gamma_dot
dbar^2`` is fitted too (as ``ln A``, one more parameter) and travels with the set (its
``diffusion`` block), so that every command that solves the continuum model with it uses
the same ``A``. :func:`cross_validate` measures how well such a fit predicts a mixture it
has not seen: each training point of a heap length in turn is left out, the rest refitted
and the point predicted.

The result is an *effective* law: the segregation flux a continuum heap needs to build
the DEM's deposits, not a measured segregation velocity. Its ``c_l`` validity is the
training feeds' range, the only concentrations the deposits inform.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from granmix.core.errors import ConfigError, ModelError

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np
    import pandas as pd

    from granmix.model.coefficients import CoefficientSet

#: Columns of the per-case table :func:`fit_deposits` returns.
CASE_COLUMNS: tuple[str, ...] = ("case", "role", "scene", "R_d", "R_rho", "c_l", "width_m", "delta_m", "delta_source",
                                 "d_s_m", "q_m2_s", "xbar_l_dem", "xbar_l_dem_se", "xbar_l_start", "xbar_l_fit",
                                 "residual", "pull", "xbar_l_cv", "residual_cv")
#: Default model-error floor added in quadrature to each DEM error (dimensionless ``xbar_l``).
DEFAULT_FLOOR = 0.01


@dataclass(frozen=True)
class DepositFit:
    """What :func:`fit_deposits` found.

    Attributes
    ----------
    C_1, C_2 : (I, J) ndarray
        Coefficient matrices of ``sum_ij a_ij (ln R_d)^i (ln R_rho)^j`` (dimensionless).
    covariance : (2 I J, 2 I J) ndarray
        Their covariance, ``C_1``'s terms first, row-major (dimensionless squared).
    chi2, dof : float, int
        Weighted sum of squares at the minimum over the training cases and its degrees of freedom.
    floor : float
        Model-error floor used in the weights (dimensionless ``xbar_l``).
    cases : pandas.DataFrame
        One row per case (:data:`CASE_COLUMNS`): role ``train`` or ``held-out``, the
        start set's and the fit's ``xbar_l``, the residual (fit - DEM) and its pull; the
        table is itself an input :func:`deposit_cases` reads.
    evaluations : int
        Continuum solves of the training batch spent.
    A, A_se : float or None
        The fitted diffusion constant and its error (dimensionless; ``None`` unless fitted).
    """

    C_1: "np.ndarray"
    C_2: "np.ndarray"
    covariance: "np.ndarray"
    chi2: float
    dof: int
    floor: float
    cases: "pd.DataFrame"
    evaluations: int
    A: float | None = None
    A_se: float | None = None

    @property
    def diffusion(self) -> dict[str, float] | None:
        """The ``diffusion`` block of the set this fit makes (``None`` unless ``A`` was fitted)."""
        return None if self.A is None else {"A": float(self.A), "A_se": float(self.A_se or 0.0)}

    def rms(self, role: str) -> float:
        """RMS of (fit - DEM) ``xbar_l`` over the cases of one role with a DEM result (NaN if none)."""
        import numpy as np

        r = self.cases.loc[self.cases["role"] == role, "residual"].to_numpy(float)
        r = r[np.isfinite(r)]  # a held-out case may have no DEM result
        return float(np.sqrt(np.mean(r**2))) if r.size else float("nan")


_NUMERIC = ("R_d", "R_rho", "c_l", "width_m", "delta_m", "d_s_m", "q_m2_s", "xbar_l_dem", "xbar_l_dem_se")


def _numeric_cases(cases: "pd.DataFrame", source: str) -> "pd.DataFrame":
    """The table with its numeric columns as floats; a missing column or a cell that is not a
    number is refused, naming the case, the column and the cell."""
    import pandas as pd

    need = ("case", *_NUMERIC)
    missing = [c for c in need if c not in cases.columns]
    if missing:
        raise ConfigError(f"{source}: no column {missing[0]!r}; allowed: a cases.csv `granmix validate` wrote "
                          f"(columns {', '.join(need)})")
    out = cases.reset_index(drop=True).copy()
    for col in _NUMERIC:
        v = pd.to_numeric(out[col], errors="coerce")
        bad = v.isna() & out[col].notna()
        if bad.any():
            i = int(bad.to_numpy().nonzero()[0][0])
            raise ConfigError(f"{source}: case {out['case'].iloc[i]}: {col} = {out[col].iloc[i]!r}; allowed: a number")
        out[col] = v.astype(float)
    dup = out["case"].duplicated()
    if dup.any():
        raise ConfigError(f"{source}: case {out['case'][dup].iloc[0]} appears twice; allowed: one row per case "
                          "(read a validation table with deposit_cases)")
    return out


def _check_values(cases: "pd.DataFrame", held: "np.ndarray", source: str) -> None:
    """Refuse values no case may have, and DEM results a training case must have."""
    import numpy as np

    def refuse(mask: np.ndarray, col: str, allowed: str) -> None:
        if mask.any():
            i = int(np.flatnonzero(mask)[0])
            raise ConfigError(f"{source}: case {cases['case'].iloc[i]}: {col} = {float(cases[col].iloc[i])!r}; "
                              f"allowed: {allowed}")

    for col, lo in (("R_d", 1.0), ("R_rho", 0.0), ("width_m", 0.0), ("delta_m", 0.0), ("d_s_m", 0.0), ("q_m2_s", 0.0)):
        v = cases[col].to_numpy(float)
        refuse(~np.isfinite(v) | (v < lo) | ((v == lo) & (lo == 0.0)), col, f"a finite value {'>=' if lo else '>'} {lo:g}")
    v = cases["c_l"].to_numpy(float)
    refuse(~np.isfinite(v) | (v < 0.0) | (v > 1.0), "c_l", "0 to 1")
    x, se = cases["xbar_l_dem"].to_numpy(float), cases["xbar_l_dem_se"].to_numpy(float)
    refuse(~held & (~np.isfinite(x) | (x < 0.0) | (x > 1.0)), "xbar_l_dem", "0 to 1 for a training case")
    refuse(held & np.isfinite(x) & ((x < 0.0) | (x > 1.0)), "xbar_l_dem", "0 to 1, or empty for a held-out case")
    refuse(~held & (~np.isfinite(se) | (se < 0.0)), "xbar_l_dem_se", "a finite value >= 0 for a training case")


def _held_out(cases: "pd.DataFrame", held_out_widths: Sequence[float], source: str) -> "np.ndarray":
    """Mask of the held-out cases; a table whose own roles hold out other cases is refused."""
    import numpy as np

    widths = cases["width_m"].to_numpy(float)
    held = np.zeros(len(cases), bool)
    for w in held_out_widths:
        hit = np.isclose(widths, float(w), rtol=1e-6, atol=0.0)
        if not hit.any():
            raise ConfigError(f"{source}: held-out width {w!r} m: no case has it; allowed: "
                              f"{', '.join(f'{v:g}' for v in sorted(set(widths)))}")
        held |= hit
    if "role" in cases.columns:
        said = (cases["role"] == "held-out").to_numpy()
        differ = said != held
        if differ.any():
            i = int(np.flatnonzero(differ)[0])
            own = ", ".join(f"{v:g}" for v in sorted(set(widths[said]))) or "none"
            raise ConfigError(f"{source}: case {cases['case'].iloc[i]} has role {cases['role'].iloc[i]!r} in the table "
                              f"but is {'held out' if held[i] else 'a training case'} here; allowed: the table's own "
                              f"held-out widths ({own} m)")
    return held


def _check_rank(train: "pd.DataFrame", shape: tuple[int, int], source: str) -> None:
    """Refuse training points that cannot determine a surface of ``shape``."""
    import numpy as np

    from granmix.model.coefficients import log_basis

    pts = train[["R_d", "R_rho"]].drop_duplicates().to_numpy(float)
    rank = int(np.linalg.matrix_rank(log_basis(pts[:, 0], pts[:, 1], shape)))
    if rank < shape[0] * shape[1]:
        raise ConfigError(f"{source}: the {len(pts)} distinct (R_d, R_rho) points of the training cases determine "
                          f"{rank} of the {shape[0] * shape[1]} terms of a surface of degree {shape[0] - 1} in ln R_d "
                          f"and {shape[1] - 1} in ln R_rho; allowed: points that span both ratios (or lower degrees)")


def predict_xbar(cases: "pd.DataFrame", coefficients: "CoefficientSet", *, nx: int | None = None,
                 nz: int | None = None) -> "np.ndarray":
    """The continuum model's ``xbar_l`` of each case (linear profile, the case's ``delta_m``).

    Cases are solved in batches of one heap length, small diameter and feed rate.
    """
    import numpy as np

    from granmix.model import continuum

    out = np.full(len(cases), np.nan)
    for (L, d_s, q), g in cases.groupby(["width_m", "d_s_m", "q_m2_s"], sort=False):
        pos = cases.index.get_indexer(g.index)
        sol = continuum.solve_heap(g["R_d"].to_numpy(float), g["R_rho"].to_numpy(float), g["c_l"].to_numpy(float),
                                   coefficients, L=float(L), delta=g["delta_m"].to_numpy(float), d_s=float(d_s),
                                   q=float(q), warn=False, nx=continuum.DEFAULT_NX if nx is None else nx,
                                   nz=continuum.DEFAULT_NZ if nz is None else nz)
        out[pos] = 0.5 + sol.offset
    return out


def polynomial_set(C_1: "np.ndarray", C_2: "np.ndarray", *, name: str = "deposit-fit",
                   provenance: Mapping[str, str] | None = None, validity: Any = None,
                   covariance: tuple["np.ndarray", ...] | None = None,
                   diffusion: Mapping[str, float] | None = None) -> "CoefficientSet":
    """A polynomial :class:`~granmix.model.coefficients.CoefficientSet` of two coefficient matrices
    (and, optionally, the diffusion constant it was fitted with, ``{"A": ...}``, dimensionless)."""
    from granmix.model.coefficients import CoefficientSet, Validity

    prov = dict(provenance or {"source": "deposit fit", "method": "continuum model inverted on heap deposits",
                               "date": "1970-01-01", "engine": "none", "scene": "none"})
    val = validity or Validity((1.0, 10.0), (1e-3, 1e3), (0.0, 1.0))
    return CoefficientSet.polynomial(C_1, C_2, prov, val, name=name, covariance=covariance, diffusion=diffusion)


def project_start(start: "CoefficientSet", cases: "pd.DataFrame", shape: tuple[int, int]) -> "np.ndarray":
    """Start coefficients: the start set's ``C_1``, ``C_2`` at the cases' ratios, least-squares
    projected on the polynomial basis of ``shape`` (``C_1``'s terms, then ``C_2``'s)."""
    import numpy as np

    from granmix.model.coefficients import log_basis

    pts = cases[["R_d", "R_rho"]].drop_duplicates().to_numpy(float)
    C1, C2 = start.evaluate(pts[:, 0], pts[:, 1], warn=False)
    B = log_basis(pts[:, 0], pts[:, 1], shape)
    a1 = np.linalg.lstsq(B, np.asarray(C1, float), rcond=None)[0]
    a2 = np.linalg.lstsq(B, np.asarray(C2, float), rcond=None)[0]
    return np.concatenate([a1, a2])


def fit_deposits(cases: "pd.DataFrame", start: "CoefficientSet", *, shape: tuple[int, int] = (2, 2),
                 floor: float = DEFAULT_FLOOR, held_out_widths: Sequence[float] = (), source: str = "cases",
                 fit_diffusion: bool = False, nx: int | None = None, nz: int | None = None) -> DepositFit:
    """Fit polynomial surfaces so that the continuum model reproduces the training deposits.

    Parameters
    ----------
    cases : pandas.DataFrame
        One row per heap case with ``case, R_d, R_rho, c_l, width_m`` (m), ``delta_m`` (m),
        ``d_s_m`` (m), ``q_m2_s`` (m^2/s), ``xbar_l_dem`` and ``xbar_l_dem_se``.
    start : CoefficientSet
        Where the search starts (projected on the polynomial basis, :func:`project_start`).
    shape : (I, J)
        Powers ``i < I`` of ``ln R_d`` and ``j < J`` of ``ln R_rho`` of both surfaces.
    floor : float
        Model-error floor added in quadrature to each DEM error (dimensionless, >= 0).
    held_out_widths : sequence of float
        Heap lengths (m) whose cases are held out of the fit and only predicted.
    source : str
        Name of the table, for messages.
    fit_diffusion : bool
        Fit the diffusion constant ``A`` as well (as ``ln A``, from the start set's ``A``
        or the model's 0.042); the fitted set carries it.
    nx, nz : int, optional
        The continuum grid (default: the solver's).

    Raises
    ------
    ConfigError
        For a bad table, a bad shape or floor, a held-out width no case has, or fewer
        training cases than the fit has coefficients plus two.
    """
    import numpy as np
    import pandas as pd
    from scipy.optimize import least_squares

    cases = _numeric_cases(cases, source)
    I, J = (int(v) for v in shape)
    if I < 1 or J < 1:
        raise ConfigError(f"{source}: surface shape {shape!r}; allowed: at least one power of each ratio (I, J >= 1)")
    if not (np.isfinite(floor) and floor >= 0.0):
        raise ConfigError(f"{source}: floor = {floor!r}; allowed: a finite value >= 0")
    held = _held_out(cases, held_out_widths, source)
    _check_values(cases, held, source)
    train = cases[~held]
    k = 2 * I * J
    n_par = k + int(bool(fit_diffusion))
    if len(train) < n_par + 2:
        raise ConfigError(f"{source}: {len(train)} training cases for {n_par} parameters; allowed: at least {n_par + 2}")
    _check_rank(train, (I, J), source)
    sigma = np.sqrt(train["xbar_l_dem_se"].to_numpy(float) ** 2 + floor**2)
    if not (sigma > 0).all():
        raise ConfigError(f"{source}: a training case has neither an error nor a floor; allowed: floor > 0 "
                          "or every xbar_l_dem_se > 0")
    y = train["xbar_l_dem"].to_numpy(float)
    count = [0]

    def law(p: np.ndarray) -> "CoefficientSet":
        return polynomial_set(p[: k // 2].reshape(I, J), p[k // 2: k].reshape(I, J),
                              diffusion={"A": float(np.exp(p[k]))} if fit_diffusion else None)

    def residuals(p: np.ndarray) -> np.ndarray:
        count[0] += 1
        return (predict_xbar(train, law(p), nx=nx, nz=nz) - y) / sigma

    p0 = project_start(start, train, (I, J))
    if fit_diffusion:
        from granmix.model.continuum import diffusion_constant

        p0 = np.r_[p0, np.log(diffusion_constant(start))]
    res = least_squares(residuals, p0, diff_step=1e-3, x_scale="jac")
    if not res.success:
        raise ModelError(f"{source}: the deposit fit did not converge ({res.message}, {res.nfev} evaluations)")
    chi2, dof = float(np.sum(res.fun**2)), len(train) - n_par
    full = np.linalg.pinv(res.jac.T @ res.jac) * max(1.0, chi2 / dof)
    cov = full[:k, :k]
    A = float(np.exp(res.x[k])) if fit_diffusion else None
    A_se = float(A * np.sqrt(full[k, k])) if A is not None else None  # from the error of ln A
    fitted = law(res.x)
    kept = [c for c in CASE_COLUMNS if c not in ("role", "xbar_l_start", "xbar_l_fit", "residual", "pull")]
    table = pd.DataFrame({c: cases[c] if c in cases else "" for c in kept})
    table.insert(1, "role", np.where(held, "held-out", "train"))
    table["xbar_l_start"] = predict_xbar(cases, law(p0), nx=nx, nz=nz)
    table["xbar_l_fit"] = predict_xbar(cases, fitted, nx=nx, nz=nz)
    table["residual"] = table["xbar_l_fit"] - table["xbar_l_dem"]
    table["pull"] = table["residual"] / np.sqrt(table["xbar_l_dem_se"] ** 2 + floor**2)
    table["xbar_l_cv"] = table["residual_cv"] = np.nan
    return DepositFit(res.x[: k // 2].reshape(I, J), res.x[k // 2: k].reshape(I, J), cov, chi2, dof, float(floor),
                      table[list(CASE_COLUMNS)], count[0], A, A_se)


def _point_keys(cases: "pd.DataFrame") -> "pd.Series":
    """One key per mixture and heap length: ``width_m, R_d, R_rho, c_l`` (repeats and scenes share it)."""
    return cases[["width_m", "R_d", "R_rho", "c_l"]].round(6).astype(str).agg("|".join, axis=1)


def _fold(args: tuple[Any, ...]) -> "np.ndarray":
    """One cross-validation fold: refit without the point, predict the point (a process pool's task)."""
    cases, left_out, start, kwargs = args
    import numpy as np

    fit = fit_deposits(cases[~left_out].reset_index(drop=True), start, **kwargs)
    law = polynomial_set(fit.C_1, fit.C_2, diffusion=fit.diffusion)
    return np.asarray(predict_xbar(cases[left_out].reset_index(drop=True), law, nx=kwargs.get("nx"),
                                   nz=kwargs.get("nz")), float)


def cross_validate(cases: "pd.DataFrame", fit: DepositFit, *, widths: Sequence[float], source: str = "cases",
                   jobs: int = 1, nx: int | None = None, nz: int | None = None) -> "pd.DataFrame":
    """Leave-one-point-out predictions of the training cases of some heap lengths.

    For each training mixture (``R_d, R_rho, c_l``) of each of ``widths`` (m) in turn, all
    its cases (repeats and scenes alike) leave the table, the fit is repeated on the rest
    with ``fit``'s settings (its surfaces' shape, its floor, its held-out cases, whether it
    fitted ``A``; started from its law), and the mixture is predicted. The
    result is ``fit.cases`` with ``xbar_l_cv`` (the prediction) and ``residual_cv`` (it
    minus the DEM) filled for those cases: how well the fit predicts a mixture it has not
    seen at that length.

    Parameters
    ----------
    cases : pandas.DataFrame
        The table ``fit`` was made from.
    fit : DepositFit
        The fit on all of it (its settings are repeated, its law is each fold's start).
    widths : sequence of float
        Heap lengths (m) whose training points are left out one at a time.
    nx, nz : int, optional
        The continuum grid, as given to :func:`fit_deposits` for ``fit``.
    source : str
        Name of the table, for messages.
    jobs : int
        Folds run at once (processes; >= 1).

    Raises
    ------
    ConfigError
        For a width without training cases, or ``jobs`` below 1.
    """
    import numpy as np

    if isinstance(jobs, bool) or int(jobs) != jobs or jobs < 1:
        raise ConfigError(f"{source}: jobs = {jobs!r}; allowed: an integer >= 1")
    table = _numeric_cases(cases, source)
    out = fit.cases.copy()
    train = (out["role"] == "train").to_numpy()
    keys = _point_keys(table)
    folds = []
    for w in widths:
        at = np.isclose(table["width_m"].to_numpy(float), float(w), rtol=1e-6, atol=0.0) & train
        if not at.any():
            have = ", ".join(f"{v:g}" for v in sorted(set(table.loc[train, "width_m"]))) or "none"
            raise ConfigError(f"{source}: cross-validation width {w!r} m: no training case has it; allowed: {have}")
        folds += [(keys == k).to_numpy() for k in sorted(set(keys[at]))]
    start = polynomial_set(fit.C_1, fit.C_2, diffusion=fit.diffusion)
    held = tuple(sorted(set(out.loc[~train, "width_m"].astype(float))))
    kwargs = {"shape": fit.C_1.shape, "floor": fit.floor, "held_out_widths": held, "source": source,
              "fit_diffusion": fit.A is not None, "nx": nx, "nz": nz}
    tasks = [(table, m, start, kwargs) for m in folds]
    if jobs == 1 or len(tasks) == 1:
        preds = [_fold(t) for t in tasks]
    else:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=int(jobs)) as pool:
            preds = list(pool.map(_fold, tasks))
    cv = np.full(len(out), np.nan)
    for m, p in zip(folds, preds):
        cv[m] = p
    out["xbar_l_cv"] = cv
    out["residual_cv"] = out["xbar_l_cv"] - out["xbar_l_dem"]
    return out


def cv_rms(cases: "pd.DataFrame") -> tuple[float, int]:
    """RMS of the cross-validated residuals of a fit's table and how many cases have one."""
    import numpy as np

    r = cases["residual_cv"].to_numpy(float) if "residual_cv" in cases else np.array([])
    r = r[np.isfinite(r)]
    return (float(np.sqrt(np.mean(r**2))) if r.size else float("nan")), int(r.size)


def build_deposit_set(fit: DepositFit, *, name: str, cases_name: str, start_name: str, held_out_widths: Sequence[float],
                      date: str | None = None) -> "CoefficientSet":
    """The deposit-inferred coefficient set, with its provenance and validity.

    Validity: the training cases' ``R_d``, ``R_rho`` and feed ``c_l`` spans. The whole
    covariance is kept: the blocks of ``C_1`` and ``C_2`` and their cross-covariance. A
    fitted diffusion constant travels as the set's ``diffusion`` block; where
    ``fit.cases`` holds cross-validated predictions (:func:`cross_validate`), their RMS per
    heap length goes into the notes and the lengths into the regenerate command.
    """
    import datetime as dt

    import numpy as np

    from granmix.model.coefficients import Validity
    from granmix.studies.calibration.build import relative_to_cwd

    tr = fit.cases[fit.cases["role"] == "train"]
    validity = Validity((float(tr["R_d"].min()), float(tr["R_d"].max())), (float(tr["R_rho"].min()), float(tr["R_rho"].max())),
                        (float(tr["c_l"].min()), float(tr["c_l"].max())))
    I, J = fit.C_1.shape
    k = I * J
    ho = fit.cases[fit.cases["role"] == "held-out"]
    held = (f"held-out widths {', '.join(f'{w:g}' for w in held_out_widths)} m: RMS {fit.rms('held-out'):.4f} over "
            f"{len(ho)} cases" if held_out_widths else "no case held out")
    measured = int((tr["delta_source"] == "measured").sum()) if "delta_source" in tr else 0
    with np.errstate(invalid="ignore", divide="ignore"):  # a term the cases do not inform has no variance
        corr = fit.covariance[:k, k:] / np.sqrt(np.outer(np.diag(fit.covariance)[:k], np.diag(fit.covariance)[k:]))
    src = relative_to_cwd(cases_name)
    fitted_A = ("" if fit.A is None else
                f"The diffusion constant A of D = A gamma_dot dbar^2 was fitted with them: A = {fit.A:.3f} +- "
                f"{fit.A_se or 0.0:.3f} (the model's 0.042 without the fit). ")
    done = fit.cases["xbar_l_cv"].notna()
    cross_validated = sorted(set(fit.cases.loc[done, "width_m"].astype(float)))
    cv = []
    for w in cross_validated:
        r, n = cv_rms(fit.cases[np.isclose(fit.cases["width_m"].to_numpy(float), w)])
        cv.append(f"leave-one-point-out at {w:g} m (each mixture of that length refitted without it and predicted): "
                  f"RMS {r:.4f} over {n} cases")
    prov = {
        "source": f"granmix heap deposits, {len(tr)} training cases of {src} (widths "
                  f"{', '.join(f'{w:g}' for w in sorted(set(tr['width_m'])))} m)",
        "method": (
            "The continuum heap model (linear speed profile, each case's flowing-layer depth as its validation table "
            f"records it: measured for {measured} of the {len(tr)} training cases, the model's 5 d_l otherwise) inverted: "
            f"polynomial surfaces of degree {I - 1} in ln R_d and {J - 1} in ln R_rho"
            + (" and the mixture diffusion constant A" if fit.A is not None else "")
            + " fitted by nonlinear least squares "
            "so that the model's xbar_l matches the DEM deposits' (granmix calibrate fit-deposits), weights "
            f"1/(se_dem^2 + {fit.floor:g}^2), covariance (J^T J)^-1 scaled by chi2/dof where above 1. An effective law: "
            "the segregation flux a continuum heap needs to build the DEM deposits, not a measured segregation velocity."
        ),
        "date": date or dt.date.today().isoformat(),
        "engine": "LIGGGHTS-PUBLIC 3.8.0 (Debian package liggghts, Open MPI)",
        "scene": "granmix heap presets " + ", ".join(sorted({str(v) for v in tr["scene"] if str(v) not in ("", "nan")}))
                 + " (the training cases' scene column, with their overrides)",
        "notes": (
            f"Fit: chi2 = {fit.chi2:.1f} over {fit.dof} degrees of freedom, RMS(model - DEM) {fit.rms('train'):.4f} over "
            f"the {len(tr)} training cases; {held}. " + "".join(f"{c[0].upper()}{c[1:]}. " for c in cv) + fitted_A
            + "The covariance is kept whole: both surfaces' blocks and their "
            f"cross-covariance (C_12_cov; correlations of C_1's with C_2's coefficients up to {np.nanmax(np.abs(corr)):.2f} "
            "in magnitude). "
            f"Regenerate: granmix calibrate fit-deposits {src} -o {name}.yaml --start {start_name}"
            + "".join(f" --hold-out-width {w:g}" for w in held_out_widths)
            + (" --fit-diffusion" if fit.A is not None else "")
            + "".join(f" --cross-validate-width {w:g}" for w in cross_validated)
            + (f" --degree-R-d {I - 1}" if I != 2 else "") + (f" --degree-R-rho {J - 1}" if J != 2 else "")
            + (f" --floor {fit.floor:g}" if fit.floor != DEFAULT_FLOOR else "") + "."
        ),
    }
    cov = (fit.covariance[:k, :k], fit.covariance[k:, k:], fit.covariance[:k, k:])
    return polynomial_set(fit.C_1, fit.C_2, name=name, provenance=prov, validity=validity,
                          covariance=tuple(np.asarray(c) for c in cov), diffusion=fit.diffusion)


def deposit_cases(path: str) -> "pd.DataFrame":
    """The DEM side of every case of a ``cases.csv`` (one row per case), with the depth its
    prediction uses (the measured one, else the model's ``5 d_l`` fallback the table recorded).

    A validation table holds one row per case and set; the DEM side must be the same in
    each of a case's rows.
    """
    from granmix.core.io import read_csv_table

    cols = ("case", *_NUMERIC)
    table = read_csv_table(path, cols, what="validation table", writer="a cases.csv `granmix validate` wrote",
                           dtype={"case": str})
    dem = [c for c in cols if c != "case"] + [c for c in ("delta_source", "role") if c in table.columns]
    for col in dem:
        n = table.groupby("case")[col].nunique(dropna=False)
        if (n > 1).any():
            raise ConfigError(f"{path}: case {n[n > 1].index[0]}: {col} differs between its rows; allowed: one DEM "
                              "result per case")
    return table.drop_duplicates("case", keep="first").reset_index(drop=True)
