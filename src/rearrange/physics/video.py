"""Offscreen video of a replay: a top-down and an oblique camera side by side (MP4 or GIF)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rearrange.io import AtomicTarget


class Recorder:
    """Collects frames from ``on_frame(model, data)`` and writes them atomically on close."""

    def __init__(
        self, path: str | Path, focus: tuple[float, float, float, float] | None = None,
        fps: float = 10.0, width: int = 416, height: int = 312,
    ):
        """``focus`` is the region (xmin, ymin, xmax, ymax, metres) the cameras look at
        (default: the table)."""
        self.path = Path(path)
        self.focus = focus
        self.fps, self.width, self.height = fps, width, height
        self.renderer: Any = None
        self.frames: list[Any] = []
        self.cams: list[Any] = []
        self.gif = self.path.suffix.lower() == ".gif"
        self.writer: Any = None
        self.count = 0
        self.out = AtomicTarget(self.path, suffix=self.path.suffix.lower())
        self.tmp = self.out.tmp

    def _setup(self, model: Any) -> None:
        import mujoco

        self.renderer = mujoco.Renderer(model, self.height, self.width)
        if self.focus is None:
            table = model.geom("table")
            cx, cy = model.geom_pos[table.id][:2]
            hx, hy = model.geom_size[table.id][:2]
        else:
            x0, y0, x1, y1 = self.focus
            cx, cy, hx, hy = (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2, (y1 - y0) / 2
        half = max(hx, hy * self.width / self.height / 2)
        top = mujoco.MjvCamera()
        top.type = mujoco.mjtCamera.mjCAMERA_FREE
        top.lookat[:] = (cx, cy, 0.0)
        top.distance = 3.6 * float(max(hx, hy))
        top.azimuth, top.elevation = 90.0, -90.0
        if hasattr(top, "orthographic"):
            top.orthographic = 1
            top.distance = 2.8 * float(max(hx, hy * 0.75 * self.width / self.height))
        oblique = mujoco.MjvCamera()
        oblique.type = mujoco.mjtCamera.mjCAMERA_FREE
        oblique.lookat[:] = (cx, cy, 0.0)
        oblique.distance = 3.5 * float(half)
        oblique.azimuth, oblique.elevation = 55.0, -35.0
        self.cams = [top, oblique]

    def __call__(self, model: Any, data: Any) -> None:
        if self.renderer is None:
            self._setup(model)
        views = []
        for cam in self.cams:
            self.renderer.update_scene(data, camera=cam)
            views.append(self.renderer.render())
        frame = np.hstack(views)
        if self.gif:
            from PIL import Image

            self.frames.append(Image.fromarray(frame).quantize(colors=128))
        else:
            if self.writer is None:
                import imageio.v2 as imageio

                self.writer = imageio.get_writer(
                    self.tmp, format="FFMPEG", fps=self.fps, codec="libx264", quality=7,
                    macro_block_size=8, ffmpeg_log_level="error")
            self.writer.append_data(frame)
        self.count += 1

    def discard(self) -> None:
        """Drop the unfinished video (the temporary file)."""
        try:
            if self.writer is not None:
                self.writer.close()
        finally:
            self.out.discard()

    def close(self) -> None:
        """Write the video (MP4 with imageio-ffmpeg, GIF with pillow), atomically."""
        if self.renderer is not None:
            self.renderer.close()
        try:
            if self.writer is not None:
                self.writer.close()
            if self.gif and self.frames:
                self.frames[0].save(self.tmp, save_all=True, append_images=self.frames[1:],
                                    duration=int(1000 / self.fps), loop=0)
            if not self.count:
                raise RuntimeError("no frames were rendered")
        except BaseException:
            self.out.discard()
            raise
        self.out.commit()


def check_gl() -> None:
    """Fail early, with a :class:`RuntimeError` of one line, where MuJoCo cannot render
    offscreen (no OpenGL platform for ``MUJOCO_GL``: docs/robot.md)."""
    import os
    import warnings

    import mujoco

    model = mujoco.MjModel.from_xml_string("<mujoco/>")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # glfw warns before it fails; the error says it all
        try:
            renderer = mujoco.Renderer(model, 8, 8)
        except Exception as exc:
            raise RuntimeError(f"MUJOCO_GL={os.environ.get('MUJOCO_GL', '')}: {exc}") from None
    renderer.close()
