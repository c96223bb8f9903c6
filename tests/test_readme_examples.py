"""Every README example that can run here, runs: each Python block, and `modbot inspect`.

The agents section's block is also checked for what it prints (`tests/agents/test_readme.py`),
so it is left out here. Shell blocks that start servers, write files or need a platform key
are covered by the CLI tests; `modbot inspect` of a shipped example runs here as written.
"""

from __future__ import annotations

import contextlib
import io
import re
import shlex
from pathlib import Path

import pytest

from modbot.cli import main

ROOT = Path(__file__).parents[1]
README = (ROOT / "README.md").read_text()
_AGENTS = (README.index("<!-- section:agents -->"), README.index("<!-- /section:agents -->"))


def _blocks(language: str) -> list[tuple[int, str]]:
    """(line number, code) of every fenced block in ``language`` outside the agents section."""
    found = []
    for match in re.finditer(rf"```{language}\n(.*?)```", README, re.S):
        if _AGENTS[0] <= match.start() < _AGENTS[1]:
            continue
        found.append((README.count("\n", 0, match.start()) + 1, match.group(1)))
    return found


PYTHON = _blocks("python")
INSPECT = [
    (line, command)
    for line, code in _blocks("sh")
    for command in code.splitlines()
    if re.match(r"modbot inspect examples/\S+\.toml\s*(#|$)", command)
]


def test_the_readme_has_the_examples_this_test_runs() -> None:
    assert len(PYTHON) >= 4 and len(INSPECT) >= 2


@pytest.mark.parametrize(("line", "code"), PYTHON, ids=[f"README.md:{n}" for n, _ in PYTHON])
def test_a_python_example_runs(line: int, code: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)  # the examples name files relative to the repository
    with contextlib.redirect_stdout(io.StringIO()):
        exec(compile(code, f"README.md:{line}", "exec"), {"__name__": "readme"})


@pytest.mark.parametrize(("line", "command"), INSPECT, ids=[c.split()[2] for _, c in INSPECT])
def test_modbot_inspect_runs_as_written(
    line: int, command: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(ROOT)
    argv = shlex.split(command.partition("#")[0])[1:]
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        status = main(argv)
    assert status == 0, f"README.md:{line}: `{command}` exited {status}"
    assert "cartesian" in printed.getvalue() or "articulated" in printed.getvalue()
