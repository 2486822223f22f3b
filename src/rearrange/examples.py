"""The bundled example scene (the paper's Fig. 1 poses), for demos, tests and the paper's tables."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from rearrange.scene import Scene


def example_path() -> Path:
    """Path of the bundled example scene."""
    return Path(str(resources.files("rearrange") / "data" / "paper-fig1.json"))


def example_scene() -> Scene:
    """The bundled example scene."""
    return Scene.load(example_path())
