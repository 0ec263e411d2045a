"""THE word layouts of the core's streams (docs/contracts.md §2, §9).

Shared by the golden model, the cocotb drivers/monitors and the board runtime, so there is
exactly one definition of every bit position.
"""
from __future__ import annotations

import numpy as np

KIND_EVENT, KIND_ADVANCE, KIND_RESET, KIND_MALFORMED = 0, 1, 2, 3
TS_MASK = (1 << 32) - 1
X_SHIFT, Y_SHIFT, P_SHIFT, RSV_SHIFT, KIND_SHIFT = 32, 44, 56, 57, 62
COORD_MASK = (1 << 12) - 1
RSV_MASK = (1 << 5) - 1


def pack_input(kind, t, x, y, p) -> np.ndarray:
    """Input beats (uint64) from per-beat fields; t is taken modulo 2^32 as on the wire."""
    kind = np.asarray(kind, dtype=np.uint64)
    t = np.asarray(t, dtype=np.uint64) & np.uint64(TS_MASK)
    x = np.asarray(x, dtype=np.uint64)
    y = np.asarray(y, dtype=np.uint64)
    p = np.asarray(p, dtype=np.uint64)
    if np.any(x > COORD_MASK) or np.any(y > COORD_MASK) or np.any(p > 1):
        raise ValueError("x and y must fit 12 bits and p one bit to be packed into a beat")
    return (t | (x << np.uint64(X_SHIFT)) | (y << np.uint64(Y_SHIFT)) | (p << np.uint64(P_SHIFT))
            | (kind << np.uint64(KIND_SHIFT)))


def pack_events(events: np.ndarray) -> np.ndarray:
    """Beats for a structured event array (fields t, x, y, p, kind; see efgcn.events)."""
    return pack_input(events["kind"], events["t"], events["x"], events["y"], events["p"])


# Host side: event records -> input beats. The 32-bit beat carries a step of less than 2^31
# us (contracts §3); a longer silence in a file becomes ADVANCE beats, each less than 2^31 us
# after the one before, so a gap of any length reaches the core exactly.
MAX_STEP = (1 << 31) - 1


