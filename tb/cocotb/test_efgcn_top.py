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
  latency_bench      scripts/bench_latency.py's measurements (not a check)
The schedule variants (-skip, -overlap, -skip-overlap: efgcn.config) run the same tests
(test_efgcn_top_schedule).
"""
from __future__ import annotations

import importlib.util
import os
import random
import shutil
import sys
import time
from pathlib import Path

import cocotb
import numpy as np
import pytest
from cocotb.triggers import Event, FallingEdge, First, ReadOnly, RisingEdge, Timer
from cocotb.utils import get_sim_time

sys.path.insert(0, str(Path(__file__).resolve().parent))  # pytest importlib mode: find efgcn_tb
from efgcn_tb.channels import gen_dir, gen_sources, golden_params  # noqa: E402
from efgcn_tb.clock import CLK_PERIOD_NS, TB  # noqa: E402
from efgcn_tb.scoreboard import Scoreboard  # noqa: E402

from efgcn import regmap  # noqa: E402
from efgcn.golden import packing, pipeline, stream  # noqa: E402

REG = regmap.WORDS                  # word name -> word address (efgcn.regmap)
OVERRUNS = regmap.OVERRUNS
CORE_ID = regmap.CORE_ID


# ---- stimulus (shared with scripts/bench_top.py and efgcn/sim_backend.py) -------------------
def random_stream(cfg, n: int, seed: int, windows: float = 1.5) -> np.ndarray:
    """A DVS-like stream (efgcn.bench.synthetic_events) of n events over `windows` windows,
    ending with an ADVANCE to the end of its output period (every grid closes)."""
    from efgcn.bench import synthetic_events
    rate = n / (windows * cfg.time_window_us * 1e-6)
    ev = synthetic_events(cfg, n, seed=seed, rate_hz=rate)
    beats = packing.pack_events(ev)
    return np.concatenate([beats, advance_to_period_end(cfg, int(ev["t"][-1]))])


def advance_to_period_end(cfg, t_us: int) -> np.ndarray:
    per = cfg.tick_us * cfg.ticks_per_output                   # Fraction, TW/4
    k = int(t_us / per)
    t_end = int(-(-(k + 1) * per // 1))                        # ceil: tick reaches the next k
    return packing.pack_input([packing.KIND_ADVANCE], [t_end], [0], [0], [0])


def reset_beat() -> np.ndarray:
    return packing.pack_input([packing.KIND_RESET], [0], [0], [0], [0])


def synth_sample(cfg, seed: int, label: int = 2, max_events: int = 3000,
                 periods: int | None = None) -> np.ndarray:
    """One synthetic-dataset sample (efgcn.model.synth, its default 128x128 sensor and 100 ms
    window) scaled onto cfg's sensor and window, in sample mode: events, ADVANCE(TW), RESET
    (5 grids: the ADVANCE opens period 4, which the RESET flushes). periods = k: only the
    sample's first k output periods, then RESET (k grids). At most max_events events."""
    from efgcn.events import make_events
    from efgcn.model.synth import SynthSpec, make_sample
    spec = SynthSpec()
    ev = make_sample(spec, label, np.random.default_rng(seed))
    if periods is not None:                               # only the first output periods
        ev = ev[ev["t"] < periods * spec.window_us // 4]
    if len(ev) > max_events:
        ev = ev[np.linspace(0, len(ev) - 1, max_events).astype(np.int64)]
    x = ev["x"].astype(np.int64) * cfg.sensor_w // spec.sensor_w
    y = ev["y"].astype(np.int64) * cfg.sensor_h // spec.sensor_h
    t = ev["t"].astype(np.int64) * cfg.time_window_us // spec.window_us
    beats = packing.pack_events(make_events(x, y, t, ev["p"]))
    adv = packing.pack_input([packing.KIND_ADVANCE], [cfg.time_window_us], [0], [0], [0])
    return np.concatenate([beats, adv if periods is None else beats[:0], reset_beat()])


def heartbeats(cfg, beats: np.ndarray) -> np.ndarray:
    """beats with an ADVANCE at every pool1 channel end inside the stream's time span, so no
    beat closes more than one channel (a sensor that sends time-advance beats when quiet)."""
    f = packing.unpack_input(beats)
    timed = np.flatnonzero((f["kind"] == packing.KIND_EVENT) | (f["kind"] == packing.KIND_ADVANCE))
    t = f["t"][timed]
    ch_us = cfg.tick_us * 4
    first, last = int(t[0] / ch_us) + 1, int(t[-1] / ch_us)
    hb_t = np.array([int(-(-(c * ch_us) // 1)) for c in range(first, last + 1)], np.int64)
    pos = timed[np.searchsorted(t, hb_t, side="left").clip(max=len(timed) - 1)]
    hb = packing.pack_input(np.full(len(hb_t), packing.KIND_ADVANCE), hb_t, 0 * hb_t, 0 * hb_t,
                            0 * hb_t)
    return np.insert(beats, pos, hb)


def expected_counters(run) -> dict:
    """The status counters a golden run predicts (the one definition, efgcn.sim.native)."""
    from efgcn.sim.native import golden_counters
    return golden_counters(run)


def check_predictions(cfg, qp, run, bursts) -> int:
    """The integer head on the RTL's grids (positions from the golden run) == golden."""
    dim = cfg.dim(5)
    grids = [(seg, k, packing.beats_to_grid(np.asarray(b, np.uint64), dim).astype(np.int64))
             for (seg, k, _), b in zip(run.grids, bursts)]
    preds = pipeline.head_predictions(qp, grids, qp.layers[4].zp_out)
    assert len(preds) == len(run.predictions)
    for got, exp in zip(preds, run.predictions):
        assert (got.seg, got.period, got.label) == (exp.seg, exp.period, exp.label), \
            f"prediction {got} != golden {exp}"
        assert np.array_equal(got.logits, exp.logits)
    return len(preds)


def max_sweep(cfg) -> int:
    return max(cfg.sweep_cycles(layer) + 16 for layer in (2, 3, 4, 5))


def cycle_budget(cfg, beats: np.ndarray) -> int:
    """A generous simulation limit for a stream: every closed channel swept by the slowest
    layer, every event at II, the NM clears, plus the drain of the last grid."""
    norm = stream.normalise_beats(cfg, beats)
    n_close = int(np.sum(norm.tokens["kind"] == stream.TOK_CLOSE))
    n_rst = int(np.sum(norm.tokens["kind"] == stream.TOK_RESET))
    return (3 * n_close * max_sweep(cfg) + 4 * len(beats) * cfg.ii
            + (n_rst + 2) * cfg.beta ** 2 + 12 * max_sweep(cfg) + 20_000)


# ---- testbench ------------------------------------------------------------------------------
class TopTB(TB):
    def __init__(self, dut):
        super().__init__(dut)
        self.config = os.environ["EFGCN_CONFIG"]
        self.seed = int(os.environ.get("EFGCN_PARAMS_SEED", "1"))
        self.cfg, self.qp = golden_params(self.config, self.seed)
        self.burst_len = 2 * self.cfg.dim(5)
        self.prng = random.Random(cocotb.RANDOM_SEED)
        dut.s_axis_tvalid.value = 0
        dut.s_axis_tdata.value = 0
        dut.m_axis_tready.value = 1
        dut.reg_rd_i.value = 0
        dut.reg_wr_i.value = 0
        dut.reg_addr_i.value = 0
        dut.reg_wdata_i.value = 0
        self.bursts: list[tuple[int, ...]] = []
        self.beat_cycles: list[int] = []       # cycle of every burst's last beat
        self.cur: list[int] = []
        self.hold_ready = False                # True: m_axis_tready low (back-pressure)
        self.release = Event()                 # set when hold_ready goes back to False
        self.out_stall = 0.0                   # probability of a random ready-low cycle
        self.grid_event = Event()
        self.sent = 0
        self.input_stalls = 0
        self.last_accept_cycle = 0
        self.x_errors = 0
        self.accept_log: list[int] | None = None
        self.sb = Scoreboard(f"efgcn_top[{self.config}]", self.log)

    async def cycles(self, n: int) -> None:
        """About n clock periods as one timer (ClockCycles wakes Python every cycle), ending
        just after a rising edge like ClockCycles."""
        if n > 1:
            await Timer((n - 1) * CLK_PERIOD_NS, "ns")
        await RisingEdge(self.clk)

    def now(self) -> int:
        return int(get_sim_time("ns") // CLK_PERIOD_NS)

    async def start(self):
        await self.reset()
        self.mon = cocotb.start_soon(self._monitor())

    # ---- input ----------------------------------------------------------------------------
    async def send(self, beats, pace: np.ndarray | None = None, gap: int = 0) -> None:
        """Drive beats on s_axis in order, honouring tready (event-driven waits). pace: the
        earliest cycle (relative to the first beat) for each beat; gap: idle cycles between
        beats (0: back to back)."""
        d = self.dut
        t0 = self.now()
        for i, w in enumerate(np.asarray(beats, np.uint64).tolist()):
            wait = gap if pace is None else t0 + int(pace[i]) - self.now()
            if wait > 1:
                await FallingEdge(self.clk)
                d.s_axis_tvalid.value = 0          # no beat while waiting
                await self.cycles(wait - 1)
            await FallingEdge(self.clk)
            d.s_axis_tdata.value = int(w)
            d.s_axis_tvalid.value = 1
            await ReadOnly()
            if not int(d.s_axis_tready.value):
                self.input_stalls += 1
            while not int(d.s_axis_tready.value):
                await RisingEdge(d.s_axis_tready)
                await ReadOnly()
            await RisingEdge(self.clk)           # the handshake
            self.last_accept_cycle = self.now()
            if self.accept_log is not None:
                self.accept_log.append(self.last_accept_cycle)
            self.sent += 1
        await FallingEdge(self.clk)
        d.s_axis_tvalid.value = 0

    def pace_of(self, beats) -> np.ndarray:
        """Cycle offsets of beats at their timestamps (real time; RESET keeps the last)."""
        f = packing.unpack_input(beats)
        t = f["t"].astype(np.float64)
        timed = (f["kind"] == packing.KIND_EVENT) | (f["kind"] == packing.KIND_ADVANCE)
        t = np.where(timed, t, np.nan)
        t = np.fmax.accumulate(np.nan_to_num(t, nan=-1.0))
        t[t < 0] = t[t >= 0].min() if np.any(t >= 0) else 0
        return ((t - t[0]) * self.cfg.clock_hz / 1e6).astype(np.int64)

    # ---- output ---------------------------------------------------------------------------
    async def _monitor(self):
        d = self.dut
        while True:
            if not int(d.m_axis_tvalid.value):
                await RisingEdge(d.m_axis_tvalid)
            await FallingEdge(self.clk)
            if self.hold_ready:                       # held low: sleep until released
                d.m_axis_tready.value = 0
                self.release.clear()
                await self.release.wait()
                continue
            stall = self.out_stall and self.prng.random() < self.out_stall
            d.m_axis_tready.value = 0 if stall else 1
            await ReadOnly()
            if int(d.m_axis_tvalid.value) and int(d.m_axis_tready.value):
                if not d.m_axis_tdata.value.is_resolvable or \
                        not d.m_axis_tlast.value.is_resolvable:
                    self.x_errors += 1
                    raise AssertionError(f"X/Z on m_axis: {d.m_axis_tdata.value}")
                self.cur.append(int(d.m_axis_tdata.value))
                last = int(d.m_axis_tlast.value)
                if len(self.cur) == self.burst_len and not last:
                    raise AssertionError(f"burst {len(self.bursts)}: no tlast after "
                                         f"{self.burst_len} beats")
                if last:
                    burst = tuple(self.cur)
                    self.cur = []
                    self.bursts.append(burst)
                    self.beat_cycles.append(self.now())
                    self.sb.got(burst)
                    self.grid_event.set()

    async def wait_grids(self, n: int, limit: int) -> None:
        """Until n bursts have arrived; fails after `limit` cycles without reaching n."""
        t_end = self.now() + limit
        while len(self.bursts) < n:
            left = t_end - self.now()
            assert left > 0, f"only {len(self.bursts)} of {n} grids after {limit} cycles"
            self.grid_event.clear()
            await First(self.grid_event.wait(), Timer(left * CLK_PERIOD_NS, "ns"))

    # ---- registers ------------------------------------------------------------------------
    async def read_reg(self, name_or_addr) -> int:
        a = REG[name_or_addr] if isinstance(name_or_addr, str) else name_or_addr
        d = self.dut
        await FallingEdge(self.clk)
        d.reg_addr_i.value = a
        d.reg_rd_i.value = 1
        await FallingEdge(self.clk)
        d.reg_rd_i.value = 0
        await ReadOnly()
        v = d.reg_rdata_o.value
        assert v.is_resolvable, f"register 0x{a:02x} reads {v}"
        return int(v)

    async def write_reg(self, name, value: int) -> None:
        d = self.dut
        await FallingEdge(self.clk)
        d.reg_addr_i.value = REG[name]
        d.reg_wdata_i.value = value
        d.reg_wr_i.value = 1
        await FallingEdge(self.clk)
        d.reg_wr_i.value = 0

    async def snapshot(self) -> None:
        await self.write_reg("CTRL", 1 << regmap.CTRL_SNAPSHOT)

    async def read_counter(self, name: str) -> int:
        """One counter from the shadow (as of the last snapshot): LO, then HI."""
        lo = await self.read_reg(f"{name}_LO")
        return lo | await self.read_reg(f"{name}_HI") << 32

    async def counters(self, snapshot: bool = True) -> dict:
        """Every 64-bit counter (after a CTRL snapshot unless told not to), OVERRUN_FLAGS and
        STATUS."""
        if snapshot:
            await self.snapshot()
        out = {k: await self.read_counter(k) for k in regmap.COUNTERS}
        for k in ("OVERRUN_FLAGS", "STATUS"):
            out[k] = await self.read_reg(k)
        return out

    # ---- one whole check --------------------------------------------------------------------
    def golden(self, beats):
        return pipeline.run(self.cfg, self.qp, beats=np.asarray(beats, np.uint64))

    def expect_run(self, run) -> int:
        for b in run.output_beats():
            self.sb.expect(tuple(int(v) for v in b))
        return len(run.grids)

    async def stream_and_check(self, beats, run=None, pace=None, gap=0, base=None,
                               settle: int = 2000) -> dict:
        """Send `beats`, wait for every golden grid, check beats, predictions and counters
        (relative to `base`, the counters before). Returns the counter values."""
        run = run or self.golden(beats)
        n0 = len(self.bursts)
        self.expect_run(run)
        t0, w0 = self.now(), time.time()
        sender = cocotb.start_soon(self.send(beats, pace=pace, gap=gap))
        await self.wait_grids(n0 + len(run.grids), cycle_budget(self.cfg, beats)
                              + (int(pace[-1]) if pace is not None else 0))
        await sender
        await self.cycles(settle)                    # nothing more may come out
        assert len(self.bursts) == n0 + len(run.grids), \
            f"{len(self.bursts) - n0} grids, golden {len(run.grids)}"
        assert not self.sb.expected and not self.sb.received
        n_pred = check_predictions(self.cfg, self.qp, run, self.bursts[n0:])
        cnt = await self.counters()
        exp = expected_counters(run)
        for k, v in exp.items():
            got = regmap.counter_delta(cnt[k], (base or {}).get(k, 0))
            assert got == v, f"{k}: register says {got}, golden {v}"
        flags = cnt["OVERRUN_FLAGS"]
        for i, k in enumerate(OVERRUNS):
            moved = regmap.counter_delta(cnt[k], (base or {}).get(k, 0)) > 0
            assert bool(flags >> i & 1) == moved or \
                (base and base["OVERRUN_FLAGS"] >> i & 1), f"{k} {cnt[k]} vs flag {flags:05b}"
        cyc = self.now() - t0
        self.log.info("%s: %d beats, %d events, %d grids, %d predictions, %d cycles in %.1f s "
                      "(%.0f cycles/s), input stalls %d, overruns %s", self.config, len(beats),
                      exp["EVENTS_IN"], len(run.grids), n_pred, cyc, time.time() - w0,
                      cyc / max(time.time() - w0, 1e-9), self.input_stalls,
                      [cnt[k] for k in OVERRUNS])
        return cnt


# ---- tests ----------------------------------------------------------------------------------
def _sig(dut, name: str):
    """dut.<name>, with one index: "fm_chv[1]"."""
    if "[" in name:
        base, idx = name[:-1].split("[")
        return getattr(dut, base)[int(idx)]
    return getattr(dut, name)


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


def watch_busy(dut, tb) -> dict[int, list[int]]:
    """Start monitors of conv2..5's busy_o (probes build): per layer the lengths in cycles of
    its busy pulses (one per channel sweep), appended as they end."""
    busy = {lyr: [] for lyr in (2, 3, 4, 5)}

    async def watch(lyr):
        sig = getattr(dut, f"u_conv{lyr}").busy_o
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


def dense_events(cfg, channels, seed: int = 0) -> np.ndarray:
    """One event in every pool1 cell (every vertex of conv2..conv5 present: the latency
    schedules' worst case) in each of the given pool1 channel indices (of period 0), at
    random pixels of the cell and times spread over the channel, time-sorted."""
    from efgcn.events import make_events
    rng = np.random.default_rng(seed)
    g = cfg.beta // 4
    ch_us = cfg.tick_us * 4
    xs, ys, ts = [], [], []
    for c in channels:
        t0, t1 = int(-(-(c * ch_us) // 1)) + 1, int((c + 1) * ch_us) - 1
        cells = rng.permutation(g * g)
        # a random sensor pixel of the cell: x with floor(x * beta / W) // 4 == cell x
        for out, cc, w in ((xs, cells % g, cfg.sensor_w), (ys, cells // g, cfg.sensor_h)):
            lo = -(-4 * cc * w // cfg.beta)
            hi = -(-4 * (cc + 1) * w // cfg.beta)          # exclusive
            out.append(lo + (rng.random(g * g) * (hi - lo)).astype(np.int64))
        ts.append(np.sort(rng.integers(t0, t1, g * g)))
    x, y, t = (np.concatenate(v).astype(np.int64) for v in (xs, ys, ts))
    order = np.argsort(t, kind="stable")
    return make_events(x[order], y[order], t[order], rng.integers(0, 2, len(t)))


def realistic_events(cfg, rate_hz: float, seed: int = 0) -> np.ndarray:
    """One output period (TW/4) of synthetic-dataset events (efgcn.model.synth, as
    synth_sample: scaled onto cfg's sensor and window) at rate_hz: the first output period of
    as many samples (labels in turn, seeds seed, seed+1, ...) as the rate needs, superimposed
    (a busier scene: more objects), then thinned evenly to exactly rate * TW/4 events."""
    from efgcn.events import make_events
    from efgcn.model.synth import SynthSpec, make_sample
    spec = SynthSpec()
    per_us = cfg.time_window_us / 4
    n = max(1, int(round(rate_hz * per_us * 1e-6)))
    parts, have, i = [], 0, 0
    while have < n:
        ev = make_sample(spec, i % len(spec.classes), np.random.default_rng(seed + i))
        ev = ev[ev["t"] < spec.window_us // 4]
        parts.append(ev)
        have += len(ev)
        i += 1
    ev = np.concatenate(parts)
    ev = ev[np.argsort(ev["t"], kind="stable")]
    ev = ev[np.linspace(0, len(ev) - 1, n).astype(np.int64)]
    x = ev["x"].astype(np.int64) * cfg.sensor_w // spec.sensor_w
    y = ev["y"].astype(np.int64) * cfg.sensor_h // spec.sensor_h
    t = ev["t"].astype(np.int64) * cfg.time_window_us // spec.window_us
    return make_events(x, y, np.minimum(t, int(per_us) - 2), ev["p"])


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


@cocotb.test(skip=os.environ.get("EFGCN_TOP_DEBUG") is None)
async def debug_trace(dut):
    """Debugging aid (EFGCN_TOP_DEBUG=cycles): logs every pulse of a few internal strobes
    (pool1/pool2/final-pool writes, conv4/conv5 records) for a small stream, with the golden
    records, to compare simulators. Needs internal visibility (Icarus or a probes build)."""
    tb = TopTB(dut)
    await tb.start()
    beats = np.concatenate([random_stream(tb.cfg, 200, seed=tb.seed, windows=0.3)[:-1],
                            reset_beat()])
    run = tb.golden(beats)
    trace = []

    async def watch(strobe, fields):
        sig = getattr(dut, strobe)
        while True:
            await RisingEdge(sig)
            await ReadOnly()
            trace.append((tb.now(), strobe, *(str(_sig(dut, f).value) for f in fields)))
    for strobe, fields in (("pf_we", ("pf_addr", "pf_wdata")), ("c5_v", ("c5_addr", "c5_r")),
                           ("c4_v", ("c4_addr",)), ("p2_we", ("p2_addr",)),
                           ("pf_cv", ("pf_cr",)), ("c5_cv", ("c5_cr",)),
                           ("c3_v", ("c3_addr", "c3_r")), ("c2_v", ("c2_addr",)),
                           ("p1_cv", ("p1_cr", "p1_cf")), ("c2_cv", ("c2_cr",)),
                           ("c3_cv", ("c3_cr",)), ("c2_busy", ("fm_chv",)),
                           ("p1_we", ("p1_addr", "p1_wdata")), ("c_valid", ("c_kind", "c_ready")),
                           ("g_valid", ("g_kind", "g_ready"))):
        cocotb.start_soon(watch(strobe, fields))
    await tb.send(beats)
    await tb.cycles(int(os.environ["EFGCN_TOP_DEBUG"]))
    for t in trace:
        tb.log.info("trace %s", t)
    tb.log.info("golden conv5 records: %s", [r[:2] for c in run.conv5 for r in c.records()])
    tb.log.info("golden conv4 records: %s", [r[:2] for c in run.conv4 for r in c.records()])
    tb.log.info("output beats: %s", [hex(b) for b in tb.cur[:4]])


@cocotb.test(skip=os.environ.get("EFGCN_TOP_PEEK") is None)
async def debug_peek(dut):
    """Debugging aid (EFGCN_TOP_PEEK=name,...): after conv2's first sweep starts, logs the
    named internal signals (dotted paths below the top) for 40 cycles."""
    tb = TopTB(dut)
    await tb.start()
    beats = np.concatenate([random_stream(tb.cfg, 200, seed=tb.seed, windows=0.3)[:-1],
                            reset_beat()])
    cocotb.start_soon(tb.send(beats))
    await RisingEdge(dut.u_conv2.busy_o)
    paths = os.environ["EFGCN_TOP_PEEK"].split(",")
    await tb.cycles(int(os.environ.get("EFGCN_TOP_PEEK_AT", "0")))

    def get(path):
        h = dut
        for part in path.split("."):
            if "[" in part:
                base, idx = part[:-1].split("[")
                h = getattr(h, base)[int(idx)]
            else:
                h = getattr(h, part)
        return str(h.value)
    for _ in range(40):
        await RisingEdge(tb.clk)
        await ReadOnly()
        tb.log.info("peek %d %s", tb.now(), " ".join(f"{p}={get(p)}" for p in paths))


# ----------------------------------------------------------------------------------------------
# Build/run conventions (efgcn_tb.cli and pytest)

ROOT = Path(__file__).resolve().parents[2]


def _rtl_files():
    spec = importlib.util.spec_from_file_location("efgcn_rtl_files", ROOT / "scripts" / "rtl_files.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def top_sources(config: str, seed: int = 1) -> list[Path]:
    """Generated packages (random_params(cfg, seed)) + efgcn_top's instantiation closure."""
    gen = gen_sources(config, seed)[:2]            # efgcn_cfg_pkg, efgcn_params_pkg
    return _rtl_files().file_list("efgcn_top", gen)


def build_dir(config: str, sim: str, seed: int = 1, tag: str | None = "",
              path: str | None = None) -> Path:
    """Build (and run) directory of one configuration; the weight files are copied there:
    efgcn_top reads conv<l>_w.mem by name from the simulator's working directory."""
    from efgcn_tb.runner import SIM_BUILD
    name = path or (f"{config}.seed{seed}" + (f"-{tag}" if tag else ""))
    d = SIM_BUILD / "efgcn_top" / sim / name
    d.mkdir(parents=True, exist_ok=True)
    for i in range(2, 6):
        src = gen_dir(config, seed) / f"conv{i}_w.mem"
        dst = d / src.name
        if not dst.exists() or dst.read_bytes() != src.read_bytes():
            shutil.copyfile(src, dst)
    return d


# Verilator: cocotb_tools builds with --public-flat-rw (every signal VPI-writable), which
# makes this design ~4x slower to simulate (measured: 390 k vs 90 k idle cycles/s on tiny-32,
# C++ harness). The top's tests only touch top-level ports, so they undo it: ports stay
# visible (--public-depth 1). PROBES adds read access to the few internal signals the
# benchmark watches (a .vlt file: u_sync_conv busy_o).
FAST_ARGS = ["--no-public-flat-rw", "--public-depth", "1", "-O3"]
PROBE_VLT = Path(__file__).resolve().parent / "hdl" / "efgcn_top_probes.vlt"


def top_args(config: str, sim: str = "verilator", seed: int = 1, env: dict | None = None,
             probes: bool = False) -> dict:
    srcs = top_sources(config, seed)
    if probes and sim == "verilator":
        srcs = [PROBE_VLT, *srcs]
    bdir = build_dir(config, sim, seed, "probes" if probes else "")
    return {"sources": srcs, "toplevel": "efgcn_top", "config": config, "build_dir": bdir,
            "build_args": FAST_ARGS if sim == "verilator" else [],
            "extra_env": {"EFGCN_PARAMS_SEED": str(seed), **(env or {})}}


def sim_args(config: str | None = None) -> dict:
    """`make sim MODULE=efgcn_top [CONFIG=c] [SIM=icarus]`: on the small shapes (default
    tiny-32) every test but the soak; on any other preset the register and full-pipeline
    tests (a random stream, RESET, one synthetic-dataset sample: 5-6 grids)."""
    from efgcn_tb.runner import _tag
    config = config or "tiny-32"
    a = top_args(config)
    a.pop("build_dir")
    a.pop("build_args")                     # make sim: the default build, for either simulator
    # efgcn_tb.cli lets runner.run() pick the build dir: put the weight files there
    for sim in ("verilator", "icarus"):
        for waves in (False, True):
            build_dir(config, sim, 1, tag=None, path=_tag({}, config, waves))
    a["extra_env"]["EFGCN_TOP_SKIP_SOAK"] = "1"
    if not config.startswith("tiny"):
        a["extra_env"]["EFGCN_TOP_ONLY"] = "registers,full_pipeline"
    return a


def run_top(config: str, sim: str, tests: list[str], seed: int = 1, env: dict | None = None,
            probes: bool = False):
    from efgcn_tb.runner import run
    t0 = time.time()
    res = run("efgcn_top", test_module="test_efgcn_top", sim=sim, testcase=",".join(tests),
              **top_args(config, sim, seed, env, probes))
    print(f"efgcn_top {config} on {sim}: {','.join(tests)} in {time.time() - t0:.1f} s")
    return res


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


@pytest.mark.parametrize("config", ["tiny-32-skip", "tiny-32-overlap", "tiny-32-skip-overlap"])
def test_efgcn_top_schedule(config):
    """The latency schedules (efgcn.config skip_empty / overlap, suffixes -skip, -overlap):
    the same full pipeline, real-time and reliability checks as the paper schedule, every
    beat bit-exact with golden (the schedule must not change any result)."""
    extra, env = [], {"EFGCN_TOP_WINDOWS": "2"}
    if config == "tiny-32-skip-overlap":      # its silences and dense worst case, same build
        extra, env = ["silence", "dense_sustained"], {**env, "EFGCN_TOP_DENSE_PERIODS": "2"}
    run_top(config, "verilator", ["registers", "full_pipeline", "continuous",
                                  "out_backpressure", "reset_mid_stream", *extra], env=env)


@pytest.mark.parametrize("config", ["tiny-32-ii4"])
def test_efgcn_top_cadence(config):
    """A faster edge-generation cadence (issue 8, suffix -ii<N>: banked NM, more conv1
    units): the full pipeline, back-to-back input and reliability checks, every beat
    bit-exact with golden (the cadence must not change any result)."""
    run_top(config, "verilator", ["registers", "full_pipeline", "continuous", "input_burst",
                                  "reset_mid_stream"],
            env={"EFGCN_TOP_WINDOWS": "2"})


@pytest.mark.slow
@pytest.mark.parametrize("config", [
    "s-256-50ms-skip-overlap",          # 94 % load, paper
    "l-128-100ms-overlap",              # conv3 94 % load
])
def test_efgcn_top_dense_budget(config):
    """Worst case of the latency schedules in steady state: every pool1 cell hit in every
    channel of two output periods, paced in real time (cocotb dense_sustained): every beat
    and prediction exact and no overrun anywhere (each layer keeps within its channel
    period although, with overlap, its busy window starts early on its producer's rows).
    tiny-32-skip-overlap runs it in the default suite (test_efgcn_top_schedule)."""
    run_top(config, "verilator", ["dense_sustained"],
            env={"EFGCN_TOP_DENSE_PERIODS": "2"})


@pytest.mark.parametrize("config,stim", [("s-128-100ms", "random"), ("b-128-100ms", "sample"),
                                         ("l-128-100ms", "random"), ("s-256-50ms", "sample")])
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
    rtl = _rtl_files()
    bad = []
    for name, cfg in PRESETS.items():
        gen = generate(cfg, SIM_BUILD / "lint_top" / name, random_params(cfg, 0))
        files = [str(f) for f in rtl.file_list("efgcn_top", gen)]
        r = subprocess.run(["verilator", "--lint-only", "-Wall", "--top-module", "efgcn_top",
                            *files], capture_output=True, text=True)
        if r.returncode:
            bad.append(f"{name}:\n{r.stdout[-2000:]}{r.stderr[-2000:]}")
    assert not bad, "\n".join(bad)
