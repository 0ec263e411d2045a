"""Benchmark of the synchronous half in simulation: cycles per temporal channel of every sync
layer (conv2..conv5) of each preset, measured on the RTL (u_sync_conv behind its
feature_mem, full-size, the preset's own m), next to the channel period (the budget ΔT in
cycles) and to the paper's numbers (Eq. 8-9 with the paper's m: supplementary "Selection of
parallel multiplication strategy" / main-text Table "multipliers": m = 1 everywhere for
β = 128 / 100 ms, the table's m for β = 256 / 50 ms).

Each preset is one Verilator build of tb/cocotb/test_u_sync_conv.py's harness with the
preset's four layers side by side; the cocotb test conv_bench sends a full channel (every
vertex and adjacency bit) and an empty one to each layer, checks every record against the
golden model, and reports busy_o cycles. The sweep of a channel with a vertex is dense, so
its cost does not depend on the data; an empty channel (its feature_mem block never written,
ch_empty_o) skips the sweep and must cost exactly EMPTY_BUSY = 2 cycles (docs/contracts.md
"Silence").

    scripts/bench_sync_half.py [--sim verilator] [--configs s-128-100ms,b-256-50ms,...]
                               [--out out/bench_sync_half.json]

The build is test_u_sync_conv's sim_args() (efgcn_tb.cli.module_args, the `make sim`
convention), so this runs from tb/cocotb (scripts/bench_sync_half.py starts it there).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from efgcn.cycle_model import EMPTY_CHANNEL_CYCLES
from efgcn_tb.channels import make_config
from efgcn_tb.cli import module_args
from efgcn_tb.runner import ROOT, run

PAPER_CONFIGS = ["s-128-100ms", "b-128-100ms", "l-128-100ms",
                 "s-256-50ms", "b-256-50ms", "l-256-50ms"]
# Paper, Table "multipliers" (β = 256, TIME_WINDOW = 50 ms), conv2..conv5; β = 128 / 100 ms:
# "computing all output feature map elements independently (m = 1) satisfies the throughput".
PAPER_M = {"s-256-50ms": (8, 8, 1, 1), "b-256-50ms": (8, 8, 2, 2), "l-256-50ms": (8, 16, 2, 4)}


def paper_m(name: str) -> tuple[int, ...] | None:
    if name in PAPER_M:
        return PAPER_M[name]
    if name in PAPER_CONFIGS:
        return (1, 1, 1, 1)
    return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim", default="verilator", choices=("verilator", "icarus"))
    ap.add_argument("--configs", default=",".join(PAPER_CONFIGS))
    ap.add_argument("--out", default=str(ROOT / "out" / "bench_sync_half.json"))
    ap.add_argument("--reuse", action="store_true",
                    help="take a config's measurement from out/bench_tmp if it is there")
    a = ap.parse_args(argv)

    tmp = ROOT / "out" / "bench_tmp"
    tmp.mkdir(parents=True, exist_ok=True)
    rows, bad = [], []
    for name in [c for c in a.configs.split(",") if c]:
        cfg = make_config(name)
        f = tmp / f"sync-{name}.json"
        t0 = time.time()
        if not (a.reuse and f.is_file()):
            f.unlink(missing_ok=True)
            args = module_args("u_sync_conv", name)      # = test_u_sync_conv.conv_args(name)
            args["extra_env"]["EFGCN_BENCH_OUT"] = str(f)
            run("u_sync_conv", test_module="test_u_sync_conv", sim=a.sim, testcase="conv_bench",
                **args)
        print(f"{name}: {time.time() - t0:.0f} s (build and run)")
        pm = paper_m(name)
        for r in json.loads(f.read_text()):
            layer = r["layer"]
            full, empty = r["busy_cycles"]
            budget = cfg.delta_t_cycles(layer)
            formula = cfg.sweep_cycles(layer)
            row = {"config": name, "layer": f"conv{layer}", "size": r["size"], "dim": r["dim"],
                   "m": r["m"], "paper_m": pm[layer - 2] if pm else None,
                   "budget_cycles": budget, "eq9_cycles": formula,
                   "paper_eq9_cycles": (cfg.sweep_cycles(layer, pm[layer - 2]) if pm else None),
                   "measured_full": full, "measured_empty": empty,
                   "overhead": full - formula, "load": round(full / budget, 4),
                   "meets_budget": full <= budget, "records_checked": r["records"]}
            rows.append(row)
            if empty != EMPTY_CHANNEL_CYCLES or not row["meets_budget"]:
                bad.append(f"{name} conv{layer}")

    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"sim": a.sim, "clock_mhz": 200, "rows": rows}, indent=2) + "\n")
    print(f"\nsync half, u_sync_conv busy cycles per temporal channel ({a.sim}; 200 MHz)")
    hdr = (f"{'config':<14} {'layer':<6} {'SIZE':>4} {'dim':>4} {'m':>3} {'paper m':>7} "
           f"{'budget dT':>10} {'Eq.9 (paper m)':>14} {'measured':>9} {'+ovh':>5} {'load':>7}")
    print(hdr)
    for r in rows:
        pe = r["paper_eq9_cycles"] if r["paper_eq9_cycles"] is not None else "-"
        print(f"{r['config']:<14} {r['layer']:<6} {r['size']:>4} {r['dim']:>4} {r['m']:>3} "
              f"{str(r['paper_m'] or '-'):>7} {r['budget_cycles']:>10} {pe:>14} "
              f"{r['measured_full']:>9} {r['overhead']:>5} {r['load']:>7.1%}")
    print(f"measured: busy_o cycles of a full channel (an empty one: {EMPTY_CHANNEL_CYCLES}, no "
          "sweep); +ovh: measured - 9*dim/m*SIZE^2 (pipeline drain and the close handshake)")
    print(f"\nwritten {out}")
    if bad:
        print(f"FAIL: over budget, or an empty channel not {EMPTY_CHANNEL_CYCLES} cycles: {bad}",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
