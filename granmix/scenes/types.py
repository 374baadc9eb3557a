"""The registry of scene types: name to :class:`~granmix.scenes.protocol.SceneType`.

>>> sorted(SCENE_TYPES)
['chute', 'heap']
>>> scene_type("heap").analysis
'deposit'
"""

from __future__ import annotations

from granmix.core.errors import ConfigError
from granmix.scenes.chute import CHUTE
from granmix.scenes.heap import HEAP
from granmix.scenes.protocol import SceneType

#: Every scene type granmix can build, by name.
SCENE_TYPES: dict[str, SceneType] = {t.name: t for t in (HEAP, CHUTE)}


def scene_type(name: str) -> SceneType:
    """The scene type called ``name``; a :class:`ConfigError` lists the known ones."""
    try:
        return SCENE_TYPES[name]
    except KeyError:
        raise ConfigError(f"scene type {name!r} is not known; granmix has: {', '.join(sorted(SCENE_TYPES))}") from None
