"""docs/api.md is a doctest: every example on the page runs as written. It runs in a fresh
interpreter, so its check that nothing before the PyG section imports torch means something
(other tests in this process import torch)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

DOC = Path(__file__).resolve().parent.parent / "docs" / "api.md"

RUNNER = """
import doctest, sys
r = doctest.testfile(sys.argv[1], module_relative=False, report=True,
                     optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
print(f"{r.attempted} examples, {r.failed} failed")
sys.exit(1 if r.failed or not r.attempted else 0)
"""


def test_api_md_examples_run_as_written():
    r = subprocess.run([sys.executable, "-c", RUNNER, str(DOC)], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert int(r.stdout.split()[-4]) >= 30          # the page's examples, not an empty run
