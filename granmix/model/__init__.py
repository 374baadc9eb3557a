"""Model: the segregation-velocity model and what is computed from it.

Owns coefficient sets and their file format (:mod:`~granmix.model.coefficients`), the
model's equilibrium and direction (:mod:`~granmix.model.segregation`), mixture design
by inversion (:mod:`~granmix.model.design`) and the continuum bounded-heap solver
(:mod:`~granmix.model.continuum`). It knows no run directory. May import:
:mod:`granmix.core` (and :mod:`granmix.scenes` for a scene's geometry).
"""
