"""Re-record the regression plans: ``python -m tests.regression.record [GROUP ...]``.

GROUP is ``polygonal`` or ``round`` (default: both). Scenes are regenerated and stored with the
plans, so a change of the generator shows up in the test as a scene difference, apart from
planner changes.
"""

from __future__ import annotations

import json
import sys

from .cases import GROUPS, build_scenes, data_path, group_of, planner_names, run


def record(groups: list[str]) -> None:
    """Plan every fixed scene of ``groups`` with every planner and write the data files."""
    scenes = build_scenes()
    for group in groups:
        chosen = {name: s for name, s in scenes.items() if group_of(s) == group}
        data = {
            "scenes": {name: s.to_dict() for name, s in chosen.items()},
            "runs": {name: {p: run(s, p) for p in planner_names()} for name, s in chosen.items()},
        }
        path = data_path(group)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
        print(f"{path}: {len(chosen)} scenes x {len(planner_names())} planners")


def main(argv: list[str]) -> int:
    """Command line: the groups to record."""
    groups = argv or list(GROUPS)
    unknown = [g for g in groups if g not in GROUPS]
    if unknown:
        print(f"unknown group(s) {', '.join(unknown)} (known: {', '.join(GROUPS)})",
              file=sys.stderr)
        return 2
    record(groups)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
