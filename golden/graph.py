"""Edge generation with the neighbourhood matrix (docs/contracts.md §4).

For every EVENT token: 29 slot records (connected, dt, pol) in the slot order of
`efgcn.config.EDGE_OFFSETS`, plus the implicit self loop. Two implementations that must agree:
`edge_slots_reference` (one event at a time, as the hardware does it) and `edge_slots`
(vectorised, for speed).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from efgcn.config import EDGE_OFFSETS, N_SLOTS, RADIUS, Config
from efgcn.golden.stream import TOK_EVENT, TOK_RESET

R2 = 9
DX = np.array([d[0] for d in EDGE_OFFSETS], np.int64)
DY = np.array([d[1] for d in EDGE_OFFSETS], np.int64)


@dataclasses.dataclass
class EdgeSlots:
    connected: np.ndarray   # [N, 29] bool
    dt: np.ndarray          # [N, 29] uint8, 0..3 (0 when not connected)
    pol: np.ndarray         # [N, 29] uint8, neighbour polarity (0 when not connected)

    def __len__(self):
        return len(self.connected)


def _slot_test(dtm: np.ndarray) -> np.ndarray:
    """connected iff the modular tick difference is <= 3 and inside the sphere."""
    return (dtm <= 3) & (DX * DX + DY * DY + dtm * dtm <= R2)


def edge_slots_reference(cfg: Config, tokens: np.ndarray) -> EdgeSlots:
    """Per-event sequential model of the neighbourhood matrix, exactly as the RTL runs it."""
    beta, tmask = cfg.beta, (1 << cfg.tick_bits) - 1
    occ = [[False] * beta for _ in range(beta)]
    tst = [[0] * beta for _ in range(beta)]
    pst = [[0] * beta for _ in range(beta)]
    rows_c, rows_t, rows_p = [], [], []
    for tok in tokens:
        if tok["kind"] == TOK_RESET:
            occ = [[False] * beta for _ in range(beta)]
            continue
        if tok["kind"] != TOK_EVENT:
            continue
        x, y, tick, p = int(tok["x"]), int(tok["y"]), int(tok["tick"]), int(tok["p"])
        c, t, q = [0] * N_SLOTS, [0] * N_SLOTS, [0] * N_SLOTS
        for s, (dx, dy) in enumerate(EDGE_OFFSETS):
            nx, ny = x + dx, y + dy
            if not (0 <= nx < beta and 0 <= ny < beta) or not occ[ny][nx]:
                continue
            dtm = (tick - tst[ny][nx]) & tmask
            if dtm <= 3 and dx * dx + dy * dy + dtm * dtm <= R2:
                c[s], t[s], q[s] = 1, dtm, pst[ny][nx]
        occ[y][x], tst[y][x], pst[y][x] = True, tick & tmask, p
        rows_c.append(c), rows_t.append(t), rows_p.append(q)
    shape = (len(rows_c), N_SLOTS)
    return EdgeSlots(np.array(rows_c, bool).reshape(shape), np.array(rows_t, np.uint8).reshape(shape),
                     np.array(rows_p, np.uint8).reshape(shape))


# slot index of a neighbour offset, [dy + 3, dx + 3] -> slot or -1
_SLOT_OF = np.full((7, 7), -1, np.int64)
for _s, (_dx, _dy) in enumerate(EDGE_OFFSETS):
    _SLOT_OF[_dy + 3, _dx + 3] = _s


def neighbour_sources(cfg: Config, events: np.ndarray, chunk: int = 512):
    """Yield (a, b, src) per chunk of events: src[i - a, s] is the index of the most recent
    earlier event at slot s's neighbour pixel, or -1. An index below `segment_starts(...)`
    of the event belongs to an earlier segment: its RESET cleared it (callers mask it).

    Vectorised over chunks of events. For a chunk, the last writer of every pixel before the
    chunk comes from a dense copy of the neighbourhood matrix (padded by R, so off-sensor
    neighbours read -1). Where the chunk itself wrote the pixel earlier, start from the
    chunk's first writer there and follow `next_same` (the next event at the same pixel) while
    it is still before the event: a few vectorised steps, as many as a pixel repeats in a chunk.
    """
    n, beta = len(events), cfg.beta
    pw = beta + 2 * RADIUS                              # padded row width
    x, y = events["x"].astype(np.int32), events["y"].astype(np.int32)
    cell = (y + RADIUS) * pw + (x + RADIUS)
    slot_off = (DY * pw + DX).astype(np.int32)
    big = np.int32(np.iinfo(np.int32).max)
    small = cell.astype(np.uint16) if pw * pw <= 1 << 16 else cell   # 16 bit: radix sort
    order = np.argsort(small, kind="stable")            # by pixel, then time
    next_same = np.full(n + 1, big, np.int32)           # next event at the same pixel
    same = cell[order[1:]] == cell[order[:-1]]
    next_same[order[:-1][same]] = order[1:][same]
    nm = np.full(pw * pw, -1, np.int32)                 # last writer before the chunk
    first = np.full(pw * pw, big, np.int32)             # first writer inside the chunk
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        cc = cell[a:b]
        idx = np.arange(a, b, dtype=np.int32)
        q = cc[:, None] + slot_off
        np.minimum.at(first, cc, idx)
        f = first.take(q)
        inside = f < idx[:, None]                       # written earlier in this chunk
        w = nm.take(q)
        act = np.flatnonzero(inside)
        flat = w.reshape(-1)
        flat[act] = f.reshape(-1)[act]
        while act.size:
            nxt = next_same[flat[act]]
            adv = nxt < a + act // N_SLOTS
            act = act[adv]
            flat[act] = nxt[adv]
        np.maximum.at(nm, cc, idx)
        first[cc] = big
        yield a, b, w


def segment_starts(events: np.ndarray) -> np.ndarray:
    """Index of the first event of each event's segment (events before it were reset)."""
    seg = events["seg"].astype(np.int64)
    return np.searchsorted(seg, seg, side="left").astype(np.int32)


