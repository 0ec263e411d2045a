"""Bounds on every cocotb test: a hang fails in seconds, naming what stalled and when.

* `Watchdog.watch(name, valid, ready, limit)`: fails the test when `valid` stays high with
  `ready` low for more than `limit` clock cycles (event driven: one timer per stall, no
  per-cycle callback), naming the handshake and the cycle the stall began.
* `Watchdog.bound(expected, what)`: the test's deadline, from the stimulus: `expected`
  cycles (what the configuration and the stream should take) x MARGIN + SLACK. When it
  passes, the test fails with every handshake still waiting and every beat count
  (`beats()`, scoreboards) that is short.
* `EFGCN_TB_STUCK=<port>`: forces that DUT port to 0 from time 0, a deliberately stuck
  handshake for the tests that show the watchdog fires (`expect_stall`, pytest side).

`efgcn_tb.clock.TB` owns one (`tb.watch`, `tb.bound`, `tb.beats`), so a test needs a line.
"""
from __future__ import annotations

import os
import re

import cocotb
from cocotb.triggers import First, ReadOnly, Timer, current_gpi_trigger
from cocotb.utils import get_sim_time

MARGIN = 4          # a deadline is this many times the expected cycles ...
SLACK = 2000        # ... plus reset, settling and start-up (cycles; does not scale)
STUCK_ENV = "EFGCN_TB_STUCK"
_current: "Watchdog | None" = None   # the running test's (helpers note their waits in it)


class Stall(AssertionError):
    """A handshake or a deadline that the watchdog saw pass."""


class Beats:
    """A named count of beats that should arrive (reported when a deadline passes)."""

    def __init__(self, name: str, expected: int):
        self.name, self.expected, self.got = name, int(expected), 0

    def add(self, n: int = 1) -> None:
        self.got += n

    def short(self) -> bool:
        return self.got < self.expected


