"""The ``exact`` planner: optimal for small scenes over a stated candidate set (docs/exact.md).

- ``planner``: ``plan`` and ``Params``; the ``dependency`` planner's plan as a seed;
- ``candidates``: the candidate poses and their pairwise conflicts;
- ``tables``: lookups derived once from them; the action bound (``|M| + |MFVS|``);
- ``bounds``: the path bounds of a state (approach sums, an assignment relaxation);
- ``search``: dive, complete probe, iterative deepening with branch and bound.
"""

from rearrange.planners.exact.candidates import CandidateSet, candidate_set, conflict_pairs
from rearrange.planners.exact.planner import MAX_OBJECTS, NAME, Params, plan
from rearrange.planners.exact.tables import mfvs_size

__all__ = ["MAX_OBJECTS", "NAME", "CandidateSet", "Params", "candidate_set", "conflict_pairs",
           "mfvs_size", "plan"]
