"""Shapes of the streamwise speed across a heap's flowing layer, for the continuum model.

The continuum model (:mod:`granmix.model.continuum`) writes the streamwise speed in
the layer as ``u(x, z) = (2 q / delta) (1 - x/L) g(Z)`` with ``Z = z / delta`` from
``-1`` (the bed) to ``0`` (the free surface). The shape ``g`` carries the layer's share
of the feed, ``int_{-1}^{0} g dZ = 1/2``, for every shape, so the normal speed
``w = (2 q / (L delta)) W(Z)`` with ``W(Z) = int_0^Z g`` takes material into the bed at
``W(-1) = -1/2`` whatever the shape. The shear rate is
``gamma_dot = (2 q / delta^2) (1 - x/L) g'(Z)``: segregation and diffusion, both
proportional to it, are scaled at each depth by ``g'``.

- :func:`linear`: ``g = 1 + Z`` (physics brief §6), a uniform shear rate, ``g' = 1``.
- :func:`exponential`: ``g = a exp(Z / l)`` with ``a = 1 / (2 l (1 - exp(-1/l)))``, the
  profile measured in DEM heaps and experiments, whose speed decays with depth over an
  e-folding length ``l delta``: the shear is concentrated at the surface
  (``g'(0) = a / l``) and small at the bed. As ``l -> infinity`` it becomes a plug
  (``g = 1/2``, no shear).

:func:`decay_from_threshold` gives ``l`` of an exponential layer whose depth was
measured, as granmix's analysis measures it, as the depth at which the speed falls
to a threshold ``v_th``: ``delta = l delta ln(u_s / v_th)``, so ``l = 1 / ln(u_s / v_th)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from granmix.core.errors import ModelError

__all__ = ["SpeedProfile", "linear", "exponential", "decay_from_threshold"]


@dataclass(frozen=True)
class SpeedProfile:
    """A speed shape across the layer: ``kind`` ``"linear"`` or ``"exponential"``.

    Attributes
    ----------
    kind : str
        ``"linear"`` or ``"exponential"``.
    decay : float or None
        The exponential's e-folding length over the layer depth ``l`` (dimensionless,
        > 0); None for the linear shape.
    """

    kind: str
    decay: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("linear", "exponential"):
            raise ModelError(f"speed profile: kind is {self.kind!r}; allowed: 'linear', 'exponential'")
        if self.kind == "exponential":
            d = self.decay
            if d is None or not math.isfinite(d) or d <= 0.0:
                raise ModelError(f"speed profile: decay is {d!r}; allowed: a finite e-folding length over "
                                 f"the layer depth > 0")

    @property
    def _a(self) -> float:
        d = float(self.decay)  # type: ignore[arg-type]
        return 1.0 / (2.0 * d * -math.expm1(-1.0 / d))

    def g(self, Z: np.ndarray) -> np.ndarray:
        """The speed shape at ``Z`` in ``[-1, 0]`` (dimensionless); its integral over the layer is 1/2."""
        Z = np.asarray(Z, dtype=float)
        if self.kind == "linear":
            return 1.0 + Z
        return self._a * np.exp(Z / float(self.decay))  # type: ignore[arg-type]

    def W(self, Z: np.ndarray) -> np.ndarray:
        """``int_0^Z g``: the scaled normal speed, 0 at the surface and -1/2 at the bed."""
        Z = np.asarray(Z, dtype=float)
        if self.kind == "linear":
            return Z + 0.5 * Z * Z
        d = float(self.decay)  # type: ignore[arg-type]
        return self._a * d * np.expm1(Z / d)

    def shear(self, Z: np.ndarray) -> np.ndarray:
        """``g'(Z)``: the shear rate over the linear profile's uniform one at the same ``x``."""
        Z = np.asarray(Z, dtype=float)
        if self.kind == "linear":
            return np.ones_like(Z)
        return self.g(Z) / float(self.decay)  # type: ignore[arg-type]

    def describe(self) -> str:
        """``linear`` or ``exponential (l = ...)``, for tables."""
        return "linear" if self.kind == "linear" else f"exponential (l = {self.decay:.3g})"


def linear() -> SpeedProfile:
    """The linear shape ``g = 1 + Z`` of physics brief §6 (uniform shear)."""
    return SpeedProfile("linear")


def exponential(decay: float) -> SpeedProfile:
    """An exponential shape with e-folding length ``decay`` times the layer depth."""
    return SpeedProfile("exponential", float(decay))


def decay_from_threshold(surface_speed: float, threshold: float) -> float:
    """``l = 1 / ln(u_s / v_th)``: the e-folding length over the depth of an exponential layer.

    Parameters
    ----------
    surface_speed : float
        Speed at the free surface ``u_s``, m/s.
    threshold : float
        Speed ``v_th`` at which the layer's depth was taken, m/s (``0 < v_th < u_s``).

    Raises
    ------
    ModelError
        When the speeds are not finite, not positive, or the threshold is not below the surface speed.
    """
    us, vt = float(surface_speed), float(threshold)
    if not (math.isfinite(us) and math.isfinite(vt) and 0.0 < vt < us):
        raise ModelError(f"speed profile: surface speed {us!r} m/s and threshold {vt!r} m/s; allowed: "
                         f"0 < threshold < surface speed")
    return 1.0 / math.log(us / vt)
