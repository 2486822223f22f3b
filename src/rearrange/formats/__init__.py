"""Import of foreign formats: :data:`FORMATS` names each one, :func:`convert` reads any of them.

The formats and their fields are described in ``docs/formats.md``; each has a module here
(``trlb``, ``hetetoro``, ``paper_tables``) with a ``convert(files, shapes, name)`` function.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rearrange.errors import InputError
from rearrange.formats._common import ForeignFile, read
from rearrange.scene import SCENE_FORMAT, Scene


@dataclass(frozen=True)
class Format:
    """A registered import format: how a file of it is recognised and which module imports it."""

    name: str
    description: str  # "a TRLB arrangement": how errors and help name one file of it
    instance: str  # what one instance is, for the help of ``rearrange convert``
    recognise: Callable[[Any], bool]  # on the parsed JSON, or the text of a non-JSON file
    module: str
    hint: str = ""  # the marker key, named when no format matches

    def convert(self, files: Sequence[ForeignFile], shapes: Scene | None,
                name: str | None) -> Scene:
        """The scene of ``files`` (all of this format)."""
        fn: Callable[..., Scene] = importlib.import_module(self.module).convert
        return fn(files, shapes, name)


def _is_dict_with(key: str) -> Callable[[Any], bool]:
    return lambda data: isinstance(data, dict) and key in data


def _is_scene(data: Any) -> bool:
    return isinstance(data, dict) and (
        data.get("format") == SCENE_FORMAT or ("workspace" in data and "objects" in data))


#: The formats, in the order a file is tested against them.
FORMATS: dict[str, Format] = {
    f.name: f
    for f in (
        Format("hetetoro", "a heteTORO instance", "one heteTORO instance file",
               _is_dict_with("object_list"), "rearrange.formats.hetetoro", "object_list"),
        Format("trlb", "a TRLB arrangement", "a TRLB start and goal arrangement pair",
               _is_dict_with("point_list"), "rearrange.formats.trlb", "point_list"),
        Format("scene", "a rearrange scene", "one rearrange-scene/1 file", _is_scene,
               "rearrange.formats.native"),
        Format("table", "a table of poses", "the paper's tables: one or two files of ID x y "
               "theta rows", lambda data: isinstance(data, str), "rearrange.formats.paper_tables"),
    )
}


def _recognise(data: Any) -> str | None:
    return next((f.name for f in FORMATS.values() if f.recognise(data)), None)


def _expected() -> str:
    """"a heteTORO instance (object_list), ... or a rearrange scene": the JSON formats."""
    named = [f"{f.description} ({f.hint})" if f.hint else f.description
             for f in FORMATS.values() if f.name != "table"]
    return f"{', '.join(named[:-1])} or {named[-1]}"


def convert(
    paths: Sequence[str | Path], shapes: Scene | None = None, name: str | None = None
) -> Scene:
    """Convert foreign files into a well-formed scene; the format is told from the content.

    Parameters
    ----------
    paths
        A TRLB start and goal pair, one heteTORO instance, one or two paper tables, or one
        native scene (:data:`FORMATS`).
    shapes
        Footprints (and workspace) for the paper's tables, matched by id (default: the
        bundled example).
    name
        The scene's name (default: from the file names).

    Raises
    ------
    InputError
        Naming the file and the field.
    """
    files = [read(p, _recognise, _expected()) for p in paths]
    if not files:
        raise InputError(
            "",
            "no input files (give a TRLB start and goal pair, a heteTORO instance "
            "or the paper's tables)",
        )
    if len(files) > 2:
        raise InputError(
            "",
            f"{len(files)} files given; every format takes one or two "
            f"({', '.join(f.source for f in files)})",
        )
    kinds = [f.kind for f in files]
    if len(set(kinds)) > 1:
        raise InputError(
            "",
            f"is {FORMATS[kinds[1]].description}, but {files[0].source} is "
            f"{FORMATS[kinds[0]].description}; give files of one format",
            files[1].source,
        )
    return FORMATS[kinds[0]].convert(files, shapes, name)



__all__ = ["FORMATS", "Format", "convert"]
