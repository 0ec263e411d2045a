"""cocotb tests for rtl/sv/feature_mem.sv (three blocks per layer boundary).

The TB keeps a reference of the three-block protocol (docs/rtl-interfaces.md, reference-hw
§7): the channel being written (W), the newest complete one (C) and the one before (P), as
word dictionaries built from golden `Channel`s (efgcn_tb.channels: random, full, border,
empty channels and their memory words). Checked word by word, bit-exactly:
  * every consumer read: c_cur_o = word of C, c_prev_o = word of P (all zero when C is the
    first channel of its segment), including the zeros left by the consumer-driven clear;
  * every producer read (RMW) of W: the word written earlier in this channel, or zero;
  * reset: init_o high for exactly DEPTH cycles, every word of every block zero afterwards
    (on Icarus an uncleared word is X and fails the int conversion), an access during init
    sets init_err_o;
  * switch/clear: close_ready_o returns exactly DEPTH cycles after ch_done_i (the clear of
    the oldest block); an early close (overrun) is held, counted once and flagged (sticky),
    and the data stay exact;
  * the memory style elaborated is the one efgcn.config.feature_mem() chose (BRAM/URAM);
  * row overlap (a build with OVERLAP = 1, spec `<config>:<boundary>:overlap`; fm_early):
    the producer opens each channel right after the previous close and reports its rows
    (p_open_i, p_open_first_i, p_rows_i); the consumer starts it as soon as ch_valid_o
    rises (before the close), reads only rows < ch_rows_o, and every read is checked: cur =
    the channel being written (block W, then C once its close rotates the pointer
    mid-sweep), prev = the channel before it (C, then P); ch_rows_o < SIZE until the close;
    polite closes count no overrun, impolite ones are held and counted as before.
Consumer reads and producer writes run concurrently, with random gaps (stalls).
"""
from __future__ import annotations

import os
import random
from pathlib import Path

import cocotb
import numpy as np
import pytest
from cocotb.triggers import FallingEdge, ReadOnly, RisingEdge, gather

from efgcn_tb.channels import (channel_words, feat_word, make_config,
                               random_channel, wait_value)
from efgcn_tb.clock import TB
from efgcn_tb.scoreboard import Scoreboard

ROOT = Path(__file__).resolve().parents[2]
RTL = ROOT / "rtl" / "sv"
DEFAULT = "tiny-32:1"


def case(spec: str) -> tuple[object, int, dict]:
    """`config:boundary` -> (config, boundary, efgcn.config.feature_mem(boundary))."""
    name, b = spec.split(":")[:2]                 # a third field (overlap) is the build mode
    cfg = make_config(name)
    return cfg, int(b), cfg.feature_mem(int(b))


