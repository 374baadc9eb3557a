"""Scene files: schema, defaults, presets and the checks that span several fields.

The JSON Schema in ``workflow/schemas/scene.schema.yaml`` is the single definition of
every field, its unit, default and range; the Snakefile validates configs against the
same files. A scene is resolved in three layers: schema defaults, then a preset
(``paper``, ``demo``, ``tiny``), then the user's file. Each layer is checked against the
schema on its own so an error names the file it came from.

Examples
--------
>>> scene = load_scene("tiny")
>>> scene["species"]["d_s"], scene["contacts"]["t_c"]
(0.002, 0.0005)
>>> load_scene({"species": {"R_d": 0.8}})
Traceback (most recent call last):
...
granmix.errors.ConfigError: <dict>: species.R_d = 0.8: must be >= 1 (the larger species is l, so R_d = d_l / d_s >= 1)
"""

from __future__ import annotations

import copy
import functools
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from granmix.errors import ConfigError

PACKAGE_DIR = Path(__file__).resolve().parent
PRESET_DIR = PACKAGE_DIR / "data" / "scenes"
PRESETS: tuple[str, ...] = ("paper", "demo", "tiny")

#: Smallest N = t_c / dt at which the heaps of the stability battery stay stable
#: (``docs/stability.md``, ``granmix check-stability``): dt = t_c/10 passes at t_c = 5e-4
#: and 5e-5 s; dt = t_c/8 exceeds the overlap limit (pair overlaps 14.1 % and wall
#: overlaps 19.2 % of the smallest diameter, against 10 %) and, at t_c = 5e-5 s, throws
#: particles at 8.6 times their free-fall speed; from t_c/6 energy is created and
#: from t_c/5 LIGGGHTS loses particles.
MIN_STABLE_STEPS_PER_COLLISION = 10
#: Smallest allowed N = t_c / dt, for accuracy. Measured in LIGGGHTS
#: (``docs/stability.md``): over a sweep of contact phases, the worst contact-duration
#: error is 6.0 % at N = 12 and 4.6 % at N = 15.
MIN_STEPS_PER_COLLISION = 15
#: Largest overlap scale (:func:`granmix.stability.overlap_scale`: the peak overlap, in
#: smallest diameters, of a heavy particle landing at 1 m/s on a light one backed by the
#: heap) accepted without a :class:`~granmix.errors.SoftContactWarning`. Above it the
#: battery's runs stayed stable (no energy growth, no loss) but overlapped by more than
#: 10 % of the smallest diameter; the source study used t_c = 0.5 ms throughout, so such
#: scenes are run with a warning naming the t_c that would cure it, not refused.
#: The stability battery ran within its 10 % overlap limit: R_rho = 3 at
#: t_c = 5e-4 s, scale 0.2254, 8.1 %. Every battery scene above it (within
#: MAX_MASS_RATIO) exceeded the limit, from R_rho = 4 (scale 0.26, 10.3 %) through
#: R_d = 2 with R_rho = 2 to 4 (15.9 to 18.7 %) to R_d = 3 (23.5 %); halving t_c brought
#: the extremes back within it.
MAX_OVERLAP_SCALE = 0.2254
#: Largest ratio of the heaviest to the lightest particle mass that the stability battery
#: ran safely: 135 (R_d = 3, R_rho = 5 at t_c = 1e-4 s). At 270 (R_d = 3, R_rho = 10)
#: light particles were thrown out of the heap at up to 18.6 times their free-fall speed
#: and LIGGGHTS lost particles, with t_c down to 5e-5 s and N up to 40.
MAX_MASS_RATIO = 135.0
#: Smallest gap between the side plates, in largest-particle diameters. Below two the
#: large particles can no longer pass each other across the gap and the flow is no
#: longer a quasi-2D granular layer. (The stability battery ran gaps down to
#: 1.2 largest diameters without an instability; at 1.05 the feed jams.)
MIN_GAP_IN_LARGE_DIAMETERS = 2.0
#: Largest solid fraction one insertion event may fill in the feed region: random
#: placement with an overlap check fails to place all particles well before 0.3.
MAX_FEED_REGION_FILL = 0.25

