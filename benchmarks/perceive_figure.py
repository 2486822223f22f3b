"""The example figure of docs/perceive.md: ``python benchmarks/perceive_figure.py -o FILE.png``.

A generated mixed scene (12 objects, density 0.3, seed 4) drawn as a start/goal image pair under
the ``moderate`` camera, perceived, and the perceived footprints (with their ids) drawn over the
two images: red outlines on the start image, the same ids on the goal image.
"""

from __future__ import annotations

import argparse

import numpy as np


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rearrange.generate import generate
    from rearrange.perceive import perceive, render_pair
    from rearrange.perceive.render import world_outline

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-o", "--output", default="docs/img/perceive-example.png")
    args = ap.parse_args()
    scene = generate(12, 0.3, shape="mixed", seed=4)
    a, b = render_pair(scene, "moderate", seed=4, size=400)
    res = perceive(np.asarray(a), np.asarray(b), workspace=(0, 0, 1000, 1000))
    fig, axes = plt.subplots(1, 2, figsize=(8, 4.15), dpi=100)
    for ax, img, which in zip(axes, (a, b), ("start", "goal"), strict=True):
        ax.imshow(np.asarray(img), extent=(0, 1000, 0, 1000))
        for o in res.scene.objects:
            p = o.start if which == "start" else o.goal
            xy = world_outline(o.shape, p.x, p.y, p.theta)
            ax.fill(xy[:, 0], xy[:, 1], fill=False, ec="red", lw=1.0)
            ax.text(
                p.x,
                p.y,
                str(o.id),
                color="white",
                ha="center",
                va="center",
                fontsize=8,
                weight="bold",
            )
        ax.set_title(f"{which} image, perceived footprints", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    import io

    from PIL import Image

    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    buf.seek(0)
    # A 64-colour palette keeps the figure small for the docs.
    Image.open(buf).convert("RGB").quantize(64).save(args.output, optimize=True)
    print(f"{res.scene.n} objects; warnings: {list(res.warnings)}; written to {args.output}")


if __name__ == "__main__":
    main()
