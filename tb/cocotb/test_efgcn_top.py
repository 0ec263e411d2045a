"""cocotb tests for rtl/sv/efgcn_top.sv: the whole accelerator against the golden model.

Every test streams 64-bit input beats (efgcn.golden.packing) into s_axis and compares every
output burst, beat by beat and bit-exactly, with `efgcn.golden.pipeline.run(...)
.output_beats()` on the same beats; the predictions the integer head makes from the RTL's
grids are compared with the golden `predictions`; the status counters (events in, refusals
per reason, channels closed, grids out, resets) with the golden input stage. Drivers and
monitors are event-driven (Python runs per beat, not per cycle), so the long dense sweeps of
the synchronous layers cost simulator time only.

Tests (cocotb names; the pytest entries at the bottom pick sets per configuration):
  registers          ID, CONFIG, unmapped words, CTRL; X-free outputs after reset (Icarus)
  counters           64-bit counters: CNT_PRESET + CTRL preset crosses 2^32 with real
                     events, the snapshot shadow holds still until the next snapshot,
                     snapshot + clear in one write, clear
  pipeline           random DVS-like stream + context RESET + a synthetic-dataset sample in
                     sample mode (events, ADVANCE(TW), RESET): beats, predictions, counters
  continuous         several windows in real time (paced at the beats' timestamps): a grid
                     and a prediction every TW/4, no overrun (every layer within its budget)
  out_backpressure   m_axis_tready held low for many channel periods, twice: nothing lost,
                     OVERRUN_OUT counts, the sticky flag is set and CTRL clears it
  input_burst        beats back to back, far above the edge-generation cadence: tready drops,
                     nothing is lost (EVENTS_IN exact)
  reset_mid_stream   a context RESET in the middle of an output period, then rst_i asserted
                     with data in flight and a fresh stream that must come out exact
  malformed          malformed kinds, reserved bits, out-of-sensor and backwards beats mixed
                     into a stream: per-reason counters, exact output, no hang
  soak               >= 100 consecutive windows (slow-marked), counters checked at the end
  dense_sustained    every pool1 cell hit in every channel of EFGCN_TOP_DENSE_PERIODS output
                     periods, in real time: exact, and no overrun (the worst-case budget of
                     the -skip / -overlap schedules; test_efgcn_top_dense_budget)
  silence            silent gaps of 1, 10 and 100 windows (ADVANCE steps) and a RESET during
                     silence: exact, each gap's stall within silence_bound (contracts "Silence")
The schedule variants (-skip, -overlap, -skip-overlap: efgcn.config) run the same tests
(test_efgcn_top_schedule). The library parts live in efgcn_tb: the build (top_build), the
testbench (top_driver), the streams (top_stimulus), the benches (top_bench: scripts/bench_top.py,
bench_latency.py) and the debugging aids (top_debug).
"""
from __future__ import annotations

import os
import time

import cocotb
import numpy as np
import pytest
from cocotb.triggers import ReadOnly

from efgcn import regmap
from efgcn.golden import packing, pipeline
from efgcn.hw import rtl_files
from efgcn.sim.streams import advance_to_period_end, dense_events
from efgcn_tb.top_build import build_dir, run_top, top_args
from efgcn_tb.top_driver import (CORE_ID, OVERRUNS, REG, TopTB, check_predictions, cycle_budget,
                                 expected_counters, max_sweep)
from efgcn_tb.top_stimulus import heartbeats, random_stream, reset_beat, synth_sample


# ---- tests ----------------------------------------------------------------------------------
def _skip(name: str) -> bool:
    """EFGCN_TOP_ONLY (comma list) limits the run to the named tests (`make sim` on a paper
    preset uses it: the real-time and soak tests are for the small shapes)."""
    only = os.environ.get("EFGCN_TOP_ONLY")
    return bool(only) and name not in only.split(",")


