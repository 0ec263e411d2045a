#!/usr/bin/env python3
"""Entry point of efgcn_tb.bench_top (see its docstring; --help)."""
import sys

from efgcn_tb.bench_top import main

if __name__ == "__main__":
    sys.exit(main())
