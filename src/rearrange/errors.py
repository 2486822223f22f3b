"""Errors of bad input: one line naming the file and the field."""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from rearrange.geometry import SHAPE_TYPES

#: Control characters and lone surrogates (not printable as UTF-8), escaped in messages.
_ESCAPES = {c: repr(chr(c))[1:-1] for c in (*range(32), 127, *range(0xD800, 0xE000))}


def _cut(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def one_line(text: str, limit: int = 1000) -> str:
    """``text`` as one short line: control characters (newlines too) escaped, cut at ``limit``
    characters (a message may quote an object id or a value of any length)."""
    return _cut(text.translate(_ESCAPES), limit)


class InputError(ValueError):
    """Bad input: ``source: field: message``. The CLI prints it alone and exits with code 2."""

    def __init__(self, field: str, message: str, source: str | None = None):
        self.field = field
        self.message = message
        self.source = source
        super().__init__(str(self))

    def with_source(self, source: str) -> InputError:
        """The same error, naming the file it came from."""
        return InputError(self.field, self.message, source)

    def __str__(self) -> str:
        parts = [_cut(p.translate(_ESCAPES), limit) for p, limit in
                 ((self.source, 1000), (self.field, 200), (self.message, 300)) if p]
        # One short line whatever a file holds: control characters escaped, echoes of the
        # file's content (a 500 kB "line 5") cut.
        return ": ".join(parts)


def field_path(loc: tuple[Any, ...]) -> str:
    """``('objects', 3, 'shape', 'rectangle', 'width')`` -> ``objects[3].shape.width``."""
    out = ""
    prev: Any = None
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif prev in ("shape",) and part in SHAPE_TYPES:
            pass  # the discriminated union's tag, not a field of the file
        elif isinstance(part, str) and (part.startswith("function-") or "[" in part):
            pass  # pydantic's internal validator names
        else:
            out += ("." if out else "") + str(part)
        prev = part
    return out or "(top level)"


_MESSAGES = {
    "missing": "required field is missing",
    "extra_forbidden": "unknown field (extensions must start with 'x-')",
    "finite_number": "must be a finite number",
    "float_type": "must be a number",
    "float_parsing": "must be a number",
    "int_type": "must be an integer",
}


def _message(err: Any) -> str:
    kind = err["type"]
    ctx = err.get("ctx") or {}
    if kind in _MESSAGES:
        return _MESSAGES[kind]
    if kind == "greater_than":
        return f"must be > {ctx.get('gt'):g}"
    if kind == "greater_than_equal":
        return f"must be >= {ctx.get('ge'):g}"
    if kind == "less_than_equal":
        return f"must be <= {ctx.get('le'):g} (absurd value)"
    if kind == "union_tag_invalid":
        return f"unknown shape type {ctx.get('tag')!r} (expected one of {', '.join(SHAPE_TYPES)})"
    if kind == "union_tag_not_found":
        return f"'type' is missing (expected one of {', '.join(SHAPE_TYPES)})"
    if kind == "literal_error":
        return f"must be {ctx.get('expected')}"
    msg = str(err.get("msg", "invalid value"))
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    return msg[:1].lower() + msg[1:]


def from_validation(exc: ValidationError, prefix: str = "") -> InputError:
    """The first error of a pydantic ``ValidationError`` as an :class:`InputError`."""
    err = exc.errors()[0]
    loc = tuple(err["loc"])
    path = field_path(loc)
    inner = (err.get("ctx") or {}).get("error")
    if isinstance(inner, InputError):
        # A model validator that knows the field better than pydantic's location does.
        full = inner.field if path == "(top level)" else f"{path}.{inner.field}"
        if prefix:
            full = f"{prefix}.{full}"
        return InputError(full, inner.message)
    if err["type"] == "union_tag_invalid" or err["type"] == "union_tag_not_found":
        path = f"{path}.type"
    if prefix:
        path = prefix if path == "(top level)" else f"{prefix}.{path}"
    return InputError(path, _message(err))


M = TypeVar("M", bound=BaseModel)


@contextlib.contextmanager
def _gc_paused() -> Iterator[None]:
    """Pause Python's cyclic garbage collector: validating a scene of 100,000 objects allocates
    millions of objects, none of them cyclic garbage, and the collections they triggered took
    about 40 % of the time (docs/reliability.md, "100,000 objects")."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def parse_model(cls: type[M], data: Any, source: str | None = None) -> M:
    """Validate ``data`` as ``cls``; errors become one :class:`InputError` naming the field."""
    try:
        with _gc_paused():
            return cls.model_validate(data)
    except ValidationError as exc:
        err = from_validation(exc)
        raise err.with_source(source) if source else err from None


def check_format(data: Any, expected: str, source: str) -> None:
    """A document's ``format`` key, when present, must be ``expected``."""
    if isinstance(data, dict) and data.get("format", expected) != expected:
        raise InputError("format", f"must be {expected!r}, got {data.get('format')!r}", source)
