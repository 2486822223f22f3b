"""The MJCF scene (physics/model.py): objects in the colours of every other picture of the scene."""

from __future__ import annotations

import os

import pytest

if not os.environ.get("CI"):  # CI installs the physics extra: there a missing mujoco fails
    pytest.importorskip("mujoco")

from rearrange import example_scene
from rearrange.physics.model import scene_mjcf
from rearrange.plotting.scene import object_colors


def test_objects_have_the_colours_of_rearrange_show() -> None:
    import mujoco

    sc = example_scene()
    xml = scene_mjcf(sc, 0.001, {str(i): 0.02 for i in sc.ids}, 0.02, "", "", 0.002,
                     (0.0, 0.0, 0.3, 0.3), tool_body="world")  # no robot: welds to the world
    m = mujoco.MjModel.from_xml_string(xml)
    for k, want in enumerate(object_colors(sc)):
        assert m.geom(f"obj{k}").rgba.tolist() == pytest.approx([*want[:3], 1.0], abs=1e-4)
