"""Simulation speed of the whole core: native harness (per Verilator flag set) vs cocotb, on
one stream, in one run (scripts/bench_native.py is the command line).

Every run is also compared with the golden model beat for beat (a fast wrong simulation is
no figure). Cycles/s = simulated cycles / seconds of the simulation process alone (build
excluded, reported separately), both per wall second and per CPU second of that process
(the CPU figure is what one core gives; the wall figure also pays for a loaded machine).
The machine's load is not controlled: compare the figures of one run with each other (the
ratios to cocotb on the same stream), not across runs.
"""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from efgcn.sim.build import DEFAULT_FLAGS, QUICK_FLAGS

# (name, Verilator flags, PGO, compiler): each adds to or changes the one before it; no
# variant traces (no --trace: tracing is off in every build). PGO: efgcn.sim.pgo's two-pass
# build. Compiler: "gcc" or "clang" (efgcn.sim.build.compiler()).
_X = ("-O3", "--x-assign", "fast", "--x-initial", "fast")
VARIANTS: tuple[tuple[str, tuple[str, ...], bool, str], ...] = (
    ("quick (tests), gcc", QUICK_FLAGS, False, "gcc"),
    ("plain, gcc", (), False, "gcc"),
    ("-O3, gcc", ("-O3",), False, "gcc"),
    ("-O3 x-fast, gcc", _X, False, "gcc"),
    ("-O3 x-fast -CFLAGS -O2, gcc", _X + ("-CFLAGS", "-O2"), False, "gcc"),
    ("-O3 x-fast -CFLAGS -O3, gcc", DEFAULT_FLAGS, False, "gcc"),
    ("-O3 x-fast -CFLAGS -O2 --output-split 20000, gcc",
     _X + ("-CFLAGS", "-O2", "--output-split", "20000"), False, "gcc"),
    ("-O3 x-fast -CFLAGS -O2 --threads 2, gcc", _X + ("-CFLAGS", "-O2", "--threads", "2"),
     False, "gcc"),
    ("-O3 x-fast -CFLAGS -O3 -march=native, gcc", DEFAULT_FLAGS + ("-CFLAGS", "-march=native"),
     False, "gcc"),
    ("-O3 x-fast -CFLAGS -O3 + PGO, gcc", DEFAULT_FLAGS, True, "gcc"),
    ("quick (tests), clang", QUICK_FLAGS, False, "clang"),
    ("-O3 x-fast -CFLAGS -O3, clang", DEFAULT_FLAGS, False, "clang"),
    ("-O3 x-fast -CFLAGS -O3 + PGO, clang (efgcn sim's default)", DEFAULT_FLAGS, True, "clang"),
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
    from efgcn.sim import native, pgo
    cfg = get_config(config)
    qp = random_params(cfg, 1)
    beats = bench_stream(cfg, events, windows)
    gold = pipeline.run(cfg, qp, beats=beats)
    expected = list(gold.output_beats())
    res = {"config": config, "events": events, "windows": windows, "beats": int(len(beats)),
           "grids": len(expected), "started": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
           "verilator": B.verilator_version(), "native": [], "cocotb": None,
           "measured": f"{time.strftime('%Y-%m-%d')}, python scripts/bench_native.py "
                       f"--config {config} --events {events} --windows {windows}"
                       f"{'' if cocotb else ' --no-cocotb'} ({load_note()} at the start)"}
    hw = B.hw_sources(cfg, qp)
    had_cxx = os.environ.get("EFGCN_CXX")

    def save():
        if out:
            Path(out).parent.mkdir(parents=True, exist_ok=True)
            Path(out).write_text(json.dumps(res, indent=2))

    for name, flags, use_pgo, cxx in [v for _ in range(passes) for v in variants]:
        log(f"[bench_native] {name}: building ({load_note()})")
        os.environ["EFGCN_CXX"] = cxx
        try:
            nb = pgo.build(cfg, qp, flags) if use_pgo else B.build(hw, flags)
        finally:
            if had_cxx is None:
                del os.environ["EFGCN_CXX"]
            else:
                os.environ["EFGCN_CXX"] = had_cxx
        log(f"[bench_native] {name}: build {nb.build_s:.0f} s{' (cached)' if nb.cached else ''}; "
            f"running ({load_note()})")
        r = native.run(cfg, qp, beats, native_build=nb)
        diffs = native.compare_beats(expected, r.bursts)
        row = {"variant": name, "flags": list(flags), "pgo": use_pgo, "compiler": nb.compiler,
               "build_s": nb.build_s,
               "cached": nb.cached,
               "cycles": r.cycles, "wall_s": r.wall_s, "cpu_s": r.cpu_s,
               "cycles_per_s": r.cycles_per_s, "cycles_per_cpu_s": r.cycles_per_cpu_s,
               "bit_exact": not diffs, "load": load_note()}
        res["native"].append(row)
        log(f"[bench_native] {name}: {r.cycles:,} cycles in {r.wall_s:.1f} s wall, "
            f"{r.cpu_s:.1f} s CPU = {r.cycles_per_s:,.0f} cycles/s wall, "
            f"{r.cycles_per_cpu_s:,.0f} per CPU s, {'bit-exact' if not diffs else diffs[0]}")
        save()
    summarise(res)
    if cocotb:
        from efgcn.sim.cocotb_path import run_cocotb
        log(f"[bench_native] cocotb: building and running ({load_note()})")
        c = run_cocotb(cfg, qp, beats)
        diffs = native.compare_beats(expected, c.bursts)
        res["cocotb"] = {"cycles": c.cycles, "wall_s": c.wall_s, "cpu_s": c.cpu_s,
                         "cycles_per_s": c.cycles_per_s, "cycles_per_cpu_s": c.cycles_per_cpu_s,
                         "build_s": c.build_s, "bit_exact": not diffs, "load": load_note()}
        for r in res["native"]:                       # same stream, same run
            r["ratio_to_cocotb"] = r["cycles_per_s"] / c.cycles_per_s
            r["ratio_to_cocotb_cpu"] = r["cycles_per_cpu_s"] / c.cycles_per_cpu_s
        summarise(res)
        best = {"variant": res["best_native"],
                "ratio_to_cocotb_cpu": res["ratio_best_native_to_cocotb"]}
        log(f"[bench_native] cocotb: {c.cycles:,} cycles in {c.wall_s:.1f} s wall = "
            f"{c.cycles_per_s:,.0f} cycles/s, {c.cycles_per_cpu_s:,.0f} per CPU s (start-up "
            f"included); best native ({best['variant']}) / cocotb = "
            f"{res['ratio_best_native_to_cocotb']:.1f}x per CPU s")
    save()
    return res


def summarise(res: dict) -> None:
    """Per variant the median cycles/CPU s over its passes (exact runs only); the best median
    and its ratio to cocotb's cycles/CPU s on the same stream."""
    by: dict[str, list[float]] = {}
    for r in res["native"]:
        if r["bit_exact"]:
            by.setdefault(r["variant"], []).append(r["cycles_per_cpu_s"])
    res["median_cycles_per_cpu_s"] = {k: float(np.median(v)) for k, v in by.items()}
    if res["median_cycles_per_cpu_s"]:
        best = max(res["median_cycles_per_cpu_s"], key=res["median_cycles_per_cpu_s"].get)
        res["best_native"] = best
        if res.get("cocotb"):
            res["ratio_best_native_to_cocotb"] = (res["median_cycles_per_cpu_s"][best]
                                                  / res["cocotb"]["cycles_per_cpu_s"])


def table(res: dict) -> str:
    rows = ["| path | flags | build [s] | cycles | wall [s] | CPU [s] | cycles/s wall | "
            "cycles/CPU s | vs cocotb (CPU) | exact |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["native"]:
        ratio = f"{r['ratio_to_cocotb_cpu']:.1f}x" if "ratio_to_cocotb_cpu" in r else "-"
        rows.append(f"| native | {r['variant']} | {r['build_s']:.0f} | {r['cycles']:,} | "
                    f"{r['wall_s']:.1f} | {r.get('cpu_s', 0):.1f} | {r['cycles_per_s']:,.0f} | "
                    f"{r.get('cycles_per_cpu_s', 0):,.0f} | {ratio} | {r['bit_exact']} |")
    med = res.get("median_cycles_per_cpu_s", {})
    if len(med) < len(res["native"]):
        rows.append("| median over passes, cycles/CPU s: " + "; ".join(
            f"{k} {v:,.0f}" for k, v in med.items()) + " |||||||||")
    c = res.get("cocotb")
    if c:
        rows.append(f"| cocotb | efgcn.sim.cocotb_path COCOTB_FLAGS | {c['build_s']:.0f} | "
                    f"{c['cycles']:,} | {c['wall_s']:.1f} | {c.get('cpu_s', 0):.1f} | "
                    f"{c['cycles_per_s']:,.0f} | {c.get('cycles_per_cpu_s', 0):,.0f} | 1.0x | "
                    f"{c['bit_exact']} |")
    return "\n".join(rows)


def run_windows(presets=None, use_pgo: bool = True, out: Path | None = None,
                log=print) -> dict:
    """One whole TIME_WINDOW per preset (efgcn.sim.streams.WINDOW_RATE_HZ: synthetic-dataset
    events at a paper rate, then a flush), at full input speed, through the native build
    (profile-guided: efgcn sim's default; else the tests' quick flags), checked against
    golden: simulated cycles, wall and CPU seconds of the run, build seconds apart."""
    from efgcn.config import get_config
    from efgcn.golden import pipeline
    from efgcn.golden.quant import random_params
    from efgcn.sim import build as B
    from efgcn.sim import native, pgo, streams
    names = list(presets or streams.WINDOW_RATE_HZ)
    res = {"build": "pgo (efgcn sim default)" if use_pgo else "quick (tests)",
           "compiler": B.compiler(), "verilator": B.verilator_version(), "rows": [],
           "measured": f"{time.strftime('%Y-%m-%d')}, python scripts/bench_native.py "
                       f"--per-preset{'' if use_pgo else ' --quick'} ({load_note()} at the "
                       f"start)"}
    for name in names:
        cfg = get_config(name)
        qp = random_params(cfg, 1)
        rate = streams.WINDOW_RATE_HZ[name]
        ev = streams.realistic_events(cfg, rate, windows=1, seed=11)
        beats = streams.with_flush(cfg, ev)
        log(f"[bench_native] {name}: building ({load_note()})")
        nb = pgo.build(cfg, qp) if use_pgo else B.build(B.hw_sources(cfg, qp), B.QUICK_FLAGS)
        r = native.run(cfg, qp, beats, native_build=nb)
        gold = pipeline.run(cfg, qp, beats=beats)
        exact = not native.compare_beats(list(gold.output_beats()), r.bursts)
        row = {"config": name, "rate_hz": rate, "events": int(len(ev)),
               "window_ms": cfg.time_window_us / 1e3, "cycles": r.cycles,
               "wall_s": r.wall_s, "cpu_s": r.cpu_s, "cycles_per_s": r.cycles_per_s,
               "build_s": nb.build_s, "cached": nb.cached, "grids": len(r.bursts),
               "bit_exact": exact, "load": load_note()}
        res["rows"].append(row)
        log(f"[bench_native] {name}: {len(ev):,} events, {r.cycles:,} cycles in "
            f"{r.wall_s:.1f} s ({r.cycles_per_s:,.0f} cycles/s), build {nb.build_s:.0f} s, "
            f"{'bit-exact' if exact else 'MISMATCH'}")
        if out:
            Path(out).parent.mkdir(parents=True, exist_ok=True)
            Path(out).write_text(json.dumps(res, indent=2))
    return res


def windows_table(res: dict) -> str:
    rows = ["| preset | rate [M ev/s] | events | window [ms] | cycles | wall [s] | cycles/s | "
            "build [s] | exact |", "|---|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        rows.append(f"| {r['config']} | {r['rate_hz'] / 1e6:g} | {r['events']:,} | "
                    f"{r['window_ms']:g} | {r['cycles']:,} | {r['wall_s']:.1f} | "
                    f"{r['cycles_per_s']:,.0f} | {r['build_s']:.0f} | {r['bit_exact']} |")
    return "\n".join(rows)
