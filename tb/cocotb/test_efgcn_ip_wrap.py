"""cocotb tests for rtl/wrap/efgcn_ip_wrap.v, the Verilog-2001 Vivado wrapper.

The DUT is the wrapper over efgcn_axil_regs and the efgcn_top PORT STUB
(vivado/stubs/efgcn_top_stub.sv: ID at word 0, EVENTS_IN at word 2 counting accepted
s_axis beats, no output). So this checks the wrapper's own logic and wiring, not the
accelerator:

* reset: the core's reset is high from time 0 (before any aresetn is seen), follows
  aresetn low, and is released exactly two aclk edges after aresetn rises;
* AXI-Lite reaches the register port (ID read); an address above the 64-word map in the
  4 KiB window answers SLVERR with 0 (no aliasing; efgcn_axil_regs decodes the real map of
  efgcn.regmap, so the generated efgcn_cfg_pkg is compiled first);
* s_axis reaches the core (EVENTS_IN counts the beats, with source pauses);
* m_axis_tkeep is all ones, and nothing is sent while the core sends nothing;
* an aresetn pulse clears the core (EVENTS_IN back to 0).

`core_stream` runs on a second build: the wrapper over the REAL efgcn_top (tiny-32, random
parameters of seed 1), driven only through its ports by AXI bus models (cocotbext-axi):
AXI-Lite master on s_axil, AXI-Stream source on s_axis, sink with back-pressure on m_axis.
Every output grid (one TLAST frame) is compared beat for beat with the golden model, and the
status counters are read over AXI-Lite (CTRL snapshot, LO/HI) and compared with golden.
"""
from __future__ import annotations

import itertools
from pathlib import Path

import cocotb
import pytest
from cocotb.clock import Clock
from cocotb.triggers import ClockCycles, FallingEdge, ReadOnly, RisingEdge, Timer


ID = 0xEFC0_0001
REG_EVENTS_IN = 0x02


async def start(dut, aresetn: int = 0):
    from cocotbext.axi import AxiLiteBus, AxiLiteMaster, AxiStreamBus, AxiStreamSource
    dut.aresetn.value = aresetn
    dut.s_axis_tvalid.value = 0
    dut.m_axis_tready.value = 1
    Clock(dut.aclk, 5, unit="ns").start()
    axil = AxiLiteMaster(AxiLiteBus.from_prefix(dut, "s_axil"), dut.aclk, dut.aresetn,
                         reset_active_level=False)
    src = AxiStreamSource(AxiStreamBus.from_prefix(dut, "s_axis"), dut.aclk, dut.aresetn,
                          reset_active_level=False, byte_size=64)
    return axil, src


def guard(dut, expected: int, what: str, input_wait: int = 16):
    """The test's watchdog (no TB class here): a deadline of `expected` cycles x margin, and
    the s_axis input and AXI-Lite requests watched (input_wait: cycles the core may hold
    tready low)."""
    from efgcn_tb.clock import CLK_PERIOD_NS
    from efgcn_tb.watchdog import Watchdog, apply_stuck
    apply_stuck(dut)                        # EFGCN_TB_STUCK: a port held at 0 on purpose
    wd = Watchdog(dut.aclk, CLK_PERIOD_NS, dut._log)
    wd.watch("s_axis", dut.s_axis_tvalid, dut.s_axis_tready, 4 * input_wait)
    for ch in ("aw", "ar"):
        wd.watch(f"s_axil_{ch}", getattr(dut, f"s_axil_{ch}valid"),
                 getattr(dut, f"s_axil_{ch}ready"), 4 * 16)
    wd.bound(expected, what)
    return wd


async def release(dut, cycles: int = 4):
    await ClockCycles(dut.aclk, cycles)
    await FallingEdge(dut.aclk)
    dut.aresetn.value = 1
    # two synchroniser stages: the core leaves reset after the second rising edge
    for k in range(2):
        await RisingEdge(dut.aclk)
        await ReadOnly()
        assert int(dut.rst.value) == (1 if k == 0 else 0), f"edge {k + 1} after aresetn"
    await FallingEdge(dut.aclk)


