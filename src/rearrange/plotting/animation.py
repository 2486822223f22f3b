"""A plan as an animation (GIF with pillow, MP4 with imageio-ffmpeg): one action after another.

Each action is drawn in two phases: the tool travels empty from where it is (the home, or the
last place) to the pick (a faint grey line and a small black dot), then carries the object to its
place (the object opaque with a black edge, the move line black to a goal, red to a buffer).
Moves already done stay as faint lines and buffer poses as dotted outlines; a caption names the
step, the object, where it goes and the running tool path length. Frames are rendered on one Agg
canvas: per action the still part is drawn once and each frame only blits the moving artists, so a
12-action plan renders in about a second.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon
from numpy.typing import NDArray

from rearrange.errors import InputError
from rearrange.io import atomic_path, write_bytes
from rearrange.plans import Plan
from rearrange.plotting.scene import (
    BUFFER_MOVE,
    GOAL_MOVE,
    TRANSIT,
    _centroid,
    _darker,
    _extent,
    _frame,
    _label_size,
    _outlines,
    object_colors,
    plan_states,
    plan_title,
)

#: Frames of the tool's empty travel to a pick (none when it is already there).
TRAVEL_FRAMES = 3
#: Frames of carrying an object from its pick to its place.
CARRY_FRAMES = 6
#: Frames per second of GIF and MP4.
FPS = 10
#: How long the first and the last picture stay, in frames.
HOLD_FRAMES = 12


@dataclass(frozen=True)
class FrameSpec:
    """What one frame shows: ``phase`` of action ``step`` (1-based) at ``fraction`` (0..1].

    Phases: ``"start"`` (step 0, before any action), ``"travel"`` (the tool moving empty to the
    pick), ``"carry"`` (the object moving to its place), ``"end"`` (after the last action).
    ``hold`` is how many frame durations the frame stays on screen.
    """

    step: int
    phase: str
    fraction: float
    hold: int = 1


def _legs(plan: Plan) -> list[tuple[tuple[float, float] | None, float]]:
    """Per action: where the tool comes from (None: it starts at the pick) and the leg's length."""
    home = plan.scene.home
    tool = None if home is None else (home.x, home.y)
    out = []
    for a in plan.actions:
        d = 0.0 if tool is None else math.dist(tool, (a.pick.x, a.pick.y))
        out.append((tool, d))
        tool = (a.place.x, a.place.y)
    return out


def schedule(plan: Plan, travel: int = TRAVEL_FRAMES, carry: int = CARRY_FRAMES,
             hold: int = HOLD_FRAMES) -> list[FrameSpec]:
    """The frames of :func:`animate`, in order: a start frame, per action ``travel`` frames (when
    the tool has to move to the pick) and ``carry`` frames, an end frame."""
    if travel < 1 or carry < 1 or hold < 1:
        raise ValueError("travel, carry and hold must be >= 1")
    out = [FrameSpec(0, "start", 1.0, hold)]
    for k, (_, d) in enumerate(_legs(plan), start=1):
        if d > 0:
            out += [FrameSpec(k, "travel", (i + 1) / travel) for i in range(travel)]
        out += [FrameSpec(k, "carry", (i + 1) / carry) for i in range(carry)]
    out.append(FrameSpec(len(plan.actions), "end", 1.0, hold))
    return out


def _lerp_pose(p: NDArray[np.float64], q: NDArray[np.float64], f: float) -> NDArray[np.float64]:
    d = (q[2] - p[2] + 180.0) % 360.0 - 180.0  # the short way round
    return np.array([p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1]), p[2] + f * d])


