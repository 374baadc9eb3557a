"""Figures: the maps, profiles and snapshots a user reads.

Owns the equilibrium map, offset maps and concentration profiles
(:mod:`~granmix.figures.plots`), the rendered snapshots through the gap
(:mod:`~granmix.figures.snapshots`) and the one style every granmix figure is drawn
in, the studies' included (:mod:`~granmix.figures.style`). matplotlib and pyvista are
imported inside the functions that draw. May import every earlier stage: :mod:`granmix.core`,
:mod:`granmix.scenes`, :mod:`granmix.runs`, :mod:`granmix.measure`,
:mod:`granmix.model` and :mod:`granmix.grids`.
"""
