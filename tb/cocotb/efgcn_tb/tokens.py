"""The token stream of the event half (docs/rtl-interfaces.md): the transactions, a driver and a
monitor with valid/ready (pause patterns: efgcn_tb.pauses), and the cycles a stream takes.
Stimulus: efgcn_tb.token_stimulus (golden tokens), efgcn_tb.directed (input beats).

Signals of a token port are `<prefix>valid<sfx>`, `ready`, `kind`, `x`, `y`, `tick`, `p`,
`slots` and (after conv1) `feat`, where `sfx` is `_i` for the DUT's inputs and `_o` for its
outputs (`TokenDriver` drives `s_tok_*_i` and reads `s_tok_ready_o`; `TokenMonitor` reads
`m_tok_*_o` and drives `m_tok_ready_i` by default).

Timing idiom (as every TB here): inputs are driven just after a falling edge, outputs are
sampled at ReadOnly before the next rising edge, where the handshake then happens.
"""
from __future__ import annotations

import itertools
import logging
from typing import Callable, Iterable, Iterator, NamedTuple

import cocotb
from cocotb.triggers import FallingEdge, ReadOnly
from cocotb.utils import get_sim_time
from cocotb_bus.drivers import BusDriver
from cocotb_bus.monitors import BusMonitor

from efgcn.golden import stream
from efgcn_tb.clock import CLK_PERIOD_NS
from efgcn_tb.pauses import PAUSE_RUN, PAUSE_SHARE

TOK_EVENT, TOK_CLOSE, TOK_RESET = stream.TOK_EVENT, stream.TOK_CLOSE, stream.TOK_RESET
KIND_NAMES = {TOK_EVENT: "EVENT", TOK_CLOSE: "CLOSE", TOK_RESET: "RESET"}


class Token(NamedTuple):
    """One token-stream beat; `feat` is the packed conv1 feature word (None: no feat port)."""
    kind: int
    x: int = 0
    y: int = 0
    tick: int = 0          # tick mod 2^TICK_BITS
    p: int = 0
    slots: int = 0         # packing.slot_words layout
    feat: int | None = None

    def __repr__(self) -> str:
        if self.kind != TOK_EVENT:
            return f"{KIND_NAMES.get(self.kind, self.kind)}"
        f = "" if self.feat is None else f", feat=0x{self.feat:x}"
        return f"EVENT(x={self.x}, y={self.y}, tick={self.tick}, p={self.p}, " \
               f"slots=0x{self.slots:x}{f})"


class Gap(NamedTuple):
    """Not a token: the driver keeps valid low for `cycles` cycles here (an idle gap)."""
    cycles: int


def stream_cycles(items, per_token: int, src: str = "none", sink: str = "none") -> int:
    """The cycles a token stream should take: each token per_token cycles, slowed by the
    source's and the sink's pauses; Gap items as they say."""
    gaps = sum(it.cycles for it in items if isinstance(it, Gap))
    n = sum(1 for it in items if not isinstance(it, Gap))
    share = (1 - PAUSE_SHARE[src]) * (1 - PAUSE_SHARE[sink])
    return gaps + int(n * per_token / share) + PAUSE_RUN


# ---- driver and monitor (cocotb-bus) ---------------------------------------------------------
FIELDS = ("kind", "x", "y", "tick", "p", "slots")


def token_signals(sfx: str, ready_sfx: str, with_feat: bool) -> dict[str, str]:
    """cocotb_bus.Bus signal map of a token port: attribute -> signal name after the prefix."""
    names = ("valid",) + FIELDS + (("feat",) if with_feat else ())
    sig = {n: n + sfx for n in names}
    sig["ready"] = "ready" + ready_sfx
    return sig


