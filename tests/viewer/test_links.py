"""`rearrange bench` and `rearrange experiment` link viewer pages of their best and worst run."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from rearrange import Plan, validate
from rearrange.experiments import paper
from rearrange.experiments.bench import run_bench
from rearrange.experiments.runner import RESULTS, read_records
from rearrange.viewer import BEST_PAGE, WORST_PAGE, best_and_worst


def _page_plan(path: Path) -> dict[str, Any]:
    text = path.read_text(encoding="utf-8")
    m = re.search(r'<script type="application/json" id="plan-data">(.*?)</script>', text, re.S)
    assert m is not None
    return json.loads(m.group(1))


def _record(key: str, ar: float | None, pr: float | None, solved: bool = True) -> dict[str, Any]:
    return {"key": key, "solved": solved, "actions_ratio": ar, "path_ratio": pr,
            "plan": {"format": "rearrange-plan/1"}}


def test_best_and_worst_ranking() -> None:
    recs = [_record("a", 1.2, 1.1), _record("b", 1.0, 1.5), _record("c", 1.0, 1.3),
            _record("d", 0.9, 1.0, solved=False), _record("e", None, 1.0)]
    best, worst = best_and_worst(recs) or ({}, {})
    assert best["key"] == "c"        # the fewest actions for the bound, then the shorter path
    assert worst["key"] == "e"       # no bound known ranks last
    assert best_and_worst([_record("x", 1.0, 1.0, solved=False)]) is None
    assert best_and_worst([{**_record("y", 1.0, 1.0), "plan": None}]) is None


def _linked(summary: str) -> list[str]:
    return re.findall(r"\[(?:best|worst)\]\(([^)]+)\)", summary)


def test_bench_links_best_and_worst(tmp_path: Path) -> None:
    report = run_bench("smoke", ["greedy", "clear-then-place"], tmp_path, time_limit=5.0,
                       progress=False)
    md = (tmp_path / "summary.md").read_text(encoding="utf-8")
    assert _linked(md) == [BEST_PAGE, WORST_PAGE]
    records = list(read_records(tmp_path / RESULTS).values())
    assert all(isinstance(r.get("plan"), dict) for r in records if r["solved"])
    ranked = sorted((r for r in records if r["solved"]),
                    key=lambda r: (r["actions_ratio"], r["path_ratio"], r["key"]))
    for page, rec in ((BEST_PAGE, ranked[0]), (WORST_PAGE, ranked[-1])):
        data = _page_plan(tmp_path / page)
        plan = Plan.from_dict(rec["plan"])
        assert validate(plan).valid
        assert len(data["actions"]) == len(plan.actions)
        assert abs(data["path"][-1] - rec["path_length"]) < 1e-3 * max(1.0, rec["path_length"])
        assert f"`{rec['key']}`" in md
    assert report.ok


def test_experiment_links_best_and_worst(tmp_path: Path) -> None:
    summary = paper.run_experiment("best", tmp_path, runs=2, iterations=3, seed=0,
                                   progress=False)
    md = summary.read_text(encoding="utf-8")
    assert _linked(md) == [BEST_PAGE, WORST_PAGE]
    for page in (BEST_PAGE, WORST_PAGE):
        data = _page_plan(tmp_path / page)
        assert data["format"] == "rearrange-viewer/1" and data["actions"]
