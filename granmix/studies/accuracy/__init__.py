"""Error against run time: what a DEM answer for ``xbar_l - 0.5`` costs and how far to trust it
(physics brief §8, ``docs/accuracy.md``), split by step: the study and its runs
(:mod:`~granmix.studies.accuracy.study`), rendering, running and costing them
(:mod:`~granmix.studies.accuracy.runs`), measuring them and tabulating the records
(:mod:`~granmix.studies.accuracy.measure`), the resolve rule and the chosen settings
(:mod:`~granmix.studies.accuracy.choose`), and the table, figures and defaults
(:mod:`~granmix.studies.accuracy.report`).
"""
