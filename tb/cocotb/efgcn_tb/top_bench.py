"""cocotb measurements of efgcn_top (not checks; each skipped unless its output is named):
`bench` (EFGCN_TOP_BENCH_OUT, scripts/bench_top.py) and `latency_bench`
(EFGCN_LAT_BENCH_OUT, scripts/bench_latency.py). Every grid is still compared with golden.
Run through efgcn_tb.top_build.run_top(..., test_module="efgcn_tb.top_bench")."""
from __future__ import annotations

import os
import time
from pathlib import Path

import cocotb
import numpy as np
from cocotb.triggers import FallingEdge, RisingEdge

from efgcn.golden import packing
from efgcn.sim.streams import advance_to_period_end, dense_events
from efgcn_tb.top_driver import OVERRUNS, TopTB, check_predictions, cycle_budget
from efgcn_tb.top_stimulus import realistic_events


def watch_busy(dut, tb) -> dict[int, list[int]]:
    """Start monitors of conv2..5's busy_o (probes build): per layer the lengths in cycles of
    its busy pulses (one per channel sweep), appended as they end."""
    busy = {lyr: [] for lyr in (2, 3, 4, 5)}

    async def watch(lyr):
        sig = dut.g_stage[lyr].u_stage.g_conv.u_conv.busy_o      # conv<lyr> in efgcn_top's generate
        while True:
            await RisingEdge(sig)
            t0 = tb.now()
            await FallingEdge(sig)
            busy[lyr].append(tb.now() - t0)
    for lyr in busy:
        cocotb.start_soon(watch(lyr))
    return busy


