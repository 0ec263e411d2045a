"""cocotb tests for rtl/sv/u_sync_conv.sv behind its input feature_mem, against the golden model.

One simulation holds several independent instances (config, layer, m) side by side (a
harness generated per instance set: every m in {1, 2, 4, 8, 16} dividing dim, every layer,
8- and 6-bit, in one Verilator build). Per instance, every output record (address,
adjacency, features) and every output close (first flag) goes through its own in-order
scoreboard; channel sequences: random, empty, full (every vertex, every adjacency bit),
border ring, sparse, segment starts (first: no predecessor), channels from a golden pipeline
run, output back-pressure, close back-pressure, and early closes (overrun flag and counter,
results still exact). Sweep cost: busy_o lasts exactly 9*DIM/M*G^2 + PIPE_OVERHEAD cycles
for a channel with at least one vertex and EMPTY_BUSY for an empty one (every schedule;
conv_empty_channels: empty channels between full ones); for an instance with SKIP = 1 (4th tuple field; efgcn_cfg_pkg::SKIP_EMPTY, suffix -skip)
exactly #absent + 9*DIM/M*#present + PIPE_OVERHEAD, counted from each channel's contents;
with SKIP = 2 (-sparse) #absent + DIM/M*sum(1 + needed offsets) + PIPE_OVERHEAD over present
vertices (an offset is needed when its adjacency bit of either channel is set), and with PAIR
(SKIP = 2, DIM/M even) #absent + DIM/(2M)*sum(1 + needed offsets + offsets with both
messages) + PIPE_OVERHEAD;
conv_skip_edges adds channels that stress the skip path (only the first / only the last
vertex present, a checkerboard, alternating rows). Instances with overlap = 1 (5th field)
have OVERLAP on the feature_mem and the conv: conv_overlap_rows makes the TB a slow
producer that reports its progress row by row (p_open/p_first/p_rows): the conv must start
before the close, read only complete rows (checked at every read) and still give every
record bit-exactly; in the other tests the TB never opens early, so they run as before.
Record stalls come in bursts longer than the gap between records (a pipeline that does not
freeze would lose one). Default suite: all tests on Verilator on the "default" set (14 of the
29 instances of "all"); EFGCN_LONG adds "all" and the "small" set on Icarus. conv_bench runs only for
scripts/bench_sync_half.py. The pytest entry and sim_args() are at the bottom.
"""
from __future__ import annotations

import json
import os
import random
from pathlib import Path

import cocotb
import numpy as np
import pytest
from cocotb.triggers import FallingEdge, ReadOnly, RisingEdge, Timer, gather
from cocotb.utils import get_sim_time

from efgcn_tb.channels import (GEN_ROOT, FmLoader, ProducerPort, channel_words,
                               gen_dir, gen_sources, golden_params, is_first, make_config,
                               params_seed, random_channel, records, sink, wait_value)
from efgcn.config import neuron_pairs
from efgcn.cycle_model import proj_busy
from efgcn_tb.clock import CLK_PERIOD_NS, TB
from efgcn_tb.scoreboard import Scoreboard

PIPE_OVERHEAD = 9    # busy cycles per channel beyond 9*DIM/M*G^2: drain 7, done 1, close 1
# u_proj_conv: busy cycles beyond (G^2 + G + 2)*T: the front's last cell is counted 4 cycles
# after its last item, the back's last item then drains 6 stages, done 1, close 1 (+1: the
# back's last item is issued T - 1 cycles into its vertex)
PROJ_OVERHEAD = 12
EMPTY_BUSY = 2       # busy cycles of an empty input channel (no sweep): done 1, close 1
SELF_BIT = 1 << 4    # adjacency bit 4: the vertex exists (contracts §6)