# Ranges set by the stability battery, said when they are exceeded.
_RANGE_HINTS = {
    "species.R_d": "the range the stability battery measured, docs/stability.md",
    "species.R_rho": "0.1 to 10 is the range the stability battery measured, docs/stability.md",
}
# A few fields have physical meanings worth repeating when they are violated.
_FIELD_HINTS = {
    "species.R_d": "the larger species is l, so R_d = d_l / d_s >= 1",
    "species.R_rho": "R_rho = rho_l / rho_s is a ratio of densities",
    "feed.c_l": "c_l is a volume fraction",
    "contacts.restitution": "restitution is in (0, 1]",
    "contacts.t_c": "t_c is a collision time in s",
}


def schema_dir() -> Path:
    """Directory holding the JSON Schemas (``workflow/schemas`` in a checkout)."""
    bundled = PACKAGE_DIR / "_schemas"
    if bundled.is_dir():
        return bundled
    return PACKAGE_DIR.parent / "workflow" / "schemas"


@functools.cache
def load_schema(name: str) -> dict[str, Any]:
    """Return the parsed schema ``<name>.schema.yaml``."""
    path = schema_dir() / f"{name}.schema.yaml"
    with path.open() as fh:
        return yaml.safe_load(fh)


def schema_defaults(schema: Mapping[str, Any]) -> dict[str, Any]:
    """Nested dictionary of the ``default`` of every property of an object schema."""
    out: dict[str, Any] = {}
    for key, sub in schema.get("properties", {}).items():
        if sub.get("type") == "object" and "properties" in sub:
            out[key] = schema_defaults(sub)
        elif "default" in sub:
            out[key] = copy.deepcopy(sub["default"])
    return out


def deep_merge(base: Mapping[str, Any], top: Mapping[str, Any]) -> dict[str, Any]:
    """Return ``base`` updated recursively by ``top`` (neither is modified)."""
    out = copy.deepcopy(dict(base))
    for key, value in top.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _field_path(error: Any) -> str:
    parts = [str(p) for p in error.absolute_path]
    return ".".join(parts) if parts else "(top level)"


def _describe(error: Any) -> str:
    """Turn a jsonschema error into 'field = value: what is allowed'."""
    field = _field_path(error)
    validator = error.validator
    value = error.instance
    hint = _FIELD_HINTS.get(field)
    suffix = f" ({hint})" if hint else ""
    if validator == "additionalProperties":
        allowed = sorted(error.schema.get("properties", {}))
        extra = sorted(set(value) - set(allowed)) if isinstance(value, Mapping) else []
        where = field if field != "(top level)" else "top level"
        return f"unknown key(s) {', '.join(map(repr, extra))} at {where}; allowed keys are: {', '.join(allowed)}"
    if validator == "type":
        return f"{field} = {value!r}: must be of type {error.validator_value}, not {type(value).__name__}"
    if validator == "minimum":
        if field == "species.R_rho":
            suffix = f" ({_RANGE_HINTS[field]})"
        return f"{field} = {value!r}: must be >= {error.validator_value}{suffix}"
    if validator == "exclusiveMinimum":
        return f"{field} = {value!r}: must be > {error.validator_value}{suffix}"
    if validator == "maximum":
        hint = _RANGE_HINTS.get(field)
        return f"{field} = {value!r}: must be <= {error.validator_value}" + (f" ({hint})" if hint else suffix)
    if validator == "exclusiveMaximum":
        return f"{field} = {value!r}: must be < {error.validator_value}{suffix}"
    if validator == "enum":
        return f"{field} = {value!r}: must be one of {', '.join(map(repr, error.validator_value))}"
    return f"{field} = {value!r}: {error.message}"


def validate(data: Mapping[str, Any], schema_name: str, *, source: str) -> None:
    """Check ``data`` against a granmix schema; raise :class:`ConfigError` on the first problem.

    Parameters
    ----------
    data : mapping
        The parsed file.
    schema_name : str
        ``scene``, ``grid`` or another name under ``workflow/schemas``.
    source : str
        The file name (or a label) to put in the message.
    """
    import jsonschema

    schema = load_schema(schema_name)
    validator_cls = jsonschema.validators.validator_for(schema)
    validator = validator_cls(schema)
    errors = sorted(validator.iter_errors(data), key=lambda e: (len(e.absolute_path), list(map(str, e.absolute_path))))
    if errors:
        raise ConfigError(f"{source}: {_describe(errors[0])}")