class FmTB(TB):
    def __init__(self, dut):
        super().__init__(dut)
        self.spec = os.environ.get("EFGCN_CONFIG", DEFAULT)
        self.cfg, self.boundary, self.fm = case(self.spec)
        self.depth, self.width = self.fm["depth"], self.fm["width"]
        assert int(dut.DEPTH.value) == self.depth and int(dut.WIDTH.value) == self.width
        self.g = int(round(self.depth ** 0.5))
        layer = {1: 1, 2: 2, 3: 3, 4: 4, 5: 5}[self.boundary]
        self.bits, self.dim = self.cfg.bits[layer - 1], self.cfg.dim(layer)
        self.adj = self.boundary != 5
        self.rng = random.Random(cocotb.RANDOM_SEED)
        self.nrng = np.random.default_rng(cocotb.RANDOM_SEED)
        self.sb = Scoreboard(f"feature_mem[{self.spec}] reads", self.log)
        self.psb = Scoreboard(f"feature_mem[{self.spec}] producer reads", self.log)
        for n in ("p_addr_i", "p_rd_i", "p_we_i", "p_wdata_i", "close_valid_i",
                  "close_first_i", "ch_done_i", "c_rd_i", "c_addr_i", "p_open_i",
                  "p_open_first_i", "p_rows_i"):
            getattr(dut, n).value = 0
        self.read_gap = 0.0
        self.write_gap = 0.0
        self.p_words: dict[int, int] = {}     # words of block P's channel (clean after init)
        # a close waits for the consumer's sweep of the channel before (gaps, rows written
        # slowly in fm_early: 3 cycles a cell) and the clear of the oldest block
        self.watch("close", "close_valid_i", "close_ready_o",
                   lambda: 4 * (self.sweep_cycles() + 3 * self.depth + 8))

    def sweep_cycles(self) -> int:
        return int(self.depth / (1 - self.read_gap)) + 8

    def channel_cycles(self, words) -> int:
        """One channel through the memory: its writes (with RMW reads and gaps), the
        consumer's sweep, the clear."""
        return int(1.5 * len(words) / (1 - self.write_gap)) + self.sweep_cycles() + self.depth

    # ---- stimulus ------------------------------------------------------------------------
    def words(self, kind: str, seg: int, index: int) -> dict[int, int]:
        ch = random_channel(self.nrng, self.g, self.dim, self.bits, kind, seg=seg, index=index)
        if self.adj:
            return channel_words(ch, self.bits)
        return {a: feat_word(f, self.bits) for a, f in
                ((y * self.g + x, ch.feat[y, x]) for y in range(self.g) for x in range(self.g))
                if feat_word(f, self.bits)}

    async def produce(self, words: dict[int, int], rmw: bool = True) -> None:
        """Write the words of one channel into W in random order with random gaps; with rmw,
        read some addresses back first (and after their write) and check them."""
        d = self.dut
        written: dict[int, int] = {}
        order = list(words.items())
        self.rng.shuffle(order)
        pending = None                     # expected producer read data, one cycle later
        for a, w in order:
            reads = [a] if rmw and self.rng.random() < 0.3 else []
            if reads and written and self.rng.random() < 0.5:
                reads.append(self.rng.choice(list(written)))
            for ra in reads:
                await FallingEdge(self.clk)
                if pending is not None:
                    self.psb.got(int(d.p_rdata_o.value))
                d.p_addr_i.value, d.p_rd_i.value, d.p_we_i.value = ra, 1, 0
                self.psb.expect(written.get(ra, 0))
                pending = ra
            while self.rng.random() < self.write_gap:
                await FallingEdge(self.clk)
                if pending is not None:
                    self.psb.got(int(d.p_rdata_o.value))
                    pending = None
                d.p_rd_i.value = d.p_we_i.value = 0
            await FallingEdge(self.clk)
            if pending is not None:
                self.psb.got(int(d.p_rdata_o.value))
                pending = None
            d.p_addr_i.value, d.p_wdata_i.value = a, w
            d.p_rd_i.value, d.p_we_i.value = self.rng.random() < 0.2, 1   # we wins over rd
            written[a] = w
        await FallingEdge(self.clk)
        if pending is not None:
            self.psb.got(int(d.p_rdata_o.value))
        d.p_rd_i.value = d.p_we_i.value = 0

    async def close(self, first: bool, polite: bool = True) -> int:
        """Close handshake; returns the cycles close_valid_i was held before it was taken."""
        d = self.dut
        if polite:
            await wait_value(d.close_ready_o, 1)
        await FallingEdge(self.clk)
        d.close_valid_i.value, d.close_first_i.value = 1, int(first)
        waited = 0
        while True:
            await ReadOnly()
            if int(d.close_ready_o.value):
                break
            await FallingEdge(self.clk)
            waited += 1
        await FallingEdge(self.clk)
        d.close_valid_i.value = d.close_first_i.value = 0
        return waited

    async def consume(self, cur: dict[int, int], prev: dict[int, int] | None) -> None:
        """Wait for ch_valid_o, read every address (random order, random gaps, each read
        checked against C and P), then pulse ch_done_i."""
        d = self.dut
        await wait_value(d.ch_valid_o, 1)
        first = int(d.ch_first_o.value)
        assert first == (prev is None), f"ch_first_o {first}, expected {int(prev is None)}"
        empty = int(d.ch_empty_o.value)           # closed channel: empty iff never written
        assert empty == int(not cur), f"ch_empty_o {empty} for a channel of {len(cur)} words"
        addrs = list(range(self.depth))
        self.rng.shuffle(addrs)
        pending = False
        for a in addrs:
            while self.rng.random() < self.read_gap:
                await FallingEdge(self.clk)
                d.c_rd_i.value = 0
            await FallingEdge(self.clk)
            if pending:
                self.sb.got(self._cdata())
            d.c_rd_i.value, d.c_addr_i.value = 1, a
            self.sb.expect((a, cur.get(a, 0), 0 if prev is None else prev.get(a, 0)))
            self._last = a
            pending = True
        await FallingEdge(self.clk)
        d.c_rd_i.value = 0
        self.sb.got(self._cdata())
        await FallingEdge(self.clk)             # data held while c_rd_i is low
        self.sb.expect((self._last, cur.get(self._last, 0),
                        0 if prev is None else prev.get(self._last, 0)))
        self.sb.got(self._cdata())
        assert int(d.ch_valid_o.value) == 1
        d.ch_done_i.value = 1
        await FallingEdge(self.clk)
        d.ch_done_i.value = 0
        await ReadOnly()
        # block P (the channel consumed before this one, whatever the first flag) is cleared
        # only if it was written: a clean block is all-zero already (close_ready_o at once)
        dirty = bool(self.p_words)
        self.p_words = cur
        assert int(d.ch_valid_o.value) == 0 and int(d.close_ready_o.value) == int(not dirty), \
            f"close_ready_o {int(d.close_ready_o.value)} after done, block P dirty {dirty}"

    def _cdata(self):
        d = self.dut
        return (self._last, int(d.c_cur_o.value), int(d.c_prev_o.value))

    async def start(self) -> None:
        # the clear after reset walks every word once; a test re-arms its own bound after it
        self.bound(self.depth, "reset and the clear of every word")
        await self.reset()
        self.p_words: dict[int, int] = {}     # words of block P's channel (clean after init)
        await wait_value(self.dut.init_o, 0)


