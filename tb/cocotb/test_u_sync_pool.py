"""cocotb tests for rtl/sv/u_sync_pool.sv (pool2 2x2x2 and the final pool to the 4x4 grid)
writing into its feature memory (tb/cocotb/hdl/tb_u_sync_pool.sv), against the golden model.

The TB drives conv output records (address, adjacency, features: every existing vertex of a
golden `Channel`, row-major, with random gaps) and channel closes; after every output close
it reads the whole output block through the memory's consumer port and compares every cell
bit-exactly with efgcn.golden.layers.pool_channels (features max, adjacency remapped and
OR-ed, contracts §8; the final pool's words hold features only), and the first flag.
Channels: random (all 18 adjacency bits random), empty, full (every vertex and adjacency
bit), border ring, sparse; segment starts on group boundaries; a slow consumer (the pool
holds the group's last close: back-pressure, overrun counted, data exact); a segment start
off a group boundary raises the sticky align_err_o. pool_progress: the row-overlap
outputs (open_o, open_first_o, rows_o) from the conv's progress driven with the records:
open only in a group's last input channel, no output row reported complete while a write
to it is still to come (checked at every memory write), all rows at the output close.
"""
from __future__ import annotations

import os
import random
from pathlib import Path

import cocotb
import numpy as np
import pytest
from cocotb.triggers import FallingEdge, ReadOnly, Timer
from cocotb.utils import get_sim_time

from efgcn_tb.channels import (feat_word, make_config, random_channel,
                               wait_value)
from efgcn_tb.clock import CLK_PERIOD_NS, TB
from efgcn_tb.scoreboard import Scoreboard

from efgcn.golden.packing import mem_word

ROOT = Path(__file__).resolve().parents[2]
RTL = ROOT / "rtl" / "sv"
HDL = Path(__file__).resolve().parent / "hdl"
DEFAULT = "tiny-32:pool2"


def case(spec: str) -> dict:
    """`config:pool2|final` -> the pool's parameters from the configuration."""
    name, which = spec.split(":")
    cfg = make_config(name)
    if which == "pool2":       # conv3 -> pool2 -> FM3
        return {"cfg": cfg, "G_IN": cfg.size(3), "FACTOR": 2, "BITS": cfg.bits[2],
                "DIM": cfg.dim(3), "ADJ": 1}
    if which == "final":       # conv5 -> final pool -> FM5
        return {"cfg": cfg, "G_IN": cfg.size(5), "FACTOR": cfg.p_out, "BITS": cfg.bits[4],
                "DIM": cfg.dim(5), "ADJ": 0}
    raise ValueError(f"pool kind must be pool2 or final, got {which!r}")


