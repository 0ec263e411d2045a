"""cocotb tests for rtl/sv/u_sync_conv.sv behind its input feature_mem, against the golden model.

One simulation holds several independent instances (config, layer, m) side by side (a
harness generated per instance set: every m in {1, 2, 4, 8, 16} dividing dim, every layer,
8- and 6-bit, in one Verilator build). Per instance, every output record (address,
adjacency, features) and every output close (first flag) goes through its own in-order
scoreboard; channel sequences: random, empty, full (every vertex, every adjacency bit),
border ring, sparse, segment starts (first: no predecessor), channels from a golden pipeline
run, output back-pressure, close back-pressure, and early closes (overrun flag and counter,
results still exact). Sweep cost: busy_o lasts exactly 9*DIM/M*G^2 + PIPE_OVERHEAD cycles.
Record stalls come in bursts longer than the gap between records (a pipeline that does not
freeze would lose one). Default suite: all tests on Verilator ("all" set), the mixed and
overrun tests on Icarus ("small"); the other Icarus tests are slow. conv_bench runs only for
scripts/bench_sync_half.py. The pytest entry and sim_args() are at the bottom.
"""
from __future__ import annotations

import json
import os
import random
import sys
from pathlib import Path

import cocotb
import numpy as np
import pytest
from cocotb.triggers import FallingEdge, RisingEdge, Timer, gather
from cocotb.utils import get_sim_time

sys.path.insert(0, str(Path(__file__).resolve().parent))  # pytest importlib mode: find efgcn_tb
from efgcn_tb.channels import (GEN_ROOT, FmLoader, ProducerPort, channel_words,  # noqa: E402
                               gen_dir, gen_sources, golden_params, is_first, make_config,
                               params_seed, random_channel, records, sink, wait_value)
from efgcn_tb.clock import CLK_PERIOD_NS, TB  # noqa: E402
from efgcn_tb.scoreboard import Scoreboard  # noqa: E402

PIPE_OVERHEAD = 9    # busy cycles per channel beyond 9*DIM/M*G^2: drain 7, done 1, close 1


