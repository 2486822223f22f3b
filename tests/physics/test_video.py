"""The replay's video recorder (physics/video.py): written atomically through rearrange.io; a
failed or discarded recording leaves neither a file nor a temporary one, an old file untouched."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

if not os.environ.get("CI"):  # CI installs the physics extra: there a missing mujoco fails
    pytest.importorskip("mujoco")

from rearrange.physics.video import Recorder

TABLE = """<mujoco><worldbody>
  <geom name="table" type="box" size="0.3 0.2 0.01" rgba="0.8 0.7 0.6 1"/>
  <body pos="0 0 0.05"><freejoint/><geom type="box" size="0.03 0.03 0.03"/></body>
</worldbody></mujoco>"""


def _record(rec: Recorder, frames: int) -> None:
    import mujoco

    model = mujoco.MjModel.from_xml_string(TABLE)
    data = mujoco.MjData(model)
    for _ in range(frames):
        mujoco.mj_step(model, data)
        rec(model, data)


def test_a_good_recording_leaves_the_file_only(tmp_path: Path) -> None:
    target = tmp_path / "v.gif"
    rec = Recorder(target, width=64, height=48)
    _record(rec, 3)
    rec.close()
    assert rec.count == 3
    assert [p.name for p in tmp_path.iterdir()] == ["v.gif"]
    from PIL import Image

    with Image.open(target) as im:  # pillow merges identical frames: no count to check here
        assert im.size == (128, 48)  # top-down and oblique side by side


def test_a_recording_without_frames_fails_and_leaves_nothing(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "v.gif")
    with pytest.raises(RuntimeError, match="no frames"):
        rec.close()
    assert list(tmp_path.iterdir()) == []


def test_a_discarded_recording_keeps_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "v.gif"
    target.write_bytes(b"old")
    rec = Recorder(target, width=64, height=48)
    _record(rec, 2)
    assert rec.tmp.exists() and rec.tmp.parent == tmp_path
    rec.discard()
    assert [p.name for p in tmp_path.iterdir()] == ["v.gif"]
    assert target.read_bytes() == b"old"


def test_an_mp4_recording(tmp_path: Path) -> None:
    target = tmp_path / "v.mp4"
    rec = Recorder(target, width=64, height=48)
    _record(rec, 4)
    rec.close()
    assert [p.name for p in tmp_path.iterdir()] == ["v.mp4"]
    import imageio.v3 as iio

    frames = iio.imread(target)
    assert frames.shape == (4, 48, 128, 3)  # four frames, top-down and oblique side by side
    assert frames.std() > 1.0  # rendered, not a blank picture
