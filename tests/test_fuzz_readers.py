"""A 2,000-case slice of the reader fuzzing (benchmarks/fuzz_readers.py runs 100,000 per reader):
for every mutated input, exit 0, 1 or 2, no traceback, at most one stderr line, no hang over 2 s,
nothing written on failure. Hypothesis drives structured mutations (60 per reader x 8 readers, the
two ``-variants`` readers on a scene with every variant key and a plan of it); a seeded loop adds
1,520 more."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import fuzzing as F
from cli_harness import contract_problem, run_process, snapshot

BASE = F.base_documents()

steps_strategy = st.lists(
    st.tuples(st.sampled_from(F.OPERATORS), st.integers(0, 2**32 - 1)), min_size=1, max_size=3)


@pytest.mark.parametrize("kind", F.READER_KINDS)
@settings(max_examples=60, deadline=None, phases=[Phase.explicit, Phase.reuse, Phase.generate],
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(steps=steps_strategy)
def test_mutated_inputs_keep_the_contract(kind: str, steps: list[tuple[str, int]],
                                          tmp_path: Path) -> None:
    data = F.mutate(BASE[kind], steps)
    r = F.run_case(kind, data, tmp_path / "case")
    assert r.problem is None, (kind, steps, r.problem)


#: Cases the benchmark found (kind, steps): each was a contract problem once.
FOUND = [
    # A table whose line 5 became 500 kB: the error echoed the whole line (one 500 kB line).
    ("table", [("reorder", 2882565985), ("deep", 3166321365)]),
    # 10 MB of 100,000-deep brackets inside strings: the string-aware depth scan took 2 s of CPU.
    ("scene", [("deep", 3770526507), ("rename", 1817150123), ("grow", 2765034396)]),
    # An object id of 100,000 brackets (a valid string): `validate`'s "invalid: step 5 (object
    # ...)" quoted it whole, a 200 kB stderr line (exit 1 messages were not cut).
    ("plan-variants", [("deep", 3895889017), ("grow", 1332400117), ("reorder", 3903097981)]),
    # A scene named "\ud800" (a lone surrogate escape, valid JSON syntax): `convert` wrote the
    # file and then died printing the name (UnicodeEncodeError traceback, exit 1).
    ("scene-variants", [("hostile", 3651559941)]),
    # 58 MB (UTF-16, 100,000 levels spliced in, grown): 3 s of CPU, 2 s of it in a regex that
    # stripped strings to measure the nesting; now measured on the parsed document (1.4 s).
    ("scene", [("encode", 3496948209), ("deep", 1880309495), ("grow", 1784312806)]),
]


@pytest.mark.parametrize("kind, steps", FOUND)
def test_cases_the_benchmark_found(kind: str, steps: list[tuple[str, int]],
                                   tmp_path: Path) -> None:
    r = F.run_case(kind, F.mutate(BASE[kind], steps), tmp_path / "case")
    assert r.problem is None, r.problem


def test_seeded_random_mutations(tmp_path: Path) -> None:
    """1,520 more cases (190 per reader) from one seeded generator; every kind of outcome
    occurs (the mutations reach past the parser)."""
    rng = np.random.default_rng(20261218)
    codes: dict[str, set[int]] = {k: set() for k in F.READER_KINDS}
    problems = []
    for i in range(1520):
        kind = F.READER_KINDS[i % len(F.READER_KINDS)]
        steps = F.random_steps(rng)
        r = F.run_case(kind, F.mutate(BASE[kind], steps), tmp_path / "case")
        codes[kind].add(r.code)
        if r.problem:
            problems.append((kind, steps, r.problem))
    assert problems == []
    for kind, seen in codes.items():
        assert {0, 2} <= seen, (kind, seen)  # some mutants stay valid, most are refused
    assert 1 in codes["plan"]  # some mutated plans parse and fail validation
    assert 1 in codes["plan-variants"]


def test_variant_operator_reaches_the_variant_keys() -> None:
    """The ``variant`` operator and the hostile values put each variant key into the plain
    bases, and the variant bases have them all (so every structural operator can hit them)."""
    for kind in ("scene-variants", "plan-variants"):
        text = BASE[kind].decode()
        for key in ('"class"', '"goal": null', '"buffer_zones"', '"buffers_in_workspace"',
                    '"keep_out"'):
            assert key in text, (kind, key)
    seen: set[str] = set()
    rng = np.random.default_rng(1)
    for _ in range(200):
        for kind in ("scene", "plan"):
            doc = json.loads(F.mutate(BASE[kind], [("variant", int(rng.integers(2**32)))]))
            scene = doc.get("scene", doc)
            seen |= {k for k in ("buffer_zones", "keep_out", "buffers_in_workspace")
                     if k in scene}
            seen |= {"class" for o in scene["objects"] if "class" in o}
            seen |= {"goal: null" for o in scene["objects"] if o.get("goal", 0) is None}
    assert seen == {"buffer_zones", "keep_out", "buffers_in_workspace", "class", "goal: null"}


@pytest.mark.parametrize("kind", [k for k in F.READER_KINDS if not k.endswith("-variants")])
def test_real_process(kind: str, tmp_path: Path) -> None:
    """One case per reader through the console script: the same contract in a real process
    (the ``-variants`` readers run the same commands as ``scene`` and ``plan``)."""
    rng = np.random.default_rng(7)
    for _ in range(1):
        data = F.mutate(BASE[kind], F.random_steps(rng))
        folder = tmp_path / "case"
        folder.mkdir(exist_ok=True)
        inp = folder / ("input.txt" if kind == "table" else "input.json")
        inp.write_bytes(data)
        (folder / "scene.json").write_bytes(F.trivial_scene())
        out = folder / "out.json"
        out.write_bytes(b"old\n")
        before = snapshot(folder)
        o = run_process(*F.command(kind, inp, out, data))
        assert contract_problem(o, max_seconds=None) is None, contract_problem(o)
        if o.code != 0:
            assert snapshot(folder) == before
