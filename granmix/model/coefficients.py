"""Coefficient sets ``C_1(R_d, R_rho)`` and ``C_2(R_d, R_rho)`` of the segregation model.

A coefficient set is data with provenance (physics brief §3): it says where it came
from, how it was made, with which engine and scene, and over which range of
``R_d``, ``R_rho`` and ``c_l`` it is valid.  granmix ships sets calibrated from its
own LIGGGHTS runs (``granmix/data/coefficients/``, docs/calibration.md):
``granmix-deposit-v2``, the default of every command (:data:`DEFAULT_COEFFICIENTS`: of the
shipped sets it predicts granmix's heap DEM best, docs/validation.md), inferred from the
deposits of granmix's 10, 20 and 40 cm heaps by inverting the continuum model with its
diffusion constant fitted too (the set's ``diffusion`` block); ``granmix-deposit-v1``, the
same inversion on the 10 and 20 cm heaps with the model's diffusion constant; the chute sets
``granmix-chute-v1``, ``granmix-chute-v2`` and ``granmix-chute-v3``; and ``granmix-heap-v1``,
measured in the flowing layer of granmix's heaps.  Any other set, made by calibration or
supplied by the user, is read from a YAML file in the format documented in
``docs/coefficients.md`` and ``workflow/schemas/coefficients.schema.yaml``.

Two surface kinds are supported:

``grid``
    Values of ``C_1`` and ``C_2`` on a rectangular grid of ``R_d`` and ``R_rho``,
    interpolated by an interpolating bicubic spline in ``(ln R_d, ln R_rho)``
    (:class:`scipy.interpolate.RectBivariateSpline` with ``s = 0``; the degree in
    each direction is ``min(3, n - 1)`` for ``n`` grid values, so 2 values give
    bilinear, 3 biquadratic interpolation).  The spline reproduces any polynomial
    of that degree in the logarithms exactly.
``polynomial``
    ``C = sum_ij a_ij (ln R_d)^i (ln R_rho)^j`` with the matrix ``a_ij`` given.

Evaluating outside the validity range emits :class:`~granmix.core.errors.ValidityRangeWarning`.
"""

from __future__ import annotations

import datetime as _dt
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from granmix.core.errors import ConfigError, ValidityRangeWarning

#: Identifier of the file format this module reads and writes.
FORMAT = "granmix-coefficients/1"
#: Provenance fields every set must carry (non-empty strings).
PROVENANCE_FIELDS = ("source", "method", "date", "engine", "scene")
#: Interpolation rule of grid surfaces (the only one supported).
GRID_INTERPOLATION = "spline-ln"


def log_basis(R_d: np.ndarray | float, R_rho: np.ndarray | float, shape: tuple[int, int]) -> np.ndarray:
    """The polynomial surface's basis ``(ln R_d)^i (ln R_rho)^j`` (dimensionless).

    Parameters
    ----------
    R_d, R_rho : array_like
        Size and density ratios (broadcast together).
    shape : (I, J)
        Shape of the coefficient matrix: powers ``i < I`` of ``ln R_d``, ``j < J`` of ``ln R_rho``.

    Returns
    -------
    ndarray
        The broadcast shape plus a last axis of ``I J`` terms, row-major in ``(i, j)``: the
        order of a flattened coefficient matrix and of its covariance.
    """
    lx, ly = (np.log(np.asarray(v, dtype=float)) for v in np.broadcast_arrays(R_d, R_rho))
    I, J = shape
    return np.stack([lx**i * ly**j for i in range(I) for j in range(J)], axis=-1)


