"""errors: one short line for every message."""

from __future__ import annotations

from rearrange.errors import InputError, one_line


def test_one_line_escapes_control_characters_and_cuts() -> None:
    assert one_line("step 2 (object 'a\nb')") == "step 2 (object 'a\\nb')"
    long = one_line("x" * 5000, limit=100)
    assert len(long) == 100 and long.endswith("...") and "\n" not in long
    assert one_line("short") == "short"


def test_input_error_is_one_short_line() -> None:
    e = InputError("objects[0].id", "bad\nid " + "y" * 1000, source="f\tile.json")
    text = str(e)
    assert "\n" not in text and "\t" not in text
    assert text.startswith("f\\tile.json: objects[0].id: bad\\nid ")
    assert len(text) < 600
