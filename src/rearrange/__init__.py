"""rearrange: plan collision-free pick-and-place rearrangements on a work plane.

>>> from rearrange import Scene, plan, validate
>>> scene = Scene.load(example_path())
>>> result = plan(scene, planner="greedy", seed=0)
>>> validate(result.plan).valid
True
"""

from __future__ import annotations

from rearrange.api import plan
from rearrange.bounds import action_bound, lower_bounds
from rearrange.errors import InputError
from rearrange.examples import example_path, example_scene
from rearrange.geometry import Circle, Ellipse, Polygon, Pose, Rectangle
from rearrange.metrics import PlanMetrics, direct_path, plan_metrics
from rearrange.plans import Action, Plan
from rearrange.result import Result, Status
from rearrange.scene import Obstacle, Scene, SceneObject, Workspace
from rearrange.simulate import Reason
from rearrange.validation import Validation, validate

__version__ = "0.1.0"

__all__ = [
    "Action",
    "Circle",
    "Ellipse",
    "InputError",
    "Obstacle",
    "Plan",
    "PlanMetrics",
    "Polygon",
    "Pose",
    "Reason",
    "Rectangle",
    "Result",
    "Scene",
    "SceneObject",
    "Status",
    "Validation",
    "Workspace",
    "__version__",
    "action_bound",
    "direct_path",
    "example_path",
    "example_scene",
    "lower_bounds",
    "plan",
    "plan_metrics",
    "validate",
]
