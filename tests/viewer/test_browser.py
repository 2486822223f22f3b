"""The HTML viewer in a real browser: Debian's headless Chromium driven by Playwright.

The browser is the system's (``/usr/bin/chromium``, installed by ``.ci/run``), never one that
Playwright downloads. Locally the tests skip when it is absent; on CI (``CI`` set) they fail then.
"""

from __future__ import annotations

import io
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rearrange import Plan, validate
from rearrange.plans import Action
from rearrange.plotting import plan_states
from rearrange.viewer import write_html

ON_CI = bool(os.environ.get("CI"))
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]

if not ON_CI:
    pytest.importorskip("playwright.sync_api")
    if not Path(CHROMIUM).exists():
        pytest.skip("Debian's chromium is not installed", allow_module_level=True)


class Watched:
    """A page of the viewer opened from a file:// URL, every request and console error logged."""

    def __init__(self, context: Any, path: Path):
        self.url = path.resolve().as_uri()
        self.requests: list[str] = []
        self.errors: list[str] = []
        self.page = context.new_page()
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.on("console", lambda m: self.errors.append(m.text)
                     if m.type in ("error", "warning") else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        # Anything that is not the page itself or inline data is refused (and recorded above).
        self.page.route("**/*", lambda route: route.continue_()
                        if self._allowed(route.request.url) else route.abort())
        self.page.goto(self.url)
        self.page.wait_for_selector("#viewer[data-ready='true']")

    def _allowed(self, url: str) -> bool:
        return url == self.url or url.startswith("data:")

    def offline(self) -> None:
        """No request left the page and nothing went wrong in it."""
        assert self.requests, "the page itself was not requested"
        assert all(self._allowed(u) for u in self.requests), self.requests
        assert not self.errors, self.errors

    def step(self) -> int:
        return int(self.page.get_attribute("#viewer", "data-step") or -1)

    def current_row(self) -> int:
        rows = self.page.locator("#steps tbody tr.current")
        assert rows.count() == 1
        return int(rows.first.get_attribute("data-step") or -1)

    def drawn(self) -> dict[str, tuple[float, float, float]]:
        """Object id -> drawn pose, read from the DOM's data attributes."""
        rows = self.page.eval_on_selector_all(
            "#objects .obj", "els => els.map(e => [e.dataset.id, e.dataset.x, e.dataset.y, "
            "e.dataset.theta])")
        return {str(d[0]): (float(d[1]), float(d[2]), float(d[3])) for d in rows}

    def screen_centres(self) -> dict[str, tuple[float, float, float, float]]:
        """Object id -> (bbox centre on screen, pose mapped to screen by the SVG's own CTM)."""
        got = self.page.evaluate("""() => {
          const svg = document.getElementById('stage'), m = svg.getScreenCTM(), out = {};
          for (const g of document.querySelectorAll('#objects .obj')) {
            const r = g.querySelector('path').getBoundingClientRect();
            const p = new DOMPoint(+g.dataset.x, -g.dataset.y).matrixTransform(m);
            out[g.dataset.id] = [r.x + r.width / 2, r.y + r.height / 2, p.x, p.y];
          }
          return out; }""")
        return {k: tuple(v) for k, v in got.items()}

    def stage_png(self) -> np.ndarray:
        from PIL import Image

        png = self.page.locator("#stage").screenshot()
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)

    def box(self, selector: str) -> tuple[float, float, float, float]:
        """Bounding box of ``selector`` in stage-screenshot pixels (x0, y0, x1, y1)."""
        b = self.page.locator(selector).bounding_box()
        s = self.page.locator("#stage").bounding_box()
        assert b is not None and s is not None
        return (b["x"] - s["x"], b["y"] - s["y"], b["x"] - s["x"] + b["width"],
                b["y"] - s["y"] + b["height"])


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as profile, sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, headless=True, args=ARGS,
            viewport={"width": 1280, "height": 800}, device_scale_factor=1)
        try:
            yield context
        finally:
            context.close()


def _state(plan: Plan, t: int) -> dict[str, tuple[float, float, float]]:
    states, failures = plan_states(plan)
    assert not any(failures)
    return {str(o.id): tuple(states[t][k]) for k, o in enumerate(plan.scene.objects)}


def _close(a: dict[str, tuple[float, ...]], b: dict[str, tuple[float, ...]], tol: float) -> bool:
    """Same ids, same positions within ``tol``, same headings within 0.01 degrees."""
    return a.keys() == b.keys() and all(
        np.allclose(a[k][:2], b[k][:2], atol=tol)
        and abs((a[k][2] - b[k][2] + 180) % 360 - 180) < 0.01 for k in a)


@pytest.fixture
def page(browser: Any, table4: Plan, tmp_path: Path) -> Watched:
    assert validate(table4).valid
    path = tmp_path / "plan.html"
    write_html(table4, path)
    return Watched(browser, path)