class Animator:
    """Renders the frames of a plan's animation as RGB arrays (``height x width x 3``, uint8).

    The picture is ``width`` pixels wide (rounded to a multiple of 16 for video codecs) with the
    workspace's aspect. :meth:`pixel` maps scene coordinates to (column, row) of a frame.
    """

    def __init__(self, plan: Plan, *, width: int = 720, travel: int = TRAVEL_FRAMES,
                 carry: int = CARRY_FRAMES, hold: int = HOLD_FRAMES):
        self.plan = plan
        self.frames = schedule(plan, travel, carry, hold)
        scene = plan.scene
        self._states, self._failures = plan_states(plan)
        self._targets = plan.targets()
        self._legs = _legs(plan)
        self._path = np.cumsum([0.0] + [d + math.dist((a.pick.x, a.pick.y),
                                                      (a.place.x, a.place.y))
                                        for a, (_, d) in zip(plan.actions, self._legs,
                                                             strict=True)])
        x0, y0, x1, y1 = _extent(scene)
        aspect = (y1 - y0) / (x1 - x0)
        # Axes fill the width; 7 % of the height above and below are the title and the caption.
        w = max(16, 16 * round(width / 16))
        h = max(16, 16 * round(w * aspect / 0.86 / 16))
        dpi = 100.0
        self.fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        ax_h = 0.86
        ax_w = min(1.0, ax_h * h / (aspect * w))
        self.ax = ax = self.fig.add_axes(((1 - ax_w) / 2, 0.07, ax_w, ax_h))
        _frame(ax, scene, ticks=False)
        ax.apply_aspect()  # now, not at the first draw: pixel() must hold from the start
        for spine in ax.spines.values():
            spine.set_visible(False)
        self.colors = object_colors(scene)
        self._size = _label_size(ax, scene, lo=5.0, hi=11.0)
        goals = _outlines(scene.bodies, scene.goals)
        moved = [k for k in range(scene.n) if scene.misplaced[k]]
        ax.add_collection(PolyCollection([goals[k] for k in moved], facecolors="none",
                                         edgecolors=[_darker(self.colors[k]) for k in moved],
                                         linestyles="--", linewidths=1.0, zorder=2))
        self._still = PolyCollection([], linewidths=0.7, zorder=3, animated=True)
        ax.add_collection(self._still)
        self._buffers = PolyCollection([], facecolors="none", linestyles=":", linewidths=1.1,
                                       zorder=2.5, animated=True)
        ax.add_collection(self._buffers)
        self._done = LineCollection([], linewidths=1.0, zorder=2.6, animated=True)
        ax.add_collection(self._done)
        # Text is drawn with pillow onto each frame: matplotlib's text is the slow part of a frame.
        self._font = _font(self._size * 100.0 / 72.0, bold=True)
        # Title, caption and legend shrink with narrow pictures so that they still fit one line.
        scale = min(1.0, w / 720)
        self._caption_font = _font(13.0 * scale, mono=True)
        self._goal_font = _font(0.85 * self._size * 100.0 / 72.0, italic=True)
        self._goal_labels = [(str(scene.objects[k].id), _rgb255(_darker(self.colors[k], 0.6)),
                              *self.pixel(*_centroid(goals[k]))) for k in moved]
        self._still_labels: list[tuple[str, float, float]] = []
        self._ghost = Polygon(np.zeros((3, 2)), closed=True, fill=False, linestyle=":",
                              linewidth=1.2, edgecolor="#333333", zorder=4, animated=True)
        ax.add_patch(self._ghost)
        # The moving artists: drawn over a cached background in every frame.
        self._empty = Line2D([], [], color=TRANSIT, linewidth=1.3, linestyle=(0, (3, 2)),
                             zorder=5, animated=True)
        self._move = Line2D([], [], linewidth=2.0, zorder=5, animated=True)
        self._body = Polygon(np.zeros((3, 2)), closed=True, edgecolor="black", linewidth=1.8,
                             zorder=6, animated=True)
        self._tool = Line2D([], [], marker="o", markersize=6, color="black",
                            markeredgecolor="white", linestyle="none", zorder=9, animated=True)
        for artist in (self._empty, self._move, self._tool):
            ax.add_line(artist)
        ax.add_patch(self._body)
        self.fig.text(0.5, 0.965, plan_title(plan), ha="center", va="center",
                      fontsize=10 * scale)
        self.fig.legend(handles=[
            Line2D([], [], color=GOAL_MOVE, linewidth=2, label="to goal"),
            Line2D([], [], color=BUFFER_MOVE, linewidth=2, label="to buffer"),
            Line2D([], [], color=TRANSIT, linewidth=1.3, linestyle=(0, (3, 2)),
                   label="tool, empty")], loc="center right", bbox_to_anchor=(0.99, 0.035),
            ncols=3, fontsize=8 * scale, frameon=False, handlelength=1.6)
        self._base: object | None = None
        self._background: object | None = None
        self._bg_step: int | None = None  # which still part the background holds

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` of a frame in pixels."""
        w, h = self.canvas.get_width_height()
        return int(w), int(h)

    def pixel(self, x: float, y: float) -> tuple[float, float]:
        """Scene point ``(x, y)`` as ``(column, row)`` in a frame."""
        px, py = self.ax.transData.transform((x, y))
        return float(px), float(self.size[1] - py)

    def _still_part(self, step: int, moving: int) -> None:
        """Everything that does not move while action ``step`` runs (``moving``: its object)."""
        scene = self.plan.scene
        before = self._states[step - 1] if step > 0 else self._states[0]
        if moving < 0:
            before = self._states[step]
        rest = [k for k in range(scene.n) if k != moving]
        outl = _outlines(scene.bodies, before)
        self._still.set_verts([outl[k] for k in rest])
        faded = 0.55 if moving >= 0 else 0.8
        self._still.set_facecolor([(*self.colors[k][:3], faded) for k in rest])
        self._still.set_edgecolor([_darker(self.colors[k]) for k in rest])
        self._still_labels = [(str(scene.objects[k].id), *self.pixel(*_centroid(outl[k])))
                              for k in rest]
        done = step - 1 if moving >= 0 else step
        acts = self.plan.actions[:done]
        segs, cols = [], []
        for i, a in enumerate(acts):
            src, d = self._legs[i]
            if src is not None and d > 0:
                segs.append([src, (a.pick.x, a.pick.y)])
                cols.append((*to_rgb(TRANSIT), 0.45))
            segs.append([(a.pick.x, a.pick.y), (a.place.x, a.place.y)])
            cols.append((*to_rgb(GOAL_MOVE if self._targets[i] == "goal" else BUFFER_MOVE), 0.3))
        self._done.set_segments(segs)
        self._done.set_colors(cols)
        buf = [(scene.index[a.object], a.place) for a, t in zip(acts, self._targets, strict=False)
               if t == "buffer" and a.object in scene.index]
        self._buffers.set_verts([scene.bodies[k].outline(p.x, p.y, p.theta) for k, p in buf])
        self._buffers.set_edgecolor([_darker(self.colors[k]) for k, _ in buf])
        if moving >= 0:
            a = self.plan.actions[step - 1]
            self._ghost.set_xy(scene.bodies[moving].outline(a.pick.x, a.pick.y, a.pick.theta))
        self._ghost.set_visible(moving >= 0)
        if self._base is None:
            # What never changes (frame, goals, title, legend) is drawn once.
            self.canvas.draw()
            self._base = self.canvas.copy_from_bbox(self.fig.bbox)
        self.canvas.restore_region(self._base)
        for artist in (self._buffers, self._done, self._still, self._ghost):
            if artist.get_visible():
                self.fig.draw_artist(artist)
        self._background = self.canvas.copy_from_bbox(self.fig.bbox)

    def render(self, spec: FrameSpec) -> NDArray[np.uint8]:
        """The frame ``spec`` as an RGB array."""
        scene = self.plan.scene
        n = len(self.plan.actions)
        active = spec.phase in ("travel", "carry")
        a = self.plan.actions[spec.step - 1] if active else None
        k = scene.index.get(a.object, -1) if a is not None else -1
        key = spec.step if active else -1 - spec.step
        if self._bg_step != key:
            self._still_part(spec.step, k)
            self._bg_step = key
        assert self._background is not None
        self.canvas.restore_region(self._background)
        visible: list[object] = []
        labels = list(self._still_labels)
        if a is not None:
            src, d = self._legs[spec.step - 1]
            pick = np.array(a.pick.as_tuple())
            place = np.array(a.place.as_tuple())
            f = spec.fraction
            if spec.phase == "travel":
                assert src is not None
                tip = (src[0] + f * (pick[0] - src[0]), src[1] + f * (pick[1] - src[1]))
                self._empty.set_data([src[0], tip[0]], [src[1], tip[1]])
                pose, length = pick, self._path[spec.step - 1] + f * d
                visible.append(self._empty)
            else:
                pose = _lerp_pose(pick, place, f)
                tip = (pose[0], pose[1])
                self._move.set_data([pick[0], pose[0]], [pick[1], pose[1]])
                self._move.set_color(GOAL_MOVE if self._targets[spec.step - 1] == "goal"
                                     else BUFFER_MOVE)
                self._move.set_linestyle("-" if self._targets[spec.step - 1] == "goal"
                                         else (0, (4, 2)))
                length = self._path[spec.step - 1] + d + f * math.dist(pick[:2], place[:2])
                visible.append(self._move)
            if k >= 0:
                outline = scene.bodies[k].outline(float(pose[0]), float(pose[1]),
                                                  float(pose[2]))
                self._body.set_xy(outline)
                self._body.set_facecolor(self.colors[k])
                labels.append((str(a.object), *self.pixel(*_centroid(outline))))
                visible.append(self._body)
            self._tool.set_data([tip[0]], [tip[1]])
            visible.append(self._tool)
            why = self._failures[spec.step - 1]
            where = self._targets[spec.step - 1]
            text = (f"step {spec.step:>{len(str(n))}}/{n}  object {a.object} \u2192 {where}"
                    f"{'  INVALID: ' + why if why else ''}")
        else:
            length = self._path[-1] if spec.phase == "end" and n else 0.0
            if spec.phase == "end" and n and scene.home is not None:
                length = float(self._path[-1]) + math.dist(
                    (self.plan.actions[-1].place.x, self.plan.actions[-1].place.y),
                    (scene.home.x, scene.home.y))
            text = f"step {spec.step}/{n}  {'start' if spec.phase == 'start' else 'done'}"
        unit = f" {scene.units}" if scene.units else ""
        for artist in visible:
            self.fig.draw_artist(artist)  # type: ignore[arg-type]
        from PIL import Image, ImageDraw

        img = Image.frombuffer("RGBA", self.size, self.canvas.buffer_rgba(), "raw", "RGBA", 0,
                               1).convert("RGB")
        draw = ImageDraw.Draw(img)
        for label, color, px, py in self._goal_labels:
            draw.text((px, py), label, fill=color, font=self._goal_font, anchor="mm")
        for label, px, py in labels:
            draw.text((px, py), label, fill="black", font=self._font, anchor="mm",
                      stroke_width=2, stroke_fill="white")
        h = self.size[1]
        draw.text((12, h - 0.035 * h), f"{text}   path {length:.1f}{unit}", fill="black",
                  font=self._caption_font, anchor="lm")
        return np.asarray(img).copy()

    def __iter__(self) -> Iterator[NDArray[np.uint8]]:
        for spec in self.frames:
            yield self.render(spec)


def _rgb255(c: tuple[float, ...]) -> tuple[int, int, int]:
    return (round(255 * c[0]), round(255 * c[1]), round(255 * c[2]))


def _font(pixels: float, *, bold: bool = False, mono: bool = False,
          italic: bool = False) -> Any:
    """A pillow font of ``pixels`` size: matplotlib's own DejaVu files, so it is always there."""
    from matplotlib import font_manager
    from PIL import ImageFont

    prop = font_manager.FontProperties(family="DejaVu Sans Mono" if mono else "DejaVu Sans",
                                       weight="bold" if bold else "normal",
                                       style="oblique" if italic else "normal")
    return ImageFont.truetype(font_manager.findfont(prop), size=max(6, round(pixels)))


def to_rgb(color: str) -> tuple[float, float, float]:
    """A colour as an RGB triple (0..1)."""
    from matplotlib.colors import to_rgb as rgb

    return rgb(color)


def check_mp4(option: str = "--output") -> None:
    """Raise :class:`InputError` when MP4 cannot be written (the ``viewer`` extra is missing)."""
    try:
        import imageio.v2  # noqa: F401
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise InputError(option, "MP4 needs the viewer extra: pip install "
                         "'rearrange[viewer]' (or write a .gif)") from None


def write_gif(frames: Animator, path: str | Path, fps: int = FPS) -> int:
    """Write ``frames`` as a looping GIF (pillow); returns the number of frames written.

    Every frame is mapped to one palette (median cut over the first, a middle and the last
    frame plus a swatch of the objects' colours), without dithering: fast, and a colour means
    the same thing in every frame.
    """
    import io

    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    w, h = images[0].size
    picks = [images[0], images[len(images) // 2], images[-1]]
    swatch = np.array([[round(255 * v) for v in c[:3]] for c in frames.colors]
                      + [[round(255 * v) for v in to_rgb(c)] for c in
                         (GOAL_MOVE, BUFFER_MOVE, TRANSIT)], dtype=np.uint8)
    mosaic = Image.new("RGB", (w * len(picks), h + 8), "white")
    for j, im in enumerate(picks):
        mosaic.paste(im, (w * j, 0))
    strip = np.repeat(swatch[None, :, :], 8, axis=0)
    mosaic.paste(Image.fromarray(strip[:, : w * len(picks)]), (0, h))
    palette = mosaic.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    quantized = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    ms = round(1000 / fps)
    buf = io.BytesIO()
    quantized[0].save(buf, format="GIF", save_all=True, append_images=quantized[1:],
                      duration=[ms * s.hold for s in frames.frames], loop=0)
    write_bytes(path, buf.getvalue())
    return len(quantized)


def write_mp4(frames: Animator, path: str | Path, fps: int = FPS) -> int:
    """Write ``frames`` as an H.264 MP4 (imageio-ffmpeg); held frames are repeated. Returns the
    number of video frames."""
    check_mp4()
    import imageio.v2 as imageio

    count = 0
    with atomic_path(path, suffix=".mp4") as tmp, imageio.get_writer(
            str(tmp), format="FFMPEG", mode="I", fps=fps, codec="libx264", pixelformat="yuv420p",
            quality=7, macro_block_size=16, ffmpeg_log_level="error") as writer:
        for spec, frame in zip(frames.frames, frames, strict=True):
            for _ in range(spec.hold):
                writer.append_data(frame)
                count += 1
    return count


def animate(plan: Plan, path: str | Path, *, fps: int = FPS, width: int = 720) -> int:
    """Write the plan's animation to ``path`` (``.gif`` or ``.mp4``); returns the frame count."""
    suffix = Path(path).suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"{path}: an animation is a .gif or an .mp4 file")
    frames = Animator(plan, width=width)
    return write_gif(frames, path, fps) if suffix == ".gif" else write_mp4(frames, path, fps)
