"""Scenes: from a scene file to every number a LIGGGHTS input needs.

Owns the scene schemas' layering (:mod:`~granmix.scenes.layering`), the limits a scene
must respect (:mod:`~granmix.scenes.limits`), contact constants
(:mod:`~granmix.scenes.contacts`), heap geometry (:mod:`~granmix.scenes.geometry`),
the engine block and templates every type shares (:mod:`~granmix.scenes.engine`), the
scene-type protocol (:mod:`~granmix.scenes.protocol`) and its registry
(:mod:`~granmix.scenes.types`), one module per scene type (:mod:`~granmix.scenes.heap`,
:mod:`~granmix.scenes.chute`, the stability battery's heap :mod:`~granmix.scenes.battery`,
the binary collision :mod:`~granmix.scenes.collision`) and the
cost model (:mod:`~granmix.scenes.cost`). Scenes compute; they write no run directory
(the run-directory layer, :mod:`granmix.runs.rundir`, writes what they return); the
binary collision alone runs its own two-particle engine job in a temporary directory,
because it verifies the contact constants this stage computes. May import:
:mod:`granmix.core` only.
"""
