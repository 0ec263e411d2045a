"""Benchmark of the event half in simulation (cycle counts are exact; rates at 200 MHz).

Per configuration, three cocotb benchmark tests (every output still checked bit-exactly
against the golden model while they run):
  * u_generate_graph (`bench`): sustained cycles per event for a saturating stream
    (back-to-back input beats, tok_ready high) and the latency from an input beat's
    handshake to its EVENT token (idle core; `lat.start` = a segment's first timed beat);
  * u_async_conv (`conv_bench`): cycles per event with back-to-back tokens and the latency
    token in -> token out;
  * the chain u_generate_graph -> u_async_conv -> u_maxpool (rtl/sv/u_event_half.sv,
    `half_bench`): cycles between pool1 memory writes for a saturating input stream, and
    the latency from an isolated input beat's handshake to its pool1 write.
The cadence must equal the configuration's II (15 for the paper's design: 13.3 M events/s
at 200 MHz); the command exits 1 otherwise. --ii 15,8,4 runs every configuration at each
cadence (suffix -ii<N>: banked neighbourhood matrix, N_UNITS = ceil(30 / II)).

    scripts/bench_event_half.py [--sim verilator|icarus] [--configs tiny-32,b-128-100ms]
                                [--ii 15,8,4] [--out out/bench_event_half.json]

The benchmark tests live in the modules' test files and each build comes from the module's
sim_args() (efgcn_tb.cli.module_args, the `make sim` convention), so this runs from tb/cocotb
(scripts/bench_event_half.py starts it there).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from efgcn.nm_schedule import schedule
from efgcn_tb.cli import module_args
from efgcn_tb.runner import ROOT, run
from efgcn_tb.variants import variant


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim", default="verilator", choices=("verilator", "icarus"))
    ap.add_argument("--configs", default="tiny-32,b-128-100ms",
                    help="presets (or test_u_async_conv VARIANTS names)")
    ap.add_argument("--ii", default="",
                    help="cadences to run each configuration at, e.g. 15,8,4 (default: its own)")
    ap.add_argument("--out", default=str(ROOT / "out" / "bench_event_half.json"))
    a = ap.parse_args(argv)

    tmp = ROOT / "sim_build" / "bench"
    tmp.mkdir(parents=True, exist_ok=True)
    results = {"sim": a.sim, "clock_mhz": 200, "configs": []}
    names = [c for c in a.configs.split(",") if c]
    if a.ii:
        names = [n if int(ii) == variant(n)[0].ii else f"{n}-ii{int(ii)}"
                 for n in names for ii in a.ii.split(",") if ii]
    for name in names:
        cfg, _, _ = variant(name)
        row = {"config": name, "II": cfg.ii, "nm_banks": schedule(cfg.ii).banks}
        f = tmp / f"gg-{name}.json"
        f.unlink(missing_ok=True)
        args = module_args("u_generate_graph", cfg.name)
        args["extra_env"] = {"EFGCN_BENCH_OUT": str(f)}      # no test filter but testcase
        run("u_generate_graph", test_module="test_u_generate_graph", sim=a.sim,
            testcase="bench", **args)
        row["u_generate_graph"] = json.loads(f.read_text())
        f = tmp / f"conv-{name}.json"
        f.unlink(missing_ok=True)
        run("u_async_conv", test_module="test_u_async_conv", sim=a.sim, testcase="conv_bench",
            extra_env={"EFGCN_BENCH_OUT": str(f)}, **module_args("u_async_conv", name))
        row["u_async_conv"] = json.loads(f.read_text())
        f = tmp / f"half-{name}.json"
        f.unlink(missing_ok=True)
        run("u_event_half", test_module="test_u_maxpool", sim=a.sim, testcase="half_bench",
            extra_env={"EFGCN_BENCH_OUT": str(f)},
            **module_args("u_maxpool", name, toplevel="u_event_half"))
        row["event_half"] = json.loads(f.read_text())
        results["configs"].append(row)

    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"\nevent half ({a.sim}; cycle counts; M events/s at 200 MHz)")
    print(f"{'config':<19} {'II':>3} {'NB':>2} | {'gg cyc/ev':>9} {'lat':>4} {'lat.start':>9} | "
          f"{'units':>5} {'conv1 cyc/ev':>12} {'lat':>4} | {'chain cyc/ev':>12} "
          f"{'beat->pool1 write':>17} {'Mev/s':>6}")
    bad = []
    for r in results["configs"]:
        g, c, h = r["u_generate_graph"], r["u_async_conv"], r["event_half"]
        print(f"{r['config']:<19} {r['II']:>3} {r['nm_banks']:>2} | "
              f"{g['cycles_per_event']:>9.2f} "
              f"{g['latency_cycles']:>4} {g['latency_cycles_segment_start']:>9} | "
              f"{c['n_units']:>5} {c['cycles_per_event']:>12.2f} {c['latency_cycles']:>4} | "
              f"{h['cycles_per_event']:>12.2f} {h['latency_beat_to_pool1_write']:>17} "
              f"{h['events_per_s_at_200MHz'] / 1e6:>6.2f}")
        if g["cycles_per_event"] != r["II"] or h["cycles_per_event"] != r["II"]:
            bad.append(r["config"])
    print("gg lat: input beat handshake -> EVENT token; lat.start: a segment's first timed beat "
          "(tick by the divider); conv1 lat: token in -> token out; chain: input beat "
          "handshake -> pool1 memory write (idle core)")
    print(f"\nwritten {out}")
    if bad:
        print(f"FAIL: cadence differs from II for {bad}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
