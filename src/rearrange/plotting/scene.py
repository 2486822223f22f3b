"""Figures of scenes and plans: footprints, numbered moves, and one panel per step.

Every function draws on the Axes it is given, or on a fresh Agg-backed
:class:`~matplotlib.figure.Figure` when ``ax`` is None (pyplot is never touched). Colours, line
styles, labels and the artists' gids that callers and tests find them by: docs/viewer.md,
"Static figures".
"""

from __future__ import annotations

import colorsys
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import patheffects
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure, SubFigure
from matplotlib.lines import Line2D
from matplotlib.patches import FancyArrowPatch, Patch, Rectangle
from numpy.typing import NDArray

from rearrange.geometry import Body, min_dimension, pose_array
from rearrange.io import write_bytes
from rearrange.metrics import plan_metrics
from rearrange.plans import Plan
from rearrange.scene import Scene
from rearrange.simulate import apply

RGBA = tuple[float, float, float, float]

#: Arrow colour of a move that ends at the object's goal.
GOAL_MOVE = "#1b1b1b"
#: Arrow colour of a move that ends on a buffer pose.
BUFFER_MOVE = "#d1001f"
#: Colour of the empty tool path.
TRANSIT = "#8c8c8c"
#: Resolution of saved PNGs.
DPI = 150
#: Buffer zones (trays) and keep-out regions (docs/variants.md).
ZONE_STYLE: dict[str, Any] = {"facecolor": "#e3f2e1", "edgecolor": "#3c8d3c",
                              "linestyle": "--", "linewidth": 1.0, "gid": "buffer_zones"}
KEEP_OUT_STYLE: dict[str, Any] = {"facecolor": "#fbe3e3", "edgecolor": "#c0392b",
                                  "hatch": "xx", "linewidth": 0.8, "gid": "keep_out"}

_STROKE = [patheffects.withStroke(linewidth=2.0, foreground="white")]


def object_colors(scene: Scene) -> list[RGBA]:
    """One colour per object (by index), the same in every figure of the scene.

    Up to 10 objects: matplotlib's ``tab10``. Up to 20: ``tab20`` with its dark shades first, so
    that neighbouring indices never get two shades of one hue. Beyond: hues spaced by the golden
    angle with alternating saturation and value, which keeps any two nearby indices apart.
    """

    if scene.classes:
        # Interchangeable objects share their class's colour (docs/variants.md).
        slot: dict[object, int] = {}
        keys = [o.id if o.class_ is None else ("class", o.class_) for o in scene.objects]
        for key in keys:
            slot.setdefault(key, len(slot))
        base = _palette(len(slot))
        return [base[slot[key]] for key in keys]
    return _palette(scene.n)


