"""Regenerate the golden LIGGGHTS inputs: ``make golden`` (review the diff before committing)."""

from __future__ import annotations

from pathlib import Path

from granmix.scenes.layering import load_scene
from granmix.scenes.heap import derive
from granmix.scenes.engine import render_input

try:
    from tests.golden_cases import GOLDEN
except ImportError:  # run as a script from tests/
    from golden_cases import GOLDEN  # type: ignore[no-redef]

GOLDEN_DIR = Path(__file__).resolve().parent / "data" / "golden"


def rendered(name: str) -> str:
    """The input text granmix renders today for golden case ``name``."""
    preset, overrides = GOLDEN[name]
    scene = load_scene(preset, overrides)
    return render_input(scene, derive(scene))


def main() -> None:
    GOLDEN_DIR.mkdir(parents=True, exist_ok=True)
    for name in GOLDEN:
        path = GOLDEN_DIR / f"{name}.liggghts"
        path.write_text(rendered(name))
        print(path.relative_to(Path.cwd()) if path.is_relative_to(Path.cwd()) else path)


if __name__ == "__main__":
    main()
