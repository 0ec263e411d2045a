"""Latency of the schedules beyond the paper: -skip, -overlap, -skip-overlap vs the paper's, per preset.

    python scripts/bench_latency.py [--configs s-128-100ms,...] [--schedules skip,overlap,...]
                                    [--cases dense,0.06,0.3,1.35] [--out out/bench_latency]

Per configuration and schedule one Verilator build of efgcn_top (read probes on
u_sync_conv.busy_o) runs the cocotb test `latency_bench` of efgcn_tb.top_bench:
per case one output period from a fresh reset, the last pool1 channel's events sent once the
synchronous half is idle, latency = handshake of the last event -> last beat of its burst
(as scripts/bench_top.py):
  * dense: one event in every pool1 cell in the last two channels (every vertex of every
    sync layer present: the worst case of the skip schedule), sent back to back;
  * <rate> (M events/s): synthetic-dataset events (efgcn.model.synth samples superimposed
    to the rate) over one output period, the last channel paced in real time.
Also per case: busy_o cycles of conv2..5 for the last channel vs the channel period Delta-T,
and the occupancy of each layer's last input channel. Every output beat and prediction is
checked against the golden model while measuring.
The paper schedule's sweeps do not depend on the data (busy = 9*DIM/M*SIZE^2 + 9, asserted
by test_u_sync_conv), so its latency is taken from out/bench_top.json (same definition)
unless `paper` is listed in --schedules. Writes <out>.json (merged with earlier runs, case by
case) and <out>.md, and merges this run's rows into the committed results
docs/results/bench_latency.json (--results; `efgcn plot bench` draws the figures); progress to
stderr.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path

from efgcn.plots import results as R
from efgcn_tb.bench_top import PAPER_MS
from efgcn_tb.runner import ROOT
from efgcn_tb.top_build import run_top

DEFAULT = ["s-128-100ms", "b-128-100ms", "l-128-100ms", "s-256-50ms", "b-256-50ms",
           "l-256-50ms"]
SCHEDULES = ["skip", "overlap", "skip-overlap"]
CASES = ["dense", "0.06", "0.3", "1.35"]


def log(msg: str) -> None:
    print(f"[bench_latency {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def paper_ms(config: str) -> float | None:
    """The paper's PL latency of the preset (a -m<k> variant compares with its preset)."""
    p = PAPER_MS.get(re.sub(r"-m\d+$", "", config))
    return min(p) if isinstance(p, tuple) else p        # the lower value: the harder ratio


def bench_one(config: str, sched: str, cases: list[str], outdir: Path) -> dict:
    name = config if sched == "paper" else f"{config}-{sched}"
    path = outdir / f"{name}.json"
    path.unlink(missing_ok=True)
    w0 = time.time()
    run_top(name, "verilator", ["latency_bench"], test_module="efgcn_tb.top_bench",
            probes=True, env={"EFGCN_LAT_BENCH_OUT": str(path.resolve()),
                              "EFGCN_LAT_CASES": ",".join(cases)})
    res = json.loads(path.read_text())
    res.update(base=config, schedule=sched, build_and_run_wall_s=time.time() - w0)
    return res


def paper_rows(configs: list[str], cases: list[str]) -> list[dict]:
    """Paper-schedule entries from out/bench_top.json (data-independent dense sweeps)."""
    f = ROOT / "out" / "bench_top.json"
    if not f.exists():
        return []
    out = []
    for r in json.loads(f.read_text())["results"]:
        if r["config"] in configs and r["sim"] == "verilator":
            out.append({"base": r["config"], "schedule": "paper", "config": r["config"],
                        "source": "out/bench_top.json",
                        "cases": [{"case": c, "latency_cycles": r["latency_cycles"],
                                   "latency_ms": r["latency_ms"],
                                   "busy_last_channel": r["busy_last_channel"],
                                   "budget_cycles": r["budget_cycles"]} for c in cases]})
    return out


