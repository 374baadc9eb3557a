"""granmix: design bidisperse granular mixtures that do not segregate, and check them with DEM.

The package is organised one module per stage of the data flow (see README):
``config`` (validated scenes), ``contacts`` (spring-dashpot constants), ``scenes``
(rendered LIGGGHTS run directories), ``runner`` (MPI runs), ``dumps`` and
``analysis`` (deposit measurements), ``coefficients``, ``model``, ``design`` and
``continuum`` (the segregation model), ``plots`` and ``render`` (figures).

All physical quantities are in SI units.
"""

__version__ = "0.1.0"
