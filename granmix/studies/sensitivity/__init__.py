"""The sensitivity screen of the modelling choices the source study leaves unstated (docs/fidelity.md).

Split by step: :mod:`~granmix.studies.sensitivity.design` (the configuration, the
two-level design and its chute cases), :mod:`~granmix.studies.sensitivity.runs`
(render, run, measure each case), :mod:`~granmix.studies.sensitivity.effects` (main
effects with errors and the report).
"""