@cocotb.test()
async def reset_synchroniser(dut):
    """The core is in reset from configuration (aresetn high from time 0 here) until the
    synchroniser has clocked twice; aresetn low reaches it after two edges, and its release
    after two more."""
    dut.aresetn.value = 1
    dut.s_axis_tvalid.value = 0
    dut.m_axis_tready.value = 1
    guard(dut, 16, "reset sequence")
    await Timer(1, unit="ns")
    await ReadOnly()
    assert int(dut.rst.value) == 1, "core not in reset before the synchroniser clocked"
    await Timer(1, unit="ns")
    Clock(dut.aclk, 5, unit="ns").start()
    edges = 0
    while True:
        await RisingEdge(dut.aclk)
        await ReadOnly()
        edges += 1
        if int(dut.rst.value) == 0:
            break
        assert edges < 3, "core still in reset 3 edges after configuration"
    await FallingEdge(dut.aclk)
    dut.aresetn.value = 0
    for k in range(2):
        await RisingEdge(dut.aclk)
        await ReadOnly()
        assert int(dut.rst.value) == (0 if k == 0 else 1), f"edge {k + 1} after aresetn fell"
    await release(dut)


@cocotb.test()
async def registers_and_stream(dut):
    n = 37
    guard(dut, 2 * n + 8 * 20 + 32, f"{n} beats at 1/2 rate, 8 AXI-Lite accesses, 2 resets")
    axil, src = await start(dut)
    await release(dut)
    assert int(await axil.read_dword(4 * 0)) == ID
    above = await axil.read(0x100, 4)                       # no alias of word 0 in 4 KiB
    assert above.resp == 2 and int.from_bytes(above.data, "little") == 0, above
    assert int(await axil.read_dword(4 * REG_EVENTS_IN)) == 0
    src.set_pause_generator(itertools.cycle([0, 0, 1, 0, 1, 1]))
    for i in range(n):
        await src.send([(0x0123_4567_89AB_0000 + i) & (2**64 - 1)])
    await src.wait()
    await ClockCycles(dut.aclk, 4)
    assert int(await axil.read_dword(4 * REG_EVENTS_IN)) == n
    assert int(dut.m_axis_tkeep.value) == 0xFF
    assert int(dut.m_axis_tvalid.value) == 0
    # an aresetn pulse clears the core behind the wrapper
    await FallingEdge(dut.aclk)
    dut.aresetn.value = 0
    await release(dut)
    assert int(await axil.read_dword(4 * REG_EVENTS_IN)) == 0


def core_stimulus(cfg) -> "np.ndarray":
    """Two segments: DVS-like events over 1.5 windows, ADVANCE past their last period, RESET,
    a shorter second burst, ADVANCE (every period closes; the RESET flushes one)."""
    from efgcn import events as E
    from efgcn.bench import synthetic_events
    from efgcn.golden import packing
    tw = cfg.time_window_us
    ev = synthetic_events(cfg, 300, seed=11, rate_hz=300 / (1.5 * tw * 1e-6))
    ev2 = synthetic_events(cfg, 80, seed=12, rate_hz=80 / (0.5 * tw * 1e-6))
    ev = E.concat(ev, E.advance(int(ev["t"][-1]) + tw), E.reset(), ev2,
                  E.advance(int(ev2["t"][-1]) + tw))
    return packing.events_to_beats(ev, cfg.sensor_w, cfg.sensor_h)


@cocotb.test()
async def core_stream(dut):
    """The wrapper over the real core: ID/CONFIG over AXI-Lite, a two-segment stream in, every
    grid out beat for beat equal to golden, counters equal to golden, SLVERR on a read-only
    write."""
    import os

    import numpy as np
    from cocotb.triggers import with_timeout
    from cocotbext.axi import AxiStreamBus, AxiStreamSink
    from efgcn_tb.channels import golden_params

    from efgcn import regmap
    from efgcn.golden import pipeline
    from efgcn.sim.native import golden_counters
    cfg, qp = golden_params(os.environ["EFGCN_CONFIG"], int(os.environ["EFGCN_PARAMS_SEED"]))
    beats = core_stimulus(cfg)
    run = pipeline.run(cfg, qp, beats=beats)
    want = run.output_beats()
    assert len(want) >= 4, "the stimulus must produce grids"
    from efgcn_tb.top_driver import cycle_budget, max_sweep
    guard(dut, 3 * cycle_budget(cfg, beats) // 2 + 64 * 20,   # 1/3 input pauses, counters
          f"{len(beats)} beats, {len(want)} grids", input_wait=8 * max_sweep(cfg))

    axil, src = await start(dut)
    sink = AxiStreamSink(AxiStreamBus.from_prefix(dut, "m_axis"), dut.aclk, dut.aresetn,
                         reset_active_level=False)
    sink.set_pause_generator(itertools.cycle([0, 0, 0, 1, 1]))   # S2MM back-pressure
    await release(dut)
    assert int(await axil.read_dword(4 * regmap.word("ID"))) == regmap.CORE_ID
    ro = await axil.write(4 * regmap.word("ID"), b"\x00" * 4)   # read-only: SLVERR
    assert ro.resp == 2, ro

    src.set_pause_generator(itertools.cycle([0, 0, 1]))
    for b in beats:
        await src.send([int(b)])
    got = []
    for k in range(len(want)):
        frame = await with_timeout(sink.recv(), 2, "ms")
        got.append(np.frombuffer(bytes(frame.tdata), dtype="<u8"))
        assert got[-1].shape == want[k].shape and np.array_equal(got[-1], want[k]), \
            f"grid {k}: {len(got[-1])} beats, first difference at " \
            f"{int(np.argmax(got[-1] != want[k])) if got[-1].shape == want[k].shape else '-'}"
    await src.wait()
    await ClockCycles(dut.aclk, 200)
    assert sink.empty() and int(dut.m_axis_tvalid.value) == 0, "output beyond the golden grids"

    await axil.write_dword(4 * regmap.word("CTRL"), 1 << regmap.CTRL_SNAPSHOT)
    have = {}
    for name in golden_counters(run):
        lo = int(await axil.read_dword(4 * regmap.word(f"{name}_LO")))
        hi = int(await axil.read_dword(4 * regmap.word(f"{name}_HI")))
        have[name] = hi << 32 | lo
    assert have == golden_counters(run), (have, golden_counters(run))


