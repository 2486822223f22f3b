"""``rearrange perceive`` on images rendered by MuJoCo (extra ``physics``): an orthographic
top-down camera, a directional light with shadows, the renderer's own shading. Every object is
found and matched, poses are accurate, and the perceived scene plans to a valid plan.

In-process (the CLI's own tests are in ``test_perceive.py``) and planned by iterations, not by
the clock: rendering and perceiving still take a few seconds per case, so the cases are slow."""

from __future__ import annotations

import pytest

pytest.importorskip("mujoco")

from rearrange import plan, validate
from rearrange.generate import generate
from rearrange.perceive import perceive
from rearrange.perceive.accuracy import accuracy
from rearrange.physics.camera import topdown_images

SIZE = 400  # px along the longer workspace side

CASES = [  # shape, n, density, seed, workspace width, height
    ("rectangle", 5, 0.25, 1, 1000.0, 1000.0),
    ("circle", 6, 0.25, 2, 1000.0, 1000.0),
    ("mixed", 6, 0.3, 3, 1200.0, 800.0),  # a non-square workspace: sx == sy still holds
]


@pytest.mark.slow
@pytest.mark.parametrize(("shape", "n", "density", "seed", "width", "height"), CASES,
                         ids=[c[0] for c in CASES])
def test_mujoco_images_perceive_accurately_and_plan(
    shape: str, n: int, density: float, seed: int, width: float, height: float
) -> None:
    true = generate(n, density, shape=shape, seed=seed, width=width, height=height)
    start, goal = topdown_images(true, size=SIZE)
    assert start.shape == goal.shape == (round(SIZE * height / width) if height < width
                                         else SIZE, SIZE, 3)
    w = true.workspace
    got = perceive(start, goal, workspace=(w.xmin, w.ymin, w.xmax, w.ymax))
    assert got.warnings == ()  # none left out, none cut off by the border
    perceived = got.scene

    acc = accuracy(perceived, true)
    assert len(perceived.objects) == n
    assert acc.found == acc.matched == n
    assert acc.kind_right == n
    # Measured (400 px): max 0.05 % of the width (0.2 px), heading max 0.1 degrees, IoU >= 0.99.
    assert max(acc.position_errors) < 0.002 * w.width
    assert max(acc.heading_errors, default=0.0) < 1.0
    assert min(acc.ious) > 0.98

    result = plan(perceived, seed=0, time_limit=None, iterations=5)
    assert result.plan is not None
    assert validate(result.plan).valid
