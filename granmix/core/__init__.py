"""The shared core every stage may use: errors, physical constants, the class rule,
file I/O and the schema door.

It owns what more than one stage needs and nothing that knows a scene, a run or a
model: :mod:`~granmix.core.errors` (the exception hierarchy),
:mod:`~granmix.core.constants` (gravity, the mixed band),
:mod:`~granmix.core.classify` (offset and uncertainty to rising / mixed / sinking /
undecided), :mod:`~granmix.core.io` (atomic writes, JSON and YAML reading with the
file named in every error) and :mod:`~granmix.core.schema` (JSON Schema loading,
defaults, layering and validation). It imports nothing else of granmix.
"""
