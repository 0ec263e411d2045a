"""Benchmark of the whole core (efgcn_top) in simulation, per preset, against the paper.

    python scripts/bench_top.py [--configs s-128-100ms,b-128-100ms,...] [--icarus tiny-32]
                                [--out out/bench_top]

Per configuration (Verilator, cocotb test `bench` of efgcn_tb.top_bench, built with
read probes on u_sync_conv.busy_o):
  * sustained throughput: cycles per event with the input stream back to back (the event
    half's cadence, II cycles/event by design), M events/s at the clock;
  * latency: cycles and ms from the handshake of a window's last event to the last beat of
    its output burst, with the synchronous half idle when the last channel starts (as in
    real time, where every layer finishes a channel within its period), next to the paper's
    Table 5 PL latencies;
  * busy cycles per channel of conv2..5 (one busy_o pulse per channel sweep) vs the channel
    period Delta-T in cycles (the budget);
  * simulation speed: simulated cycles and events per wall second (the machine's load is
    not controlled: compare numbers from one run only), build and run wall time.
Icarus runs the same bench for the configurations given with --icarus (small ones: Icarus is
far slower). Every output grid is still checked against the golden model while measuring.
Writes <out>.json, <out>.md (the table, also printed) and merges this run's rows into the
committed results docs/results/bench_top.json (--results; `efgcn plot bench` draws the
figures from it). Progress goes to stderr.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from efgcn.plots import results as R
from efgcn_tb.runner import ROOT
from efgcn_tb.top_build import run_top

# Paper Table 5, PL latency (last event -> features in the PS), ms: ms or (low, high)
PAPER_MS = R.paper_latency_ms(ROOT / R.RESULTS_DIR / R.PAPER)
DEFAULT = ["s-128-100ms", "b-128-100ms", "l-128-100ms", "s-256-50ms", "b-256-50ms",
           "l-256-50ms"]


def log(msg: str) -> None:
    print(f"[bench_top {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def bench_one(config: str, sim: str, outdir: Path, events: int) -> dict:
    path = outdir / f"{config}.{sim}.json"
    path.unlink(missing_ok=True)
    w0 = time.time()
    run_top(config, sim, ["bench"], test_module="efgcn_tb.top_bench",
            probes=(sim == "verilator"),
            env={"EFGCN_TOP_BENCH_OUT": str(path.resolve()),
                 "EFGCN_TOP_BENCH_EVENTS": str(events)})
    res = json.loads(path.read_text())
    res["sim"] = sim
    res["build_and_run_wall_s"] = time.time() - w0
    return res


def paper_str(config: str) -> str:
    p = PAPER_MS.get(config)
    if p is None:
        return "-"
    return f"{p[0]:.2f}-{p[1]:.2f}" if isinstance(p, tuple) else f"{p:.2f}"


def table(results: list[dict]) -> str:
    rows = ["| config | sim | cycles/event | M events/s @200 MHz | latency [cycles] | "
            "latency [ms] | paper PL [ms] | sim cycles/s | sim events/s | wall [s] |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        cpe = r["throughput_cycles_per_event"]
        rows.append(f"| {r['config']} | {r['sim']} | {cpe:.2f} | "
                    f"{r['clock_hz'] / cpe / 1e6:.2f} | {r['latency_cycles']:,} | "
                    f"{r['latency_ms']:.3f} | {paper_str(r['config'])} | "
                    f"{r['sim_cycles_per_s']:,.0f} | {r['sim_events_per_s']:,.0f} | "
                    f"{r['build_and_run_wall_s']:.0f} |")
    rows += ["", "| config | layer | m | busy cycles/channel (last, max) | budget dT [cycles] | "
             "load |", "|---|---|---|---|---|---|"]
    for r in results:
        if r["sim"] != "verilator":
            continue
        for lyr, b in r["busy_cycles"].items():
            last = r["busy_last_channel"][lyr]
            bud = r["budget_cycles"][lyr]
            rows.append(f"| {r['config']} | {lyr} | {r['m'][lyr]} | {last:,} / {max(b):,} | "
                        f"{bud:,} | {last / bud:.1%} |")
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", default=",".join(DEFAULT))
    ap.add_argument("--icarus", default="tiny-32", help="configs also benchmarked on Icarus "
                    "(comma list, '' for none)")
    ap.add_argument("--events", type=int, default=1200, help="events in the latency period")
    ap.add_argument("--out", default=str(ROOT / "out" / "bench_top"))
    ap.add_argument("--results", default=str(ROOT / R.RESULTS_DIR / R.TOP),
                    help="committed results file this run's rows are merged into ('' for none)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    outdir = out.parent / (out.name + "_runs")
    outdir.mkdir(parents=True, exist_ok=True)
    jobs = [(c, "verilator") for c in a.configs.split(",") if c] + \
        [(c, "icarus") for c in a.icarus.split(",") if c]
    results = []
    prev = out.with_suffix(".json")
    old = json.loads(prev.read_text())["results"] if prev.exists() else []
    for i, (config, sim) in enumerate(jobs, 1):
        log(f"({i}/{len(jobs)}) {config} on {sim} ...")
        try:
            r = bench_one(config, sim, outdir, a.events)
        except Exception as e:                       # keep the other configurations
            log(f"{config} on {sim} FAILED: {e}")
            raise
        log(f"{config} on {sim}: latency {r['latency_ms']:.3f} ms, "
            f"{r['throughput_cycles_per_event']:.2f} cycles/event, "
            f"{r['build_and_run_wall_s']:.0f} s")
        results.append(r)
        keep = [o for o in old if (o["config"], o["sim"]) not in
                {(x["config"], x["sim"]) for x in results}]
        prev.write_text(json.dumps({"results": keep + results}, indent=2))
    allres = json.loads(prev.read_text())["results"]
    md = table(allres)
    print(md)
    out.with_suffix(".md").write_text(md + "\n")
    if a.results:
        run = f"{time.strftime('%Y-%m-%d')}, python scripts/bench_top.py " + " ".join(
            sys.argv[1:] if argv is None else argv)
        log(f"written {R.update(a.results, 'bench_top', R.top_rows(results, run.strip()))}")
    log(f"written {prev} and {out.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
