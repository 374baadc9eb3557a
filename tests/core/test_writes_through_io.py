"""Every file granmix writes goes through granmix.core.io.

core.io writes atomically and turns a refusal of the file system into a StorageError
naming the path, the operation and what is left on disk; a write beside it would do
neither. This test reads the package's source and lists every call that writes a file
(or creates a directory) anywhere else. LIGGGHTS' own outputs are written by the
engine, not by Python, so they do not show up here.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "granmix"

#: (file, enclosing function) allowed to write by hand, with the reason.
ALLOWED: dict[tuple[str, str], str] = {
    ("runs/runner.py", "_run_segment"): "the runner streams the LIGGGHTS log as the engine prints it (append)",
    ("runs/runner.py", "compress_dumps"): "a gzip stream written into core.io.atomic_file (renamed when complete)",
}

WRITE_METHODS = {"write_text", "write_bytes", "mkdir", "touch", "tofile"}
WRITE_FUNCTIONS = {("os", "replace"), ("os", "rename"), ("shutil", "copy"), ("shutil", "copyfile"),
                   ("shutil", "copy2"), ("shutil", "copyfileobj"), ("np", "save"), ("np", "savetxt"),
                   ("np", "savez"), ("json", "dump")}


def _mode(call: ast.Call) -> str:
    args = list(call.args[1:2]) + [k.value for k in call.keywords if k.arg == "mode"]
    for a in args:
        if isinstance(a, ast.Constant) and isinstance(a.value, str):
            return a.value
    return "r"


def _writes(call: ast.Call) -> str | None:
    """What the call writes, or None."""
    f = call.func
    if isinstance(f, ast.Attribute):
        base = f.value.id if isinstance(f.value, ast.Name) else None
        if f.attr in WRITE_METHODS:
            return f".{f.attr}()"
        if (base, f.attr) in WRITE_FUNCTIONS:
            return f"{base}.{f.attr}()"
        if f.attr in ("dump", "safe_dump") and base == "yaml" and len(call.args) > 1:
            return "yaml.dump(..., stream)"
        if f.attr == "to_csv" and (call.args or any(k.arg == "path_or_buf" for k in call.keywords)):
            return ".to_csv(path)"
        if f.attr == "savefig" and not (call.args and isinstance(call.args[0], ast.Name) and call.args[0].id == "buf"):
            return ".savefig(path)"
        if f.attr == "open" and any(c in _mode(call) for c in "wax+"):
            return f".open(mode {_mode(call)!r})"
    if isinstance(f, ast.Name) and f.id == "open" and any(c in _mode(call) for c in "wax+"):
        return f"open(mode {_mode(call)!r})"
    return None


def _hand_written_writes() -> list[str]:
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = str(path.relative_to(PACKAGE))
        if rel == "core/io.py":
            continue
        tree = ast.parse(path.read_text())
        for func in [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))] + [tree]:
            name = getattr(func, "name", "<module>")
            body = func.body if isinstance(func, ast.Module) else [func]
            for node in (n for b in body for n in ast.walk(b)):
                if isinstance(node, ast.Call) and (what := _writes(node)) is not None:
                    if (rel, name) not in ALLOWED and name != "<module>":
                        found.append(f"granmix/{rel}:{node.lineno} in {name}: {what}")
    return sorted(set(found))


def test_every_write_goes_through_core_io() -> None:
    """Before: hand-written writes in scenes/collision.py, figures, grids/summary.py, studies, cli/model.py."""
    assert _hand_written_writes() == []


def test_the_check_sees_a_hand_written_write(tmp_path: Path) -> None:
    src = "def f(p, t, fig):\n    p.write_text('x')\n    open(p, 'w')\n    t.to_csv(p)\n    fig.savefig(p)\n    t.to_csv()\n"
    calls = [n for n in ast.walk(ast.parse(src)) if isinstance(n, ast.Call)]
    assert [w for c in calls if (w := _writes(c))] == [".write_text()", "open(mode 'w')", ".to_csv(path)",
                                                       ".savefig(path)"]
