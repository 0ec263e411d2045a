"""`efgcn` command line: one entry point, one sub-command per job."""
from __future__ import annotations

import argparse
import sys

from efgcn.cli import (bench, bundle, config, data, events, golden, import_reference, run, show,
                       train)

# Order of the groups in `efgcn --help`.
GROUPS = (config, events, golden, bench, run, train, show, data, bundle, import_reference)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="efgcn", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)
    for group in GROUPS:
        group.register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, KeyError, OSError) as exc:
        print(f"efgcn: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
