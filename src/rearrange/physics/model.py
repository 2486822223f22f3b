"""MJCF of a plan's scene: a table, the workspace outline, fixed obstacles and every object as a
free rigid body extruded from its footprint, plus a robot (:mod:`rearrange.physics.robots`).

World frame: the plane scaled to metres (no origin shift or yaw: those only matter to a real
robot's base frame), the table surface at z = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon as ShapelyPolygon

from rearrange.geometry import Circle, Ellipse, Polygon, Rectangle, local_coords
from rearrange.scene import Scene

#: Objects are modelled this much (metres) smaller on every side than their footprint, so that
#: footprints which touch in the plan (allowed with clearance 0) do not press on each other.
INSET = 0.0005
#: Object material: density (kg/m^3) and sliding friction.
DENSITY = 600.0
FRICTION = 0.7
ELLIPSE_SIDES = 32


def convex_pieces(poly: ShapelyPolygon) -> list[np.ndarray]:
    """Convex pieces covering a simple polygon: a constrained triangulation whose triangles are
    merged greedily while the union stays convex (Hertel-Mehlhorn)."""
    poly = shapely.orient_polygons(poly)
    if poly.convex_hull.area - poly.area <= 1e-9 * poly.area:
        return [np.asarray(poly.exterior.coords)[:-1]]
    tris = [t for t in shapely.constrained_delaunay_triangles(poly).geoms if t.area > 0]
    pieces: list[ShapelyPolygon] = list(tris)
    merged = True
    while merged:
        merged = False
        for i in range(len(pieces)):
            for j in range(i + 1, len(pieces)):
                a, b = pieces[i], pieces[j]
                if a.intersection(b).length <= 1e-12:
                    continue
                u = shapely.union(a, b)
                if (isinstance(u, ShapelyPolygon) and not u.interiors
                        and u.convex_hull.area - u.area <= 1e-9 * max(u.area, 1e-30)):
                    pieces[i] = shapely.simplify(u.convex_hull, 0.0)
                    pieces.pop(j)
                    merged = True
                    break
            if merged:
                break
    return [np.asarray(shapely.orient_polygons(p).exterior.coords)[:-1] for p in pieces]


def _prism_mesh(name: str, pts: np.ndarray, height: float) -> str:
    verts = []
    for z in (-height / 2, height / 2):
        verts += [f"{x:.6f} {y:.6f} {z:.6f}" for x, y in pts]
    return f'    <mesh name="{name}" vertex="{" ".join(verts)}"/>\n'


@dataclass(frozen=True)
class Geoms:
    """MJCF ``<geom>`` lines of one footprint and the ``<mesh>`` assets they use."""

    geoms: str
    assets: str


def footprint_geoms(
    shape: Any, scale: float, height: float, prefix: str, attrs: str, inset: float = INSET
) -> Geoms:
    """Geoms of a footprint extruded to ``height`` (metres), centred at z = 0 in the body."""
    hz = height / 2
    if isinstance(shape, Rectangle):
        sx = max(shape.width * scale / 2 - inset, 1e-4)
        sy = max(shape.height * scale / 2 - inset, 1e-4)
        return Geoms(f'<geom name="{prefix}" type="box" size="{sx:.6f} {sy:.6f} {hz:.6f}" '
                     f"{attrs}/>", "")
    if isinstance(shape, Circle):
        r = max(shape.radius * scale - inset, 1e-4)
        return Geoms(f'<geom name="{prefix}" type="cylinder" size="{r:.6f} {hz:.6f}" {attrs}/>',
                     "")
    if isinstance(shape, Ellipse):
        a = max(shape.width * scale / 2 - inset, 1e-4)
        b = max(shape.height * scale / 2 - inset, 1e-4)
        t = np.linspace(0.0, 2 * math.pi, ELLIPSE_SIDES, endpoint=False)
        pts = np.column_stack([a * np.cos(t), b * np.sin(t)])
        mesh = f"{prefix}_m"
        return Geoms(f'<geom name="{prefix}" type="mesh" mesh="{mesh}" {attrs}/>',
                     _prism_mesh(mesh, pts, height))
    assert isinstance(shape, Polygon)
    poly = ShapelyPolygon(local_coords(shape) * scale)
    shrunk = poly.buffer(-inset, join_style="mitre")
    parts = [g for g in getattr(shrunk, "geoms", [shrunk]) if g.area > 0] or [poly]
    geoms, assets = [], []
    for pi, part in enumerate(parts):
        for ci, pts in enumerate(convex_pieces(part)):
            mesh = f"{prefix}_m{pi}_{ci}"
            assets.append(_prism_mesh(mesh, pts, height))
            geoms.append(f'<geom name="{prefix}_{pi}_{ci}" type="mesh" mesh="{mesh}" {attrs}/>')
    return Geoms("\n      ".join(geoms), "".join(assets))


def yaw_quat(theta_deg: float) -> str:
    """MJCF quaternion (w x y z) of a turn about z."""
    h = math.radians(theta_deg) / 2
    return f"{math.cos(h):.9f} 0 0 {math.sin(h):.9f}"


def scene_mjcf(
    scene: Scene,
    scale: float,
    heights: dict[str, float],
    obstacle_height: float,
    robot_body: str,
    robot_actuators: str,
    timestep: float,
    extent: tuple[float, float, float, float],
    tool_body: str = "wrist",
) -> str:
    """The whole model: scene at its start poses, the robot, a weld per object (inactive)."""
    w = scene.workspace
    x0, y0, x1, y1 = w.xmin * scale, w.ymin * scale, w.xmax * scale, w.ymax * scale
    ex0, ey0, ex1, ey1 = extent
    tx, ty = (ex0 + ex1) / 2, (ey0 + ey1) / 2
    thx, thy = (ex1 - ex0) / 2 + 0.05, (ey1 - ey0) / 2 + 0.05
    line = max(0.001, 0.003 * max(x1 - x0, y1 - y0))
    outline = "".join(
        f'\n    <geom type="box" size="{sx:.5f} {sy:.5f} 0.0002" pos="{px:.5f} {py:.5f} 0.0002" '
        'rgba="0.2 0.3 0.8 1" contype="0" conaffinity="0"/>'
        for sx, sy, px, py in (
            ((x1 - x0) / 2, line / 2, (x0 + x1) / 2, y0), ((x1 - x0) / 2, line / 2,
                                                           (x0 + x1) / 2, y1),
            (line / 2, (y1 - y0) / 2, x0, (y0 + y1) / 2), (line / 2, (y1 - y0) / 2, x1,
                                                           (y0 + y1) / 2),
        )
    )
    assets: list[str] = []
    bodies: list[str] = []
    obstacles: list[str] = []
    for k, ob in enumerate(scene.obstacles):
        g = footprint_geoms(ob.shape, scale, obstacle_height, f"obstacle{k}",
                            'rgba="0.35 0.35 0.35 1" contype="1" conaffinity="1"')
        assets.append(g.assets)
        x, y = ob.pose.x * scale, ob.pose.y * scale
        obstacles.append(f'\n    <body name="obstacle{k}" pos="{x:.6f} {y:.6f} '
                         f'{obstacle_height / 2:.6f}" quat="{yaw_quat(ob.pose.theta)}">\n      '
                         f"{g.geoms}\n    </body>")
    welds = []
    from rearrange.plotting.scene import object_colors

    # The colours of every other picture of the scene (rearrange show, the tool path).
    palette = object_colors(scene)
    for k, o in enumerate(scene.objects):
        h = heights[str(o.id)]
        r, gc, b = (round(float(c), 4) for c in palette[k][:3])
        g = footprint_geoms(
            o.shape, scale, h, f"obj{k}",
            f'rgba="{r} {gc} {b} 1" density="{DENSITY}" friction="{FRICTION} 0.005 0.0001" '
            'contype="1" conaffinity="1" condim="4"',
        )
        assets.append(g.assets)
        x, y = o.start.x * scale, o.start.y * scale
        bodies.append(f'\n    <body name="obj{k}" pos="{x:.6f} {y:.6f} {h / 2:.6f}" '
                      f'quat="{yaw_quat(o.start.theta)}">\n      <freejoint name="obj{k}"/>\n      '
                      f"{g.geoms}\n    </body>")
        welds.append(f'\n    <weld name="grip{k}" body1="{tool_body}" body2="obj{k}" '
                     'active="false" solref="0.01 1" solimp="0.95 0.99 0.001"/>')
    top = max(thx, thy) * 3
    return f"""<mujoco model="rearrange {scene.name}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{timestep}" integrator="implicitfast" cone="elliptic" impratio="5"/>
  <visual><global offwidth="1280" offheight="720"/><quality shadowsize="0"/>
    <map znear="0.01"/><headlight ambient="0.35 0.35 0.35" diffuse="0.45 0.45 0.45"
    specular="0.05 0.05 0.05"/></visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.65 0.8" rgb2="0.1 0.1 0.15"
             width="32" height="256"/>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.93 0.93 0.9" rgb2="0.88 0.88 0.85"/>
    <material name="table" texture="grid" texrepeat="8 8"/>
{"".join(assets)}  </asset>
  <worldbody>
    <light pos="{tx:.4f} {ty:.4f} {top:.4f}" dir="0.3 0.2 -1" directional="true"
           diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <geom name="table" type="box" size="{thx:.5f} {thy:.5f} 0.02" pos="{tx:.5f} {ty:.5f} -0.02"
          material="table" contype="1" conaffinity="1" friction="{FRICTION} 0.005 0.0001"/>{
              outline}{"".join(obstacles)}{"".join(bodies)}{robot_body}
  </worldbody>
  <equality>{"".join(welds)}
  </equality>
  <actuator>{robot_actuators}
  </actuator>
</mujoco>
"""
