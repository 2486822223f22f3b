"""Fuzzing the readers: mutations of valid scene, plan, TRLB, heteTORO, table and parameter
inputs, each fed to the CLI; shared by ``tests/test_fuzz_readers.py`` (a slice) and
``benchmarks/fuzz_readers.py`` (100,000 cases per reader).

A mutation is a list of ``(operator, seed)`` steps applied to a valid document: structural ones
act on the parsed JSON (replace a node by a hostile value, drop or duplicate a key, reorder a
list, set a variant key), textual ones on its bytes (truncate, flip, splice, re-encode).
Randomness only through the seeded generator each step makes from its seed, so a case is
reproduced by its steps.
"""

from __future__ import annotations

import codecs
import json
import signal
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cli_harness import Outcome, contract_problem, run_inprocess, snapshot

DATA = Path(__file__).parent / "data"
FORMATS = DATA / "formats"


def _small_scene() -> dict[str, Any]:
    """Three rectangles, two of which swap: cheap to check, needs a buffer move."""
    def obj(i: int, w: float, h: float, s: tuple[float, float, float],
            g: tuple[float, float, float]) -> dict[str, Any]:
        return {"id": i, "shape": {"type": "rectangle", "width": w, "height": h},
                "start": {"x": s[0], "y": s[1], "theta": s[2]},
                "goal": {"x": g[0], "y": g[1], "theta": g[2]}}

    return {"format": "rearrange-scene/1", "name": "fuzz-base",
            "workspace": {"xmin": 0, "ymin": 0, "xmax": 100, "ymax": 100},
            "objects": [obj(1, 20, 10, (30, 50, 0), (70, 50, 0)),
                        obj(2, 20, 10, (70, 50, 0), (30, 50, 90)),
                        obj(3, 8, 8, (10, 10, 15), (90, 90, 0))]}


def _variant_scene() -> dict[str, Any]:
    """Every variant key (docs/variants.md): a class of two discs, an ellipse without a goal, a
    tray outside the workspace as the only buffer place, a keep-out region; two rectangles swap
    through the tray."""
    def rect(w: float, h: float) -> dict[str, Any]:
        return {"type": "rectangle", "width": w, "height": h}

    def pose(x: float, y: float, t: float = 0.0) -> dict[str, float]:
        return {"x": x, "y": y, "theta": t}

    disc = {"type": "circle", "radius": 4}
    return {"format": "rearrange-scene/1", "name": "fuzz-variants",
            "workspace": {"xmin": 0, "ymin": 0, "xmax": 60, "ymax": 30},
            "objects": [
                {"id": "a", "shape": rect(10, 10), "start": pose(35, 8), "goal": pose(47, 8)},
                {"id": "b", "shape": rect(10, 10), "start": pose(47, 8), "goal": pose(35, 8)},
                {"id": 1, "shape": disc, "start": pose(8, 8), "goal": pose(8, 22),
                 "class": "bolt"},
                {"id": 2, "shape": disc, "start": pose(20, 8), "goal": pose(20, 22),
                 "class": "bolt"},
                {"id": "g", "shape": {"type": "ellipse", "width": 8, "height": 5},
                 "start": pose(50, 24, 30), "goal": None}],
            "buffer_zones": [{"shape": rect(24, 14), "pose": pose(80, 10)}],
            "buffers_in_workspace": False,
            "keep_out": [{"shape": rect(6, 6), "pose": pose(35, 24)}]}


def trivial_scene() -> bytes:
    """One object whose goal is free: planning it is instant (the ``--params`` reader's scene)."""
    doc = _small_scene()
    doc["objects"] = doc["objects"][2:]
    return json.dumps(doc).encode()


def base_documents() -> dict[str, bytes]:
    """One valid input per reader kind (``scene-variants``, ``plan-variants``: a scene with every
    variant key, and a plan of it)."""
    from rearrange import Scene, plan

    docs = {}
    for kind, scene in (("", _small_scene()), ("-variants", _variant_scene())):
        result = plan(Scene.from_dict(scene), "greedy", seed=0, time_limit=5.0)
        assert result.plan is not None
        docs["scene" + kind] = json.dumps(scene, indent=1).encode()
        docs["plan" + kind] = json.dumps(result.plan.to_dict(), indent=1).encode()
    return {
        **docs,
        "trlb": (FORMATS / "trlb_stick_start.json").read_bytes(),
        "hetetoro": (FORMATS / "hetetoro.json").read_bytes(),
        "table": (FORMATS / "paper_tables.txt").read_bytes(),
        "params": b'{"samples": 20, "tries": 2}',
    }