@dataclass(frozen=True)
class Validity:
    """Closed ranges over which a coefficient set was calibrated.

    Attributes
    ----------
    R_d, R_rho, c_l : tuple of float
        ``(min, max)`` of the size ratio, density ratio and large-particle volume concentration.
    mass_ratio : float
        Largest particle mass ratio ``R_rho R_d^3`` calibrated (dimensionless); ``inf``
        when the whole rectangle is.
    """

    R_d: tuple[float, float]
    R_rho: tuple[float, float]
    c_l: tuple[float, float]
    mass_ratio: float = float("inf")

    def contains(
        self, R_d: np.ndarray, R_rho: np.ndarray, c_l: np.ndarray | None = None
    ) -> np.ndarray:
        """Boolean mask of the points inside the validity range (broadcast shapes)."""
        R_d = np.asarray(R_d, dtype=float)
        R_rho = np.asarray(R_rho, dtype=float)
        ok = (R_d >= self.R_d[0]) & (R_d <= self.R_d[1]) & (R_rho >= self.R_rho[0]) & (R_rho <= self.R_rho[1])
        if np.isfinite(self.mass_ratio):
            ok = ok & (R_rho * R_d**3 <= self.mass_ratio * (1.0 + 1e-9))
        if c_l is not None:
            c = np.asarray(c_l, dtype=float)
            ok = ok & (c >= self.c_l[0]) & (c <= self.c_l[1])
        return np.asarray(ok)

    def describe(self) -> str:
        """One-line text of the ranges."""
        cap = f", R_rho R_d^3 <= {self.mass_ratio:g}" if np.isfinite(self.mass_ratio) else ""
        return (
            f"R_d in [{self.R_d[0]:g}, {self.R_d[1]:g}], R_rho in [{self.R_rho[0]:g}, {self.R_rho[1]:g}], "
            f"c_l in [{self.c_l[0]:g}, {self.c_l[1]:g}]{cap}"
        )

    def to_dict(self) -> dict[str, Any]:
        """The ``validity`` block of the file format."""
        out: dict[str, Any] = {"R_d": list(self.R_d), "R_rho": list(self.R_rho), "c_l": list(self.c_l)}
        if np.isfinite(self.mass_ratio):
            out["mass_ratio"] = float(self.mass_ratio)
        return out


