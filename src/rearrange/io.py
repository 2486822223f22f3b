"""Reading JSON input with clear errors, and atomic writes of every output file."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from rearrange.errors import InputError


def read_json(path: str | Path) -> Any:
    """Parse a JSON file; any failure is an :class:`InputError` naming the file.

    NaN and Infinity literals are parsed (Python's json accepts them) so that the schema can
    name the field that holds them.
    """
    src = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("", "no such file", src) from None
    except IsADirectoryError:
        raise InputError("", "is a directory, not a file", src) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("", f"cannot read: {exc}", src) from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(
            "", f"not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})", src
        ) from None


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` atomically: a temporary file in the same folder, then a rename."""
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        # mkstemp creates 0600 files; give the result the permissions a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path: str | Path, text: str) -> None:
    """Write text atomically."""
    write_bytes(path, text.encode("utf-8"))


def write_json(path: str | Path, data: Any) -> None:
    """Write JSON atomically (indented, NaN refused)."""
    write_text(path, json.dumps(data, indent=1, allow_nan=False) + "\n")
