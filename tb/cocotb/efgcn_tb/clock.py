"""The TB base idiom: a 5 ns clock on `clk_i`, a synchronous, active-high reset on `rst_i`,
and a watchdog (efgcn_tb.watchdog): `tb.watch()` a handshake, `tb.bound()` the test."""
from __future__ import annotations

import logging

from cocotb.clock import Clock
from cocotb.triggers import ClockCycles, FallingEdge

from efgcn_tb.watchdog import Watchdog, apply_stuck

CLK_PERIOD_NS = 5  # 200 MHz, the design's target clock


class TB:
    """Subclass per DUT; call `await tb.reset()` before driving anything else."""

    def __init__(self, dut, clk: str = "clk_i", rst: str = "rst_i",
                 period_ns: float = CLK_PERIOD_NS):
        self.dut = dut
        self.clk = getattr(dut, clk)
        self.rst = getattr(dut, rst)
        self.log = logging.getLogger(f"cocotb.tb.{dut._name}")
        self.log.setLevel(logging.INFO)
        self.rst.value = 1  # hold reset from time 0 so no register starts uncontrolled
        self.clock = Clock(self.clk, period_ns, unit="ns")
        self.clock.start()
        self.wd = Watchdog(self.clk, period_ns, self.log, extra=self._scoreboard_progress)
        self.stuck = apply_stuck(dut)       # EFGCN_TB_STUCK: a port held at 0 on purpose

    def watch(self, name: str, valid: str, ready: str, limit) -> None:
        """Fail the test when DUT signal `valid` is high without `ready` for > limit cycles."""
        self.wd.watch(name, getattr(self.dut, valid), getattr(self.dut, ready), limit)

    def bound(self, expected: int, what: str, extend: bool = False) -> int:
        """The test's deadline from its stimulus: expected cycles x MARGIN + SLACK from now
        (extend: never earlier than one already armed)."""
        return self.wd.bound(expected, what, extend)

    def beats(self, name: str, expected: int):
        return self.wd.beats(name, expected)

    def _scoreboard_progress(self):
        from efgcn_tb.scoreboard import Scoreboard
        for sb in vars(self).values():
            if isinstance(sb, Scoreboard) and sb.expected:
                yield (f"{sb.name}: {sb.compared} matched, {len(sb.expected)} expected "
                       f"not received")

    async def reset(self, cycles: int = 4) -> None:
        """Assert rst_i now for `cycles` rising edges; release it on a falling edge.

        Call it where writes are allowed (time 0, after an edge, not after ReadOnly).
        """
        self.rst.value = 1
        await ClockCycles(self.clk, cycles)
        await FallingEdge(self.clk)
        self.rst.value = 0

    async def cycles(self, n: int) -> None:
        await ClockCycles(self.clk, n)

    def param(self, name: str) -> int:
        """An HDL parameter read back from the DUT (always via int(): its VPI type varies)."""
        return int(getattr(self.dut, name).value)
