"""`efgcn estimate`: resource estimates without Vivado (yosys per RTL module, efgcn.hw.estimate)."""
from __future__ import annotations

import argparse


def _estimate(args) -> int:
    from efgcn.hw.estimate import run
    return run(args)


def register(sub) -> None:
    from efgcn.hw.estimate import __doc__ as doc
    from efgcn.hw.estimate import add_arguments
    p = sub.add_parser("estimate", help="resource estimates without Vivado: yosys synth_xilinx "
                                        "per RTL module, next to the paper's numbers",
                       description=doc.split("\n\n")[0],
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(p)
    p.set_defaults(func=_estimate)
