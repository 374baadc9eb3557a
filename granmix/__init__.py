"""granmix: design bidisperse granular mixtures that do not segregate, and check them with DEM.

The package has one subpackage per stage of the data flow (docs/architecture.md); a
stage uses only the stages before it:

:mod:`granmix.core` (errors, constants, schema, ids, atomic I/O), :mod:`granmix.scenes`
(validated scenes and their LIGGGHTS input), :mod:`granmix.runs` (run directories, the
MPI runner), :mod:`granmix.measure` (dumps and deposit measurements),
:mod:`granmix.model` (coefficient sets, the segregation model, design, the continuum
heap), :mod:`granmix.grids` (parameter grids and their tables), :mod:`granmix.figures`,
:mod:`granmix.studies` (calibration, accuracy, stability) and :mod:`granmix.cli` (the
``granmix`` command).

All physical quantities are in SI units.
"""

#: The package version: the only place it is written (pyproject.toml reads it from here).
__version__ = "0.1.0"