def test_play_pause_and_step(page: Watched, table4: Plan) -> None:
    n = len(table4.actions)
    assert page.page.get_attribute("#viewer", "data-steps") == str(n)
    assert page.step() == 0 and page.current_row() == 0
    assert _close(page.drawn(), _state(table4, 0), 0.01)
    page.page.select_option("#speed", "2")
    page.page.click("#play")
    assert page.page.get_attribute("#viewer", "data-playing") == "true"
    # Pause from inside the page as soon as step 2 is reached (a click from the test after the
    # wait could come after the last step on a loaded machine, and start playing again): the
    # action in progress is finished at once.
    page.page.wait_for_function("""() => {
      if (+document.getElementById('viewer').dataset.step < 2) return false;
      document.getElementById('play').click(); return true; }""")
    assert page.page.get_attribute("#viewer", "data-playing") == "false"
    t = page.step()
    assert 2 <= t <= n
    assert page.current_row() == t
    assert page.page.inner_text("#step-counter") == str(t)
    assert _close(page.drawn(), _state(table4, t), 0.01)
    page.page.click("#first")
    for t in range(1, 4):
        page.page.click("#next")
        assert page.step() == t and page.current_row() == t
        assert _close(page.drawn(), _state(table4, t), 0.01)
    page.page.click("#prev")
    assert page.step() == 2 and page.current_row() == 2
    assert _close(page.drawn(), _state(table4, 2), 0.01)
    # The drawing agrees with the data attributes: each footprint's box centre (rectangles) is
    # where the SVG's own transform puts the pose.
    for bx, by, px, py in page.screen_centres().values():
        assert abs(bx - px) < 1.5 and abs(by - py) < 1.5
    # The running path length at the end is the contract's path_length.
    page.page.click("#last")
    from rearrange.metrics import plan_metrics

    shown = float(page.page.inner_text("#path-length").split()[0])
    assert shown == pytest.approx(plan_metrics(table4).path_length, abs=0.1)
    page.offline()


def test_slider_keys_and_table(page: Watched, table4: Plan) -> None:
    n = len(table4.actions)
    page.page.eval_on_selector("#slider", "(s, v) => { s.value = v; "
                               "s.dispatchEvent(new Event('input')); }", str(n - 1))
    assert page.step() == n - 1 and page.current_row() == n - 1
    page.page.keyboard.press("ArrowLeft")
    assert page.step() == n - 2
    page.page.keyboard.press("Home")
    assert page.step() == 0
    page.page.click("#steps tbody tr[data-step='3']")
    assert page.step() == 3 and page.current_row() == 3
    assert page.page.input_value("#slider") == "3"
    # The row names the action's object and where it goes.
    a = table4.actions[2]
    cells = page.page.locator("#steps tbody tr[data-step='3'] td").all_inner_texts()
    assert cells[1] == str(a.object) and cells[2] == table4.targets()[2]
    page.offline()


def test_hover_and_click_show_object(page: Watched, table4: Plan) -> None:
    obj = table4.scene.objects[0]
    sel = f"#objects .obj[data-id='{obj.id}'] path"
    page.page.hover(sel)
    info = page.page.locator("#info")
    assert info.get_attribute("data-object") == str(obj.id)
    text = info.inner_text()
    assert f"object {obj.id}" in text
    assert f"{obj.start.x:g}" in text and f"{obj.goal.x:g}" in text
    steps = [k for k, a in enumerate(table4.actions, start=1) if a.object == obj.id]
    assert steps and all(f"{s} \u2192" in text for s in steps)
    assert page.page.is_visible("#tooltip")
    page.page.click(sel)
    assert page.page.get_attribute("#viewer", "data-selected") == str(obj.id)
    # Pinned: hovering another object leaves the info on the selected one.
    other = table4.scene.objects[1]
    page.page.hover(f"#objects .obj[data-id='{other.id}'] path")
    assert info.get_attribute("data-object") == str(obj.id)
    assert page.page.locator("#steps tr.of-selected").count() == len(steps)
    page.offline()


def _to_px(w: Watched, pts: np.ndarray) -> list[tuple[float, float]]:
    """Scene points to stage-screenshot pixels, through the SVG's own transform."""
    m = w.page.evaluate("""() => {
      const svg = document.getElementById('stage'), c = svg.getScreenCTM(),
            r = svg.getBoundingClientRect();
      return [c.a, c.b, c.c, c.d, c.e - r.x, c.f - r.y]; }""")
    a, b, c, d, e, f = m
    return [(a * x + c * -y + e, b * x + d * -y + f) for x, y in pts]


def _mask(shape: tuple[int, ...], polygons: list[list[tuple[float, float]]],
          width: int = 0) -> np.ndarray:
    """Pixels inside the polygons (or, with ``width``, along them as lines) of an image."""
    from PIL import Image, ImageDraw

    img = Image.new("1", (shape[1], shape[0]), 0)
    draw = ImageDraw.Draw(img)
    for p in polygons:
        if width:
            draw.line(p, fill=1, width=width)
        else:
            draw.polygon(p, fill=1)
    return np.asarray(img, dtype=bool)


