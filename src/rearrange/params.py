"""Planner parameters: dataclass fields that carry their allowed range, checked one way.

A planner's ``Params`` declares each field with :func:`param` (its default and range) and calls
:func:`check` in ``__post_init__``; a part of it that is another planner's or step's parameters
is a nested dataclass (e.g. ``ga.Params.constructive``). :func:`from_dict` builds one from JSON,
nested parts included, naming the path of an unknown or bad field.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any, TypeVar

from rearrange.errors import InputError

T = TypeVar("T")


@dataclass(frozen=True)
class Range:
    """What a field accepts: a whole number or any number, between bounds (open or closed),
    or a bool; ``optional`` also allows None."""

    kind: type = float
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    optional: bool = False

    def accepts(self, value: Any) -> bool:
        """True when ``value`` is allowed."""
        if value is None:
            return self.optional
        if self.kind is bool:
            return isinstance(value, bool)
        if isinstance(value, bool) or not isinstance(value, int | float):
            return False
        if self.kind is int and not isinstance(value, int):
            return False
        if not (value > self.low if self.low_open else value >= self.low):
            return False
        return bool(value < self.high if self.high_open else value <= self.high)

    def __str__(self) -> str:
        what = {bool: "true or false", int: "an integer"}.get(self.kind, "a number")
        if self.kind is not bool:
            lo, hi = math.isfinite(self.low), math.isfinite(self.high)
            if lo and hi:
                what += (f" in {'(' if self.low_open else '['}{self.low:g}, {self.high:g}"
                         f"{')' if self.high_open else ']'}")
            elif lo:
                what += f" {'>' if self.low_open else '>='} {self.low:g}"
            elif hi:
                what += f" {'<' if self.high_open else '<='} {self.high:g}"
        return f"None or {what}" if self.optional else what


def param(default: Any, *, kind: type | None = None, ge: float | None = None,
          gt: float | None = None, le: float | None = None, lt: float | None = None,
          optional: bool = False) -> Any:
    """A dataclass field with ``default`` and its range (``kind`` follows the default's type).

    >>> from dataclasses import dataclass
    >>> @dataclass
    ... class P:
    ...     samples: int = param(160, ge=1)
    """
    if kind is None:
        kind = type(default) if default is not None else float
    low = ge if ge is not None else gt
    high = le if le is not None else lt
    rng = Range(kind=kind, low=-math.inf if low is None else float(low),
                high=math.inf if high is None else float(high),
                low_open=gt is not None, high_open=lt is not None, optional=optional)
    return dataclasses.field(default=default, metadata={"range": rng})


def part(cls: type[T], **defaults: Any) -> Any:
    """A dataclass field holding another parameter dataclass: its defaults, or ``cls(**defaults)``
    where the owner's defaults differ."""
    factory = functools.partial(cls, **defaults) if defaults else cls
    return dataclasses.field(default_factory=factory, metadata={"part": cls, "defaults": defaults})


def check(obj: Any) -> None:
    """Raise ``ValueError("name must be ...")`` for the first field outside its range."""
    for f in dataclasses.fields(obj):
        rng: Range | None = f.metadata.get("range")
        value = getattr(obj, f.name)
        if rng is not None and not rng.accepts(value):
            raise ValueError(f"{f.name} must be {rng}, got {value!r}")
        cls = f.metadata.get("part")
        if cls is not None and not isinstance(value, cls):
            raise ValueError(f"{f.name} must be {cls.__module__}.{cls.__qualname__}")


def from_dict(cls: type[T], data: dict[str, Any], where: str = "parameters",
              owner: str = "") -> T:
    """``cls`` from a JSON dict; nested parts from nested dicts. Unknown keys and bad values
    raise :class:`InputError` on their path (e.g. ``parameters.constructive.cells``)."""
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        f = fields.get(key)
        if f is None:
            of = f" of {owner}" if owner else ""
            raise InputError(f"{where}.{key}",
                             f"unknown parameter{of} (known: {', '.join(sorted(fields))})")
        sub = f.metadata.get("part")
        if sub is not None and isinstance(value, dict):
            value = from_dict(sub, {**f.metadata["defaults"], **value}, f"{where}.{key}", key)
        kwargs[key] = value
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise InputError(where, str(exc)) from None


def describe(cls: type, defaults: dict[str, Any] | None = None) -> list[str]:
    """``name = default (range)`` per field, nested parts as ``part.name``: for help texts."""
    out = []
    for f in dataclasses.fields(cls):
        sub = f.metadata.get("part")
        if sub is not None:
            own = f.metadata["defaults"]
            out += [f"{f.name}.{line}" for line in describe(sub, own)]
            continue
        rng = f.metadata.get("range")
        default = (defaults or {}).get(f.name, f.default)
        out.append(f"{f.name} = {default!r}" + (f" ({rng})" if rng is not None else ""))
    return out