def _chain(tb: FmTB, kinds: list[str], seg_every: int):
    """Channels as (words, first) with a new segment every seg_every channels."""
    out, seg, idx = [], 0, 0
    for n, k in enumerate(kinds):
        if seg_every and n and n % seg_every == 0:
            seg, idx = seg + 1, 0
        out.append((tb.words(k, seg, idx), idx == 0))
        idx += 1
    return out


async def _run_chain(tb: FmTB, chans, polite: bool = True) -> list[int]:
    """Producer writes channel n while the consumer reads n-1 and n-2; returns the wait
    cycles of every close."""
    waits: list[int] = []
    tb.bound(sum(tb.channel_cycles(w) for w, _ in chans), f"a chain of {len(chans)} channels")

    async def producer():
        for words, first in chans:
            await tb.produce(words)
            waits.append(await tb.close(first, polite=polite))

    async def consumer():
        for n, (words, first) in enumerate(chans):
            prev = None if first else chans[n - 1][0]
            await tb.consume(words, prev)

    await gather(producer(), consumer())
    await tb.cycles(4)
    return waits


KINDS = ["random", "full", "random", "empty", "border", "random", "full", "sparse", "random"]


@cocotb.test
async def fm_init(dut):
    """Reset: init_o high for exactly DEPTH cycles, close_ready_o low meanwhile; afterwards
    every word of every block reads zero (through C and P, rotating through all three
    blocks); an access during init sets the sticky init_err_o."""
    tb = FmTB(dut)
    tb.bound(2 * tb.depth + 3 * tb.channel_cycles({}) + 10, "init, 3 empty channels, init")
    tb.rst.value = 1
    await tb.cycles(3)
    await FallingEdge(tb.clk)
    tb.rst.value = 0
    n = 0                                  # cycles from the release, the first included
    while True:
        await RisingEdge(tb.clk)
        await ReadOnly()
        n += 1
        if not int(dut.init_o.value):
            break
        assert int(dut.close_ready_o.value) == 0
    assert n == tb.depth, f"init_o high for {n} cycles, expected {tb.depth}"
    assert int(dut.close_ready_o.value) == 1 and int(dut.init_err_o.value) == 0
    # three empty closes rotate every block through C and P (first = 0: P is read too)
    for k in range(3):
        await tb.close(False)
        await tb.consume({}, {})
    assert tb.sb.compared == 3 * (tb.depth + 1)
    tb.sb.finish()
    # an access during init is an error, flagged and sticky
    await FallingEdge(tb.clk)
    await tb.reset()
    await FallingEdge(tb.clk)
    dut.p_we_i.value, dut.p_addr_i.value, dut.p_wdata_i.value = 1, 1, 5
    await FallingEdge(tb.clk)
    dut.p_we_i.value = 0
    await tb.cycles(tb.depth + 2)
    assert int(dut.init_err_o.value) == 1 and int(dut.init_o.value) == 0
    await tb.cycles(3)
    assert int(dut.init_err_o.value) == 1, "init_err_o must be sticky"


