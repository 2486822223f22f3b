"""A plan as one self-contained HTML page that plays it step by step (``rearrange show -o X.html``).

The page is :data:`TEMPLATE` with the style sheet and the script of this package inlined and the
plan's data embedded as JSON: it loads nothing from anywhere (no network, no CDN), so it can be
mailed, archived and opened offline. What the page does and its DOM hooks are in docs/viewer.md.
"""

from __future__ import annotations

import html
import json
import math
import re
from collections.abc import Iterable
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from rearrange.geometry import Body, Pose, min_dimension
from rearrange.io import write_text
from rearrange.metrics import plan_metrics
from rearrange.plans import Plan
from rearrange.scene import Scene

FORMAT = "rearrange-viewer/1"
_PLACEHOLDER = re.compile(r"\{\{([A-Z]+)\}\}")


def _asset(name: str) -> str:
    return resources.files(__package__).joinpath(name).read_text(encoding="utf-8")


def _digits(scene: Scene) -> int:
    """Decimals that keep coordinates to about 1e-5 of the workspace size (small pages)."""
    size = max(scene.workspace.width, scene.workspace.height)
    return max(0, 5 - math.floor(math.log10(size))) if size > 0 else 6


def _hex(c: tuple[float, float, float, float]) -> str:
    return "#" + "".join(f"{round(255 * v):02x}" for v in c[:3])


def _shape_text(obj: Any) -> str:
    s = obj.shape
    if s.type == "rectangle":
        return f"rectangle {s.width:g} \u00d7 {s.height:g}"
    if s.type == "circle":
        return f"circle r {s.radius:g}"
    if s.type == "ellipse":
        return f"ellipse {s.width:g} \u00d7 {s.height:g}"
    return f"polygon, {len(s.points)} vertices"


def plan_data(plan: Plan) -> dict[str, Any]:
    """What the page draws, JSON-ready: scene geometry, colours, actions and running lengths.

    Poses are ``[x, y, theta_degrees]``. ``actions[k]`` has the object's index, pick and place,
    ``to`` (goal/buffer), the empty leg before it and its loaded leg; ``path[t]`` is the tool path
    after ``t`` actions (``path[-1]`` includes the return to the home, so it equals the contract's
    ``path_length``).
    """
    from rearrange.plotting import object_colors, plan_states, plan_title

    scene = plan.scene
    nd = _digits(scene)

    def r(v: float) -> float:
        return round(float(v), nd)

    def pose(p: Pose) -> list[float]:
        return [r(p.x), r(p.y), round(p.theta, 3)]

    colors = object_colors(scene)
    objects = []
    for obj, body, color in zip(scene.objects, scene.bodies, colors, strict=True):
        objects.append({
            "id": obj.id, "shape": _shape_text(obj), "color": _hex(color),
            "local": [[r(u), r(v)] for u, v in body.coords],
            "start": pose(obj.start), "goal": pose(obj.target),
        })
    _, failures = plan_states(plan)
    home = (scene.home.x, scene.home.y) if scene.home is not None else None
    tool = home
    path = [0.0]
    actions = []
    for a, to, why in zip(plan.actions, plan.targets(), failures, strict=True):
        empty = 0.0 if tool is None else math.dist(tool, (a.pick.x, a.pick.y))
        loaded = math.dist((a.pick.x, a.pick.y), (a.place.x, a.place.y))
        path.append(path[-1] + empty + loaded)
        tool = (a.place.x, a.place.y)
        actions.append({"object": scene.index.get(a.object, -1), "id": a.object,
                        "pick": pose(a.pick), "place": pose(a.place), "to": to,
                        "empty": r(empty), "loaded": r(loaded), "invalid": why})
    if home is not None and tool is not None and plan.actions:
        path[-1] += math.dist(tool, home)
    w = scene.workspace
    x0, y0, x1, y1 = w.xmin, w.ymin, w.xmax, w.ymax
    if home is not None:
        x0, x1 = min(x0, home[0]), max(x1, home[0])
        y0, y1 = min(y0, home[1]), max(y1, home[1])

    def outlines(regions: Any) -> list[list[list[float]]]:
        return [[[r(x), r(y)] for x, y in Body(z.shape).outline(z.pose.x, z.pose.y, z.pose.theta)]
                for z in regions]

    zones = outlines(scene.buffer_zones)
    for z in zones:
        x0, x1 = min(x0, *(p[0] for p in z)), max(x1, *(p[0] for p in z))
        y0, y1 = min(y0, *(p[1] for p in z)), max(y1, *(p[1] for p in z))
    pad = 0.03 * max(x1 - x0, y1 - y0)
    m = plan_metrics(plan)
    sizes = [min_dimension(o.shape) for o in scene.objects]
    return {
        "format": FORMAT,
        "title": plan_title(plan),
        "name": scene.name,
        "units": scene.units or "",
        "workspace": [r(w.xmin), r(w.ymin), r(w.xmax), r(w.ymax)],
        "extent": [r(x0 - pad), r(y0 - pad), r(x1 + pad), r(y1 + pad)],
        "home": None if home is None else [r(home[0]), r(home[1])],
        "label_size": r(0.45 * float(np.median(sizes))) if sizes else r(0.03 * (x1 - x0)),
        "obstacles": [[[r(x), r(y)] for x, y in Body(ob.shape).outline(
            ob.pose.x, ob.pose.y, ob.pose.theta)] for ob in scene.obstacles],
        "buffer_zones": zones,
        "keep_out": outlines(scene.keep_out),
        "objects": objects,
        "actions": actions,
        "path": [r(v) for v in path],
        "metrics": {"actions": m.actions, "buffer_moves": m.buffer_moves,
                    "path_length": r(m.path_length), "loaded_path": r(m.loaded_path),
                    "empty_path": r(m.empty_path)},
    }


