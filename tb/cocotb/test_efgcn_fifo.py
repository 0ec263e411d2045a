"""cocotb tests for rtl/sv/efgcn_fifo.sv; the pytest entry and sim_args() are at the bottom.

Every cycle the harness drives inputs on the falling edge, samples at ReadOnly just before the
rising edge, and checks count_o/s_ready_o against a deque model; data goes through the
scoreboard (expect on push, got on pop), so order, loss and duplication are all caught.
"""
from __future__ import annotations

import itertools
import os
import random
from collections import deque
from pathlib import Path

import cocotb
import pytest
from cocotb.triggers import FallingEdge, ReadOnly

from efgcn_tb.clock import TB
from efgcn_tb.scoreboard import Scoreboard


class FifoTB(TB):
    def __init__(self, dut):
        super().__init__(dut)
        self.width = self.param("WIDTH")
        self.depth = self.param("DEPTH")
        for name, value in (("WIDTH", self.width), ("DEPTH", self.depth)):
            if f"PARAM_{name}" in os.environ:  # the build really used the requested values
                assert value == int(os.environ[f"PARAM_{name}"]), f"{name} = {value}"
        self.model: deque[int] = deque()
        self.sb = Scoreboard(f"efgcn_fifo[W{self.width} D{self.depth}]", self.log)
        self.rng = random.Random(cocotb.RANDOM_SEED)
        self.next_word = 0
        dut.s_valid_i.value = 0
        dut.s_data_i.value = 0
        dut.m_ready_i.value = 0
        # a full FIFO refuses while its sink stalls: at most DEPTH + the tests' 16 held cycles
        self.watch("s", "s_valid_i", "s_ready_o", 4 * (self.depth + 16))
        self.watch("m", "m_valid_o", "m_ready_i", 4 * (self.depth + 16))

    def drain_cycles(self) -> int:
        return 4 * self.depth + 11

    def word(self) -> int:
        """A fresh random word; the low bits count up so a lost/duplicated word is obvious."""
        self.next_word += 1
        hi = self.rng.getrandbits(self.width)
        return (hi & ~0xFFFF | self.next_word & 0xFFFF) & ((1 << self.width) - 1)

    async def step(self, data: int | None = None, ready: bool = False) -> tuple[bool, bool]:
        """One clock cycle: offer `data` (None: s_valid_i low) and m_ready_i = `ready`.

        Returns (pushed, popped): the handshakes that happen at this cycle's rising edge.
        """
        dut = self.dut
        await FallingEdge(self.clk)
        dut.s_valid_i.value = int(data is not None)
        dut.s_data_i.value = 0 if data is None else data
        dut.m_ready_i.value = int(ready)
        await ReadOnly()
        count = int(dut.count_o.value)
        s_ready = bool(dut.s_ready_o.value)
        m_valid = bool(dut.m_valid_o.value)
        assert count == len(self.model), f"count_o = {count}, model holds {len(self.model)}"
        assert s_ready == (count < self.depth), f"s_ready_o = {s_ready} at count {count}"
        assert not (m_valid and not self.model), "m_valid_o high while the FIFO is empty"
        pushed = data is not None and s_ready
        popped = m_valid and ready
        if popped:
            self.sb.got(int(dut.m_data_o.value))  # int() raises on X/Z: Icarus catches those
            self.model.popleft()
        if pushed:
            self.sb.expect(data)
            self.model.append(data)
        return pushed, popped

    async def drain(self, limit: int = 0) -> None:
        """Pop until empty (m_valid_o low and count_o 0 for a couple of cycles)."""
        limit = limit or 4 * self.depth + 8
        for _ in range(limit):
            await self.step(None, True)
            if not self.model:
                break
        assert not self.model, f"{len(self.model)} words stuck after {limit} drain cycles"
        for _ in range(3):  # stays empty: nothing duplicated or left behind
            _, popped = await self.step(None, True)
            assert not popped

    async def finish(self) -> None:
        await self.drain()
        self.sb.finish()


