"""Debugging aids for efgcn_top, as cocotb tests skipped unless asked for: `debug_trace`
(EFGCN_TOP_DEBUG=cycles) and `debug_peek` (EFGCN_TOP_PEEK=name,...). Run through
efgcn_tb.top_build.run_top(config, "icarus", ["debug_trace"], test_module="efgcn_tb.top_debug",
env={"EFGCN_TOP_DEBUG": "20000"})."""
from __future__ import annotations

import os

import cocotb
import numpy as np
from cocotb.triggers import ReadOnly, RisingEdge

from efgcn_tb.top_driver import TopTB, sig
from efgcn_tb.top_stimulus import random_stream, reset_beat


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
            trace.append((tb.now(), strobe, *(str(sig(dut, f).value) for f in fields)))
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
    await RisingEdge(dut.g_stage[2].u_stage.g_conv.u_conv.busy_o)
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