@cocotb.parametrize(gaps=["none", "random"])
async def fm_channels(dut, gaps):
    """Random, full, empty, border and sparse channels, a segment start after five: every
    consumer read (C and P), every producer RMW read; polite closes never count overruns."""
    tb = FmTB(dut)
    tb.read_gap = tb.write_gap = 0.4 if gaps == "random" else 0.0
    await tb.start()
    waits = await _run_chain(tb, _chain(tb, KINDS, seg_every=5))
    assert int(dut.overrun_cnt_o.value) == 0 and int(dut.overrun_o.value) == 0
    assert int(dut.init_err_o.value) == 0
    tb.sb.finish()
    tb.psb.finish()
    tb.log.info("close waits: %s", waits)


@cocotb.test
async def fm_overrun(dut):
    """Closes that come while the consumer is still on the previous channel: held
    (back-pressure), counted once per close, sticky flag, data exact; close_ready_o
    returns exactly DEPTH cycles after ch_done_i (the clear of the oldest block)."""
    tb = FmTB(dut)
    tb.read_gap = 0.2
    await tb.start()
    chans = _chain(tb, ["sparse", "random", "sparse", "full"], seg_every=0)
    waits = await _run_chain(tb, chans, polite=False)
    n = int(dut.overrun_cnt_o.value)
    late = sum(1 for w in waits if w > 0)
    assert late >= 2 and n == late, f"overrun count {n}, late closes {late} ({waits})"
    assert int(dut.overrun_o.value) == 1
    tb.sb.finish()
    # clear timing: done -> close_ready_o after exactly DEPTH cycles
    tb.bound(tb.channel_cycles({}) + tb.depth, "an empty channel and the clear")
    await tb.close(False)
    await tb.consume({}, chans[-1][0])
    k = 0
    while not int(dut.close_ready_o.value):
        await RisingEdge(tb.clk)
        await ReadOnly()
        k += 1
    assert k == tb.depth, f"clear took {k} cycles, expected {tb.depth}"
    assert int(dut.overrun_o.value) == 1 and int(dut.overrun_cnt_o.value) == n


@cocotb.test
async def fm_clean_clear(dut):
    """Silence: a block that received no write since its last clear is not cleared again.
    From ch_done_i to close_ready_o: 0 cycles when block P is clean (after init, after an
    empty channel), exactly DEPTH when it was written; ch_empty_o marks the empty closed
    channels; every read exact (the skipped clears leave zeros, as a clear would)."""
    tb = FmTB(dut)
    await tb.start()
    full = tb.words("full", 0, 0)
    seq = [(full, True), ({}, False), ({}, False), ({}, False), (tb.words("random", 0, 4), False),
           ({}, False), ({}, True), ({}, False)]
    want = [0, tb.depth, 0, 0, 0, tb.depth, 0, 0]   # P = the channel before: written or not
    tb.bound(sum(tb.channel_cycles(w) for w, _ in seq), f"{len(seq)} channels")
    got = []
    prev = None
    for words, first in seq:
        await tb.produce(words, rmw=False)
        await tb.close(first)
        await tb.consume(words, None if first else prev)
        k = 0
        while not int(dut.close_ready_o.value):
            await RisingEdge(tb.clk)
            await ReadOnly()
            k += 1
        got.append(k)
        prev = words
    assert got == want, f"done -> close_ready_o cycles {got}, want {want}"
    assert int(dut.init_err_o.value) == 0 and int(dut.overrun_cnt_o.value) == 0
    tb.sb.finish()


OVERLAP = os.environ.get("EFGCN_FM_OVERLAP") == "1"


