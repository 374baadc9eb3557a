"""Linear spring-dashpot contact constants for LIGGGHTS ``hooke/stiffness``.

LIGGGHTS' ``hooke/stiffness`` model with ``absolute_damping off`` (its default)
computes the normal force as ``F_n = k_n delta - m_eff gamma_n v_n``. For a binary
collision that lasts ``t_c`` and ends with restitution ``e`` the damped oscillator
gives (physics brief section 4)::

    k_n     = m_eff (pi^2 + (ln e)^2) / t_c^2
    gamma_n = -2 ln(e) / t_c

so ``k_n`` differs between type pairs while ``gamma_n`` does not. Against a wall the
effective mass is the particle's own mass. The tangential spring is
``k_t = (k_t/k_n) k_n``; the tangential damping constant is taken equal to the normal
one (``gamma_t = gamma_n``), which is what LIGGGHTS' own ``hooke`` model does.

Examples
--------
>>> import math
>>> m = 1000.0 * math.pi / 6 * 0.002**3          # a 2 mm sphere of 1000 kg/m^3, kg
>>> c = pair_constants(m, m, t_c=5e-4, restitution=0.2, kt_over_kn=2 / 7)
>>> round(c.k_n, 3), round(c.gamma_n, 2)
(104.384, 6437.75)
>>> round(collision_time(c.k_n, c.gamma_n, m / 2), 10)
0.0005
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from granmix.core.errors import ConfigError


@dataclass(frozen=True)
class PairConstants:
    """Spring-dashpot constants of one type pair.

    Attributes
    ----------
    m_eff : float
        Effective mass of the pair, kg.
    k_n, k_t : float
        Normal and tangential spring stiffness, N/m.
    gamma_n, gamma_t : float
        Normal and tangential damping constants per unit effective mass, 1/s.
    """

    m_eff: float
    k_n: float
    k_t: float
    gamma_n: float
    gamma_t: float


def effective_mass(m_i: float, m_j: float | None) -> float:
    """Return the effective mass of a pair, kg; ``m_j=None`` stands for a wall."""
    if m_j is None:
        return m_i
    return m_i * m_j / (m_i + m_j)


def pair_constants(
    m_i: float,
    m_j: float | None,
    *,
    t_c: float,
    restitution: float,
    kt_over_kn: float,
) -> PairConstants:
    """Spring-dashpot constants that give collision time ``t_c`` and restitution ``e``.

    Parameters
    ----------
    m_i : float
        Mass of the first particle, kg.
    m_j : float or None
        Mass of the second particle, kg; ``None`` for a wall (infinite mass).
    t_c : float
        Binary collision time, s.
    restitution : float
        Normal coefficient of restitution, in (0, 1].
    kt_over_kn : float
        Ratio of tangential to normal stiffness.
    """
    if not t_c > 0:
        raise ConfigError(f"contacts.t_c = {t_c!r}: the collision time must be > 0 s")
    if not 0 < restitution <= 1:
        raise ConfigError(f"contacts.restitution = {restitution!r}: allowed range is (0, 1]")
    if not m_i > 0 or (m_j is not None and not m_j > 0):
        raise ConfigError(f"particle masses must be > 0 kg, got {m_i!r} and {m_j!r}")
    m_eff = effective_mass(m_i, m_j)
    log_e = math.log(restitution)
    k_n = m_eff * (math.pi**2 + log_e**2) / t_c**2
    gamma_n = -2.0 * log_e / t_c
    return PairConstants(m_eff=m_eff, k_n=k_n, k_t=kt_over_kn * k_n, gamma_n=gamma_n, gamma_t=gamma_n)


def collision_time(k_n: float, gamma_n: float, m_eff: float) -> float:
    """Duration of a binary collision of the damped linear spring, s.

    Parameters
    ----------
    k_n : float
        Normal stiffness, N/m.
    gamma_n : float
        Damping constant per unit effective mass, 1/s.
    m_eff : float
        Effective mass, kg.
    """
    omega_sq = k_n / m_eff - 0.25 * gamma_n**2
    if omega_sq <= 0:
        raise ConfigError(f"k_n = {k_n} N/m with gamma_n = {gamma_n} 1/s is overdamped: no rebound")
    return math.pi / math.sqrt(omega_sq)


def restitution_of(k_n: float, gamma_n: float, m_eff: float) -> float:
    """Normal restitution coefficient of the damped linear spring (dimensionless)."""
    return math.exp(-0.5 * gamma_n * collision_time(k_n, gamma_n, m_eff))


def type_matrix(
    masses: list[float],
    *,
    t_c: float,
    restitution: float,
    kt_over_kn: float,
) -> list[list[PairConstants]]:
    """Constants for every pair of particle types plus one wall type.

    Parameters
    ----------
    masses : list of float
        Nominal mass of each particle type, kg, in LIGGGHTS type order (type 1 first).
        The wall is appended as the last type.
    t_c, restitution, kt_over_kn
        As in :func:`pair_constants`.

    Returns
    -------
    list of list of PairConstants
        A symmetric ``(n + 1) x (n + 1)`` matrix, ``n = len(masses)``. The wall-wall
        entry never acts; it repeats the first wall entry so LIGGGHTS gets a finite value.
    """
    n = len(masses)
    matrix: list[list[PairConstants]] = []
    for i in range(n + 1):
        row = []
        for j in range(n + 1):
            if i < n and j < n:
                row.append(pair_constants(masses[i], masses[j], t_c=t_c, restitution=restitution, kt_over_kn=kt_over_kn))
            else:
                particle = masses[min(i, j)] if min(i, j) < n else masses[0]
                row.append(pair_constants(particle, None, t_c=t_c, restitution=restitution, kt_over_kn=kt_over_kn))
        matrix.append(row)
    return matrix