def _palette(n: int) -> list[RGBA]:
    """``n`` colours, as :func:`object_colors` describes."""
    from matplotlib import colormaps

    if n <= 10:
        cmap = colormaps["tab10"]
        return [to_rgba(cmap(k)) for k in range(n)]
    if n <= 20:
        cmap = colormaps["tab20"]
        order = [*range(0, 20, 2), *range(1, 20, 2)]
        return [to_rgba(cmap(order[k])) for k in range(n)]
    out: list[RGBA] = []
    for k in range(n):
        hue = (k * 0.618033988749895) % 1.0
        sat = (0.85, 0.55, 0.7)[k % 3]
        val = (0.85, 0.65)[(k // 3) % 2]
        r, g, b = colorsys.hsv_to_rgb(hue, sat, val)
        out.append((r, g, b, 1.0))
    return out


def new_axes(figsize: tuple[float, float]) -> Axes:
    """A new Figure (Agg canvas, constrained layout) of ``figsize`` inches with one Axes."""
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig.add_subplot()


def _figsize(scene: Scene, base: float,
             extent: tuple[float, float, float, float] | None = None) -> tuple[float, float]:
    # The page follows the shown region's aspect, within limits, so long thin cells stay usable.
    x0, y0, x1, y1 = extent if extent is not None else _extent(scene)
    aspect = min(max((x1 - x0) / (y1 - y0), 0.5), 2.0)
    return (base * math.sqrt(aspect), base / math.sqrt(aspect))


def _extent(scene: Scene) -> tuple[float, float, float, float]:
    """Bounds to show: the workspace, grown to include the home, plus a small margin."""
    w = scene.workspace
    x0, y0, x1, y1 = w.xmin, w.ymin, w.xmax, w.ymax
    if scene.home is not None:
        x0, x1 = min(x0, scene.home.x), max(x1, scene.home.x)
        y0, y1 = min(y0, scene.home.y), max(y1, scene.home.y)
    for z in scene.buffer_zones:
        bx = Body(z.shape).bounds(pose_array([z.pose]))[0]
        x0, y0 = min(x0, float(bx[0])), min(y0, float(bx[1]))
        x1, y1 = max(x1, float(bx[2])), max(y1, float(bx[3]))
    pad = 0.03 * max(x1 - x0, y1 - y0)
    return (x0 - pad, y0 - pad, x1 + pad, y1 + pad)


def _content_extent(scene: Scene, states: Sequence[NDArray[np.float64]]
                    ) -> tuple[float, float, float, float]:
    """Region of every footprint in ``states`` and at the goals (and the home), with a margin.

    Never larger than :func:`_extent`: a panel is zoomed onto what moves, not beyond the workspace.
    """
    boxes = [b.bounds(np.vstack([st[k] for st in states] + [scene.goals[k]]))
             for k, b in enumerate(scene.bodies)]
    if not boxes:
        return _extent(scene)
    allb = np.vstack(boxes)
    x0, y0 = allb[:, 0].min(), allb[:, 1].min()
    x1, y1 = allb[:, 2].max(), allb[:, 3].max()
    if scene.home is not None:
        x0, x1 = min(x0, scene.home.x), max(x1, scene.home.x)
        y0, y1 = min(y0, scene.home.y), max(y1, scene.home.y)
    pad = 0.06 * max(x1 - x0, y1 - y0)
    e = _extent(scene)
    return (max(x0 - pad, e[0]), max(y0 - pad, e[1]), min(x1 + pad, e[2]), min(y1 + pad, e[3]))


def _points_per_unit(ax: Axes) -> float:
    # With an equal aspect the scale is set by the tighter of the two directions.
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    box = ax.get_position()
    fig = ax.get_figure(root=True)
    assert fig is not None
    wi, hi = fig.get_size_inches()
    return 72.0 * min(box.width * wi / (x1 - x0), box.height * hi / (y1 - y0))


def _typical_size(scene: Scene) -> float:
    """Median smallest dimension of the objects (scene units): what labels must fit into."""
    if not scene.n:
        return 0.05 * max(scene.workspace.width, scene.workspace.height)
    return float(np.median([min_dimension(o.shape) for o in scene.objects]))


def _label_size(ax: Axes, scene: Scene, lo: float = 4.0, hi: float = 10.0) -> float:
    return float(np.clip(0.5 * _typical_size(scene) * _points_per_unit(ax), lo, hi))


def _outlines(bodies: Sequence[Body], poses: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    return [b.outline(float(p[0]), float(p[1]), float(p[2]))
            for b, p in zip(bodies, poses, strict=True)]


def _centroid(outline: NDArray[np.float64]) -> tuple[float, float]:
    """Area centroid of a simple polygon (counter-clockwise or not)."""
    x, y = outline[:, 0], outline[:, 1]
    xs, ys = np.roll(x, -1), np.roll(y, -1)
    cross = x * ys - xs * y
    a = cross.sum() / 2.0
    if abs(a) < 1e-12:
        return float(x.mean()), float(y.mean())
    return float(((x + xs) * cross).sum() / (6 * a)), float(((y + ys) * cross).sum() / (6 * a))


def _frame(ax: Axes, scene: Scene, *, ticks: bool = True,
           extent: tuple[float, float, float, float] | None = None) -> None:
    """Workspace border, obstacles, home, limits (``extent``, default all) and equal aspect."""
    w = scene.workspace
    ax.add_patch(Rectangle((w.xmin, w.ymin), w.width, w.height, fill=False, edgecolor="black",
                           linewidth=1.2, zorder=1))
    if scene.obstacles:
        outl = [Body(ob.shape).outline(ob.pose.x, ob.pose.y, ob.pose.theta)
                for ob in scene.obstacles]
        ax.add_collection(PolyCollection(outl, facecolors="#d0d0d0", edgecolors="#555555",
                                         hatch="///", linewidths=0.8, zorder=1.5,
                                         gid="obstacles"))
    for regions, style in ((scene.buffer_zones, ZONE_STYLE), (scene.keep_out, KEEP_OUT_STYLE)):
        if regions:
            outl = [Body(r.shape).outline(r.pose.x, r.pose.y, r.pose.theta) for r in regions]
            ax.add_collection(PolyCollection(outl, zorder=1.2, **style))
    if scene.home is not None:
        ax.plot([scene.home.x], [scene.home.y], marker="s", markersize=7, color="black",
                linestyle="none", zorder=6, gid="home")
        if ticks:
            ax.annotate("home", (scene.home.x, scene.home.y), xytext=(5, 5),
                        textcoords="offset points", fontsize=8, zorder=6,
                        path_effects=_STROKE)
    x0, y0, x1, y1 = extent if extent is not None else _extent(scene)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    if ticks:
        unit = f" [{scene.units}]" if scene.units else ""
        ax.set_xlabel(f"x{unit}")
        ax.set_ylabel(f"y{unit}")
        ax.tick_params(labelsize=8)
    else:
        ax.set_xticks([])
        ax.set_yticks([])
        # The workspace frame is the border that matters; the axes box would double it, unless
        # the panel is zoomed in and the frame is out of sight.
        zoomed = extent is not None and extent != _extent(scene)
        for spine in ax.spines.values():
            spine.set_visible(zoomed)
            spine.set_edgecolor("#c0c0c0")


def _fill(ax: Axes, outlines: list[NDArray[np.float64]], colors: Sequence[RGBA], alpha: float,
          *, gid: str, edge: str | Sequence[RGBA] | None = None, linewidth: float = 0.8,
          zorder: float = 2) -> None:
    if not outlines:
        return
    faces = [(c[0], c[1], c[2], alpha) for c in colors]
    edges = edge if edge is not None else [_darker(c) for c in colors]
    ax.add_collection(PolyCollection(outlines, facecolors=faces, edgecolors=edges,
                                     linewidths=linewidth, zorder=zorder, gid=gid))


def _outline(ax: Axes, outlines: list[NDArray[np.float64]], colors: Sequence[RGBA],
             linestyle: str | tuple[float, tuple[float, ...]], *, gid: str,
             linewidth: float = 1.2, alpha: float = 1.0, zorder: float = 3) -> None:
    if not outlines:
        return
    edges = [(*_darker(c)[:3], alpha) for c in colors]
    ax.add_collection(PolyCollection(outlines, facecolors="none", edgecolors=edges,
                                     linestyles=linestyle, linewidths=linewidth, zorder=zorder,
                                     gid=gid))


def _darker(c: RGBA, f: float = 0.7) -> RGBA:
    return (c[0] * f, c[1] * f, c[2] * f, 1.0)


def _labels(ax: Axes, outlines: list[NDArray[np.float64]], texts: Sequence[str], size: float,
            *, colors: Sequence[RGBA | str] | None = None, style: str = "normal",
            weight: str = "bold", zorder: float = 7) -> None:
    for k, (o, t) in enumerate(zip(outlines, texts, strict=True)):
        cx, cy = _centroid(o)
        ax.text(cx, cy, t, ha="center", va="center", fontsize=size, fontweight=weight,
                fontstyle=style, color="black" if colors is None else colors[k],
                path_effects=_STROKE, zorder=zorder, clip_on=True)


def _scene_layer(ax: Axes, scene: Scene, *, show_goals: bool, labels: bool,
                 fill_alpha: float) -> float:
    """Draw the scene on ``ax``; returns the label font size used."""
    _frame(ax, scene)
    colors = object_colors(scene)
    size = _label_size(ax, scene)
    starts = _outlines(scene.bodies, scene.starts)
    ids = [str(o.id) for o in scene.objects]
    _fill(ax, starts, colors, fill_alpha, gid="starts")
    if show_goals:
        # An object already at its goal is drawn once (solid); a dashed outline would only hide it.
        moved = [k for k in range(scene.n) if scene.misplaced[k]]
        goals = _outlines([scene.bodies[k] for k in moved], scene.goals[moved])
        _outline(ax, goals, [colors[k] for k in moved], "--", gid="goals", linewidth=1.3)
        if labels:
            # A class goal may take any object of the class: it is labelled with the class.
            names = [ids[k] if scene.objects[k].class_ is None else str(scene.objects[k].class_)
                     for k in range(scene.n)]
            _labels(ax, goals, [names[k] for k in moved], 0.85 * size,
                    colors=[_darker(colors[k], 0.6) for k in moved], style="italic",
                    weight="normal")
    if labels:
        _labels(ax, starts, ids, size)
    return size


def draw_scene(scene: Scene, ax: Axes | None = None, *, show_goals: bool = True,
               labels: bool = True) -> Axes:
    """Draw a scene: workspace, obstacles, start footprints (filled), goals (dashed), home.

    Ids are written in bold at each start centroid and in italics at each goal centroid. Returns
    the Axes (a new figure's when ``ax`` is None).
    """
    if ax is None:
        ax = new_axes(_figsize(scene, 7.0))
    _scene_layer(ax, scene, show_goals=show_goals, labels=labels, fill_alpha=0.75)
    ax.set_title(scene.name or "scene", fontsize=10)
    ax.legend(handles=_scene_handles(scene, show_goals), loc="upper left",
              bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    return ax


def _scene_handles(scene: Scene, show_goals: bool) -> list[Patch | Line2D]:
    grey = (0.55, 0.55, 0.55, 1.0)
    handles: list[Patch | Line2D] = [
        Patch(facecolor=(*grey[:3], 0.6), edgecolor=_darker(grey), label="start")]
    if show_goals:
        handles.append(Patch(facecolor="none", edgecolor=_darker(grey), linestyle="--",
                             label="goal"))
    if scene.obstacles:
        handles.append(Patch(facecolor="#d0d0d0", edgecolor="#555555", hatch="///",
                             label="obstacle"))
    if scene.buffer_zones:
        handles.append(Patch(**{k: v for k, v in ZONE_STYLE.items() if k != "gid"},
                             label="buffer zone"))
    if scene.keep_out:
        handles.append(Patch(**{k: v for k, v in KEEP_OUT_STYLE.items() if k != "gid"},
                             label="keep-out"))
    if scene.home is not None:
        handles.append(Line2D([], [], marker="s", color="black", linestyle="none",
                              label="home"))
    return handles


def _tool_points(plan: Plan) -> NDArray[np.float64]:
    """Points of the empty tool path: (home,) pick 1, place 1, ..., last place (, home)."""
    pts: list[tuple[float, float]] = []
    home = plan.scene.home
    if home is not None:
        pts.append((home.x, home.y))
    for a in plan.actions:
        pts.extend([(a.pick.x, a.pick.y), (a.place.x, a.place.y)])
    if home is not None:
        pts.append((home.x, home.y))
    return np.array(pts, dtype=float).reshape(-1, 2)


def _label_spots(starts: NDArray[np.float64], ends: NDArray[np.float64], clearance: float,
                 taken: NDArray[np.float64]) -> NDArray[np.float64]:
    """Where to write each step number along its arrow, avoiding ``taken`` and earlier numbers.

    The midpoint first; when a label is already there (an id, a crossing or a back-and-forth
    move), other fractions of the arrow are tried and the one farthest from the others wins.
    """
    fractions = (0.5, 0.35, 0.65, 0.22, 0.78)
    placed: list[NDArray[np.float64]] = list(np.asarray(taken, dtype=float).reshape(-1, 2))
    out = np.empty_like(starts)
    for k in range(len(starts)):
        cands = np.array([starts[k] + f * (ends[k] - starts[k]) for f in fractions])
        if placed:
            d = np.linalg.norm(cands[:, None, :] - np.array(placed)[None, :, :], axis=2).min(1)
            ok = np.flatnonzero(d >= clearance)
            best = cands[ok[0]] if len(ok) else cands[int(np.argmax(d))]
        else:
            best = cands[0]
        placed.append(best)
        out[k] = best
    return out


def draw_plan(plan: Plan, ax: Axes | None = None, *, transit: bool = True,
              labels: bool = True) -> Axes:
    """Draw a plan over its scene: numbered pick-to-place arrows, buffer poses, tool transit.

    Goal moves are black, buffer moves red and dashed (see the legend); each buffer pose is a
    dotted footprint in the object's colour. With ``transit`` the empty tool path is drawn as thin
    grey lines, including the legs from and back to the home when the scene has one. The title
    carries the contract's metrics (actions, buffer moves, path length).
    """
    scene = plan.scene
    if ax is None:
        ax = new_axes(_figsize(scene, 7.5 + min(4.5, scene.n / 10)))
    size = _scene_layer(ax, scene, show_goals=True, labels=labels, fill_alpha=0.45)
    colors = object_colors(scene)
    targets = plan.targets()
    buf = [(scene.index[a.object], a.place) for a, t in zip(plan.actions, targets, strict=True)
           if t == "buffer" and a.object in scene.index]
    if buf:
        outl = [scene.bodies[k].outline(p.x, p.y, p.theta) for k, p in buf]
        _outline(ax, outl, [colors[k] for k, _ in buf], ":", gid="buffers", linewidth=1.5)
    if transit and plan.actions:
        pts = _tool_points(plan)
        # Only the empty legs: place -> next pick (and home legs); loaded legs are the arrows.
        first = 0 if scene.home is not None else 1
        # Fainter as legs multiply: with dozens of moves they are a texture, not a foreground.
        alpha = 0.6 if len(plan.actions) <= 20 else 0.35
        for i in range(first, len(pts) - 1, 2):
            ax.plot(pts[i:i + 2, 0], pts[i:i + 2, 1], color=TRANSIT, linewidth=0.5,
                    alpha=alpha, zorder=3.5, solid_capstyle="round", gid="transit")
    if plan.actions:
        p0 = np.array([(a.pick.x, a.pick.y) for a in plan.actions])
        p1 = np.array([(a.place.x, a.place.y) for a in plan.actions])
        taken = [_centroid(o) for o in _outlines(scene.bodies, scene.starts)]
        taken += [_centroid(o) for k, o in enumerate(_outlines(scene.bodies, scene.goals))
                  if scene.misplaced[k]]
        spots = _label_spots(p0, p1, clearance=1.6 * size / _points_per_unit(ax),
                             taken=np.array(taken))
        head = max(8.0, 1.6 * size)
        for step, (a, to) in enumerate(zip(plan.actions, targets, strict=True), start=1):
            color = GOAL_MOVE if to == "goal" else BUFFER_MOVE
            arrow = FancyArrowPatch(
                (a.pick.x, a.pick.y), (a.place.x, a.place.y), arrowstyle="-|>",
                mutation_scale=head, color=color, linewidth=1.3,
                linestyle="-" if to == "goal" else (0, (4, 2)), shrinkA=0, shrinkB=0,
                zorder=5)
            arrow.set_gid(f"action-{step}")
            ax.add_patch(arrow)
            ax.text(spots[step - 1, 0], spots[step - 1, 1], str(step), ha="center",
                    va="center", fontsize=0.9 * size, color=color, zorder=8,
                    bbox={"boxstyle": "round,pad=0.15", "facecolor": "white",
                          "edgecolor": color, "linewidth": 0.6, "alpha": 0.9})
    ax.set_title(plan_title(plan), fontsize=10)
    handles = _scene_handles(scene, True)
    handles += [
        Line2D([], [], color=GOAL_MOVE, linewidth=1.3, marker=">", markersize=5,
               label="move to goal"),
        Line2D([], [], color=BUFFER_MOVE, linewidth=1.3, linestyle=(0, (4, 2)), marker=">",
               markersize=5, label="move to buffer"),
        Patch(facecolor="none", edgecolor="#555555", linestyle=":", linewidth=1.5,
              label="buffer pose"),
    ]
    if transit:
        handles.append(Line2D([], [], color=TRANSIT, linewidth=0.8, label="tool, empty"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
              frameon=False)
    return ax


def plan_title(plan: Plan) -> str:
    """``"<scene> (<planner>, seed <s>): <n> actions, <b> to buffers, path <length>"``."""
    m = plan_metrics(plan)
    who = ", ".join([*([plan.planner] if plan.planner else []),
                     *([f"seed {plan.seed}"] if plan.seed is not None else [])])
    head = (plan.scene.name or "plan") + (f" ({who})" if who else "")
    acts = f"{m.actions} action" + ("" if m.actions == 1 else "s")
    return f"{head}: {acts}, {m.buffer_moves} to buffers, path {m.path_length:.1f}"


def plan_states(plan: Plan) -> tuple[list[NDArray[np.float64]], list[str | None]]:
    """Poses of every object before the first action and after each one, by the simulator.

    Returns ``(states, failures)``: ``states[t]`` is the ``(n, 3)`` pose array after ``t``
    actions, ``failures[t - 1]`` why action ``t`` broke a rule (None when it did not). A broken
    action is still drawn as the plan says (the object is moved anyway), so that a figure of an
    invalid plan shows what went wrong instead of silently stopping.
    """
    scene = plan.scene
    layout = scene.layout()
    states = [layout.poses.copy()]
    failures: list[str | None] = []
    for a in plan.actions:
        k = scene.index.get(a.object)
        if k is None:
            failures.append(f"no object with id {a.object!r}")
            states.append(layout.poses.copy())
            continue
        why = apply(scene, layout, k, a.pick.as_tuple(), a.place.as_tuple())
        if why is not None:
            layout.move(k, a.place.as_tuple())
        failures.append(why)
        states.append(layout.poses.copy())
    return states, failures


def draw_plan_steps(plan: Plan, ncols: int = 4, *, labels: bool = True) -> Figure:
    """One small panel per step: the state after each action, the moved object highlighted.

    Panel 0 is the start state (the paper's Fig. 3 and Fig. 8 read from there); panel ``t`` shows
    every object where it is after action ``t``, the moved object opaque with a black edge, its
    pick pose as a dotted ghost and the move as an arrow (black to the goal, red to a buffer).
    Goals are faint dashed outlines throughout. An action that breaks a rule gets a red title
    naming the reason (see :func:`plan_states`).
    """
    if ncols < 1:
        raise ValueError("ncols must be >= 1")
    scene = plan.scene
    states, failures = plan_states(plan)
    targets = plan.targets()
    colors = object_colors(scene)
    panels = len(states)
    ncols = min(ncols, panels)
    nrows = math.ceil(panels / ncols)
    # Panels are zoomed onto the region the plan uses: at this size the whole workspace would
    # leave the objects (what a step figure is about) a few millimetres wide.
    extent = _content_extent(scene, states)
    pw, ph = _figsize(scene, 3.0, extent)
    fig = Figure(figsize=(ncols * pw, nrows * ph + 0.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    goals = _outlines(scene.bodies, scene.goals)
    ids = [str(o.id) for o in scene.objects]
    for t, ax in enumerate(axes.flat):
        if t >= panels:
            ax.remove()
            continue
        _frame(ax, scene, ticks=False, extent=extent)
        size = _label_size(ax, scene, lo=3.0, hi=8.0)
        _outline(ax, goals, colors, "--", gid="goals", linewidth=0.7, alpha=0.5, zorder=2)
        cur = _outlines(scene.bodies, states[t])
        k = scene.index.get(plan.actions[t - 1].object, -1) if t else -1
        others = [j for j in range(scene.n) if j != k]
        _fill(ax, [cur[j] for j in others], [colors[j] for j in others],
              0.35 if k >= 0 else 0.75, gid="objects", linewidth=0.5)
        if labels and size >= 3.5:
            _labels(ax, [cur[j] for j in others], [ids[j] for j in others], size,
                    weight="normal")
        if k < 0:
            ax.set_title("start", fontsize=9)
            continue
        a = plan.actions[t - 1]
        color = GOAL_MOVE if targets[t - 1] == "goal" else BUFFER_MOVE
        ghost = scene.bodies[k].outline(a.pick.x, a.pick.y, a.pick.theta)
        _outline(ax, [ghost], [colors[k]], ":", gid="ghost", linewidth=1.0, zorder=4)
        _fill(ax, [cur[k]], [colors[k]], 0.95, gid="moved", edge="black", linewidth=1.6,
              zorder=4.5)
        ax.add_patch(FancyArrowPatch((a.pick.x, a.pick.y), (a.place.x, a.place.y),
                                     arrowstyle="-|>", mutation_scale=10, color=color,
                                     linewidth=1.1, shrinkA=0, shrinkB=0, zorder=5,
                                     gid=f"action-{t}"))
        if labels:
            _labels(ax, [cur[k]], [ids[k]], max(size, 5.0))
        why = failures[t - 1]
        title = f"{t}: {a.object} \u2192 {targets[t - 1]}"
        if why is not None:
            ax.set_title(f"{title}\ninvalid: {why}", fontsize=6, color=BUFFER_MOVE, wrap=True)
        else:
            ax.set_title(title, fontsize=9, color=color)
    fig.suptitle(plan_title(plan), fontsize=11)
    return fig


def _root_figure(fig_or_ax: Figure | SubFigure | Axes) -> Figure:
    if isinstance(fig_or_ax, Figure):
        return fig_or_ax
    fig = fig_or_ax.get_figure(root=True)
    if not isinstance(fig, Figure):
        raise TypeError(f"{type(fig_or_ax).__name__} is not attached to a figure")
    return fig


def png_bytes(fig_or_ax: Figure | SubFigure | Axes, *, dpi: float = DPI,
              fmt: str = "png") -> bytes:
    """The figure (of an Axes, or a Figure itself) rendered as PNG (or ``fmt="svg"``) bytes."""
    fig = _root_figure(fig_or_ax)
    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    buf = io.BytesIO()
    # SVG: text stays text (searchable, editable) and the file is the same on every run.
    with _svg_text_as_text(fmt):
        fig.savefig(buf, format=fmt, dpi=dpi, bbox_inches="tight", facecolor="white",
                    metadata={"Date": None} if fmt == "svg" else None)
    return buf.getvalue()


def _svg_text_as_text(fmt: str) -> Any:
    from matplotlib import rc_context

    return rc_context({"svg.fonttype": "none", "svg.hashsalt": "rearrange"} if fmt == "svg"
                      else {})


def save(fig_or_ax: Figure | SubFigure | Axes, path: str | Path, *, dpi: float = DPI) -> None:
    """Write the figure of ``fig_or_ax`` at ``path``, atomically: SVG when the name ends in
    ``.svg``, else PNG."""
    fmt = "svg" if Path(path).suffix.lower() == ".svg" else "png"
    write_bytes(path, png_bytes(fig_or_ax, dpi=dpi, fmt=fmt))


def render(obj: Scene | Plan, path: str | Path) -> None:
    """Draw a scene (:func:`draw_scene`) or a plan (:func:`draw_plan`) into a PNG (or, for a
    ``.svg`` name, an SVG) at ``path``.

    This is what ``rearrange show`` and ``rearrange plan --plot`` call.
    """
    if isinstance(obj, Plan):
        save(draw_plan(obj), path)
    elif isinstance(obj, Scene):
        save(draw_scene(obj), path)
    else:
        raise TypeError(f"cannot render a {type(obj).__name__}; expected a Scene or a Plan")