class Conv:
    """One instance of the harness: its golden layer, loader, sinks and scoreboard."""

    def __init__(self, tb: "ConvTB", idx: int, config: str, layer: int, m: int, seed: int):
        self.tb, self.i, self.config, self.layer, self.m = tb, idx, config, layer, m
        dut = tb.dut
        self.sig = lambda n: getattr(dut, f"{n}_{idx}")
        self.cfg, self.qp = golden_params(config, seed)
        self.lp = self.qp.layers[layer - 1]
        self.zp_in = self.qp.zp_in(layer)
        self.g = self.cfg.size(layer)
        self.in_dim, self.dim = self.cfg.in_dim(layer), self.cfg.dim(layer)
        self.bits_in, self.bits = self.cfg.bits[layer - 2], self.cfg.bits[layer - 1]
        self.sweep = 9 * (self.dim // m) * self.g ** 2
        self.sb = Scoreboard(f"conv{layer}[{config} m{m}]#{idx}", tb.log)
        self.rng = np.random.default_rng(cocotb.RANDOM_SEED + 7919 * idx)
        self.prng = random.Random(cocotb.RANDOM_SEED + idx)
        self.loader = FmLoader(dut, ProducerPort(*(f"{n}_{idx}" for n in (
            "p_addr_i", "p_we_i", "p_wdata_i", "close_valid_i", "close_ready_o",
            "close_first_i"))))
        self.out_stall = self.close_stall = 0.0
        self.out_burst = 0
        self.busy: list[int] = []
        self.sig("out_ready_i").value = 1
        self.sig("oclose_ready_i").value = 1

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
        self.sb.got(("rec", int(s("out_addr_o").value), int(s("out_adj_o").value),
                     int(s("out_feat_o").value)))

    def _close(self):
        self.sb.got(("close", int(self.sig("oclose_first_o").value)))

    async def _busy(self):
        b = self.sig("busy_o")
        while True:
            await RisingEdge(b)
            t0 = get_sim_time("ns")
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

    def expect(self, chans, golden_out=None):
        from efgcn.golden.layers import sync_conv
        for n, ch in enumerate(chans):
            first = is_first(chans, n)
            out = sync_conv(self.lp, self.zp_in, ch, None if first else chans[n - 1])
            if golden_out is not None:        # the pipeline's own result must agree
                assert np.array_equal(out.feat, golden_out[n].feat)
            for rec in records(out, self.bits):
                self.sb.expect(("rec", *rec))
            self.sb.expect(("close", int(first)))

    async def run(self, chans, early: bool = False, golden_out=None):
        """Write each channel (while the conv sweeps the one before) and close it; early:
        close at once (overrun when the conv is still busy), else wait for close_ready."""
        self.expect(chans, golden_out)
        for n, ch in enumerate(chans):
            await self.loader.write(channel_words(ch, self.bits_in))
            await self.loader.close(is_first(chans, n), polite=not early)
        limit = 60 * (self.sweep + PIPE_OVERHEAD) + 2000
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
        self.convs = [Conv(self, i, c, lyr, m, self.seed) for i, (c, lyr, m) in enumerate(insts)]

    async def start(self):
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
    await tb.all([c.run(c.chain(MIXED, seg_every=5)) for c in tb.convs])
    for c in tb.convs:
        want = c.sweep + PIPE_OVERHEAD
        assert c.busy == [want] * len(MIXED), f"#{c.i}: busy {c.busy}, want {want}"
        assert int(c.sig("overrun_cnt_o").value) == 0
    tb.log.info("busy cycles per channel: %s", [(c.layer, c.m, c.busy[0]) for c in tb.convs])


@cocotb.test
async def conv_backpressure(dut):
    """Full and random channels with random stalls on the records (30 %, each up to 40 cycles
    long) and on the close (70 %)."""
    tb = ConvTB(dut)
    for c in tb.convs:
        c.out_stall, c.out_burst, c.close_stall = 0.3, 40, 0.7
    await tb.start()
    await tb.all([c.run(c.chain(["full", "random", "border", "random"])) for c in tb.convs])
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


@cocotb.test(skip="EFGCN_BENCH_OUT" not in os.environ)
async def conv_bench(dut):
    """scripts/bench_sync_half.py: busy cycles of a full and of an empty channel per
    instance (records still checked against golden), written as JSON to EFGCN_BENCH_OUT."""
    tb = ConvTB(dut)
    await tb.start()
    await tb.all([c.run(c.chain(["full", "empty"])) for c in tb.convs])
    rows = [{"config": c.config, "layer": c.layer, "m": c.m, "size": c.g, "dim": c.dim,
             "in_dim": c.in_dim, "busy_cycles": c.busy, "records": c.sb.compared}
            for c in tb.convs]
    Path(os.environ["EFGCN_BENCH_OUT"]).write_text(json.dumps(rows, indent=2) + "\n")


# ----------------------------------------------------------------------------------------------
# Build/run conventions (efgcn_tb.cli and pytest)

ROOT = Path(__file__).resolve().parents[2]
RTL = ROOT / "rtl" / "sv"
RTL_FILES = ["efgcn_ram_dp.sv", "feature_mem.sv", "u_sc_mac.sv", "efgcn_requant.sv",
             "u_sync_conv.sv"]

# (config, layer, m) side by side in one build: every m in {1, 2, 4, 8, 16} that divides a
# dim of 8 or 16, every layer, 8- and 6-bit
SETS = {
    "all": [("tiny-32", 2, 1), ("tiny-32", 3, 2), ("tiny-32", 4, 4), ("tiny-32", 5, 8),
            ("tiny-64", 2, 2), ("tiny-64", 3, 4), ("tiny-64", 4, 16), ("tiny-64", 4, 2),
            ("tiny-64", 5, 8), ("tiny-64", 5, 1),
            ("tiny-32+6bit", 2, 8), ("tiny-32+6bit", 5, 1)],
    "small": [("tiny-32", 2, 2), ("tiny-32", 5, 8), ("tiny-32+6bit", 4, 4)],
}


def instances(spec: str) -> list[tuple[str, int, int]]:
    """A named set, or a configuration name: its four sync layers with its own m."""
    if spec in SETS:
        return SETS[spec]
    cfg = make_config(spec)
    return [(spec, lyr, cfg.m(lyr)) for lyr in (2, 3, 4, 5)]


def _ports(i: int, aw: int, wi: int, fo: int) -> list[str]:
    return [f"input  wire logic [{aw - 1}:0] p_addr_i_{i}", f"input  wire logic p_we_i_{i}",
            f"input  wire logic [{wi - 1}:0] p_wdata_i_{i}",
            f"input  wire logic close_valid_i_{i}", f"output logic close_ready_o_{i}",
            f"input  wire logic close_first_i_{i}", f"output logic out_valid_o_{i}",
            f"input  wire logic out_ready_i_{i}", f"output logic [{aw - 1}:0] out_addr_o_{i}",
            f"output logic [17:0] out_adj_o_{i}", f"output logic [{fo - 1}:0] out_feat_o_{i}",
            f"output logic oclose_valid_o_{i}", f"input  wire logic oclose_ready_i_{i}",
            f"output logic oclose_first_o_{i}", f"output logic busy_o_{i}",
            f"output logic init_o_{i}", f"output logic init_err_o_{i}",
            f"output logic overrun_o_{i}", f"output logic [31:0] overrun_cnt_o_{i}"]


def _instance(i: int, config: str, layer: int, m: int, seed: int) -> str:
    from efgcn.hwgen import _packed, weight_rom_text
    cfg, qp = golden_params(config, seed)
    lp = qp.layers[layer - 1]
    g = cfg.size(layer)
    aw, wi = 2 * (g.bit_length() - 1), 18 + cfg.bits[layer - 2] * cfg.in_dim(layer)
    # the ROM file is packed for one m: write one for the m under test (hwgen's format)
    wfile = (gen_dir(config, seed) / f"conv{layer}_w_m{m}.mem").resolve()
    text = weight_rom_text(lp, m)
    if not wfile.exists() or wfile.read_text() != text:
        wfile.write_text(text)
    return f"""
  // instance {i}: {config} conv{layer}, m = {m}
  logic ch_valid_{i}, ch_first_{i}, ch_done_{i}, c_rd_{i};
  logic [{aw - 1}:0] c_addr_{i};
  logic [{wi - 1}:0] c_cur_{i}, c_prev_{i}, p_rdata_{i};
  feature_mem #(.DEPTH({g * g}), .WIDTH({wi}), .STYLE("block")) u_fm_{i} (
    .clk_i(clk_i), .rst_i(rst_i), .p_addr_i(p_addr_i_{i}), .p_rd_i(1'b0),
    .p_rdata_o(p_rdata_{i}), .p_we_i(p_we_i_{i}), .p_wdata_i(p_wdata_i_{i}),
    .close_valid_i(close_valid_i_{i}), .close_ready_o(close_ready_o_{i}),
    .close_first_i(close_first_i_{i}), .ch_valid_o(ch_valid_{i}), .ch_first_o(ch_first_{i}),
    .ch_done_i(ch_done_{i}), .c_rd_i(c_rd_{i}), .c_addr_i(c_addr_{i}), .c_cur_o(c_cur_{i}),
    .c_prev_o(c_prev_{i}), .init_o(init_o_{i}), .init_err_o(init_err_o_{i}),
    .overrun_o(overrun_o_{i}), .overrun_cnt_o(overrun_cnt_o_{i}));
  u_sync_conv #(.G({g}), .IN_DIM({cfg.in_dim(layer)}), .DIM({cfg.dim(layer)}),
    .BITS_IN({cfg.bits[layer - 2]}), .BITS({cfg.bits[layer - 1]}), .M({m}),
    .ACC_W({cfg.acc_bits(layer)}), .MULT(64'd{lp.mult}), .SHIFT({lp.shift}),
    .ZP_IN({qp.zp_in(layer)}), .ZP({lp.zp_out}), .POS(18'h{_packed(lp.pos_code, 9):05x}),
    .DTC(18'h{_packed(lp.dt_code, 9):05x}), .WFILE("{wfile}")) u_conv_{i} (
    .clk_i(clk_i), .rst_i(rst_i), .in_valid_i(ch_valid_{i}), .in_first_i(ch_first_{i}),
    .in_done_o(ch_done_{i}), .rd_o(c_rd_{i}), .rd_addr_o(c_addr_{i}), .rd_cur_i(c_cur_{i}),
    .rd_prev_i(c_prev_{i}), .out_valid_o(out_valid_o_{i}), .out_ready_i(out_ready_i_{i}),
    .out_addr_o(out_addr_o_{i}), .out_adj_o(out_adj_o_{i}), .out_feat_o(out_feat_o_{i}),
    .close_valid_o(oclose_valid_o_{i}), .close_ready_i(oclose_ready_i_{i}),
    .close_first_o(oclose_first_o_{i}), .busy_o(busy_o_{i}));
  assign unused_{i} = ^p_rdata_{i};
"""


def harness(spec: str, seed: int) -> Path:
    """Write tb_u_sync_conv.sv for an instance set (parameters as literals from each
    instance's configuration and random_params seed) and return its path."""
    insts = instances(spec)
    ports, body = [], []
    for i, (config, layer, m) in enumerate(insts):
        gen_sources(config, seed)                 # weight files (and packages) of the config
        cfg = make_config(config)
        g = cfg.size(layer)
        ports += _ports(i, 2 * (g.bit_length() - 1), 18 + cfg.bits[layer - 2] * cfg.in_dim(layer),
                        cfg.bits[layer - 1] * cfg.dim(layer))
        body.append(f"  logic unused_{i};" + _instance(i, config, layer, m, seed))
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
    allowed: tiny-64+m4, tiny-32+6bit)."""
    return conv_args(config or ("small" if sim == "icarus" else "all"))


# Icarus is ~50x slower on these models: the default suite runs the data and overrun tests
# there (all four on Verilator); the rest on Icarus behind EFGCN_LONG / -m slow.
ICARUS_DEFAULT = "conv_mixed_channels,conv_overrun"


@pytest.mark.parametrize("sim,spec,tests", [
    ("verilator", "all", None),
    pytest.param("icarus", "small", ICARUS_DEFAULT, marks=pytest.mark.icarus),
    pytest.param("icarus", "small", "conv_backpressure,conv_pipeline_channels",
                 marks=[pytest.mark.icarus, pytest.mark.slow]),
])
def test_u_sync_conv(sim, spec, tests):
    from efgcn_tb.runner import run
    run("u_sync_conv", test_module="test_u_sync_conv", sim=sim, testcase=tests,
        **conv_args(spec))
