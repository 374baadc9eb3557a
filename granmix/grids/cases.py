"""Parameter grids: from a grid YAML file to cases with stable ids.

A grid (``workflow/schemas/grid.schema.yaml``, described in ``docs/workflow.md``) names
one scene and series of cases that each change some of its fields. Every case is
resolved through :func:`granmix.scenes.layering.load_scene`, so a case with an unknown field or
a value out of range fails here, naming the grid file and the field, before any job
starts. The Snakefile and the ``granmix cases`` command both load grids with
:func:`load_grid`.

A case's id is a short hash of its resolved scene (:func:`case_id`): the same physical
case has the same id whichever series or grid file lists it and however its values
are written (``2`` or ``2.0``), and adding cases to a grid leaves the ids, and so the
directories ``results/<grid>/cases/<id>/``, of the old ones unchanged.

Examples
--------
>>> grid = load_grid({"grid": "g", "scene": "tiny",
...                   "series": [{"name": "s", "product": {"species.R_rho": [1, 2]}}]})
>>> [c.get("species.R_rho") for c in grid.series[0].cases]
[1, 2]
>>> case_id(load_scene_for_doc(2)) == case_id(load_scene_for_doc(2.0))
True
"""

from __future__ import annotations

import copy
import itertools
import json
import os
import shlex
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from granmix.core.errors import ConfigError
from granmix.core.ids import ID_EXCLUDED, canonical, case_id
from granmix.core.schema import deep_merge, dotted_fields, read_yaml, suggest, validate
from granmix.runs.rundir import read_case_record, render, write_case_record
from granmix.scenes.heap import KEY_FIELDS
from granmix.scenes.layering import load_scene
from granmix.scenes.types import SCENE_TYPES
from granmix.scenes.types import scene_type as lookup_scene_type



@dataclass(frozen=True)
class Case:
    """One grid point.

    Attributes
    ----------
    id : str
        Short hash of the resolved scene (:func:`case_id`).
    scene : dict
        The resolved scene (every field present, SI units).
    params : dict
        The dotted fields the grid set for this case (``{"species.R_d": 1.5, ...}``),
        grid and series overrides included.
    """

    id: str
    scene: dict[str, Any]
    params: dict[str, Any]
    scene_type: str = "heap"

    def get(self, dotted: str) -> Any:
        """Value of a dotted scene field, e.g. ``case.get("species.R_d")``."""
        return get_field(self.scene, dotted)

    def label(self) -> str:
        """Short text naming the case by its key parameters."""
        fields = lookup_scene_type(self.scene_type).key_fields
        return ", ".join(f"{f.rsplit('.', 1)[-1]}={self.get(f):g}" for f in fields)

    def scene_json(self) -> str:
        """The resolved scene as canonical JSON (what ``granmix case`` takes)."""
        return json.dumps(self.scene, sort_keys=True, separators=(",", ":"))


@dataclass(frozen=True)
class Series:
    """The cases of one series and the ones to render as snapshots."""

    name: str
    cases: tuple[Case, ...]
    snapshots: tuple[str, ...] = ()

    @property
    def ids(self) -> list[str]:
        """Case ids in grid order."""
        return [c.id for c in self.cases]

    def feed(self) -> float | None:
        """The feed (or initial) ``c_l`` shared by every case, or None when the cases differ."""
        values = {float(c.get(lookup_scene_type(c.scene_type).key_fields[2])) for c in self.cases}
        return values.pop() if len(values) == 1 else None


