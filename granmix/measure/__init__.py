"""Measure: from dump files to numbers with uncertainties.

Owns the dump reader (:mod:`~granmix.measure.dumps`), the deposit analysis of a heap
(:mod:`~granmix.measure.deposit`: free surface, flowing layer, deposition times,
streamwise profile, centroid and its jackknife error), flowing-layer kinematics
(:mod:`~granmix.measure.kinematics`), the MPI frame sharing
(:mod:`~granmix.measure.parallel`) and the files a measurement leaves
(:mod:`~granmix.measure.outputs`). May import: :mod:`granmix.core`,
:mod:`granmix.scenes` and :mod:`granmix.runs`.
"""
