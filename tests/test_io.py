"""io: JSON input errors name the file; every output is written atomically."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from rearrange import InputError
from rearrange.io import AtomicTarget, atomic_path, read_json, write_bytes, write_json, write_text


def test_read_json_names_the_file_and_the_problem(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        read_json(tmp_path / "missing.json")
    with pytest.raises(InputError, match="is a directory"):
        read_json(tmp_path)
    bad = tmp_path / "bad.json"
    bad.write_text('{"a": 1,\n "b": }')
    with pytest.raises(InputError) as info:
        read_json(bad)
    assert info.value.source == str(bad) and "line 2, column 7" in info.value.message


def test_read_json_keeps_nan_for_the_schema_to_name(tmp_path: Path) -> None:
    p = tmp_path / "nan.json"
    p.write_text('{"x": NaN}')
    value = read_json(p)["x"]
    assert value != value  # NaN: the scene schema then names the field


def test_writes_replace_the_file_and_leave_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "sub" / "out.json"
    write_json(target, {"a": [1, 2]})
    assert target.read_text() == '{\n "a": [\n  1,\n  2\n ]\n}\n'
    write_text(target, "second\n")
    assert target.read_text() == "second\n"
    assert [p.name for p in target.parent.iterdir()] == ["out.json"]
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask


def test_a_failed_write_keeps_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "out.json"
    write_bytes(target, b"old")
    with pytest.raises(ValueError):
        write_json(target, {"x": float("nan")})  # NaN is refused before anything is written
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_atomic_target_commits_or_discards(tmp_path: Path) -> None:
    target = tmp_path / "out.bin"
    out = AtomicTarget(target, suffix=".bin")
    out.tmp.write_bytes(b"new")
    out.discard()
    assert list(tmp_path.iterdir()) == []
    out = AtomicTarget(target, suffix=".bin")
    out.tmp.write_bytes(b"new")
    out.commit()
    assert [p.name for p in tmp_path.iterdir()] == ["out.bin"]
    assert target.read_bytes() == b"new"


def test_atomic_path_removes_the_temporary_when_the_body_fails(tmp_path: Path) -> None:
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    with pytest.raises(KeyError), atomic_path(target) as tmp:
        tmp.write_bytes(b"half")
        raise KeyError("stop")
    assert [p.name for p in tmp_path.iterdir()] == ["out.bin"]
    assert target.read_bytes() == b"old"


def test_lone_surrogate_escapes_are_refused_with_the_field() -> None:
    from rearrange.errors import InputError
    from rearrange.io import parse_json

    for text, field in [('{"name": "\\ud800"}', "name"),
                        ('{"a": [1, {"b": "x\\uDFFFy"}]}', "a[1].b")]:
        with pytest.raises(InputError) as e:
            parse_json(text, "f.json")
        assert e.value.field == field and "surrogate" in e.value.message
        assert "\n" not in str(e.value)
    # A surrogate pair is one character: accepted.
    assert parse_json('{"ok": "\\ud83d\\ude00"}', "f.json") == {"ok": "\U0001F600"}