class Conv:
    """One instance of the harness: its golden layer, loader, sinks and scoreboard."""

    def __init__(self, tb: "ConvTB", idx: int, config: str, layer: int, m: int, skip: int,
                 overlap: int, seed: int, proj: int = 0):
        self.tb, self.i, self.config, self.layer, self.m = tb, idx, config, layer, m
        self.skip, self.overlap = int(skip), bool(overlap)
        dut = tb.dut
        self.sig = lambda n: getattr(dut, f"{n}_{idx}")
        self.cfg, self.qp = golden_params(config, seed)
        self.lp = self.qp.layers[layer - 1]
        self.zp_in = self.qp.zp_in(layer)
        self.g = self.cfg.size(layer)
        self.in_dim, self.dim = self.cfg.in_dim(layer), self.cfg.dim(layer)
        self.bits_in, self.bits = self.cfg.bits[layer - 2], self.cfg.bits[layer - 1]
        self.cpv = 9 * (self.dim // m)              # cycles per present vertex
        self.proj = bool(proj)                      # u_proj_conv (-proj)
        self.pair = not self.proj and neuron_pairs(self.skip, self.dim, m)   # u_sync_conv PAIR
        self.sweep = self.cpv * self.g ** 2
        # busy_o of a dense channel: u_sync_conv's sweep + PIPE_OVERHEAD; u_proj_conv's back
        # engine issues 3*DIM/M items per vertex from front cell G + 2 on, one vertex per
        # T = PH*DIM/M = 3*DIM/M cycles (rtl/sv/u_proj_conv.sv "Cost")
        self.dense = (self.sweep + PIPE_OVERHEAD if not self.proj else
                      (self.g ** 2 + self.g + 2) * 3 * (self.dim // m) + PROJ_OVERHEAD)
        self.sb = Scoreboard(f"conv{layer}[{config} m{m}]#{idx}", tb.log)
        self.rng = np.random.default_rng(cocotb.RANDOM_SEED + 7919 * idx)
        self.prng = random.Random(cocotb.RANDOM_SEED + idx)
        self.loader = FmLoader(dut, ProducerPort(*(f"{n}_{idx}" for n in (
            "p_addr_i", "p_we_i", "p_wdata_i", "close_valid_i", "close_ready_o",
            "close_first_i"))))
        self.out_stall = self.close_stall = 0.0
        self.out_burst = 0
        self.busy: list[int] = []
        self._prev_exists: dict[int, np.ndarray | None] = {}   # per channel (expect)
        self.opened: list[int] = []                 # open_o with each busy_o rise
        self.rises = 0                              # busy_o rising edges (sweep starts)
        self.sig("out_ready_i").value = 1
        self.sig("oclose_ready_i").value = 1
        for n in ("p_open_i", "p_open_first_i", "p_rows_i"):
            self.sig(n).value = 0
        # an input close waits for the sweep of the channel before (slowed by record stalls)
        tb.watch(f"close_{idx}", f"close_valid_i_{idx}", f"close_ready_o_{idx}",
                 lambda: 4 * int((self.dense + 8) * self.stall_factor()))

    def stall_factor(self) -> float:
        """How much the record and close stalls can stretch a sweep (at most)."""
        return (1 + self.out_stall * (1 + self.out_burst)) / (1 - self.close_stall)

    def chain_cycles(self, chans) -> int:
        """What a chain of channels should take: writes, then each sweep, stretched."""
        return int(sum(len(channel_words(ch, self.bits_in)) + (self.dense if self.proj else self.busy_want(ch)) + 8
                       for ch in chans) * self.stall_factor())

    def start_monitors(self):
        clk = self.tb.clk
        cocotb.start_soon(sink(clk, self.sig("out_valid_o"), self.sig("out_ready_i"),
                               self._rec, self._out_stall_fn()))
        cocotb.start_soon(sink(clk, self.sig("oclose_valid_o"), self.sig("oclose_ready_i"),
                               self._close, lambda: self.prng.random() < self.close_stall))
        cocotb.start_soon(self._busy())

    def _out_stall_fn(self):
        """Record stalls: each cycle with probability out_stall a stall of 1 + up to
        out_burst more cycles (long ones outlast the 9*dim/m cycles between records, so a
        pipeline that does not freeze would overwrite a record)."""
        left = [0]

        def stall() -> bool:
            if left[0]:
                left[0] -= 1
                return True
            if self.prng.random() < self.out_stall:
                left[0] = self.prng.randrange(self.out_burst + 1)
                return True
            return False
        return stall

    def _rec(self):
        s = self.sig
        addr = int(s("out_addr_o").value)
        self.sb.got(("rec", addr, int(s("out_adj_o").value), int(s("out_feat_o").value)))
        # progress (row overlap): a record of row y is accepted while rows_o <= y (no row is
        # reported complete before its last record left), and the channel is open
        rows = int(s("rows").value)
        assert rows <= addr // self.g and int(s("open").value), \
            f"#{self.i}: rows_o {rows} with a record of row {addr // self.g} in flight"

    def _close(self):
        self.sb.got(("close", int(self.sig("oclose_first_o").value)))
        rows = int(self.sig("rows").value)
        assert rows == self.g, f"#{self.i}: rows_o {rows} at the close, want {self.g}"

    async def _busy(self):
        b = self.sig("busy_o")
        while True:
            await RisingEdge(b)
            self.rises += 1
            t0 = get_sim_time("ns")
            await ReadOnly()
            self.opened.append(int(self.sig("open").value))
            await FallingEdge(b)
            self.busy.append(round((get_sim_time("ns") - t0) / 5))

    def chain(self, kinds: list[str], seg_every: int = 0, **kw):
        out, seg, idx = [], 0, 0
        for n, k in enumerate(kinds):
            if seg_every and n and n % seg_every == 0:
                seg, idx = seg + 1, 0
            out.append(random_channel(self.rng, self.g, self.in_dim, self.bits_in, k,
                                      seg=seg, index=idx, **kw))
            idx += 1
        return out

    def busy_want(self, ch) -> int:
        """busy_o cycles of one channel: the dense sweep, or with SKIP 1 per absent vertex
        and 9*DIM/M per present one (bit 4 of the channel's adjacency), plus the drain;
        an empty channel (no vertex) EMPTY_BUSY in every schedule."""
        present = int(np.count_nonzero(np.asarray(ch.adj) & SELF_BIT))
        if present == 0:
            return EMPTY_BUSY
        if not self.skip:
            return self.dense
        if self.proj:           # data-dependent (two engines): the replay of the schedule
            return proj_busy(self.g, self.dim // self.m, self.skip, ch.adj,
                             self.prev_present(ch))
        if self.skip == 1:
            return (self.g ** 2 - present) + self.cpv * present + PIPE_OVERHEAD
        adj = np.asarray(ch.adj).astype(np.int64)
        either = (adj | (adj >> 9)) & 0x1FF                    # bit k: offset k in either channel
        offs = sum(((either >> k) & 1) for k in range(9) if k != 4)
        items = np.where(adj & SELF_BIT, 1 + offs, 0).sum()
        if not self.pair:
            return (self.g ** 2 - present) + self.cpv // 9 * int(items) + PIPE_OVERHEAD
        # PAIR: per pair of groups one more item for each offset with both messages
        both = adj & (adj >> 9) & 0x1FF
        full = sum(((both >> k) & 1) for k in range(9))
        items2 = np.where(adj & SELF_BIT, 1 + offs + full, 0).sum()
        return (self.g ** 2 - present) + self.cpv // 18 * int(items2) + PIPE_OVERHEAD

    def busy_check(self, chans, exact: bool = True):
        """busy_o of each channel against busy_want: equal (exact), or at least it (record
        stalls add cycles)."""
        assert len(self.busy) == len(chans), f"#{self.i}: {len(self.busy)} sweeps"
        for n, (b, ch) in enumerate(zip(self.busy, chans)):
            want = self.busy_want(ch)
            ok = b == want if exact else b >= want
            assert ok, f"#{self.i} (skip {self.skip}) channel {n}: busy {b}, want {want}"

    def prev_present(self, ch):
        """The previous channel's vertices as u_proj_conv sees them (None: a first channel)."""
        return self._prev_exists[id(ch)]

    def expect(self, chans, golden_out=None):
        from efgcn.golden.layers import sync_conv
        for n, ch in enumerate(chans):
            first = is_first(chans, n)
            self._prev_exists[id(ch)] = (None if first
                                         else (np.asarray(chans[n - 1].adj) & SELF_BIT) != 0)
            out = sync_conv(self.lp, self.zp_in, ch, None if first else chans[n - 1])
            if golden_out is not None:        # the pipeline's own result must agree
                assert np.array_equal(out.feat, golden_out[n].feat)
            for rec in records(out, self.bits):
                self.sb.expect(("rec", *rec))
            self.sb.expect(("close", int(first)))

    async def run(self, chans, early: bool = False, golden_out=None):
        """Write each channel (while the conv sweeps the one before) and close it; early:
        close at once (overrun when the conv is still busy), else wait for close_ready."""
        self.tb.bound(self.chain_cycles(chans), f"#{self.i}: {len(chans)} channels", extend=True)
        self.expect(chans, golden_out)
        for n, ch in enumerate(chans):
            await self.loader.write(channel_words(ch, self.bits_in))
            await self.loader.close(is_first(chans, n), polite=not early)
        limit = 60 * self.dense + 2000
        for _ in range(limit // 100):
            if not self.sb.expected:
                break
            await Timer(100 * CLK_PERIOD_NS, unit="ns")   # one callback, not 100
        await self.tb.cycles(20)
        assert int(self.sig("init_err_o").value) == 0
        self.sb.finish()


class ConvTB(TB):
    def __init__(self, dut):
        super().__init__(dut)
        self.seed = params_seed()
        insts = json.loads(os.environ["EFGCN_CONV_INSTANCES"])
        assert int(dut.N_INST.value) == len(insts)
        self.convs = [Conv(self, i, c, lyr, m, skip, ov, self.seed, proj)
                      for i, (c, lyr, m, skip, ov, _pack, proj) in enumerate(insts)]

    async def start(self):
        # each feature memory clears its g^2 words after reset (a test re-arms its own bound)
        self.bound(max(c.g ** 2 for c in self.convs), "reset and the memories' clear")
        await self.reset()
        for c in self.convs:
            await wait_value(c.sig("init_o"), 0)
            c.start_monitors()

    async def all(self, coros):
        await gather(*coros)


MIXED = ["random", "random", "empty", "full", "random", "border", "sparse", "random"]


@cocotb.test
async def conv_mixed_channels(dut):
    """Random, empty, full, border and sparse channels, a segment start after five (first:
    no predecessor), no back-pressure: every record and close, and the exact busy cycles."""
    tb = ConvTB(dut)
    await tb.start()
    chains = [c.chain(MIXED, seg_every=5) for c in tb.convs]
    await tb.all([c.run(ch) for c, ch in zip(tb.convs, chains)])
    for c, chans in zip(tb.convs, chains):
        c.busy_check(chans)
        assert int(c.sig("overrun_cnt_o").value) == 0
    tb.log.info("busy cycles per channel: %s",
                [(c.layer, c.m, c.skip, c.busy) for c in tb.convs])


@cocotb.test
async def conv_empty_channels(dut):
    """Silence: empty channels between full ones (after a full one, runs of empties, a
    segment start on an empty channel, a full one after empties) cost exactly EMPTY_BUSY
    cycles each with no record, whatever their predecessor holds; the full ones keep their
    exact busy (the dense sweep, 9*DIM/M*G^2 + 9) and every record and close is exact."""
    tb = ConvTB(dut)
    await tb.start()
    kinds = ["full", "empty", "full", "empty", "empty", "empty", "full", "empty"]
    chains = [c.chain(kinds, seg_every=5) for c in tb.convs]
    await tb.all([c.run(ch) for c, ch in zip(tb.convs, chains)])
    for c in tb.convs:
        want = [EMPTY_BUSY if k == "empty" else c.dense for k in kinds]
        assert c.busy == want, f"#{c.i} (skip {c.skip}): busy {c.busy}, want {want}"
        # open_o (row-overlap progress) stays low for an empty channel: an overlap consumer
        # must not start on it before its close
        assert c.opened == [int(k != "empty") for k in kinds], f"#{c.i}: open_o {c.opened}"
        assert int(c.sig("overrun_cnt_o").value) == 0


def _pattern_channel(c: "Conv", rng, exists, index: int):
    """A channel with the given vertices present (random features, random adjacency)."""
    from efgcn.golden.layers import Channel
    g = c.g
    adj = (rng.random((g, g, 18)) < 0.5).astype(np.int64) << np.arange(18)
    adj = np.where(exists, adj.sum(axis=2) | SELF_BIT, 0).astype(np.int64)
    feat = rng.integers(0, 1 << c.bits_in, size=(g, g, c.in_dim)).astype(np.int64)
    return Channel(0, index, adj, np.where(exists[..., None], feat, 0))


@cocotb.test
async def conv_skip_edges(dut):
    """Channels for the skip path: only the last vertex present (every vertex before it
    skipped), only the first one (the sweep ends on an absent last vertex), a checkerboard
    (skip / no skip every vertex), alternating rows, then empty; with record stalls (20 %,
    up to 12 cycles). Every record, and the exact busy cycles of each channel."""
    tb = ConvTB(dut)
    for c in tb.convs:
        c.out_stall, c.out_burst = 0.2, 12
    await tb.start()
    chains = []
    for c in tb.convs:
        g = c.g
        yy, xx = np.mgrid[0:g, 0:g]
        pats = [(yy == g - 1) & (xx == g - 1), (yy == 0) & (xx == 0), (xx + yy) % 2 == 0,
                yy % 2 == 1, np.zeros((g, g), bool)]
        chains.append([_pattern_channel(c, c.rng, e, n) for n, e in enumerate(pats)])
    await tb.all([c.run(ch) for c, ch in zip(tb.convs, chains)])
    for c, chans in zip(tb.convs, chains):
        # a stalled record adds its stall cycles: compare only the stall-free lower bound
        c.busy_check(chans, exact=False)
        if c.skip:
            assert c.busy[0] < c.dense and c.busy[-1] == EMPTY_BUSY, \
                f"#{c.i}: skip did not shorten the sweep: {c.busy}"


@cocotb.test
async def conv_backpressure(dut):
    """Full and random channels with random stalls on the records (30 %, each up to 40 cycles
    long) and on the close (70 %)."""
    tb = ConvTB(dut)
    for c in tb.convs:
        c.out_stall, c.out_burst, c.close_stall = 0.3, 40, 0.7
    await tb.start()
    await tb.all([c.run(c.chain(["full", "random", "border", "sparse", "random"]))
                  for c in tb.convs])
    for c in tb.convs:
        assert int(c.sig("overrun_cnt_o").value) == 0


@cocotb.test
async def conv_overrun(dut):
    """Closes that come before the conv finished the previous channel: held (close_ready
    low), counted once each, sticky flag, results still exact."""
    tb = ConvTB(dut)
    await tb.start()
    for c in tb.convs:
        assert int(c.sig("overrun_o").value) == 0
    await tb.all([c.run(c.chain(["random"] * 4, density=0.2), early=True) for c in tb.convs])
    for c in tb.convs:
        n = int(c.sig("overrun_cnt_o").value)
        assert n == 3 and int(c.sig("overrun_o").value) == 1, f"#{c.i}: {n} overruns"


@cocotb.test
async def conv_pipeline_channels(dut):
    """The layer's real input channels from a golden pipeline run on a synthetic event stream
    (two segments), compared with the pipeline's own conv output."""
    from efgcn.bench import synthetic_stream
    from efgcn.golden import pipeline
    from efgcn.golden.packing import KIND_RESET, pack_input
    tb = ConvTB(dut)
    await tb.start()
    runs = {}
    jobs = []
    for c in tb.convs:
        if c.config not in runs:
            b = synthetic_stream(c.cfg, 2500, seed=3)
            rst = pack_input([KIND_RESET], [0], [0], [0], [0])
            runs[c.config] = pipeline.run(c.cfg, c.qp, beats=np.concatenate([b, rst, b]))
        r = runs[c.config]
        src = {2: r.pool1, 3: r.conv2, 4: r.pool2, 5: r.conv4}[c.layer]
        out = {2: r.conv2, 3: r.conv3, 4: r.conv4, 5: r.conv5}[c.layer]
        jobs.append(c.run(src[:10], golden_out=out[:10]))
    await tb.all(jobs)


async def _slow_producer(c: "Conv", chans, row_gap: tuple[int, int]) -> list[bool]:
    """The TB as a row-overlap producer: per channel open it right after the previous close
    (p_open, p_open_first), write it row by row, raise p_rows after each row (after a random
    gap of row_gap cycles), then close it (waiting for close_ready) and drop p_open with the
    close. Returns per channel whether the conv had started it before its close handshake
    (n+1 sweep starts by then; without the early start it would be n)."""
    from cocotb.triggers import FallingEdge as FE
    g, clk = c.g, c.tb.clk
    started = []
    for n, ch in enumerate(chans):
        words = channel_words(ch, c.bits_in)      # block W is free right after a close
        await FE(clk)
        c.sig("p_rows_i").value = 0
        c.sig("p_open_first_i").value = int(is_first(chans, n))
        c.sig("p_open_i").value = 1
        for y in range(g):
            await c.loader.write({a: w for a, w in words.items() if a // g == y})
            await c.tb.cycles(c.prng.randint(*row_gap))
            await FE(clk)
            c.sig("p_rows_i").value = y + 1
        await c.loader.close(is_first(chans, n), polite=True)
        c.sig("p_open_i").value = 0                 # same falling edge as close_valid
        c.sig("p_open_first_i").value = 0
        started.append(c.rises == n + 1)
    return started


@cocotb.test
async def conv_overlap_rows(dut):
    """OVERLAP instances behind a slow producer that reports its rows: the conv starts each
    channel while it is being written (before its close), reads only complete rows (every
    read checked against ch_rows), ends only after the close, and every record and close is
    exact; record stalls (20 %, up to 12 cycles) on top. Non-overlap instances sit idle.
    EFGCN_CONV_DEBUG=1 logs the conv's counters at a bad read."""
    from cocotb.triggers import FallingEdge as FE, ReadOnly
    tb = ConvTB(dut)
    ovs = [c for c in tb.convs if c.overlap]
    assert ovs, "no OVERLAP instance in this set"
    for c in ovs:
        c.out_stall, c.out_burst = 0.2, 12
    await tb.start()
    errors: list = []

    async def check_reads(c):
        # sample rd/addr/rows in the cycle of the read (before the edge that takes it)
        g = c.g
        rd, addr, rows = (getattr(dut, f"{n}_{c.i}") for n in ("c_rd", "c_addr", "ch_rows"))
        # u_sync_conv: oob0, a neighbour outside the grid (the address wraps, its data is
        # unused); u_proj_conv reads only the cell it projects
        oob = None if c.proj else getattr(dut, f"u_conv_{c.i}").oob0
        while True:
            await FE(tb.clk)
            await ReadOnly()
            if int(rd.value) and not (oob is not None and int(oob.value)) and \
                    int(addr.value) // g >= int(rows.value):
                errors.append((c.i, get_sim_time("ns"), int(addr.value) // g,
                               int(rows.value)))
                if os.environ.get("EFGCN_CONV_DEBUG"):
                    u = getattr(dut, f"u_conv_{c.i}")
                    names = ("x_q", "y_q", "g_q", "e_q", "xi", "yi", "ei", "skip_v", "state_q",
                             "v_q", "en", "in_rows_i")
                    tb.log.info("bad read %s: %s", errors[-1],
                                {n: str(getattr(u, n).value) for n in names})

    async def one(c):
        chans = c.chain(["random", "full", "sparse", "random", "border"], seg_every=4)
        tb.bound(c.chain_cycles(chans) + len(chans) * c.g * c.g * c.cpv,   # the slow rows
                 f"#{c.i}: {len(chans)} channels, slow rows", extend=True)
        c.expect(chans)
        mon = cocotb.start_soon(check_reads(c))
        started = await _slow_producer(c, chans, (0, 2 * c.g * c.cpv))
        for _ in range(400):
            if not c.sb.expected:
                break
            await Timer(100 * CLK_PERIOD_NS, unit="ns")
        await tb.cycles(20)
        mon.kill()
        c.sb.finish()
        assert all(started), f"#{c.i}: a channel was not started before its close: {started}"
        assert int(c.sig("overrun_cnt_o").value) == 0
    await tb.all([one(c) for c in ovs])
    assert not errors, f"reads of incomplete rows (inst, ns, row, rows): {errors[:5]}"


@cocotb.test(skip="EFGCN_BENCH_OUT" not in os.environ)
async def conv_bench(dut):
    """scripts/bench_sync_half.py: busy cycles of a full and of an empty channel per
    instance (records still checked against golden), written as JSON to EFGCN_BENCH_OUT."""
    tb = ConvTB(dut)
    await tb.start()
    await tb.all([c.run(c.chain(["full", "empty"])) for c in tb.convs])
    rows = [{"config": c.config, "layer": c.layer, "m": c.m, "skip": c.skip, "size": c.g,
             "dim": c.dim,
             "in_dim": c.in_dim, "busy_cycles": c.busy, "records": c.sb.compared}
            for c in tb.convs]
    Path(os.environ["EFGCN_BENCH_OUT"]).write_text(json.dumps(rows, indent=2) + "\n")


# ----------------------------------------------------------------------------------------------
# Build/run conventions (efgcn_tb.cli and pytest)

ROOT = Path(__file__).resolve().parents[2]
RTL = ROOT / "rtl" / "sv"
RTL_FILES = ["efgcn_ram_dp.sv", "feature_mem.sv", "u_sc_mac.sv", "efgcn_requant.sv",
             "u_conv_chan.sv", "u_conv_record.sv",
             "u_sync_conv.sv", "u_proj_conv.sv"]

# (config, layer, m[, skip]) side by side in one build: every m in {1, 2, 4, 8, 16} that
# divides a dim of 8 or 16, every layer, 8- and 6-bit; skip = 1: the SKIP (-skip) sweep,
# skip = 2: -sparse (absent neighbour offsets too; PAIR where dim/m is even, efgcn.config.
# neuron_pairs: dim/m = 1 and 2 included); 6th field pack (default 1): u_sc_mac PACK
SETS = {
    "all": [("tiny-32", 2, 1), ("tiny-32", 3, 2), ("tiny-32", 4, 4), ("tiny-32", 5, 8),
            ("tiny-64", 2, 2), ("tiny-64", 3, 4), ("tiny-64", 4, 16), ("tiny-64", 4, 2),
            ("tiny-64", 5, 8), ("tiny-64", 5, 1),
            ("tiny-32-6bit", 2, 8), ("tiny-32-6bit", 5, 1),
            ("tiny-32", 2, 1, 1), ("tiny-32", 3, 4, 1), ("tiny-64", 4, 2, 1),
            ("tiny-64", 5, 8, 1), ("tiny-32-6bit", 3, 1, 1),
            ("tiny-32", 3, 2, 0, 1), ("tiny-64", 4, 4, 1, 1), ("tiny-32", 5, 1, 1, 1),
            ("tiny-32", 2, 1, 2), ("tiny-32", 3, 8, 2), ("tiny-64", 5, 8, 2),
            ("tiny-64", 4, 2, 2, 1), ("tiny-32-6bit", 5, 2, 2, 1),
            ("tiny-64", 3, 4, 0, 0, 0), ("tiny-32", 4, 2, 2, 0, 0),
            ("tiny-32", 5, 8, 2), ("tiny-32-6bit", 5, 4, 2, 1)],
    # the default suite's half of "all": every layer, m = 1..16, 6-bit, each SKIP level, the
    # overlap and pack = 0, each at least once (the 29 of "all" run with EFGCN_LONG)
    "default": [("tiny-32", 2, 1), ("tiny-64", 3, 4), ("tiny-64", 4, 16), ("tiny-32", 5, 8, 2),
                ("tiny-32-6bit", 2, 8), ("tiny-32", 3, 4, 1), ("tiny-64", 5, 8, 1),
                ("tiny-32", 3, 2, 0, 1), ("tiny-64", 4, 4, 1, 1), ("tiny-32", 2, 1, 2),
                ("tiny-64", 4, 2, 2, 1), ("tiny-32-6bit", 5, 4, 2, 1),
                ("tiny-64", 3, 4, 0, 0, 0), ("tiny-32", 4, 2, 2, 0, 0)],
    "overlap": [("tiny-32", 3, 2, 0, 1), ("tiny-64", 4, 4, 1, 1), ("tiny-32", 5, 1, 1, 1),
                ("tiny-64", 4, 2, 2, 1)],
    # u_proj_conv (7th field proj = 1): each SKIP level, m = 1..8, overlap, pack = 0, 6-bit
    "proj": [("tiny-32", 2, 1, 0, 0, 1, 1), ("tiny-64", 3, 4, 1, 0, 1, 1),
             ("tiny-32", 5, 8, 2, 0, 1, 1), ("tiny-64", 4, 2, 2, 1, 1, 1),
             ("tiny-32-6bit", 3, 2, 2, 0, 1, 1), ("tiny-64", 5, 1, 0, 1, 0, 1)],
    "one": [("tiny-32", 5, 8)],          # the shortest sweep: the stuck-handshake run
    "small": [("tiny-32", 2, 2), ("tiny-32", 5, 8), ("tiny-32-6bit", 4, 4),
              ("tiny-32", 3, 2, 1, 1), ("tiny-32", 4, 2, 2, 1)],
}


def instances(spec: str) -> list[tuple[str, int, int, int, int, int, int]]:
    """A named set, or a configuration name: its four sync layers with its own m (and its
    schedule)."""
    if spec in SETS:       # skip, overlap, pack, proj
        return [(*t, *(0, 0, 1, 0)[len(t) - 3:]) for t in SETS[spec]]
    cfg = make_config(spec)
    return [(spec, lyr, cfg.m(lyr), cfg.skip_level, int(cfg.overlap and lyr > 2), 1,
             int(cfg.project)) for lyr in (2, 3, 4, 5)]


def _ports(i: int, aw: int, wi: int, fo: int) -> list[str]:
    rw = (2 ** (aw // 2)).bit_length()                    # $clog2(G + 1)
    return [f"input  wire logic p_open_i_{i}", f"input  wire logic p_open_first_i_{i}",
            f"input  wire logic [{rw - 1}:0] p_rows_i_{i}",
            f"input  wire logic [{aw - 1}:0] p_addr_i_{i}", f"input  wire logic p_we_i_{i}",
            f"input  wire logic [{wi - 1}:0] p_wdata_i_{i}",
            f"input  wire logic close_valid_i_{i}", f"output logic close_ready_o_{i}",
            f"input  wire logic close_first_i_{i}", f"output logic out_valid_o_{i}",
            f"input  wire logic out_ready_i_{i}", f"output logic [{aw - 1}:0] out_addr_o_{i}",
            f"output logic [17:0] out_adj_o_{i}", f"output logic [{fo - 1}:0] out_feat_o_{i}",
            f"output logic oclose_valid_o_{i}", f"input  wire logic oclose_ready_i_{i}",
            f"output logic oclose_first_o_{i}", f"output logic busy_o_{i}",
            f"output logic init_o_{i}", f"output logic init_err_o_{i}",
            f"output logic overrun_o_{i}", f"output logic [31:0] overrun_cnt_o_{i}"]


def _rom(config: str, seed: int, name: str, text: str) -> Path:
    """A ROM file for the m under test (hwgen's format), beside the config's sources."""
    f = (gen_dir(config, seed) / name).resolve()
    if not f.exists() or f.read_text() != text:
        f.write_text(text)
    return f


def _conv_text(i: int, cfg, qp, layer: int, m: int, skip: int, ov: int, pack: int,
               proj: int, config: str, seed: int) -> str:
    """The conv instance: u_sync_conv, or (proj) u_proj_conv, with ROM files for this m."""
    from efgcn.hwgen import _packed, const_rom_text, proj_rom_text, weight_rom_text
    lp = qp.layers[layer - 1]
    head = (f"    .G({cfg.size(layer)}), .IN_DIM({cfg.in_dim(layer)}), .DIM({cfg.dim(layer)}),\n"
            f"    .BITS_IN({cfg.bits[layer - 2]}), .BITS({cfg.bits[layer - 1]}), .M({m}),\n"
            f"    .ACC_W({cfg.acc_bits(layer)}), .MULT(64'd{lp.mult}), .SHIFT({lp.shift}),\n"
            f"    .ZP_IN({qp.zp_in(layer)}), .ZP({lp.zp_out}), ")
    if proj:
        pf = _rom(config, seed, f"conv{layer}_p_m{m}.mem", proj_rom_text(lp, m))
        cf = _rom(config, seed, f"conv{layer}_c_m{m}.mem",
                  const_rom_text(lp, m, qp.zp_in(layer), cfg.acc_bits(layer)))
        return (f"  u_proj_conv #(\n{head}.PFILE(\"{pf}\"), .CFILE(\"{cf}\"),\n"
                f"    .SKIP({skip}), .OVERLAP(1'b{ov}), .PACK(1'b{pack})) u_conv_{i} (")
    wf = _rom(config, seed, f"conv{layer}_w_m{m}.mem", weight_rom_text(lp, m))
    return (f"  u_sync_conv #(\n{head}.POS(18'h{_packed(lp.pos_code, 9):05x}),\n"
            f"    .DTC(18'h{_packed(lp.dt_code, 9):05x}), .WFILE(\"{wf}\"), .SKIP({skip}),\n"
            f"    .PAIR(1'b{int(neuron_pairs(skip, cfg.dim(layer), m))}),\n"
            f"    .OVERLAP(1'b{ov}), .PACK(1'b{pack})) u_conv_{i} (")


def _instance(i: int, config: str, layer: int, m: int, skip: int, ov: int, pack: int,
              proj: int, seed: int) -> str:
    cfg, qp = golden_params(config, seed)
    g = cfg.size(layer)
    aw, wi = 2 * (g.bit_length() - 1), 18 + cfg.bits[layer - 2] * cfg.in_dim(layer)
    conv = _conv_text(i, cfg, qp, layer, m, skip, ov, pack, proj, config, seed)
    return f"""
  // instance {i}: {config} conv{layer}, m = {m}, skip {skip}, overlap {ov}, pack {pack},
  // pair {int(not proj and neuron_pairs(skip, cfg.dim(layer), m))}, proj {proj}
  logic ch_valid_{i}, ch_first_{i}, ch_empty_{i}, ch_done_{i}, c_rd_{i}, open_{i}, open_first_{i};
  logic [{aw - 1}:0] c_addr_{i};
  logic [{wi - 1}:0] c_cur_{i}, c_prev_{i}, p_rdata_{i};
  logic [{g.bit_length() - 1}:0] ch_rows_{i}, rows_{i};
  feature_mem #(.DEPTH({g * g}), .WIDTH({wi}), .STYLE("block"), .OVERLAP(1'b{ov}),
    .ROWS({g})) u_fm_{i} (
    .p_open_i(p_open_i_{i}), .p_open_first_i(p_open_first_i_{i}), .p_rows_i(p_rows_i_{i}),
    .ch_rows_o(ch_rows_{i}), .ch_empty_o(ch_empty_{i}),
    .clk_i(clk_i), .rst_i(rst_i), .p_addr_i(p_addr_i_{i}), .p_rd_i(1'b0),
    .p_rdata_o(p_rdata_{i}), .p_we_i(p_we_i_{i}), .p_wdata_i(p_wdata_i_{i}),
    .close_valid_i(close_valid_i_{i}), .close_ready_o(close_ready_o_{i}),
    .close_first_i(close_first_i_{i}), .ch_valid_o(ch_valid_{i}), .ch_first_o(ch_first_{i}),
    .ch_done_i(ch_done_{i}), .c_rd_i(c_rd_{i}), .c_addr_i(c_addr_{i}), .c_cur_o(c_cur_{i}),
    .c_prev_o(c_prev_{i}), .init_o(init_o_{i}), .init_err_o(init_err_o_{i}),
    .overrun_o(overrun_o_{i}), .overrun_cnt_o(overrun_cnt_o_{i}));
{conv}
    .in_rows_i(ch_rows_{i}), .open_o(open_{i}), .open_first_o(open_first_{i}), .rows_o(rows_{i}),
    .clk_i(clk_i), .rst_i(rst_i), .in_valid_i(ch_valid_{i}), .in_first_i(ch_first_{i}),
    .in_empty_i(ch_empty_{i}), .in_done_o(ch_done_{i}), .rd_o(c_rd_{i}), .rd_addr_o(c_addr_{i}), .rd_cur_i(c_cur_{i}),
    .rd_prev_i(c_prev_{i}), .out_valid_o(out_valid_o_{i}), .out_ready_i(out_ready_i_{i}),
    .out_addr_o(out_addr_o_{i}), .out_adj_o(out_adj_o_{i}), .out_feat_o(out_feat_o_{i}),
    .close_valid_o(oclose_valid_o_{i}), .close_ready_i(oclose_ready_i_{i}),
    .close_first_o(oclose_first_o_{i}), .busy_o(busy_o_{i}));
  assign unused_{i} = ^{{p_rdata_{i}, open_{i}, open_first_{i}, rows_{i}}};
"""


def harness(spec: str, seed: int) -> Path:
    """Write tb_u_sync_conv.sv for an instance set (parameters as literals from each
    instance's configuration and random_params seed) and return its path."""
    insts = instances(spec)
    ports, body = [], []
    for i, (config, layer, m, skip, ov, pack, proj) in enumerate(insts):
        gen_sources(config, seed)                 # weight files (and packages) of the config
        cfg = make_config(config)
        g = cfg.size(layer)
        ports += _ports(i, 2 * (g.bit_length() - 1), 18 + cfg.bits[layer - 2] * cfg.in_dim(layer),
                        cfg.bits[layer - 1] * cfg.dim(layer))
        body.append(f"  logic unused_{i};" + _instance(i, config, layer, m, skip, ov, pack,
                                                      proj, seed))
    text = "\n".join([
        "// GENERATED by tb/cocotb/test_u_sync_conv.py: feature_mem + u_sync_conv instances",
        "`resetall", "`timescale 1ns / 1ps", "`default_nettype none",
        "module tb_u_sync_conv #(parameter int N_INST = %d) (" % len(insts),
        "  input wire logic clk_i,", "  input wire logic rst_i,",
        ",\n".join("  " + p for p in ports), ");", *body, "endmodule", "`resetall", ""])
    out = GEN_ROOT / f"conv-{spec}.seed{seed}" / "tb_u_sync_conv.sv"
    out.parent.mkdir(parents=True, exist_ok=True)
    if not out.exists() or out.read_text() != text:
        out.write_text(text)
    return out


def conv_args(spec: str, seed: int = 1) -> dict:
    return {"sources": [*(RTL / f for f in RTL_FILES), harness(spec, seed)],
            "toplevel": "tb_u_sync_conv", "config": spec,
            "extra_env": {"EFGCN_PARAMS_SEED": str(seed),
                          "EFGCN_CONV_INSTANCES": json.dumps(instances(spec))}}


def sim_args(config: str | None = None, sim: str = "verilator") -> dict:
    """`make sim MODULE=u_sync_conv [CONFIG=c]`: the "all" instance set ("small" on Icarus,
    which is ~50x slower here), or the four sync layers of configuration c (modifiers
    allowed: tiny-64-m4, tiny-32-6bit)."""
    return conv_args(config or ("small" if sim == "icarus" else "all"))


# Icarus is ~50x slower on these models (the data and overrun tests alone take 3 min): the
# default suite checks u_sync_conv 4-state inside the whole core (test_efgcn_top_icarus_short,
# paper and skip + overlap schedules) and runs every module test on Verilator; the module
# tests on Icarus are behind EFGCN_LONG / -m slow.
ICARUS_DEFAULT = "conv_mixed_channels,conv_overrun"


@pytest.mark.parametrize("sim,spec,tests", [
    ("verilator", "default", None),
    ("verilator", "proj", None),
    pytest.param("verilator", "all", None, marks=pytest.mark.slow),
    pytest.param("icarus", "small", ICARUS_DEFAULT, marks=[pytest.mark.icarus, pytest.mark.slow]),
    pytest.param("icarus", "small", "conv_backpressure,conv_pipeline_channels,conv_overlap_rows",
                 marks=[pytest.mark.icarus, pytest.mark.slow]),
])
def test_u_sync_conv(sim, spec, tests):
    from efgcn_tb.runner import run
    run("u_sync_conv", test_module="test_u_sync_conv", sim=sim, testcase=tests,
        **conv_args(spec))


@pytest.mark.icarus
def test_u_sync_conv_stuck_close():
    """close_ready_o_0 held at 0 (one conv5 instance, the shortest sweep): the watchdog
    names the input close within seconds."""
    from efgcn_tb.runner import SIM_BUILD, run
    from efgcn_tb.watchdog import expect_stall
    args = conv_args("one")
    args["build_dir"] = SIM_BUILD / "u_sync_conv" / "icarus" / "stuck"
    expect_stall(run, "close_0", "close_ready_o_0", wall_s=15, module="u_sync_conv",
                 test_module="test_u_sync_conv", sim="icarus", testcase="conv_overrun", **args)
