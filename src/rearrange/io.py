"""Reading input files with clear errors, and atomic writes of every output file.

Every file the package reads (scenes, plans, TRLB and heteTORO files, the paper's tables, planner
parameters) goes through :func:`read_text` and, for JSON, :func:`parse_json`. They turn every way a
file can be hostile into one :class:`InputError` naming the file: too large (:data:`MAX_BYTES`,
checked before reading), not UTF-8 (a UTF-8 byte-order mark is accepted), nested deeper than
:data:`MAX_DEPTH`, duplicate keys, numbers Python cannot hold. See docs/formats.md ("Hostile
input") and docs/reliability.md.
"""

from __future__ import annotations

import codecs
import contextlib
import json
import os
import re
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from rearrange.errors import InputError

#: Largest input file read, in bytes (a 100,000-object scene is about 20 MB).
MAX_BYTES = 128 * 2**20

#: Deepest nesting of arrays and objects accepted in a JSON file. Valid documents need 6 levels
#: (plan > scene > objects > object > shape > points > point); extension fields get room to spare.
#: Python's parser would die of recursion past about 1,000 levels, and code walking the result
#: (pydantic, copies) sooner.
MAX_DEPTH = 64

_BOMS = (
    (codecs.BOM_UTF32_LE, "UTF-32"),
    (codecs.BOM_UTF32_BE, "UTF-32"),
    (codecs.BOM_UTF16_LE, "UTF-16"),
    (codecs.BOM_UTF16_BE, "UTF-16"),
)


def _size_message(size: int) -> str:
    return (f"file too large ({size / 2**20:.0f} MB; the limit is {MAX_BYTES // 2**20} MB, "
            "see rearrange.io.MAX_BYTES)")


def read_bytes(path: str | Path) -> bytes:
    """The file's bytes, refusing files over :data:`MAX_BYTES` before reading them."""
    src = str(path)
    try:
        with open(path, "rb") as fh:
            st = os.fstat(fh.fileno())
            if stat.S_ISDIR(st.st_mode):
                raise InputError("", "is a directory, not a file", src)
            if st.st_size > MAX_BYTES:
                raise InputError("", _size_message(st.st_size), src)
            # Bounded even when the size is unknown (a pipe, /dev/zero).
            data = fh.read(MAX_BYTES + 1)
    except FileNotFoundError:
        raise InputError("", "no such file", src) from None
    except IsADirectoryError:
        raise InputError("", "is a directory, not a file", src) from None
    except PermissionError:
        raise InputError("", "permission denied", src) from None
    except OSError as exc:
        raise InputError("", f"cannot read: {exc.strerror or exc}", src) from None
    if len(data) > MAX_BYTES:
        raise InputError("", _size_message(len(data)), src)
    return data


def decode(data: bytes, source: str) -> str:
    """UTF-8 text (a leading byte-order mark dropped); other encodings get a clear error."""
    for bom, name in _BOMS:
        if data.startswith(bom):
            raise InputError("", f"is {name} text; save it as UTF-8", source)
    if len(data) >= 2 and (data[0] == 0) != (data[1] == 0):
        raise InputError("", "is UTF-16 text (zero bytes); save it as UTF-8", source)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(
            "", f"is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})", source
        ) from None
    if "\x00" in text:
        raise InputError("", f"contains a zero byte at offset {text.index(chr(0))}", source)
    return text


def read_text(path: str | Path) -> str:
    """The file as UTF-8 text; any failure is an :class:`InputError` naming the file."""
    return decode(read_bytes(path), str(path))


_NOT_BRACKETS = bytes(c for c in range(256) if c not in b"[]{}")
_STEPS = bytes.maketrans(b"[{]}", b"\x02\x02\x00\x00")


def _depth(brackets: bytes) -> int:
    """Deepest running sum of +1 per ``[``/``{``, -1 per ``]``/``}`` over ``brackets``."""
    import numpy as np

    if not brackets:
        return 0
    steps = np.frombuffer(brackets.translate(_STEPS), dtype=np.int8).astype(np.int32) - 1
    return int(np.cumsum(steps).max())


def may_nest_deeper(text: str) -> bool:
    """Could ``text`` nest deeper than :data:`MAX_DEPTH`? False is certain: brackets inside
    strings only add to this count, so the true depth is no larger."""
    if text.count("[") + text.count("{") <= MAX_DEPTH:
        return False  # cannot be deeper than the number of openers
    return _depth(text.encode("utf-8", "surrogatepass").translate(None, _NOT_BRACKETS)) > MAX_DEPTH


def _object_depth(data: Any) -> int:
    """Nesting depth of parsed JSON (lists and objects), without recursion."""
    deepest = 0
    stack: list[tuple[Any, int]] = [(data, 0)]
    while stack:
        node, level = stack.pop()
        if isinstance(node, dict):
            node = list(node.values())
        elif not isinstance(node, list):
            continue
        level += 1
        deepest = max(deepest, level)
        stack.extend((v, level) for v in node if isinstance(v, (dict, list)))
    return deepest


class _Duplicate(dict[str, Any]):
    """An object whose key ``dup`` appeared twice; found after parsing to name its path."""

    dup: str = ""


def _pairs_hook(found: list[bool]) -> Any:
    def pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        out = dict(pairs)
        if len(out) == len(pairs):
            return out
        found.append(True)
        seen: set[str] = set()
        bad = _Duplicate(out)
        for k, _ in pairs:
            if k in seen:
                bad.dup = k
                break
            seen.add(k)
        return bad

    return pairs


