"""Physical and classification constants shared by every stage (SI units).

>>> GRAVITY, MIXED_BAND
(9.81, 0.015)
"""

from __future__ import annotations

#: Gravitational acceleration, m/s^2, vertical (physics brief §4).
GRAVITY: float = 9.81
#: Half-width of the "no segregation" band of the centroid offset ``xbar_l - 0.5``
#: (dimensionless), the source study's criterion (physics brief §5).
MIXED_BAND: float = 0.015
#: Number of standard errors a class needs to be claimed (``z`` in
#: :func:`granmix.core.classify.classify_offset`).
CLASS_Z: float = 2.0