# Largest dt that still lies inside the sphere for each slot: dx^2 + dy^2 + dt^2 <= R^2.
MAX_DT = np.array([int(np.sqrt(R2 - dx * dx - dy * dy)) for dx, dy in EDGE_OFFSETS], np.int32)


def slot_records(cfg: Config, ev: np.ndarray) -> np.ndarray:
    """[N, 29] uint8 slot records {pol, dt[1:0], connected} (0 when not connected) of the
    EVENT tokens `ev` of one stream, vectorised."""
    n = len(ev)
    mask = (1 << cfg.tick_bits) - 1
    tick = (ev["tick"] & mask).astype(np.int32)
    word = tick << 1 | ev["p"].astype(np.int32)                  # NM word {tick, p}
    start = segment_starts(ev)
    rec = np.empty((n, N_SLOTS), np.uint8)
    step = 1 << 14                         # records in steps of whole sub-chunks: fewer calls
    src = np.empty((min(n, step), N_SLOTS), np.int32)
    lo = 0
    for a, b, s in neighbour_sources(cfg, ev):
        src[a - lo:b - lo] = s
        if b - lo == step or b == n:
            w = word.take(src[:b - lo])    # src = -1 reads the last word; masked below
            d = (tick[lo:b, None] - (w >> 1)) & mask
            ok = (d <= MAX_DT) & (src[:b - lo] >= start[lo:b, None])
            r = (((w & 1) << 2 | d) << 1 | 1)
            r *= ok
            rec[lo:b] = r
            lo = b
    return rec


def slots_from_records(rec: np.ndarray) -> EdgeSlots:
    return EdgeSlots((rec & 1).astype(bool), (rec >> 1) & 3, rec >> 3)


def edge_slots(cfg: Config, tokens: np.ndarray) -> EdgeSlots:
    """Vectorised edge generation; equal to `edge_slots_reference` (tested)."""
    return slots_from_records(slot_records(cfg, tokens[tokens["kind"] == TOK_EVENT]))


class NeighbourhoodMatrix:
    """The NM carried from one chunk of EVENT tokens to the next (streaming edge generation).
    Before a chunk, the stored words of the segment still open become pseudo-events in front of
    it (one per occupied cell, in the same segment), so `slot_records` sees exactly the
    matrix the hardware holds; after it, the last write of each cell is kept."""

    def __init__(self, cfg: Config):
        self.cfg = cfg
        self.seg = -1                                     # segment the stored words belong to
        self.word = np.full(cfg.beta * cfg.beta, -1, np.int64)   # {tick, p}; -1 unoccupied

    def records(self, ev: np.ndarray) -> np.ndarray:
        """Slot records of the next chunk of EVENT tokens (in stream order)."""
        if not len(ev):
            return np.zeros((0, N_SLOTS), np.uint8)
        beta = self.cfg.beta
        keep = int(ev["seg"][0]) == self.seg
        cells = np.flatnonzero(self.word >= 0) if keep else np.zeros(0, np.int64)
        pseudo = np.zeros(cells.size, ev.dtype)
        pseudo["kind"], pseudo["seg"] = TOK_EVENT, self.seg
        pseudo["x"], pseudo["y"] = cells % beta, cells // beta
        pseudo["tick"], pseudo["p"] = self.word[cells] >> 1, self.word[cells] & 1
        rec = slot_records(self.cfg, np.concatenate([pseudo, ev]) if cells.size else ev)
        rec = rec[cells.size:]
        last = int(ev["seg"][-1])
        if last != self.seg:
            self.word[:] = -1
            self.seg = last
        sel = np.flatnonzero(ev["seg"] == last)
        cell = ev["y"][sel].astype(np.int64) * beta + ev["x"][sel]
        lastw = np.full(beta * beta, -1, np.int64)
        np.maximum.at(lastw, cell, sel)                   # last event of each cell
        hit = np.flatnonzero(lastw >= 0)
        e = ev[lastw[hit]]
        mask = (1 << self.cfg.tick_bits) - 1
        self.word[hit] = (e["tick"].astype(np.int64) & mask) << 1 | e["p"]
        return rec

    def reset_to(self, seg: int) -> None:
        """Segments before `seg` are over (a RESET): forget their words."""
        if seg != self.seg:
            self.word[:] = -1
            self.seg = seg


def edge_list(cfg: Config, slots: EdgeSlots, events: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The graph as (target, source) event indices, self loops first, for the float model."""
    n = len(events)
    src = np.concatenate([s.copy() for _, _, s in neighbour_sources(cfg, events)]) if n else \
        np.zeros((0, N_SLOTS), np.int32)
    src[src < segment_starts(events)[:, None]] = -1
    tgt_n, slot_n = np.nonzero(slots.connected)
    idx = np.arange(n, dtype=np.int64)
    return (np.concatenate([idx, tgt_n]), np.concatenate([idx, src[tgt_n, slot_n].astype(np.int64)]))