@cocotb.test(skip=_skip("registers"))
async def registers(dut):
    """ID, CONFIG, counters zero, unmapped words zero; every output and register X-free
    after reset (meaningful on Icarus, 4-state); CTRL write accepted."""
    tb = TopTB(dut)
    tb.bound(200 * (tb.cfg.beta ** 2 // 8) + 16 * regmap.N_WORDS, "register reads, idle wait")
    await tb.reset()
    await tb.cycles(3)
    await ReadOnly()
    for name in ("s_axis_tready", "m_axis_tvalid", "m_axis_tlast", "m_axis_tdata", "reg_rdata_o"):
        v = getattr(dut, name).value
        assert v.is_resolvable, f"{name} = {v} after reset"
    assert int(dut.m_axis_tvalid.value) == 0
    cfg = tb.cfg
    assert await tb.read_reg("ID") == CORE_ID
    assert await tb.read_reg("CONFIG") == (cfg.log2_beta << 28 | cfg.ii << 20 | cfg.dim(5) << 8)
    cnt = await tb.counters()
    assert all(v == 0 for k, v in cnt.items() if k != "STATUS"), cnt
    # unmapped words (the AXI-Lite bridge answers SLVERR there) and CTRL read 0
    for a in [REG["CTRL"], *(w for w in range(regmap.N_WORDS) if not regmap.readable(w))]:
        assert await tb.read_reg(a) == 0, f"word 0x{a:02x}"
    for name in ("CNT_PRESET_LO", "CNT_PRESET_HI"):           # read/write, reset 0
        assert await tb.read_reg(name) == 0
        await tb.write_reg(name, 0xA5A5_0000 | REG[name])
        assert await tb.read_reg(name) == 0xA5A5_0000 | REG[name]
    await tb.write_reg("CTRL", 1)
    # idle comes once the reset clears are over and the quiet time has passed
    for _ in range(200):
        if await tb.read_reg("STATUS") & 1:
            break
        await tb.cycles(cfg.beta ** 2 // 8)
    st = await tb.read_reg("STATUS")
    assert st == 1, f"STATUS {st:03b} after reset, want idle, ready, no error"


@cocotb.test(skip=_skip("counters"))
async def counters(dut):
    """64-bit counters through the real mechanisms: CNT_PRESET + CTRL preset to just below
    2^32, real events cross it (LO/HI words and every counter exact against the golden input
    stage, mod 2^64); the shadow holds still without a snapshot; snapshot + clear in one
    write gives the values before the clear and restarts from 0 with nothing lost; a plain
    clear zeroes live counters and shadow. The events stay inside the first channel (no
    close, no sweep), so this is short on Icarus too."""
    tb = TopTB(dut)
    tb.bound(100 * tb.cfg.ii + 500 + 4 * 200 + 8 * 16 * regmap.N_WORDS, "counter sequence")
    await tb.start()
    cfg = tb.cfg
    start = (1 << 32) - 3
    await tb.write_reg("CNT_PRESET_LO", start & 0xFFFF_FFFF)
    await tb.write_reg("CNT_PRESET_HI", start >> 32)
    await tb.write_reg("CTRL", 1 << regmap.CTRL_PRESET_COUNTERS)
    def counts(d: dict) -> dict:                                # the counters and the flags
        return {k: d[k] for k in (*regmap.COUNTERS, "OVERRUN_FLAGS")}
    base = await tb.counters(snapshot=False)                  # the preset loads the shadow too
    assert all(base[k] == start for k in regmap.COUNTERS), base
    n = 12
    i = np.arange(n)
    beats = packing.pack_input(np.zeros(n, int), 100 + 3 * i, 1 + i % (cfg.sensor_w - 2),
                               2 + 7 * i % (cfg.sensor_h - 3), i % 2)
    run = tb.golden(beats)
    exp = expected_counters(run)
    n_ev = exp["EVENTS_IN"]
    assert n_ev == n and exp["CHANNELS_CLOSED"] == 0 and not run.grids
    await tb.send(beats)
    await tb.cycles(100 * cfg.ii + 500)
    cnt = await tb.counters()
    for k, v in exp.items():
        assert regmap.counter_delta(cnt[k], base[k]) == v, f"{k}: {cnt[k]:#x}"
    assert cnt["EVENTS_IN"] == start + n_ev > 1 << 32 and cnt["OVERRUN_FLAGS"] == 0
    assert await tb.read_reg("EVENTS_IN_HI") == 1
    assert await tb.read_reg("EVENTS_IN_LO") == n_ev - 3
    # no snapshot, no change: the shadow holds while the live counters move on (malformed
    # beats: counted, refused, no output)
    def malformed(k: int) -> np.ndarray:
        return packing.pack_input([packing.KIND_MALFORMED] * k, [0] * k, [1] * k, [1] * k,
                                  [0] * k)
    k1, k2 = 5, 3
    exp2 = expected_counters(tb.golden(np.concatenate([beats, malformed(k1)])))
    assert exp2["REFUSED_MALFORMED"] == expected_counters(run)["REFUSED_MALFORMED"] + k1
    await tb.send(malformed(k1))
    await tb.cycles(200)
    assert counts(await tb.counters(snapshot=False)) == counts(cnt)
    # snapshot + clear in one write: the shadow gets the values before the clear
    await tb.write_reg("CTRL", 1 << regmap.CTRL_SNAPSHOT | 1 << regmap.CTRL_CLEAR_COUNTERS)
    got = await tb.counters(snapshot=False)
    for k, v in exp2.items():
        assert got[k] == start + v, f"{k}: {got[k]:#x}, want {start + v:#x}"
    # ... and the live counters start again from 0
    await tb.send(malformed(k2))
    await tb.cycles(200)
    got = counts(await tb.counters())
    want = {**{k: 0 for k in regmap.COUNTERS}, "REFUSED_MALFORMED": k2, "OVERRUN_FLAGS": 0}
    assert got == want, {k: (got[k], want[k]) for k in want if got[k] != want[k]}
    # a plain clear zeroes the live counters and the shadow
    await tb.write_reg("CTRL", 1 << regmap.CTRL_CLEAR_COUNTERS)
    assert (await tb.counters(snapshot=False))["REFUSED_MALFORMED"] == 0
    assert all(v == 0 for v in counts(await tb.counters()).values())
    # snapshot + clear while counting (a refused beat about every cycle): no count is lost
    # or repeated, the one of the clear's own cycle included
    k3 = 60
    sender = cocotb.start_soon(tb.send(malformed(k3)))
    await tb.cycles(25)
    await tb.write_reg("CTRL", 1 << regmap.CTRL_SNAPSHOT | 1 << regmap.CTRL_CLEAR_COUNTERS)
    before = (await tb.counters(snapshot=False))["REFUSED_MALFORMED"]
    await sender
    await tb.cycles(200)
    after = (await tb.counters())["REFUSED_MALFORMED"]
    assert 0 < before < k3 and before + after == k3, (before, after)
    assert not tb.bursts and not tb.sb.received         # no grid: nothing to score


@cocotb.test(skip=_skip("full_pipeline"))
async def full_pipeline(dut):
    """Random DVS-like stream, a context RESET, a synthetic-dataset sample in sample mode."""
    tb = TopTB(dut)
    await tb.start()
    n = int(os.environ.get("EFGCN_TOP_EVENTS", "1500"))
    periods = os.environ.get("EFGCN_TOP_PERIODS")         # None: 0.6 windows / a whole sample
    parts = []
    for what in os.environ.get("EFGCN_TOP_STIM", "random,sample").split(","):
        if what == "random":
            w = 0.6 if periods is None else (int(periods) - 0.5) / 4
            parts += [random_stream(tb.cfg, n, seed=tb.seed, windows=w)[:-1], reset_beat()]
        elif what == "sample":
            parts.append(synth_sample(tb.cfg, seed=tb.seed, periods=periods and int(periods)))
        else:
            raise ValueError(f"EFGCN_TOP_STIM: unknown part {what!r}")
    beats = np.concatenate(parts)
    run = tb.golden(beats)
    zp5 = tb.qp.layers[4].zp_out
    # A stimulus whose every grid is all zp5 would pass on a design that never computes.
    assert any((g != zp5).any() for _, _, g in run.grids), "stimulus too weak: grids all zp5"
    cnt = await tb.stream_and_check(beats, run=run)
    assert cnt["STATUS"] & 4 == 0, "internal error flag"
    tb.sb.finish()


@cocotb.test(skip=_skip("continuous"))
async def continuous(dut):
    """Several windows paced in real time: every grid and prediction, no overrun."""
    tb = TopTB(dut)
    await tb.start()
    w = float(os.environ.get("EFGCN_TOP_WINDOWS", "3"))
    beats = heartbeats(tb.cfg, random_stream(tb.cfg, int(300 * w), seed=tb.seed + 11, windows=w))
    run = tb.golden(beats)
    assert expected_counters(run)["REFUSED_BACKWARDS"] == 0
    assert len(run.predictions) >= 4 * int(w)
    cnt = await tb.stream_and_check(beats, run=run, pace=tb.pace_of(beats))
    assert all(cnt[k] == 0 for k in OVERRUNS) and cnt["OVERRUN_FLAGS"] == 0, \
        f"real-time stream overran: {[cnt[k] for k in OVERRUNS]}"
    tb.sb.finish()


@cocotb.test(skip=_skip("out_backpressure"))
async def out_backpressure(dut):
    """m_axis_tready held low for ~40 channel periods (twice) while the stream goes on."""
    tb = TopTB(dut)
    await tb.start()
    cfg = tb.cfg
    beats = random_stream(cfg, 1200, seed=tb.seed + 21, windows=4)
    run = tb.golden(beats)
    tb.expect_run(run)
    hold = 40 * max_sweep(cfg)
    tb.held = hold
    tb.bound(cycle_budget(cfg, beats) + 2 * hold + 2000, f"{len(beats)} beats, output held")

    async def holder():
        for _ in range(2):
            await tb.wait_grids(len(tb.bursts) + 1, cycle_budget(cfg, beats))
            tb.hold_ready = True
            await tb.cycles(hold)
            tb.hold_ready = False
            tb.release.set()
    h = cocotb.start_soon(holder())
    tb.out_stall = 0.3
    await tb.send(beats)
    await tb.wait_grids(len(run.grids), cycle_budget(cfg, beats) + 2 * hold)
    await h
    await tb.cycles(2000)
    assert len(tb.bursts) == len(run.grids)
    check_predictions(cfg, tb.qp, run, tb.bursts)
    cnt = await tb.counters()
    exp = expected_counters(run)
    assert all(cnt[k] == v for k, v in exp.items()), (cnt, exp)
    assert cnt["OVERRUN_OUT"] > 0 and cnt["OVERRUN_FLAGS"] & 0x10, cnt
    assert tb.input_stalls > 0, "the held output never back-pressured the input"
    await tb.write_reg("CTRL", 1 << regmap.CTRL_CLEAR_OVERRUN_FLAGS)
    assert await tb.read_reg("OVERRUN_FLAGS") == 0
    assert (await tb.counters())["OVERRUN_OUT"] == cnt["OVERRUN_OUT"]   # counts not cleared
    tb.sb.finish()


@cocotb.test(skip=_skip("input_burst"))
async def input_burst(dut):
    """Events back to back (1 per cycle, cadence II): tready drops, nothing is lost."""
    tb = TopTB(dut)
    await tb.start()
    beats = random_stream(tb.cfg, 3 * tb.cfg.fifo_depth + 200, seed=tb.seed + 31, windows=0.4)
    await tb.stream_and_check(beats)
    assert tb.input_stalls > tb.cfg.fifo_depth, f"only {tb.input_stalls} stalled beats"
    tb.sb.finish()


@cocotb.test(skip=_skip("reset_mid_stream"))
async def reset_mid_stream(dut):
    """A context RESET in the middle of an output period (flush, then a fresh timeline); then
    rst_i with data in flight, and a fresh stream that must come out exact."""
    tb = TopTB(dut)
    await tb.start()
    cfg = tb.cfg
    a = random_stream(cfg, 400, seed=tb.seed + 41, windows=0.6)[:-1]       # no final ADVANCE
    b = random_stream(cfg, 400, seed=tb.seed + 42, windows=0.6)
    beats = np.concatenate([a[: len(a) // 2], reset_beat(), a[len(a) // 2:], b])
    run = tb.golden(beats)
    assert expected_counters(run)["RESETS"] == 1
    await tb.stream_and_check(beats, run=run)
    # hardware reset with beats queued and grids in flight
    tb.mon.kill()
    tb.sb.discard_pending()
    sender = cocotb.start_soon(tb.send(random_stream(cfg, 600, seed=tb.seed + 43)))
    await tb.cycles(3 * max_sweep(cfg) + 600 * cfg.ii // 2)
    sender.kill()
    await tb.reset()
    tb.dut.s_axis_tvalid.value = 0
    tb.dut.m_axis_tready.value = 1
    tb.cur = []
    tb.mon = cocotb.start_soon(tb._monitor())
    n0 = len(tb.bursts)
    cnt0 = await tb.counters()
    assert all(cnt0[k] == 0 for k in expected_counters(run)), cnt0
    c = random_stream(cfg, 500, seed=tb.seed + 44, windows=0.8)
    await tb.stream_and_check(c)
    assert len(tb.bursts) > n0
    tb.sb.finish()


@cocotb.test(skip=_skip("malformed"))
async def malformed(dut):
    """Malformed kind, reserved bits, out-of-sensor and backwards beats inside a stream."""
    tb = TopTB(dut)
    await tb.start()
    cfg = tb.cfg
    rng = np.random.default_rng(tb.seed + 51)
    good = random_stream(cfg, 800, seed=tb.seed + 52, windows=0.8)
    f = packing.unpack_input(good)
    out = []
    for i, w in enumerate(good.tolist()):
        out.append(w)
        if i < 10 or i >= len(good) - 1:
            continue
        r = rng.random()
        t = int(f["t"][i])
        if r < 0.03:
            out.append(int(packing.pack_input([packing.KIND_MALFORMED], [t], [1], [1], [0])[0]))
        elif r < 0.06:
            w2 = int(packing.pack_input([0], [t], [1], [1], [1])[0])
            out.append(w2 | (int(rng.integers(1, 32)) << packing.RSV_SHIFT))
        elif r < 0.09:
            out.append(int(packing.pack_input([0], [t], [cfg.sensor_w + int(rng.integers(0, 9))],
                                              [0], [0])[0]))
        elif r < 0.12:
            back = max(0, t - int(rng.integers(1, cfg.time_window_us)))
            if back < t:
                out.append(int(packing.pack_input([int(rng.integers(0, 2))], [back], [2], [2],
                                                  [0])[0]))
    beats = np.array(out, np.uint64)
    run = tb.golden(beats)
    exp = expected_counters(run)
    assert exp["REFUSED_MALFORMED"] and exp["REFUSED_SENSOR"] and exp["REFUSED_BACKWARDS"]
    await tb.stream_and_check(beats, run=run)
    assert int(dut.s_axis_tready.value) == 1, "input not ready after the stream"
    tb.sb.finish()


@cocotb.test(skip=_skip("no_events"))
async def no_events(dut):
    """Streams without an EVENT (contracts §3), beat for beat and counter for counter with
    golden: nothing sent gives nothing; RESETs on the unstarted core only clear; ADVANCE beats
    alone start the timeline and close empty channels (all-zp_out5 grids); a RESET flushes the
    started period; an ADVANCE alone then a RESET gives the one flushed grid."""
    tb = TopTB(dut)
    await tb.start()
    cfg = tb.cfg
    per = int(cfg.tick_us * cfg.ticks_per_output)
    await tb.cycles(500)
    assert not tb.bursts, "grids from an empty stream"
    adv = [packing.pack_input([packing.KIND_ADVANCE], [t], [0], [0], [0])
           for t in (5 * per + 17, 8 * per + 22, 20 * per + 3)]
    beats = np.concatenate([reset_beat(), reset_beat(), adv[0], adv[1], reset_beat(), adv[2],
                            reset_beat()])
    run = tb.golden(beats)
    zp5 = tb.qp.layers[4].zp_out
    assert [k for _, k, _ in run.grids] == [5, 6, 7, 8, 20]
    assert all((g == zp5).all() for _, _, g in run.grids)
    cnt = await tb.stream_and_check(beats, run=run)
    assert cnt["EVENTS_IN"] == 0 and cnt["RESETS"] == 4
    tb.sb.finish()


@cocotb.test(skip=_skip("sim_speed"))
async def sim_speed(dut):
    """Not a check: simulated cycles per wall second of the design with no Python activity
    (EFGCN_TOP_SPEED_CYCLES idle cycles after reset; the sweeps do not run when idle)."""
    tb = TopTB(dut)
    await tb.reset()
    n = int(os.environ.get("EFGCN_TOP_SPEED_CYCLES", "200000"))
    tb.bound(n, f"{n} idle cycles")
    w0, c0 = time.time(), time.process_time()
    await tb.cycles(n)
    tb.log.info("sim speed: %d idle cycles in %.2f s wall, %.2f s CPU: %.0f cycles/s (CPU)",
                n, time.time() - w0, time.process_time() - c0,
                n / max(time.process_time() - c0, 1e-9))


@cocotb.test(skip=_skip("soak") or os.environ.get("EFGCN_TOP_SKIP_SOAK") == "1")
async def soak(dut):
    """>= 100 consecutive windows (EFGCN_TOP_WINDOWS), one stream, counters at the end."""
    tb = TopTB(dut)
    await tb.start()
    w = int(os.environ.get("EFGCN_TOP_SOAK_WINDOWS", "100"))
    beats = random_stream(tb.cfg, 60 * w, seed=tb.seed + 61, windows=w)
    run = tb.golden(beats)
    assert len(run.grids) >= 4 * w
    await tb.stream_and_check(beats, run=run)
    tb.sb.finish()


# Silence (docs/contracts.md "Silence"): an empty pool1 channel costs every stage O(1)
# cycles (c_e; 3 by design in the FM1 <-> conv2 loop), an empty output grid its 2*dim5 beats
# plus a hand-off (measured 4 at tiny-32 and b-128-100ms). The stages overlap, so a gap of
# n_ch channels and n_g grids leaves after SIL_LAT + max(n_ch*c_e, n_g*(2*dim5 + eps)).
SIL_CH = 4          # c_e with a cycle of margin
SIL_GRID = 5        # eps with a cycle of margin
SIL_LAT = 256       # pipeline latency of the first empty grid (measured 80..144 at tiny-32)


def silence_bound(cfg, n_ch: int, n_grids: int) -> int:
    """Cycles from a silent gap's first beat until its last (empty) grid has left, the core
    idle before it: SIL_LAT, plus the clears of the blocks the data left dirty (one per
    feature memory, FM1 the largest), then the slower of c_e per channel and 2*dim5 + eps
    per grid."""
    clears = 5 * cfg.feature_mem(1)["depth"]
    return SIL_LAT + clears + max(n_ch * SIL_CH, n_grids * (2 * cfg.dim(5) + SIL_GRID))


def _shift(beats: np.ndarray, dt: int) -> np.ndarray:
    """beats with every timed beat (EVENT, ADVANCE) dt us later."""
    f = packing.unpack_input(beats)
    timed = (f["kind"] == packing.KIND_EVENT) | (f["kind"] == packing.KIND_ADVANCE)
    return packing.pack_input(f["kind"], np.where(timed, f["t"] + dt, f["t"]), f["x"], f["y"],
                              f["p"])


def _advance(t: int) -> np.ndarray:
    return packing.pack_input([packing.KIND_ADVANCE], [t], [0], [0], [0])


@cocotb.test(skip=_skip("silence"))
async def silence(dut):
    """Silent gaps after a fully processed data stretch (the core idle): 1 window, 10 windows,
    100 windows as ten ADVANCE steps, and 5 windows ended by a sensor ADVANCE with a context
    RESET right behind it. Every beat bit-exact with golden (the empty grids included) and
    the counters; per gap, from the acceptance of its first beat: the last empty grid of the
    gap (with the RESET: the flush grid) leaves, and every later beat is accepted, within
    silence_bound(channels, grids) (contracts "Silence"). Costs are logged."""
    tb = TopTB(dut)
    await tb.start()
    cfg = tb.cfg
    tw = cfg.time_window_us
    ch_us, per = cfg.tick_us * 4, cfg.tick_us * cfg.ticks_per_output

    def data(seed, t_start):
        b = random_stream(cfg, 150, seed=tb.seed + seed, windows=0.4)[:-1]
        b = _shift(b, t_start - int(packing.unpack_input(b)["t"][0]))
        end = advance_to_period_end(cfg, int(packing.unpack_input(b)["t"][-1]))
        return np.concatenate([b, end]), int(packing.unpack_input(end)["t"][0])

    parts, gaps = [], []                  # gaps: (part index, silent us, channels, grids)
    b, t_a = data(61, 0)
    parts.append(b)
    for seed, gap, steps in ((62, tw, 1), (63, 10 * tw, 1), (64, 100 * tw, 10)):
        t_b = t_a + gap
        steps_b = [_advance(t_a + k * gap // steps) for k in range(1, steps)]
        b, t_end = data(seed, t_b)
        gaps.append((len(parts), gap, int(t_b / ch_us) - int(t_a / ch_us),
                     int(t_b / per) - int(t_a / per)))
        parts.append(np.concatenate([*steps_b, b]))
        t_a = t_end
    t_b = t_a + 5 * tw                    # RESET during silence: flush, then a new timeline
    gaps.append((len(parts), 5 * tw, int(t_b / ch_us) - int(t_a / ch_us),
                 int(t_b / per) - int(t_a / per) + 1))
    parts.append(np.concatenate([_advance(t_b), reset_beat()]))
    parts.append(data(65, t_b + 3 * tw)[0])
    beats = np.concatenate(parts)
    run = tb.golden(beats)
    assert expected_counters(run)["RESETS"] == 1
    zp5 = tb.qp.layers[4].zp_out
    assert any((g != zp5).any() for _, _, g in run.grids), "stimulus too weak: grids all zp5"
    n_grids = [len(tb.golden(np.concatenate(parts[:i + 1])).grids) for i in range(len(parts))]
    assert n_grids[-1] == len(run.grids)
    tb.expect_run(run)
    tb.accept_log = []
    sil = dict((g[0], g) for g in gaps)
    for i, part in enumerate(parts):
        n0, a0 = len(tb.accept_log), len(tb.bursts)
        budget = cycle_budget(cfg, part)
        if i in sil:
            budget += silence_bound(cfg, sil[i][2], sil[i][3])
        tb.held = budget                                        # the input waits that long
        tb.bound(budget + 100 * 500, f"silence part {i}")
        await tb.send(part)
        await tb.wait_grids(n_grids[i], budget)
        if i in sil:
            _, gap, n_ch, n_g = sil[i]
            t0, acc = tb.accept_log[n0], tb.accept_log[n0:]
            done = tb.beat_cycles[a0 + n_g - 1] - t0              # the gap's last grid out
            stall = max(int(x) - int(y) for x, y in zip(acc[1:], acc[:-1]))
            bound = silence_bound(cfg, n_ch, n_g)
            tb.log.info("silence %d us (%d channels, %d grids): its grids out after %d cycles "
                        "(first %d, then %.2f per grid), longest input stall %d (the data "
                        "after it included); bound %d", gap, n_ch, n_g, done,
                        tb.beat_cycles[a0] - t0, (done - tb.beat_cycles[a0] + t0) / (n_g - 1),
                        stall, bound)
            assert done <= bound, f"gap of {n_ch} channels: grids out after {done} cycles > " \
                f"bound {bound}"
            if len(acc) == 2:                                    # ADVANCE, RESET
                assert stall <= bound, f"RESET after the silence waited {stall} > {bound}"
        for _ in range(100):                                    # idle before the next gap
            if await tb.read_reg("STATUS") & 1:
                break
            await tb.cycles(500)
    await tb.cycles(2000)
    assert len(tb.bursts) == len(run.grids), f"{len(tb.bursts)} grids, golden {len(run.grids)}"
    assert not tb.sb.expected and not tb.sb.received
    check_predictions(cfg, tb.qp, run, tb.bursts)
    cnt = await tb.counters()
    for k, v in expected_counters(run).items():
        assert cnt[k] == v, f"{k}: register says {cnt[k]}, golden {v}"
    assert await tb.read_reg("STATUS") & 4 == 0, "internal error flag"
    tb.sb.finish()


@cocotb.test(skip=os.environ.get("EFGCN_TOP_DENSE_PERIODS") is None)
async def dense_sustained(dut):
    """EFGCN_TOP_DENSE_PERIODS output periods in which every pool1 channel has an event in
    every pool1 cell (dense_events), paced in real time: every grid, prediction and counter
    exact, and no overrun (the sync half keeps up with the worst case in steady state)."""
    tb = TopTB(dut)
    await tb.start()
    cfg = tb.cfg
    cpo = cfg.ticks_per_output // 4
    n = int(os.environ["EFGCN_TOP_DENSE_PERIODS"]) * cpo
    ev = dense_events(cfg, list(range(n)), seed=tb.seed + 85)
    beats = np.concatenate([packing.pack_events(ev),
                            advance_to_period_end(cfg, int(ev["t"][-1]))])
    run = tb.golden(beats)
    assert all((np.asarray(c.adj) & 16).all() for c in run.pool2), "pool2 not dense"
    cnt = await tb.stream_and_check(beats, run=run, pace=tb.pace_of(beats))
    assert all(cnt[k] == 0 for k in OVERRUNS) and cnt["OVERRUN_FLAGS"] == 0, \
        f"dense real-time stream overran: {[cnt[k] for k in OVERRUNS]}"
    tb.sb.finish()


# ---- build/run conventions (efgcn_tb.cli and pytest) -----------------------------------------
def sim_args(config: str | None = None) -> dict:
    """`make sim MODULE=efgcn_top [CONFIG=c] [SIM=icarus]`: on the small shapes (default
    tiny-32) every test but the soak; on any other preset the register and full-pipeline
    tests (a random stream, RESET, one synthetic-dataset sample: 5-6 grids)."""
    from efgcn_tb.runner import _tag
    config = config or "tiny-32"
    a = top_args(config)
    a.pop("build_dir")
    # efgcn_tb.cli lets runner.run() pick the build dir: put the weight files there
    for sim in ("verilator", "icarus"):
        for waves in (False, True):
            build_dir(config, sim, 1, tag=None, path=_tag({}, config, waves))
    a["extra_env"]["EFGCN_TOP_SKIP_SOAK"] = "1"
    if not config.startswith("tiny"):
        a["extra_env"]["EFGCN_TOP_ONLY"] = "registers,full_pipeline"
    return a


RELIABILITY = ["registers", "counters", "full_pipeline", "continuous", "out_backpressure",
               "input_burst", "reset_mid_stream", "malformed"]


# One simulator build per configuration: the cases of a configuration run in one call (a
# second call would rebuild the same model, and two xdist workers would share its folder).
# no_events: empty, RESET-only and ADVANCE-only streams, equal to golden. silence: gaps of
# 1, 10 and 100 windows (ADVANCE steps) and a RESET during silence, bit-exact, each gap's
# stall within the stated cycle bound (contracts "Silence").
@pytest.mark.parametrize("config", [
    "tiny-32",
    # tiny-64's shape (dims 16-8-8-16-16) is also covered by the paper presets' runs below
    pytest.param("tiny-64", marks=pytest.mark.slow),
])
def test_efgcn_top_tiny(config):
    """Full pipeline and every reliability case on the small shapes (Verilator); on tiny-32
    also streams without events and silences."""
    run_top(config, "verilator", RELIABILITY + ["no_events", "silence"] if config == "tiny-32"
            else ["registers", "full_pipeline", "continuous"],
            env={"EFGCN_TOP_WINDOWS": "3" if config == "tiny-32" else "2"})


# The schedules run with EFGCN_LONG under cocotb: each is in the u_sync_conv module set, and
# the default suite runs whole windows natively of tiny-32-sparse-overlap, tiny-32-proj,
# tiny-64-proj-sparse-overlap and b-128-100ms-ii4-skip-overlap
# (tests/test_native_regression.py).
@pytest.mark.parametrize("config", [pytest.param("tiny-32-skip", marks=pytest.mark.slow),
                                    pytest.param("tiny-32-overlap", marks=pytest.mark.slow),
                                    pytest.param("tiny-32-skip-overlap", marks=pytest.mark.slow),
                                    pytest.param("tiny-32-sparse-overlap",
                                                 marks=pytest.mark.slow),
                                    pytest.param("tiny-32-proj-sparse-overlap",
                                                 marks=pytest.mark.slow)])
def test_efgcn_top_schedule(config):
    """The latency schedules (efgcn.config skip_empty / skip_offsets / overlap, suffixes -skip,
    -sparse, -overlap): the same full pipeline, real-time and reliability checks as the paper
    schedule, every beat bit-exact with golden (the schedule must not change any result).
    All four run behind EFGCN_LONG; the default suite runs tiny-32-sparse-overlap natively
    (tests/test_native_regression.py: a whole window and the dense real-time case)."""
    extra, env = [], {"EFGCN_TOP_WINDOWS": "2"}
    if config.endswith("-overlap") and config != "tiny-32-overlap":   # silences, dense worst case
        extra, env = ["silence", "dense_sustained"], {**env, "EFGCN_TOP_DENSE_PERIODS": "2"}
    run_top(config, "verilator", ["registers", "full_pipeline", "continuous",
                                  "out_backpressure", "reset_mid_stream", *extra], env=env)


@pytest.mark.slow          # II = 4 runs a whole window natively in the default suite
@pytest.mark.parametrize("config", ["tiny-32-ii4"])
def test_efgcn_top_cadence(config):
    """A faster edge-generation cadence (suffix -ii<N>: banked NM, more conv1
    units): the full pipeline, back-to-back input and reliability checks, every beat
    bit-exact with golden (the cadence must not change any result)."""
    run_top(config, "verilator", ["registers", "full_pipeline", "continuous", "input_burst",
                                  "reset_mid_stream"],
            env={"EFGCN_TOP_WINDOWS": "2"})


@pytest.mark.slow
@pytest.mark.parametrize("config", [
    "s-256-50ms-skip-overlap",          # 94 % load, paper
    "l-128-100ms-sparse-overlap",       # conv3 94 % load, every skip
    "l-128-100ms-overlap",              # conv3 94 % load
    "l-128-100ms-proj-sparse-overlap",  # u_proj_conv, every skip (conv3 34 % load)
])
def test_efgcn_top_dense_budget(config):
    """Worst case of the latency schedules in steady state: every pool1 cell hit in every
    channel of two output periods, paced in real time (cocotb dense_sustained): every beat
    and prediction exact and no overrun anywhere (each layer keeps within its channel
    period although, with overlap, its busy window starts early on its producer's rows).
    The default suite runs it natively on tiny-32-sparse-overlap
    (tests/test_native_regression.py::test_dense_realtime)."""
    run_top(config, "verilator", ["dense_sustained"],
            env={"EFGCN_TOP_DENSE_PERIODS": "2"})


# Paper-size presets under cocotb wait for EFGCN_LONG: the default suite runs every preset at
# full scale natively (a whole window each, tests/test_native_regression.py); cocotb's
# default whole-core runs are the tiny ones (protocol, pauses, schedules, Icarus).
@pytest.mark.parametrize("config,stim", [
    pytest.param("s-128-100ms", "random", marks=pytest.mark.slow),
    pytest.param("b-128-100ms", "sample", marks=pytest.mark.slow),
    pytest.param("l-128-100ms", "random", marks=pytest.mark.slow),
    pytest.param("s-256-50ms", "sample", marks=pytest.mark.slow)])
def test_efgcn_top_preset(config, stim):
    """Full pipeline on the paper's configurations, one output period each (the dense sweeps
    make a grid cost 8-16 channel sweeps): a random DVS-like stream or the first period of a
    synthetic-dataset sample, then RESET; every beat, the prediction, every counter."""
    run_top(config, "verilator", ["registers", "full_pipeline"],
            env={"EFGCN_TOP_EVENTS": "400", "EFGCN_TOP_PERIODS": "1", "EFGCN_TOP_STIM": stim})


@pytest.mark.icarus
@pytest.mark.parametrize("config", ["tiny-32", "tiny-32-skip-overlap"])
def test_efgcn_top_icarus_short(config):
    """Icarus: one output period of a short random stream then RESET on tiny-32 (paper
    schedule, and skip + overlap), every beat bit-exact with golden (the default suite's
    4-state full-pipeline check); on tiny-32 first every output and register X-free after
    reset, the register map and the 64-bit counters (preset across 2^32, snapshot, clear)."""
    run_top(config, "icarus", (["registers", "counters"] if config == "tiny-32" else [])
            + ["full_pipeline"],
            env={"EFGCN_TOP_EVENTS": "150", "EFGCN_TOP_PERIODS": "1", "EFGCN_TOP_STIM": "random"})


@pytest.mark.icarus
@pytest.mark.slow
def test_efgcn_top_icarus_pipeline():
    """Icarus: the full pipeline (random stream, RESET, synthetic sample: 8 grids) and
    malformed beats on tiny-32 (slow: ~10 min)."""
    run_top("tiny-32", "icarus", ["full_pipeline", "malformed"], env={"EFGCN_TOP_EVENTS": "500"})


@pytest.mark.slow
def test_efgcn_top_soak():
    """>= 100 windows on tiny-32 (slow: EFGCN_LONG=1)."""
    run_top("tiny-32", "verilator", ["soak"])


@pytest.mark.slow
@pytest.mark.parametrize("config", ["s-128-100ms", "b-128-100ms", "l-128-100ms", "s-256-50ms",
                                    "b-256-50ms", "l-256-50ms", "s-128-100ms-6bit",
                                    "s-128-100ms-7bit", "s-128-100ms-m2", "s-128-100ms-m4"])
def test_efgcn_top_more_presets(config):
    """Every other preset, and the default ones on both stimuli over two periods (slow)."""
    run_top(config, "verilator", ["registers", "full_pipeline"],
            env={"EFGCN_TOP_EVENTS": "600", "EFGCN_TOP_PERIODS": "2"})


def test_sim_backend_matches_golden(tmp_path):
    """efgcn.runtime with the `sim` backend (efgcn_top in Verilator, efgcn/sim_backend.py)
    gives exactly the golden backend's predictions (labels, logits, periods, end times)."""
    import dataclasses
    from efgcn.golden.quant import random_params
    from efgcn.runtime import Runtime, make_backend
    from efgcn.sim.build import QUICK_FLAGS
    from efgcn_tb.channels import make_config
    cfg = make_config("tiny-32")
    qp = random_params(cfg, 1)              # tests/test_native_sim.py's build: built once
    beats = np.concatenate([random_stream(cfg, 700, 5, windows=1.3)[:-1], reset_beat(),
                            synth_sample(cfg, 4, periods=2)])
    gold = Runtime(cfg, qp, make_backend("golden", cfg, qp)).run(beats=beats)
    backend = make_backend("sim", cfg, qp, flags=QUICK_FLAGS)
    sim = Runtime(cfg, qp, backend).run(beats=beats)
    assert len(gold) >= 6
    assert [dataclasses.asdict(p) for p in sim] == [dataclasses.asdict(p) for p in gold]
    cnt = backend.last_stats["counters"]
    run = pipeline.run(cfg, qp, beats=beats)
    assert {k: cnt[k] for k in expected_counters(run)} == expected_counters(run)
    assert cnt["GRIDS_OUT"] == len(gold)


def test_efgcn_top_lint_presets():
    """efgcn_top elaborates and is Verilator -Wall clean for every preset (scripts/lint.sh
    lints every module for one preset only)."""
    import subprocess
    from efgcn.config import PRESETS
    from efgcn.golden.quant import random_params
    from efgcn.hwgen import generate
    from efgcn_tb.runner import SIM_BUILD, setup_verilator
    setup_verilator()
    bad = []
    for name, cfg in PRESETS.items():
        gen = generate(cfg, SIM_BUILD / "lint_top" / name, random_params(cfg, 0))
        files = [str(f) for f in rtl_files.file_list("efgcn_top", gen)]
        r = subprocess.run(["verilator", "--lint-only", "-Wall", "--top-module", "efgcn_top",
                            *files], capture_output=True, text=True)
        if r.returncode:
            bad.append(f"{name}:\n{r.stdout[-2000:]}{r.stderr[-2000:]}")
    assert not bad, "\n".join(bad)


@pytest.mark.icarus
def test_efgcn_top_stuck_input():
    """s_axis_tready held at 0: the watchdog names the input handshake (Icarus, tiny-32)."""
    from efgcn_tb.runner import run
    from efgcn_tb.top_build import build_dir
    from efgcn_tb.watchdog import expect_stall
    args = top_args("tiny-32", "icarus")
    args["build_dir"] = build_dir("tiny-32", "icarus", 1, "stuck")
    args["extra_env"].update(EFGCN_TOP_EVENTS="150", EFGCN_TOP_PERIODS="1",
                             EFGCN_TOP_STIM="random")
    # Icarus simulates the whole core: about 40 s alone, 86 s beside the rest of the default
    # suite on 2 cores (22 Dec 2026); the bound is what matters, the wall limit has slack
    expect_stall(run, "s_axis", "s_axis_tready", wall_s=180, module="efgcn_top",
                 test_module="test_efgcn_top", sim="icarus", testcase="full_pipeline", **args)
