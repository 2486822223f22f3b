"""Viewer benchmark and docs images, run on demand: ``python benchmarks/bench_viewer.py``.

1. Speed of the HTML viewer on 100 objects and 300 actions (a greedy plan on a generated scene,
   then back to the start and to the goals again, every plan validated) in Debian's headless
   chromium: page size, load time, JavaScript time of one step and of a jump, frames per second
   while playing at 16x; and how long GIF and MP4 of the 12-action example plan take to render.
2. With ``--images DIR`` (docs: ``--images docs/img``): ``viewer.png``, a screenshot of the page
   of the paper's Table 4 plan with an object selected, and ``animation-strip.png``, four frames
   of its animation side by side.

Wall-clock and CPU times are both shown: on a shared machine the wall time includes waiting for a
core.
"""

from __future__ import annotations

import argparse
import io
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from rearrange import Plan, api, validate
from rearrange.generate import generate
from rearrange.plans import Action
from rearrange.plotting.animation import Animator, animate
from rearrange.viewer import write_html

ROOT = Path(__file__).resolve().parents[1]
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]


def big_plan() -> Plan:
    """100 objects, 300 actions, valid."""
    scene = generate(100, 0.15, shape="mixed", seed=3)
    p = api.plan(scene, "greedy", 0, time_limit=5.0).plan
    assert p is not None
    back = tuple(Action(object=a.object, pick=a.place, place=a.pick) for a in reversed(p.actions))
    plan = Plan(scene=scene, planner=p.planner, actions=p.actions + back + p.actions)
    assert validate(plan).valid
    return plan


def browser(pw: Any, profile: str) -> Any:
    return pw.chromium.launch_persistent_context(
        profile, executable_path="/usr/bin/chromium", headless=True, args=ARGS,
        viewport={"width": 1280, "height": 720}, device_scale_factor=1)


def measure_page(context: Any, path: Path, n: int) -> dict[str, float]:
    page = context.new_page()
    page.goto(path.as_uri())
    page.wait_for_selector("#viewer[data-ready='true']")
    nav = page.evaluate("() => performance.getEntriesByType('navigation')[0].toJSON()")
    steps = page.evaluate("""(n) => {
      const t0 = performance.now();
      for (let t = 1; t <= n; t++) rearrangeViewer.go(t);
      const t1 = performance.now();
      for (let t = n; t >= 0; t -= 7) rearrangeViewer.go(t);
      return [(t1 - t0) / n, (performance.now() - t1) / Math.ceil(n / 7)]; }""", n)
    fps = page.evaluate("""() => new Promise(done => {
      rearrangeViewer.go(0); document.getElementById('speed').value = '16';
      rearrangeViewer.play();
      let frames = 0; const t0 = performance.now();
      function tick(now) { frames++;
        if (now - t0 < 3000) requestAnimationFrame(tick);
        else { rearrangeViewer.pause(); done(frames * 1000 / (now - t0)); } }
      requestAnimationFrame(tick); })""")
    page.close()
    return {"load_ms": nav["loadEventEnd"], "step_ms": steps[0], "jump_ms": steps[1],
            "fps": fps}


def timed(fn: Any) -> tuple[float, float]:
    w, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w, time.process_time() - c


def images(context: Any, plan: Plan, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        html = Path(tmp) / "plan.html"
        write_html(plan, html)
        page = context.new_page()
        page.goto(html.as_uri())
        page.wait_for_selector("#viewer[data-ready='true']")
        page.evaluate("() => rearrangeViewer.go(4)")
        obj = plan.actions[3].object
        page.click(f"#objects .obj[data-id='{obj}'] path")
        page.hover(f"#objects .obj[data-id='{obj}'] path")
        png = page.screenshot()
        page.close()
    shot = Image.open(io.BytesIO(png)).convert("RGB")
    shot.quantize(colors=128, method=Image.Quantize.MEDIANCUT).save(out / "viewer.png",
                                                                    optimize=True)
    anim = Animator(plan, width=480)
    carry = [k for k, f in enumerate(anim.frames) if f.phase == "carry" and f.fraction == 0.5]
    travel = [k for k, f in enumerate(anim.frames) if f.phase == "travel" and f.fraction > 0.6]
    picks = [0, carry[1], (travel or carry)[len(travel or carry) // 2], len(anim.frames) - 1]
    frames = [anim.render(anim.frames[k]) for k in sorted(set(picks))]
    # Two by two: four frames side by side would be too small to read on a page.
    pad = [np.pad(f, ((0, 6), (0, 6), (0, 0)), constant_values=255) for f in frames]
    strip = np.concatenate([np.concatenate(pad[i:i + 2], axis=1) for i in (0, 2)], axis=0)
    Image.fromarray(strip).quantize(colors=128, method=Image.Quantize.MEDIANCUT).save(
        out / "animation-strip.png", optimize=True)
    for name in ("viewer.png", "animation-strip.png"):
        print(f"{out / name}: {(out / name).stat().st_size / 1000:.0f} kB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--images", type=Path, help="write the docs images into this folder")
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    table4 = Plan.load(ROOT / "tests" / "data" / "paper-table4-plan.json")
    example = api.plan(api.example_scene(), "clear-then-place", 0, time_limit=5.0).plan
    assert example is not None and validate(example).valid
    plan = big_plan()
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as pw:
        path = Path(tmp) / "big.html"
        write_html(plan, path)
        context = browser(pw, str(Path(tmp) / "profile"))
        m = measure_page(context, path, len(plan.actions))
        print(f"| page | {plan.scene.n} objects, {len(plan.actions)} actions |\n|---|---|")
        print(f"| size | {path.stat().st_size / 1000:.0f} kB |")
        print(f"| load | {m['load_ms']:.0f} ms |")
        print(f"| one step (JS) | {m['step_ms']:.2f} ms |")
        print(f"| a jump of 7 steps back (JS) | {m['jump_ms']:.2f} ms |")
        print(f"| playing at 16x | {m['fps']:.0f} frames/s |")
        for suffix in (".gif", ".mp4"):
            w, c = timed(lambda s=suffix: animate(example, Path(tmp) / f"ex{s}"))
            size = (Path(tmp) / f"ex{suffix}").stat().st_size / 1000
            print(f"| {suffix[1:].upper()} of the {len(example.actions)}-action example | "
                  f"{w:.1f} s wall, {c:.1f} s CPU, {size:.0f} kB |")
        if args.images is not None:
            images(context, table4, args.images)
        context.close()


if __name__ == "__main__":
    main()
