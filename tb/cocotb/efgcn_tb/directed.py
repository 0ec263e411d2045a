"""Input beats for the event half: `word()` (any field, malformed ones too), `Stim` (a beat
list in sensor coordinates and stream time), the directed streams every event-half module's
test shares (DIRECTED: borders and corners, repeated pixel, dt sweep, maximum rate, idle
gaps, ADVANCE only, RESET mid-stream, timestamp wrap), and their golden tokens."""
from __future__ import annotations

import random

import numpy as np

from efgcn.config import Config
from efgcn.golden import graph, packing, stream
from efgcn_tb.token_stimulus import Stimulus


K_EVENT, K_ADVANCE, K_RESET, K_BAD = (packing.KIND_EVENT, packing.KIND_ADVANCE,
                                      packing.KIND_RESET, packing.KIND_MALFORMED)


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