@dataclass(frozen=True)
class Grid:
    """A loaded grid: its settings and cases."""

    name: str
    source: str
    scene: str
    ranks: int
    mpi: str
    coefficients: str | None
    series: tuple[Series, ...]
    equilibrium_map: dict[str, Any] = field(default_factory=dict)
    scene_type: str = "heap"

    @property
    def cases(self) -> dict[str, Case]:
        """Every case by id (a case in several series appears once)."""
        out: dict[str, Case] = {}
        for s in self.series:
            for c in s.cases:
                out.setdefault(c.id, c)
        return out

    def series_named(self, name: str) -> Series:
        """The series called ``name``; ConfigError naming the known ones otherwise."""
        for s in self.series:
            if s.name == name:
                return s
        raise ConfigError(f"{self.source}: no series {name!r}; the grid has {', '.join(s.name for s in self.series)}")

    def case(self, case_id: str) -> Case:
        """The case with this id; ConfigError when the grid has none."""
        try:
            return self.cases[case_id]
        except KeyError:
            raise ConfigError(
                f"{self.source}: grid {self.name} has no case with id {case_id}; `granmix cases GRID.yaml` lists them"
            ) from None

    def case_dir(self, case_id: str, root: str | Path = "results") -> Path:
        """``<root>/<grid>/cases/<id>``."""
        return Path(root) / self.name / "cases" / case_id

    # The workflow's file names (workflow/rules/*.smk), kept here so they are tested.

    def case_files(self, ids: Sequence[str], name: str) -> list[str]:
        """``results/<grid>/cases/<id>/<name>`` for every id."""
        return [f"results/{self.name}/cases/{i}/{name}" for i in ids]

    def case_dirs(self, ids: Sequence[str]) -> list[str]:
        """``results/<grid>/cases/<id>`` for every id."""
        return [f"results/{self.name}/cases/{i}" for i in ids]

    def figure_files(self) -> list[str]:
        """Every figure of the grid, PNG and PDF: equilibrium map, per series the offset
        map and the profiles, and the snapshots."""
        stems = ["equilibrium-map"]
        for s in self.series:
            stems += [f"offset-map-{s.name}", f"profiles-{s.name}"]
            stems += [f"snapshot-{i}" for i in s.snapshots if f"snapshot-{i}" not in stems]
        return [f"results/{self.name}/figures/{stem}.{ext}" for stem in stems for ext in ("png", "pdf")]

    def coefficient_files(self) -> list[str]:
        """The coefficient file as a list (empty without one), for rule inputs."""
        return [self.coefficients] if self.coefficients else []

    def coefficient_option(self) -> str:
        """``--coefficients FILE`` or nothing, for the figure commands."""
        return f"--coefficients {shlex.quote(self.coefficients)}" if self.coefficients else ""

    def equilibrium_map_options(self) -> str:
        """``--R-rho-range MIN MAX --R-d-range MIN MAX`` as the grid sets them."""
        out = []
        for key, flag in (("R_rho_range", "--R-rho-range"), ("R_d_range", "--R-d-range")):
            if key in self.equilibrium_map:
                out.append(flag + " " + " ".join(f"{float(v):g}" for v in self.equilibrium_map[key]))
        return " ".join(out)


# ----------------------------------------------------------------------------- helpers


def get_field(scene: Mapping[str, Any], dotted: str) -> Any:
    """Value of ``section.field`` in a nested scene."""
    node: Any = scene
    for part in dotted.split("."):
        node = node[part]
    return node


def nest(flat: Mapping[str, Any]) -> dict[str, Any]:
    """``{"species.R_d": 2}`` -> ``{"species": {"R_d": 2}}``.

    >>> nest({"species.R_d": 2, "feed.c_l": 0.1})
    {'species': {'R_d': 2}, 'feed': {'c_l': 0.1}}
    """
    out: dict[str, Any] = {}
    for key, value in flat.items():
        node = out
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return out