# ---- operators ----------------------------------------------------------------------------------
HOSTILE_VALUES: list[Any] = [
    float("nan"), float("inf"), -float("inf"), 1e308, -1e308, 1e-320, 0, -1, -0.0, 2**63, 10**40,
    "NaN", "inf", "1e5", "", "x" * 1000, None, True, False, [], {}, [1, 2], {"type": "circle"},
    [[[[[[[[[[]]]]]]]]]], "\u0000", "\ud800", "é中", -1e9, 1e9 + 1,
    # Values of the variant keys (docs/variants.md): a region, lists of them, a class name.
    {"shape": {"type": "rectangle", "width": 5, "height": 5}, "pose": {"x": 1, "y": 1}},
    [{"shape": {"type": "circle", "radius": 1e9}, "pose": {"x": 0, "y": 0}}],
    [{"shape": {"type": "ellipse", "width": 4, "height": 2}}] * 3, "bolt", "false", "null",
]


def _paths(doc: Any) -> list[tuple[Any, ...]]:
    """Every node's path (the root is ``()``)."""
    out: list[tuple[Any, ...]] = [()]
    stack: list[tuple[tuple[Any, ...], Any]] = [((), doc)]
    while stack:
        path, node = stack.pop()
        items = (node.items() if isinstance(node, dict)
                 else enumerate(node) if isinstance(node, list) else ())
        for k, v in items:
            out.append((*path, k))
            stack.append(((*path, k), v))
    return out


def _get(doc: Any, path: tuple[Any, ...]) -> Any:
    for p in path:
        doc = doc[p]
    return doc


def _replace(doc: Any, path: tuple[Any, ...], value: Any) -> Any:
    if not path:
        return value
    _get(doc, path[:-1])[path[-1]] = value
    return doc


def _hostile(doc: Any, rng: np.random.Generator) -> Any:
    paths = _paths(doc)
    path = paths[int(rng.integers(len(paths)))]
    value = HOSTILE_VALUES[int(rng.integers(len(HOSTILE_VALUES)))]
    return _replace(doc, path, value)


def _nudge(doc: Any, rng: np.random.Generator) -> Any:
    """A number scaled, negated, shifted a little or a lot."""
    nums = [p for p in _paths(doc) if isinstance(_get(doc, p), int | float)
            and not isinstance(_get(doc, p), bool)]
    if not nums:
        return doc
    path = nums[int(rng.integers(len(nums)))]
    v = _get(doc, path)
    how = int(rng.integers(5))
    new = (v * float(rng.choice([-1, 0, 0.5, 2, 1e6])) if how == 0 else
           v + float(rng.normal(0, 5)) if how == 1 else
           v + float(rng.choice([-1e-9, 1e-9])) if how == 2 else
           float(v) if how == 3 else int(v) if isinstance(v, float) and abs(v) < 1e15 else -v)
    return _replace(doc, path, new)


def _drop(doc: Any, rng: np.random.Generator) -> Any:
    paths = [p for p in _paths(doc) if p]
    if not paths:
        return doc
    path = paths[int(rng.integers(len(paths)))]
    parent = _get(doc, path[:-1])
    del parent[path[-1]]
    return doc


def _duplicate(doc: Any, rng: np.random.Generator) -> Any:
    """A list element repeated, or an object's value copied under another of its keys."""
    paths = [p for p in _paths(doc) if isinstance(_get(doc, p), list | dict) and _get(doc, p)]
    if not paths:
        return doc
    node = _get(doc, paths[int(rng.integers(len(paths)))])
    if isinstance(node, list):
        k = int(rng.integers(len(node)))
        node.insert(k, json.loads(json.dumps(node[k])))
    else:
        keys = list(node)
        a, b = keys[int(rng.integers(len(keys)))], keys[int(rng.integers(len(keys)))]
        node[a] = json.loads(json.dumps(node[b]))
    return doc


def _reorder(doc: Any, rng: np.random.Generator) -> Any:
    lists = [p for p in _paths(doc) if isinstance(_get(doc, p), list) and len(_get(doc, p)) > 1]
    if not lists:
        return doc
    node = _get(doc, lists[int(rng.integers(len(lists)))])
    i, j = rng.choice(len(node), size=2, replace=False)
    node[i], node[j] = node[j], node[i]
    return doc


def _rename(doc: Any, rng: np.random.Generator) -> Any:
    dicts = [p for p in _paths(doc) if isinstance(_get(doc, p), dict) and _get(doc, p)]
    if not dicts:
        return doc
    node = _get(doc, dicts[int(rng.integers(len(dicts)))])
    key = list(node)[int(rng.integers(len(node)))]
    new = str(rng.choice(["x-" + key, key.upper(), key + " ", "", "id", "type", "\n", "objects",
                          "class", "goal", "buffer_zones", "keep_out", "buffers_in_workspace"]))
    node[new] = node.pop(key)
    return doc


