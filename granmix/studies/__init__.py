"""Studies: workflows that measure granmix itself.

Owns the cost-accuracy study (:mod:`~granmix.studies.accuracy`), the calibration of
coefficient sets from chute runs (:mod:`~granmix.studies.calibration`) and the
stability battery (:mod:`~granmix.studies.stability`); each is a subpackage split by
step (configuration, runs, measurement, analysis, report). A study composes the
earlier stages and adds only what is its own. May import every earlier stage:
:mod:`granmix.core`, :mod:`granmix.scenes`, :mod:`granmix.runs`,
:mod:`granmix.measure`, :mod:`granmix.model`, :mod:`granmix.grids` and
:mod:`granmix.figures`; never :mod:`granmix.cli`.
"""
