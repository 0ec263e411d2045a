"""cocotb tests for rtl/sv/u_async_conv.sv (conv1); the pytest entry and sim_args() are at the
bottom.

Every output token is compared bit-exactly, in order, with the golden model: the token fields
pass through unchanged, EVENT features = efgcn.golden.layers.conv1, CLOSE/RESET features 0.
Stimulus: unconstrained random slot records (every message of the datapath), golden token
streams (normalise + edge generation), directed tables (every slot x dt x polarity), with
random stalls on both sides; max-rate and latency checks against the design's cadence.

Build variants (VARIANTS): configuration, parameter recipe and HDL parameters. The conv1
constants are compile-time (efgcn_params_pkg), so each recipe is its own build:
  seed:N  efgcn.golden.quant.random_params(cfg, N)
  sat:N   hand-made saturating conv1 parameters (extreme weights, codes and biases, an M
          that drives most accumulators past both clamps), other layers from seed N
  wide:N  seed N with conv1's M doubled: about a quarter of the features at the top clamp,
          the rest spread over ~110 codes (rounding and saturation in one build; the
          default of `make sim MODULE=u_async_conv`)
"""
from __future__ import annotations

import itertools
import json
import os
import random
from pathlib import Path

import cocotb
import numpy as np
import pytest
from cocotb.triggers import FallingEdge, ReadOnly

from efgcn_tb.clock import TB
from efgcn_tb.scoreboard import Scoreboard
from efgcn_tb.directed import DIRECTED, beats_stimulus
from efgcn_tb.pauses import PAUSE_RUN, pauses
from efgcn_tb.token_stimulus import golden_stimulus, random_events, random_slots, token_list
from efgcn_tb.tokens import (Gap, TOK_CLOSE, TOK_EVENT, TOK_RESET, Token, TokenDriver, TokenMonitor,
                             stream_cycles)
from efgcn_tb.variants import DEFAULT, VARIANTS, generated_sources, make_params, variant

from efgcn.config import N_SLOTS
from efgcn.golden import layers, packing
from efgcn.golden.graph import EdgeSlots

ROOT = Path(__file__).resolve().parents[2]
RTL = ROOT / "rtl" / "sv"

DEFAULT_SUITE = ["tiny-32-wide", "tiny-64-6bit-sat", "tiny-32-u30", "tiny-32-ii8",
                 "tiny-32-ii4"]
EXTRA_SUITE = ["tiny-32", "tiny-32-u3", "tiny-32-u1", "tiny-32-sat", "tiny-64-6bit",
               "s-128-100ms-6bit"]


