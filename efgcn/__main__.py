"""`python -m efgcn`: the same entry point as the `efgcn` command."""
import sys

from efgcn.cli import main

sys.exit(main())
