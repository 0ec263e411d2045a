"""Simulation speed of the whole core: native harness (per Verilator flag set) vs cocotb, on
one stream, in one run (scripts/bench_native.py is the command line).

Every run is also compared with the golden model beat for beat (a fast wrong simulation is
no figure). Cycles/s = simulated cycles / wall seconds of the simulation process alone
(build excluded, reported separately). The machine's load is not controlled: compare the
figures of one run with each other (the ratios), not across runs.
"""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

# (name, Verilator flags): each adds to or changes the one before it; no variant traces
# (no --trace: tracing is off in every build).
VARIANTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("plain", ()),
    ("-O3", ("-O3",)),
    ("-O3 x-fast", ("-O3", "--x-assign", "fast", "--x-initial", "fast")),
    ("-O3 x-fast -CFLAGS -O2", ("-O3", "--x-assign", "fast", "--x-initial", "fast",
                                "-CFLAGS", "-O2")),
    ("-O3 x-fast -CFLAGS -O3", ("-O3", "--x-assign", "fast", "--x-initial", "fast",
                                "-CFLAGS", "-O3")),
    ("-O3 x-fast -CFLAGS -O2 --output-split 20000",
     ("-O3", "--x-assign", "fast", "--x-initial", "fast", "-CFLAGS", "-O2",
      "--output-split", "20000")),
    ("-O3 x-fast -CFLAGS -O2 --threads 2",
     ("-O3", "--x-assign", "fast", "--x-initial", "fast", "-CFLAGS", "-O2", "--threads", "2")),
    ("-O3 x-fast -CFLAGS -O3 -march=native",
     ("-O3", "--x-assign", "fast", "--x-initial", "fast", "-CFLAGS", "-O3", "-CFLAGS",
      "-march=native")),
)


def bench_stream(cfg, events: int, windows: float, seed: int = 3) -> np.ndarray:
    """efgcn.bench.synthetic_events over `windows` windows, then a RESET (flush)."""
    from efgcn.bench import synthetic_events
    from efgcn.golden import packing
    ev = synthetic_events(cfg, events, seed=seed,
                          rate_hz=events / (windows * cfg.time_window_us * 1e-6))
    return np.concatenate([packing.pack_events(ev),
                           packing.pack_input([packing.KIND_RESET], [0], [0], [0], [0])])


def load_note() -> str:
    la = os.getloadavg()
    return f"load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f} on {os.cpu_count()} CPUs"


def run_bench(config: str = "b-128-100ms", events: int = 1500, windows: float = 0.26,
              variants=VARIANTS, cocotb: bool = True, out: Path | None = None,
              log=print, passes: int = 1) -> dict:
    """Build every variant, then run each `passes` times in turn (pass 2 on: cached builds,
    interleaved runs, so a change of the machine's load hits all variants alike); then the
    cocotb path once on the same stream. Rows: one per variant and pass."""
    from efgcn.config import get_config
    from efgcn.golden import pipeline
    from efgcn.golden.quant import random_params
    from efgcn.sim import build as B
    from efgcn.sim import native
    cfg = get_config(config)
    qp = random_params(cfg, 1)
    beats = bench_stream(cfg, events, windows)
    gold = pipeline.run(cfg, qp, beats=beats)
    expected = list(gold.output_beats())
    res = {"config": config, "events": events, "windows": windows, "beats": int(len(beats)),
           "grids": len(expected), "started": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
           "verilator": B.verilator_version(), "native": [], "cocotb": None}
    hw = B.hw_sources(cfg, qp)

    def save():
        if out:
            Path(out).parent.mkdir(parents=True, exist_ok=True)
            Path(out).write_text(json.dumps(res, indent=2))

    for name, flags in [v for _ in range(passes) for v in variants]:
        log(f"[bench_native] {name}: building ({load_note()})")
        nb = B.build(hw, flags)
        log(f"[bench_native] {name}: build {nb.build_s:.0f} s{' (cached)' if nb.cached else ''}; "
            f"running ({load_note()})")
        r = native.run(cfg, qp, beats, native_build=nb)
        diffs = native.compare_beats(expected, r.bursts)
        row = {"variant": name, "flags": list(flags), "build_s": nb.build_s, "cached": nb.cached,
               "cycles": r.cycles, "wall_s": r.wall_s, "cycles_per_s": r.cycles_per_s,
               "bit_exact": not diffs, "load": load_note()}
        res["native"].append(row)
        log(f"[bench_native] {name}: {r.cycles:,} cycles in {r.wall_s:.1f} s = "
            f"{r.cycles_per_s:,.0f} cycles/s, {'bit-exact' if not diffs else diffs[0]}")
        save()
    if cocotb:
        from efgcn.sim.cocotb_path import run_cocotb
        log(f"[bench_native] cocotb: building and running ({load_note()})")
        c = run_cocotb(cfg, qp, beats)
        diffs = native.compare_beats(expected, c.bursts)
        res["cocotb"] = {"cycles": c.cycles, "wall_s": c.wall_s, "cycles_per_s": c.cycles_per_s,
                         "build_s": c.build_s, "bit_exact": not diffs, "load": load_note()}
        best = max(res["native"], key=lambda r: r["cycles_per_s"] if r["bit_exact"] else 0)
        res["best_native"] = best["variant"]
        res["ratio_best_native_to_cocotb"] = best["cycles_per_s"] / c.cycles_per_s
        log(f"[bench_native] cocotb: {c.cycles:,} cycles in {c.wall_s:.1f} s = "
            f"{c.cycles_per_s:,.0f} cycles/s; best native ({best['variant']}) / cocotb = "
            f"{res['ratio_best_native_to_cocotb']:.1f}x")
    save()
    return res


def table(res: dict) -> str:
    rows = ["| path | flags | build [s] | cycles | wall [s] | cycles/s | exact |",
            "|---|---|---|---|---|---|---|"]
    for r in res["native"]:
        rows.append(f"| native | {r['variant']} | {r['build_s']:.0f} | {r['cycles']:,} | "
                    f"{r['wall_s']:.1f} | {r['cycles_per_s']:,.0f} | {r['bit_exact']} |")
    c = res.get("cocotb")
    if c:
        rows.append(f"| cocotb | {' '.join(c.get('flags', [])) or 'test_efgcn_top FAST_ARGS'} | "
                    f"{c['build_s']:.0f} | {c['cycles']:,} | {c['wall_s']:.1f} | "
                    f"{c['cycles_per_s']:,.0f} | {c['bit_exact']} |")
    return "\n".join(rows)
