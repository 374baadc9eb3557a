"""Measure: from dump files to numbers with uncertainties.

Owns the dump reader (:mod:`~granmix.measure.dumps`), the deposit analysis of a heap
(:mod:`~granmix.measure.deposit`, driving :mod:`~granmix.measure.surface`: free surface and
flowing layer of a frame; :mod:`~granmix.measure.heap_input`: the pass over the frames;
:mod:`~granmix.measure.centroid`: deposition times, streamwise profile, centroid and its
jackknife error; :mod:`~granmix.measure.heap_metrics`: time windows and metrics.json),
flowing-layer kinematics
(:mod:`~granmix.measure.kinematics`), the chute's flowing-layer measurement per bin and
time window (:mod:`~granmix.measure.layer`), the MPI frame sharing
(:mod:`~granmix.measure.parallel`) and the files a measurement leaves
(:mod:`~granmix.measure.outputs`). May import: :mod:`granmix.core`,
:mod:`granmix.scenes` and :mod:`granmix.runs`.
"""
