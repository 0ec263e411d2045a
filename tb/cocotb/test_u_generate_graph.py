"""cocotb tests for rtl/sv/u_generate_graph.sv; the pytest entry and sim_args() are at the bottom.

Harness: input beats come from `efgcn_tb.events_driver.EventsDriver` (cocotbext-axi
AxiStreamSource, one 64-bit word per beat, optional pause patterns); the token output goes
through the shared `efgcn_tb.tokens.TokenMonitor` (cocotb-bus BusMonitor: drives `m_tok_ready_i`
with random stalls when asked, checks the valid/ready rule) into the in-order `Scoreboard`.
Directed streams are the shared `efgcn_tb.directed.DIRECTED` ones (conv1 and pool1 use them
too). The expected stream is the golden model's, for the very same beat words:
`efgcn.golden.stream.normalise_beats(cfg, beats).tokens`
with the slot words of `efgcn.golden.graph.edge_slots` (`packing.slot_words`); ticks are
compared modulo 2^TICK_BITS, non-EVENT fields must be 0. At the end of every stream the status
counters are compared with the golden counts (refusals: `Normalised.refused_counts()`).

The configuration comes from EFGCN_CONFIG (set by efgcn_tb.runner from sim_args/pytest).
"""
from __future__ import annotations

import itertools
import json
import math
import os
import random
from collections import namedtuple
from pathlib import Path

import cocotb
import numpy as np
import pytest
from cocotb.triggers import ClockCycles, FallingEdge, ReadOnly, RisingEdge

from efgcn_tb.clock import TB
from efgcn_tb.events_driver import EventsDriver, pause_pattern
from efgcn_tb.scoreboard import Scoreboard
from efgcn_tb.directed import DIRECTED, K_ADVANCE, K_BAD, K_EVENT, K_RESET, Stim, inverse, word
from efgcn_tb.pauses import PAUSE_RUN
from efgcn_tb.tokens import TokenMonitor, cycle_now

DEFAULT_CONFIG = "tiny-32"
Token = namedtuple("Token", "kind x y tick p slots")
TOK_EVENT, TOK_CLOSE, TOK_RESET = 0, 1, 2
OUT_DEPTH = 8      # u_gg_edges output FIFO
FRONT_REGS = 3     # u_gg_normalise pipeline registers (IN, S2, S3)


# ---- stimulus (shared with the conv1 and pool1 tests: efgcn_tb.directed) --------------------
_inverse = inverse


def expected_tokens(cfg, words):
    """(tokens as Token tuples, golden Normalised) for a beat list."""
    from efgcn.golden import graph, packing, stream
    norm = stream.normalise_beats(cfg, np.array(words, dtype=np.uint64))
    toks = norm.tokens
    slots = graph.edge_slots(cfg, toks)
    sw = packing.slot_words(slots.connected, slots.dt, slots.pol) if len(slots) else []
    mask = (1 << cfg.tick_bits) - 1
    out, e = [], 0
    for t in toks:
        k = int(t["kind"])
        if k == TOK_EVENT:
            out.append(Token(k, int(t["x"]), int(t["y"]), int(t["tick"]) & mask, int(t["p"]),
                             int(sw[e])))
            e += 1
        else:
            out.append(Token(k, 0, 0, 0, 0, 0))
    return out, norm


def coverage(exp, norm, n_beats) -> dict:
    """What a stream exercises: tokens by kind, refusals, connected slot records by dt (for
    the log: a test whose stream has no edges proves little)."""
    kinds = [t.kind for t in exp]
    by_dt = [0, 0, 0, 0]
    for t in exp:
        if t.kind == TOK_EVENT:
            for sl in range(29):
                r = (t.slots >> (4 * sl)) & 0xF
                if r & 1:
                    by_dt[(r >> 1) & 3] += 1
    return {"beats": n_beats, "events": kinds.count(TOK_EVENT), "closes": kinds.count(TOK_CLOSE),
            "resets": kinds.count(TOK_RESET), "refused": norm.refused_counts(),
            "edges_by_dt": by_dt}


