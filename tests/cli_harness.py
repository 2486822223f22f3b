"""Running the ``rearrange`` CLI in-process (cheap, for fuzzing) or as a real process, and the
contract's checks on the outcome: exit 0, 1 or 2, no traceback, at most one stderr line on exit 2,
nothing written on failure."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import typer
from click.testing import CliRunner

from rearrange.cli import app

EXE = str(Path(sys.executable).parent / "rearrange")
_RUNNER = CliRunner()
# Built once: typer rebuilds the click command from the annotations on every call otherwise
# (about 0.1 s here), which would dominate a fuzz case.
_COMMAND = typer.main.get_command(app)


@dataclass(frozen=True)
class Outcome:
    """What one CLI call did."""

    code: int
    stdout: str
    stderr: str
    seconds: float
    exception: BaseException | None = None


def run_inprocess(*args: str) -> Outcome:
    """The CLI called in this process, as the console script would call it."""
    t0 = time.perf_counter()
    res = _RUNNER.invoke(_COMMAND, list(args), catch_exceptions=True)
    exc = res.exception if not isinstance(res.exception, SystemExit) else None
    return Outcome(res.exit_code, res.stdout, res.stderr, time.perf_counter() - t0, exc)


def run_process(*args: str, timeout: float = 60.0) -> Outcome:
    """The installed console script in a real process."""
    t0 = time.perf_counter()
    env = {**os.environ, "MPLBACKEND": "Agg"}
    p = subprocess.run([EXE, *args], capture_output=True, text=True, timeout=timeout, env=env)
    return Outcome(p.returncode, p.stdout, p.stderr, time.perf_counter() - t0)


def snapshot(folder: Path) -> dict[str, str]:
    """File name -> content digest, for every file under ``folder``."""
    return {str(p.relative_to(folder)): hashlib.sha1(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def contract_problem(o: Outcome, max_seconds: float | None = 2.0) -> str | None:
    """Why ``o`` breaks the bad-input contract, or None when it keeps it."""
    if o.exception is not None:
        return f"exception {type(o.exception).__name__}: {o.exception}"
    if "Traceback" in o.stderr or "Traceback" in o.stdout:
        return "traceback printed"
    if o.code not in (0, 1, 2):
        return f"exit code {o.code}"
    lines = [ln for ln in o.stderr.splitlines() if ln.strip()]
    if o.code == 2 and len(lines) != 1:
        return f"{len(lines)} stderr lines on exit 2: {o.stderr[:300]!r}"
    if o.code != 2 and len(lines) > 1:
        return f"{len(lines)} stderr lines: {o.stderr[:300]!r}"
    if any(len(ln) > 2000 for ln in lines):
        return f"a stderr line of {max(map(len, lines))} characters"
    if max_seconds is not None and o.seconds > max_seconds:
        return f"took {o.seconds:.2f} s"
    return None
