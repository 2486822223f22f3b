"""Top-down images of a scene rendered by MuJoCo (lighting and shadows): test data for
``rearrange perceive`` made by the physics extra rather than by :mod:`rearrange.perceive.render`.

The camera is orthographic and looks straight down; its view is exactly the workspace, so the
image follows the contract's camera convention: the left edge is ``xmin``, the top row ``ymax``,
``sx = width_px / workspace.width`` and ``sy = height_px / workspace.height``. One directional
light, slightly off vertical, casts shadows of the (extruded) objects on the table.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from rearrange.physics.model import footprint_geoms, yaw_quat
from rearrange.scene import Scene

#: Object colours (linear RGB), saturated and far from the table's hue; repeated past eight.
PALETTE = [(0.85, 0.1, 0.1), (0.1, 0.3, 0.85), (0.1, 0.65, 0.15), (0.55, 0.15, 0.75),
           (0.05, 0.7, 0.75), (0.85, 0.1, 0.6), (0.9, 0.85, 0.1), (0.1, 0.1, 0.45)]
TABLE_RGBA = "0.70 0.60 0.46 1"


def scene_xml(scene: Scene, which: str, width: int, height: int, extrude: float = 0.05) -> str:
    """MJCF of the table and the objects at their ``which`` (``start``/``goal``) poses, with an
    orthographic top-down camera ``top`` spanning the workspace (metres = units / max side)."""
    w = scene.workspace
    scale = 1.0 / max(w.width, w.height)  # metres per scene unit: the workspace is 1 m across
    cx, cy = (w.xmin + w.xmax) / 2 * scale, (w.ymin + w.ymax) / 2 * scale
    fovy = w.height * scale  # orthographic: the vertical extent of the view, in metres
    assets, bodies = [], []
    for k, o in enumerate(scene.objects):
        r, g, b = PALETTE[k % len(PALETTE)]
        geo = footprint_geoms(o.shape, scale, extrude, f"obj{k}", f'rgba="{r} {g} {b} 1"',
                              inset=0.0)
        assets.append(geo.assets)
        p = o.start if which == "start" else o.target
        bodies.append(f'<body pos="{p.x * scale:.6f} {p.y * scale:.6f} {extrude / 2:.6f}" '
                      f'quat="{yaw_quat(p.theta)}">\n      {geo.geoms}\n    </body>\n    ')
    return f"""<mujoco model="camera {scene.name}">
  <visual><global offwidth="{width}" offheight="{height}"/><quality shadowsize="4096"/>
    <map znear="0.01" zfar="10"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.3 0.3 0.3" specular="0 0 0"/></visual>
  <asset>
{"".join(assets)}  </asset>
  <worldbody>
    <light pos="{cx:.4f} {cy:.4f} 2" dir="0.3 0.2 -1" directional="true" castshadow="true"
           diffuse="0.55 0.55 0.55" specular="0.1 0.1 0.1"/>
    <geom type="box" size="1.5 1.5 0.01" pos="{cx:.4f} {cy:.4f} -0.01" rgba="{TABLE_RGBA}"/>
    {"".join(bodies)}<camera name="top" projection="orthographic" fovy="{fovy:.6f}"
            pos="{cx:.6f} {cy:.6f} 1.5" quat="1 0 0 0"/>
  </worldbody>
</mujoco>
"""


def topdown_images(
    scene: Scene, size: int = 400
) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """The start and goal images (``(h, w, 3)`` uint8 RGB) of ``scene``; the longer workspace
    side is ``size`` pixels. Needs the ``physics`` extra (``mujoco``)."""
    import mujoco  # MUJOCO_GL=egl is set by rearrange.physics unless set already

    w = scene.workspace
    width = max(8, round(size * w.width / max(w.width, w.height)))
    height = max(8, round(size * w.height / max(w.width, w.height)))
    out: list[Any] = []
    for which in ("start", "goal"):
        model = mujoco.MjModel.from_xml_string(scene_xml(scene, which, width, height))
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        renderer = mujoco.Renderer(model, height, width)
        try:
            renderer.update_scene(data, camera="top")
            out.append(np.ascontiguousarray(renderer.render()))
        finally:
            renderer.close()
    return out[0], out[1]