class BeatMaker:
    """Converts event records (efgcn.events arrays) to input-beat fields chunk by chunk,
    inserting ADVANCE beats at m + k*MAX_STEP before a timed record whose timestamp is 2^31 us
    or more after m, the latest accepted-looking timed record of its segment (EVENT inside the
    sensor, or ADVANCE). Exact for records whose timestamps never go backwards within a
    segment (every validated file); other records go through unchanged, and the core decides
    on their 32-bit timestamp as always."""

    def __init__(self, sensor_w: int, sensor_h: int):
        self.w, self.h = sensor_w, sensor_h
        self.m: int | None = None        # latest timed t of the open segment; None: none yet
        self.base = 0                    # input index of the next record

    def fields(self, events: np.ndarray) -> tuple:
        """Normaliser.feed arguments for the next chunk of records: (kind, ts mod 2^32, x, y,
        p, malformed, record index of each beat; an inserted beat reports the record it
        precedes)."""
        n = len(events)
        kind = events["kind"].astype(np.uint8)
        t = events["t"].astype(np.uint64)
        x, y = events["x"].astype(np.int64), events["y"].astype(np.int64)
        p = events["p"].astype(np.int64)
        src = np.arange(self.base, self.base + n, dtype=np.int64)
        self.base += n
        timed = ((kind == KIND_EVENT) & (x < self.w) & (y < self.h)) | (kind == KIND_ADVANCE)
        is_reset = kind == KIND_RESET
        ins_at, ins_t = self._gaps(t, timed, is_reset)
        ts = (t & np.uint64(TS_MASK)).astype(np.int64)
        if ins_at.size:                  # rare: insert ADVANCE beats before records ins_at
            pos = np.searchsorted(ins_at, np.arange(n), side="right") + np.arange(n)
            m = n + ins_at.size
            k2, ts2 = np.full(m, KIND_ADVANCE, np.uint8), np.zeros(m, np.int64)
            x2, y2, p2 = np.zeros(m, np.int64), np.zeros(m, np.int64), np.zeros(m, np.int64)
            src2 = np.empty(m, np.int64)
            k2[pos], ts2[pos], x2[pos], y2[pos], p2[pos], src2[pos] = kind, ts, x, y, p, src
            ipos = np.setdiff1d(np.arange(m), pos, assume_unique=True)
            ts2[ipos] = (ins_t & np.uint64(TS_MASK)).astype(np.int64)
            src2[ipos] = src[ins_at]
            kind, ts, x, y, p, src = k2, ts2, x2, y2, p2, src2
        return kind, ts, x, y, p, np.zeros(kind.size, bool), src

    def _gaps(self, t, timed, is_reset) -> tuple[np.ndarray, np.ndarray]:
        """(record index, ADVANCE time) of every beat to insert, in order."""
        ti = np.flatnonzero(timed)
        seg = np.cumsum(is_reset)[ti]                 # resets before each timed record
        tt = t[ti]
        first = np.ones(ti.size, bool)
        first[1:] = seg[1:] != seg[:-1]
        carried = (seg == 0) & (self.m is not None)   # continues the previous chunk's segment
        prev = np.concatenate([[0], tt[:-1]]).astype(np.uint64)
        if self.m is not None and ti.size:
            prev[0] = self.m
        has_prev = ~first | carried
        fwd = tt >= prev
        big = has_prev & fwd & (tt - prev >= np.uint64(1 << 31))
        if is_reset.any():
            last_reset = int(np.flatnonzero(is_reset)[-1])
            tail = ti > last_reset
            self_m = int(tt[tail].max()) if tail.any() else None
        else:
            self_m = max(self.m, int(tt.max())) if (self.m is not None and ti.size) else \
                (int(tt.max()) if ti.size else self.m)
        if not big.any():              # the running maximum is >= prev: no gap anywhere
            self.m = self_m
            return np.zeros(0, np.int64), np.zeros(0, np.uint64)
        if np.all(fwd | ~has_prev):      # never backwards: the running maximum is prev
            self.m = self_m
            at, when = [], []
            for j in np.flatnonzero(big):
                v, m = int(tt[j]), int(prev[j])
                k = -(-(v - m - (1 << 31) + 1) // MAX_STEP)
                at.append(np.full(k, ti[j], np.int64))
                when.append(m + MAX_STEP * np.arange(1, k + 1, dtype=object))
            return np.concatenate(at), np.concatenate(when).astype(np.uint64)
        # exact running maximum per segment (timestamps that go backwards, or gaps to fill)
        at, when = [], []
        m = self.m
        for j in range(ti.size):
            if first[j] and not carried[j]:
                m = None
            v = int(tt[j])
            if m is not None and v - m >= 1 << 31:
                k = -(-(v - m - (1 << 31) + 1) // MAX_STEP)
                at += [int(ti[j])] * k
                when += [m + MAX_STEP * i for i in range(1, k + 1)]
                m += MAX_STEP * k
            m = v if m is None else max(m, v)
        self.m = m if not is_reset.any() or (ti.size and ti[-1] > np.flatnonzero(is_reset)[-1]) \
            else None
        return np.array(at, np.int64), np.array(when, np.uint64)


def events_to_beats(events: np.ndarray, sensor_w: int, sensor_h: int) -> np.ndarray:
    """Input beats for an event array as the host sends them (BeatMaker: ADVANCE beats fill
    gaps of 2^31 us or more)."""
    kind, ts, x, y, p, _, _ = BeatMaker(sensor_w, sensor_h).fields(events)
    return pack_input(kind, ts, x, y, p)


def unpack_input(beats) -> dict[str, np.ndarray]:
    """Fields of input beats; `malformed` marks kind 3 or reserved bits set."""
    b = np.asarray(beats, dtype=np.uint64)
    kind = (b >> np.uint64(KIND_SHIFT)).astype(np.uint8)
    rsv = ((b >> np.uint64(RSV_SHIFT)) & np.uint64(RSV_MASK)).astype(np.uint8)
    return {
        "kind": kind,
        "t": (b & np.uint64(TS_MASK)).astype(np.int64),
        "x": ((b >> np.uint64(X_SHIFT)) & np.uint64(COORD_MASK)).astype(np.int64),
        "y": ((b >> np.uint64(Y_SHIFT)) & np.uint64(COORD_MASK)).astype(np.int64),
        "p": ((b >> np.uint64(P_SHIFT)) & np.uint64(1)).astype(np.int64),
        "malformed": (kind == KIND_MALFORMED) | (rsv != 0),
    }


OUT_BEAT_BYTES = 8


def grid_to_beats(grid: np.ndarray) -> np.ndarray:
    """One output burst: grid [4, 4, dim] indexed [gy, gx, f] -> uint64 beats, byte i =
    (4*gy + gx)*dim + f at beat i // 8, bits 8*(i % 8)."""
    flat = np.ascontiguousarray(grid, dtype=np.uint8).reshape(-1)
    if flat.size % OUT_BEAT_BYTES:
        raise ValueError("16*dim must be a multiple of 8 bytes")
    return flat.view("<u8").astype(np.uint64)


def beats_to_grid(beats, dim: int) -> np.ndarray:
    flat = np.asarray(beats, dtype="<u8").view(np.uint8)
    return flat.reshape(4, 4, dim)


# ---- internal RTL words (docs/rtl-interfaces.md) ------------------------------------------
SLOT_W = 4          # bit 0 connected, bits 2:1 dt, bit 3 neighbour polarity


def slot_words(connected, dt, pol) -> list[int]:
    """`tok_slots` of every event: slot s at [4s+3:4s]."""
    c = np.asarray(connected).astype(np.int64)
    rec = c | (np.asarray(dt).astype(np.int64) << 1) | (np.asarray(pol).astype(np.int64) << 3)
    rec = rec * c                                  # unconnected slots are all zero
    out = []
    for row in rec:
        w = 0
        for s, v in enumerate(row.tolist()):
            w |= v << (SLOT_W * s)
        out.append(w)
    return out


def unpack_slot_word(word: int, n_slots: int) -> tuple[list[int], list[int], list[int]]:
    recs = [(word >> (SLOT_W * s)) & 0xF for s in range(n_slots)]
    return [r & 1 for r in recs], [(r >> 1) & 3 for r in recs], [(r >> 3) & 1 for r in recs]


def feat_word(features, bits: int) -> int:
    """Feature vector as one word: feature f at [bits*f +: bits]."""
    w = 0
    for f, v in enumerate(np.asarray(features).tolist()):
        w |= int(v) << (bits * f)
    return w


def unpack_feat_word(word: int, bits: int, dim: int) -> list[int]:
    return [(word >> (bits * f)) & ((1 << bits) - 1) for f in range(dim)]


ADJ_W = 18


def mem_word(adj: int, features, bits: int) -> int:
    """Feature-memory word: adjacency at [17:0], feature f at [18 + bits*f +: bits]."""
    return int(adj) | (feat_word(features, bits) << ADJ_W)
