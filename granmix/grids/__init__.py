"""Grids: parameter grids as cases with stable ids, and their tables.

Owns grid loading and the case directories of the workflow (:mod:`~granmix.grids.cases`;
a grid names its scene type and every case goes through that type's protocol) and the
one-row-per-case summary (:mod:`~granmix.grids.summary`). May import:
:mod:`granmix.core`, :mod:`granmix.scenes`, :mod:`granmix.runs`,
:mod:`granmix.measure` and :mod:`granmix.model`.
"""
