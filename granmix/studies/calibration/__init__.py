"""Calibrating ``C_1`` and ``C_2`` of the segregation model from periodic-chute runs (physics brief §3 and §7).

Owns the calibration workflow, one module per step and a ``granmix calibrate`` command
each: the configuration and its grid of chute runs with their cost
(:mod:`~granmix.studies.calibration.config`, ``calibrate plan``), rendering, running and
measuring them into the per-bin table (:mod:`~granmix.studies.calibration.runs`,
``calibrate run`` and ``calibrate measure``), the per-point fits and the surfaces over
``(ln R_d, ln R_rho)`` (:mod:`~granmix.studies.calibration.fit`), the analysis and the
coefficient set with its provenance (:mod:`~granmix.studies.calibration.build`,
``calibrate fit``) and the fit report (:mod:`~granmix.studies.calibration.report`,
``calibrate report``); the measurement of one run's flowing layer is the measure
stage's (:mod:`granmix.measure.layer`). May import :mod:`granmix.core`,
:mod:`granmix.scenes`, :mod:`granmix.runs`, :mod:`granmix.measure` and
:mod:`granmix.model`; never :mod:`granmix.cli`.
"""