@cocotb.test(skip=os.environ.get("EFGCN_TOP_BENCH_OUT") is None)
async def bench(dut):
    """Not a check but the measurements of scripts/bench_top.py (EFGCN_TOP_BENCH_OUT = JSON):
    sustained cycles per event, latency last event -> last output beat, busy cycles per
    channel per sync layer (u_sync_conv busy_o, needs the probes build), simulation speed.
    Every grid is still compared with the golden model."""
    import json
    tb = TopTB(dut)
    cfg = tb.cfg
    w_start, c_start = time.time(), time.process_time()
    await tb.start()
    cpo = cfg.ticks_per_output // 4
    ch_us = cfg.tick_us * 4
    res = {"config": cfg.name, "ii": cfg.ii, "clock_hz": cfg.clock_hz, "cpo": cpo}
    # -- busy pulses of every sync conv
    busy = watch_busy(dut, tb)

    # -- 1. sustained throughput: events inside one channel, back to back
    n_tp = int(os.environ.get("EFGCN_TOP_BENCH_TP", str(max(600, 2 * cfg.fifo_depth + 400))))
    from efgcn.bench import synthetic_events
    ev = synthetic_events(cfg, n_tp, seed=tb.seed + 71, rate_hz=n_tp / float(ch_us * 0.9) * 1e6)
    tp_beats = packing.pack_events(ev)
    tb.accept_log = []
    w0 = time.time()
    await tb.send(tp_beats)
    acc = np.array(tb.accept_log)
    half = len(acc) // 2
    res["throughput_cycles_per_event"] = float((acc[-1] - acc[half]) / (len(acc) - 1 - half))
    res["throughput_events"] = n_tp
    res["throughput_wall_s"] = time.time() - w0
    tb.accept_log = None
    await tb.reset()                                   # drop that state quickly (rst_i)
    tb.input_stalls = 0
    for lyr in busy:
        busy[lyr].clear()

    # -- 2. latency: one output period; the last channel's events only once the sync half
    #       is idle (as in real time, where each layer finishes within its period)
    n_lat = int(os.environ.get("EFGCN_TOP_BENCH_EVENTS", "1200"))
    per_us = ch_us * cpo
    ev = synthetic_events(cfg, n_lat, seed=tb.seed + 72, rate_hz=n_lat / float(per_us) * 1e6)
    ev = ev[ev["t"] < int(per_us) - 1]
    t_last = int(-(-(ch_us * (cpo - 1)) // 1))         # start of the period's last channel
    early, late = ev[ev["t"] < t_last], ev[ev["t"] >= t_last]
    adv = lambda t: packing.pack_input([packing.KIND_ADVANCE], [t], [0], [0], [0])  # noqa: E731
    part1 = np.concatenate([packing.pack_events(early), adv(t_last)])
    part2 = np.concatenate([packing.pack_events(late), advance_to_period_end(cfg, int(per_us) - 1)])
    beats = np.concatenate([part1, part2])
    run = tb.golden(beats)
    assert len(run.grids) == 1
    tb.expect_run(run)
    w0, c0 = time.time(), tb.now()
    await tb.send(part1)
    for _ in range(10_000):                             # until the sync half is idle
        if await tb.read_reg("STATUS") & 1:
            break
        await tb.cycles(max(2000, cfg.beta ** 2 // 4))
    assert len(tb.bursts) == 0
    tb.accept_log = []
    await tb.send(part2[:-1])
    t_ev = tb.accept_log[-1] if len(late) else tb.now()
    await tb.send(part2[-1:])
    await tb.wait_grids(1, cycle_budget(cfg, beats))
    lat = tb.beat_cycles[-1] - t_ev
    res["latency_cycles"] = int(lat)
    res["latency_ms"] = lat / cfg.clock_hz * 1e3
    res["latency_events"] = int(len(ev))
    await tb.cycles(200)
    check_predictions(cfg, tb.qp, run, tb.bursts)
    cyc, wall = tb.now() - c0, time.time() - w0
    res["busy_cycles"] = {f"conv{lyr}": busy[lyr] for lyr in busy}
    res["busy_last_channel"] = {f"conv{lyr}": (busy[lyr][-1] if busy[lyr] else None)
                                for lyr in busy}
    res["budget_cycles"] = {f"conv{lyr}": cfg.delta_t_cycles(lyr) for lyr in busy}
    res["sweep_cycles"] = {f"conv{lyr}": cfg.sweep_cycles(lyr) for lyr in busy}
    res["m"] = {f"conv{lyr}": cfg.m(lyr) for lyr in busy}
    res["latency_run_cycles"] = int(cyc)
    res["latency_run_wall_s"] = wall
    res["sim_cycles_per_s"] = cyc / wall
    res["sim_events_per_s"] = len(ev) / wall
    res["sim_tp_events_per_s"] = n_tp / res["throughput_wall_s"]
    cnt = await tb.counters()
    res["overruns"] = [cnt[k] for k in OVERRUNS]
    res["total_wall_s"] = time.time() - w_start
    res["total_cpu_s"] = time.process_time() - c_start
    tb.sb.finish()
    Path(os.environ["EFGCN_TOP_BENCH_OUT"]).write_text(json.dumps(res, indent=2))
    tb.log.info("bench %s: %s", cfg.name, res)


@cocotb.test(skip=os.environ.get("EFGCN_LAT_BENCH_OUT") is None)
async def latency_bench(dut):
    """Not a check but scripts/bench_latency.py's measurement (EFGCN_LAT_BENCH_OUT = JSON,
    EFGCN_LAT_CASES = comma list of "dense" and event rates in M events/s): per case one
    output period from a fresh reset, its last pool1 channel's events only once the sync
    half is idle; dense: every pool1 cell hit in the last two channels, sent back to back;
    a rate: realistic_events, the last channel paced in real time. Latency = handshake of
    the last event -> last beat of the burst (the closing ADVANCE right after the last
    event); busy_o cycles of conv2..5 for the last channel (probes build) vs Delta-T, and
    the occupancy (present vertices / SIZE^2) of each layer's last input channel. Every
    beat and prediction is still checked against the golden model."""
    import json
    tb = TopTB(dut)
    cfg = tb.cfg
    cpo = cfg.ticks_per_output // 4
    ch_us = cfg.tick_us * 4
    per_us = ch_us * cpo
    t_last = int(-(-(ch_us * (cpo - 1)) // 1))         # start of the period's last channel
    busy = watch_busy(dut, tb)
    adv = lambda t: packing.pack_input([packing.KIND_ADVANCE], [t], [0], [0], [0])  # noqa: E731
    out = {"config": cfg.name, "skip_empty": cfg.skip_empty, "overlap": cfg.overlap,
           "clock_hz": cfg.clock_hz, "cases": []}
    await tb.start()
    for i, case in enumerate(os.environ.get("EFGCN_LAT_CASES", "dense").split(",")):
        w0 = time.time()
        if i:                                           # a fresh core for every case
            tb.mon.kill()
            await tb.reset()
            tb.cur = []
            tb.mon = cocotb.start_soon(tb._monitor())
        if case == "dense":
            ev = dense_events(cfg, [cpo - 2, cpo - 1], seed=tb.seed + 80)
        else:
            ev = realistic_events(cfg, float(case) * 1e6, seed=tb.seed + 90)
        early, late = ev[ev["t"] < t_last], ev[ev["t"] >= t_last]
        part1 = np.concatenate([packing.pack_events(early), adv(t_last)])
        part2 = packing.pack_events(late)
        close = advance_to_period_end(cfg, int(per_us) - 1)
        beats = np.concatenate([part1, part2, close])
        run = tb.golden(beats)
        assert len(run.grids) == 1
        n0 = len(tb.bursts)
        tb.expect_run(run)
        await tb.send(part1)
        for _ in range(10_000):                         # until the sync half is idle
            if await tb.read_reg("STATUS") & 1:
                break
            await tb.cycles(max(2000, cfg.beta ** 2 // 4))
        assert len(tb.bursts) == n0
        for lyr in busy:
            busy[lyr].clear()
        tb.accept_log = []
        pace = None if case == "dense" or not len(part2) else tb.pace_of(part2)
        await tb.send(part2, pace=pace)
        t_ev = tb.accept_log[-1] if len(part2) else tb.now()
        tb.accept_log = None
        await tb.send(close)
        await tb.wait_grids(n0 + 1, cycle_budget(cfg, beats))
        lat = tb.beat_cycles[-1] - t_ev
        await tb.cycles(200)
        check_predictions(cfg, tb.qp, run, tb.bursts[n0:])
        occ = {}
        for name, chans in (("conv2", run.pool1), ("conv3", run.conv2), ("conv4", run.pool2),
                            ("conv5", run.conv4)):
            a = np.asarray(chans[-1].adj)
            occ[name] = float(np.count_nonzero(a & 16) / a.size)
        out["cases"].append({
            "case": case, "events": int(len(ev)), "events_last_channel": int(len(late)),
            "latency_cycles": int(lat), "latency_ms": lat / cfg.clock_hz * 1e3,
            "busy_last_channel": {f"conv{lyr}": (busy[lyr][-1] if busy[lyr] else None)
                                  for lyr in busy},
            "budget_cycles": {f"conv{lyr}": cfg.delta_t_cycles(lyr) for lyr in busy},
            "sweep_cycles": {f"conv{lyr}": cfg.sweep_cycles(lyr) for lyr in busy},
            "occupancy": occ, "wall_s": time.time() - w0})
        tb.log.info("latency %s %s: %s", cfg.name, case, out["cases"][-1])
        Path(os.environ["EFGCN_LAT_BENCH_OUT"]).write_text(json.dumps(out, indent=2))
    cnt = await tb.counters()
    out["overruns"] = [cnt[k] for k in OVERRUNS]
    tb.sb.finish()
    Path(os.environ["EFGCN_LAT_BENCH_OUT"]).write_text(json.dumps(out, indent=2))