def pauses(kind: str, rng: random.Random):
    """Stall patterns: True means 'hold this cycle' (s_valid_i or m_ready_i low)."""
    if kind == "none":
        return itertools.repeat(False)
    if kind == "cycle":
        return itertools.cycle([True, True, True, False])
    return (rng.random() < 0.4 for _ in itertools.count())


@cocotb.test
@cocotb.parametrize(src=["none", "cycle", "random"], sink=["none", "cycle", "random"])
async def fifo_random_traffic(dut, src: str, sink: str):
    """Seeded random words, stalls on both sides; everything comes out once, in order."""
    tb = FifoTB(dut)
    await tb.reset()
    n_words = max(500, 16 * tb.depth)
    tb.bound(4 * n_words + tb.drain_cycles(), f"{n_words} words at 1/4 rate or more")
    src_pause, sink_pause = pauses(src, tb.rng), pauses(sink, tb.rng)
    sent, pending = 0, None
    while sent < n_words:
        if pending is None:
            pending = tb.word()
        offer = None if next(src_pause) else pending  # a held word is offered again unchanged
        pushed, _ = await tb.step(offer, not next(sink_pause))
        if pushed:
            sent, pending = sent + 1, None
    await tb.finish()


@cocotb.test
async def fifo_fill_to_full(dut):
    """Sink stalled: exactly DEPTH words are taken, s_ready_o stays low at full, none is lost."""
    tb = FifoTB(dut)
    tb.bound(tb.depth + 12 + tb.drain_cycles(), "fill, hold, drain")
    await tb.reset()
    accepted = 0
    for _ in range(tb.depth + 8):
        pushed, _ = await tb.step(tb.word(), False)
        accepted += pushed
    assert accepted == tb.depth, f"accepted {accepted} words into a {tb.depth}-deep FIFO"
    for _ in range(4):  # held at full with data offered: refused every cycle
        pushed, _ = await tb.step(0, False)
        assert not pushed and int(dut.s_ready_o.value) == 0
    await tb.finish()


@cocotb.test
async def fifo_push_pop_at_full(dut):
    """At full, push+pop together: the pop happens, the push waits one cycle, order kept."""
    tb = FifoTB(dut)
    tb.bound(4 * tb.depth + 2 + tb.drain_cycles(), "fill, stream at full, drain")
    await tb.reset()
    while len(tb.model) < tb.depth:
        await tb.step(tb.word(), False)
    word = tb.word()
    pushed, popped = await tb.step(word, True)
    assert popped and not pushed, "at full: expected the pop only"
    pushed, _ = await tb.step(word, True)
    assert pushed, "one slot free: the held word must be taken"
    for _ in range(3 * tb.depth):  # both sides always on near full
        await tb.step(tb.word(), True)
    assert len(tb.model) >= tb.depth - 1
    await tb.finish()


@cocotb.test
async def fifo_push_pop_at_empty(dut):
    """Empty FIFO, push+pop together: no pop from empty; then full-rate streaming."""
    tb = FifoTB(dut)
    tb.bound(5 * tb.depth + 17 + tb.drain_cycles(), "stream from empty, drain")
    await tb.reset()
    pushed, popped = await tb.step(tb.word(), True)
    assert pushed and not popped, "at empty: expected the push only"
    pops = 0
    n = 4 * tb.depth + 16
    for _ in range(n):
        _, popped = await tb.step(tb.word(), True)
        pops += popped
    # First-word latency is two cycles, then one word per cycle; DEPTH 2 holds only the two
    # words in flight, so it refuses every third push (2/3 rate).
    want = n - 1 if tb.depth >= 4 else (2 * n) // 3 - 1
    assert pops >= want, f"only {pops} pops in {n} cycles of streaming (want {want})"
    await tb.finish()


