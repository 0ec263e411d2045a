"""The same stream through efgcn_top under cocotb (Python per beat): the reference path the
native harness is measured against (scripts/bench_native.py). Not the runtime backend.

`run_cocotb(cfg, params, beats)` builds efgcn_top (register port, no AXI-Lite) with
cocotb_tools and Verilator, with the flags the cocotb top tests use for speed
(ports public only), streams the beats into s_axis as fast as tready allows, collects every
m_axis beat (tready high), and returns the bursts, the simulated cycles and the wall time of
the simulation alone. The cocotb test `cocotb_stream` below is defined only inside the
simulator (EFGCN_COCOTB_IN set), so importing this module needs no cocotb.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from efgcn import regmap
from efgcn.sim.build import RTL_SV, SimError, cache_root, hw_sources, setup_verilator

# cocotb_tools builds with --public-flat-rw (every signal VPI-writable), which makes this
# design ~4x slower to simulate (390 k vs 90 k idle cycles/s on tiny-32); a stream that only
# touches top-level ports undoes it. Every cocotb test builds with these (efgcn_tb.runner).
PORTS_ONLY_FLAGS = ("--no-public-flat-rw", "--public-depth", "1", "-O3")
COCOTB_FLAGS = (*PORTS_ONLY_FLAGS, "--assert", "-Wno-fatal")
CLK_NS = 5


@dataclasses.dataclass
class CocotbRun:
    bursts: list[np.ndarray]
    cycles: int
    wall_s: float                    # the simulation (cocotb test) alone
    build_s: float
    registers: dict[str, int]
    cpu_s: float = 0.0               # CPU seconds of the simulator process (start-up included)

    @property
    def cycles_per_s(self) -> float:
        return self.cycles / max(self.wall_s, 1e-9)

    @property
    def cycles_per_cpu_s(self) -> float:
        return self.cycles / max(self.cpu_s, 1e-9)


def run_cocotb(cfg, params, beats, max_cycles: int | None = None) -> CocotbRun:
    from cocotb_tools.check_results import get_results
    from cocotb_tools.runner import get_runner

    from efgcn.sim.native import child_cpu_s, cycle_limit, registers_from_words
    beats = np.asarray(beats, dtype=np.uint64)
    hw = hw_sources(cfg, params)
    setup_verilator()
    key = hashlib.sha256(("\0".join(COCOTB_FLAGS) + hw.folder.name).encode()).hexdigest()[:12]
    bdir = cache_root() / "cocotb" / f"{hw.folder.name}-{key}"
    bdir.mkdir(parents=True, exist_ok=True)
    for w in hw.weights:
        shutil.copyfile(w, bdir / w.name)
    runner = get_runner("verilator")
    t0 = time.time()
    try:
        runner.build(sources=[*hw.packages, *sorted(RTL_SV.rglob("*_pkg.sv")),
                              RTL_SV / "efgcn_top.sv"],
                     hdl_toplevel="efgcn_top", build_dir=bdir, always=False,
                     build_args=[*COCOTB_FLAGS, "-y", str(RTL_SV), "+libext+.sv"],
                     timescale=("1ns", "1ps"))
    except (RuntimeError, SystemExit) as e:
        raise SimError(f"cocotb build of efgcn_top failed: {e} ({bdir})") from None
    build_s = time.time() - t0
    with tempfile.TemporaryDirectory(prefix="efgcn_cocotb_") as tmp:
        inp, out, stats = Path(tmp) / "in.npy", Path(tmp) / "out.npy", Path(tmp) / "stats.json"
        np.save(inp, beats)
        from efgcn.runtime import expected_grids
        env = {"EFGCN_COCOTB_IN": str(inp), "EFGCN_COCOTB_OUT": str(out),
               "EFGCN_COCOTB_STATS": str(stats),
               "EFGCN_COCOTB_GRIDS": str(expected_grids(cfg, beats)),
               "EFGCN_COCOTB_BURST": str(2 * cfg.dim(5)),
               "EFGCN_COCOTB_LIMIT": str(max_cycles or cycle_limit(cfg, beats))}
        results = bdir / "results.xml"
        c0 = child_cpu_s()
        try:
            runner.test(test_module="efgcn.sim.cocotb_path", hdl_toplevel="efgcn_top",
                        build_dir=bdir, test_dir=bdir, results_xml=str(results),
                        extra_env=env, timescale=("1ns", "1ps"))
        except SystemExit:
            pass
        cpu = child_cpu_s() - c0
        n_tests, n_failed = get_results(results)
        if n_tests == 0 or n_failed or not stats.is_file():
            raise SimError(f"cocotb stream of {cfg.name} failed ({results})")
        st = json.loads(stats.read_text())
        arr = np.load(out).astype(np.uint64)
    return CocotbRun(list(arr.reshape(-1, 2 * cfg.dim(5))), int(st["cycles"]), float(st["wall_s"]),
                     build_s, registers_from_words(st["registers"]), cpu)


# ---- inside the simulator --------------------------------------------------------------------
def _define_test():
    import cocotb
    from cocotb.clock import Clock
    from cocotb.triggers import Event, FallingEdge, First, ReadOnly, RisingEdge, Timer
    from cocotb.utils import get_sim_time

    @cocotb.test
    async def cocotb_stream(dut):
        """EFGCN_COCOTB_IN into s_axis, EFGCN_COCOTB_GRIDS bursts into EFGCN_COCOTB_OUT."""
        beats = np.load(os.environ["EFGCN_COCOTB_IN"]).tolist()
        n_grids = int(os.environ["EFGCN_COCOTB_GRIDS"])
        burst = int(os.environ["EFGCN_COCOTB_BURST"])
        limit = int(os.environ["EFGCN_COCOTB_LIMIT"])
        clk = dut.clk_i
        Clock(clk, CLK_NS, unit="ns").start()
        dut.rst_i.value = 1
        dut.s_axis_tvalid.value = 0
        dut.s_axis_tdata.value = 0
        dut.m_axis_tready.value = 1
        for n in ("reg_rd_i", "reg_wr_i", "reg_addr_i", "reg_wdata_i"):
            getattr(dut, n).value = 0
        for _ in range(4):
            await RisingEdge(clk)
        await FallingEdge(clk)
        dut.rst_i.value = 0
        got: list[int] = []
        done = Event()

        async def monitor():
            while True:                       # m_axis_tready stays high: one beat per edge
                if not int(dut.m_axis_tvalid.value):
                    await RisingEdge(dut.m_axis_tvalid)
                await FallingEdge(clk)
                await ReadOnly()
                if int(dut.m_axis_tvalid.value):
                    got.append(int(dut.m_axis_tdata.value))
                    if int(dut.m_axis_tlast.value) and len(got) == n_grids * burst:
                        done.set()

        async def send():
            for w in beats:
                await FallingEdge(clk)
                dut.s_axis_tdata.value = int(w)
                dut.s_axis_tvalid.value = 1
                await ReadOnly()
                while not int(dut.s_axis_tready.value):
                    await RisingEdge(dut.s_axis_tready)
                    await ReadOnly()
                await RisingEdge(clk)
            await FallingEdge(clk)
            dut.s_axis_tvalid.value = 0

        cocotb.start_soon(monitor())
        w0 = time.time()
        t0 = get_sim_time("ns")
        await send()
        if n_grids:
            await First(done.wait(), Timer(limit * CLK_NS, "ns"))
        cycles = int((get_sim_time("ns") - t0) // CLK_NS)
        wall = time.time() - w0
        await FallingEdge(clk)                 # snapshot the counters, then read every word
        dut.reg_addr_i.value = regmap.word("CTRL")
        dut.reg_wdata_i.value = 1 << regmap.CTRL_SNAPSHOT
        dut.reg_wr_i.value = 1
        await FallingEdge(clk)
        dut.reg_wr_i.value = 0
        regs = {}
        for name, a in regmap.WORDS.items():
            dut.reg_addr_i.value = a
            dut.reg_rd_i.value = 1
            await FallingEdge(clk)
            dut.reg_rd_i.value = 0
            await FallingEdge(clk)
            regs[name] = int(dut.reg_rdata_o.value)
        Path(os.environ["EFGCN_COCOTB_STATS"]).write_text(json.dumps(
            {"cycles": cycles, "wall_s": wall, "beats_out": len(got), "registers": regs}))
        np.save(os.environ["EFGCN_COCOTB_OUT"], np.array(got, dtype=np.uint64))
        assert len(got) == n_grids * burst, \
            f"{len(got)} output beats, expected {n_grids} grids of {burst}"

    return cocotb_stream


if os.environ.get("EFGCN_COCOTB_IN"):
    cocotb_stream = _define_test()