def flatten(nested: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Inverse of :func:`nest` (``{"species": {"R_d": 2}}`` -> ``{"species.R_d": 2}``)."""
    out: dict[str, Any] = {}
    for key, value in nested.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, prefix=f"{name}."))
        else:
            out[name] = value
    return out


def load_scene_for_doc(R_rho: float) -> dict[str, Any]:
    """A ``tiny`` scene with the given density ratio (used by the module's examples)."""
    return load_scene("tiny", {"species": {"R_rho": R_rho}})


# ----------------------------------------------------------------------------- loading


def _resolve(kind: str, scene: str, overrides: Mapping[str, Any], where: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(resolved scene, checked overrides)`` of one case (integer fields as ``int`` in both)."""
    st = lookup_scene_type(kind)
    checked = validate(overrides, st.schema, source=where)
    try:
        return st.load(scene, checked), checked
    except ConfigError as err:
        raise ConfigError(f"{where}: {err}") from err


def _series_points(entry: Mapping[str, Any]) -> list[dict[str, Any]]:
    points = [dict(p) for p in entry.get("points") or []]
    product = entry.get("product") or {}
    if product:
        keys = list(product)
        for combo in itertools.product(*(product[k] for k in keys)):
            points.append(dict(zip(keys, combo)))
    return points


def _check_point_fields(data: Mapping[str, Any], where: str) -> None:
    """Refuse an unknown dotted field in a series' points, product or snapshots, suggesting the closest.

    Runs before the grid schema, whose pattern would only say that the name does not
    match; the fields are those of the grid's scene type (its schema's dotted leaves).
    """
    series = data.get("series")
    kind = data.get("scene_type", "heap")
    if not isinstance(series, list) or not isinstance(kind, str) or kind not in SCENE_TYPES:
        return  # the schema reports it
    known = dotted_fields(lookup_scene_type(kind).schema)
    for i, entry in enumerate(series):
        if not isinstance(entry, Mapping):
            continue
        at = f"{where}: series[{i}] ({entry.get('name', '?')})"
        blocks: list[tuple[str, Any]] = [("product", entry.get("product"))]
        for key in ("points", "snapshots"):
            items = entry.get(key)
            if isinstance(items, list):
                blocks += [(f"{key}[{k}]", item) for k, item in enumerate(items)]
        for label, block in blocks:
            for name in block if isinstance(block, Mapping) else ():
                if name in known:
                    continue
                close = suggest(str(name), known)
                hint = (f"did you mean {close!r}?" if close else
                        f"the {kind} fields are {', '.join(f for f in known if '.' in f)}")
                raise ConfigError(f"{at}.{label}: unknown field {name!r}; {hint}")


def _check_ranges(data: Mapping[str, Any], where: str) -> None:
    """The equilibrium map's axes must run from a smaller to a larger value (else the figure is mirrored)."""
    for key, (lo, hi) in (data.get("equilibrium_map") or {}).items():
        if not lo < hi:
            raise ConfigError(f"{where}: equilibrium_map.{key} = [{lo!r}, {hi!r}]: must be [min, max] with min < max")


def _check_one_feed(series: Series, kind: str, at: str) -> None:
    """A series of a deposit-measured type (the heap) has one offset map, which shows one feed."""
    st = lookup_scene_type(kind)
    if st.analysis != "deposit" or series.feed() is not None:
        return
    field_name = st.key_fields[2]
    feeds = sorted({float(c.get(field_name)) for c in series.cases})
    raise ConfigError(
        f"{at}: its cases have several feeds, {field_name} = {', '.join(f'{f:g}' for f in feeds)}; the workflow draws "
        f"one offset map per series and an offset map shows one feed: make one series per feed "
        f"(e.g. overrides: {{{field_name.split('.')[0]}: {{{field_name.split('.')[1]}: {feeds[0]:g}}}}})"
    )


#: Directory of the coefficient sets that ship with granmix.
SHIPPED_COEFFICIENTS = Path(__file__).resolve().parent.parent / "data" / "coefficients"


def resolve_coefficients(value: str, source: str) -> str:
    """The coefficient file a grid names: a shipped set by name, or a path; checked.

    A value without a directory or suffix that names a file
    ``granmix/data/coefficients/<value>.yaml`` is that shipped set (so a grid works from
    any working directory); anything else is a path, relative to the working directory.
    Returns the path; ConfigError when the file is missing or not a valid set.
    """
    from granmix.model.coefficients import load_coefficients, shipped_or_path

    if shipped_or_path(value) != Path(value):
        path = str(shipped_or_path(value))
    else:
        path = value
        if not Path(path).is_file():
            names = sorted(p.stem for p in SHIPPED_COEFFICIENTS.glob("*.yaml")) if SHIPPED_COEFFICIENTS.is_dir() else []
            raise ConfigError(
                f"{source}: coefficients = {value!r}: no such file (relative paths start from {os.getcwd()}; "
                f"shipped sets: {', '.join(names) or 'none'})"
            )
    try:
        load_coefficients(path)
    except ConfigError as err:
        raise ConfigError(f"{source}: coefficients = {value!r}: {err}") from err
    return path


def load_grid(source: str | Path | Mapping[str, Any], *, label: str | None = None) -> Grid:
    """Read and check a grid; resolve every case.

    Parameters
    ----------
    source : str, Path or mapping
        A grid YAML file, or its parsed content.
    label : str, optional
        Name of the file for messages when ``source`` is a mapping (the Snakefile passes
        the config file it read).

    Returns
    -------
    Grid

    Raises
    ------
    ConfigError
        On the first problem, naming the file, the field and what is allowed: an
        unknown key (an unknown dotted field of a point with the closest known one), a
        value that is not finite, not an integer where one is wanted, or out of range (for
        the grid or for any case's scene), a missing or invalid coefficient file, a
        snapshot matching no case, two series with one name, a series that yields no
        case, and what a later workflow rule would refuse: a heap series whose cases have
        several feeds (its offset map shows one), an equilibrium-map axis with min >= max.
    """
    if isinstance(source, Mapping):
        data, where = copy.deepcopy(dict(source)), label or "<grid>"
    else:
        data, where = read_yaml(Path(source)), label or str(source)
    _check_point_fields(data, where)
    data = validate(data, "grid", source=where)
    _check_ranges(data, where)
    kind = str(data.get("scene_type", "heap"))
    schema = lookup_scene_type(kind).schema
    scene = data.get("scene", "demo")
    base = validate(data.get("overrides") or {}, schema, source=f"{where}: overrides")
    coefficients = data.get("coefficients")
    if coefficients is not None:
        coefficients = resolve_coefficients(coefficients, where)
    names: set[str] = set()
    series = []
    for i, entry in enumerate(data["series"]):
        name = entry["name"]
        at = f"{where}: series[{i}] ({name})"
        if name in names:
            raise ConfigError(f"{at}: name {name!r} is used by an earlier series; series names must differ")
        names.add(name)
        s_over = validate(entry.get("overrides") or {}, schema, source=f"{at}.overrides")
        points = _series_points(entry)
        if not points:
            raise ConfigError(
                f"{at}: the series yields no case (points: {entry.get('points')!r}, product: {entry.get('product')!r}); "
                "give it at least one point or a product of non-empty lists, or remove it"
            )
        cases: list[Case] = []
        seen: set[str] = set()
        for k, point in enumerate(points):
            overrides = deep_merge(deep_merge(base, s_over), nest(point))
            text = ", ".join(f"{key} = {value!r}" for key, value in point.items())
            resolved, checked = _resolve(kind, scene, overrides, f"{at} case {k} ({text})")
            cid = case_id(resolved)
            if cid in seen:
                continue
            seen.add(cid)
            cases.append(Case(id=cid, scene=resolved, params=flatten(checked), scene_type=kind))
        snapshots = []
        for k, want in enumerate(entry.get("snapshots") or []):
            match = [c for c in cases if all(_same(c.get(key) if _has(c.scene, key) else None, v) for key, v in want.items())]
            if len(match) != 1:
                text = ", ".join(f"{key} = {value!r}" for key, value in want.items())
                raise ConfigError(
                    f"{at}: snapshots[{k}] ({text}) matches {len(match)} cases of the series; it must match exactly one"
                )
            snapshots.append(match[0].id)
        series.append(Series(name=name, cases=tuple(cases), snapshots=tuple(snapshots)))
        _check_one_feed(series[-1], kind, at)
    return Grid(
        name=data["grid"],
        source=where,
        scene=scene,
        ranks=int(data.get("ranks", 1)),
        mpi=str(data.get("mpi", "mpiexec")),
        coefficients=coefficients,
        series=tuple(series),
        equilibrium_map=dict(data.get("equilibrium_map") or {}),
        scene_type=kind,
    )


def _has(scene: Mapping[str, Any], dotted: str) -> bool:
    try:
        get_field(scene, dotted)
    except (KeyError, TypeError):
        return False
    return True


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return abs(float(a) - float(b)) <= 1e-12 * max(1.0, abs(float(b)))
    return bool(a == b)


# ----------------------------------------------------------------------------- case directory


def write_case(scene: str | Path | Mapping[str, Any], outdir: str | Path, *,
               overrides: Mapping[str, Any] | None = None, expect_id: str | None = None,
               scene_type: str = "heap") -> Path:
    """Resolve a scene, render the run directory into ``outdir`` and write ``case.json``.

    Parameters
    ----------
    scene : str, Path or mapping
        Preset name, scene YAML file or mapping (a resolved scene from a grid, say).
    outdir : str or Path
        The case directory (``results/<grid>/cases/<id>``); it is also the LIGGGHTS run
        directory (``docs/run-directory.md``).
    overrides : mapping, optional
        Nested scene fields applied on top.
    expect_id : str, optional
        Refuse to write when the resolved scene's id differs (the directory name of a
        case must be its id).
    scene_type : str
        The scene type of the grid (``heap`` or ``chute``).

    Returns
    -------
    Path
        ``outdir``.
    """
    st = lookup_scene_type(scene_type)
    resolved = st.load(scene, overrides)
    cid = case_id(resolved)
    if expect_id is not None and cid != expect_id:
        raise ConfigError(
            f"{outdir}: the scene given resolves to case id {cid}, not {expect_id}; "
            "the id is a hash of the resolved scene, so the scene or granmix's scene defaults have changed"
        )
    out = Path(outdir)
    render(resolved, out, scene_type=st.name)
    record: dict[str, Any] = {"id": cid, "params": {k: get_field(resolved, k) for k in st.key_fields}, "scene": resolved}
    if st.name != "heap":
        record["scene_type"] = st.name
    write_case_record(out, record)
    return out


def read_case(case_dir: str | Path) -> dict[str, Any]:
    """Content of ``<case_dir>/case.json``."""
    return read_case_record(case_dir)


def varied_fields(scenes: Sequence[Mapping[str, Any]]) -> list[str]:
    """Dotted fields whose values differ among ``scenes`` (key fields first, then sorted)."""
    flat = [flatten({k: v for k, v in s.items() if k not in ID_EXCLUDED}) for s in scenes]
    keys = sorted(set().union(*flat)) if flat else []
    varied = [k for k in keys if len({json.dumps(canonical(f.get(k))) for f in flat}) > 1]
    return [k for k in KEY_FIELDS] + [k for k in varied if k not in KEY_FIELDS]


# ----------------------------------------------------------------------------- cost
