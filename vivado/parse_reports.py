#!/usr/bin/env python3
"""Entry point of efgcn.hw.vivado_reports: Vivado reports -> JSON and the timing gate (--help)."""
import sys

from efgcn.hw.vivado_reports import main

if __name__ == "__main__":
    sys.exit(main())