# ---- testbench --------------------------------------------------------------------------------
class GGTB(TB):
    def __init__(self, dut):
        super().__init__(dut)
        from efgcn.config import get_config
        self.cfg = get_config(os.environ.get("EFGCN_CONFIG", DEFAULT_CONFIG))
        assert len(dut.m_tok_x_o) == self.cfg.log2_beta, "DUT built for another BETA"
        assert len(dut.m_tok_tick_o) == self.cfg.tick_bits, "DUT built for another TICK_BITS"
        self.rng = random.Random(cocotb.RANDOM_SEED)
        self.drv = EventsDriver(dut, self.clk, self.rst)
        self.sb = Scoreboard(f"u_generate_graph[{self.cfg.name}]", self.log)
        dut.m_tok_ready_i.value = 0
        self._sink = itertools.repeat(False)
        self.accept_cycles: list[int] = []       # cycle of every accepted input beat
        self.token_log: list[tuple[int, int]] = []  # (cycle, kind) of every token out
        self.tready_low = 0                       # cycles with tvalid high and tready low
        self.totals = {"events": 0, "closes": 0, "resets": 0, "malformed": 0,
                       "out_of_sensor": 0, "backwards": 0}
        self.stim = Stim(self.cfg)
        self.mon = None
        self._watch = None
        # the input waits at most for a RESET's NM clear, or a token held by a stalled sink
        self.watch("s_axis", "s_axis_tvalid", "s_axis_tready",
                   4 * (self.cfg.beta ** 2 // 2 + 8 + 4 * self.cfg.ii + PAUSE_RUN))

    @property
    def cycle(self) -> int:
        """Clock cycles since time 0 (the count the token monitor stamps with)."""
        return cycle_now()

    async def start(self):
        await self.reset()
        # the token output (m_tok_*_o) through the shared cocotb-bus monitor
        self.mon = TokenMonitor(self.dut, self.clk, self._got, pause=self._sink,
                                with_feat=False, reset=self.rst)
        self._watch = cocotb.start_soon(self._watch_input())

    @property
    def sink(self):
        return self._sink

    @sink.setter
    def sink(self, gen):
        """tok_ready stall pattern (True = tok_ready low)."""
        self._sink = gen
        if self.mon is not None:
            self.mon.pause = gen

    def set_sink(self, kind):
        """tok_ready stall pattern by name, as for the driver."""
        gen = pause_pattern(kind, self.rng)
        self.sink = itertools.repeat(False) if gen is None else gen

    def _got(self, tok):
        self.token_log.append((cycle_now(), tok.kind))
        self.sb.got(Token(*tok[:6]))

    async def _watch_input(self):
        """Input handshakes (cycle of each) and cycles with tvalid high and tready low."""
        dut = self.dut
        while True:
            await FallingEdge(self.clk)
            await ReadOnly()
            if int(dut.s_axis_tvalid.value):
                if int(dut.s_axis_tready.value):
                    self.accept_cycles.append(cycle_now())
                else:
                    self.tready_low += 1

    def stream_cycles(self, exp, n_beats) -> int:
        """What a stream should take: II per event, a cycle per token, up to 40 stall
        cycles per beat (either side), an NM clear per RESET."""
        n_ev = sum(t.kind == TOK_EVENT for t in exp)
        n_rs = sum(t.kind == TOK_RESET for t in exp)
        return (n_ev * self.cfg.ii + len(exp) + n_beats * 40
                + (n_rs + 1) * (self.cfg.beta ** 2 // 2 + 8))

    def budget(self, exp, n_beats) -> int:
        """Generous cycle budget for a stream (stalls on both sides included)."""
        return 8 * self.stream_cycles(exp, n_beats) + 5000

    async def run(self, words, src="none", sink="none", settle: int = 200):
        """Stream `words`, wait for every expected token, check nothing more comes and the
        status counters. Returns the golden Normalised."""
        exp, norm = expected_tokens(self.cfg, words)
        self.log.info("stream: %s", coverage(exp, norm, len(words)))
        for t in exp:
            self.sb.expect(t)
        self.drv.set_pause(src, self.rng)
        self.set_sink(sink)
        n_acc0 = len(self.accept_cycles)
        self.bound(self.stream_cycles(exp, len(words)) + settle, f"{len(words)} beats")
        await self.drv.send_beats(words)
        limit = self.cycle + self.budget(exp, len(words))
        while self.sb.expected or len(self.accept_cycles) - n_acc0 < len(words):
            await RisingEdge(self.clk)
            assert self.cycle < limit, (
                f"timeout: {len(self.sb.expected)} of {len(exp)} tokens missing, "
                f"{len(self.accept_cycles) - n_acc0} of {len(words)} beats accepted")
        await ClockCycles(self.clk, settle)
        assert not self.sb.received, f"unexpected extra token {self.sb.received[0]}"
        self.account(exp, norm)
        self.check_counters()
        return norm

    def account(self, exp, norm):
        """Add a stream's golden token and refusal counts to the expected status counters."""
        t = self.totals
        t["events"] += sum(x.kind == TOK_EVENT for x in exp)
        t["closes"] += sum(x.kind == TOK_CLOSE for x in exp)
        t["resets"] += sum(x.kind == TOK_RESET for x in exp)
        for k, v in norm.refused_counts().items():
            t[k] += v

    def check_counters(self):
        d, t = self.dut, self.totals
        got = {"events": int(d.cnt_events_o.value), "closes": int(d.cnt_closes_o.value),
               "resets": int(d.cnt_resets_o.value),
               "malformed": int(d.cnt_refused_malformed_o.value),
               "out_of_sensor": int(d.cnt_refused_sensor_o.value),
               "backwards": int(d.cnt_refused_backwards_o.value)}
        assert got == t, f"status counters {got} != golden {t}"

    def finish(self):
        self.sb.finish()


# ---- stream generators --------------------------------------------------------------------------
def random_words(cfg, rng: random.Random, n: int, *, p_adv=0.04, p_reset=0.01, p_bad=0.04,
                 t0: int | None = None) -> list[int]:
    """Seeded random stream: spatially clustered events (so there are edges), time steps
    mostly below a tick with some multi-channel jumps, ADVANCE, RESET and refused beats."""
    s = Stim(cfg)
    tick_us = cfg.time_window_us / cfg.beta
    t = rng.randrange(0, 1 << 32) if t0 is None else t0
    cx, cy = rng.randrange(cfg.sensor_w), rng.randrange(cfg.sensor_h)
    started = False
    for _ in range(n):
        r = rng.random()
        u = rng.random()
        if u < 0.25:
            step = 0
        elif u < 0.85:
            step = int(rng.random() * tick_us)
        elif u < 0.97:
            step = int(rng.uniform(1, 6) * tick_us)
        else:
            step = int(rng.uniform(6, 40) * tick_us)
        t += step
        if r < p_reset:
            s.reset()
            started = False
            if rng.random() < 0.5:
                t = rng.randrange(0, 1 << 32)   # a new segment may start anywhere
        elif r < p_reset + p_adv:
            s.adv(t)
            started = True
        elif r < p_reset + p_adv + p_bad:
            v = rng.randrange(6)
            if v == 0:
                s.raw(word(K_BAD, t, rng.randrange(4096), rng.randrange(4096), rng.randrange(2)))
            elif v == 1:
                s.raw(word(rng.randrange(3), t, cx, cy, 0, rsv=1 << rng.randrange(5)))
            elif v == 2:
                s.ev(t, cfg.sensor_w + rng.randrange(4096 - cfg.sensor_w), cy)
            elif v == 3:
                s.ev(t, cx, cfg.sensor_h + rng.randrange(4096 - cfg.sensor_h))
            elif started:                       # backwards: d >= 2^31
                s.ev(t - rng.randint(1, 1 << 31), cx, cy)
            else:
                s.raw(word(K_BAD, t))
        else:
            if rng.random() < 0.03:
                cx, cy = rng.randrange(cfg.sensor_w), rng.randrange(cfg.sensor_h)
            cx = min(max(cx + rng.randint(-1, 1), 0), cfg.sensor_w - 1)
            cy = min(max(cy + rng.randint(-1, 1), 0), cfg.sensor_h - 1)
            x = min(max(cx + rng.randint(-4, 4), 0), cfg.sensor_w - 1)
            y = min(max(cy + rng.randint(-4, 4), 0), cfg.sensor_h - 1)
            s.ev(t, x, y, rng.randrange(2))
            started = True
    return s.words


def nm_clear_cycles(cfg) -> int:
    """Cycles of the NM clear (every port of the NM_BANKS banks writes zeros)."""
    from efgcn.nm_schedule import schedule
    return cfg.beta ** 2 // (2 * schedule(cfg.ii).banks)


def n_random(cfg) -> int:
    return 300 if cfg.beta <= 64 else 200


# ---- tests ----------------------------------------------------------------------------------------
@cocotb.test
@cocotb.parametrize(src=["none", "random", "bursty"], sink=["none", "random"])
async def random_stream(dut, src: str, sink: str):
    """Seeded random streams, stalls on the input and on tok_ready: every token bit-exact."""
    tb = GGTB(dut)
    await tb.start()
    await tb.run(random_words(tb.cfg, tb.rng, n_random(tb.cfg)), src=src, sink=sink)
    tb.finish()


@cocotb.test
async def borders_corners(dut):
    """Every border pixel and the 4x4 block at each corner: clipping, no toroidal wrap.
    Stream: efgcn_tb.directed.DIRECTED["borders"]."""
    tb = GGTB(dut)
    await tb.start()
    await tb.run(DIRECTED["borders"](tb.cfg, tb.rng), sink="random")
    tb.finish()


@cocotb.test
async def repeated_pixel(dut):
    """Many events at one pixel: duplicates (slot 14, dt 0), tick by tick, a neighbour.
    Stream: efgcn_tb.directed.DIRECTED["repeat"]."""
    tb = GGTB(dut)
    await tb.start()
    await tb.run(DIRECTED["repeat"](tb.cfg, tb.rng), sink="random")
    tb.finish()


@cocotb.test
async def dt_sweep(dut):
    """Every slot offset at tick differences 0..5 and 2^TICK_BITS + 0..3 (aliasing limit).
    Stream: efgcn_tb.directed.DIRECTED["dt_sweep"]."""
    tb = GGTB(dut)
    await tb.start()
    await tb.run(DIRECTED["dt_sweep"](tb.cfg, tb.rng), sink="random")
    tb.finish()


@cocotb.test
async def coord_sweep(dut):
    """Every sensor column and row once (the normalisation x*BETA/X, y*BETA/Y is exact)."""
    tb = GGTB(dut)
    await tb.start()
    cfg, s, rng = tb.cfg, tb.stim, tb.rng
    t = s.ts(9)
    for x in range(cfg.sensor_w):
        s.ev(t, x, rng.randrange(cfg.sensor_h), rng.randrange(2))
        t += 3
    for y in range(cfg.sensor_h):
        s.ev(t, rng.randrange(cfg.sensor_w), y, rng.randrange(2))
        t += 3
    await tb.run(s.words)
    tb.finish()


@cocotb.test
async def max_rate_burst(dut):
    """Back-to-back beats while tok_ready is low: the FIFOs fill, tready goes low (full =>
    not ready) and stays low; after release every token comes out, nothing lost."""
    tb = GGTB(dut)
    await tb.start()
    cfg, s, rng = tb.cfg, tb.stim, tb.rng
    depth = cfg.fifo_depth
    s.words = DIRECTED["max_rate"](cfg, rng)       # > input FIFO depth, back to back
    n = len(s.words)
    stall = (cfg.beta ** 2 // 2) + 4 * depth + 200       # tok_ready low this long at first
    sink = itertools.chain(itertools.repeat(True, stall), pause_pattern("random", rng))
    exp, norm = expected_tokens(cfg, s.words)
    tb.bound(tb.stream_cycles(exp, n) + stall + 100, f"{n} beats behind a {stall}-cycle stall")

    async def watch():
        await ClockCycles(tb.clk, stall - 5)
        full = int(dut.u_in_fifo.count_o.value)
        acc = len(tb.accept_cycles)
        assert full == depth, f"input FIFO holds {full} of {depth} after a long stall"
        assert int(dut.s_axis_tready.value) == 0, "tready high with the input FIFO full"
        cap = depth + FRONT_REGS + OUT_DEPTH + 1
        assert depth <= acc <= cap, f"{acc} beats taken while stalled (capacity {cap})"
        tb.log.info("stalled: %d beats inside, tready low for %d cycles", acc, tb.tready_low)

    w = cocotb.start_soon(watch())
    tb.set_sink("none")
    for e in exp:
        tb.sb.expect(e)
    tb.sink = sink
    await tb.drv.send_beats(s.words)
    limit = tb.cycle + tb.budget(exp, n) + stall
    while tb.sb.expected:
        await RisingEdge(tb.clk)
        assert tb.cycle < limit, f"timeout, {len(tb.sb.expected)} tokens missing"
    await w
    assert tb.tready_low > stall // 2, "tready never went low"
    await ClockCycles(tb.clk, 100)
    tb.account(exp, norm)
    tb.check_counters()
    tb.finish()


@cocotb.test
async def cadence(dut):
    """A saturating stream of events (tok_ready always high): one EVENT token every II cycles."""
    tb = GGTB(dut)
    await tb.start()
    cfg, s, rng = tb.cfg, tb.stim, tb.rng
    n = max(2 * cfg.fifo_depth, 64) if cfg.fifo_depth <= 64 else 150
    t = s.ts(33)
    for _ in range(n):
        s.ev(t, rng.randrange(cfg.sensor_w), rng.randrange(cfg.sensor_h), rng.randrange(2))
    await tb.run(s.words)
    cyc = [c for c, k in tb.token_log if k == TOK_EVENT]
    gaps = set(np.diff(cyc).tolist())
    assert gaps == {cfg.ii}, f"EVENT token spacing {sorted(gaps)} cycles, want {cfg.ii}"
    tb.finish()


@cocotb.test
async def idle_gaps(dut):
    """Idle gaps on the input (bursty pauses), time gaps of channels and output periods.
    Stream: efgcn_tb.directed.DIRECTED["idle_gaps"]."""
    tb = GGTB(dut)
    await tb.start()
    await tb.run(DIRECTED["idle_gaps"](tb.cfg, tb.rng), src="bursty", sink="random")
    tb.finish()


@cocotb.test
async def advance_only(dut):
    """ADVANCE beats without events (CLOSE per channel passed), RESET flushes, unstarted RESET.
    Stream: efgcn_tb.directed.DIRECTED["advance"]."""
    tb = GGTB(dut)
    await tb.start()
    await tb.run(DIRECTED["advance"](tb.cfg, tb.rng), sink="random")
    tb.finish()


@cocotb.test
async def reset_mid_stream(dut):
    """RESET in the middle of streams: the flush, the RESET token, and the NM clear (events
    right after it at the same pixels must see an empty matrix, none may see stale data).
    Run as two streams split after a RESET (the second starts on a cleared core)."""
    tb = GGTB(dut)
    await tb.start()
    words = DIRECTED["reset_mid"](tb.cfg, tb.rng)
    cut = [i for i, w in enumerate(words) if w >> 62 == K_RESET][1] + 1
    await tb.run(words[:cut], sink="random")
    await tb.run(words[cut:], src="random")
    tb.finish()


@cocotb.test
async def rst_mid_stream(dut):
    """rst_i (the hardware reset, not a RESET beat) with beats in the FIFOs and tokens in
    flight: every token out before it is right (golden prefix), afterwards the core is
    unstarted with a cleared matrix and zero counters, and a new stream is bit-exact."""
    tb = GGTB(dut)
    await tb.start()
    cfg = tb.cfg
    words = random_words(cfg, tb.rng, 3 * cfg.fifo_depth if cfg.fifo_depth <= 64 else 200)
    exp, _ = expected_tokens(cfg, words)
    for e in exp:
        tb.sb.expect(e)
    tb.set_sink("random")
    await tb.drv.send_beats(words)
    await ClockCycles(tb.clk, nm_clear_cycles(cfg) + 40 * cfg.ii)  # power-up clear, 40 events
    n_out = tb.sb.compared
    assert 0 < n_out < len(exp), f"{n_out} of {len(exp)} tokens out before rst_i"
    tb.drv.abort()
    await FallingEdge(tb.clk)
    await tb.reset(3)
    tb.sb.discard_pending()
    tb.totals = {k: 0 for k in tb.totals}
    await ReadOnly()
    assert int(dut.m_tok_valid_o.value) == 0, "a token offered right after rst_i"
    tb.check_counters()
    await FallingEdge(tb.clk)
    words = DIRECTED["repeat"](cfg, tb.rng)       # same pixels again: the NM must be empty
    await tb.run(words, sink="random")
    tb.log.info("%d tokens before rst_i", n_out)
    tb.finish()


@cocotb.test
async def ts_wrap(dut):
    """Timestamps across 2^32 (BACKWARDS before the wrap), ticks across 2^TICK_BITS.
    Stream: efgcn_tb.directed.DIRECTED["ts_wrap"]."""
    tb = GGTB(dut)
    await tb.start()
    await tb.run(DIRECTED["ts_wrap"](tb.cfg, tb.rng), sink="random")
    tb.finish()


@cocotb.test
async def refusals(dut):
    """MALFORMED (kind 3, each reserved bit, also on RESET), OUT_OF_SENSOR (x = X, y = Y,
    4095), BACKWARDS (d = 2^31 exactly, 2^32 - 1): counted, no token, no effect on time."""
    tb = GGTB(dut)
    await tb.start()
    cfg, s = tb.cfg, tb.stim
    X, Y = cfg.sensor_w, cfg.sensor_h
    s.raw(word(K_BAD, 5, 1, 1))                # before the start: refused, does not start it
    s.ev(s.ts(1000), 3, 3)
    t = s.ts(1000) + 10
    for b in range(5):
        for k in (K_EVENT, K_ADVANCE, K_RESET):
            s.raw(word(k, t, 4, 4, 1, rsv=1 << b))
    s.raw(word(K_BAD, t + 1000000, 4, 4))       # would be a big jump if it counted
    for x, y in ((X, 0), (0, Y), (4095, 4095), (X, Y - 1), (X - 1, Y)):
        s.ev(t, x, y)
    s.raw(word(K_ADVANCE, t, 4095, 4095, 1))    # ADVANCE ignores x, y, p
    s.ev(t, X - 1, Y - 1)
    s.ev(t - (1 << 31), 3, 4)                   # d = 2^31: BACKWARDS
    s.ev(t - 1, 3, 4)                           # d = 2^32 - 1: BACKWARDS
    s.ev(t + (1 << 31), 3, 4)                   # d = 2^31 again
    s.adv(t - 7)
    s.ev(t, 4, 3)                               # d = 0: forward
    s.ev(t + 3, 4, 4)
    await tb.run(s.words, sink="random")
    tb.finish()


@cocotb.test
async def big_gaps(dut):
    """Time steps that take the divider path (d*BETA >= 3*TW) with small and large quotients,
    and starts at large timestamps: the tick stays exact."""
    tb = GGTB(dut)
    await tb.start()
    cfg, s, rng = tb.cfg, tb.stim, tb.rng
    tpo = cfg.ticks_per_output
    for seg in range(3):
        t = rng.randrange(1 << 32)
        for _ in range(12):
            s.ev(t, rng.randrange(cfg.sensor_w), rng.randrange(cfg.sensor_h), rng.randrange(2))
            s.ev(t + rng.randrange(50), rng.randrange(cfg.sensor_w), rng.randrange(cfg.sensor_h))
            t += s.ts(rng.choice([3, 4, 7, 13, tpo + 1, 3 * tpo - 1])) + rng.randrange(997)
        s.reset()
    await tb.run(s.words, sink="random")
    tb.finish()


@cocotb.test
async def event_file(dut):
    """A native event file (.evt, sample mode: events, ADVANCE(TW), RESET, twice) streamed by
    EventsDriver.send_file."""
    import tempfile
    from efgcn import events as evmod
    tb = GGTB(dut)
    await tb.start()
    cfg, rng = tb.cfg, tb.rng
    parts = []
    t0 = 0
    for _ in range(2):
        n = 60
        t = np.sort(np.array([rng.randrange(cfg.time_window_us) for _ in range(n)])) + t0
        x = [rng.randrange(cfg.sensor_w) for _ in range(n)]
        y = [rng.randrange(cfg.sensor_h) for _ in range(n)]
        p = [rng.randrange(2) for _ in range(n)]
        parts += [evmod.make_events(x, y, t, p), evmod.advance(t0 + cfg.time_window_us),
                  evmod.reset()]
        t0 += 10 * cfg.time_window_us
    events = evmod.concat(*parts)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "sample.evt"
        evmod.write_evt(path, events, cfg.sensor_w, cfg.sensor_h)
        from efgcn.golden import packing
        words = [int(w) for w in packing.pack_events(evmod.read_events(path)[0])]
        exp, norm = expected_tokens(cfg, words)
        tb.bound(tb.stream_cycles(exp, len(words)) + 100, f"{len(words)} beats of a file")
        for e in exp:
            tb.sb.expect(e)
        tb.set_sink("random")
        sent = await tb.drv.send_file(path)
    assert [int(w) for w in sent] == words
    limit = tb.cycle + tb.budget(exp, len(words))
    while tb.sb.expected:
        await RisingEdge(tb.clk)
        assert tb.cycle < limit, f"timeout, {len(tb.sb.expected)} tokens missing"
    await ClockCycles(tb.clk, 100)
    tb.account(exp, norm)
    tb.check_counters()
    tb.finish()


@cocotb.test
async def huge_gap(dut):
    """The largest forward step, d = 2^31 - 1 µs (every channel in between closes: long; only
    in the slow suite)."""
    tb = GGTB(dut)
    await tb.start()
    s = tb.stim
    t = 123457
    s.ev(t, 1, 1)
    s.ev(t + (1 << 31) - 1, 1, 2)
    s.ev(t + (1 << 31) - 1 + s.ts(1), 2, 2)
    await tb.run(s.words, settle=50)
    tb.finish()


@cocotb.test
async def bench(dut):
    """Benchmark (scripts/bench_event_half.py): sustained cycles per event for a
    saturating stream and the event latency (input beat accepted -> token out)."""
    tb = GGTB(dut)
    await tb.start()
    cfg, rng = tb.cfg, tb.rng
    await ClockCycles(tb.clk, cfg.beta ** 2 // 2 + 20)      # past the power-up clear
    # latency: single events on an idle core. A segment's first timed beat goes through the
    # divider (start rule: tick = ts*BETA/TW from scratch), later ones take the fast path.
    lat, lat_first = [], []
    for i in range(8):                      # ADVANCE (start), pause, EVENT, pause, RESET
        s = Stim(cfg)
        t = s.ts((i + 1) * cfg.ticks_per_output)    # first channel of a period: no CLOSE
        s.adv(t)
        s.ev(t + 1, rng.randrange(cfg.sensor_w), rng.randrange(cfg.sensor_h))
        s.ev(t + 2, rng.randrange(cfg.sensor_w), rng.randrange(cfg.sensor_h))
        s.reset()
        exp, norm = expected_tokens(cfg, s.words)
        assert [e.kind for e in exp[:2]] == [TOK_EVENT, TOK_EVENT]   # then the RESET flush
        for e in exp:
            tb.sb.expect(e)
        a0, t0 = len(tb.accept_cycles), len(tb.token_log)
        for w in s.words:
            await tb.drv.send_beats([w])
            await tb.drv.wait()
            await ClockCycles(tb.clk, 100)
        await ClockCycles(tb.clk, cfg.beta ** 2 // 2 + 100)
        assert not tb.sb.expected and len(tb.token_log) == t0 + len(exp)
        lat.append(tb.token_log[t0][0] - tb.accept_cycles[a0 + 1])
        lat.append(tb.token_log[t0 + 1][0] - tb.accept_cycles[a0 + 2])
        tb.account(exp, norm)
    # segment start: an event as the first beat
    for i in range(4):
        s = Stim(cfg)
        s.ev(s.ts((i + 1) * cfg.ticks_per_output), 1, 1)
        s.reset()
        a0, t0 = len(tb.accept_cycles), len(tb.token_log)
        await tb.run(s.words, settle=cfg.beta ** 2 // 2 + 100)
        lat_first.append(tb.token_log[t0][0] - tb.accept_cycles[a0])
    # cadence: saturating same-channel stream
    s = Stim(cfg)
    n = 400
    for _ in range(n):
        s.ev(s.ts(40), rng.randrange(cfg.sensor_w), rng.randrange(cfg.sensor_h), rng.randrange(2))
    t0 = len(tb.token_log)
    await tb.run(s.words)
    cyc = [c for c, k in tb.token_log[t0:] if k == TOK_EVENT]
    steady = cyc[len(cyc) // 4:]
    cpe = (steady[-1] - steady[0]) / (len(steady) - 1)
    res = {"config": cfg.name, "sim": cocotb.SIM_NAME, "II": cfg.ii,
           "cycles_per_event": cpe, "cycles_per_event_min_gap": int(np.min(np.diff(steady))),
           "cycles_per_event_max_gap": int(np.max(np.diff(steady))),
           "events_measured": len(steady),
           "latency_cycles": int(np.median(lat)), "latency_cycles_all": lat,
           "latency_cycles_segment_start": int(np.median(lat_first)),
           "throughput_meps_at_200mhz": 200.0 / cpe}
    tb.log.info("bench: %s", res)
    out = os.environ.get("EFGCN_BENCH_OUT")
    if out:
        Path(out).write_text(json.dumps(res, indent=2) + "\n")
    tb.finish()


# ----------------------------------------------------------------------------------------------
# Build/run conventions (efgcn_tb.cli and pytest)

RTL = Path(__file__).resolve().parents[2] / "rtl" / "sv"
SOURCES = ["efgcn_fifo.sv", "u_gg_nm_ram.sv", "u_gg_normalise.sv", "u_gg_edges.sv",
           "u_generate_graph.sv"]
# cocotb test selections (COCOTB_TEST_FILTER regexes on the test names)
SLOW_ONLY = ["huge_gap", "bench"]
QUICK = ["random_stream/src=random/sink=random", "borders_corners", "dt_sweep", "max_rate_burst",
         "cadence", "reset_mid_stream", "ts_wrap", "big_gaps"]
ICARUS = ["random_stream/src=random/sink=random", "borders_corners", "reset_mid_stream",
          "refusals", "dt_sweep", "big_gaps"]


def select_tests(names=None, exclude=SLOW_ONLY) -> str:
    """A COCOTB_TEST_FILTER regex: the named tests, or every test but `exclude`."""
    if names:
        from efgcn_tb.runner import exact_test_filter
        return exact_test_filter(names)
    return r"\.(?!(" + "|".join(exclude) + r")$)[^.]+$"


def sim_args(config: str | None = None) -> dict:
    """efgcn_tb.runner.run() arguments for one configuration (default tiny-32)."""
    from efgcn_tb.runner import config_sources
    config = config or DEFAULT_CONFIG
    return {"sources": [*config_sources(config), *(RTL / f for f in SOURCES)], "config": config,
            "extra_env": {"COCOTB_TEST_FILTER": select_tests()}}


CASES = [
    ("verilator", "tiny-32", None),
    # the larger shapes of the same RTL (100 s each on Verilator): EFGCN_LONG
    pytest.param("verilator", "tiny-64", None, marks=pytest.mark.slow),
    pytest.param("verilator", "b-128-100ms", QUICK, marks=pytest.mark.slow),
    # faster cadences (-ii<N>): a banked NM, 2 (II = 8) and 4 (II = 4) banks
    ("verilator", "tiny-32-ii8", QUICK),
    ("verilator", "tiny-32-ii4", None),
    pytest.param("icarus", "tiny-32", ICARUS, marks=pytest.mark.icarus, id="icarus-tiny-32"),
    pytest.param("icarus", "tiny-32-ii4", ICARUS, marks=pytest.mark.icarus,
                 id="icarus-tiny-32-ii4"),
]


@pytest.mark.parametrize("sim,config,tests", CASES)
def test_u_generate_graph(sim, config, tests):
    from efgcn_tb.runner import run
    args = sim_args(config)
    args["extra_env"] = {"COCOTB_TEST_FILTER": select_tests(tests)}
    run("u_generate_graph", test_module="test_u_generate_graph", sim=sim, **args)


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("EFGCN_LONG"), reason="slow: set EFGCN_LONG=1")
def test_u_generate_graph_huge_gap():
    """d = 2^31 - 1 on b-128-100ms: ~690k CLOSE tokens."""
    from efgcn_tb.runner import run
    args = sim_args("b-128-100ms")
    args["extra_env"] = {"COCOTB_TEST_FILTER": select_tests(["huge_gap"])}
    run("u_generate_graph", test_module="test_u_generate_graph", sim="verilator", **args)


@pytest.mark.icarus
def test_u_generate_graph_stuck_input():
    """s_axis_tready held at 0: the watchdog names the input handshake within seconds."""
    from efgcn_tb.runner import SIM_BUILD, run
    from efgcn_tb.watchdog import expect_stall
    expect_stall(run, "s_axis", "s_axis_tready", wall_s=15, module="u_generate_graph",
                 test_module="test_u_generate_graph", sim="icarus", testcase="borders_corners",
                 build_dir=SIM_BUILD / "u_generate_graph" / "icarus" / "stuck",
                 **sim_args("tiny-32"))
