"""Plot smoke tests: PNGs are written, inputs are untouched, the figures show what the plan says."""

from __future__ import annotations

import io
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.image import AxesImage
from matplotlib.patches import FancyArrowPatch
from matplotlib.patches import Rectangle as RectPatch
from PIL import Image

from conftest import rect, scene_of
from rearrange import Action, Plan, Scene, plan_metrics, validate
from rearrange.planners.common import build_plan
from rearrange.plotting import (
    bars,
    boxplots,
    convergence,
    draw_plan,
    draw_plan_steps,
    draw_scene,
    heatmap,
    object_colors,
    plan_states,
    png_bytes,
    render,
    save,
    solution_traces,
)
from rearrange.plotting.scene import BUFFER_MOVE, GOAL_MOVE

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def assert_png(path: Path, min_bytes: int = 5_000) -> tuple[int, int]:
    """The file is a decodable PNG of nontrivial size and not one flat colour; returns its size."""
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    assert len(data) > min_bytes
    with Image.open(io.BytesIO(data)) as im:
        im.load()
        lo, hi = im.convert("L").getextrema()
        assert hi - lo > 100, "image is (nearly) blank"
        return im.size


def arrows(ax: Axes) -> list[FancyArrowPatch]:
    return [p for p in ax.patches if isinstance(p, FancyArrowPatch)]


def collection(ax: Axes, gid: str) -> PolyCollection:
    found = [c for c in ax.collections if c.get_gid() == gid]
    assert len(found) == 1, f"{len(found)} collections with gid {gid!r}"
    c = found[0]
    assert isinstance(c, PolyCollection)
    return c


def verts(c: PolyCollection) -> list[np.ndarray]:
    """Outline vertices per polygon (the closing vertex dropped)."""
    return [p.vertices[: len(p.vertices) - 1] for p in c.get_paths()]