def read_yaml(path: Path) -> dict[str, Any]:
    """Read a YAML mapping; errors name the file."""
    try:
        with Path(path).open() as fh:
            data = yaml.safe_load(fh)
    except FileNotFoundError as err:
        raise ConfigError(f"{path}: no such file") from err
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not valid YAML: {err}") from err
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of fields, found {type(data).__name__}")
    return data


def _preset(name: str) -> dict[str, Any]:
    if name not in PRESETS:
        raise ConfigError(f"preset = {name!r}: must be one of {', '.join(PRESETS)}")
    path = PRESET_DIR / f"{name}.yaml"
    data = read_yaml(path)
    validate(data, "scene", source=str(path))
    return data


def load_scene(
    source: str | Path | Mapping[str, Any],
    overrides: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Resolve a scene from a preset name, a YAML file or a mapping, and check it.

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
    if isinstance(source, Mapping):
        label, user = "<dict>", dict(source)
    elif isinstance(source, str) and source in PRESETS:
        label, user = f"preset {source}", {"preset": source}
    else:
        label, user = str(source), read_yaml(Path(source))
    validate(user, "scene", source=label)
    layers = [schema_defaults(load_schema("scene"))]
    if "preset" in user:
        layers.append(_preset(user["preset"]))
    layers.append(user)
    if overrides:
        validate(overrides, "scene", source=f"{label} (overrides)")
        layers.append(dict(overrides))
    scene: dict[str, Any] = {}
    for layer in layers:
        scene = deep_merge(scene, layer)
    scene.pop("preset", None)
    validate(scene, "scene", source=label)
    check_scene(scene, source=label)
    return scene


def check_scene(scene: Mapping[str, Any], *, source: str) -> None:
    """Checks that involve more than one field; raise :class:`ConfigError` on failure.

    Parameters
    ----------
    scene : mapping
        A resolved scene (every field present).
    source : str
        File name or label for the message.
    """
    from granmix.geometry import feed_region_height, required_height, scene_layout

    sp, geo, feed, con, run = (scene[k] for k in ("species", "geometry", "feed", "contacts", "run"))
    d_l = sp["R_d"] * sp["d_s"]
    d_max = max(d_l, sp["d_s"]) * (1.0 + sp["size_spread"])
    min_gap = MIN_GAP_IN_LARGE_DIAMETERS * d_max
    if geo["gap"] < min_gap:
        raise ConfigError(
            f"{source}: geometry.gap = {geo['gap']!r} m cannot hold the large particles: it must be at least "
            f"{MIN_GAP_IN_LARGE_DIAMETERS:g} largest diameters = {min_gap:.4g} m (largest diameter {d_max:.4g} m)"
        )
    check_run(scene, source=source)
    dt = con["t_c"] / run["steps_per_collision"]
    if feed["insert_interval"] < dt:
        raise ConfigError(f"{source}: feed.insert_interval = {feed['insert_interval']!r} s is shorter than the time step {dt:.4g} s")
    if geo["feed_length"] < 3.0 * d_max or geo["feed_length"] > 0.5 * geo["width"]:
        raise ConfigError(
            f"{source}: geometry.feed_length = {geo['feed_length']!r} m: must lie between three largest diameters "
            f"({3.0 * d_max:.4g} m) and half the heap width ({0.5 * geo['width']:.4g} m)"
        )
    feed_height = feed_region_height(feed["inlet_speed"], feed["insert_interval"], d_max)
    solid_rate = feed["packing_fraction"] * feed["q"] * geo["gap"]
    per_event = solid_rate * feed["insert_interval"]
    region = geo["feed_length"] * geo["gap"] * feed_height
    if per_event > MAX_FEED_REGION_FILL * region:
        fill = per_event / region
        raise ConfigError(
            f"{source}: the feed region cannot take feed.q = {feed['q']!r} m^2/s: one insertion event of "
            f"{per_event:.4g} m^3 of solid would fill {fill:.0%} of the {region:.4g} m^3 region, and at most "
            f"{MAX_FEED_REGION_FILL:.0%} can be placed without overlaps; lengthen geometry.feed_length, "
            "raise feed.inlet_speed or shorten feed.insert_interval"
        )
    layout = scene_layout(scene, d_max)
    if geo["height"] is not None and geo["height"] < required_height(layout):
        raise ConfigError(
            f"{source}: geometry.height = {geo['height']!r} m is too low: the feed region above the final heap "
            f"needs at least {required_height(layout):.4g} m (or set it to null to derive it)"
        )
    if not math.isfinite(dt) or dt <= 0:
        raise ConfigError(f"{source}: the time step t_c/N = {dt!r} s is not positive")
    from granmix.stability import mass_ratio, overlap_scale

    ratio = mass_ratio(scene)
    if ratio > MAX_MASS_RATIO * (1.0 + 1e-9):
        raise ConfigError(
            f"{source}: species.R_d = {sp['R_d']!r} with species.R_rho = {sp['R_rho']!r} makes the heaviest particle "
            f"{ratio:.4g} times as heavy as the lightest: the stability battery (docs/stability.md) ran mass ratios "
            f"up to {MAX_MASS_RATIO:g} safely, and at 270 (R_d = 3, R_rho = 10) light particles were thrown out of the "
            f"heap at up to 18.6 times their free-fall speed even with t_c = 5e-5 s and dt = t_c/40; "
            f"keep R_rho * R_d^3 (with the size spread) between 1/{MAX_MASS_RATIO:g} and {MAX_MASS_RATIO:g}"
        )
    scale = overlap_scale(scene)
    if scale > MAX_OVERLAP_SCALE * (1.0 + 1e-9):
        import warnings

        from granmix.errors import SoftContactWarning

        t_c_max = con["t_c"] * MAX_OVERLAP_SCALE / scale
        warnings.warn(
            SoftContactWarning(
                f"{source}: contacts.t_c = {con['t_c']!r} s is soft for particles whose masses differ {ratio:.3g}-fold: "
                f"a heavy particle landing on a light one meets the light pair's spring and overlaps it deeply "
                f"(overlap scale {scale:.3g}, above {MAX_OVERLAP_SCALE:.4g}); in the stability battery (docs/stability.md) "
                f"such scenes ran stably but exceeded the overlap limit of 10 % of the smallest diameter "
                f"(at t_c = 5e-4 s: R_rho = 4 10.3 %, R_d = 2 with R_rho = 4 18.7 %, R_d = 3 23.5 %); "
                f"contacts.t_c <= {t_c_max:.3g} s keeps overlaps within it"
            ),
            stacklevel=3,
        )


def check_run(scene: Mapping[str, Any], *, source: str) -> None:
    """Checks of the ``run`` block shared by every scene kind (heap, chute).

    The time step against the stability and accuracy limits, and the output intervals
    against the time step and the duration; :class:`ConfigError` on failure.
    """
    con, run = scene["contacts"], scene["run"]
    n = run["steps_per_collision"]
    if n < MIN_STABLE_STEPS_PER_COLLISION:
        raise ConfigError(
            f"{source}: run.steps_per_collision = {n}: dt = t_c/{n} is unstable: dt = t_c/8 exceeded the overlap "
            f"limit in the stability battery (docs/stability.md: overlaps of 14.1 % of the smallest diameter "
            f"between particles and 19.2 % against a wall, 10 % allowed; at t_c = 5e-5 s particles thrown at "
            f"8.6 times their free-fall speed), and from t_c/5 on LIGGGHTS lost particles; "
            f"use run.steps_per_collision >= {MIN_STEPS_PER_COLLISION}"
        )
    if n < MIN_STEPS_PER_COLLISION:
        raise ConfigError(
            f"{source}: run.steps_per_collision = {n}: dt = t_c/{n} is coarser than the safety limit "
            f"t_c/{MIN_STEPS_PER_COLLISION}: in LIGGGHTS a binary collision then lasts more than 5 % shorter than t_c "
            f"and its restitution is off by up to 30 % (docs/stability.md), and at t_c/10 the demo heap's bed never came "
            f"to rest (docs/accuracy.md); use run.steps_per_collision >= {MIN_STEPS_PER_COLLISION}"
        )
    dt = con["t_c"] / n
    for field in ("dump_interval", "restart_interval", "thermo_interval"):
        if run[field] < dt:
            raise ConfigError(f"{source}: run.{field} = {run[field]!r} s is shorter than the time step {dt:.4g} s")
    if run["dump_interval"] > run["duration"]:
        raise ConfigError(
            f"{source}: run.dump_interval = {run['dump_interval']!r} s exceeds run.duration = {run['duration']!r} s: "
            "the run would write no particle dump"
        )