def _grow(doc: Any, rng: np.random.Generator) -> Any:
    """A list made longer (up to 200 copies of one of its elements; far longer inputs are the
    size benchmark's business: checking a scene costs about 1 ms per object)."""
    lists = [p for p in _paths(doc) if isinstance(_get(doc, p), list) and _get(doc, p)]
    if not lists:
        return doc
    node = _get(doc, lists[int(rng.integers(len(lists)))])
    node.extend([node[0]] * int(rng.integers(10, 200)))
    return doc


def _region(rng: np.random.Generator) -> dict[str, Any]:
    kind = str(rng.choice(["rectangle", "circle", "ellipse", "polygon"]))
    size = float(rng.choice([1e-9, 0.5, 5, 40, 1e9]))
    shape: dict[str, Any] = (
        {"type": "circle", "radius": size} if kind == "circle" else
        {"type": "polygon", "points": [[0, 0], [size, 0], [0, size]]} if kind == "polygon" else
        {"type": kind, "width": size, "height": float(rng.uniform(0.1, 30))})
    return {"shape": shape, "pose": {"x": float(rng.uniform(-50, 150)),
                                     "y": float(rng.uniform(-50, 150)),
                                     "theta": float(rng.uniform(-360, 360))}}


def _variant(doc: Any, rng: np.random.Generator) -> Any:
    """A variant key set on the scene (a plan's own scene): an object's ``class`` or ``goal:
    null``, ``buffer_zones`` or ``keep_out`` regions (some absurd), ``buffers_in_workspace``."""
    scene = doc.get("scene", doc) if isinstance(doc, dict) else None
    if not isinstance(scene, dict):
        return doc
    objs = scene.get("objects")
    how = int(rng.integers(6))
    if how < 3 and isinstance(objs, list) and objs and all(isinstance(o, dict) for o in objs):
        pick = objs if rng.random() < 0.3 else [objs[int(rng.integers(len(objs)))]]
        for o in pick:
            if how == 0:
                o["class"] = str(rng.choice(["bolt", "nut", "", "x" * 300]))
            elif how == 1:
                o["goal"] = None
            else:
                o.pop("class", None)
    elif how == 3:
        scene["buffers_in_workspace"] = bool(rng.random() < 0.5)
    else:
        key = "buffer_zones" if how == 4 else "keep_out"
        scene[key] = [_region(rng) for _ in range(int(rng.integers(0, 4)))]
    return doc


STRUCTURAL: dict[str, Callable[[Any, np.random.Generator], Any]] = {
    "hostile": _hostile, "nudge": _nudge, "drop": _drop, "duplicate": _duplicate,
    "reorder": _reorder, "rename": _rename, "grow": _grow, "variant": _variant,
}


def _truncate(data: bytes, rng: np.random.Generator) -> bytes:
    return data[: int(rng.integers(len(data) + 1))]


def _flip(data: bytes, rng: np.random.Generator) -> bytes:
    if not data:
        return data
    b = bytearray(data)
    for _ in range(int(rng.integers(1, 4))):
        b[int(rng.integers(len(b)))] = int(rng.integers(256))
    return bytes(b)


def _splice(data: bytes, rng: np.random.Generator) -> bytes:
    """A span deleted, repeated or replaced by JSON punctuation."""
    if not data:
        return data
    i = int(rng.integers(len(data)))
    j = min(len(data), i + int(rng.integers(1, 40)))
    how = int(rng.integers(3))
    mid = b"" if how == 0 else data[i:j] * 2 if how == 1 else bytes(
        rng.choice(list(b'[]{}",:0-.eE \\\nNaI'), size=j - i))
    return data[:i] + mid + data[j:]


def _deep(data: bytes, rng: np.random.Generator) -> bytes:
    """Deep nesting spliced in at a random place (balanced or not)."""
    i = int(rng.integers(len(data) + 1))
    n = int(rng.choice([50, 65, 500, 5000, 100_000]))
    o, c = (b"[", b"]") if rng.random() < 0.5 else (b'{"a":', b"}")
    return data[:i] + o * n + (c * n if rng.random() < 0.7 else b"") + data[i:]


def _encode(data: bytes, rng: np.random.Generator) -> bytes:
    text = data.decode("utf-8", "replace")
    how = int(rng.integers(5))
    return (codecs.BOM_UTF8 + data if how == 0 else text.encode("utf-16") if how == 1
            else text.encode("utf-16-be") if how == 2 else text.encode("latin-1", "replace")
            if how == 3 else data.replace(b"\n", b"\r\n"))


def _random_bytes(data: bytes, rng: np.random.Generator) -> bytes:
    return rng.bytes(int(rng.integers(0, 2000)))


