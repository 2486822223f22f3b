"""What the importers share: reading a file and telling its format, field checks, and scene
errors pointed back at the foreign file and field."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rearrange.errors import InputError
from rearrange.io import parse_json, read_text
from rearrange.scene import Scene


@dataclass(frozen=True)
class ForeignFile:
    """One input file: where it came from, its format and its parsed content."""

    source: str
    stem: str
    kind: str  # a key of rearrange.formats.FORMATS
    data: Any  # parsed JSON, or the text of a table


def read(path: str | Path, recognise: Callable[[Any], str | None], expected: str) -> ForeignFile:
    """Read ``path``: the text of a non-JSON file, or its parsed JSON; ``recognise(data)`` names
    the format (None: unknown, an error saying what was ``expected``)."""
    src = str(path)
    p = Path(path)
    # io.read_text: size cap, UTF-8 (spreadsheet exports often start with a byte-order mark).
    text = read_text(path)
    stripped = text.lstrip()
    data: Any = text
    if not stripped.startswith(("{", "[")):
        if not stripped:
            raise InputError("", "is empty", src)
    else:
        data = parse_json(text, src)
    kind = recognise(data)
    if kind is None:
        raise InputError("(top level)", f"unknown format: expected {expected}", src)
    return ForeignFile(src, p.stem, kind, data)


def one_file(files: Sequence[ForeignFile], what: str) -> ForeignFile:
    """The single file of a one-file format (``what`` names it in the error)."""
    if len(files) != 1:
        raise InputError(
            "", f"{what} is a whole instance in one file; got {len(files)} files", files[1].source
        )
    return files[0]


def number(value: Any, field: str, source: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(field, f"must be a finite number, got {value!r}", source)
    return float(value)


def size(data: dict[str, Any], key: str, source: str) -> float:
    if key not in data:
        raise InputError(key, "required field is missing", source)
    v = number(data[key], key, source)
    if v <= 0:
        raise InputError(key, f"must be > 0, got {v:g}", source)
    return v


def unknown_keys(data: dict[str, Any], known: Sequence[str], where: str, source: str) -> None:
    for key in data:
        if key not in known:
            field = f"{where}.{key}" if where else str(key)
            raise InputError(field, f"unknown field (known: {', '.join(known)})", source)


def pose(value: Any, field: str, source: str, length: int) -> tuple[float, float, float]:
    """``[x, y]`` or ``[x, y, theta_radians]`` -> ``(x, y, theta_degrees)``."""
    want = "[x, y]" if length == 2 else "[x, y, theta]"
    if (
        not isinstance(value, list)
        or len(value) != length
        or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
    ):
        raise InputError(field, f"expected {want} numbers, got {show(value)}", source)
    if not all(math.isfinite(v) for v in value):
        raise InputError(field, f"expected {want} finite numbers, got {show(value)}", source)
    theta = math.degrees(value[2]) if length == 3 else 0.0
    return (float(value[0]), float(value[1]), theta)


def show(value: Any) -> str:
    text = json.dumps(value) if isinstance(value, list | dict | str | int | float) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def num(v: float) -> str:
    """A number as the file wrote it (``11``, ``79.78845608028654``), full precision."""
    return str(int(v)) if v.is_integer() and abs(v) < 1e15 else repr(v)


def pose_dict(p: tuple[float, float, float]) -> dict[str, float]:
    return {"x": p[0], "y": p[1], "theta": p[2]}


def workspace(data: dict[str, Any], source: str) -> dict[str, float]:
    if "Workspace_Density" in data:  # informational, but a number that means something
        number(data["Workspace_Density"], "Workspace_Density", source)
    return {
        "xmin": 0.0,
        "ymin": 0.0,
        "xmax": size(data, "Workspace_Width", source),
        "ymax": size(data, "Workspace_Height", source),
    }


# ---- scene errors, pointed back at the foreign file ---------------------------------------------

_OBJECT_FIELD = re.compile(r"^objects\[(\d+)\]\.(start|goal)(.*)$")

Locate = Callable[[int, str], tuple[str, str]]


#: Where a TRLB or heteTORO file keeps what a scene calls ``workspace.xmax`` / ``ymax``.
_WORKSPACE_KEYS = {"workspace.xmax": "Workspace_Width", "workspace.ymax": "Workspace_Height"}


def build(data: dict[str, Any], locate: Locate, fallback: str, foreign: bool = True) -> Scene:
    """``Scene.from_dict`` whose well-formedness errors name the foreign file and field.

    ``locate(index, "start"|"goal")`` gives ``(file, field)`` of an object's pose; other errors
    name ``fallback`` (and the TRLB/heteTORO workspace key when ``foreign``).
    """
    try:
        return Scene.from_dict(data)
    except InputError as err:
        m = _OBJECT_FIELD.match(err.field)
        if m is None:
            field = _WORKSPACE_KEYS.get(err.field, err.field) if foreign else err.field
            raise InputError(field, err.message, fallback) from None
        source, field = locate(int(m.group(1)), m.group(2))
        raise InputError(field, err.message, source) from None