def cycle_now(period_ns: float = CLK_PERIOD_NS) -> int:
    """Clock cycles since time 0 (driver, monitor and memory models share this count, so
    latencies are differences of the same clock)."""
    return int(get_sim_time("ps") // round(period_ns * 1000))


def _prefix(prefix: str) -> str:
    return prefix[:-1] if prefix.endswith("_") else prefix


class TokenDriver(BusDriver):
    """Drives a token port (cocotb_bus BusDriver on `<prefix>*<sfx>`): each token is offered
    until taken (held stable meanwhile); the pause pattern only inserts idle cycles between
    tokens. `Gap(n)` items idle n cycles. `accepted[i]` is the cycle (cycle_now) of token i's
    handshake. Inputs change just after a falling edge; ready is sampled at ReadOnly."""

    def __init__(self, dut, clk, prefix: str = "s_tok_", pause: Iterator[bool] | None = None,
                 with_feat: bool = False, sfx: str = "_i", ready_sfx: str = "_o"):
        self._signals = token_signals(sfx, ready_sfx, with_feat)
        self.with_feat = with_feat
        self.pause = pause or itertools.repeat(False)
        self.accepted: list[int] = []
        self._current: Token | None = None
        self._at_fall = False          # already past the falling edge of the next cycle
        super().__init__(dut, _prefix(prefix), clk)
        self.log.setLevel(logging.WARNING)
        self.idle()

    def idle(self) -> None:
        self.bus.valid.value = 0
        for n in FIELDS + (("feat",) if self.with_feat else ()):
            getattr(self.bus, n).value = 0

    def _drive(self, t: Token) -> None:
        b = self.bus
        b.valid.value = 1
        b.kind.value, b.x.value, b.y.value = t.kind, t.x, t.y
        b.tick.value, b.p.value, b.slots.value = t.tick, t.p, t.slots
        if self.with_feat:
            b.feat.value = t.feat or 0

    async def _fall(self) -> None:
        if self._at_fall:
            self._at_fall = False
        else:
            await FallingEdge(self.clock)

    async def _driver_send(self, item, sync: bool = True) -> None:
        if isinstance(item, Gap):
            for _ in range(item.cycles):
                await self._fall()
                self.bus.valid.value = 0
            return
        await self._fall()
        while next(self.pause):
            self.bus.valid.value = 0
            await FallingEdge(self.clock)
        self._current = item
        self._drive(item)
        while True:
            await ReadOnly()
            if self.bus.ready.value == 1:
                break
            await FallingEdge(self.clock)
        self.accepted.append(cycle_now())
        self._current = None
        await FallingEdge(self.clock)
        if self._sendQ:                # the next item starts in this very cycle
            self._at_fall = True
        else:                          # nothing next: the beat must not be offered again
            self.bus.valid.value = 0

    def send(self, items: Iterable) -> None:
        """Queue tokens (and Gap items), in order."""
        for it in items:
            self.append(it)

    @property
    def pending(self) -> bool:
        return bool(self._sendQ) or self._current is not None

    def abort(self) -> None:
        """Forget every queued token and the one on the bus (e.g. around a DUT reset)."""
        self.clear()
        self.kill()
        self._current = None
        self._at_fall = False
        self.idle()
        self._thread = cocotb.start_soon(self._send_thread())

    async def wait_done(self, clk_cycles_limit: int = 1_000_000) -> None:
        for _ in range(clk_cycles_limit):
            if not self.pending:
                return
            await FallingEdge(self.clock)
        raise AssertionError(f"token driver stuck: {len(self._sendQ)} items left, "
                             f"current {self._current!r}")


class TokenMonitor(BusMonitor):
    """Monitors a token port (cocotb_bus BusMonitor on `<prefix>*<sfx>`) and drives its ready
    with a pause pattern; every handshake goes to `callback(token)` (BusMonitor callbacks).
    Checks the valid/ready rule (a beat offered and not taken stays, unchanged) and that no
    beat is offered in reset. `taken[i]` is the cycle (cycle_now) of beat i."""

    def __init__(self, dut, clk, callback: Callable[[Token], None], prefix: str = "m_tok_",
                 pause: Iterator[bool] | None = None, with_feat: bool = True,
                 sfx: str = "_o", ready_sfx: str = "_i", reset=None):
        self._signals = token_signals(sfx, ready_sfx, with_feat)
        self.with_feat = with_feat
        self.pause = pause or itertools.repeat(False)
        self.taken: list[int] = []
        super().__init__(dut, _prefix(prefix), clk, reset=reset, callback=callback)
        self.bus.ready.value = 0

    def read(self) -> Token:
        b = self.bus
        return Token(int(b.kind.value), int(b.x.value), int(b.y.value), int(b.tick.value),
                     int(b.p.value), int(b.slots.value),
                     int(b.feat.value) if self.with_feat else None)

    async def _monitor_recv(self) -> None:
        held = None                    # beat offered and refused in the previous cycle
        while True:
            await FallingEdge(self.clock)
            ready = not next(self.pause)
            self.bus.ready.value = int(ready)
            await ReadOnly()
            valid = self.bus.valid.value == 1
            if self.in_reset:
                held = None
                continue
            if held is not None:
                assert valid, f"valid dropped while a beat was waiting: {held!r}"
                now = self.read()
                assert now == held, f"beat changed while waiting: {held!r} -> {now!r}"
            if valid and ready:
                tok = self.read()
                self.taken.append(cycle_now())
                held = None
                self._recv(tok)
            elif valid:
                held = self.read()
            else:
                held = None
