#!/usr/bin/env python3
"""Simulated cycles/s of the whole core, native harness (Verilator flag variants) vs cocotb,
on one b-128-100ms stream in one run (efgcn.sim.speed does the work).

    python scripts/bench_native.py [--config b-128-100ms] [--events 1500] [--windows 0.26]
                                   [--variants 0,3,6] [--passes N] [--no-cocotb]
                                   [--out docs/results/bench_native.json]
    python scripts/bench_native.py --per-preset [--quick] [--presets a,b]
                                   [--out docs/results/bench_native_windows.json]

--per-preset: one whole TIME_WINDOW of every preset (wall time per window), through efgcn
sim's profile-guided build (--quick: the tests' build).
"""
from __future__ import annotations

import argparse

from efgcn.sim import speed


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default="b-128-100ms")
    p.add_argument("--events", type=int, default=1500)
    p.add_argument("--windows", type=float, default=0.26)
    p.add_argument("--variants", default=None,
                   help="comma list of indices into efgcn.sim.speed.VARIANTS (default: all)")
    p.add_argument("--passes", type=int, default=1,
                   help="run every variant this many times, interleaved (builds are cached)")
    p.add_argument("--no-cocotb", action="store_true")
    p.add_argument("--out", default=None,
                   help="default docs/results/bench_native.json (--per-preset: "
                        "docs/results/bench_native_windows.json)")
    p.add_argument("--per-preset", action="store_true")
    p.add_argument("--quick", action="store_true", help="--per-preset with the tests' build")
    p.add_argument("--presets", default=None, help="--per-preset: comma list (default: all)")
    a = p.parse_args()
    if a.per_preset:
        res = speed.run_windows(a.presets.split(",") if a.presets else None, not a.quick,
                                a.out or "docs/results/bench_native_windows.json")
        print(speed.windows_table(res))
        return
    variants = speed.VARIANTS if a.variants is None else \
        tuple(speed.VARIANTS[int(i)] for i in a.variants.split(","))
    res = speed.run_bench(a.config, a.events, a.windows, variants, not a.no_cocotb,
                          a.out or "docs/results/bench_native.json",
                          passes=a.passes)
    print(speed.table(res))
    if res.get("ratio_best_native_to_cocotb"):
        print(f"best native median ({res['best_native']}) / cocotb, per CPU second: "
              f"{res['ratio_best_native_to_cocotb']:.1f}x")


if __name__ == "__main__":
    main()
