#!/usr/bin/env python3
"""Entry point of efgcn_tb.bench_sync_half (see its docstring; --help). It runs from tb/cocotb, as
`make sim` runs the tests: the benchmark tests are in the modules' test files, which cocotb
imports by name there."""
import subprocess
import sys
from pathlib import Path

from efgcn_tb.runner import TB_DIR

argv = sys.argv[1:]
for i, arg in enumerate(argv):                    # --out is relative to the caller's folder
    if arg.startswith("--out="):
        argv[i] = "--out=" + str(Path(arg[6:]).resolve())
    elif i and argv[i - 1] == "--out":
        argv[i] = str(Path(arg).resolve())
sys.exit(subprocess.call([sys.executable, "-m", "efgcn_tb.bench_sync_half", *argv], cwd=TB_DIR))
