"""`efgcn board selftest`: the ZCU104 bring-up check (docs/board.md)."""
from __future__ import annotations

import json
import sys


def _selftest(args) -> int:
    from pathlib import Path

    from efgcn import board
    from efgcn.config import get_config
    from efgcn.golden import quant
    from efgcn.runtime import BoardError
    bit = Path(args.bitfile)
    if not bit.is_file():
        raise ValueError(f"{bit}: no such bitstream")
    if not bit.with_suffix(".hwh").is_file():
        raise ValueError(f"{bit.with_suffix('.hwh')}: missing (pynq loads the .hwh beside the "
                         f".bit; make -C vivado bitstream writes both into out/)")
    info = board.build_info(bit)
    name = args.config or info.get("config")
    if not name:
        raise ValueError(f"{bit}: no build_info.json beside it: give --config")
    if args.model:
        from efgcn.bundle import hw_config, load_bundle
        from efgcn.models import resolve
        b = load_bundle(resolve(args.model))
        cfg, _ = hw_config(b, get_config(name))
        params, what = b.params, f"bundle {args.model}"
    else:
        seed = args.seed if args.seed is not None else board.random_seed(info)
        if seed is None:
            raise ValueError(f"{bit}: built from a model bundle (build_info.json "
                             f"random_params 0): give the same --model")
        cfg = get_config(name)
        params, what = quant.random_params(cfg, seed), f"RANDOM seed {seed}"
    try:
        backend = board.open_pynq(str(bit), cfg, params)
        report = board.selftest(backend, cfg, params, what, repeats=args.repeats)
    except BoardError as e:
        print(f"efgcn: error: {e}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps({"bitfile": str(bit), "build_info": info, **report.as_dict()},
                         indent=2))
    else:
        clock = info.get("core_clock_mhz")
        print(f"efgcn board selftest: {bit.name}, core ID and CONFIG match {cfg.name}"
              + (f", core clock {float(clock):.3f} MHz (build_info.json)" if clock else ""))
        for line in board.format_report(report):
            print(line)
    if not report.passed:
        why = (report.differences + report.counter_differences + ["no grid"])[0]
        print(f"efgcn: error: selftest failed: {why}", file=sys.stderr)
        return 1
    return 0


def register(sub) -> None:
    p = sub.add_parser("board", help="the ZCU104 board: bring-up self-test (docs/board.md)")
    s = p.add_subparsers(dest="sub", required=True)
    t = s.add_parser("selftest", help="built-in vectors through the overlay: every output beat "
                                      "against golden, status counters, PS-timer throughput "
                                      "and latency")
    t.add_argument("--bitfile", required=True,
                   help="the overlay .bit (its .hwh and build_info.json beside it)")
    t.add_argument("--config", help="preset (default: build_info.json's)")
    t.add_argument("--model", help="the model bundle the bitstream was built with "
                                   "(default: the random parameters build_info.json names)")
    t.add_argument("--seed", type=int, default=None,
                   help="random-parameter seed (default: build_info.json's)")
    t.add_argument("--repeats", type=int, default=20, help="latency runs (default 20)")
    t.add_argument("--json", action="store_true", help="one JSON object on stdout")
    t.set_defaults(func=_selftest)