def test_screenshots_differ_where_the_object_moved(page: Watched, table4: Plan,
                                                   tmp_path: Path) -> None:
    from PIL import Image
    from scipy import ndimage

    a = table4.actions[0]
    k = table4.scene.index[a.object]
    body = table4.scene.bodies[k]
    page.page.evaluate("() => rearrangeViewer.go(0)")
    before = page.stage_png()
    page.page.click("#next")
    after = page.stage_png()
    Image.fromarray(before.astype(np.uint8)).save(tmp_path / "step0.png")
    Image.fromarray(after.astype(np.uint8)).save(tmp_path / "step1.png")
    assert before.shape == after.shape
    diff = np.abs(before - after).sum(axis=2) > 30
    at_pick = _mask(diff.shape, [_to_px(page, body.outline(*a.pick.as_tuple()))])
    at_place = _mask(diff.shape, [_to_px(page, body.outline(*a.place.as_tuple()))])
    # Where the object was and where it is now: (nearly) every pixel changed ...
    for where in (at_pick, at_place):
        inner = ndimage.binary_erosion(where, iterations=3)
        assert inner.sum() > 100
        assert diff[inner].mean() > 0.8
    # ... and nothing changed anywhere else but along the move (its arrow and trail).
    move = _mask(diff.shape, [_to_px(page, np.array([[a.pick.x, a.pick.y],
                                                     [a.place.x, a.place.y]]))], width=24)
    region = ndimage.binary_dilation(at_pick | at_place, iterations=4) | move
    assert diff[~region].sum() == 0
    page.offline()


def test_scene_page_has_no_steps(browser: Any, example: Any, tmp_path: Path) -> None:
    path = tmp_path / "scene.html"
    write_html(example, path)
    w = Watched(browser, path)
    assert w.step() == 0 and w.page.get_attribute("#viewer", "data-steps") == "0"
    w.page.click("#play")
    w.page.click("#next")
    assert w.step() == 0
    assert _close(w.drawn(), {str(o.id): (o.start.x, o.start.y, o.start.theta)
                              for o in example.objects}, 0.01)
    w.offline()


def test_large_plan_stays_fast(browser: Any, tmp_path: Path) -> None:
    """100 objects, 300 actions: a greedy plan, back to the start and to the goals again."""
    from rearrange import api
    from rearrange.generate import generate

    scene = generate(100, 0.15, shape="mixed", seed=3)
    result = api.plan(scene, "greedy", 0, time_limit=None)
    assert result.plan is not None
    p = result.plan
    back = tuple(Action(object=a.object, pick=a.place, place=a.pick) for a in reversed(p.actions))
    plan = Plan(scene=scene, planner=p.planner, actions=p.actions + back + p.actions)
    assert validate(plan).valid
    assert len(plan.actions) >= 300
    path = tmp_path / "big.html"
    write_html(plan, path)
    assert path.stat().st_size < 1_500_000
    w = Watched(browser, path)
    n = len(plan.actions)
    # Work, not time (CI machines are shared; benchmarks/bench_viewer.py measures the times and
    # docs/viewer.md holds them): a step may change only what differs from the step before, so
    # the DOM mutations of one step stay a small constant while the page holds thousands of nodes.
    work = w.page.evaluate("""(n) => {
      const obs = new MutationObserver(() => {});
      obs.observe(document.body, {subtree: true, attributes: true, childList: true,
                                  characterData: true});
      rearrangeViewer.go(0); obs.takeRecords();
      const steps = [], jumps = [];
      for (let t = 1; t <= n; t++) { rearrangeViewer.go(t); steps.push(obs.takeRecords().length); }
      for (let t = n - 7; t >= 0; t -= 7) {
        rearrangeViewer.go(t); jumps.push(obs.takeRecords().length); }
      obs.disconnect();
      return {step: Math.max(...steps), jump: Math.max(...jumps),
              nodes: document.body.getElementsByTagName('*').length};
    }""", n)
    print(f"\n100 objects, {n} actions: {work['nodes']} nodes; at most {work['step']} DOM "
          f"mutations per step, {work['jump']} per jump of 7 steps")
    assert work["nodes"] > 2000
    assert work["step"] <= 50 and work["jump"] <= 7 * 50
    assert _close(w.drawn(), _state(plan, w.step()), 0.05)
    w.page.evaluate("""() => { document.getElementById('speed').value = '16';
                               rearrangeViewer.play(); }""")
    w.page.wait_for_function("() => +document.getElementById('viewer').dataset.step >= 2")
    w.page.evaluate("() => rearrangeViewer.pause()")
    assert w.step() >= 2
    assert _close(w.drawn(), _state(plan, w.step()), 0.05)
    w.offline()