def table(results: list[dict], cases: list[str]) -> str:
    head = "| config | schedule | " + " | ".join(
        f"{c} [ms] | x paper" for c in cases) + " | paper PL [ms] |"
    rows = [head, "|" + "---|" * (3 + 2 * len(cases))]
    order = {s: i for i, s in enumerate(["paper", *SCHEDULES])}
    results = sorted(results, key=lambda r: (DEFAULT.index(r["base"]) if r["base"] in DEFAULT
                                             else 99, order.get(r["schedule"], 9)))
    for r in results:
        p = paper_ms(r["base"])
        by = {c["case"]: c for c in r["cases"]}
        cells = []
        for c in cases:
            if c in by:
                ms = by[c]["latency_ms"]
                cells.append(f"{ms:.3f} | {ms / p:.2f}" if p else f"{ms:.3f} | -")
            else:
                cells.append("- | -")
        rows.append(f"| {r['base']} | {r['schedule']} | " + " | ".join(cells) +
                    f" | {p if p is not None else '-'} |")
    rows += ["", "'-': not run. Without skip every sweep is dense, so `overlap` does not depend on "
             "the data (measured for s/b-128: all three rates equal, 4 % below dense, where the "
             "back-to-back dense input adds input-FIFO drain); `skip` on a dense channel costs "
             "exactly the paper schedule's cycles (same busy below; its dense latency is 1-2 % "
             "above the bench_top paper figure only by that input drain). Paper-schedule rows: "
             "out/bench_top.json (data-independent sweeps).",
             "", "Dense case: busy cycles of the last channel per layer vs Delta-T (cycles); with "
             "overlap a consumer's busy window starts with its producer's sweep, so it can exceed "
             "Delta-T by the row lag without any overrun (test_efgcn_top_dense_budget: two dense "
             "periods in real time, no overrun)", "",
             "| config | schedule | conv2 | conv3 | conv4 | conv5 | max load |",
             "|---|---|---|---|---|---|---|"]
    for r in results:
        d = {c["case"]: c for c in r["cases"]}.get("dense")
        if not d:
            continue
        cells, load = [], 0.0
        for lyr in ("conv2", "conv3", "conv4", "conv5"):
            b, bud = d["busy_last_channel"][lyr], d["budget_cycles"][lyr]
            cells.append(f"{b:,} / {bud:,}" if b is not None else "-")
            if b is not None:
                load = max(load, b / bud)
        rows.append(f"| {r['base']} | {r['schedule']} | " + " | ".join(cells) +
                    f" | {load:.1%} |")
    rows += ["", "Occupancy of each layer's last input channel (present vertices / SIZE^2)", "",
             "| config | case | conv2 | conv3 | conv4 | conv5 |", "|---|---|---|---|---|---|"]
    seen = set()
    for r in results:
        for c in r["cases"]:
            if "occupancy" in c and (r["base"], c["case"]) not in seen:
                seen.add((r["base"], c["case"]))
                o = c["occupancy"]
                rows.append(f"| {r['base']} | {c['case']} | " + " | ".join(
                    f"{o[k]:.1%}" for k in ("conv2", "conv3", "conv4", "conv5")) + " |")
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", default=",".join(DEFAULT))
    ap.add_argument("--schedules", default=",".join(SCHEDULES))
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--out", default=str(ROOT / "out" / "bench_latency"))
    ap.add_argument("--results", default=str(ROOT / R.RESULTS_DIR / R.LATENCY),
                    help="committed results file this run's rows are merged into ('' for none)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    outdir = out.parent / (out.name + "_runs")
    outdir.mkdir(parents=True, exist_ok=True)
    configs = [c for c in a.configs.split(",") if c]
    cases = [c for c in a.cases.split(",") if c]
    prev = out.with_suffix(".json")
    old = json.loads(prev.read_text())["results"] if prev.exists() else []
    results = []
    jobs = [(c, s) for c in configs for s in a.schedules.split(",") if s]
    for i, (config, sched) in enumerate(jobs, 1):
        log(f"({i}/{len(jobs)}) {config} {sched} ...")
        r = bench_one(config, sched, cases, outdir)
        log(f"{config} {sched}: " + ", ".join(f"{c['case']} {c['latency_ms']:.3f} ms"
                                             for c in r["cases"]) +
            f" ({r['build_and_run_wall_s']:.0f} s)")
        for o in old:                   # keep earlier cases of this entry not rerun now
            if (o["base"], o["schedule"]) == (config, sched):
                mine = {c["case"] for c in r["cases"]}
                r["cases"] = [c for c in o["cases"] if c["case"] not in mine] + r["cases"]
        results.append(r)
        key = {(x["base"], x["schedule"]) for x in results}
        keep = [o for o in old if (o["base"], o["schedule"]) not in key]
        prev.write_text(json.dumps({"results": keep + results}, indent=2))
    allres = json.loads(prev.read_text())["results"] if prev.exists() else []
    if "paper" not in a.schedules.split(","):
        have = {(r["base"], r["schedule"]) for r in allres}
        allres += [p for p in paper_rows(sorted({r["base"] for r in allres} | set(configs)),
                                         CASES) if (p["base"], "paper") not in have]
        prev.write_text(json.dumps({"results": allres}, indent=2))
    md = table(allres, CASES)
    print(md)
    out.with_suffix(".md").write_text(md + "\n")
    if a.results:
        run = f"{time.strftime('%Y-%m-%d')}, python scripts/bench_latency.py " + " ".join(
            sys.argv[1:] if argv is None else argv)
        log(f"written {R.update(a.results, 'bench_latency', R.latency_rows(results, run.strip()))}")
    log(f"written {prev} and {out.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
