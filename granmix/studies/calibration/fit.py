"""Fits of one calibration: ``C_1, C_2`` per point, and surfaces of them over ``(ln R_d, ln R_rho)``.

Physics brief §3 and §7. The dimensionless ``y = w_l / (gamma_dot d_s)`` of all
selected bins of a point (:func:`granmix.measure.layer.select_bins`) are fitted to
``(1 - c_l)(C_1 + C_2 c_l)`` by weighted linear least squares (:func:`fit_point`,
:func:`fit_table`), which is exact because the model is linear in ``C_1, C_2``; an added
cubic term and the residuals' trend with the shear rate test the form. The point values
are smoothed over ``(ln R_d, ln R_rho)`` by a weighted polynomial (:func:`fit_surfaces`)
and checked against every point, held-out point and seed repeat
(:func:`surface_checks`, :func:`seed_checks`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from granmix.core.errors import AnalysisError, ConfigError
from granmix.model.coefficients import log_basis

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd


@dataclass(frozen=True)
class PointFit:
    """Weighted least-squares fit of ``y = (1 - c)(C_1 + C_2 c)`` at one (R_d, R_rho).

    Attributes
    ----------
    C_1, C_2 : float
        Fitted coefficients (dimensionless).
    cov : (2, 2) ndarray
        Their covariance from the bin errors alone.
    chi2 : float
        Weighted sum of squared residuals.
    dof : int
        Bins minus 2.
    scale : float
        ``sqrt(max(1, chi2 / dof))``: the factor applied to the errors when the scatter
        exceeds the bin errors.
    n : int
        Bins fitted.
    c_range : tuple of float
        Smallest and largest local ``c_l`` fitted.
    cubic_C_3, cubic_C_3_se : float
        Coefficient of an added ``(1 - c) c^2`` term and its error: a test of the
        quadratic form (``|C_3| / se`` well above 2 means the data need more than it).
    cubic_delta_chi2 : float
        Drop in chi^2 when that term is added.
    """

    C_1: float
    C_2: float
    cov: np.ndarray
    chi2: float
    dof: int
    scale: float
    n: int
    c_range: tuple[float, float]
    cubic_C_3: float
    cubic_C_3_se: float
    cubic_delta_chi2: float

    @property
    def C_1_se(self) -> float:
        """Stated error of ``C_1``: the covariance's, scaled by :attr:`scale`."""
        return float(self.scale * math.sqrt(self.cov[0, 0]))

    @property
    def C_2_se(self) -> float:
        """Stated error of ``C_2``: the covariance's, scaled by :attr:`scale`."""
        return float(self.scale * math.sqrt(self.cov[1, 1]))

    @property
    def chi2_dof(self) -> float:
        """chi^2 per degree of freedom (NaN without degrees of freedom)."""
        return self.chi2 / self.dof if self.dof > 0 else math.nan

    @property
    def p_value(self) -> float:
        """Probability of a chi^2 at least this large if the form and the errors were right."""
        from scipy.stats import chi2 as chi2_dist

        return float(chi2_dist.sf(self.chi2, self.dof)) if self.dof > 0 else math.nan

    def predict(self, c_l: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Model ``y`` at ``c_l`` and its stated error (from the scaled covariance)."""
        c = np.asarray(c_l, dtype=float)
        X = np.stack([(1.0 - c), (1.0 - c) * c], axis=-1)
        y = X @ np.array([self.C_1, self.C_2])
        var = np.einsum("...i,ij,...j->...", X, self.cov * self.scale**2, X)
        return y, np.sqrt(var)


def _wls(X: np.ndarray, y: np.ndarray, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    w = 1.0 / sigma
    A = X * w[:, None]
    b = y * w
    cov = np.linalg.inv(A.T @ A)
    beta = cov @ (A.T @ b)
    chi2 = float(np.sum(((X @ beta - y) * w) ** 2))
    return beta, cov, chi2


def fit_point(
    c_l: np.ndarray,
    y: np.ndarray,
    y_se: np.ndarray,
    c_l_se: np.ndarray | None = None,
) -> PointFit:
    """Fit ``y = (1 - c)(C_1 + C_2 c)`` by weighted linear least squares.

    Parameters
    ----------
    c_l : (N,) ndarray
        Local large-particle volume concentrations of the bins.
    y : (N,) ndarray
        Measured ``w_l / (gamma_dot d_s)`` (dimensionless).
    y_se : (N,) ndarray
        Standard errors of ``y``; the weights are ``1 / y_se^2``.
    c_l_se : (N,) ndarray, optional
        Standard errors of ``c_l``; when given they are added to ``y_se`` through the
        model's slope (effective variance, two passes).

    Returns
    -------
    PointFit

    Examples
    --------
    >>> c = np.linspace(0.1, 0.9, 9)
    >>> f = fit_point(c, (1 - c) * (0.1 - 0.2 * c), np.full(9, 0.01))
    >>> round(f.C_1, 6), round(f.C_2, 6), f.dof
    (0.1, -0.2, 7)
    """
    c = np.asarray(c_l, dtype=float)
    yv = np.asarray(y, dtype=float)
    s = np.asarray(y_se, dtype=float)
    if not (c.ndim == yv.ndim == s.ndim == 1 and c.shape == yv.shape == s.shape):
        raise AnalysisError(f"c_l, y and y_se must be (N,) arrays of one length; got {c.shape}, {yv.shape}, {s.shape}")
    if c.size < 2:
        raise AnalysisError(f"a fit of C_1 and C_2 needs at least 2 bins; got {c.size}")
    if np.any(~(s > 0)) or np.any(~np.isfinite(yv)) or np.any(~np.isfinite(c)):
        raise AnalysisError("every bin needs a finite c_l and y and a positive finite error")
    X = np.stack([1.0 - c, (1.0 - c) * c], axis=1)
    sigma = s
    beta, cov, chi2 = _wls(X, yv, sigma)
    if c_l_se is not None:
        cse = np.nan_to_num(np.asarray(c_l_se, dtype=float))
        for _ in range(2):
            slope = -beta[0] + beta[1] * (1.0 - 2.0 * c)
            sigma = np.sqrt(s**2 + (slope * cse) ** 2)
            beta, cov, chi2 = _wls(X, yv, sigma)
    dof = c.size - 2
    scale = math.sqrt(max(1.0, chi2 / dof)) if dof > 0 else 1.0
    if c.size >= 4:
        X3 = np.column_stack([X, (1.0 - c) * c**2])
        b3, cov3, chi2_3 = _wls(X3, yv, sigma)
        c3, c3_se, dchi = float(b3[2]), float(math.sqrt(cov3[2, 2]) * math.sqrt(max(1.0, chi2_3 / (c.size - 3)))), chi2 - chi2_3
    else:
        c3, c3_se, dchi = math.nan, math.nan, math.nan
    return PointFit(float(beta[0]), float(beta[1]), cov, chi2, dof, scale, int(c.size),
                    (float(c.min()), float(c.max())), c3, c3_se, float(dchi))


def fit_table(table: "pd.DataFrame", *, c_l_errors: bool = True) -> "pd.DataFrame":
    """Fit every (role, R_d, R_rho, seed group) of a selected table; one row per fit.

    Rows of role ``fit`` and ``held_out`` are fitted per point over their seeds;
    ``repeat`` rows are fitted on their own per point, to compare with the ``fit`` row
    of the same point.

    Returns
    -------
    pandas.DataFrame
        Columns ``role, R_d, R_rho, n, C_1, C_1_se, C_2, C_2_se, cov_12, chi2, dof,
        chi2_dof, p_value, scale, c_min, c_max, C_3, C_3_se, delta_chi2, shear_trend,
        shear_trend_se`` (the last two from :func:`_shear_trend`); a table with an
        ``inertial_number`` column (the heap's layer) adds ``C_I, C_I_se, delta_chi2_I``
        (:func:`_inertial_term`).
    """
    import pandas as pd

    out = []
    for (role, R_d, R_rho), g in table.groupby(["role", "R_d", "R_rho"], sort=True):
        if len(g) < 3:
            continue
        f = fit_point(g["c_l"].to_numpy(), g["y_fit"].to_numpy(), _fit_se(g),
                      g["c_l_se"].to_numpy() if c_l_errors else None)
        trend, trend_se = _shear_trend(f, g)
        inertial = _inertial_term(g) if "inertial_number" in g else {}
        out.append({
            "role": role, "R_d": R_d, "R_rho": R_rho, "n": f.n,
            "C_1": f.C_1, "C_1_se": f.C_1_se, "C_2": f.C_2, "C_2_se": f.C_2_se,
            "cov_12": float(f.cov[0, 1] * f.scale**2), "chi2": f.chi2, "dof": f.dof, "chi2_dof": f.chi2_dof,
            "p_value": f.p_value, "scale": f.scale, "c_min": f.c_range[0], "c_max": f.c_range[1],
            "C_3": f.cubic_C_3, "C_3_se": f.cubic_C_3_se, "delta_chi2": f.cubic_delta_chi2,
            "shear_trend": trend, "shear_trend_se": trend_se, **inertial,
        })
    return pd.DataFrame(out)


def _fit_se(g: "pd.DataFrame") -> np.ndarray:
    """The errors a fit weights the bins by: ``y_fit_se`` of
    :func:`granmix.measure.layer.select_bins` (the measured ``y_se`` unless flux weights
    were asked), ``y_se`` for a table selected otherwise."""
    return g["y_fit_se" if "y_fit_se" in g else "y_se"].to_numpy(dtype=float)


#: Reference inertial number of the form test's ``ln(I / I_REF)`` term (dimensionless).
I_REF = 0.1


def _inertial_term(g: "pd.DataFrame") -> dict[str, float]:
    """The form test of an inertial-number term, for tables that carry ``inertial_number``
    (the heap's layer): ``y = (1 - c)(C_1 + C_2 c + C_I ln(I / I_REF))`` fitted with the
    bins' errors; ``C_I``, its error (scaled by ``sqrt(max(1, chi2 / dof))`` as the point
    fit's) and ``delta_chi2_I``, the drop in chi^2 against the fit without it (bin errors
    alone, as ``chi2``). ``C_I < 0``: ``w_l / (gamma_dot d_s)`` falls as ``I`` grows, that
    is towards the free surface. NaN with fewer than four bins, a non-positive ``I``, or an
    ``I`` that the two other terms already span (constant, say).
    """
    nan = {"C_I": math.nan, "C_I_se": math.nan, "delta_chi2_I": math.nan}
    c = g["c_l"].to_numpy(dtype=float)
    inertial = g["inertial_number"].to_numpy(dtype=float)
    if c.size < 4 or not np.all(inertial > 0):
        return nan
    y, se = g["y_fit"].to_numpy(dtype=float), _fit_se(g)
    X2 = np.stack([1.0 - c, (1.0 - c) * c], axis=1)
    X3 = np.column_stack([X2, (1.0 - c) * np.log(inertial / I_REF)])
    if np.linalg.matrix_rank(X3 / se[:, None]) < 3:  # I constant, or in step with c_l
        return nan
    _, _, chi2_2 = _wls(X2, y, se)
    b3, cov3, chi2_3 = _wls(X3, y, se)
    scale = math.sqrt(max(1.0, chi2_3 / (c.size - 3)))
    return {"C_I": float(b3[2]), "C_I_se": float(scale * math.sqrt(cov3[2, 2])), "delta_chi2_I": float(chi2_2 - chi2_3)}


def _shear_trend(f: PointFit, g: "pd.DataFrame") -> tuple[float, float]:
    """Slope of the fit residuals against ``ln gamma_dot`` (weighted), and its error.

    The model makes ``w_l`` proportional to the local shear rate; a residual slope well
    beyond its error says ``w_l / (gamma_dot d_s)`` also depends on the shear rate (or on
    what goes with it: depth, pressure, inertial number).
    """
    y_hat, _ = f.predict(g["c_l"].to_numpy())
    r = g["y_fit"].to_numpy() - y_hat
    x = np.log(g["shear_rate"].to_numpy())
    x = x - np.average(x, weights=1 / _fit_se(g) ** 2)
    if len(r) < 3 or not np.ptp(x) > 1e-9:
        return math.nan, math.nan
    X = np.stack([np.ones_like(x), x], axis=1)
    beta, cov, chi2 = _wls(X, r, _fit_se(g))
    dof = len(r) - 2
    scale = math.sqrt(max(1.0, chi2 / dof)) if dof > 0 else 1.0
    return float(beta[1]), float(scale * math.sqrt(cov[1, 1]))



@dataclass(frozen=True)
class Surface:
    """Weighted polynomial ``C = sum_ij a_ij (ln R_d)^i (ln R_rho)^j`` fitted to point values.

    Attributes
    ----------
    a : (I + 1, J + 1) ndarray
        Coefficients, row i the power of ln R_d, column j the power of ln R_rho.
    cov : (K, K) ndarray
        Covariance of the flattened coefficients (row-major), scaled by
        ``max(1, chi2 / dof)`` when the points scatter more than their errors.
    chi2 : float
        Weighted residual sum over the points.
    dof : int
        Points minus coefficients.
    """

    a: np.ndarray
    cov: np.ndarray
    chi2: float
    dof: int

    def predict(self, R_d: np.ndarray | float, R_rho: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Value and standard error of the surface at the given ratios."""
        X = log_basis(R_d, R_rho, self.a.shape)
        val = X @ self.a.ravel()
        err = np.sqrt(np.einsum("...i,ij,...j->...", X, self.cov, X))
        return val, err


def fit_surface_poly(
    R_d: np.ndarray, R_rho: np.ndarray, value: np.ndarray, error: np.ndarray, *, degree_R_d: int, degree_R_rho: int
) -> Surface:
    """Fit one coefficient over the points by weighted least squares in ``(ln R_d, ln R_rho)``.

    Parameters
    ----------
    R_d, R_rho : (P,) ndarray
        The calibrated points.
    value, error : (P,) ndarray
        Fitted coefficient and its stated error at each point.
    degree_R_d, degree_R_rho : int
        Highest powers; each must be below the number of distinct values on its axis.
    """
    R_d, R_rho = np.asarray(R_d, float), np.asarray(R_rho, float)
    for name, axis, deg in (("R_d", R_d, degree_R_d), ("R_rho", R_rho, degree_R_rho)):
        if deg >= np.unique(axis).size:
            raise ConfigError(
                f"surface.degree_{name} = {deg}: the grid has only {np.unique(axis).size} value(s) of {name}; "
                f"the degree must be at most {np.unique(axis).size - 1}"
            )
    X = log_basis(R_d, R_rho, (degree_R_d + 1, degree_R_rho + 1))
    beta, cov, chi2 = _wls(X, np.asarray(value, float), np.asarray(error, float))
    dof = R_d.size - X.shape[1]
    if dof > 0:
        cov = cov * max(1.0, chi2 / dof)
    return Surface(beta.reshape(degree_R_d + 1, degree_R_rho + 1), cov, chi2, dof)


def fit_surfaces(fits: "pd.DataFrame", *, degree_R_d: int = 1, degree_R_rho: int = 1) -> tuple[Surface, Surface]:
    """Surfaces of ``C_1`` and ``C_2`` from the ``fit``-role rows of :func:`fit_table`."""
    f = fits[fits["role"] == "fit"]
    if f.empty:
        raise AnalysisError("no fitted grid points: the surfaces need rows of role 'fit'")
    out = []
    for key in ("C_1", "C_2"):
        out.append(fit_surface_poly(f["R_d"].to_numpy(), f["R_rho"].to_numpy(), f[key].to_numpy(), f[f"{key}_se"].to_numpy(),
                                    degree_R_d=degree_R_d, degree_R_rho=degree_R_rho))
    return out[0], out[1]


def surface_checks(fits: "pd.DataFrame", table: "pd.DataFrame", s1: Surface, s2: Surface) -> "pd.DataFrame":
    """Surface against every fitted point, held-out point and seed repeat.

    One row per row of ``fits`` with the surface's ``C_1``, ``C_2`` and errors there, the
    differences in units of the combined error (``z_1``, ``z_2``), and, from the point's
    bins, the chi^2 per bin of the measured ``y`` against the surface's prediction
    (bin error and surface error combined; ``bins_chi2_n``).
    """
    import pandas as pd

    rows = []
    for _, r in fits.iterrows():
        c1, e1 = (float(v) for v in s1.predict(r["R_d"], r["R_rho"]))
        c2, e2 = (float(v) for v in s2.predict(r["R_d"], r["R_rho"]))
        g = table[(table["role"] == r["role"]) & (table["R_d"] == r["R_d"]) & (table["R_rho"] == r["R_rho"])]
        c = g["c_l"].to_numpy()
        pred = (1 - c) * (c1 + c2 * c)
        perr = np.sqrt(((1 - c) * e1) ** 2 + ((1 - c) * c * e2) ** 2)
        chi = np.sum((g["y_fit"].to_numpy() - pred) ** 2 / (_fit_se(g) ** 2 + perr**2)) if len(g) else math.nan
        rows.append({
            "role": r["role"], "R_d": r["R_d"], "R_rho": r["R_rho"],
            "C_1": r["C_1"], "C_1_se": r["C_1_se"], "C_1_surface": c1, "C_1_surface_se": e1,
            "z_1": (r["C_1"] - c1) / math.hypot(r["C_1_se"], e1) if r["role"] != "fit" else (r["C_1"] - c1) / r["C_1_se"],
            "C_2": r["C_2"], "C_2_se": r["C_2_se"], "C_2_surface": c2, "C_2_surface_se": e2,
            "z_2": (r["C_2"] - c2) / math.hypot(r["C_2_se"], e2) if r["role"] != "fit" else (r["C_2"] - c2) / r["C_2_se"],
            "bins": len(g), "bins_chi2_n": chi / len(g) if len(g) else math.nan,
        })
    return pd.DataFrame(rows)


def seed_checks(fits: "pd.DataFrame") -> "pd.DataFrame":
    """Each ``repeat`` fit against the ``fit`` of the same point: differences in combined errors."""
    import pandas as pd

    rows = []
    base = fits[fits["role"] == "fit"].set_index(["R_d", "R_rho"])
    for _, r in fits[fits["role"] == "repeat"].iterrows():
        key = (r["R_d"], r["R_rho"])
        if key not in base.index:
            continue
        b = base.loc[key]
        rows.append({
            "R_d": r["R_d"], "R_rho": r["R_rho"],
            "C_1_a": b["C_1"], "C_1_b": r["C_1"], "z_1": (r["C_1"] - b["C_1"]) / math.hypot(r["C_1_se"], b["C_1_se"]),
            "C_2_a": b["C_2"], "C_2_b": r["C_2"], "z_2": (r["C_2"] - b["C_2"]) / math.hypot(r["C_2_se"], b["C_2_se"]),
        })
    return pd.DataFrame(rows)
