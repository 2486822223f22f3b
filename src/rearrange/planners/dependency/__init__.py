"""The dependency planner (docs/dependency.md): the planner loop and its parts.

- :mod:`~rearrange.planners.dependency.planner`: the anytime loop and ``Params``;
- :mod:`~rearrange.planners.dependency.instance`: what is derived once, fast placement tests;
- :mod:`~rearrange.planners.dependency.walk`: the construction (buffer walk, beam);
- :mod:`~rearrange.planners.dependency.schedule`: stays and order constraints;
- :mod:`~rearrange.planners.dependency.operators`: the improvement operators;
- :mod:`~rearrange.planners.dependency.search`: the complete fallback search over candidates.
"""

from rearrange.planners.dependency.planner import Params, plan

__all__ = ["Params", "plan"]
