#!/usr/bin/env python3
"""Entry point of efgcn_tb.bench_sync_half (see its docstring; --help), run from tb/cocotb
(efgcn_tb.runner.main_in_tb_dir: the benchmark tests are in the modules' test files)."""
import sys

from efgcn_tb.runner import main_in_tb_dir

if __name__ == "__main__":
    sys.exit(main_in_tb_dir("efgcn_tb.bench_sync_half", sys.argv[1:]))
