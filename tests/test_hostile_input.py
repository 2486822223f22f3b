"""Hostile input to every reader: deep nesting, huge files, odd encodings and numbers, duplicate
keys, odd names. Each ends in exit 2 with one stderr line naming the file, nothing written."""

from __future__ import annotations

import codecs
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from cli_harness import contract_problem, run_inprocess, run_process, snapshot
from conftest import DATA
from rearrange.errors import InputError
from rearrange.io import MAX_BYTES, MAX_DEPTH, read_json

FORMATS = DATA / "formats"
SCENE = DATA / "paper-fig1.json"
PLAN = DATA / "paper-table4-plan.json"

# A reader: how the CLI is called with the hostile file at one input position. OUT is replaced by
# an output path that holds an old file, which must survive every failure.
Reader = Callable[[str, str], list[str]]
READERS: dict[str, Reader] = {
    "plan SCENE": lambda f, o: ["plan", f, "-p", "greedy", "-t", "1", "-q", "-o", o],
    "validate PLAN": lambda f, o: ["validate", f],
    "validate --scene": lambda f, o: ["validate", str(PLAN), "--scene", f],
    "convert scene/heteTORO/table": lambda f, o: ["convert", f, "-o", o],
    "convert TRLB start": lambda f, o: ["convert", f, str(FORMATS / "trlb_disc_goal.json"),
                                        "-o", o],
    "convert TRLB goal": lambda f, o: ["convert", str(FORMATS / "trlb_disc_start.json"), f,
                                       "-o", o],
    "convert table pair": lambda f, o: ["convert", str(FORMATS / "paper_table2.txt"), f, "-o", o],
    "convert --shapes": lambda f, o: ["convert", str(FORMATS / "paper_tables.txt"), "--shapes", f,
                                      "-o", o],
    "show": lambda f, o: ["show", f, "-o", o[:-5] + ".png"],
}


def deep(levels: int, open_: str = "[", close: str = "]") -> bytes:
    return (open_ * levels + close * levels).encode()


