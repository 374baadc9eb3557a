"""Scene layering: schema defaults, then a preset, then the user's file, then overrides.

Every scene type resolves its files here (:func:`resolve`): each layer is checked
against the type's schema on its own (:func:`granmix.core.schema.validate`: every number
finite, integer fields integers, every range), so an error names the file it came from;
the merged scene is checked again and then by the type's cross-field checks. A scene
file that names no field is refused (a preset is named, ``granmix render paper``). The
heap's presets (``paper``, ``demo``, ``tiny``) live in ``granmix/data/scenes/``.

Examples
--------
>>> scene = load_scene("tiny")
>>> scene["species"]["d_s"], scene["contacts"]["t_c"]
(0.002, 0.0005)
>>> load_scene({"species": {"R_d": 0.8}})
Traceback (most recent call last):
...
granmix.core.errors.ConfigError: <dict>: species.R_d = 0.8: must be >= 1 (the larger species is l, so R_d = d_l / d_s >= 1)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from granmix.core.errors import ConfigError
from granmix.core.schema import PACKAGE_DIR, deep_merge, load_schema, read_yaml, schema_defaults, suggest, validate

PRESET_DIR = PACKAGE_DIR / "data" / "scenes"
PRESETS: tuple[str, ...] = ("paper", "demo", "tiny")

Check = Callable[[Mapping[str, Any]], None]


def _preset(name: str) -> dict[str, Any]:
    if name not in PRESETS:
        raise ConfigError(f"preset = {name!r}: must be one of {', '.join(PRESETS)}")
    path = PRESET_DIR / f"{name}.yaml"
    return validate(read_yaml(path), "scene", source=str(path))


def empty_file_message(label: str, schema: str, presets: tuple[str, ...]) -> str:
    """The refusal of a scene file that names no field (it would silently be all defaults).

    >>> empty_file_message("s.yaml", "scene", PRESETS)
    's.yaml: the scene file names no field; to render a preset say so: `granmix render paper`'
    """
    text = f"{label}: the scene file names no field; "
    if presets:
        return text + f"to render a preset say so: `granmix render {presets[0]}`"
    name = schema_defaults(load_schema(schema)).get("name", schema)
    return text + (f"a scene file names the fields it changes from workflow/schemas/{schema}.schema.yaml; "
                   f"to take every default say so: `name: {name}`")


def read_source(source: str | Path | Mapping[str, Any], *, presets: tuple[str, ...] = (),
                schema: str = "scene") -> tuple[str, dict[str, Any]]:
    """``(label, fields)`` of a scene source: a mapping, a preset name or a YAML file.

    A file that names no field (empty, or only comments) is refused; a mapping may be
    empty (every default, as a calibration's ``scene:`` says).
    """
    if isinstance(source, Mapping):
        return "<dict>", dict(source)
    if isinstance(source, str) and source in presets:
        return f"preset {source}", {"preset": source}
    path = Path(source)
    if presets and not path.exists() and path.suffix == "" and len(path.parts) == 1:
        close = suggest(str(source), presets)
        raise ConfigError(f"{source}: no such file, and not a preset ({', '.join(presets)})"
                          + (f"; did you mean {close!r}?" if close else ""))
    data = read_yaml(path)
    if not data:
        raise ConfigError(empty_file_message(str(source), schema, presets))
    return str(source), data


def resolve(
    schema: str,
    source: str | Path | Mapping[str, Any],
    overrides: Mapping[str, Any] | None = None,
    *,
    presets: tuple[str, ...] = (),
    check: Callable[[Mapping[str, Any], str], None] | None = None,
    label: str | None = None,
) -> dict[str, Any]:
    """Layer and validate a scene of the schema ``schema``; return the full scene.

    Parameters
    ----------
    schema : str
        Schema name (``scene`` for the heap, ``chute``, ...).
    source : str, Path or mapping
        A preset name (if ``presets`` names it), a YAML file or a parsed mapping.
    overrides : mapping, optional
        Fields applied on top, as a nested mapping (e.g. one grid point).
    presets : tuple of str
        Preset names this schema knows (only the heap has presets).
    check : callable, optional
        ``check(scene, label)``: the cross-field checks of the scene type, run on the
        merged scene; ``None`` skips them (the stability battery measures scenes beyond
        the limits).
    label : str, optional
        Name of the source in messages (default: the file name, ``<dict>`` or ``preset NAME``).
    """
    src_label, user = read_source(source, presets=presets, schema=schema)
    label = label or src_label
    user = validate(user, schema, source=label)
    layers = [schema_defaults(load_schema(schema))]
    if "preset" in user:
        layers.append(_preset(user["preset"]))
    layers.append(user)
    if overrides:
        layers.append(validate(overrides, schema, source=f"{label} (overrides)"))
    scene: dict[str, Any] = {}
    for layer in layers:
        scene = deep_merge(scene, layer)
    scene.pop("preset", None)
    scene = validate(scene, schema, source=label)
    if check is not None:
        check(scene, label)
    return scene


def load_scene(
    source: str | Path | Mapping[str, Any],
    overrides: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Resolve a heap scene from a preset name, a YAML file or a mapping, and check it.

    Parameters
    ----------
    source : str, Path or mapping
        A preset name (``paper``, ``demo``, ``tiny``), the path of a scene YAML file, or
        an already parsed mapping.
    overrides : mapping, optional
        Fields applied on top, as a nested mapping (e.g. from a parameter grid).

    Returns
    -------
    dict
        The full scene with every field present, SI units.

    Raises
    ------
    ConfigError
        Naming the file, the field path, the value and what is allowed.
    """
    from granmix.scenes.limits import check_scene

    return resolve("scene", source, overrides, presets=PRESETS, check=lambda s, where: check_scene(s, source=where))