# ---- TB ----------------------------------------------------------------------------------
class ConvTB(TB):
    def __init__(self, dut):
        super().__init__(dut)
        self.name = os.environ.get("EFGCN_CONFIG", DEFAULT)
        self.cfg, recipe, hdl = variant(self.name)
        self.qp = make_params(self.cfg, recipe)
        self.lp = self.qp.layers[0]
        self.bits, self.dim = self.cfg.bits[0], self.cfg.dim(1)
        self.n_units = self.param("N_UNITS")
        if "N_UNITS" in hdl:
            assert self.n_units == hdl["N_UNITS"], f"N_UNITS = {self.n_units}"
        self.steps = -(-(N_SLOTS + 1) // self.n_units)
        self.depth = self.param("OUT_DEPTH")
        self.rng = random.Random(cocotb.RANDOM_SEED)
        self.nrng = np.random.default_rng(cocotb.RANDOM_SEED)
        self.sb = Scoreboard(f"u_async_conv[{self.name}]", self.log)
        self.log.info("%s: %s, %d units x %d steps, %d-bit, dim %d", self.name, recipe,
                      self.n_units, self.steps, self.bits, self.dim)
        self.src = self.sink = "none"
        self.held = PAUSE_RUN             # the longest stall of the sink a test makes
        # the input waits for a unit, a unit for the output FIFO, which drains at the sink
        self.watch("s_tok", "s_tok_valid_i", "s_tok_ready_o",
                   lambda: 4 * (self.held + self.steps + 8))

    def start(self, src: str = "none", sink: str = "none") -> None:
        self.src, self.sink = src, sink
        self.drv = TokenDriver(self.dut, self.clk, pause=pauses(src, self.rng))
        self.mon = TokenMonitor(self.dut, self.clk, self.sb.got, pause=pauses(sink, self.rng),
                                reset=self.rst)

    def expected(self, toks: list[Token], p: np.ndarray, slots: EdgeSlots) -> list[Token]:
        """Output tokens: the same fields, EVENT features from the golden conv1."""
        ev = np.zeros(len(p), dtype=[("p", "u1")])
        ev["p"] = p
        feats = layers.conv1(self.lp, self.qp.pol_code, ev, slots) if len(p) else \
            np.zeros((0, self.dim), np.int64)
        out, i = [], 0
        for t in toks:
            if t.kind == TOK_EVENT:
                out.append(t._replace(feat=packing.feat_word(feats[i], self.bits)))
                i += 1
            else:
                out.append(t._replace(feat=0))
        return out

    def run_tokens(self, toks: list, p: np.ndarray, slots: EdgeSlots, extra: int = 0) -> None:
        """Queue tokens (Gap items allowed) and their expected outputs; arm the deadline
        (extra: cycles the test adds, e.g. a long stall)."""
        self.bound(stream_cycles(toks, self.steps, self.src, self.sink) + self.steps + 46
                   + extra, f"{len(toks)} stream items")
        real = [t for t in toks if isinstance(t, Token)]
        for e in self.expected(real, p, slots):
            self.sb.expect(e)
        self.drv.send(toks)

    async def finish(self, limit: int = 200_000) -> None:
        await self.drv.wait_done(limit)
        for _ in range(limit):
            if not self.sb.expected:
                break
            await FallingEdge(self.clk)
        for _ in range(40):  # nothing more comes out
            await FallingEdge(self.clk)
        self.sb.finish()


def random_tokens(tb: ConvTB, n: int, p_conn: float = 0.5, p_other: float = 0.1):
    """n EVENT tokens with unconstrained slots, CLOSE/RESET tokens mixed in."""
    cfg = tb.cfg
    slots = random_slots(tb.nrng, n, p_conn)
    words = packing.slot_words(slots.connected, slots.dt, slots.pol)
    p = tb.nrng.integers(0, 2, size=n)
    toks = []
    for i in range(n):
        while tb.rng.random() < p_other:
            toks.append(Token(tb.rng.choice([TOK_CLOSE, TOK_RESET])))
        toks.append(Token(TOK_EVENT, tb.rng.randrange(cfg.beta), tb.rng.randrange(cfg.beta),
                          tb.rng.randrange(1 << cfg.tick_bits), int(p[i]), words[i]))
    return toks, p, slots


# ---- tests -------------------------------------------------------------------------------
@cocotb.test
@cocotb.parametrize((("src", "sink"), [("none", "none"), ("random", "random"),
                                       ("burst", "burst"), ("none", "heavy"), ("rare", "cycle")]))
async def conv_random_slots(dut, src: str, sink: str):
    """Random slot records (any slot, dt, polarity) and CLOSE/RESET tokens, stalls both sides."""
    tb = ConvTB(dut)
    await tb.reset()
    tb.start(src, sink)
    toks, p, slots = random_tokens(tb, 160)
    tb.run_tokens(toks, p, slots)
    await tb.finish()


@cocotb.test
@cocotb.parametrize(sink=["none", "random"])
async def conv_golden_stream(dut, sink: str):
    """A golden token stream (normalise + edge generation) with hot spots, RESETs and idle
    stretches: real neighbourhoods, CLOSE runs for empty channels, RESET mid-stream."""
    tb = ConvTB(dut)
    await tb.reset()
    tb.start("random", sink)
    ev = random_events(tb.cfg, tb.nrng, 500, hot=6, resets=3, gaps=3)
    st = golden_stimulus(tb.cfg, ev)
    toks = token_list(tb.cfg, st.tokens, st.slots)
    n_conn = int(st.slots.connected.sum())
    tb.log.info("%d tokens, %d events, %d connected slots", len(toks), len(st.events), n_conn)
    assert n_conn > 0
    tb.run_tokens(toks, st.events["p"], st.slots)
    await tb.finish()


@cocotb.test
@cocotb.parametrize(stream=list(DIRECTED))
async def conv_directed_stream(dut, stream: str):
    """The shared directed streams (efgcn_tb.directed.DIRECTED: borders and corners, repeated
    pixel, dt 0..5 and beyond, max-rate burst, idle gaps, ADVANCE-only, RESET mid-stream,
    timestamp and tick wrap) through the golden input stage and edge generation, then conv1."""
    tb = ConvTB(dut)
    await tb.reset()
    tb.start("none" if stream == "max_rate" else "random", "random")
    st = beats_stimulus(tb.cfg, DIRECTED[stream](tb.cfg, tb.rng))
    toks = token_list(tb.cfg, st.tokens, st.slots)
    tb.log.info("%s: %d tokens, %d events, %d connected slots", stream, len(toks),
                len(st.events), int(st.slots.connected.sum()))
    tb.run_tokens(toks, st.events["p"], st.slots)
    await tb.finish()


@cocotb.test
async def conv_directed_tables(dut):
    """Every message on its own: each slot alone with each dt and polarity (the golden
    conv1_tables entries), the self loop alone (p = 0, 1), all slots at once per (dt, pol),
    and corner/border coordinates and the largest tick passing through unchanged."""
    tb = ConvTB(dut)
    await tb.reset()
    tb.start("none", "random")
    cfg = tb.cfg
    rows_c, rows_dt, rows_pol, p = [], [], [], []

    def add(conn, dt, pol, pp):
        rows_c.append(conn), rows_dt.append(dt), rows_pol.append(pol), p.append(pp)

    z = [0] * N_SLOTS
    for s in range(N_SLOTS):
        for dt in range(4):
            for pol in range(2):
                c = list(z)
                c[s] = 1
                add(c, [dt * v for v in c], [pol * v for v in c], (s + dt + pol) & 1)
    for pp in (0, 1):
        add(z, z, z, pp)
    for dt in range(4):
        for pol in range(2):
            add([1] * N_SLOTS, [dt] * N_SLOTS, [pol] * N_SLOTS, dt & 1)
    slots = EdgeSlots(np.array(rows_c, bool), np.array(rows_dt, np.uint8),
                      np.array(rows_pol, np.uint8))
    words = packing.slot_words(slots.connected, slots.dt, slots.pol)
    edge = [0, cfg.beta - 1]
    toks = []
    for i in range(len(p)):
        x, y = edge[i & 1], edge[(i >> 1) & 1]
        if i % 7 == 3:
            x = tb.rng.randrange(cfg.beta)
        toks.append(Token(TOK_EVENT, x, y, (1 << cfg.tick_bits) - 1 - (i % 5), p[i], words[i]))
    tb.run_tokens(toks, np.array(p), slots)
    await tb.finish()


async def _max_rate(tb: ConvTB, n: int) -> dict:
    """n events back to back, no stalls: cycles per event (steady state) and the latency."""
    tb.start("none", "none")
    toks, p, slots = random_tokens(tb, n, p_other=0.0)
    tb.run_tokens(toks, p, slots)
    await tb.finish()
    acc, taken = tb.drv.accepted, tb.mon.taken
    gaps = np.diff(acc[n // 4:])
    lat = [b - a for a, b in zip(acc, taken)]
    return {"variant": tb.name, "n_units": tb.n_units, "steps": tb.steps, "ii": tb.cfg.ii,
            "events": n, "cycles_per_event": float(np.mean(gaps)),
            "cycles_per_event_max": int(np.max(gaps)), "latency_cycles": int(lat[0]),
            "latency_cycles_max": int(max(lat)),
            "events_per_s_at_200MHz": 200e6 / float(np.mean(gaps))}


@cocotb.test
async def conv_max_rate(dut):
    """Sustained rate = one EVENT per STEPS cycles with an always-ready sink (two units: one
    per 15 = II), and the documented latency STEPS + C + 7 from input to output handshake
    (C = the cycles R = ceil(DIM1 / STEPS) requantisers take for DIM1 neurons)."""
    tb = ConvTB(dut)
    lanes = -(-tb.dim // tb.steps)
    slices = -(-tb.dim // lanes)
    await tb.reset()
    r = await _max_rate(tb, 64)
    tb.log.info("max rate: %s", r)
    assert r["cycles_per_event"] == tb.steps and r["cycles_per_event_max"] == tb.steps, r
    assert r["latency_cycles"] == tb.steps + slices + 7, r
    if tb.steps <= tb.cfg.ii:
        assert r["cycles_per_event"] <= tb.cfg.ii
    if "N_UNITS" not in VARIANTS.get(tb.name, ("", "", {}))[2]:
        # the default N_UNITS = ceil(30 / II) keeps up with the configured cadence
        assert tb.n_units == -(-(N_SLOTS + 1) // tb.cfg.ii) and tb.steps <= tb.cfg.ii, r


@cocotb.test
async def conv_bench(dut):
    """Benchmark: max-rate numbers, written as JSON to $EFGCN_BENCH_OUT if set."""
    tb = ConvTB(dut)
    await tb.reset()
    r = await _max_rate(tb, 200)
    tb.log.info("bench: %s", r)
    out = os.environ.get("EFGCN_BENCH_OUT")
    if out:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(json.dumps(r, indent=2) + "\n")


@cocotb.test
async def conv_backpressure_and_idle(dut):
    """Sink stalled for a long time: the input stops after OUT_DEPTH tokens (nothing is lost
    or overwritten); then idle gaps, a burst of CLOSE/RESET tokens and events again."""
    tb = ConvTB(dut)
    await tb.reset()
    stall = itertools.chain(itertools.repeat(True, 400), itertools.repeat(False))
    tb.held = 400
    tb.drv = TokenDriver(tb.dut, tb.clk)
    tb.mon = TokenMonitor(tb.dut, tb.clk, tb.sb.got, pause=stall)
    toks, p, slots = random_tokens(tb, 40, p_other=0.0)
    items = toks[:20] + [Gap(37)] + [Token(TOK_CLOSE)] * 12 + [Token(TOK_RESET)] * 3 + \
        [Gap(5)] + toks[20:30] + [Gap(100)] + toks[30:]
    tb.run_tokens(items, p, slots, extra=400 + 300)
    for _ in range(300):
        await FallingEdge(tb.clk)
    assert len(tb.drv.accepted) == tb.depth, \
        f"{len(tb.drv.accepted)} tokens accepted into a stalled {tb.depth}-deep output"
    assert not tb.mon.taken
    await tb.finish()


@cocotb.test
async def conv_reset_in_flight(dut):
    """rst_i while tokens are inside: afterwards nothing stale comes out, new tokens are right."""
    tb = ConvTB(dut)
    await tb.reset()
    tb.start("none", "none")
    toks, p, slots = random_tokens(tb, 6, p_other=0.0)
    tb.bound(stream_cycles(toks, tb.steps) + 2 * tb.steps + 8, "tokens before the reset")
    tb.drv.send(toks)
    for _ in range(2 * tb.steps + 3):
        await FallingEdge(tb.clk)
    tb.drv.abort()
    await tb.reset(3)
    await ReadOnly()
    assert int(dut.m_tok_valid_o.value) == 0
    tb.sb.discard_pending()
    n_before = len(tb.mon.taken)
    toks, p, slots = random_tokens(tb, 30)
    tb.run_tokens(toks, p, slots)
    await tb.finish()
    tb.log.info("%d tokens came out before the reset", n_before)


# ---- build/run conventions (efgcn_tb.cli and pytest) --------------------------------------
RTL_FILES = ["efgcn_fifo.sv", "efgcn_requant.sv", "u_ac_unit.sv", "u_async_conv.sv"]


def sim_args(config: str | None = None) -> dict:
    """efgcn_tb.runner.run() arguments for a variant name (VARIANTS) or any preset."""
    name = config or DEFAULT
    cfg, recipe, hdl = variant(name)
    return {"sources": generated_sources(name, cfg, recipe) + [RTL / f for f in RTL_FILES],
            "parameters": hdl, "config": name}


SIMS = ["verilator", pytest.param("icarus", marks=pytest.mark.icarus)]
# Icarus is ~10x slower here: the default suite runs it on one variant and on these tests
# (COCOTB_TEST_FILTER regex); `make sim SIM=icarus` and the slow suite run everything.
ICARUS_VARIANT = "tiny-64-6bit-sat"
ICARUS_TESTS = r"\.(conv_random_slots/.*|conv_golden_stream/sink=random|conv_directed_tables" \
               r"|conv_directed_stream/stream=(reset_mid|ts_wrap)|conv_max_rate" \
               r"|conv_backpressure_and_idle|conv_reset_in_flight)$"


# The Icarus run (80 s) is behind EFGCN_LONG / -m slow, like u_sync_conv's: the default suite
# runs every test on Verilator and u_async_conv 4-state inside the core (Icarus top tests).
@pytest.mark.parametrize("sim,config", [("verilator", c) for c in DEFAULT_SUITE] + [
    pytest.param("icarus", ICARUS_VARIANT, marks=[pytest.mark.icarus, pytest.mark.slow])])
def test_u_async_conv(sim, config):
    from efgcn_tb.runner import run
    env = {"COCOTB_TEST_FILTER": ICARUS_TESTS} if sim == "icarus" else None
    run("u_async_conv", test_module="test_u_async_conv", sim=sim, extra_env=env,
        **sim_args(config))


@pytest.mark.slow
@pytest.mark.icarus
@pytest.mark.parametrize("config", [c for c in DEFAULT_SUITE if c != ICARUS_VARIANT])
def test_u_async_conv_icarus_all(config):
    from efgcn_tb.runner import run
    run("u_async_conv", test_module="test_u_async_conv", sim="icarus", **sim_args(config))


@pytest.mark.slow
@pytest.mark.parametrize("config", EXTRA_SUITE)
@pytest.mark.parametrize("sim", SIMS)
def test_u_async_conv_extra(sim, config):
    from efgcn_tb.runner import run
    run("u_async_conv", test_module="test_u_async_conv", sim=sim, **sim_args(config))


@pytest.mark.icarus
def test_u_async_conv_stuck_input():
    """s_tok_ready_o held at 0: the watchdog names the input handshake within seconds."""
    from efgcn_tb.runner import SIM_BUILD, run
    from efgcn_tb.watchdog import expect_stall
    expect_stall(run, "s_tok", "s_tok_ready_o", wall_s=15, module="u_async_conv",
                 test_module="test_u_async_conv", sim="icarus", testcase="conv_directed_tables",
                 build_dir=SIM_BUILD / "u_async_conv" / "icarus" / "stuck",
                 **sim_args("tiny-32-wide"))