@cocotb.test
async def fifo_reset_with_data(dut):
    """Reset while holding data (and offering more): afterwards empty, no stale word comes out."""
    tb = FifoTB(dut)
    tb.bound(3 * tb.depth + 12 + tb.drain_cycles(), "fill, reset, refill, drain")
    await tb.reset()
    for _ in range(tb.depth // 2 + 1):
        await tb.step(tb.word(), False)
    await tb.step(None, True)  # one pop, so the output register holds data too
    assert len(tb.model) > 0
    await FallingEdge(tb.clk)
    dut.s_valid_i.value = 1  # offered and accepted-looking during reset: must not be stored
    dut.m_ready_i.value = 1
    await tb.reset(2)  # asserts rst_i in this same cycle
    dut.s_valid_i.value = 0
    await ReadOnly()
    assert int(dut.count_o.value) == 0 and int(dut.m_valid_o.value) == 0
    assert int(dut.s_ready_o.value) == 1
    tb.model.clear()
    dropped = tb.sb.discard_pending()
    tb.log.info("reset dropped %d words", dropped)
    for _ in range(2 * tb.depth):  # fresh traffic: only new words may appear
        await tb.step(tb.word(), tb.rng.random() < 0.5)
    await tb.finish()


@cocotb.test
async def fifo_event_driven(dut):
    """An event-driven producer (waits for s_ready_o, as the design's producers do) and
    consumer: every word out once, in order (the stuck-handshake run's test)."""
    from efgcn_tb.channels import sink, wait_value
    tb = FifoTB(dut)
    n = 4 * tb.depth
    tb.bound(2 * n + 8, f"{n} words at full rate")
    await tb.reset()

    def beat():
        tb.sb.got(int(dut.m_data_o.value))
        tb.model.popleft()
    snk = cocotb.start_soon(sink(tb.clk, dut.m_valid_o, dut.m_ready_i, beat))
    for _ in range(n):
        await FallingEdge(tb.clk)
        w = tb.word()
        dut.s_valid_i.value, dut.s_data_i.value = 1, w
        await wait_value(dut.s_ready_o, 1)
        tb.sb.expect(w)
        tb.model.append(w)
        await FallingEdge(tb.clk)
        dut.s_valid_i.value = 0
    while tb.model:
        await FallingEdge(tb.clk)
    snk.cancel()
    await tb.finish()


# ----------------------------------------------------------------------------------------------
# Build/run conventions (efgcn_tb.cli and pytest)

RTL = Path(__file__).resolve().parents[2] / "rtl" / "sv"
PARAM_SETS = {
    "w8d2": {"WIDTH": 8, "DEPTH": 2},     # smallest legal FIFO: every corner at once
    "w64d16": {"WIDTH": 64, "DEPTH": 16},  # one input-stream beat wide
}
DEFAULT = "w64d16"


def sim_args(config: str | None = None) -> dict:
    """efgcn_tb.runner.run() arguments: a local parameter set, or an efgcn preset's FIFO."""
    name = config or DEFAULT
    if name in PARAM_SETS:
        return {"sources": [RTL / "efgcn_fifo.sv"], "parameters": PARAM_SETS[name],
                "config": None}
    from efgcn.config import get_config  # e.g. CONFIG=tiny-32: its input FIFO depth
    return {"sources": [RTL / "efgcn_fifo.sv"], "config": name,
            "parameters": {"WIDTH": 64, "DEPTH": get_config(name).fifo_depth}}


@pytest.mark.parametrize("config", list(PARAM_SETS))
@pytest.mark.parametrize("sim", ["verilator", pytest.param("icarus", marks=pytest.mark.icarus)])
def test_efgcn_fifo(sim, config):
    from efgcn_tb.runner import run
    run("efgcn_fifo", test_module="test_efgcn_fifo", sim=sim, **sim_args(config))


@pytest.mark.icarus
def test_efgcn_fifo_stuck_input():
    """s_ready_o held at 0: the watchdog names the input handshake within seconds."""
    from efgcn_tb.runner import SIM_BUILD, run
    from efgcn_tb.watchdog import expect_stall
    expect_stall(run, "s", "s_ready_o", wall_s=10, module="efgcn_fifo",
                 test_module="test_efgcn_fifo", sim="icarus", testcase="fifo_event_driven",
                 build_dir=SIM_BUILD / "efgcn_fifo" / "icarus" / "stuck", **sim_args("w8d2"))
