"""A native ``rearrange-scene/1`` file, accepted as it is."""

from __future__ import annotations

from collections.abc import Sequence

from rearrange.formats._common import ForeignFile, one_file
from rearrange.scene import Scene


def convert(files: Sequence[ForeignFile], shapes: Scene | None, name: str | None) -> Scene:
    """The scene of one native file (renamed to ``name`` when given)."""
    f = one_file(files, "a rearrange scene")
    scene = Scene.from_dict(f.data, f.source)
    return scene.replace(name=name) if name is not None else scene