class CoefficientSet:
    """``C_1`` and ``C_2`` as smooth functions of ``(R_d, R_rho)`` with provenance.

    Build one with :func:`load_coefficients`, :meth:`from_dict`, :meth:`polynomial`,
    :meth:`grid` or :meth:`constant`.

    Parameters
    ----------
    surface : dict
        The validated ``surface`` mapping of the file format.
    provenance : dict
        ``source``, ``method``, ``date``, ``engine``, ``scene`` and optional ``notes`` and
        ``validation`` (what ``granmix validate --record`` found, :mod:`granmix.studies.record`).
    validity : Validity
        Calibrated range.
    name : str
        Short label used in figures and output.
    origin : str
        Where the set was read from (file path or ``"<memory>"``), used in messages.
    diffusion : mapping, optional
        The ``diffusion`` block of the file format: the constant ``A`` of the mixture
        diffusion ``D = A gamma_dot dbar^2`` the set was fitted with (dimensionless) and
        optionally its error ``A_se``. Absent, the continuum model uses its own
        :data:`~granmix.model.continuum.A_DIFFUSION`.
    """

    def __init__(
        self,
        surface: Mapping[str, Any],
        provenance: Mapping[str, str],
        validity: Validity,
        name: str = "coefficients",
        origin: str = "<memory>",
        diffusion: Mapping[str, float] | None = None,
    ) -> None:
        self.surface = dict(surface)
        self.provenance = dict(provenance)
        self.validity = validity
        self.name = name
        self.origin = origin
        self.diffusion = None if diffusion is None else {k: float(v) for k, v in diffusion.items()}
        self.kind = str(surface["kind"])
        if self.kind == "grid":
            self._grid_axes = (np.asarray(surface["R_d"], float), np.asarray(surface["R_rho"], float))
            self._splines = tuple(self._make_spline(np.asarray(surface[k], float)) for k in ("C_1", "C_2"))
        else:
            self._poly = tuple(np.atleast_2d(np.asarray(surface[k], float)) for k in ("C_1", "C_2"))
            self._poly_cov: tuple[np.ndarray, np.ndarray] | None = (
                (np.asarray(surface["C_1_cov"], float), np.asarray(surface["C_2_cov"], float))
                if "C_1_cov" in surface else None)
            self._poly_cross: np.ndarray | None = (np.asarray(surface["C_12_cov"], float)
                                                   if "C_12_cov" in surface else None)

    # ------------------------------------------------------------------ constructors

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], origin: str = "<memory>") -> CoefficientSet:
        """Validate a parsed coefficient document and build the set.

        Parameters
        ----------
        data : mapping
            The document (as parsed from YAML).
        origin : str
            Where it came from, for messages.

        Raises
        ------
        ConfigError
            Naming the file, the field path, the bad value and what is allowed.
        """
        _validate_schema(data, origin)
        prov = {k: str(v) for k, v in data["provenance"].items()}
        for key in PROVENANCE_FIELDS:
            if not prov.get(key, "").strip():
                raise ConfigError(f"{origin}: provenance.{key} is empty; every coefficient set must say its {key}")
        try:
            _dt.date.fromisoformat(prov["date"])
        except ValueError as err:
            raise ConfigError(
                f"{origin}: provenance.date = {prov['date']!r} is not an ISO date (YYYY-MM-DD)"
            ) from err
        v = data["validity"]
        validity = Validity(tuple(map(float, v["R_d"])), tuple(map(float, v["R_rho"])), tuple(map(float, v["c_l"])),  # type: ignore[arg-type]
                            float(v.get("mass_ratio", float("inf"))))
        for field_name, (lo, hi), floor in (("R_d", validity.R_d, 1.0), ("R_rho", validity.R_rho, 0.0), ("c_l", validity.c_l, 0.0)):
            if not lo <= hi:
                raise ConfigError(f"{origin}: validity.{field_name} = [{lo:g}, {hi:g}] must have min <= max")
            if lo < floor or (field_name == "R_rho" and lo <= 0.0) or (field_name == "c_l" and hi > 1.0):
                allowed = {"R_d": ">= 1", "R_rho": "> 0", "c_l": "within [0, 1]"}[field_name]
                raise ConfigError(f"{origin}: validity.{field_name} = [{lo:g}, {hi:g}] must be {allowed}")
        surface = dict(data["surface"])
        if surface["kind"] == "grid":
            _check_grid(surface, validity, origin)
        else:
            for key in ("C_1", "C_2"):
                arr = np.asarray(surface[key], dtype=float)
                if arr.ndim != 2 or not np.all(np.isfinite(arr)):
                    raise ConfigError(
                        f"{origin}: surface.{key} must be a matrix a_ij of finite numbers "
                        f"(row i: power of ln R_d, column j: power of ln R_rho); got shape {arr.shape}"
                    )
            _check_covariance(surface, origin)
        return cls(surface, prov, validity, name=str(data.get("name", "coefficients")), origin=origin,
                   diffusion=data.get("diffusion"))

    @classmethod
    def polynomial(
        cls,
        C_1: np.ndarray | list[list[float]],
        C_2: np.ndarray | list[list[float]],
        provenance: Mapping[str, str],
        validity: Validity,
        name: str = "polynomial",
        covariance: tuple[np.ndarray, ...] | None = None,
        diffusion: Mapping[str, float] | None = None,
    ) -> CoefficientSet:
        """Build a polynomial surface ``sum_ij a_ij (ln R_d)^i (ln R_rho)^j``.

        Parameters
        ----------
        C_1, C_2 : (I, J) array_like
            Matrices ``a_ij`` for ``C_1`` and ``C_2`` (dimensionless).
        provenance : mapping
            The provenance fields of :data:`PROVENANCE_FIELDS`.
        validity : Validity
            Calibrated range.
        name : str
            Label.
        covariance : two or three (K, K) array_like, optional
            The fit's covariance of each surface's coefficients, flattened row-major
            (``K = I J``; dimensionless squared): :meth:`evaluate_se` needs it; a third
            matrix is the cross-covariance of ``C_1``'s coefficients with ``C_2``'s
            (:meth:`evaluate_correlation`), when one fit made both.
        diffusion : mapping, optional
            ``{"A": ..., "A_se": ...}``: the diffusion constant the set was fitted with
            (dimensionless; see the class).
        """
        surface: dict[str, Any] = {"kind": "polynomial", "C_1": np.atleast_2d(C_1).tolist(),
                                   "C_2": np.atleast_2d(C_2).tolist()}
        if covariance is not None:
            for key, c in zip(("C_1_cov", "C_2_cov", "C_12_cov"), covariance):
                surface[key] = np.atleast_2d(c).tolist()
        doc: dict[str, Any] = {
            "format": FORMAT,
            "name": name,
            "provenance": dict(provenance),
            "validity": validity.to_dict(),
            "surface": surface,
        }
        if diffusion is not None:
            doc["diffusion"] = {k: float(v) for k, v in diffusion.items()}
        return cls.from_dict(doc)

    @classmethod
    def grid(
        cls,
        R_d: np.ndarray,
        R_rho: np.ndarray,
        C_1: np.ndarray,
        C_2: np.ndarray,
        provenance: Mapping[str, str],
        validity: Validity,
        name: str = "grid",
    ) -> CoefficientSet:
        """Build a grid surface.

        Parameters
        ----------
        R_d : (n,) array_like
            Increasing size ratios (>= 1).
        R_rho : (m,) array_like
            Increasing density ratios (> 0).
        C_1, C_2 : (n, m) array_like
            Coefficient values at the grid points, ``C[i, j]`` at ``(R_d[i], R_rho[j])``.
        provenance, validity, name
            As in :meth:`polynomial`.
        """
        doc = {
            "format": FORMAT,
            "name": name,
            "provenance": dict(provenance),
            "validity": validity.to_dict(),
            "surface": {
                "kind": "grid",
                "interpolation": GRID_INTERPOLATION,
                "R_d": np.asarray(R_d, float).tolist(),
                "R_rho": np.asarray(R_rho, float).tolist(),
                "C_1": np.asarray(C_1, float).tolist(),
                "C_2": np.asarray(C_2, float).tolist(),
            },
        }
        return cls.from_dict(doc)

    @classmethod
    def constant(cls, C_1: float, C_2: float) -> CoefficientSet:
        """A set with constant ``C_1`` and ``C_2`` valid everywhere (for tests and examples).

        Its provenance says it is synthetic; it is not a calibrated model.
        """
        prov = {
            "source": "synthetic constant set",
            "method": "constant values chosen by the caller",
            "date": "2000-01-01",
            "engine": "none",
            "scene": "none",
        }
        return cls.polynomial([[C_1]], [[C_2]], prov, Validity((1.0, np.inf), (float(np.finfo(float).tiny), np.inf), (0.0, 1.0)), name="constant")

    # ------------------------------------------------------------------ evaluation

    def _make_spline(self, values: np.ndarray) -> Any:
        from scipy.interpolate import RectBivariateSpline

        lx, ly = np.log(self._grid_axes[0]), np.log(self._grid_axes[1])
        return RectBivariateSpline(lx, ly, values, kx=min(3, lx.size - 1), ky=min(3, ly.size - 1), s=0)

    def evaluate(
        self,
        R_d: np.ndarray | float,
        R_rho: np.ndarray | float,
        c_l: np.ndarray | float | None = None,
        warn: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return ``C_1`` and ``C_2`` at the given ratios (broadcast shapes).

        Parameters
        ----------
        R_d : array_like
            Size ratio ``d_l / d_s`` (>= 1).
        R_rho : array_like
            Density ratio ``rho_l / rho_s`` (> 0).
        c_l : array_like, optional
            Concentrations the values will be used at; only checked against the validity range.
        warn : bool
            Emit :class:`ValidityRangeWarning` for points outside the validity range.

        Returns
        -------
        C_1, C_2 : ndarray
            Dimensionless coefficients, shape of the broadcast inputs.
        """
        Rd, Rr = np.broadcast_arrays(np.asarray(R_d, dtype=float), np.asarray(R_rho, dtype=float))
        if np.any(~(Rd >= 1.0)) or np.any(~(Rr > 0.0)):
            from granmix.core.errors import ModelError

            bad_rd = Rd[~(Rd >= 1.0)]
            if bad_rd.size:
                raise ModelError(f"{self.origin}: R_d must be >= 1; got {bad_rd.ravel()[0]!r}")
            raise ModelError(f"{self.origin}: R_rho must be > 0; got {Rr[~(Rr > 0.0)].ravel()[0]!r}")
        if warn:
            self.warn_outside(Rd, Rr, c_l)
        lx, ly = np.log(Rd), np.log(Rr)
        if self.kind == "grid":
            out = tuple(np.asarray(sp.ev(lx.ravel(), ly.ravel())).reshape(Rd.shape) for sp in self._splines)
        else:
            out = tuple(np.polynomial.polynomial.polyval2d(lx, ly, a) for a in self._poly)
        return np.asarray(out[0], dtype=float), np.asarray(out[1], dtype=float)

    @property
    def has_errors(self) -> bool:
        """Whether the set carries its surfaces' covariance (:meth:`evaluate_se` gives numbers)."""
        return self.kind == "polynomial" and self._poly_cov is not None

    def evaluate_se(self, R_d: np.ndarray | float, R_rho: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Standard errors of ``C_1`` and ``C_2`` from the surfaces' covariance (dimensionless).

        ``sqrt(phi^T V phi)`` with ``phi_ij = (ln R_d)^i (ln R_rho)^j``, for a polynomial set
        that carries ``C_1_cov`` and ``C_2_cov``; NaN otherwise (a grid set, or a set
        written without its fit's covariance).
        """
        Rd, Rr = np.broadcast_arrays(np.asarray(R_d, dtype=float), np.asarray(R_rho, dtype=float))
        if not self.has_errors:
            nan = np.full(Rd.shape, np.nan)
            return nan, nan.copy()
        assert self._poly_cov is not None
        out = []
        for a, cov in zip(self._poly, self._poly_cov):
            phi = log_basis(Rd, Rr, a.shape)
            out.append(np.sqrt(np.maximum(np.einsum("...i,ij,...j->...", phi, cov, phi), 0.0)))
        return out[0], out[1]

    def evaluate_correlation(self, R_d: np.ndarray | float, R_rho: np.ndarray | float) -> np.ndarray:
        """Correlation of ``C_1`` with ``C_2`` at the given ratios (dimensionless, in [-1, 1]).

        ``phi^T V_12 phi / (se_1 se_2)`` for a set that carries ``C_12_cov``; 0 for a set
        whose surfaces were fitted apart (no cross-covariance), NaN for one without errors.
        """
        Rd, Rr = np.broadcast_arrays(np.asarray(R_d, dtype=float), np.asarray(R_rho, dtype=float))
        if not self.has_errors:
            return np.full(Rd.shape, np.nan)
        if self._poly_cross is None:
            return np.zeros(Rd.shape)
        phi_1, phi_2 = (log_basis(Rd, Rr, a.shape) for a in self._poly)
        cross = np.einsum("...i,ij,...j->...", phi_1, self._poly_cross, phi_2)
        se_1, se_2 = self.evaluate_se(Rd, Rr)
        with np.errstate(invalid="ignore", divide="ignore"):
            rho = np.where((se_1 > 0) & (se_2 > 0), cross / (se_1 * se_2), 0.0)
        return np.asarray(np.clip(rho, -1.0, 1.0))

    def shifted(self, dC_1: float = 0.0, dC_2: float = 0.0) -> CoefficientSet:
        """The same polynomial set with ``C_1`` and ``C_2`` raised by constants (dimensionless).

        For propagating the coefficients' errors into a prediction by finite differences;
        the name, provenance and validity are the set's own.

        Raises
        ------
        ModelError
            For a grid set.
        """
        if self.kind != "polynomial":
            from granmix.core.errors import ModelError

            raise ModelError(f"{self.origin}: only a polynomial set can be shifted; this one is a {self.kind} set")
        a1, a2 = (a.copy() for a in self._poly)
        a1[0, 0] += dC_1
        a2[0, 0] += dC_2
        cov = None if self._poly_cov is None else (*self._poly_cov, *(() if self._poly_cross is None else (self._poly_cross,)))
        out = CoefficientSet.polynomial(a1, a2, self.provenance, self.validity, name=self.name, covariance=cov,
                                        diffusion=self.diffusion)
        out.origin = f"{self.origin} (shifted by dC_1 = {dC_1:g}, dC_2 = {dC_2:g})"
        return out

    def outside(
        self, R_d: np.ndarray | float, R_rho: np.ndarray | float, c_l: np.ndarray | float | None = None
    ) -> np.ndarray:
        """Boolean mask of points outside the validity range."""
        return ~self.validity.contains(np.asarray(R_d), np.asarray(R_rho), None if c_l is None else np.asarray(c_l))

    def warn_outside(
        self, R_d: np.ndarray | float, R_rho: np.ndarray | float, c_l: np.ndarray | float | None = None
    ) -> bool:
        """Warn (once per call) if any point is outside the validity range; return whether one was."""
        mask = self.outside(R_d, R_rho, c_l)
        if np.any(mask):
            n = int(np.count_nonzero(mask))
            warnings.warn(
                f"coefficient set {self.name!r} ({self.origin}) evaluated outside its validity range "
                f"({self.validity.describe()}) at {n} point(s); the values there are extrapolated",
                ValidityRangeWarning,
                stacklevel=3,
            )
            return True
        return False

    def to_dict(self) -> dict[str, Any]:
        """The set as a document of the file format (round-trips through :meth:`from_dict`)."""
        v = self.validity
        doc: dict[str, Any] = {
            "format": FORMAT,
            "name": self.name,
            "provenance": dict(self.provenance),
            "validity": v.to_dict(),
        }
        if self.diffusion is not None:
            doc["diffusion"] = dict(self.diffusion)
        doc["surface"] = {k: (np.asarray(val).tolist() if isinstance(val, np.ndarray) else val)
                          for k, val in self.surface.items()}
        return doc

    def describe(self) -> str:
        """Multi-line human-readable summary of the set and its provenance."""
        p = self.provenance
        return (
            f"coefficient set {self.name!r} from {self.origin} ({self.kind} surface)\n"
            f"  source: {p['source']}\n  method: {p['method']}\n  date: {p['date']}\n"
            f"  engine: {p['engine']}\n  scene: {p['scene']}\n  validity: {self.validity.describe()}"
            + (f"\n  diffusion: A = {self.diffusion['A']:.4g}" + (f" +- {self.diffusion['A_se']:.2g}"
                                                                   if "A_se" in self.diffusion else "")
               + " (fitted with the set)" if self.diffusion else "")
            + (f"\n  validation: {p['validation']}" if p.get("validation") else "")
        )


#: Directory of the coefficient sets that ship with granmix.
SHIPPED_DIR = Path(__file__).resolve().parent.parent / "data" / "coefficients"
#: The shipped set a command uses when none is named.
DEFAULT_COEFFICIENTS = "granmix-deposit-v2"


def shipped_or_path(value: str | Path) -> Path:
    """A shipped set's file when ``value`` is a bare name of one (``granmix-chute-v3``), else ``value``."""
    text = str(value)
    shipped = SHIPPED_DIR / f"{text}.yaml"
    if "/" not in text and not Path(text).suffix and shipped.is_file():
        return shipped
    return Path(value)


def load_coefficients(path: str | Path) -> CoefficientSet:
    """Read and validate a coefficient file.

    Parameters
    ----------
    path : str or Path
        YAML file in the format of ``docs/coefficients.md``, or the bare name of a set
        that ships with granmix (``granmix/data/coefficients/<name>.yaml``).

    Returns
    -------
    CoefficientSet

    Raises
    ------
    ConfigError
        If the file is missing, is not YAML, or breaks the format.
    """
    from granmix.core.yamlio import load_yaml_text

    p = shipped_or_path(path)
    try:
        text = p.read_text()
    except OSError as err:
        shipped = ", ".join(sorted(q.stem for q in SHIPPED_DIR.glob("*.yaml"))) or "none"
        raise ConfigError(f"{p}: cannot read coefficient file ({err.strerror}); shipped sets: {shipped}") from err
    data = load_yaml_text(text, source=str(p))  # YAML 1.2 numbers, duplicate keys refused
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: a coefficient file must be a mapping at top level; got {type(data).__name__}")
    return CoefficientSet.from_dict(data, origin=str(p))


def save_coefficients(coefficients: CoefficientSet, path: str | Path) -> Path:
    """Write a set in the file format, atomically (``*.in_progress`` then rename)."""
    import yaml

    from granmix.core.io import write_text_atomic

    p = Path(path)
    write_text_atomic(p, yaml.safe_dump(coefficients.to_dict(), sort_keys=False))
    return p


# ---------------------------------------------------------------------- validation helpers


def schema_path() -> Path:
    """Location of the JSON Schema of the file format (installed or in the source tree)."""
    from granmix.core.schema import schema_dir

    cand = schema_dir() / "coefficients.schema.yaml"
    if not cand.exists():
        raise ConfigError(f"{cand}: not found; the package's schemas are missing")
    return cand


def _validate_schema(data: Mapping[str, Any], origin: str) -> None:
    import jsonschema

    from granmix.core.schema import check_finite, load_schema

    schema = load_schema("coefficients")
    validator = jsonschema.Draft202012Validator(schema)
    plain = _plain(data)
    # NaN passes every range check of the schema; +inf is an open upper bound of the validity ranges only
    check_finite(plain, source=origin, unbounded=("validity.R_d[1]", "validity.R_rho[1]", "validity.mass_ratio"))
    errors = sorted(validator.iter_errors(plain), key=lambda e: (len(e.path), list(map(str, e.path))))
    if errors:
        err = errors[0]
        where = ".".join(str(p) for p in err.absolute_path) or "(top level)"
        raise ConfigError(f"{origin}: {where}: {err.message}")


def _plain(obj: Any) -> Any:
    """Convert dates and numpy values to plain JSON types for schema validation."""
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, (_dt.date, _dt.datetime)):
        return obj.isoformat()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _check_covariance(surface: Mapping[str, Any], origin: str) -> None:
    """Raise :class:`ConfigError` unless a polynomial's covariances are both absent, or both square
    ``K x K`` (``K`` its coefficients), symmetric, finite and with a non-negative diagonal."""
    keys = [k for k in ("C_1_cov", "C_2_cov") if k in surface]
    if "C_12_cov" in surface and len(keys) < 2:
        raise ConfigError(f"{origin}: surface.C_12_cov is given without surface.C_1_cov and surface.C_2_cov; "
                          "allowed: the cross-covariance beside both surfaces' covariances")
    if not keys:
        return
    if len(keys) == 1:
        missing = ({"C_1_cov", "C_2_cov"} - set(keys)).pop()
        raise ConfigError(f"{origin}: surface.{keys[0]} is given without surface.{missing}; give both or neither")
    for key in keys:
        size = np.atleast_2d(np.asarray(surface[key[:3]], float)).size
        try:
            cov = np.asarray(surface[key], dtype=float)
        except ValueError:
            cov = np.empty((0,))
        if cov.shape != (size, size) or not np.all(np.isfinite(cov)) or not np.allclose(cov, cov.T, rtol=1e-6, atol=0.0) \
                or np.any(np.diag(cov) < 0):
            raise ConfigError(f"{origin}: surface.{key} must be the {size} x {size} symmetric covariance of "
                              f"surface.{key[:3]}'s coefficients (row-major), finite, with a non-negative diagonal; "
                              f"got shape {cov.shape}")
    if "C_12_cov" in surface:
        n1, n2 = (np.atleast_2d(np.asarray(surface[k], float)).size for k in ("C_1", "C_2"))
        try:
            cross = np.asarray(surface["C_12_cov"], dtype=float)
        except ValueError:
            cross = np.empty((0,))
        if cross.shape != (n1, n2) or not np.all(np.isfinite(cross)):
            raise ConfigError(f"{origin}: surface.C_12_cov must be the {n1} x {n2} cross-covariance of surface.C_1's "
                              f"coefficients (rows) with surface.C_2's (columns), finite; got shape {cross.shape}")


def _check_grid(surface: Mapping[str, Any], validity: Validity, origin: str) -> None:
    rd = np.asarray(surface["R_d"], dtype=float)
    rr = np.asarray(surface["R_rho"], dtype=float)
    for name, axis, floor in (("R_d", rd, 1.0), ("R_rho", rr, 0.0)):
        if axis.size < 2 or np.any(np.diff(axis) <= 0.0):
            raise ConfigError(f"{origin}: surface.{name} must hold at least 2 strictly increasing values; got {axis.tolist()}")
        if (name == "R_d" and axis[0] < floor) or (name == "R_rho" and axis[0] <= floor):
            raise ConfigError(f"{origin}: surface.{name} = {axis.tolist()} must be {'>= 1' if name == 'R_d' else '> 0'}")
    for key in ("C_1", "C_2"):
        try:
            arr = np.asarray(surface[key], dtype=float)
        except ValueError as err:
            raise ConfigError(f"{origin}: surface.{key} is not a rectangular table of numbers") from err
        if arr.shape != (rd.size, rr.size):
            raise ConfigError(
                f"{origin}: surface.{key} has shape {arr.shape}; the grid needs ({rd.size}, {rr.size}) "
                f"= (len(surface.R_d), len(surface.R_rho)), row i at R_d[i]"
            )
        if not np.all(np.isfinite(arr)):
            raise ConfigError(f"{origin}: surface.{key} holds a non-finite value")
    if validity.R_d[0] < rd[0] or validity.R_d[1] > rd[-1] or validity.R_rho[0] < rr[0] or validity.R_rho[1] > rr[-1]:
        raise ConfigError(
            f"{origin}: validity ({validity.describe()}) reaches outside the grid "
            f"(R_d {rd[0]:g}..{rd[-1]:g}, R_rho {rr[0]:g}..{rr[-1]:g}); a grid set cannot be valid where it has no data"
        )