def scattered_plan(n: int = 50, seed: int = 0) -> Plan:
    """A valid plan for ``n`` mixed shapes scattered on the left, with goals on a grid on the
    right; every third object goes through a buffer column first (so both kinds of move occur)."""
    rng = np.random.default_rng(seed)
    shapes = [{"type": "rectangle", "width": 8, "height": 5}, {"type": "circle", "radius": 3.5},
              {"type": "polygon", "points": [[-2, -3], [5, -3], [-2, 4]]},
              {"type": "ellipse", "width": 9, "height": 5}]
    starts: list[np.ndarray] = []
    while len(starts) < n:
        p = rng.uniform([8, 8], [92, 142])
        if all(np.hypot(*(p - q)) > 11 for q in starts):
            starts.append(p)
    grid = [(118 + 11 * (k % 8), 10 + 11 * (k // 8)) for k in range(n)]
    order = rng.permutation(n)
    objs = [{"id": k + 1, "shape": shapes[k % 4],
             "start": {"x": float(starts[k][0]), "y": float(starts[k][1]),
                       "theta": float(rng.uniform(-90, 90))},
             "goal": {"x": float(grid[order[k]][0]), "y": float(grid[order[k]][1])}}
            for k in range(n)]
    scene = Scene.from_dict({"name": f"scatter{n}", "home": {"x": 0, "y": 0}, "objects": objs,
                             "workspace": {"xmin": 0, "ymin": 0, "xmax": 220, "ymax": 150}})
    moves: list[tuple[int, tuple[float, ...]]] = []
    for k in range(n):
        if k % 3 == 0:
            moves.append((k, (104.0, 5.0 + 8.5 * (k // 3), 90.0)))
        moves.append((k, tuple(scene.goals[k])))
    return build_plan(scene, moves, "synthetic")


# ---- scenes and plans -------------------------------------------------------------------------

def test_render_scene_and_plan_write_pngs(example: Scene, table4: Plan, tmp_path: Path) -> None:
    assert validate(table4).valid
    render(example, tmp_path / "scene.png")
    render(table4, tmp_path / "out" / "plan.png")
    w, h = assert_png(tmp_path / "scene.png")
    assert w > 600 and h > 600
    assert_png(tmp_path / "out" / "plan.png", min_bytes=20_000)
    # Atomic writes leave no temporary files behind.
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == ["plan.png", "scene.png"]


def test_render_rejects_other_objects(tmp_path: Path) -> None:
    with pytest.raises(TypeError, match="Scene or a Plan"):
        render({"objects": []}, tmp_path / "x.png")  # type: ignore[arg-type]
    assert not list(tmp_path.iterdir())


def test_table4_plan_has_one_arrow_per_action(table4: Plan) -> None:
    ax = draw_plan(table4)
    arr = arrows(ax)
    assert len(arr) == len(table4.actions) == 12
    assert [a.get_gid() for a in arr] == [f"action-{k}" for k in range(1, 13)]
    m = plan_metrics(table4)
    colours = [a.get_edgecolor()[:3] for a in arr]
    red = [c for c in colours if np.allclose(c, _rgb(BUFFER_MOVE))]
    black = [c for c in colours if np.allclose(c, _rgb(GOAL_MOVE))]
    assert len(red) == m.buffer_moves == 5
    assert len(black) == m.actions - m.buffer_moves
    # One dotted footprint per buffer move, at the buffer pose.
    buf = verts(collection(ax, "buffers"))
    assert len(buf) == 5
    first = table4.actions[0]  # object 6 to a buffer
    k = table4.scene.index[first.object]
    want = table4.scene.bodies[k].outline(first.place.x, first.place.y, first.place.theta)
    assert np.allclose(buf[0], want)
    # Step numbers 1..12 are written once each.
    numbers = sorted(int(t.get_text()) for t in ax.texts if t.get_bbox_patch() is not None)
    assert numbers == list(range(1, 13))


def _rgb(color: str) -> tuple[float, float, float]:
    return to_rgb(color)


def test_transit_lines_follow_the_empty_tool_path(table4: Plan, trivial: Scene) -> None:
    # Without home: one empty leg between consecutive actions.
    ax = draw_plan(table4)
    legs = [ln for ln in ax.lines if ln.get_gid() == "transit"]
    assert len(legs) == len(table4.actions) - 1
    a, b = table4.actions[0], table4.actions[1]
    assert np.allclose(legs[0].get_xydata(), [[a.place.x, a.place.y], [b.pick.x, b.pick.y]])
    assert not [ln for ln in draw_plan(table4, transit=False).lines if ln.get_gid() == "transit"]
    # With a home outside the workspace: legs from and back to it, and the view includes it.
    scene = trivial.replace(home={"x": -20.0, "y": -10.0})
    plan = build_plan(scene, [(0, tuple(scene.goals[0])), (1, tuple(scene.goals[1]))], "test")
    assert validate(plan).valid
    ax = draw_plan(plan)
    legs = [ln for ln in ax.lines if ln.get_gid() == "transit"]
    assert len(legs) == 3
    assert np.allclose(legs[0].get_xydata()[0], [-20, -10])
    assert np.allclose(legs[-1].get_xydata()[-1], [-20, -10])
    assert ax.get_xlim()[0] < -20 and ax.get_ylim()[0] < -10
    assert [ln for ln in ax.lines if ln.get_gid() == "home"]


def test_drawing_does_not_mutate_inputs(table4: Plan, tmp_path: Path) -> None:
    before = table4.model_dump()
    scene = table4.scene
    arrays = {name: getattr(scene, name).copy() for name in ("starts", "goals", "misplaced")}
    draw_scene(scene)
    draw_plan(table4)
    draw_plan_steps(table4)
    render(table4, tmp_path / "p.png")
    assert table4.model_dump() == before
    for name, arr in arrays.items():
        assert np.array_equal(getattr(scene, name), arr), name


def test_colours_are_one_per_object_and_shared(example: Scene, table4: Plan) -> None:
    colours = np.array(object_colors(example))[:, :3]
    assert len({tuple(c) for c in colours}) == example.n
    scene_faces = collection(draw_scene(example), "starts").get_facecolor()[:, :3]
    plan_faces = collection(draw_plan(table4), "starts").get_facecolor()[:, :3]
    steps = draw_plan_steps(table4)
    step0 = collection(steps.axes[0], "objects").get_facecolor()[:, :3]
    for faces in (scene_faces, plan_faces, step0):
        assert np.allclose(faces, colours)
    # Goal outlines are in the same hue (a darker shade) as the start fill.
    goal_edges = collection(draw_scene(example), "goals").get_edgecolor()[:, :3]
    moved = np.flatnonzero(example.misplaced)
    assert np.allclose(goal_edges, 0.7 * colours[moved])


@pytest.mark.parametrize("n", [7, 15, 20, 50, 120])
def test_object_colours_are_distinct(n: int) -> None:
    scene = scene_of([rect(k, 2, 2, (3 + 4 * (k % 20), 3 + 4 * (k // 20)),
                           (3 + 4 * (k % 20), 3 + 4 * (k // 20))) for k in range(n)])
    c = np.array(object_colors(scene))[:, :3]
    assert len(c) == n
    d = np.linalg.norm(c[:, None] - c[None, :], axis=2) + 10 * np.eye(n)
    assert d.min() > 0.02
    # Neighbouring ids (the ones drawn next to each other in most scenes) are clearly apart.
    assert np.linalg.norm(np.diff(c, axis=0), axis=1).min() > 0.15


def test_scene_footprints_and_labels(example: Scene) -> None:
    ax = draw_scene(example)
    starts = verts(collection(ax, "starts"))
    for k, body in enumerate(example.bodies):
        assert np.allclose(starts[k], body.outline(*example.starts[k]))
    goals = collection(ax, "goals")
    assert len(goals.get_paths()) == int(example.misplaced.sum())
    assert all(ls[1] is not None for ls in goals.get_linestyle())  # dashed
    ids = [t.get_text() for t in ax.texts]
    for o in example.objects:
        assert ids.count(str(o.id)) == 2  # at the start and at the goal
    border = [p for p in ax.patches if isinstance(p, RectPatch) and not p.get_fill()]
    w = example.workspace
    assert any(np.isclose(p.get_width(), w.width) and np.isclose(p.get_height(), w.height)
               for p in border)
    ax = draw_scene(example, show_goals=False, labels=False)
    assert not ax.texts
    assert not [c for c in ax.collections if c.get_gid() == "goals"]


def test_draw_on_given_axes(example: Scene, table4: Plan) -> None:
    fig = Figure(figsize=(10, 5))
    left, right = fig.subplots(1, 2)
    assert draw_scene(example, ax=left) is left
    assert draw_plan(table4, ax=right) is right
    assert len(arrows(right)) == 12 and not arrows(left)
    assert png_bytes(left)[:8] == PNG_MAGIC


def test_obstacles_and_polygon_labels_at_centroid() -> None:
    tri = {"type": "polygon", "points": [[0, 0], [12, 0], [0, 12]]}  # origin at a corner
    scene = Scene.from_dict({
        "workspace": {"xmin": 0, "ymin": 0, "xmax": 100, "ymax": 60},
        "obstacles": [{"shape": {"type": "rectangle", "width": 10, "height": 40},
                       "pose": {"x": 50, "y": 30}}],
        "objects": [{"id": "t", "shape": tri, "start": {"x": 10, "y": 10},
                     "goal": {"x": 70, "y": 10, "theta": 90}}]})
    ax = draw_scene(scene)
    obs = collection(ax, "obstacles")
    assert obs.get_hatch() == "///"
    label = next(t for t in ax.texts if t.get_fontweight() == "bold")
    assert np.allclose(label.get_position(), (14, 14))  # the triangle's centroid, not its corner


def test_empty_and_in_place_plans(done: Scene, tmp_path: Path) -> None:
    empty = Plan(scene=done)
    assert validate(empty).valid
    ax = draw_plan(empty)
    assert not arrows(ax)
    assert ax.get_title() == "plan: 0 actions, 0 to buffers, path 0.0"
    assert len(draw_plan_steps(empty).axes) == 1
    # A pure rotation: pick and place at the same position (a zero-length arrow).
    scene = scene_of([rect(1, 10, 10, (50, 50, 0), (50, 50, 45))])
    plan = build_plan(scene, [(0, tuple(scene.goals[0]))], "test")
    assert validate(plan).valid
    assert draw_plan(plan).get_title() == "plan (test): 1 action, 0 to buffers, path 0.0"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        save(draw_plan(plan), tmp_path / "rot.png")
        save(draw_plan_steps(plan), tmp_path / "rot-steps.png")
    assert_png(tmp_path / "rot.png")


def test_same_plan_same_png(trivial: Scene) -> None:
    plan = build_plan(trivial, [(0, (50.0, 50.0, 30.0)), (1, tuple(trivial.goals[1])),
                                (0, tuple(trivial.goals[0]))], "test")
    assert validate(plan).valid
    assert png_bytes(draw_plan(plan), dpi=60) == png_bytes(draw_plan(plan), dpi=60)


# ---- step figures -----------------------------------------------------------------------------

def test_plan_steps_panels_and_highlight(table4: Plan, tmp_path: Path) -> None:
    fig = draw_plan_steps(table4, ncols=4)
    panels = fig.axes
    assert len(panels) == len(table4.actions) + 1
    assert panels[0].get_title() == "start"
    scene = table4.scene
    targets = table4.targets()
    for t, (ax, a) in enumerate(zip(panels[1:], table4.actions, strict=True), start=1):
        assert ax.get_title().startswith(f"{t}: {a.object} \u2192 {targets[t - 1]}")
        k = scene.index[a.object]
        (moved,) = verts(collection(ax, "moved"))
        assert np.allclose(moved, scene.bodies[k].outline(a.place.x, a.place.y, a.place.theta))
        (ghost,) = verts(collection(ax, "ghost"))
        assert np.allclose(ghost, scene.bodies[k].outline(a.pick.x, a.pick.y, a.pick.theta))
        assert len(collection(ax, "objects").get_paths()) == scene.n - 1
        assert [p.get_gid() for p in arrows(ax)] == [f"action-{t}"]
    save(fig, tmp_path / "steps.png")
    assert_png(tmp_path / "steps.png", min_bytes=50_000)
    assert len(draw_plan_steps(table4, ncols=5).axes) == 13
    with pytest.raises(ValueError):
        draw_plan_steps(table4, ncols=0)


def test_plan_states_follow_the_simulator(table4: Plan, swap_pair: Scene) -> None:
    states, failures = plan_states(table4)
    assert len(states) == 13 and failures == [None] * 12
    assert np.allclose(states[0], table4.scene.starts)
    assert np.allclose(states[-1], table4.scene.goals)
    # An invalid plan is still drawn, and the reason is the validator's.
    a = swap_pair.objects[0]
    bad = Plan(scene=swap_pair, actions=(Action(object=a.id, pick=a.start, place=a.goal),))
    check = validate(bad)
    assert check.failure is not None and check.step == 1
    _, failures = plan_states(bad)
    assert failures == [check.failure.reason]
    fig = draw_plan_steps(bad)
    assert "invalid" in fig.axes[1].get_title()


# ---- many objects -----------------------------------------------------------------------------

def test_fifty_objects_stay_legible(tmp_path: Path) -> None:
    plan = scattered_plan(50)
    assert validate(plan).valid
    m = plan_metrics(plan)
    assert m.buffer_moves == 17 and m.actions == 67
    ax = draw_plan(plan)
    assert len(arrows(ax)) == 67
    sizes = [t.get_fontsize() for t in ax.texts]
    assert min(sizes) >= 4.0
    # Every label is inside the view (nothing is written off the axes).
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    for t in ax.texts:
        x, y = t.get_position()
        assert x0 <= x <= x1 and y0 <= y <= y1
    save(ax, tmp_path / "big.png")
    width, _ = assert_png(tmp_path / "big.png", min_bytes=100_000)
    assert width >= 1500


# ---- charts -----------------------------------------------------------------------------------

def test_convergence_and_traces(tmp_path: Path) -> None:
    curves = {"P(m)=0.1": [3000.0, 2800.0, 2700.0, 2650.0], "P(m)=0.9": np.array([3000.0, 2600.0])}
    kept = {k: np.array(v, copy=True) for k, v in curves.items()}
    ax = convergence(curves, ylabel="best path")
    assert [ln.get_label() for ln in ax.lines] == list(curves)
    assert np.array_equal(ax.lines[0].get_xdata(), [1, 2, 3, 4])
    assert np.array_equal(ax.lines[1].get_ydata(), [3000.0, 2600.0])
    assert ax.get_ylabel() == "best path"
    save(ax, tmp_path / "conv.png")
    assert_png(tmp_path / "conv.png")
    for k, v in curves.items():
        assert np.array_equal(v, kept[k])
    many = {f"run {i}": [float(30 - i - j) for j in range(5)] for i in range(20)}
    ax = convergence(many)
    assert len(ax.lines) == 20 and ax.get_legend() is not None

    phi = {"A1": [3500.0, 2000.0, 0.0], "A2": [3500.0, 2500.0, 1200.0, 0.0], "A3": []}
    ax = solution_traces(phi)
    lines = [ln for ln in ax.lines if ln.get_label() in phi]
    assert [ln.get_label() for ln in lines] == ["A1", "A2"]
    ends = [ln for ln in ax.lines if ln.get_label() not in phi]
    assert [tuple(e.get_xydata()[0]) for e in ends] == [(3.0, 0.0), (4.0, 0.0)]
    save(ax, tmp_path / "traces.png")
    assert_png(tmp_path / "traces.png")


def test_heatmap(tmp_path: Path) -> None:
    values = np.arange(12, dtype=float).reshape(3, 4)
    values[1, 2] = np.nan
    kept = values.copy()
    ax = heatmap(values, [0.0, 0.1, 0.2, 0.3], ["a", "b", "c"], xlabel="P(c)", ylabel="P(m)")
    (im,) = [a for a in ax.get_children() if isinstance(a, AxesImage)]
    assert im.get_array().shape == (3, 4)
    assert im.origin == "lower"
    cells = [t.get_text() for t in ax.texts]
    assert len(cells) == 11 and "6" not in cells and "11" in cells
    assert [t.get_text() for t in ax.get_xticklabels()] == ["0", "0.1", "0.2", "0.3"]
    assert np.array_equal(values, kept, equal_nan=True)
    save(ax, tmp_path / "heat.png")
    assert_png(tmp_path / "heat.png")
    assert not heatmap(values, list("wxyz"), list("abc"), annotate=False).texts
    with pytest.raises(ValueError, match="labels"):
        heatmap(values, ["a"], ["b"])
    with pytest.raises(ValueError, match="2-D"):
        heatmap([1.0, 2.0], ["a", "b"], ["c"])


def test_boxplots_and_bars(tmp_path: Path) -> None:
    groups = {"constructive": [3100.0, 2900.0, 3300.0, 2800.0], "ga": [2500.0, 2480.0, 2510.0],
              "failed": [float("nan")]}
    kept = {k: list(v) for k, v in groups.items()}
    ax = boxplots(groups, ylabel="path")
    assert [t.get_text() for t in ax.get_xticklabels()] == list(groups)
    medians = [ln for ln in ax.lines if ln.get_gid() == "median"]
    assert sorted(float(ln.get_ydata()[0]) for ln in medians) == [2500.0, 3000.0]
    dots = [c for c in ax.collections if len(c.get_offsets())]
    assert sorted(len(c.get_offsets()) for c in dots) == [3, 4]
    assert groups["constructive"] == kept["constructive"]
    save(ax, tmp_path / "box.png")
    assert_png(tmp_path / "box.png")

    values = {"A1": 2500.0, "A2": 2300.0, "A3": float("inf"), "A4": 2700.0}
    ax = bars(values)
    rects = [p for p in ax.patches if isinstance(p, RectPatch)]
    assert [r.get_height() for r in rects] == [2500.0, 2300.0, 2700.0]
    darkest = min(rects, key=lambda r: sum(r.get_facecolor()[:3]))
    assert darkest.get_height() == 2300.0
    assert [t.get_text() for t in ax.texts] == ["2500", "2300", "n/a", "2700"]
    save(ax, tmp_path / "bars.png")
    assert_png(tmp_path / "bars.png", min_bytes=3_000)


def test_plotting_never_uses_pyplot_and_core_never_imports_matplotlib() -> None:
    code = (
        "import sys\n"
        "import rearrange\n"
        "from rearrange.api import example_scene\n"
        "assert 'matplotlib' not in sys.modules, 'the core imports matplotlib'\n"
        "import rearrange.plotting as p\n"
        "p.png_bytes(p.draw_scene(example_scene()))\n"
        "p.png_bytes(p.convergence({'a': [2.0, 1.0]}))\n"
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot was imported'\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
