"""The token stream of the event half (docs/rtl-interfaces.md): transactions, a driver and a
monitor with valid/ready and pause patterns, and golden-model stimulus.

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
import random
from typing import Callable, Iterable, Iterator, NamedTuple

import cocotb
import numpy as np
from cocotb.triggers import FallingEdge, ReadOnly
from cocotb.utils import get_sim_time
from cocotb_bus.drivers import BusDriver
from cocotb_bus.monitors import BusMonitor

from efgcn_tb.clock import CLK_PERIOD_NS

from efgcn.config import N_SLOTS, Config
from efgcn.golden import graph, packing, stream
from efgcn.golden.graph import EdgeSlots

TOK_EVENT, TOK_CLOSE, TOK_RESET = stream.TOK_EVENT, stream.TOK_CLOSE, stream.TOK_RESET
KIND_NAMES = {TOK_EVENT: "EVENT", TOK_CLOSE: "CLOSE", TOK_RESET: "RESET"}
EVENTS_DTYPE = np.dtype([("t", "<i8"), ("x", "<i8"), ("y", "<i8"), ("p", "<i8"), ("kind", "u1")])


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


# ---- pause patterns ---------------------------------------------------------------------------
def pauses(kind: str, rng: random.Random) -> Iterator[bool]:
    """Stall patterns, True = hold this cycle (valid or ready low):
    none, random (40 %), rare (10 %), heavy (75 %), cycle (3 of 4), burst (runs of 1..40)."""
    if kind == "none":
        return itertools.repeat(False)
    if kind == "cycle":
        return itertools.cycle([True, True, True, False])
    if kind in ("random", "rare", "heavy"):
        pr = {"random": 0.4, "rare": 0.1, "heavy": 0.75}[kind]
        return (rng.random() < pr for _ in itertools.count())
    if kind == "burst":
        def gen():
            state = False
            while True:
                state = not state
                for _ in range(rng.randint(1, 40)):
                    yield state
        return gen()
    raise ValueError(f"unknown pause pattern {kind!r}")


PAUSES = ("none", "random", "burst")
# the share of cycles each pattern holds (burst: runs of 1..40 either way), for deadlines
PAUSE_SHARE = {"none": 0.0, "random": 0.4, "rare": 0.1, "heavy": 0.75, "cycle": 0.75,
               "burst": 0.5}
PAUSE_RUN = 40          # the longest run any pattern holds (burst), for handshake watchdogs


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


# ---- golden-model stimulus -------------------------------------------------------------------
def events_array(rows) -> np.ndarray:
    """Structured events for efgcn.golden.stream.normalise from rows (kind, t, x, y, p)."""
    a = np.zeros(len(rows), EVENTS_DTYPE)
    for i, (k, t, x, y, p) in enumerate(rows):
        a[i] = (t, x, y, p, k)
    return a


def random_events(cfg: Config, rng: np.random.Generator, n: int, *, rate_per_tick: float = 4.0,
                  hot: int = 0, resets: int = 0, gaps: int = 0) -> np.ndarray:
    """A random sensor stream: n EVENTs with exponential inter-arrival times (rate events per
    tick), uniform pixels, or (hot > 0) clustered around `hot` hot spots of a few pixels so
    that neighbours, repeats and same-cell hits are frequent; `resets` RESET records and
    `gaps` long silences (several channels) at random places."""
    tick_us = cfg.time_window_us / cfg.beta
    dt = rng.exponential(tick_us / rate_per_tick, size=n)
    t = np.floor(np.cumsum(dt)).astype(np.int64) + int(rng.integers(0, 1 << 20))
    if gaps:
        for i in rng.integers(1, n, size=gaps):
            t[i:] += int(rng.integers(8, 40) * tick_us)
    if hot:
        cx = rng.integers(0, cfg.sensor_w, size=hot)
        cy = rng.integers(0, cfg.sensor_h, size=hot)
        h = rng.integers(0, hot, size=n)
        sx = max(1, cfg.sensor_w // cfg.beta) * 3
        sy = max(1, cfg.sensor_h // cfg.beta) * 3
        x = np.clip(cx[h] + rng.integers(-sx, sx + 1, size=n), 0, cfg.sensor_w - 1)
        y = np.clip(cy[h] + rng.integers(-sy, sy + 1, size=n), 0, cfg.sensor_h - 1)
    else:
        x = rng.integers(0, cfg.sensor_w, size=n)
        y = rng.integers(0, cfg.sensor_h, size=n)
    p = rng.integers(0, 2, size=n)
    ev = np.zeros(n, EVENTS_DTYPE)
    ev["t"], ev["x"], ev["y"], ev["p"], ev["kind"] = t, x, y, p, packing.KIND_EVENT
    if resets:
        at = np.sort(rng.choice(np.arange(1, n), size=min(resets, n - 1), replace=False))
        r = np.zeros(len(at), EVENTS_DTYPE)
        r["kind"] = packing.KIND_RESET
        ev = np.insert(ev, at, r)
    return ev


class Stimulus(NamedTuple):
    """Golden tokens of a stream: the normalised tokens, the EVENT rows and their slots."""
    tokens: np.ndarray           # stream.TOKEN_DTYPE
    events: np.ndarray           # EVENT tokens only
    slots: EdgeSlots


def golden_stimulus(cfg: Config, events: np.ndarray) -> Stimulus:
    norm = stream.normalise(cfg, events)
    assert norm.refused_idx.size == 0, "stimulus must not contain refused beats"
    return Stimulus(norm.tokens, norm.events, graph.edge_slots(cfg, norm.tokens))


def random_slots(rng: np.random.Generator, n: int, p_conn: float = 0.5) -> EdgeSlots:
    """Unconstrained slot records (any slot connected with any dt and polarity): exercises
    every message of the datapath, beyond what the neighbourhood matrix would produce."""
    conn = rng.random((n, N_SLOTS)) < p_conn
    dt = (rng.integers(0, 4, size=(n, N_SLOTS)) * conn).astype(np.uint8)
    pol = (rng.integers(0, 2, size=(n, N_SLOTS)) * conn).astype(np.uint8)
    return EdgeSlots(conn, dt, pol)


def token_list(cfg: Config, tokens: np.ndarray, slots: EdgeSlots,
               feats: np.ndarray | None = None, bits: int = 8) -> list[Token]:
    """Token beats for golden tokens; EVENT i gets slot row i (and feature row i). With
    `feats`, non-EVENT tokens carry feat = 0 (the conv1 output rule)."""
    words = packing.slot_words(slots.connected, slots.dt, slots.pol) if len(slots) else []
    tmask = (1 << cfg.tick_bits) - 1
    out, i = [], 0
    for t in tokens:
        k = int(t["kind"])
        if k == TOK_EVENT:
            f = None if feats is None else packing.feat_word(feats[i], bits)
            out.append(Token(k, int(t["x"]), int(t["y"]), int(t["tick"]) & tmask, int(t["p"]),
                             words[i], f))
            i += 1
        else:
            out.append(Token(k, feat=None if feats is None else 0))
    assert i == len(slots), f"{i} EVENT tokens but {len(slots)} slot rows"
    return out


# ---- input beats and directed streams (shared by every event-half module's test) ------------
K_EVENT, K_ADVANCE, K_RESET, K_BAD = (packing.KIND_EVENT, packing.KIND_ADVANCE,
                                      packing.KIND_RESET, 3)


def word(kind: int, t: int = 0, x: int = 0, y: int = 0, p: int = 0, rsv: int = 0) -> int:
    """One input beat (docs/contracts.md §2); fields are not range-checked (malformed beats)."""
    pk = packing
    return ((t & pk.TS_MASK) | (x & pk.COORD_MASK) << pk.X_SHIFT
            | (y & pk.COORD_MASK) << pk.Y_SHIFT | (p & 1) << pk.P_SHIFT
            | (rsv & pk.RSV_MASK) << pk.RSV_SHIFT | (kind & 3) << pk.KIND_SHIFT)


def inverse(cfg: Config, axis: str) -> dict[int, int]:
    """normalised coordinate -> the first sensor coordinate that maps to it."""
    size = cfg.sensor_w if axis == "x" else cfg.sensor_h
    inv: dict[int, int] = {}
    for c in range(size):
        inv.setdefault(c * cfg.beta // size, c)
    return inv


class Stim:
    """A beat list with helpers in sensor coordinates and stream time (µs, unbounded: wraps
    to 32 bits on the wire)."""

    def __init__(self, cfg: Config):
        self.cfg = cfg
        self.words: list[int] = []

    def ev(self, t, x, y, p=0):
        self.words.append(word(K_EVENT, t, x, y, p))

    def adv(self, t):
        self.words.append(word(K_ADVANCE, t))

    def reset(self):
        self.words.append(word(K_RESET))

    def raw(self, w):
        self.words.append(w)

    def ts(self, tick: int) -> int:
        """The first µs of a tick: floor(ts*beta/TW) == tick."""
        return -(-tick * self.cfg.time_window_us // self.cfg.beta)

    def tick_of(self, t: int) -> int:
        return t * self.cfg.beta // self.cfg.time_window_us


def stream_borders_corners(cfg: Config, rng: random.Random) -> list[int]:
    """Every border pixel and the 4x4 block at each corner, close in time: neighbours outside
    the graph are absent (clipping; a toroidal wrap would connect opposite borders)."""
    s = Stim(cfg)
    X, Y = cfg.sensor_w, cfg.sensor_h
    edge = [(x, y) for x in range(X) for y in (0, Y - 1)] + \
           [(x, y) for y in range(Y) for x in (0, X - 1)]
    near = [(x, y) for x in (0, 1, 2, 3, X - 4, X - 3, X - 2, X - 1)
            for y in (0, 1, 2, 3, Y - 4, Y - 3, Y - 2, Y - 1)]
    t = s.ts(1000)
    for _ in range(2):
        pix = edge + near
        rng.shuffle(pix)
        for x, y in pix:
            s.ev(t, x, y, rng.randrange(2))
            t += rng.choice([0, 0, 0, 1, 7, 30])
        t = s.ts(s.tick_of(t) + 2)
    return s.words


def stream_repeated_pixel(cfg: Config, rng: random.Random) -> list[int]:
    """Many events at one pixel: same tick (duplicates, slot 14 with dt 0), then tick by tick;
    a neighbour alternating with it; the same at two corners."""
    s = Stim(cfg)
    T = 77
    for (x, y) in ((cfg.sensor_w // 2, cfg.sensor_h // 3), (0, 0),
                   (cfg.sensor_w - 1, cfg.sensor_h - 1)):
        for _ in range(12):                     # duplicates
            s.ev(s.ts(T), x, y, rng.randrange(2))
        for d in range(1, 7):                   # one tick apart, then with a neighbour
            s.ev(s.ts(T + d), x, y, d & 1)
            nx = x + 1 if x + 1 < cfg.sensor_w else x - 1
            s.ev(s.ts(T + d), nx, y, 1 - (d & 1))
        T += 20
    return s.words


def stream_dt_sweep(cfg: Config, rng: random.Random) -> list[int]:
    """Every slot offset with tick differences 0..5 (3 is only slot 14's, 4 and 5 none), and
    2^TICK_BITS + 0..3 (the documented aliasing limit). Each pair at its own place."""
    from efgcn.config import EDGE_OFFSETS
    s = Stim(cfg)
    inv_x, inv_y = inverse(cfg, "x"), inverse(cfg, "y")
    beta = cfg.beta
    # places 7 apart (varying residues, so non-identity normalisations find reachable pairs)
    bases = [(bx, by) for by in range(3, beta - 3, 7) for bx in range(3, beta - 3, 7)]
    dts = [0, 1, 2, 3, 4, 5] + [(1 << cfg.tick_bits) + d for d in range(4)]
    T = 50
    ok = lambda c: c[0] in inv_x and c[1] in inv_y  # noqa: E731 (reachable normalised pixel)
    for dt in dts:
        pending = list(EDGE_OFFSETS)
        while pending:
            group, used = [], set()
            for off in list(pending):
                for base in bases:              # a free base whose neighbour is reachable
                    b = (base[0] + off[0], base[1] + off[1])
                    if base not in used and ok(base) and ok(b):
                        group.append((base, b))
                        used.add(base)
                        pending.remove(off)
                        break
            if not group:                       # offsets no pair of pixels realises
                break
            for a, _ in group:                  # the stored events
                s.ev(s.ts(T), inv_x[a[0]], inv_y[a[1]], rng.randrange(2))
            for _, b in group:                  # the probes, dt ticks later
                s.ev(s.ts(T + dt), inv_x[b[0]], inv_y[b[1]], rng.randrange(2))
            T += dt + 8
    return s.words


def stream_max_rate(cfg: Config, rng: random.Random) -> list[int]:
    """A burst larger than the input FIFO, all in a few ticks around one spot (dense edges),
    then an ADVANCE that closes its channels."""
    s = Stim(cfg)
    depth = cfg.fifo_depth
    n = 3 * depth + 40 if depth <= 64 else depth + 100
    t = s.ts(40)
    cx, cy = cfg.sensor_w // 2, cfg.sensor_h // 2
    for i in range(n):
        s.ev(t, cx + rng.randint(-3, 3), cy + rng.randint(-3, 3), rng.randrange(2))
        if i % 7 == 0:
            t += rng.randrange(3)
    s.adv(s.ts(s.tick_of(t) + 9))               # close the burst's channels
    return s.words


def stream_idle_gaps(cfg: Config, rng: random.Random) -> list[int]:
    """Bursts of events separated by time gaps of 0..9 ticks and whole output periods (many
    CLOSE tokens, empty channels)."""
    s = Stim(cfg)
    tpo = cfg.ticks_per_output
    T = 1000 * tpo + 3
    for _ in range(60):
        for dt in sorted(rng.randrange(3) for _ in range(rng.randint(1, 6))):
            s.ev(s.ts(T) + dt, rng.randrange(cfg.sensor_w), rng.randrange(cfg.sensor_h),
                 rng.randrange(2))
        T += rng.choice([0, 1, 3, 4, 5, 9, tpo, 3 * tpo + 1])
    return s.words


def stream_advance_only(cfg: Config, rng: random.Random) -> list[int]:
    """ADVANCE beats without events: the start rule, CLOSE tokens for every channel passed,
    none within a channel; RESET flushes to the end of the output period; RESET unstarted;
    then events between ADVANCE beats (a channel with events after empty ones)."""
    s = Stim(cfg)
    tpo = cfg.ticks_per_output
    s.reset()                                   # unstarted: just a RESET token
    T = 5 * tpo + 6                             # start in the middle of an output period
    s.adv(s.ts(T))
    s.adv(s.ts(T) + 1)                          # same tick: nothing
    s.adv(s.ts(T + 1))                          # same channel or the next
    s.adv(s.ts(T + 4))
    s.adv(s.ts(T + 9))
    s.adv(s.ts(T + 5 * tpo + 3))                # several output periods
    s.reset()
    s.reset()
    s.adv(s.ts(3))                              # a new segment, timestamps restart
    s.adv(s.ts(3 + tpo))
    s.reset()
    s.adv(s.ts(8 * tpo))                        # start exactly at a period boundary
    s.reset()
    T = 11 * tpo + 1
    for k in range(6):                          # events, ADVANCE over empty channels, again
        for _ in range(3):
            s.ev(s.ts(T), rng.randrange(cfg.sensor_w), rng.randrange(cfg.sensor_h),
                 rng.randrange(2))
        T += 4 * (k % 3) + 1
        s.adv(s.ts(T))
    s.reset()
    return s.words


def stream_reset_mid(cfg: Config, rng: random.Random) -> list[int]:
    """RESET in the middle of streams: the flush, the RESET token, and the clear (events right
    after it at the same pixels must see an empty state, none may see stale data)."""
    s = Stim(cfg)
    pix = [(rng.randrange(cfg.sensor_w), rng.randrange(cfg.sensor_h)) for _ in range(6)]
    pix += [(0, 0), (cfg.sensor_w - 1, cfg.sensor_h - 1)]
    for seg in range(4):
        T = rng.randrange(1 << 20) if seg % 2 else 100 + seg
        for rep in range(3):
            for x, y in pix:
                for dx in (-1, 0, 1):
                    xx = min(max(x + dx, 0), cfg.sensor_w - 1)
                    s.ev(s.ts(T + rep), xx, y, rng.randrange(2))
        s.reset()
        if seg == 1:
            s.reset()                           # double RESET
    s.ev(s.ts(5), *pix[0])                      # RESET right after a start
    s.reset()
    for x, y in pix:                            # and once more after a clear
        s.ev(s.ts(5), x, y)
    return s.words


def stream_ts_wrap(cfg: Config, rng: random.Random) -> list[int]:
    """Timestamps across 2^32: extended time keeps counting; a beat from before the wrap is
    then BACKWARDS (refused); a start just below 2^32. Then ticks across a multiple of
    2^TICK_BITS (the stored tick wraps; ages stay right)."""
    s = Stim(cfg)
    tick_us = cfg.time_window_us / cfg.beta
    t = (1 << 32) - int(37 * tick_us) - 11
    cx, cy = cfg.sensor_w // 2, cfg.sensor_h // 2
    for i in range(160):
        s.ev(t, cx + rng.randint(-3, 3), cy + rng.randint(-3, 3), rng.randrange(2))
        t += int(rng.random() * tick_us * 0.7)
        if i == 120:
            s.ev((1 << 32) - 5, cx, cy)         # before the wrap: BACKWARDS
            s.adv(t + int(9 * tick_us))         # ADVANCE across channels after the wrap
            t += int(9 * tick_us)
    s.reset()
    s.ev((1 << 32) - 1, 0, 0)                   # start at the largest timestamp
    s.ev(1 << 32, 1, 0)                         # +1 µs, wrapped
    s.ev((1 << 32) + int(5 * tick_us), 1, 1)
    s.reset()
    T = 3 << cfg.tick_bits
    for d in range(-6, 6):                      # ticks 3*2^TB - 6 .. + 5
        for j in range(4):
            s.ev(s.ts(T + d) + j * int(tick_us) // 5, cx + rng.randint(-2, 2),
                 cy + rng.randint(-2, 2), rng.randrange(2))
    return s.words


DIRECTED = {
    "borders": stream_borders_corners,
    "repeat": stream_repeated_pixel,
    "dt_sweep": stream_dt_sweep,
    "max_rate": stream_max_rate,
    "idle_gaps": stream_idle_gaps,
    "advance": stream_advance_only,
    "reset_mid": stream_reset_mid,
    "ts_wrap": stream_ts_wrap,
}


def beats_stimulus(cfg: Config, words) -> Stimulus:
    """Golden tokens of a beat list (refused beats give no token)."""
    norm = stream.normalise_beats(cfg, np.array([int(w) for w in words], dtype=np.uint64))
    return Stimulus(norm.tokens, norm.events, graph.edge_slots(cfg, norm.tokens))