@cocotb.parametrize(polite=[True, False])
async def fm_early(dut, polite):
    """Row overlap (OVERLAP = 1 builds only): early reads of the open channel gated by the
    producer's rows, the rotation mid-sweep, first flags, and the close/overrun rules."""
    if not OVERLAP:
        return
    tb = FmTB(dut)
    d = dut
    g = tb.g
    await tb.start()
    chans = _chain(tb, ["random", "full", "sparse", "random", "border", "random"], 4)
    tb.bound(sum(tb.channel_cycles(w) + 3 * tb.depth for w, _ in chans),   # slow rows
             f"{len(chans)} channels, rows written slowly")
    waits: list[int] = []
    stats = {"early": 0, "late": 0}

    async def producer():
        for n, (words, first) in enumerate(chans):
            await FallingEdge(tb.clk)
            d.p_rows_i.value, d.p_open_first_i.value, d.p_open_i.value = 0, int(first), 1
            for y in range(g):
                await tb.produce({a: w for a, w in words.items() if a // g == y}, rmw=False)
                for _ in range(tb.rng.randrange(3 * g if n % 2 else 2)):  # slow / fast rows
                    await FallingEdge(tb.clk)
                await FallingEdge(tb.clk)
                d.p_rows_i.value = y + 1
            waits.append(await tb.close(first, polite=polite))
            d.p_open_i.value = d.p_open_first_i.value = 0   # with close_valid's drop

    async def consumer():
        for n, (words, first) in enumerate(chans):
            prev = None if first else chans[n - 1][0]
            await wait_value(d.ch_valid_o, 1)
            await FallingEdge(tb.clk)
            assert int(d.ch_first_o.value) == int(first), f"channel {n}: first flag"
            pending = False
            for a in range(tb.depth):
                while True:                                  # only complete rows
                    rows = int(d.ch_rows_o.value)
                    if a // g < rows and tb.rng.random() >= 0.2:
                        break
                    d.c_rd_i.value = 0
                    await FallingEdge(tb.clk)
                    if pending:
                        self_got()
                        pending = False
                if pending:
                    self_got()
                stats["early" if rows < g else "late"] += 1
                d.c_rd_i.value, d.c_addr_i.value = 1, a
                tb.sb.expect((a, words.get(a, 0), 0 if prev is None else prev.get(a, 0)))
                tb._last = a
                pending = True
                await FallingEdge(tb.clk)
            d.c_rd_i.value = 0
            if pending:
                self_got()
            assert int(d.ch_valid_o.value) == 1 and int(d.ch_rows_o.value) == g
            d.ch_done_i.value = 1
            await FallingEdge(tb.clk)
            d.ch_done_i.value = 0

    def self_got():
        tb.sb.got(tb._cdata())

    async def rows_check():          # ch_rows_o < SIZE until the channel is closed (chv_q)
        while True:
            await FallingEdge(tb.clk)
            await ReadOnly()
            r = int(d.ch_rows_o.value)
            if r > g or (r == g and not int(d.chv_q.value)):
                raise AssertionError(f"ch_rows_o {r} before the close (SIZE {g})")
            if int(d.ch_empty_o.value) and not int(d.chv_q.value):
                raise AssertionError("ch_empty_o high on an open (early) channel")

    mon = cocotb.start_soon(rows_check())
    await gather(producer(), consumer())
    mon.kill()
    tb.sb.finish()
    assert stats["early"] > g and stats["late"] > 0, f"no early reads: {stats}"
    late = sum(1 for w in waits if w > 0)
    n = int(dut.overrun_cnt_o.value)
    if polite:
        assert n == 0 and int(dut.overrun_o.value) == 0, f"polite closes counted {n}"
    else:
        assert n == late, f"overrun count {n}, late closes {late} ({waits})"
    tb.log.info("early/late reads %s, close waits %s", stats, waits)


@cocotb.test
async def fm_read_after_close(dut):
    """A producer read in the first cycle after the close handshake reads the new block W
    (cleared: zero), not the channel just closed: the read's block follows the pointer at
    once (the other tests always leave a cycle between the close and the next access)."""
    tb = FmTB(dut)
    await tb.start()
    tb.bound(tb.channel_cycles({}) + 3 * tb.depth + 20, "one word, a close, one read, a sweep")
    words = tb.words("full", 0, 0)
    a, w = next(iter(words.items()))
    assert w != 0
    await tb.produce({a: w}, rmw=False)
    got = await _p_read(tb, a)              # leaves w in the closing block's read register
    assert got == w, f"read of word {a} before the close: {got:#x}, written {w:#x}"
    assert await tb.close(True) == 0        # returns on the edge after the handshake
    got = await _p_read(tb, a)
    assert got == 0, f"read of word {a} right after the close: {got:#x}, new block W holds 0"
    await tb.consume({a: w}, None)          # the closed channel still holds the word, in C
    tb.sb.finish()


async def _p_read(tb: FmTB, addr: int) -> int:
    """One producer read issued at once (the caller is on a falling edge): its data."""
    d = tb.dut
    d.p_addr_i.value, d.p_rd_i.value, d.p_we_i.value = addr, 1, 0
    await FallingEdge(tb.clk)
    d.p_rd_i.value = 0
    return int(d.p_rdata_o.value)


@cocotb.test
async def fm_style(dut):
    """The block RAMs elaborated with the style efgcn.config.feature_mem() chose."""
    tb = FmTB(dut)
    tb.bound(0, "elaboration only")
    want = tb.fm["style"]
    for i in range(3):
        ram = dut.g_blk[i].u_ram
        has = {s: _has(ram, f"g_{b}") for s, b in BRANCH.items()}
        assert has == {s: s == want for s in BRANCH}, \
            f"block {i}: elaborated {has}, config says {want}"
    # distributed blocks read asynchronously: feature_mem registers after its muxes
    assert _has(dut, "g_out_reg") == (want == "distributed"), \
        f"output registers: g_out_reg elaborated {_has(dut, 'g_out_reg')}, style {want}"


BRANCH = {"block": "block", "ultra": "ultra", "distributed": "dist"}  # style: generate name


def _has(h, name: str) -> bool:
    try:
        getattr(h, name)
        return True
    except AttributeError:
        return False


# ----------------------------------------------------------------------------------------------
def sim_args(config: str | None = None) -> dict:
    """`make sim MODULE=feature_mem [CONFIG=<preset>:<boundary 1..5>]` (default tiny-32:1)."""
    spec = config or DEFAULT
    if ":" not in spec:
        spec += ":1"
    base, ov, _ = spec.partition(":overlap")
    fm = case(base)[2]
    params = {"DEPTH": fm["depth"], "WIDTH": fm["width"], "STYLE": f'"{fm["style"]}"'}
    if ov:
        params.update(OVERLAP=1, ROWS=int(round(fm["depth"] ** 0.5)))
    return {"sources": [RTL / "efgcn_ram_dp.sv", RTL / "feature_mem.sv"],
            "parameters": params, "config": spec,
            "extra_env": {"EFGCN_FM_OVERLAP": "1" if ov else "0"}}


@pytest.mark.parametrize("sim,spec", [
    ("verilator", "tiny-32:1"),                 # 64 x 82, block
    ("verilator", "b-256-50ms:2"),              # 4096 x 274, ultra (the paper's URAM)
    ("verilator", "tiny-32:2:overlap"),         # row overlap (early reads), 64 x 82
    pytest.param("icarus", "tiny-64:5", marks=pytest.mark.icarus),     # 16 x 128, no adjacency
    pytest.param("icarus", "tiny-32:2", marks=pytest.mark.icarus),
])
def test_feature_mem(sim, spec):
    from efgcn_tb.runner import run
    run("feature_mem", test_module="test_feature_mem", sim=sim, **sim_args(spec))


@pytest.mark.icarus
def test_feature_mem_stuck_close():
    """close_ready_o held at 0: the watchdog names the close handshake within seconds."""
    from efgcn_tb.runner import SIM_BUILD, run
    from efgcn_tb.watchdog import expect_stall
    expect_stall(run, "close", "close_ready_o", wall_s=10, module="feature_mem",
                 test_module="test_feature_mem", sim="icarus", testcase="fm_overrun",
                 build_dir=SIM_BUILD / "feature_mem" / "icarus" / "stuck", **sim_args("tiny-32:2"))