def _walk(data: Any) -> Iterator[tuple[str, Any]]:
    """``(field path, node)`` of every node of parsed JSON, depth first in document order,
    without recursion (a node is yielded before its children)."""
    stack: list[tuple[str, Any]] = [("", data)]
    while stack:
        path, node = stack.pop()
        yield path, node
        if isinstance(node, dict):
            items = [(f"{path}.{k}" if path else str(k), v) for k, v in node.items()]
        elif isinstance(node, list):
            items = [(f"{path}[{i}]", v) for i, v in enumerate(node)]
        else:
            continue
        stack.extend(reversed(items))


def _find_duplicate(data: Any) -> str | None:
    """The field path of the first duplicate key (``objects[2].shape.width``), or None."""
    for path, node in _walk(data):
        if isinstance(node, _Duplicate):
            return f"{path}.{node.dup}" if path else node.dup
    return None


def parse_json(text: str, source: str) -> Any:
    """Parse JSON text; any failure is an :class:`InputError` naming ``source``.

    NaN and Infinity literals are parsed (Python's json accepts them) so that the schema can
    name the field that holds them. Duplicate keys are refused (RFC 8259 leaves them open;
    silently keeping the last one would hide an edit mistake).
    """
    if not text.strip():
        raise InputError("", "not valid JSON (the file is empty)", source)
    # Deep nesting is measured on the parsed document (the C parser refuses very deep text with
    # a RecursionError); a string-aware scan of the text took seconds on tens of megabytes.
    suspect = may_nest_deeper(text)
    found: list[bool] = []
    try:
        data = json.loads(text, object_pairs_hook=_pairs_hook(found))
    except json.JSONDecodeError as exc:
        raise InputError(
            "", f"not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})", source
        ) from None
    except RecursionError:
        raise InputError("", f"nested more than {MAX_DEPTH} levels deep", source) from None
    except ValueError as exc:
        if "digits" in str(exc):  # Python refuses to convert integers this long
            raise InputError("", "holds an integer of more than 4,300 digits", source) from None
        raise InputError("", f"not valid JSON: {exc}", source) from None
    if suspect and _object_depth(data) > MAX_DEPTH:
        raise InputError("", f"nested more than {MAX_DEPTH} levels deep", source)
    if found:
        path = _find_duplicate(data) or "(top level)"
        raise InputError(path, "appears twice in one object (duplicate keys are refused)", source)
    if _SURROGATE_ESCAPE.search(text):
        bad = _find_surrogate(data)
        if bad is not None:
            raise InputError(bad, "holds a lone surrogate escape (\\ud800-\\udfff alone is not "
                                  "Unicode text)", source)
    return data


#: A JSON escape of a UTF-16 surrogate (a pair is one character; one alone is no character).
_SURROGATE_ESCAPE = re.compile(r"\\u[dD][89abcdefABCDEF]")
_SURROGATE = re.compile("[\ud800-\udfff]")


def _find_surrogate(data: Any) -> str | None:
    """The field path of the first key or string holding a lone surrogate, or None."""
    for path, node in _walk(data):
        if isinstance(node, str) and _SURROGATE.search(node):
            return path or "(top level)"
        if isinstance(node, dict):
            for k in node:
                if _SURROGATE.search(k):
                    return f"{path}.{k}" if path else str(k)
    return None


def read_json(path: str | Path) -> Any:
    """Read and parse a JSON file; any failure is an :class:`InputError` naming the file."""
    text = read_text(path)
    return parse_json(text, str(path))


class AtomicTarget:
    """A temporary file beside ``path`` for a writer whose life spans several calls (a video
    recorder): :meth:`commit` renames it to ``path``, :meth:`discard` removes it.

    The one home of the temp-and-rename; :func:`atomic_path` is its context-manager form.
    """

    def __init__(self, path: str | Path, suffix: str = ".tmp") -> None:
        self.target = Path(path)
        folder = self.target.parent if str(self.target.parent) else Path(".")
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.target.name}.", suffix=suffix, dir=folder)
        os.close(fd)
        self.tmp = Path(tmp)

    def commit(self) -> None:
        """Rename the temporary file to the target, with the permissions a plain open() gives
        (mkstemp creates 0600 files); on failure the temporary file is removed."""
        try:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(self.tmp, 0o666 & ~umask)
            os.replace(self.tmp, self.target)
        except BaseException:
            self.discard()
            raise

    def discard(self) -> None:
        """Remove the temporary file; the target is left as it was."""
        self.tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str = ".tmp") -> Iterator[Path]:
    """A temporary path in ``path``'s folder to write to; on success it is renamed to ``path``
    (with the permissions a plain open() would give), on any error removed, so that a reader
    (or a crash) sees the old file or the new one, never a mix."""
    out = AtomicTarget(path, suffix)
    try:
        yield out.tmp
    except BaseException:
        out.discard()
        raise
    out.commit()


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` atomically (:func:`atomic_path`), flushed to disk before the rename."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def write_text(path: str | Path, text: str) -> None:
    """Write text atomically."""
    write_bytes(path, text.encode("utf-8"))


def write_json(path: str | Path, data: Any) -> None:
    """Write JSON atomically (indented, NaN refused)."""
    write_text(path, json.dumps(data, indent=1, allow_nan=False) + "\n")
