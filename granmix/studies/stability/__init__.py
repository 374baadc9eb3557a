"""The stability battery: short LIGGGHTS heaps of stiff and extreme scenes, measured, and the validation limits they justify.

Owns the battery's cases and pass/fail thresholds (:mod:`~granmix.studies.stability.cases`),
the indicators read from a run's samples, log and last dump and the verdict on them
(:mod:`~granmix.studies.stability.measure`), rendering and running the cases
(:mod:`~granmix.studies.stability.run`), the sweep of binary collisions against the
time step (:mod:`~granmix.studies.stability.collision`) and the tables and proposed
limits of ``granmix check-stability`` (:mod:`~granmix.studies.stability.report`); the
battery's heap scene itself is :mod:`granmix.scenes.battery`. Callers import from the
submodules. May import :mod:`granmix.core`, :mod:`granmix.scenes`, :mod:`granmix.runs`
and :mod:`granmix.measure`; never :mod:`granmix.cli`.
"""