class Watchdog:
    def __init__(self, clk, period_ns: float, log, extra=lambda: []):
        self.clk, self.period, self.log = clk, float(period_ns), log
        self.extra = extra                 # more progress lines (the TB's scoreboards)
        self.waiting: dict[str, int] = {}  # handshake -> cycle its stall began
        self.counts: list[Beats] = []
        self.limits: dict[str, object] = {}
        self._deadline = None
        self._bound_text = ""
        self.tb_waits: dict[str, int] = {}  # what the TB's helpers wait for -> since cycle
        global _current
        _current = self

    def cycle(self) -> int:
        return int(get_sim_time("ns") // self.period)

    # ---- handshakes ----------------------------------------------------------------------
    def watch(self, name: str, valid, ready, limit) -> None:
        """limit: cycles (int) or a callable giving them (read at each stall, so a test that
        stalls on purpose can widen it)."""
        self.limits[name] = limit
        cocotb.start_soon(self._watch(name, valid, ready))

    def _limit(self, name: str) -> int:
        lim = self.limits[name]
        return int(lim() if callable(lim) else lim)

    async def _watch(self, name, valid, ready) -> None:
        def stalled():
            return _bit(valid) == 1 and _bit(ready) != 1
        while True:
            if not isinstance(current_gpi_trigger(), ReadOnly):
                await ReadOnly()
            if not stalled():
                self.waiting.pop(name, None)
                await First(valid.value_change, ready.value_change)
                continue
            start = self.waiting.setdefault(name, self.cycle())
            limit = self._limit(name)
            left = start + limit - self.cycle()
            if left <= 0:
                raise Stall(f"watchdog: handshake {name!r} stalled at cycle {start}: "
                            f"{valid._name} high without {ready._name} for {limit} cycles "
                            f"(now cycle {self.cycle()}){self.pending(name)}")
            timer = Timer(left * self.period, unit="ns")
            await First(timer, valid.value_change, ready.value_change)

    # ---- beats and the deadline -----------------------------------------------------------
    def beats(self, name: str, expected: int) -> Beats:
        b = Beats(name, expected)
        self.counts.append(b)
        return b

    def bound(self, expected: int, what: str, extend: bool = False) -> int:
        """Arm (or re-arm) the test's deadline: expected x MARGIN + SLACK cycles from now.
        extend: keep a later deadline already armed (parallel parts of one test)."""
        cycles = int(expected) * MARGIN + SLACK
        end = self.cycle() + cycles
        if extend and self._deadline is not None and not self._deadline.done() \
                and self._end >= end:
            return self._end - self.cycle()
        self._end = end
        if self._deadline is not None:
            self._deadline.cancel()
        self._bound_text = (f"{what}: expected {int(expected)} cycles x {MARGIN} + {SLACK} = "
                            f"{cycles}, armed at cycle {self.cycle()}")
        self._deadline = cocotb.start_soon(self._expire(cycles))
        return cycles

    async def _expire(self, cycles: int) -> None:
        await Timer(cycles * self.period, unit="ns")
        raise Stall(f"watchdog: test bound passed at cycle {self.cycle()} ({self._bound_text})"
                    f"{self.pending()}")

    def pending(self, skip: str = "") -> str:
        """What still waits (handshakes, TB waits, short beat counts), as '; ...' text."""
        lines = [f"handshake {n!r} waiting since cycle {c}" for n, c in self.waiting.items()
                 if n != skip]
        lines += [f"TB waiting for {w} since cycle {c}" for w, c in self.tb_waits.items()]
        lines += [f"{b.name}: {b.got} of {b.expected} beats" for b in self.counts if b.short()]
        lines += list(self.extra())
        return "".join(f"; {s}" for s in lines)


class awaiting:
    """`with awaiting("close_ready_o = 1"):` around a helper's wait: a passed deadline names it."""

    def __init__(self, what: str):
        self.what, self.wd = what, _current

    def __enter__(self):
        if self.wd is not None:
            self.wd.tb_waits.setdefault(self.what, self.wd.cycle())
        return self

    def __exit__(self, *exc):
        if self.wd is not None:
            self.wd.tb_waits.pop(self.what, None)
        return False


def _bit(sig) -> int:
    try:
        return int(sig.value)
    except ValueError:      # X/Z reads as not asserted
        return -1


def apply_stuck(dut) -> str | None:
    """EFGCN_TB_STUCK=<port>: hold that DUT port at 0 for the whole test (a stuck ready)."""
    name = os.environ.get(STUCK_ENV, "").strip()
    if not name:
        return None
    from cocotb.handle import Force
    getattr(dut, name).value = Force(0)
    return name


# ---- pytest side ----------------------------------------------------------------------------
def expect_stall(run, handshake: str | None, port: str, wall_s: float, **run_kwargs) -> str:
    """Run a simulation (`run` = efgcn_tb.runner.run) with `port` forced to 0 and check that
    its test fails within wall_s seconds of simulation wall time with the watchdog's message:
    naming `handshake`, or (handshake None) the test bound with a short beat count. Returns
    the message."""
    import xml.etree.ElementTree as ET

    from efgcn_tb.runner import SimFailure
    env = dict(run_kwargs.pop("extra_env", None) or {})
    env[STUCK_ENV] = port
    try:
        results = run(extra_env=env, **run_kwargs)
    except SimFailure as e:
        m = re.search(r"\(seed \d+, (\S+results\.xml)\)", str(e))
        assert m, f"the stuck run failed without results: {e}"
        results = m.group(1)
    else:
        raise AssertionError(f"the run with {port} held at 0 passed ({results})")
    cases = ET.parse(results).getroot().iter("testcase")
    failed = [(c, f) for c in cases for f in c.iter("failure")]
    assert failed, f"no failed test in {results}"
    case, fail = failed[0]
    msg = fail.get("message", "")
    if handshake is None:
        assert re.search(r"watchdog: test bound passed at cycle \d+ .*(of \d+ beats|expected "
                         r"not received|TB waiting for)", msg), \
            f"not the watchdog's bound: {msg[:300]}"
    else:
        # the handshake's own limit, or a deadline (test bound, a wait's limit) that names it
        m = re.search(r"watchdog: handshake '([^']+)' stalled at cycle \d+", msg) or \
            re.search(r"watchdog: .*handshake '([^']+)' waiting since cycle \d+", msg)
        assert m, f"not the watchdog's stall: {msg[:300]}"
        assert m.group(1) == handshake, f"stalled handshake {m.group(1)!r}, not {handshake!r}"
    took = float(case.get("time", "inf"))
    assert took < wall_s, f"the stuck test ran {took:.1f} s (limit {wall_s} s)"
    return msg
