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
The real efgcn_top behind the wrapper is the subject of the top-level tests (issue 6) and
of the Vivado flow (module reference, tests/test_vivado_flow.py).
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
    axil, src = await start(dut)
    await release(dut)
    assert int(await axil.read_dword(4 * 0)) == ID
    above = await axil.read(0x100, 4)                       # no alias of word 0 in 4 KiB
    assert above.resp == 2 and int.from_bytes(above.data, "little") == 0, above
    assert int(await axil.read_dword(4 * REG_EVENTS_IN)) == 0
    src.set_pause_generator(itertools.cycle([0, 0, 1, 0, 1, 1]))
    n = 37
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


# ----------------------------------------------------------------------------------------------

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


def sim_args(config: str | None = None) -> dict:
    from efgcn_tb.runner import config_sources
    return {"sources": [*config_sources("tiny-32"), ROOT / "rtl" / "sv" / "efgcn_axil_regs.sv",
                        ROOT / "vivado" / "stubs" / "efgcn_top_stub.sv",
                        ROOT / "rtl" / "wrap" / "efgcn_ip_wrap.v"],
            "toplevel": "efgcn_ip_wrap", "parameters": {}, "config": None}


@pytest.mark.parametrize("sim", ["verilator", pytest.param("icarus", marks=pytest.mark.icarus)])
def test_efgcn_ip_wrap(sim):
    from efgcn_tb.runner import run
    run("efgcn_ip_wrap", test_module="test_efgcn_ip_wrap", sim=sim, **sim_args())