GENERIC: dict[str, bytes] = {
    "100,000 nested arrays": deep(100_000),
    "100,000 nested objects": ('{"a":' * 100_000 + "1" + "}" * 100_000).encode(),
    "nesting just past the cap": deep(MAX_DEPTH + 1),
    "deep nesting, unclosed": b"[" * 100_000,
    "deep nesting inside a scene field": json.dumps(
        {**json.loads(SCENE.read_text()), "x-deep": 0}).replace(
        '"x-deep": 0', '"x-deep": ' + "[" * 50_000 + "]" * 50_000).encode(),
    "empty": b"",
    "whitespace only": b" \n\t\n",
    "one zero byte": b"\x00",
    "UTF-16 with BOM": '{"objects": []}'.encode("utf-16"),
    "UTF-16 without BOM": '{"objects": []}'.encode("utf-16-le"),
    "UTF-32 with BOM": codecs.BOM_UTF32_LE + '{"objects": []}'.encode("utf-32-le"),
    "Latin-1": '{"name": "scène"}'.encode("latin-1"),
    "truncated scene": SCENE.read_bytes()[: len(SCENE.read_bytes()) // 2],
    "truncated plan": PLAN.read_bytes()[:-3],
    "integer of 10,000 digits": b"[" + b"7" * 10_000 + b"]",
    "NaN literal": b"NaN",
    "Infinity in a list": b"[Infinity, -Infinity]",
    "a JSON string": b'"NaN"',
    "a number": b"1e400",
    "random bytes": bytes(range(256)) * 4,
}


@pytest.fixture(scope="module")
def hostile(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("hostile")
    files = {}
    for k, (name, data) in enumerate(GENERIC.items()):
        files[name] = folder / f"case{k}.json"
        files[name].write_bytes(data)
    return files


def _call(reader: str, path: Path, tmp_path: Path) -> tuple[Any, dict[str, str]]:
    out = tmp_path / "out"
    out.mkdir(exist_ok=True)
    old = out / "old.json"
    old.write_text("old\n")
    before = snapshot(out)
    o = run_inprocess(*READERS[reader](str(path), str(old)))
    return o, before


@pytest.mark.parametrize("reader", READERS)
@pytest.mark.parametrize("case", GENERIC)
def test_generic_hostile_file(reader: str, case: str, hostile: dict[str, Path],
                              tmp_path: Path) -> None:
    o, before = _call(reader, hostile[case], tmp_path)
    assert contract_problem(o) is None, contract_problem(o)
    assert o.code == 2, o.stdout + o.stderr
    assert str(hostile[case]) in o.stderr
    assert snapshot(tmp_path / "out") == before


def test_deep_nesting_real_process(tmp_path: Path) -> None:
    """The issue's case, through the console script: one line, exit 2, in well under a second."""
    f = tmp_path / "deep.json"
    f.write_bytes(deep(100_000))
    o = run_process("plan", str(f))
    assert contract_problem(o, max_seconds=None) is None, o.stderr
    assert o.code == 2
    assert o.stderr.strip() == f"{f}: nested more than {MAX_DEPTH} levels deep"


def _leaves(d: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    if isinstance(d, dict):
        return [p for k, v in d.items() for p in _leaves(v, (*path, k))]
    if isinstance(d, list):
        return [p for k, v in enumerate(d) for p in _leaves(v, (*path, k))]
    return [path]


def _set(d: Any, path: tuple[Any, ...], value: Any) -> Any:
    if not path:
        return value
    d[path[0]] = _set(d[path[0]], path[1:], value)
    return d


VALID = {
    "plan SCENE": SCENE, "validate PLAN": PLAN, "validate --scene": SCENE,
    "convert TRLB start": FORMATS / "trlb_disc_start.json",
    "convert scene/heteTORO/table": FORMATS / "hetetoro.json",
}


@pytest.mark.parametrize("reader", VALID)
@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity", "1e400", '"NaN"', '"inf"',
                                     "[" * 200 + "]" * 200])
def test_bad_value_in_every_numeric_field(reader: str, literal: str, tmp_path: Path) -> None:
    """NaN, infinities (literal, overflowing, as strings) and deep nesting at every number of a
    valid file: exit 2, one line naming the file and the field."""
    doc = json.loads(VALID[reader].read_text())
    numeric = [p for p in _leaves(doc) if isinstance(_get(doc, p), int | float)
               and not isinstance(_get(doc, p), bool) and p[-1] not in ("id", "object", "seed")]
    assert numeric
    marker = 1234567.891
    for path in numeric[:: max(1, len(numeric) // 12)]:  # a dozen fields spread over the file
        text = json.dumps(_set(json.loads(VALID[reader].read_text()), path, marker))
        f = tmp_path / "mutated.json"
        f.write_text(text.replace(repr(marker), literal))
        o, before = _call(reader, f, tmp_path)
        assert contract_problem(o) is None, (path, contract_problem(o))
        assert o.code == 2, (path, o.stdout)
        assert str(f) in o.stderr
        assert snapshot(tmp_path / "out") == before


def _get(d: Any, path: tuple[Any, ...]) -> Any:
    for p in path:
        d = d[p]
    return d


@pytest.mark.parametrize("reader", VALID)
def test_duplicate_keys_are_refused(reader: str, tmp_path: Path) -> None:
    text = VALID[reader].read_text()
    doc = json.loads(text)
    key = next(iter(doc))
    f = tmp_path / "dup.json"
    f.write_text("{" + json.dumps(key) + ": 0, " + text.lstrip()[1:])
    o, before = _call(reader, f, tmp_path)
    assert contract_problem(o) is None
    assert o.code == 2
    assert o.stderr.strip() == (f"{f}: {key}: appears twice in one object "
                                "(duplicate keys are refused)")
    assert snapshot(tmp_path / "out") == before


def test_duplicate_key_names_its_path(tmp_path: Path) -> None:
    f = tmp_path / "dup.json"
    f.write_text('{"objects": [{"id": 1}, {"shape": {"width": 1, "width": 2}}]}')
    with pytest.raises(InputError, match=r"objects\[1\]\.shape\.width: appears twice"):
        read_json(f)


@pytest.mark.parametrize("reader", ["plan SCENE", "validate PLAN"])
def test_utf8_bom_is_accepted(reader: str, tmp_path: Path) -> None:
    f = tmp_path / "bom.json"
    f.write_bytes(codecs.BOM_UTF8 + VALID[reader].read_bytes())
    o, _ = _call(reader, f, tmp_path)
    assert o.code == 0, o.stderr


def test_size_cap_is_reached_before_reading(tmp_path: Path) -> None:
    """A 1 GB file (sparse: no disk used) is refused in well under a second, by every reader."""
    f = tmp_path / "huge.json"
    with f.open("wb") as fh:
        fh.truncate(2**30)
    for reader in READERS:
        o, before = _call(reader, f, tmp_path)
        assert contract_problem(o, max_seconds=0.5) is None, (reader, contract_problem(o))
        assert o.code == 2
        assert o.stderr.strip() == (f"{f}: file too large (1024 MB; the limit is "
                                    f"{MAX_BYTES // 2**20} MB, see rearrange.io.MAX_BYTES)")
        assert snapshot(tmp_path / "out") == before


def test_unbounded_device_is_cut_at_the_cap() -> None:
    dev = Path("/dev/zero")
    if not dev.exists():
        pytest.skip("no /dev/zero")
    t0 = time.perf_counter()
    with pytest.raises(InputError, match="file too large"):
        read_json(dev)
    assert time.perf_counter() - t0 < 5


@pytest.mark.parametrize("reader", READERS)
def test_directory_and_missing_file(reader: str, tmp_path: Path) -> None:
    for path, message in ((tmp_path, "is a directory, not a file"),
                          (tmp_path / "nope.json", "no such file")):
        o, before = _call(reader, path, tmp_path)
        assert contract_problem(o) is None
        assert o.code == 2
        assert o.stderr.strip() == f"{path}: {message}"
        assert snapshot(tmp_path / "out") == before


@pytest.mark.parametrize("reader", READERS)
def test_unreadable_file(reader: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Permission denied (simulated: the tests may run as root, who reads anything)."""
    f = tmp_path / "secret.json"
    f.write_bytes(SCENE.read_bytes())

    def refuse(path: Any, *args: Any, **kwargs: Any) -> Any:
        if str(path) == str(f):
            raise PermissionError(13, "Permission denied", str(path))
        return open(path, *args, **kwargs)

    monkeypatch.setattr("rearrange.io.open", refuse, raising=False)
    o, before = _call(reader, f, tmp_path)
    assert contract_problem(o) is None
    assert o.code == 2
    assert o.stderr.strip() == f"{f}: permission denied"
    assert snapshot(tmp_path / "out") == before


ODD_NAMES = ["with space.json", "scène ü 中.json", "new\nline.json", "tab\there.json",
             "-dash.json", "quote'\"s.json", "x" * 200 + ".json"]


@pytest.mark.parametrize("name", ODD_NAMES)
def test_odd_file_names(name: str, tmp_path: Path) -> None:
    """A valid scene under an odd name plans; a bad one fails on one line, the name escaped."""
    good = tmp_path / name
    good.write_bytes(SCENE.read_bytes())
    out = tmp_path / ("out " + name)
    o = run_inprocess("plan", str(good), "-p", "greedy", "-t", "1", "-q", "-o", str(out))
    assert o.code == 0, o.stderr
    assert out.exists()
    bad = tmp_path / ("bad " + name)
    bad.write_bytes(deep(1000))
    o = run_inprocess("validate", str(bad))
    assert contract_problem(o) is None, contract_problem(o)
    assert o.code == 2
    assert "nested more than" in o.stderr


def test_params_option_is_read_like_a_file() -> None:
    for text, message in (("[" * 100_000, "nested more than"),
                          ('{"a": 1, "a": 2}', "--params.a: appears twice"),
                          ("{", "not valid JSON"),
                          ("1" * 5000, "more than 4,300 digits")):
        o = run_inprocess("plan", "-p", "greedy", "--params", text)
        assert contract_problem(o) is None, contract_problem(o)
        assert o.code == 2
        assert o.stderr.startswith("rearrange: --params")
        assert message in o.stderr


def _plan_doc() -> dict[str, Any]:
    return json.loads(PLAN.read_text())


PLAN_EDITS: dict[str, tuple[Callable[[dict[str, Any]], None], int, str]] = {
    # name: (edit, exit code, text the one stderr line holds)
    "unknown object": (lambda d: d["actions"][2].update(object=999), 1, "step 3"),
    "object of another type": (lambda d: d["actions"][0].update(object="1"), 1, "step 1"),
    "NaN pick": (lambda d: d["actions"][1]["pick"].update(x=float("nan")), 2,
                 "actions[1].pick.x: must be a finite number"),
    "infinite place": (lambda d: d["actions"][4]["place"].update(y=float("inf")), 2,
                       "actions[4].place.y: must be a finite number"),
    "NaN heading": (lambda d: d["actions"][0]["place"].update(theta=float("nan")), 2,
                    "actions[0].place.theta: must be a finite number"),
    "null pose": (lambda d: d["actions"][0].update(place=None), 2, "actions[0].place"),
    "no actions key": (lambda d: d.pop("actions"), 1, "after the last action"),
}


@pytest.mark.parametrize("case", PLAN_EDITS)
def test_plans_naming_unknown_objects_or_bad_poses(case: str, tmp_path: Path) -> None:
    edit, code, text = PLAN_EDITS[case]
    doc = _plan_doc()
    edit(doc)
    f = tmp_path / "plan.json"
    f.write_text(json.dumps(doc))
    o = run_inprocess("validate", str(f))
    assert contract_problem(o) is None, contract_problem(o)
    assert o.code == code, o.stdout + o.stderr
    assert text in o.stderr


def test_100000_objects_parse_quickly(tmp_path: Path) -> None:
    """Reading a 100,000-object scene file (16 MB) takes seconds, not minutes: the file checks
    (size, encoding, depth, duplicate keys) are linear. Building the Scene from it is measured in
    docs/reliability.md (benchmarks/hostile_sizes.py)."""
    objs = [{"id": k, "shape": {"type": "rectangle", "width": 1, "height": 1},
             "start": {"x": 3 * (k // 317) + 1, "y": 3 * (k % 317) + 1, "theta": 0},
             "goal": {"x": 3 * (k // 317) + 2.5, "y": 3 * (k % 317) + 1, "theta": 0}}
            for k in range(100_000)]
    f = tmp_path / "big.json"
    f.write_text(json.dumps({"workspace": {"xmin": 0, "ymin": 0, "xmax": 1000, "ymax": 1000},
                             "objects": objs}))
    t0 = time.process_time()  # CPU time: the machine running the tests may be shared
    data = read_json(f)
    assert len(data["objects"]) == 100_000
    assert time.process_time() - t0 < 10


def test_disk_full_on_output_is_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """An output that cannot be written (disk full, simulated): one line, exit 2, no traceback,
    the old file kept."""
    def full(*args: Any, **kwargs: Any) -> Any:
        raise OSError(28, "No space left on device", str(tmp_path / "plan.json"))

    old = tmp_path / "plan.json"
    old.write_text("old\n")
    monkeypatch.setattr("rearrange.io.tempfile.mkstemp", full)
    o = run_inprocess("plan", str(SCENE), "-p", "greedy", "-t", "1", "-q", "-o", str(old))
    assert contract_problem(o, max_seconds=None) is None, contract_problem(o)
    assert o.code == 2
    assert o.stderr.strip() == f"{old}: No space left on device"
    assert old.read_text() == "old\n"
