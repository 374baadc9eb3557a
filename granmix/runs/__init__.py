"""Runs: run directories and the engine that fills them.

Owns the run-directory layer (:mod:`~granmix.runs.rundir`, the only code that reads or
writes ``scene.json``, ``case.json``, ``run.json``, ``segments.json`` and
``metrics.json``) and the LIGGGHTS launcher with its log monitor and resume logic
(:mod:`~granmix.runs.runner`). May import: :mod:`granmix.core` and
:mod:`granmix.scenes`.
"""
