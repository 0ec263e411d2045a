#!/usr/bin/env python3
"""Resource estimates without Vivado: `efgcn estimate` (efgcn.hw.estimate), kept as a script."""
import sys

from efgcn.hw.estimate import main

if __name__ == "__main__":
    sys.exit(main())
