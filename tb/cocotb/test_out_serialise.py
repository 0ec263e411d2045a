"""cocotb tests for rtl/sv/out_serialise.sv behind its final feature memory
(tb/cocotb/hdl/tb_out_serialise.sv), against the golden model.

Every output grid is built the golden way: P_OUT random conv5 channels (random, empty, full:
every vertex and adjacency bit, border ring, saturated codes) pooled by
efgcn.golden.layers.pool_channels into the memory words the final pool writes; expected on
the stream: efgcn.golden.packing.grid_to_beats(output_grid(...)), i.e. max(code, zp5) per
cell and feature, empty cells zp5, byte i = cell*dim + f. cocotbext-axi's AxiStreamSink
(with pause generators for back-pressure) collects the bursts; each burst is compared beat
by beat (bit-exact), its length is exactly 2*dim beats (tlast on the last, nowhere else),
bursts come in grid order, cnt_bursts_o counts them. Without back-pressure a burst streams
one beat per cycle. Grids closed while the previous one still streams are held (overrun
counted, never lost).
"""
from __future__ import annotations

import itertools
import os
import random
from pathlib import Path

import cocotb
import numpy as np
import pytest
from cocotb.triggers import FallingEdge, ReadOnly, RisingEdge, Timer
from cocotb.utils import get_sim_time
from cocotbext.axi import AxiStreamBus, AxiStreamSink

from efgcn_tb.channels import (FmLoader, feat_word, golden_params, params_seed,
                               random_channel, wait_value)
from efgcn_tb.clock import CLK_PERIOD_NS, TB
from efgcn_tb.scoreboard import Scoreboard

ROOT = Path(__file__).resolve().parents[2]
RTL = ROOT / "rtl" / "sv"
HDL = Path(__file__).resolve().parent / "hdl"
DEFAULT = "tiny-64"


