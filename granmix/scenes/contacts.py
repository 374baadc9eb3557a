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
    gammat_over_gamman: float = 1.0,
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
    gammat_over_gamman : float
        Ratio of the tangential to the normal damping constant (1: LIGGGHTS' own
        ``hooke`` choice; 0: no tangential damping).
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
    return PairConstants(m_eff=m_eff, k_n=k_n, k_t=kt_over_kn * k_n, gamma_n=gamma_n,
                         gamma_t=gammat_over_gamman * gamma_n)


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
    gammat_over_gamman: float = 1.0,
) -> list[list[PairConstants]]:
    """Constants for every pair of particle types plus one wall type.

    Parameters
    ----------
    masses : list of float
        Nominal mass of each particle type, kg, in LIGGGHTS type order (type 1 first).
        The wall is appended as the last type.
    t_c, restitution, kt_over_kn, gammat_over_gamman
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
                row.append(pair_constants(masses[i], masses[j], t_c=t_c, restitution=restitution, kt_over_kn=kt_over_kn,
                                          gammat_over_gamman=gammat_over_gamman))
            else:
                particle = masses[min(i, j)] if min(i, j) < n else masses[0]
                row.append(pair_constants(particle, None, t_c=t_c, restitution=restitution, kt_over_kn=kt_over_kn,
                                          gammat_over_gamman=gammat_over_gamman))
        matrix.append(row)
    return matrix


#: Contact phases :func:`delivered_contact` averages over (where in a time step the
#: contact begins; in a heap contacts begin at every phase alike).
DELIVERED_PHASES = 32


@dataclass(frozen=True)
class DeliveredContact:
    """What the time-stepped binary collision delivers (the engine's integrator, replicated).

    Attributes
    ----------
    t_c : float
        Contact duration, s, mean over contact phases.
    restitution : float
        Normal restitution coefficient, mean over contact phases.
    restitution_worst : float
        The lowest over the phases (the stability battery's engine measurement
        reports that one).
    steps_per_collision : int
        ``N = t_c / dt`` of the scene.
    """

    t_c: float
    restitution: float
    restitution_worst: float
    steps_per_collision: int


def _stepped_collision(omega_sq: float, gamma: float, dt: float, phase: float,
                       limit_force: bool = False) -> tuple[float, float]:
    """Duration (in units of dt) and restitution of one head-on collision, velocity Verlet
    (restitution 0 when the pair never separates).

    The relative motion of the pair as LIGGGHTS' ``nve/sphere`` integrates it: a half
    kick, a drift, the force from the new overlap and the half-step velocity (the
    ``hooke/stiffness`` dashpot acts on that velocity; the force may pull, LIGGGHTS'
    default, unless ``limit_force`` clips it at zero as ``limitForce on`` does), a half kick. Contact begins ``phase`` of a step
    after the first position. Units: approach speed 1, ``omega_sq`` = k_n / m_eff (1/s^2),
    ``gamma`` = gamma_n (1/s).
    """
    x, v, a = -phase * dt, 1.0, 0.0  # overlap, its rate; no force before contact
    steps, touched, first, last = 0, False, 0.0, 0.0
    prev_x = x
    while steps < 100_000:
        v_half = v + 0.5 * dt * a
        prev_x, x = x, x + dt * v_half
        a = -omega_sq * x - gamma * v_half if x > 0.0 else 0.0
        if limit_force and a > 0.0:
            a = 0.0
        v = v_half + 0.5 * dt * a
        steps += 1
        if x > 0.0 and not touched:
            touched, first = True, steps - 1 + (-prev_x) / (x - prev_x)
        elif touched and x <= 0.0:
            last = steps - 1 + prev_x / (prev_x - x)
            return last - first, -v
    return float(steps), 0.0  # the dashpot held the pair together: nothing rebounds


def delivered_contact(t_c: float, restitution: float, steps_per_collision: int, *,
                      phases: int = DELIVERED_PHASES, limit_force: bool = False) -> DeliveredContact:
    """Contact duration (s) and restitution a scene's constants deliver at its time step.

    The constants of :func:`pair_constants` make a continuous-time collision last
    ``t_c`` (s) and end with ``restitution``; stepped at ``dt = t_c / N`` the collision
    is shorter and loses more energy. Both depend only on ``restitution`` and ``N``,
    the same for every type pair and the walls (``k_n`` scales with the pair's
    effective mass). ``docs/stability.md`` measured the engine's: ``t_c`` 3.3 % short
    and ``e`` 18 % low at ``N = 20`` for ``e = 0.2``, the worst over contact phases;
    averaged over phases ``e`` is 8 % low. With ``limit_force`` (no pull at the end
    of a contact) the same constants deliver ``e = 0.31``, 57 % more.

    >>> d = delivered_contact(5e-4, 0.2, 20)
    >>> round(d.t_c / 5e-4 - 1, 3), round(d.restitution / 0.2 - 1, 3), round(d.restitution_worst / 0.2 - 1, 3)
    (-0.033, -0.08, -0.186)
    >>> round(delivered_contact(5e-4, 0.2, 1000).restitution, 3)
    0.2
    """
    log_e = math.log(restitution)
    omega_sq = (math.pi**2 + log_e**2) / t_c**2
    gamma = -2.0 * log_e / t_c
    dt = t_c / steps_per_collision
    runs = [_stepped_collision(omega_sq, gamma, dt, (k + 0.5) / phases, limit_force) for k in range(phases)]
    return DeliveredContact(t_c=sum(r[0] for r in runs) / phases * dt, restitution=sum(r[1] for r in runs) / phases,
                            restitution_worst=min(r[1] for r in runs), steps_per_collision=steps_per_collision)


def input_restitution(target: float, steps_per_collision: int, *, limit_force: bool = False) -> float:
    """The restitution to build the constants from so that ``N`` steps per collision deliver ``target``.

    The stepped collision dissipates more than its constants say
    (:func:`delivered_contact`); this solves ``delivered(e_in, N) = target`` for
    ``e_in`` (Brent's method), so ``contacts.restitution_target: delivered`` gives the
    asked ``e`` in the engine. The contact duration the constants then deliver is
    :func:`delivered_contact` of ``e_in``.

    Raises
    ------
    ConfigError
        When no input restitution delivers ``target`` at this ``N``.

    >>> e_in = input_restitution(0.2, 20)
    >>> round(e_in, 3), round(delivered_contact(5e-4, e_in, 20).restitution, 4)
    (0.215, 0.2)
    >>> round(input_restitution(0.2, 20, limit_force=True), 3)
    0.054
    """
    from scipy.optimize import brentq

    def miss(e_in: float) -> float:
        return delivered_contact(1.0, e_in, steps_per_collision, limit_force=limit_force).restitution - target

    hi = 1.0 - 1e-9
    if miss(hi) < 0.0:
        raise ConfigError(f"restitution {target!r} cannot be delivered at N = t_c/dt = {steps_per_collision}: "
                          f"even undamped contacts deliver {miss(hi) + target:.4g}; raise run.steps_per_collision")
    # Walk down from e = 1 to the first input that delivers too little: the delivered
    # e falls with the input there (at very low inputs a coarse step overshoots the
    # dashpot and the delivered e rises again, a branch to stay off).
    upper, lower = hi, hi
    while miss(lower) > 0.0:
        upper, lower = lower, lower * 0.9
        if lower < 1e-3:
            raise ConfigError(f"restitution {target!r} cannot be delivered at N = t_c/dt = {steps_per_collision} "
                              f"with limit_force = {limit_force}: raise run.steps_per_collision")
    return float(brentq(miss, lower, upper, xtol=1e-10))
