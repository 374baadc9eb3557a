"""Straightforward reference solver of the bounded-heap continuum model.

The scaled equations of :mod:`granmix.model.continuum` are solved as the steady state of
the time-dependent problem

    dc/dt + d/dX[(1 - X)(1 + Z) c] + d/dZ[W c + (1 - X)(Lam w(c) c - Dn G(c) dc/dZ)] = 0

on a cell-centred ``nx x nz`` grid by explicit Euler pseudo-time stepping:

* streamwise flux upwind from the feed side (``U >= 0``), the feed ``c_feed`` entering
  at ``X = 0`` and nothing leaving through the end wall ``X = 1``;
* normal advective flux upwind from above (``W <= 0``), deposition through the bed
  with the bottom-cell concentration;
* segregation flux ``w(c_face) c_upwind`` with ``w = (1 - c)(C_1 + C_2 c)`` at the
  arithmetic face mean and the upwind side chosen by the sign of ``w``;
* diffusion with ``G`` at the face mean, central differences;
* a time step of 0.45 of the explicit stability limit; iteration until the largest
  ``|dc/dt|`` falls below ``tol``.

It shares no code with the marching solver and is deliberately simple: it exists to
check :mod:`granmix.model.continuum` and to time it (``bench/continuum.py``).
"""

from __future__ import annotations

import numpy as np


def solve_reference(
    segregation_number: np.ndarray,
    diffusion_number: np.ndarray,
    R_d: np.ndarray,
    C_1: np.ndarray,
    C_2: np.ndarray,
    c_feed: np.ndarray,
    nx: int = 80,
    nz: int = 20,
    tol: float = 1e-7,
    max_steps: int = 2_000_000,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Time-march the scaled heap equations to steady state for a batch of points.

    Parameters
    ----------
    segregation_number, diffusion_number, R_d, C_1, C_2, c_feed : (B,) array_like
        As in :func:`granmix.model.continuum.solve_dimensionless`.
    nx, nz : int
        Cells along and across the layer.
    tol : float
        Steady-state criterion on ``max |dc/dt|`` (dimensionless).
    max_steps : int
        Give up after this many steps.

    Returns
    -------
    X_edges : (nx + 1,) ndarray
        Cell edges along the heap (dimensionless).
    c_dep : (B, nx) ndarray
        Deposited concentration per cell (the bottom-cell concentration).
    steps : int
        Pseudo-time steps taken.
    """
    lam, dn, rd, C1, C2, cf = (np.atleast_1d(np.asarray(v, float))[:, None, None] for v in
                               np.broadcast_arrays(segregation_number, diffusion_number, R_d, C_1, C_2, c_feed))
    B = lam.shape[0]
    dX = 1.0 / nx
    h = 1.0 / nz
    Xe = np.linspace(0.0, 1.0, nx + 1)
    Xc = 0.5 * (Xe[1:] + Xe[:-1])
    Ze = np.linspace(-1.0, 0.0, nz + 1)
    We = Ze + 0.5 * Ze**2
    m = np.diff(We)  # int (1 + Z) dZ over each cell
    k = rd - 1.0
    c = np.broadcast_to(cf, (B, nx, nz)).copy()
    Ux = (1.0 - Xe)[None, :, None] * m[None, None, :]  # integrated streamwise flux coefficient at X faces
    s = (1.0 - Xc)[None, :, None]
    wmax = np.abs(C1) + np.abs(C2)
    G_max = np.maximum(1.0, (1.0 + k) ** 2)
    out_rate = (Ux[:, 1:, :] / (dX * h) + np.abs(We[None, None, :-1]) / h
                + lam * s * wmax / h + 2.0 * dn * s * G_max / h**2)
    dt = 0.45 / float(np.max(out_rate))
    steps = 0
    while steps < max_steps:
        # streamwise fluxes through X faces (B, nx + 1, nz)
        Fx = np.empty((B, nx + 1, nz))
        Fx[:, 0, :] = Ux[:, 0, :] * cf[:, :, 0]
        Fx[:, 1:, :] = Ux[:, 1:, :] * c
        # normal fluxes through Z faces (B, nx, nz + 1), positive upward
        Fz = np.zeros((B, nx, nz + 1))
        Fz[:, :, 0] = We[0] * c[:, :, 0]
        lo, up = c[:, :, :-1], c[:, :, 1:]
        cm = 0.5 * (lo + up)
        w = lam * s * (1.0 - cm) * (C1 + C2 * cm)
        seg = np.where(w > 0.0, w * lo, w * up)
        diff = dn * s * (1.0 + k * cm) ** 2 * (up - lo) / h
        Fz[:, :, 1:-1] = We[None, None, 1:-1] * up + seg - diff
        rate = -(np.diff(Fx, axis=1) + np.diff(Fz, axis=2) * dX) / (dX * h)
        c += dt * rate
        steps += 1
        if steps % 50 == 0 and float(np.max(np.abs(rate))) < tol:
            break
    return Xe, c[:, :, 0].copy(), steps
