"""cocotb tests for rtl/sv/u_maxpool.sv in pool1 mode, and for the whole event half
(rtl/sv/u_event_half.sv: u_generate_graph -> u_async_conv -> u_maxpool, input beats
through the cocotbext-axi EventsDriver); pytest entries and sim_args() are at the bottom.

The TB models the pool1 memory (one address, read data one cycle after mem_rd_o, garbage --
X on Icarus -- in every other cycle) and the consumer side of the channel handshake. Checked
bit-exactly and in order against the golden model:
  * every memory write: (address, adjacency after OR, features after max) =
    efgcn.golden.layers.pool1_writes, event by event;
  * every channel close: close_first and the whole memory block = pool1_channel; the model
    then starts the next channel on a cleared block (the feature memory's buffer switch).
Protocol checks: never mem_rd_o and mem_we_o together, no write in a close-handshake cycle,
token-stream valid/ready rules, the input stalls while a close is refused.
"""
from __future__ import annotations

import itertools
import json
import os
import random
from pathlib import Path
from typing import NamedTuple

import cocotb
import numpy as np
import pytest
from cocotb.triggers import FallingEdge, ReadOnly
from cocotb.types import LogicArray

from efgcn_tb.clock import TB
from efgcn_tb.events_driver import EventsDriver
from efgcn_tb.scoreboard import Scoreboard
from efgcn_tb.directed import DIRECTED, beats_stimulus
from efgcn_tb.pauses import pauses
from efgcn_tb.token_stimulus import golden_stimulus, random_events, random_slots, token_list
from efgcn_tb.tokens import TOK_CLOSE, TOK_EVENT, TOK_RESET, Token, TokenDriver, cycle_now
from efgcn_tb.variants import generated_sources, make_params, variant

from efgcn.config import ADJ_BITS, N_SLOTS
from efgcn.golden import layers, packing, stream
from efgcn.golden.graph import EdgeSlots

ROOT = Path(__file__).resolve().parents[2]
RTL = ROOT / "rtl" / "sv"
TOPLEVEL = os.environ.get("COCOTB_TOPLEVEL", "u_maxpool")
ADJ_MASK = (1 << ADJ_BITS) - 1


class Write(NamedTuple):
    addr: int
    adj: int
    feat: tuple