# ----------------------------------------------------------------------------------------------

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


def sim_args(config: str | None = None) -> dict:
    from efgcn_tb.runner import config_sources
    return {"sources": [*config_sources("tiny-32"), ROOT / "rtl" / "sv" / "efgcn_axil_regs.sv",
                        ROOT / "vivado" / "stubs" / "efgcn_top_stub.sv",
                        ROOT / "rtl" / "wrap" / "efgcn_ip_wrap.v"],
            "toplevel": "efgcn_ip_wrap", "parameters": {}, "config": None}


STUB_TESTS = "reset_synchroniser,registers_and_stream"


@pytest.mark.parametrize("sim", ["verilator", pytest.param("icarus", marks=pytest.mark.icarus)])
def test_efgcn_ip_wrap(sim):
    from efgcn_tb.runner import run
    run("efgcn_ip_wrap", test_module="test_efgcn_ip_wrap", sim=sim, testcase=STUB_TESTS,
        **sim_args())


def core_args(config: str = "tiny-32", seed: int = 1) -> dict:
    """The wrapper over the real efgcn_top: generated packages of random_params(cfg, seed),
    efgcn_top's closure, efgcn_axil_regs, the wrapper; the weight files in the build dir
    (efgcn_top reads conv<l>_w.mem by name from the working directory)."""
    import shutil

    from efgcn_tb.channels import gen_dir, gen_sources
    from efgcn_tb.runner import SIM_BUILD

    from efgcn.hw import rtl_files
    bdir = SIM_BUILD / "efgcn_ip_wrap" / "verilator" / f"core-{config}.seed{seed}"
    bdir.mkdir(parents=True, exist_ok=True)
    srcs = rtl_files.file_list("efgcn_top", gen_sources(config, seed)[:2])
    for i in range(2, 6):
        shutil.copyfile(gen_dir(config, seed) / f"conv{i}_w.mem", bdir / f"conv{i}_w.mem")
    return {"sources": [*srcs, ROOT / "rtl" / "sv" / "efgcn_axil_regs.sv",
                        ROOT / "rtl" / "wrap" / "efgcn_ip_wrap.v"],
            "toplevel": "efgcn_ip_wrap", "config": config, "build_dir": bdir,
            "extra_env": {"EFGCN_PARAMS_SEED": str(seed)}}


def test_efgcn_ip_wrap_core():
    """The Verilog-2001 wrapper with the real core behind it (Verilator, tiny-32)."""
    from efgcn_tb.runner import run
    run("efgcn_ip_wrap", test_module="test_efgcn_ip_wrap", sim="verilator",
        testcase="core_stream", **core_args())


@pytest.mark.icarus
def test_efgcn_ip_wrap_stuck_input():
    """The wrapper's s_axis_tready held at 0: the watchdog names the input handshake."""
    from efgcn_tb.runner import SIM_BUILD, run
    from efgcn_tb.watchdog import expect_stall
    expect_stall(run, "s_axis", "s_axis_tready", wall_s=10, module="efgcn_ip_wrap",
                 test_module="test_efgcn_ip_wrap", sim="icarus", testcase="registers_and_stream",
                 build_dir=SIM_BUILD / "efgcn_ip_wrap" / "icarus" / "stuck", **sim_args())