class PoolTB(TB):
    def __init__(self, dut):
        super().__init__(dut)
        self.spec = os.environ.get("EFGCN_CONFIG", DEFAULT)
        p = case(self.spec)
        self.g, self.f, self.bits, self.dim, self.adj = (p["G_IN"], p["FACTOR"], p["BITS"],
                                                          p["DIM"], p["ADJ"])
        for k in ("G_IN", "FACTOR", "BITS", "DIM", "ADJ"):
            assert int(getattr(dut, k).value) == p[k], k
        self.go = self.g // self.f
        self.rng = np.random.default_rng(cocotb.RANDOM_SEED)
        self.prng = random.Random(cocotb.RANDOM_SEED)
        self.sb = Scoreboard(f"u_sync_pool[{self.spec}] cells", self.log)
        self.gap = 0.0
        self.consumer_delay = 0
        self.progress = False           # drive s_open/s_open_first/s_rows as a conv does
        for n in ("s_valid_i", "s_addr_i", "s_adj_i", "s_feat_i", "s_close_valid_i",
                  "s_close_first_i", "ch_done_i", "c_rd_i", "c_addr_i", "s_open_i",
                  "s_open_first_i", "s_rows_i"):
            getattr(dut, n).value = 0
        # a record takes 3 cycles; a group's last close waits for the consumer of the output
        self.watch("s", "s_valid_i", "s_ready_o", 4 * 3)
        self.watch("s_close", "s_close_valid_i", "s_close_ready_o",
                   lambda: 4 * (self.consumer_delay + 2 * self.go ** 2 + 8))

    def chans(self, kinds: list[str], seg_every_groups: int = 0, **kw):
        """Input channels (index 0, 1, ...; a new segment every n groups)."""
        out, seg, idx = [], 0, 0
        for n, k in enumerate(kinds):
            if seg_every_groups and n and n % (seg_every_groups * self.f) == 0:
                seg, idx = seg + 1, 0
            out.append(random_channel(self.rng, self.g, self.dim, self.bits, k, seg=seg,
                                      index=idx, **kw))
            idx += 1
        return out

    def expected(self, chans):
        """Per output channel: (first, {cell: word}) from the golden pool."""
        from efgcn.golden.layers import pool_channels
        out = []
        for i in range(0, len(chans), self.f):
            parts = chans[i:i + self.f]
            pooled = pool_channels(parts, self.f, parts[0].seg, parts[0].index // self.f)
            words = {}
            for y in range(self.go):
                for x in range(self.go):
                    fe = pooled.feat[y, x]
                    w = mem_word(int(pooled.adj[y, x]), fe, self.bits) if self.adj \
                        else feat_word(fe, self.bits)
                    words[y * self.go + x] = w
            out.append((int(parts[0].index == 0), words))
        return out

    async def drive(self, chans, first_flags=None):
        d = self.dut
        for n, ch in enumerate(chans):
            first = (ch.index == 0) if first_flags is None else first_flags[n]
            if self.progress:                  # the conv opens its output channel
                await FallingEdge(self.clk)
                d.s_open_i.value, d.s_open_first_i.value, d.s_rows_i.value = 1, int(first), 0
            for addr, adj, feat in ch.records():
                while self.prng.random() < self.gap:
                    await FallingEdge(self.clk)
                    d.s_valid_i.value = 0
                await FallingEdge(self.clk)
                if self.progress:              # rows before this record's row are complete
                    d.s_rows_i.value = addr // self.g
                d.s_valid_i.value, d.s_addr_i.value, d.s_adj_i.value = 1, addr, adj
                d.s_feat_i.value = feat_word(feat, self.bits)
                await self._handshake(d.s_ready_o)
                d.s_valid_i.value = 0
            await FallingEdge(self.clk)
            d.s_valid_i.value = 0
            if self.progress:
                d.s_rows_i.value = self.g
            d.s_close_valid_i.value, d.s_close_first_i.value = 1, int(first)
            await self._handshake(d.s_close_ready_o)
            d.s_close_valid_i.value = d.s_close_first_i.value = 0
            if self.progress:                  # closed: the conv is idle until its next sweep
                d.s_open_i.value = d.s_open_first_i.value = d.s_rows_i.value = 0

    def cycles_for(self, chans) -> int:
        """What drive() should take: 4 cycles a record (stretched by the gaps), 4 a close."""
        recs = sum(len(ch.records()) for ch in chans)
        return int(recs * 4 / (1 - self.gap)) + 4 * len(chans)

    async def _handshake(self, ready):
        """Hold the beat until `ready` (sampled settled); return on the falling edge after
        the handshake edge."""
        while True:
            await ReadOnly()
            ok = int(ready.value)
            await FallingEdge(self.clk)
            if ok:
                return

    async def consume(self, expected):
        d = self.dut
        for first, words in expected:
            await wait_value(d.ch_valid_o, 1)
            assert int(d.ch_first_o.value) == first, "first flag of the output channel"
            await FallingEdge(self.clk)
            for _ in range(self.consumer_delay):
                await FallingEdge(self.clk)
            last = None
            for a in range(self.go * self.go):
                if last is not None:
                    self.sb.got((last, int(d.c_cur_o.value)))
                d.c_rd_i.value, d.c_addr_i.value = 1, a
                self.sb.expect((a, words[a]))
                last = a
                await FallingEdge(self.clk)
            d.c_rd_i.value = 0
            self.sb.got((last, int(d.c_cur_o.value)))
            d.ch_done_i.value = 1
            await FallingEdge(self.clk)
            d.ch_done_i.value = 0

    async def drain(self):
        """A consumer that only hands every output channel back (no checks)."""
        d = self.dut
        while True:
            await wait_value(d.ch_valid_o, 1)
            await FallingEdge(self.clk)
            d.ch_done_i.value = 1
            await FallingEdge(self.clk)
            d.ch_done_i.value = 0

    async def run(self, chans, first_flags=None):
        await self.reset()
        await wait_value(self.dut.init_o, 0)
        await FallingEdge(self.clk)
        exp = self.expected(chans)
        self.bound(self.cycles_for(chans) + len(exp) * (self.consumer_delay + 2 * self.go ** 2),
                   f"{len(chans)} input channels, {len(exp)} output channels")
        con = cocotb.start_soon(self.consume(exp))
        await self.drive(chans, first_flags)
        limit = len(exp) * (self.consumer_delay + 4 * self.go ** 2 + 100) + 10000
        for _ in range(limit // 50):
            if con.done():
                break
            await Timer(50 * CLK_PERIOD_NS, unit="ns")    # one callback, not 50
        assert con.done(), "the consumer did not see every output channel"
        self.sb.finish()
        assert int(self.dut.init_err_o.value) == 0


KINDS = ["random", "full", "empty", "border", "random", "sparse", "full", "random"]


@cocotb.parametrize(gap=["none", "random"])
async def pool_channels_mixed(dut, gap):
    """Random, full, empty, border and sparse input channels; a new segment every two
    groups; every output cell (features and remapped adjacency) and first flag exact."""
    tb = PoolTB(dut)
    tb.gap = 0.5 if gap == "random" else 0.0
    kinds = (KINDS * (1 + (4 * tb.f) // len(KINDS)))[:4 * tb.f]
    await tb.run(tb.chans(kinds, seg_every_groups=2))
    # (the TB sends faster than a real conv: empty channels close at once, so the memory may
    # count overruns here; pool_slow_consumer checks them)
    assert int(dut.align_err_o.value) == 0


@cocotb.test
async def pool_slow_consumer(dut):
    """The next layer is late (consumer waits): the pool holds the group's last close
    (back-pressure on the conv), the memory counts the overrun, results stay exact."""
    tb = PoolTB(dut)
    tb.consumer_delay = 8 * tb.go * tb.go + 200
    kinds = ["sparse"] * (3 * tb.f)
    await tb.run(tb.chans(kinds))
    assert int(dut.overrun_o.value) == 1 and int(dut.overrun_cnt_o.value) >= 1
    assert int(dut.align_err_o.value) == 0


@cocotb.test
async def pool_progress(dut):
    """Row overlap: with the conv's progress driven alongside its records (random gaps),
    at every cycle open_o = the conv sweeps a group's last input channel, open_first_o = the
    group's first flag, rows_o = 0 otherwise; at every memory write of output row yo,
    rows_o <= yo (no row reported complete before its last write); at each output close
    rows_o = SIZE/FACTOR. Cells and first flags exact as in the other tests."""
    from cocotb.triggers import ReadOnly as RO
    tb = PoolTB(dut)
    tb.gap, tb.progress = 0.3, True
    kinds = (KINDS * (1 + (3 * tb.f) // len(KINDS)))[:3 * tb.f]
    chans = tb.chans(kinds, seg_every_groups=2)
    bad = []
    state = {"n": 0, "max_rows": 0}
    u = dut.u_pool

    async def watch():
        while True:
            await FallingEdge(tb.clk)
            await RO()
            opened, rows = int(dut.open_o.value), int(dut.rows_o.value)
            tpos = int(u.tpos_q.value)
            if opened != (int(dut.s_open_i.value) and tpos == tb.f - 1) or (rows and not opened):
                bad.append(("open", get_sim_time("ns"), opened, rows, tpos))
            if opened and int(dut.open_first_o.value) != int(u.gfirst_q.value if tb.f > 1
                                                              else dut.s_open_first_i.value):
                bad.append(("first", get_sim_time("ns")))
            if int(u.mem_we_o.value) and rows > int(u.mem_addr_o.value) // tb.go:
                bad.append(("rows", get_sim_time("ns"), rows, int(u.mem_addr_o.value)))
            if int(u.close_valid_o.value) and opened and rows != tb.go:
                bad.append(("close", get_sim_time("ns"), rows))
            state["max_rows"] = max(state["max_rows"], rows)
    mon = cocotb.start_soon(watch())
    await tb.run(chans)
    mon.kill()
    assert not bad, f"progress errors: {bad[:5]}"
    assert state["max_rows"] == tb.go, f"rows_o never reached {tb.go}: {state}"


@cocotb.test
async def pool_align_error(dut):
    """A first flag on a channel that does not start a group sets the sticky align_err_o
    (never silent); with FACTOR 1 every channel starts a group, so nothing is flagged."""
    tb = PoolTB(dut)
    chans = tb.chans(["random"] * (2 * tb.f), density=0.2)
    flags = [n == 0 or (tb.f > 1 and n == 1) for n in range(len(chans))]
    tb.bound(tb.cycles_for(chans) + 2 * tb.go ** 2 * len(chans) + 40, "align error run")
    await tb.reset()
    await wait_value(dut.init_o, 0)
    await FallingEdge(tb.clk)
    assert int(dut.align_err_o.value) == 0
    drain = cocotb.start_soon(tb.drain())
    await tb.drive(chans, flags)
    await tb.cycles(20)
    assert int(dut.align_err_o.value) == int(tb.f > 1)
    await tb.cycles(20)
    assert int(dut.align_err_o.value) == int(tb.f > 1), "align_err_o must be sticky"
    drain.cancel()


# ----------------------------------------------------------------------------------------------
def sim_args(config: str | None = None) -> dict:
    """`make sim MODULE=u_sync_pool [CONFIG=<preset>:pool2|final]` (default tiny-32:pool2)."""
    spec = config or DEFAULT
    if ":" not in spec:
        spec += ":pool2"
    p = case(spec)
    return {"sources": [RTL / "efgcn_ram_dp.sv", RTL / "feature_mem.sv", RTL / "u_sync_pool.sv",
                        HDL / "tb_u_sync_pool.sv"],
            "toplevel": "tb_u_sync_pool", "config": spec,
            "parameters": {k: p[k] for k in ("G_IN", "FACTOR", "BITS", "DIM", "ADJ")}}


@pytest.mark.parametrize("sim,spec", [
    ("verilator", "tiny-32:pool2"),             # 8x8 -> 4x4, dim 8
    ("verilator", "s-128-100ms-6bit:pool2"),    # 32x32 -> 16x16, 6-bit
    ("verilator", "tiny-64:final"),             # 8x8 -> 4x4, p_out 2
    ("verilator", "b-128-100ms:final"),         # 16x16 -> 4x4, p_out 4, dim 64
    ("verilator", "tiny-32:final"),             # p_out 1 (beta 32)
    pytest.param("verilator", "l-256-50ms:final", marks=pytest.mark.slow),   # p_out 8
    pytest.param("icarus", "tiny-32:pool2", marks=pytest.mark.icarus),
    pytest.param("icarus", "tiny-64:final", marks=pytest.mark.icarus),
])
def test_u_sync_pool(sim, spec):
    from efgcn_tb.runner import run
    run("u_sync_pool", test_module="test_u_sync_pool", sim=sim, **sim_args(spec))


@pytest.mark.icarus
def test_u_sync_pool_stuck_close():
    """s_close_ready_o held at 0: the watchdog names the close handshake within seconds."""
    from efgcn_tb.runner import SIM_BUILD, run
    from efgcn_tb.watchdog import expect_stall
    args = sim_args("tiny-32:pool2")
    expect_stall(run, "s_close", "s_close_ready_o", wall_s=10, module="u_sync_pool",
                 test_module="test_u_sync_pool", sim="icarus", testcase="pool_align_error",
                 build_dir=SIM_BUILD / "u_sync_pool" / "icarus" / "stuck", **args)