TEXTUAL: dict[str, Callable[[bytes, np.random.Generator], bytes]] = {
    "truncate": _truncate, "flip": _flip, "splice": _splice, "deep": _deep, "encode": _encode,
    "random_bytes": _random_bytes,
}
OPERATORS = (*STRUCTURAL, *TEXTUAL)


def mutate(base: bytes, steps: Sequence[tuple[str, int]]) -> bytes:
    """``base`` after the steps, in order (structural steps need the text to still parse)."""
    data = base
    for op, seed in steps:
        rng = np.random.default_rng(seed)
        if op in STRUCTURAL:
            try:
                doc = json.loads(data)
            except (ValueError, RecursionError):
                continue  # no longer JSON: structural steps do not apply
            doc = STRUCTURAL[op](doc, rng)
            data = json.dumps(doc).encode("utf-8", "surrogatepass")
        else:
            data = TEXTUAL[op](data, rng)
    return data


def random_steps(rng: np.random.Generator) -> list[tuple[str, int]]:
    """One to three operator steps, as the benchmark draws them."""
    k = int(rng.integers(1, 4))
    return [(OPERATORS[int(rng.integers(len(OPERATORS)))], int(rng.integers(2**32)))
            for _ in range(k)]


# ---- running a case --------------------------------------------------------------------------
READER_KINDS = ("scene", "plan", "trlb", "hetetoro", "table", "params", "scene-variants",
                "plan-variants")


def command(kind: str, path: Path, out: Path, data: bytes) -> list[str]:
    """The CLI call that reads the fuzzed input ``path`` (or ``data``, for ``--params``)."""
    if kind in ("scene", "scene-variants"):
        return ["convert", str(path), "-o", str(out)]
    if kind in ("plan", "plan-variants"):
        return ["validate", str(path)]
    if kind == "trlb":
        return ["convert", str(path), str(FORMATS / "trlb_stick_goal.json"), "-o", str(out)]
    if kind in ("hetetoro", "table"):
        return ["convert", str(path), "-o", str(out)]
    # --params: the text is the option's value (at most 100 kB: the OS limits arguments).
    text = data[:100_000].decode("utf-8", "replace").replace("\x00", "")
    return ["plan", str(out.parent / "scene.json"), "-p", "greedy", "-t", "0.2", "-q",
            "--params", text]


_TRIVIAL = trivial_scene()


class Hang(Exception):
    """A case ran past its time budget."""


@contextmanager
def time_budget(seconds: float) -> Iterator[None]:
    """Raise :class:`Hang` in this (main) thread after ``seconds``."""
    def handler(signum: int, frame: Any) -> None:
        raise Hang(f"over {seconds} s")

    old = signal.signal(signal.SIGALRM, handler)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@dataclass(frozen=True)
class CaseResult:
    """One fuzz case: its outcome and the contract problem, if any."""

    kind: str
    code: int
    seconds: float
    problem: str | None


def run_case(kind: str, data: bytes, folder: Path, hang_after: float = 2.0,
             budget: float = 30.0) -> CaseResult:
    """Feed ``data`` to the reader ``kind`` in-process; check the contract.

    ``hang_after``: more CPU seconds than this count as a hang (CPU, not wall time: the machine
    may be shared; a case is stopped at ``budget`` wall seconds so a blocked read cannot stall
    the run either)."""
    folder.mkdir(parents=True, exist_ok=True)
    for p in folder.iterdir():
        p.unlink()
    inp = folder / ("input.txt" if kind == "table" else "input.json")
    inp.write_bytes(data)
    (folder / "scene.json").write_bytes(_TRIVIAL)
    out = folder / "out.json"
    out.write_bytes(b"old\n")
    before = snapshot(folder)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        with time_budget(budget):
            o = run_inprocess(*command(kind, inp, out, data))
    except Hang as exc:
        return CaseResult(kind, -1, time.perf_counter() - t0, f"hang: {exc}")
    cpu = time.process_time() - c0
    problem = contract_problem(o, max_seconds=None)
    if problem is None and cpu > hang_after:
        problem = f"took {cpu:.2f} s of CPU ({o.seconds:.2f} s wall)"
    if problem is None and o.code != 0 and snapshot(folder) != before:
        problem = "files changed on failure"
    if problem is None and o.code == 0 and kind not in ("plan", "plan-variants", "params"):
        after = snapshot(folder)
        extra = set(after) - set(before)
        if extra:
            problem = f"stray files: {sorted(extra)}"
    return CaseResult(kind, o.code, o.seconds, problem)


def describe(o: Outcome) -> str:
    """A short text of an outcome for failure messages."""
    return f"exit {o.code}: {o.stderr[:200]!r}"
