"""The README's Python example runs as written (python/examples/quickstart.py)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_quickstart_runs():
    p = subprocess.run([sys.executable, str(EXAMPLES / "quickstart.py")], capture_output=True,
                       text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert "learned reward" in p.stdout


def test_readme_shows_the_quickstart():
    readme = (EXAMPLES.parents[1] / "README.md").read_text()
    code = (EXAMPLES / "quickstart.py").read_text()
    body = code.split('"""', 2)[2].strip().splitlines()
    # Every line of the example up to its final print is in the README verbatim.
    for line in body:
        if line.startswith("print("):
            break
        assert line in readme, line