def grid_stimulus(cfg, zp5: int, rng, kind: str, seg: int = 0, k: int = 0):
    """(memory words by cell, expected beats) of one output grid: P_OUT conv5 channels of
    `kind` pooled by the golden final pool."""
    from efgcn.golden.layers import output_grid, pool_channels
    from efgcn.golden.packing import grid_to_beats
    g, dim, bits, p = cfg.size(5), cfg.dim(5), cfg.bits[4], cfg.p_out
    kinds = {"mixed": ["random", "empty", "sparse", "border"][:p] * (p // 4 + 1)}.get(kind)
    parts = []
    for t in range(p):
        kk = kinds[t] if kinds else kind
        if kk == "max":                     # every vertex, every code saturated
            ch = random_channel(rng, g, dim, bits, "full", seg=seg, index=k * p + t)
            ch.feat[...] = (1 << bits) - 1
        else:
            ch = random_channel(rng, g, dim, bits, kk, seg=seg, index=k * p + t)
        parts.append(ch)
    pooled = pool_channels(parts, p, seg, k)
    words = {}
    for v in range(16):
        w = feat_word(pooled.feat[v // 4, v % 4], bits)
        if w:
            words[v] = w
    return words, grid_to_beats(output_grid(cfg, parts, zp5))


class SerTB(TB):
    def __init__(self, dut):
        super().__init__(dut)
        self.name = os.environ.get("EFGCN_CONFIG", DEFAULT)
        self.cfg, self.qp = golden_params(self.name, params_seed())
        self.zp5 = self.qp.layers[4].zp_out
        self.dim, self.bits = self.cfg.dim(5), self.cfg.bits[4]
        assert int(dut.DIM.value) == self.dim and int(dut.BITS.value) == self.bits
        assert int(dut.ZP.value) == self.zp5
        self.rng = np.random.default_rng(cocotb.RANDOM_SEED)
        self.prng = random.Random(cocotb.RANDOM_SEED)
        self.sb = Scoreboard(f"out_serialise[{self.name}] bursts", self.log)
        self.loader = FmLoader(dut)
        dut.m_axis_tready.value = 0
        self.sink = AxiStreamSink(AxiStreamBus.from_prefix(dut, "m_axis"), dut.clk_i, dut.rst_i)
        self.beat_cycles: list[list[int]] = []
        # a close waits for the burst before it to drain (sink stalls up to 80 %) and the
        # memory's clear
        self.watch("close", "close_valid_i", "close_ready_o", lambda: 4 * self.grid_cycles())

    def grid_cycles(self) -> int:
        """One grid: 16 cell writes, 2*dim beats at >= 1/5 rate, the clear, slack."""
        return 16 + 5 * 2 * self.dim + 16 + 8

    async def start(self):
        self.bound(self.grid_cycles(), "reset and one grid")
        await self.reset()
        await wait_value(self.dut.init_o, 0)
        await FallingEdge(self.clk)
        cocotb.start_soon(self._receive())
        cocotb.start_soon(self._beat_times())

    async def _receive(self):
        while True:
            frame = await self.sink.recv()
            data = np.frombuffer(bytes(frame.tdata), dtype="<u8").astype(np.uint64)
            assert len(frame.tdata) % 8 == 0, f"burst of {len(frame.tdata)} bytes"
            self.sb.got(data)

    async def _beat_times(self):
        """Cycle numbers of the handshakes of every burst (event driven: sleeps while
        tvalid is low)."""
        d, cur = self.dut, []
        while True:
            await ReadOnly()
            if int(d.m_axis_tvalid.value) and int(d.m_axis_tready.value):
                cur.append(int(get_sim_time("ns") // 5))
                if int(d.m_axis_tlast.value):
                    self.beat_cycles.append(cur)
                    cur = []
            if int(d.m_axis_tvalid.value):
                await RisingEdge(self.clk)
            else:
                await RisingEdge(d.m_axis_tvalid)

    async def send(self, kinds: list[str], polite: bool = True) -> None:
        self.bound(len(kinds) * self.grid_cycles(), f"{len(kinds)} grids")
        for n, kind in enumerate(kinds):
            words, beats = grid_stimulus(self.cfg, self.zp5, self.rng, kind, k=n)
            self.sb.expect(beats)
            await self.loader.write(words)
            await self.loader.close(n == 0, polite=polite)

    async def finish(self, n: int) -> None:
        for _ in range(400):
            if not self.sb.expected:
                break
            await Timer(50 * CLK_PERIOD_NS, unit="ns")    # one callback, not 50
        await self.cycles(10)
        self.sb.finish()
        assert int(self.dut.cnt_bursts_o.value) == n
        assert int(self.dut.init_err_o.value) == 0
        assert not int(self.dut.m_axis_tvalid.value)


KINDS = ["random", "empty", "max", "full", "mixed", "border", "random", "sparse"]


def _pause(name: str, rng: random.Random):
    if name == "none":
        return None
    if name == "cycle":
        return itertools.cycle([0, 1, 1, 0, 0, 1, 0])
    return (rng.random() < 0.6 for _ in itertools.count())


@cocotb.parametrize(stall=["none", "cycle", "random"])
async def ser_grids(dut, stall):
    """Random, empty, saturated, full, mixed, border and sparse grids with and without
    back-pressure: every burst beat-exact, 2*dim beats, tlast only on the last, in order;
    without back-pressure each burst takes exactly 2*dim consecutive cycles."""
    tb = SerTB(dut)
    pause = _pause(stall, tb.prng)
    if pause is not None:
        tb.sink.set_pause_generator(pause)
    await tb.start()
    await tb.send(KINDS)
    await tb.finish(len(KINDS))
    assert [len(b) for b in tb.beat_cycles] == [2 * tb.dim] * len(KINDS)
    if stall == "none":
        for b in tb.beat_cycles:
            assert b[-1] - b[0] == len(b) - 1, f"burst not back to back: {b[:4]}..{b[-2:]}"
    assert int(dut.overrun_cnt_o.value) == 0


@cocotb.test
async def ser_overrun(dut):
    """Grids closed at once after their writes while the sink stalls 80 %: the memory holds
    the producer (overrun flag and count), every burst still exact and in order."""
    tb = SerTB(dut)
    tb.sink.set_pause_generator(tb.prng.random() < 0.8 for _ in itertools.count())
    await tb.start()
    assert int(dut.overrun_o.value) == 0
    await tb.send(["random", "sparse", "empty", "random", "full"], polite=False)
    await tb.finish(5)
    assert int(dut.overrun_o.value) == 1 and int(dut.overrun_cnt_o.value) >= 3
    tb.log.info("overruns: %d", int(dut.overrun_cnt_o.value))


@cocotb.test
async def ser_reset_mid_burst(dut):
    """A reset in the middle of a burst: the stream restarts clean (no stale beat, counter
    zero) and the next grids come out exact."""
    tb = SerTB(dut)
    tb.sink.set_pause_generator(itertools.cycle([0, 1]))
    await tb.start()
    words, _ = grid_stimulus(tb.cfg, tb.zp5, tb.rng, "full")
    await tb.loader.write(words)
    await tb.loader.close(True)
    await wait_value(dut.m_axis_tvalid, 1)
    await tb.cycles(5)
    await FallingEdge(tb.clk)
    await tb.reset()
    assert int(dut.m_axis_tvalid.value) == 0 and int(dut.cnt_bursts_o.value) == 0
    tb.sink.clear()
    await wait_value(dut.init_o, 0)
    await FallingEdge(tb.clk)
    await tb.send(["random", "max"])
    await tb.finish(2)


# ----------------------------------------------------------------------------------------------
def sim_args(config: str | None = None) -> dict:
    """`make sim MODULE=out_serialise [CONFIG=<preset>]` (default tiny-64: dim5 = 16)."""
    name = config or DEFAULT
    cfg, qp = golden_params(name, params_seed())
    return {"sources": [RTL / "efgcn_ram_dp.sv", RTL / "feature_mem.sv", RTL / "efgcn_fifo.sv",
                        RTL / "out_serialise.sv", HDL / "tb_out_serialise.sv"],
            "toplevel": "tb_out_serialise", "config": name,
            "parameters": {"DIM": cfg.dim(5), "BITS": cfg.bits[4], "ZP": qp.layers[4].zp_out}}


@pytest.mark.parametrize("sim,config", [
    ("verilator", "tiny-32"),                  # dim 8: one beat per cell
    ("verilator", "b-128-100ms"),              # dim 64, p_out 4
    pytest.param("verilator", "s-128-100ms-6bit", marks=pytest.mark.slow),   # Icarus has it
    pytest.param("verilator", "l-256-50ms", marks=pytest.mark.slow),   # dim 128, p_out 8
    pytest.param("icarus", "tiny-64", marks=pytest.mark.icarus),
    pytest.param("icarus", "s-128-100ms-6bit", marks=pytest.mark.icarus),  # 6-bit codes, zero-extended
])
def test_out_serialise(sim, config):
    from efgcn_tb.runner import run
    run("out_serialise", test_module="test_out_serialise", sim=sim, **sim_args(config))


@pytest.mark.icarus
def test_out_serialise_stuck_close():
    """close_ready_o held at 0: the watchdog names the close handshake within seconds."""
    from efgcn_tb.runner import SIM_BUILD, run
    from efgcn_tb.watchdog import expect_stall
    expect_stall(run, "close", "close_ready_o", wall_s=10, module="out_serialise",
                 test_module="test_out_serialise", sim="icarus", testcase="ser_overrun",
                 build_dir=SIM_BUILD / "out_serialise" / "icarus" / "stuck", **sim_args("tiny-64"))
