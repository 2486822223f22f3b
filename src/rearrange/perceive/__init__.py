"""Scenes from top-down camera images (``rearrange perceive``) and images from scenes.

:func:`perceive` finds the objects in a start and a goal image, fits one footprint per object,
measures its pose in both and returns a well-formed scene; :mod:`rearrange.perceive.render` draws
a scene as such a pair of images (test data, benchmarks). See docs/perceive.md.
"""

from rearrange.perceive.core import Frame, Perception, load_image, match, perceive
from rearrange.perceive.render import CONDITIONS, Conditions, render_pair

__all__ = [
    "CONDITIONS",
    "Conditions",
    "Frame",
    "Perception",
    "load_image",
    "match",
    "perceive",
    "render_pair",
]
