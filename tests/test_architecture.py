"""The package's rooms: imports point one way, and only the run-directory layer touches its records.

Stages in data-flow order (docs/architecture.md); a module may import its own stage,
the stages before it and the shared core, never a later stage or the CLI. Imports
inside functions count too.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "granmix"
STAGES = ("core", "scenes", "runs", "measure", "model", "grids", "figures", "studies", "cli")
RECORDS = ("scene.json", "case.json", "run.json", "segments.json", "metrics.json")


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        name = ".".join(rel.parts).removesuffix(".__init__")
        out[name] = path
    return out


def _imports(name: str, path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([base] if base else []))
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)
    return {m for m in found if m.startswith("granmix")}


def _stage(module: str) -> int | None:
    parts = module.split(".")
    if len(parts) < 2 or parts[1] not in STAGES:
        return None
    return STAGES.index(parts[1])


def test_every_module_lives_in_a_stage() -> None:
    loose = [m for m in _modules() if m != "granmix" and _stage(m) is None]
    assert loose == []


def test_imports_point_one_way() -> None:
    modules = _modules()
    wrong = []
    for name, path in modules.items():
        own = _stage(name)
        if own is None:
            continue
        for target in _imports(name, path):
            if target not in modules and target.rsplit(".", 1)[0] not in modules:
                continue
            stage = _stage(target)
            if stage is not None and stage > own:
                wrong.append(f"{name} -> {target}")
    assert wrong == [], "a stage imports a later stage:\n" + "\n".join(sorted(wrong))


def test_subpackages_say_what_they_own_and_may_import() -> None:
    for stage in STAGES:
        doc = ast.get_docstring(ast.parse((PACKAGE / stage / "__init__.py").read_text())) or ""
        assert "May import" in doc or "imports nothing else" in doc or "nothing in the package imports" in doc, stage


@pytest.mark.parametrize("record", RECORDS)
def test_records_are_named_only_in_the_run_directory_layer(record: str) -> None:
    """Outside granmix/runs/rundir.py a record file appears only in docstrings and comments."""
    pattern = re.compile(r"""["']""" + re.escape(record) + r"""["']""")
    offenders = []
    for name, path in _modules().items():
        if name == "granmix.runs.rundir":
            continue
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value == record:
                offenders.append(f"{name}:{node.lineno}")
            if isinstance(node, ast.JoinedStr) and pattern.search(ast.unparse(node)):
                offenders.append(f"{name}:{node.lineno}")
    assert offenders == []