def _script_json(data: Any) -> str:
    # Inside <script>, "</" could close the element and "<!--" open a comment: escape "<".
    return json.dumps(data, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")


def html_page(obj: Plan | Scene) -> str:
    """The self-contained page for a plan (a scene is shown as a plan with no actions)."""
    plan = obj if isinstance(obj, Plan) else Plan(scene=obj)
    data = plan_data(plan)
    parts = {"TITLE": html.escape(data["title"]), "CSS": _asset("viewer.css"),
             "JS": _asset("viewer.js"), "DATA": _script_json(data)}
    # One pass over the template only: text from the plan is never scanned for placeholders.
    return _PLACEHOLDER.sub(lambda m: parts[m.group(1)], _asset("template.html"))


def write_html(obj: Plan | Scene, path: str | Path) -> None:
    """Write :func:`html_page` of ``obj`` to ``path``, atomically."""
    write_text(path, html_page(obj))


#: Pages ``link_best_and_worst`` writes into a run's folder.
BEST_PAGE, WORST_PAGE = "best.html", "worst.html"


def _ratio(v: Any) -> float:
    # A missing ratio (no bound known) ranks as the worst possible value.
    return float(v) if isinstance(v, int | float) and math.isfinite(v) else math.inf


def best_and_worst(records: Iterable[dict[str, Any]]
                   ) -> tuple[dict[str, Any], dict[str, Any]] | None:
    """The best and the worst solved run that carries its plan, or None when there is none.

    Ranked by ``actions_ratio`` (actions / action bound), then ``path_ratio`` (path / direct
    path), then the record's key (so ties always resolve the same way).
    """
    solved = [r for r in records if r.get("solved") and isinstance(r.get("plan"), dict)]
    if not solved:
        return None

    def rank(r: dict[str, Any]) -> tuple[float, float, str]:
        return (_ratio(r.get("actions_ratio")), _ratio(r.get("path_ratio")), str(r.get("key")))

    return min(solved, key=rank), max(solved, key=rank)


def link_best_and_worst(records: Iterable[dict[str, Any]], out_dir: str | Path) -> list[str]:
    """Write the viewer page of the best and the worst run (:func:`best_and_worst`) into
    ``out_dir`` as :data:`BEST_PAGE` and :data:`WORST_PAGE`; returns Markdown lines linking them
    (none when no run has a plan to show)."""
    pair = best_and_worst(records)
    if pair is None:
        return []
    out = Path(out_dir)
    lines = ["## Watch the plans", "",
             "Best and worst solved run by actions / action bound, then path / direct path: "
             "self-contained pages that play the plan step by step (open them in a browser).",
             ""]
    for label, name, rec in (("best", BEST_PAGE, pair[0]), ("worst", WORST_PAGE, pair[1])):
        write_html(Plan.from_dict(rec["plan"]), out / name)
        ar, pr = rec.get("actions_ratio"), rec.get("path_ratio")
        lines.append(f"- [{label}]({name}): `{rec.get('key')}` ({rec.get('planner')}): "
                     f"{rec.get('actions')} actions, actions / bound "
                     f"{'–' if ar is None else f'{ar:.3f}'}, path / direct "
                     f"{'–' if pr is None else f'{pr:.3f}'}")
    return lines


__all__ = ["BEST_PAGE", "FORMAT", "WORST_PAGE", "best_and_worst", "html_page",
           "link_best_and_worst", "plan_data", "write_html"]