class PoolTB(TB):
    def __init__(self, dut):
        super().__init__(dut)
        self.name = os.environ.get("EFGCN_CONFIG", DEFAULT)
        self.cfg, recipe, _ = variant(self.name)
        self.qp = make_params(self.cfg, recipe)
        self.bits, self.dim = self.cfg.bits[0], self.cfg.dim(1)
        self.g1 = self.cfg.beta // 4
        self.dw = ADJ_BITS + self.bits * self.dim
        self.rng = random.Random(cocotb.RANDOM_SEED)
        self.nrng = np.random.default_rng(cocotb.RANDOM_SEED)
        self.sb_wr = Scoreboard(f"{TOPLEVEL}[{self.name}] writes", self.log)
        self.sb_cl = Scoreboard(f"{TOPLEVEL}[{self.name}] closes", self.log)
        self.words: dict[int, int] = {}
        self.icarus = cocotb.SIM_NAME.lower().startswith("icarus")
        self.close_stalls = 0
        self.write_cycles: list[int] = []
        self.cycle = 0
        dut.mem_rdata_i.value = 0
        dut.close_ready_i.value = 0
        from efgcn_tb.pauses import PAUSE_RUN
        self.src = self.close = "none"
        self.held = PAUSE_RUN            # the longest close refusal a test makes
        if TOPLEVEL == "u_maxpool":      # the input waits behind a refused close
            self.watch("s_tok", "s_tok_valid_i", "s_tok_ready_o", lambda: 4 * (self.held + 8))

    def stream_bound(self, items, per_token: int, extra: int = 0) -> None:
        from efgcn_tb.pauses import PAUSE_SHARE
        from efgcn_tb.tokens import stream_cycles
        src = self.src if self.src in PAUSE_SHARE else "burst"   # EventsDriver's own kinds
        self.bound(stream_cycles(items, per_token, src, self.close) + self.held + 100 + extra,
                   f"{len(items)} stream items")

    def start(self, src: str = "none", close: str = "none", with_feat: bool = True) -> None:
        self.src, self.close = src, close
        self.drv = TokenDriver(self.dut, self.clk, pause=pauses(src, self.rng),
                               with_feat=with_feat)
        self.close_pause = pauses(close, self.rng)
        cocotb.start_soon(self._memory())

    def garbage(self):
        if self.icarus:
            return LogicArray("X" * self.dw)
        return self.rng.getrandbits(self.dw)

    def unpack(self, w: int) -> tuple[int, tuple]:
        m = (1 << self.bits) - 1
        return w & ADJ_MASK, tuple((w >> (ADJ_BITS + self.bits * f)) & m for f in range(self.dim))

    def snapshot(self) -> tuple[np.ndarray, np.ndarray]:
        adj = np.zeros((self.g1, self.g1), np.int64)
        feat = np.zeros((self.g1, self.g1, self.dim), np.int64)
        for a, w in self.words.items():
            adj[a // self.g1, a % self.g1], feat[a // self.g1, a % self.g1] = self.unpack(w)
        return adj, feat

    async def _memory(self) -> None:
        dut = self.dut
        pending = None
        while True:
            await FallingEdge(self.clk)
            self.cycle += 1
            dut.mem_rdata_i.value = self.garbage() if pending is None else pending
            pending = None
            ready = not next(self.close_pause)
            dut.close_ready_i.value = int(ready)
            await ReadOnly()
            rd, we = int(dut.mem_rd_o.value), int(dut.mem_we_o.value)
            assert not (rd and we), "mem_rd_o and mem_we_o in the same cycle (one address)"
            if we:
                addr, w = int(dut.mem_addr_o.value), int(dut.mem_wdata_o.value)
                assert addr < self.g1 * self.g1
                self.words[addr] = w
                adj, feat = self.unpack(w)
                self.write_cycles.append(cycle_now())
                self.sb_wr.got(Write(addr, adj, feat))
            if rd:
                pending = self.words.get(int(dut.mem_addr_o.value), 0)
            if int(dut.close_valid_o.value):
                if ready:
                    assert not we, "a write in the close-handshake cycle"
                    adj, feat = self.snapshot()
                    self.sb_cl.got({"first": int(dut.close_first_o.value), "adj": adj,
                                    "feat": feat})
                    self.words = {}
                else:
                    self.close_stalls += 1

    def expect(self, tokens: np.ndarray, slots: EdgeSlots, feats: np.ndarray) -> None:
        """Expected writes and closes of golden tokens (EVENT rows with slots and features)."""
        ev = tokens[tokens["kind"] == TOK_EVENT]
        assert len(ev) == len(slots) == len(feats)
        addr, adj, feat = layers.pool1_writes(self.cfg, ev, feats, slots)
        for a, j, f in zip(addr, adj, feat):
            self.sb_wr.expect(Write(int(a), int(j), tuple(int(v) for v in f)))
        eadj = layers.event_adjacency(self.cfg, ev, slots)
        seen = set()
        for t in tokens[tokens["kind"] == TOK_CLOSE]:
            seg, chan = int(t["seg"]), int(t["chan"])
            ch = layers.pool1_channel(self.cfg, seg, chan, ev, feats, eadj)
            self.sb_cl.expect({"first": int(seg not in seen), "adj": ch.adj, "feat": ch.feat})
            seen.add(seg)

    def random_feats(self, n: int) -> np.ndarray:
        return self.nrng.integers(0, 1 << self.bits, size=(n, self.dim))

    def run(self, tokens: np.ndarray, slots: EdgeSlots, feats: np.ndarray) -> None:
        self.expect(tokens, slots, feats)
        items = token_list(self.cfg, tokens, slots, feats, self.bits)
        self.stream_bound(items, 4)          # a read-modify-write, a close handshake
        self.drv.send(items)

    async def finish(self, limit: int = 400_000) -> None:
        await self.drv.wait_done(limit)
        for _ in range(limit):
            if not self.sb_wr.expected and not self.sb_cl.expected:
                break
            await FallingEdge(self.clk)
        for _ in range(40):
            await FallingEdge(self.clk)
        self.sb_wr.finish()
        self.sb_cl.finish()


def synth_tokens(items) -> np.ndarray:
    """Golden-shaped tokens from ("E", x, y, tick[, p]), ("C",), ("R",) items: chan = tick // 4
    for events; a CLOSE closes the current channel (the first event's, then one up per CLOSE);
    a RESET starts a new segment. Events must lie in the current channel."""
    out = np.zeros(len(items), stream.TOKEN_DTYPE)
    seg, cur = 0, None
    for i, it in enumerate(items):
        if it[0] == "E":
            x, y, tick = it[1], it[2], it[3]
            p = it[4] if len(it) > 4 else 0
            if cur is None:
                cur = tick // 4
            assert tick // 4 == cur, f"item {i}: event of channel {tick // 4} in {cur}"
            out[i] = (TOK_EVENT, x, y, tick, p, cur, seg, i)
        elif it[0] == "C":
            if cur is None:
                cur = 0
            out[i]["kind"], out[i]["chan"], out[i]["seg"] = TOK_CLOSE, cur, seg
            cur += 1
        else:
            out[i]["kind"], out[i]["seg"] = TOK_RESET, seg
            seg, cur = seg + 1, None
    return out


def skip_unless(top: str):
    return cocotb.skipif(TOPLEVEL != top, reason=f"needs toplevel {top}")


# ---- u_maxpool tests ---------------------------------------------------------------------------
@skip_unless("u_maxpool")
@cocotb.test
@cocotb.parametrize((("src", "close"), [("none", "none"), ("random", "random"),
                                        ("burst", "burst"), ("none", "heavy")]))
async def pool_golden_stream(dut, src: str, close: str):
    """A golden stream with hot spots (many events per cell), RESETs, idle channels; random
    features; stalls on the token input and on close_ready."""
    tb = PoolTB(dut)
    await tb.reset()
    tb.start(src, close)
    st = golden_stimulus(tb.cfg, random_events(tb.cfg, tb.nrng, 300, hot=4, resets=2, gaps=2))
    tb.run(st.tokens, st.slots, tb.random_feats(len(st.events)))
    await tb.finish()
    tb.log.info("%d events, %d closes, %d close stall cycles", len(st.events),
                tb.sb_cl.compared, tb.close_stalls)


@skip_unless("u_maxpool")
@cocotb.test
@cocotb.parametrize(stream=list(DIRECTED))
async def pool_directed_stream(dut, stream: str):
    """The shared directed streams (efgcn_tb.directed.DIRECTED: borders and corners, repeated
    pixel, dt 0..5 and beyond, max-rate burst, idle gaps, ADVANCE-only with empty channels,
    RESET mid-stream, timestamp and tick wrap): golden tokens and slots, random features."""
    tb = PoolTB(dut)
    await tb.reset()
    tb.start("none" if stream == "max_rate" else "random", "random")
    st = beats_stimulus(tb.cfg, DIRECTED[stream](tb.cfg, tb.rng))
    tb.run(st.tokens, st.slots, tb.random_feats(len(st.events)))
    await tb.finish()
    tb.log.info("%s: %d events, %d writes, %d closes", stream, len(st.events),
                tb.sb_wr.compared, tb.sb_cl.compared)


@skip_unless("u_maxpool")
@cocotb.test
async def pool_random_slots(dut):
    """Golden token structure with unconstrained slot records: every adjacency bit, pdx/pdy
    of -1/+1 from any x mod 4, y mod 4, pdt from any tick mod 4 and dt."""
    tb = PoolTB(dut)
    await tb.reset()
    tb.start("random", "random")
    st = golden_stimulus(tb.cfg, random_events(tb.cfg, tb.nrng, 300, hot=3, resets=1))
    slots = random_slots(tb.nrng, len(st.events), 0.3)
    tb.run(st.tokens, slots, tb.random_feats(len(st.events)))
    await tb.finish()


@skip_unless("u_maxpool")
@cocotb.test
@cocotb.parametrize(close=["none", "random"])
async def pool_same_cell_rmw(dut, close: str):
    """Back-to-back read-modify-writes at full rate on one cell and on interleaved cells
    (A^n, ABAB, AAB, ABA, ABBA, ABCA, ABCDABCD), with rising, falling and random features;
    the input must run at one EVENT per 2 cycles."""
    tb = PoolTB(dut)
    await tb.reset()
    tb.start("none", close)
    g = tb.cfg.beta
    cells = [(0, 0), (4, 0), (0, 4), (g - 4, g - 4)]
    patterns = ["A" * 12, "AB" * 8, "AAB", "ABA", "ABBA", "ABCA", "ABCD" * 3, "AABBAABB", "A"]
    items, tick = [], 40
    for pat in patterns:
        for j, c in enumerate(pat):
            cx, cy = cells["ABCD".index(c)]
            items.append(("E", cx + tb.rng.randrange(4), cy + tb.rng.randrange(4),
                          tick + (j * 4) // len(pat), tb.rng.randrange(2)))
        items.append(("C",))
        tick += 4
    toks = synth_tokens(items)
    n = int((toks["kind"] == TOK_EVENT).sum())
    feats = tb.random_feats(n)
    ramp = np.arange(n)[:, None] % (1 << tb.bits)
    feats[: n // 3] = ramp[: n // 3]                                   # rising
    feats[n // 3: 2 * n // 3] = ((1 << tb.bits) - 1 - ramp[n // 3: 2 * n // 3])  # falling
    slots = random_slots(tb.nrng, n, 0.2)
    tb.run(toks, slots, feats)
    await tb.finish()
    if close == "none":
        acc = np.array(tb.drv.accepted)
        run = np.diff(acc[:12])                                        # the A^12 burst
        assert (run == 2).all(), f"input spacing in a burst: {run.tolist()}"
        wr = np.diff(np.array(tb.write_cycles[:12]))
        assert (wr == 2).all(), f"write spacing in a burst: {wr.tolist()}"


@skip_unless("u_maxpool")
@cocotb.test
async def pool_borders_and_dt(dut):
    """Corners and borders with all 29 slots connected, every dt 0..3 against every
    tick mod 4 (pdt), and single slots at every border pixel."""
    tb = PoolTB(dut)
    await tb.reset()
    tb.start("rare", "none")
    g = tb.cfg.beta
    edge = [0, 1, 2, 3, g - 4, g - 3, g - 2, g - 1]
    items, rows = [], []
    base = 400
    for tmod in range(4):
        for dt in range(4):
            for x, y in [(0, 0), (g - 1, 0), (0, g - 1), (g - 1, g - 1),
                         (tb.rng.choice(edge), tb.rng.choice(edge))]:
                items.append(("E", x, y, base + tmod, tb.rng.randrange(2)))
                rows.append(([1] * N_SLOTS, [dt] * N_SLOTS))
        items.append(("C",))
        base += 4
    for s in range(N_SLOTS):
        x, y = tb.rng.choice(edge), tb.rng.choice(edge)
        items.append(("E", x, y, base + tb.rng.randrange(4), 1))
        c = [0] * N_SLOTS
        c[s] = 1
        rows.append((c, [tb.rng.randrange(4) * v for v in c]))
        if s % 8 == 7:
            items.append(("C",))
            base += 4
    items.append(("C",))
    toks = synth_tokens(items)
    conn = np.array([r[0] for r in rows], bool)
    slots = EdgeSlots(conn, np.array([r[1] for r in rows], np.uint8),
                      (tb.nrng.integers(0, 2, size=conn.shape) * conn).astype(np.uint8))
    tb.run(toks, slots, tb.random_feats(len(rows)))
    await tb.finish()


@skip_unless("u_maxpool")
@cocotb.test
async def pool_closes_and_resets(dut):
    """Empty channels, RESET on an unstarted core, RESET twice, RESET mid-stream, and a close
    refused for 150 cycles: the token input stalls behind it and nothing of the next channel
    is written before the handshake."""
    tb = PoolTB(dut)
    await tb.reset()
    stall = itertools.chain(itertools.repeat(True, 150), itertools.repeat(False))
    tb.held = 150
    tb.drv = TokenDriver(tb.dut, tb.clk, with_feat=True)
    tb.close_pause = stall
    cocotb.start_soon(tb._memory())
    items = [("R",), ("C",), ("C",),
             ("E", 5, 5, 9), ("E", 6, 5, 9), ("E", 5, 6, 10), ("C",),
             ("E", 1, 1, 12), ("E", 9, 1, 13), ("C",), ("C",), ("R",), ("R",),
             ("C",), ("E", 2, 2, 4), ("E", 2, 3, 5), ("C",), ("R",),
             ("E", 7, 7, 100), ("C",), ("C",), ("C",)]
    toks = synth_tokens(items)
    n = int((toks["kind"] == TOK_EVENT).sum())
    slots = random_slots(tb.nrng, n, 0.5)
    tb.run(toks, slots, tb.random_feats(n))
    for _ in range(60):
        await FallingEdge(tb.clk)
    # the first CLOSE (token 1) is refused: only tokens 0..2 can have been taken (the RESET,
    # the CLOSE in the op register, and none after it)
    assert len(tb.drv.accepted) <= 2, f"{len(tb.drv.accepted)} tokens taken behind a refused close"
    assert tb.sb_cl.compared == 0 and not tb.sb_cl.received
    await tb.finish()
    assert tb.close_stalls >= 140


@skip_unless("u_maxpool")
@cocotb.test
async def pool_rst_in_flight(dut):
    """rst_i with ops in the pipeline and a close pending: the writes before it are right
    (golden prefix), nothing is written or closed during or right after it, close_first is
    set again (a new segment), and a new stream on a cleared memory is bit-exact."""
    tb = PoolTB(dut)
    await tb.reset()
    tb.start("none", "random")
    st = golden_stimulus(tb.cfg, random_events(tb.cfg, tb.nrng, 120, hot=3))
    tb.run(st.tokens, st.slots, tb.random_feats(len(st.events)))
    for _ in range(60):
        await FallingEdge(tb.clk)
    n_wr = tb.sb_wr.compared
    assert n_wr > 0 and tb.sb_wr.expected, f"{n_wr} writes before rst_i"
    tb.drv.abort()
    await tb.reset(2)
    await ReadOnly()
    assert int(dut.mem_we_o.value) == 0 and int(dut.close_valid_o.value) == 0
    assert int(dut.s_tok_ready_o.value) == 1
    tb.sb_wr.discard_pending()
    tb.sb_cl.discard_pending()
    tb.words = {}                        # the feature memory's block is cleared with the core
    await FallingEdge(tb.clk)
    items = [("E", 3, 3, 9), ("E", 4, 3, 9), ("C",), ("E", 3, 3, 13), ("C",)]
    toks = synth_tokens(items)
    n = int((toks["kind"] == TOK_EVENT).sum())
    tb.run(toks, random_slots(tb.nrng, n, 0.5), tb.random_feats(n))
    await tb.finish()
    tb.log.info("%d writes before rst_i", n_wr)


# ---- event half: u_generate_graph -> u_async_conv -> u_maxpool ----------------------------------
class HalfTB(PoolTB):
    """The whole event half (rtl/sv/u_event_half.sv, as efgcn_top instantiates it): input
    beats through the cocotbext-axi EventsDriver; pool1 writes and closes checked against
    the golden chain normalise_beats -> edge_slots -> conv1 -> pool1."""

    def __init__(self, dut):
        super().__init__(dut)
        self.ev_drv = EventsDriver(dut, self.clk, self.rst)
        self.beat_cycles: list[int] = []
        cocotb.start_soon(self._watch_input())
        # the input waits for the NM clear or behind a refused close
        self.watch("s_axis", "s_axis_tvalid", "s_axis_tready",
                   lambda: 4 * (self.cfg.beta ** 2 // 2 + self.held + 8))

    async def _watch_input(self) -> None:
        while True:
            await FallingEdge(self.clk)
            await ReadOnly()
            if self.dut.s_axis_tvalid.value == 1 and self.dut.s_axis_tready.value == 1:
                self.beat_cycles.append(cycle_now())

    def start(self, src: str = "none", close: str = "none") -> None:
        self.src, self.close = src, close
        self.ev_drv.set_pause(src, self.rng)
        self.close_pause = pauses(close, self.rng)
        cocotb.start_soon(self._memory())

    async def run_beats(self, words) -> None:
        st = beats_stimulus(self.cfg, words)
        feats = layers.conv1(self.qp.layers[0], self.qp.pol_code, st.events, st.slots)
        self.expect(st.tokens, st.slots, feats)
        n_resets = int((st.tokens["kind"] == TOK_RESET).sum())
        self.stream_bound(list(words), 2 * self.cfg.ii,       # the async conv's cadence
                          extra=(n_resets + 1) * self.cfg.beta ** 2 // 2)
        await self.ev_drv.send_beats(words)

    async def finish(self, limit: int = 400_000) -> None:
        await self.ev_drv.wait()
        for _ in range(limit):
            if not self.sb_wr.expected and not self.sb_cl.expected:
                break
            await FallingEdge(self.clk)
        for _ in range(60):
            await FallingEdge(self.clk)
        self.sb_wr.finish()
        self.sb_cl.finish()


def _random_beats(tb: PoolTB, n: int) -> list[int]:
    ev = random_events(tb.cfg, tb.nrng, n, hot=4, resets=1, gaps=1)
    return [int(w) for w in packing.pack_events(ev)]


@skip_unless("u_event_half")
@cocotb.test
@cocotb.parametrize((("stream", "src", "close"), [("random", "none", "none"),
                                                   ("random", "bursty", "random"),
                                                   ("ts_wrap", "random", "random"),
                                                   ("reset_mid", "none", "random")]))
async def half_stream(dut, stream: str, src: str, close: str):
    """graph generation + conv1 + pool1 on input beats: every pool1 write and close against
    the golden chain, with input pauses and close stalls."""
    tb = HalfTB(dut)
    await tb.reset()
    tb.start(src, close)
    words = _random_beats(tb, 250) if stream == "random" else DIRECTED[stream](tb.cfg, tb.rng)
    await tb.run_beats(words)
    await tb.finish()


@skip_unless("u_event_half")
@cocotb.test
async def half_bench(dut):
    """Event half benchmark: latency from an isolated input beat's handshake to its pool1
    memory write, and the sustained cadence (cycles between pool1 writes) for a saturating
    stream of events in one channel; JSON to $EFGCN_BENCH_OUT if set."""
    from efgcn_tb.directed import Stim
    tb = HalfTB(dut)
    await tb.reset()
    tb.start("none", "none")
    cfg = tb.cfg
    tb.bound(cfg.beta ** 2 // 2 + 50 + 6 * 400 + 300 * 2 * cfg.ii + 100, "bench stream")
    for _ in range(cfg.beta ** 2 // 2 + 50):          # past the power-up NM clear
        await FallingEdge(tb.clk)
    s = Stim(cfg)
    t0 = s.ts(8 * cfg.ticks_per_output)             # first channel of an output period
    lat = []
    for i in range(6):                               # isolated events, same channel
        w = Stim(cfg)
        w.ev(t0 + i, tb.rng.randrange(cfg.sensor_w), tb.rng.randrange(cfg.sensor_h),
             tb.rng.randrange(2))
        s.words += w.words
    n_sat = 300
    sat = Stim(cfg)
    for _ in range(n_sat):
        sat.ev(t0 + 10, tb.rng.randrange(cfg.sensor_w), tb.rng.randrange(cfg.sensor_h),
               tb.rng.randrange(2))
    sat.adv(s.ts(9 * cfg.ticks_per_output))         # closes the channels
    words = s.words + sat.words
    st = beats_stimulus(cfg, words)
    feats = layers.conv1(tb.qp.layers[0], tb.qp.pol_code, st.events, st.slots)
    tb.expect(st.tokens, st.slots, feats)
    for k, w in enumerate(s.words):                  # one at a time, idle core
        nb, nw = len(tb.beat_cycles), len(tb.write_cycles)
        await tb.ev_drv.send_beats([w])
        for _ in range(400):
            await FallingEdge(tb.clk)
        assert len(tb.write_cycles) == nw + 1
        lat.append(tb.write_cycles[nw] - tb.beat_cycles[nb])
    nw = len(tb.write_cycles)
    await tb.ev_drv.send_beats(sat.words)
    await tb.finish()
    wr = np.array(tb.write_cycles[nw:nw + n_sat])
    steady = np.diff(wr[n_sat // 4:])
    r = {"toplevel": TOPLEVEL, "variant": tb.name, "II": cfg.ii,
         "latency_beat_to_pool1_write": int(np.median(lat)), "latency_all": lat,
         "cycles_per_event": float(np.mean(steady)),
         "cycles_per_event_min": int(steady.min()), "cycles_per_event_max": int(steady.max()),
         "events_measured": int(steady.size + 1),
         "events_per_s_at_200MHz": 200e6 / float(np.mean(steady))}
    tb.log.info("event half: %s", r)
    assert r["cycles_per_event"] == cfg.ii, r
    out = os.environ.get("EFGCN_BENCH_OUT")
    if out:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(json.dumps(r, indent=2) + "\n")


# ---- build/run conventions (efgcn_tb.cli and pytest) --------------------------------------
DEFAULT = "tiny-32"
DEFAULT_SUITE = ["tiny-32", "tiny-64-6bit"]
EXTRA_SUITE = ["s-128-100ms-6bit", "b-128-100ms"]
POOL_FILES = ["u_mp_adj1.sv", "u_mp_rmw.sv", "u_maxpool.sv"]
GG_FILES = ["u_gg_nm_ram.sv", "u_gg_normalise.sv", "u_gg_edges.sv", "u_generate_graph.sv"]
CONV_FILES = ["efgcn_fifo.sv", "efgcn_requant.sv", "u_ac_unit.sv", "u_async_conv.sv"]


def sim_args(config: str | None = None, toplevel: str = "u_maxpool") -> dict:
    """efgcn_tb.runner.run() arguments: u_maxpool alone, or toplevel="u_event_half"."""
    name = config or DEFAULT
    cfg, recipe, hdl = variant(name)
    gen = generated_sources(name, cfg, recipe)
    if toplevel == "u_event_half":
        return {"sources": gen + [RTL / f for f in CONV_FILES + GG_FILES + POOL_FILES]
                + [RTL / "u_event_half.sv"], "parameters": hdl, "config": name,
                "toplevel": toplevel}
    return {"sources": gen + [RTL / f for f in POOL_FILES], "config": name}


SIMS = ["verilator", pytest.param("icarus", marks=pytest.mark.icarus)]
LONG = pytest.mark.skipif(not os.environ.get("EFGCN_LONG"), reason="long: set EFGCN_LONG=1")


@pytest.mark.parametrize("config", DEFAULT_SUITE)
@pytest.mark.parametrize("sim", SIMS)
def test_u_maxpool(sim, config):
    from efgcn_tb.runner import run
    run("u_maxpool", test_module="test_u_maxpool", sim=sim, **sim_args(config))


@pytest.mark.parametrize("sim,config", [
    ("verilator", "tiny-32"),
    ("verilator", "tiny-32-ii8"),     # -ii8: banked NM, 4 conv1 units, 8 cycles/event
    ("verilator", "tiny-32-ii4"),     # 4 NM banks, 8 conv1 units, pool1 at 1 event / 4 cycles
    pytest.param("icarus", "tiny-32", marks=[pytest.mark.icarus, pytest.mark.slow]),
    pytest.param("icarus", "tiny-32-ii4", marks=[pytest.mark.icarus, pytest.mark.slow]),
])   # Icarus: ~3 min each, slow suite
def test_event_half(sim, config):
    from efgcn_tb.runner import run
    run("u_event_half", test_module="test_u_maxpool", sim=sim,
        **sim_args(config, toplevel="u_event_half"))


@pytest.mark.slow
@LONG
@pytest.mark.parametrize("config", EXTRA_SUITE)
@pytest.mark.parametrize("sim", SIMS)
def test_u_maxpool_extra(sim, config):
    from efgcn_tb.runner import run
    run("u_maxpool", test_module="test_u_maxpool", sim=sim, **sim_args(config))


@pytest.mark.icarus
def test_u_maxpool_stuck_input():
    """s_tok_ready_o held at 0: the watchdog names the token input within seconds."""
    from efgcn_tb.runner import SIM_BUILD, run
    from efgcn_tb.watchdog import expect_stall
    expect_stall(run, "s_tok", "s_tok_ready_o", wall_s=15, module="u_maxpool",
                 test_module="test_u_maxpool", sim="icarus", testcase="pool_random_slots",
                 build_dir=SIM_BUILD / "u_maxpool" / "icarus" / "stuck", **sim_args("tiny-32"))
