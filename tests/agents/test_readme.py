"""The README's agent-platform example runs and prints what it says."""

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).parents[2] / "README.md"


def test_the_readme_example_runs_and_prints_what_it_claims() -> None:
    text = README.read_text()
    section = text[text.index("<!-- section:agents -->") : text.index("<!-- /section:agents -->")]
    code = re.search(r"```python\n(.*?)```", section, re.S)
    assert code is not None
    claimed = re.search(r"print\(run_simulated\(main\)\)  # (.*)", code.group(1))
    assert claimed is not None
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        exec(compile(code.group(1), "README.md", "exec"), {"__name__": "readme"})
    assert printed.getvalue().strip() == claimed.group(1)
