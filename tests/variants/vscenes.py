"""Small hand-made variant scenes whose answers are known (docs/variants.md)."""

from __future__ import annotations

from typing import Any

from rearrange import Scene


def pose(x: float, y: float, theta: float = 0.0) -> dict[str, float]:
    return {"x": x, "y": y, "theta": theta}


def disc(oid: Any, r: float, start: tuple[float, float], goal: tuple[float, float] | None,
         cls: str | None = None) -> dict[str, Any]:
    d: dict[str, Any] = {"id": oid, "shape": {"type": "circle", "radius": r},
                         "start": pose(*start), "goal": None if goal is None else pose(*goal)}
    if cls is not None:
        d["class"] = cls
    return d


def box(oid: Any, w: float, h: float, start: tuple[float, float],
        goal: tuple[float, float] | None, cls: str | None = None) -> dict[str, Any]:
    d: dict[str, Any] = {"id": oid, "shape": {"type": "rectangle", "width": w, "height": h},
                         "start": pose(*start), "goal": None if goal is None else pose(*goal)}
    if cls is not None:
        d["class"] = cls
    return d


def region(w: float, h: float, x: float, y: float) -> dict[str, Any]:
    return {"shape": {"type": "rectangle", "width": w, "height": h}, "pose": pose(x, y)}


def scene(objects: list[dict[str, Any]], w: float = 100.0, h: float = 100.0,
          **extra: Any) -> Scene:
    return Scene.from_dict({"workspace": {"xmin": 0, "ymin": 0, "xmax": w, "ymax": h},
                            "objects": objects, **extra})


def identical_swap() -> Scene:
    """Two identical discs of one class that swap places: done without a single action."""
    return scene([disc(1, 10, (30, 50), (70, 50), "bolt"), disc(2, 10, (70, 50), (30, 50), "bolt")])


def tight_swap(**extra: Any) -> Scene:
    """Two labelled squares that swap in a workspace exactly two squares wide: no buffer fits
    on the table, so without a tray the scene has no valid plan."""
    return scene([box("a", 10, 10, (5, 5), (15, 5)), box("b", 10, 10, (15, 5), (5, 5))],
                 w=20, h=10, **extra)


def tray() -> dict[str, Any]:
    """A 12 x 12 tray beside the 20 x 10 table of :func:`tight_swap`."""
    return region(12, 12, 30, 5)
