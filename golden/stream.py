"""Input stage: beats -> normalised token stream (docs/contracts.md §2-§4).

Output tokens, in stream order:
  EVENT (xn, yn, tick, p, chan = tick // 4)  - a vertex
  CLOSE (chan)                               - pool1 channel `chan` is complete
  RESET                                      - all state cleared, timeline unstarted
Refused beats are reported with their input index and reason; they change nothing.

`Normaliser` is the input stage as a state machine fed chunk by chunk (what the streaming
pipeline uses); runs of CLOSE tokens come out as ranges, so a long silence costs O(1).
`normalise` / `normalise_beats` run it over a whole stream and expand the ranges into the
full token array (the transaction record the scoreboards compare).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from efgcn.config import Config
from efgcn.golden import packing

TOK_EVENT, TOK_CLOSE, TOK_RESET = 0, 1, 2
TOKEN_DTYPE = np.dtype([("kind", "u1"), ("x", "<i4"), ("y", "<i4"), ("tick", "<i8"),
                        ("p", "u1"), ("chan", "<i8"), ("seg", "<i4"), ("src", "<i8")])
# Non-EVENT tokens in compact form, in token order: a run of CLOSE tokens for channels
# lo .. hi-1 (kind TOK_CLOSE), or one RESET (kind TOK_RESET, lo = hi = 0). `at` = number of
# the chunk's EVENT tokens that come before the row; `src` = input index of the beat.
OP_DTYPE = np.dtype([("kind", "u1"), ("seg", "<i8"), ("lo", "<i8"), ("hi", "<i8"),
                     ("src", "<i8"), ("at", "<i8")])
REFUSE_MALFORMED, REFUSE_OUT_OF_SENSOR, REFUSE_BACKWARDS = 1, 2, 3
REFUSE_NAMES = {REFUSE_MALFORMED: "malformed", REFUSE_OUT_OF_SENSOR: "out_of_sensor",
                REFUSE_BACKWARDS: "backwards"}
HALF = 1 << 31
WRAP = 1 << 32


@dataclasses.dataclass
class Normalised:
    tokens: np.ndarray           # TOKEN_DTYPE
    refused_idx: np.ndarray      # input indices of refused beats
    refused_why: np.ndarray      # REFUSE_* per refused beat

    @property
    def events(self) -> np.ndarray:
        return self.tokens[self.tokens["kind"] == TOK_EVENT]

    def refused_counts(self) -> dict[str, int]:
        return {name: int(np.sum(self.refused_why == code)) for code, name in REFUSE_NAMES.items()}


@dataclasses.dataclass
class NormChunk:
    """What one chunk of input produces: EVENT tokens, CLOSE runs and RESETs (OP_DTYPE)
    in token order, and the refused beats (input indices and reasons)."""
    events: np.ndarray
    ops: np.ndarray
    refused_idx: np.ndarray
    refused_why: np.ndarray


def channels_per_output(cfg: Config) -> int:
    return cfg.ticks_per_output // 4


def _extend_time(ts: np.ndarray, now0: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Extended time for timed beats of one segment (wire timestamps, 32 bit), continuing
    from `now0` (None: unstarted, the first beat starts the timeline).
    Returns (now per beat, accepted mask)."""
    n = ts.size
    if n == 0:
        return np.zeros(0, np.int64), np.zeros(0, bool)
    if now0 is None:
        base, first_d = int(ts[0]), 0
    else:
        base, first_d = int(now0), (int(ts[0]) - int(now0)) % WRAP
    d = (ts[1:] - ts[:-1]) % WRAP
    if first_d < HALF and not np.any(d >= HALF):   # fast path: nothing goes backwards
        now = np.empty(n, np.int64)
        now[0] = base + first_d
        now[1:] = now[0] + np.cumsum(d)
        return now, np.ones(n, bool)
    now = np.zeros(n, np.int64)
    ok = np.zeros(n, bool)
    cur = base
    for i in range(n):
        di = (int(ts[i]) - cur) % WRAP if (i or now0 is not None) else 0
        if di < HALF:
            cur += di
            now[i], ok[i] = cur, True
    return now, ok


class Normaliser:
    """The input stage, fed chunks of beats in order; carries the segment number, whether the
    timeline started, `now` and the open channel from one chunk to the next."""

    def __init__(self, cfg: Config):
        self.cfg = cfg
        self.cpo = channels_per_output(cfg)
        self.seg = 0
        self.now: int | None = None          # None: unstarted
        self.open_chan = 0                   # the channel the next timed beat closes from

    def feed(self, kind, ts, x, y, p, malformed, src) -> NormChunk:
        """One chunk: per-beat fields (kind, 32-bit ts, x, y, p, malformed) and the input
        index `src` each beat reports as (refusals, token src)."""
        cfg, cpo = self.cfg, self.cpo
        n = kind.size
        malformed = malformed | (kind > packing.KIND_RESET)
        why = np.zeros(n, np.int8)
        why[malformed] = REFUSE_MALFORMED
        is_ev = (kind == packing.KIND_EVENT) & ~malformed
        why[is_ev & ((x >= cfg.sensor_w) | (y >= cfg.sensor_h))] = REFUSE_OUT_OF_SENSOR
        timed = ((kind == packing.KIND_EVENT) | (kind == packing.KIND_ADVANCE)) & (why == 0)
        is_reset = (kind == packing.KIND_RESET) & ~malformed
        ev_parts, op_parts, n_ev = [], [], 0
        bounds = np.concatenate([[0], np.flatnonzero(is_reset), [n]])
        for s in range(len(bounds) - 1):
            lo = bounds[s] if s == 0 else bounds[s] + 1
            hi = bounds[s + 1]
            idx = np.flatnonzero(timed[lo:hi]) + lo
            started = self.now is not None
            now, ok = _extend_time(ts[idx], self.now)
            why[idx[~ok]] = REFUSE_BACKWARDS
            idx, now = idx[ok], now[ok]
            if idx.size:
                tick = now * cfg.beta // cfg.time_window_us
                chan = tick // 4
                first = self.open_chan if started else (int(chan[0]) // cpo) * cpo
                prev = np.concatenate([[first], chan[:-1]])
                ev = kind[idx] == packing.KIND_EVENT
                pas = np.flatnonzero(chan > prev)               # beats that close channels
                if pas.size:
                    op = np.zeros(pas.size, OP_DTYPE)
                    op["kind"], op["seg"] = TOK_CLOSE, self.seg
                    op["lo"], op["hi"], op["src"] = prev[pas], chan[pas], src[idx[pas]]
                    op["at"] = n_ev + np.cumsum(ev)[pas] - ev[pas]
                    op_parts.append(op)
                e = idx[ev]
                t = np.zeros(e.size, TOKEN_DTYPE)
                t["kind"], t["seg"], t["src"] = TOK_EVENT, self.seg, src[e]
                t["x"] = x[e] * cfg.beta // cfg.sensor_w
                t["y"] = y[e] * cfg.beta // cfg.sensor_h
                t["tick"], t["chan"], t["p"] = tick[ev], chan[ev], p[e]
                ev_parts.append(t)
                n_ev += e.size
                self.now, self.open_chan = int(now[-1]), int(chan[-1])
            if s < len(bounds) - 2:                        # this part ends with a RESET
                r = bounds[s + 1]
                rows = []
                if self.now is not None:                   # flush to the end of the period
                    rows.append((TOK_CLOSE, self.seg, self.open_chan,
                                 (self.open_chan // cpo + 1) * cpo, src[r], n_ev))
                rows.append((TOK_RESET, self.seg, 0, 0, src[r], n_ev))
                op_parts.append(np.array(rows, OP_DTYPE))
                self.seg += 1
                self.now, self.open_chan = None, 0
        refused = np.flatnonzero(why)
        return NormChunk(np.concatenate(ev_parts) if ev_parts else np.zeros(0, TOKEN_DTYPE),
                         np.concatenate(op_parts) if op_parts else np.zeros(0, OP_DTYPE),
                         src[refused].astype(np.int64), why[refused].astype(np.int64))


def expand_tokens(events: np.ndarray, ops: np.ndarray) -> np.ndarray:
    """The full token array: EVENT tokens with every CLOSE run expanded, in stream order."""
    n_tok = ops["hi"] - ops["lo"] + (ops["kind"] == TOK_RESET)
    out = np.zeros(len(events) + int(n_tok.sum()), TOKEN_DTYPE)
    # position of op row j's first token: events before it + tokens of earlier rows
    op_pos = ops["at"] + np.cumsum(n_tok) - n_tok
    row = np.repeat(np.arange(len(ops)), n_tok)
    rank = np.arange(row.size) - (np.cumsum(n_tok) - n_tok)[row]
    pos = op_pos[row] + rank
    o = ops[row]
    out["kind"][pos] = o["kind"]
    out["chan"][pos] = np.where(o["kind"] == TOK_CLOSE, o["lo"] + rank, 0)
    out["seg"][pos], out["src"][pos] = o["seg"], o["src"]
    # EVENT token i goes after the op tokens of every row with at <= i
    before = np.searchsorted(ops["at"], np.arange(len(events)), side="right")
    tok_before = np.concatenate([[0], np.cumsum(n_tok)])[before]
    out[np.arange(len(events)) + tok_before] = events
    return out


def _whole(cfg: Config, chunks) -> Normalised:
    norm = Normaliser(cfg)
    evs, ops, ridx, rwhy = [], [], [], []
    for f in chunks:
        c = norm.feed(*f)
        evs.append(c.events), ridx.append(c.refused_idx), rwhy.append(c.refused_why)
        op = c.ops.copy()
        op["at"] += sum(len(e) for e in evs[:-1])
        ops.append(op)
    ev = np.concatenate(evs) if evs else np.zeros(0, TOKEN_DTYPE)
    op = np.concatenate(ops) if ops else np.zeros(0, OP_DTYPE)
    return Normalised(expand_tokens(ev, op),
                      np.concatenate(ridx) if ridx else np.zeros(0, np.int64),
                      np.concatenate(rwhy) if rwhy else np.zeros(0, np.int64))


def beat_fields(beats, base: int = 0) -> tuple:
    """Normaliser.feed arguments for packed input beats (input index = beat index)."""
    f = packing.unpack_input(beats)
    return (f["kind"], f["t"], f["x"], f["y"], f["p"], f["malformed"],
            np.arange(base, base + len(f["kind"]), dtype=np.int64))


def normalise_beats(cfg: Config, beats) -> Normalised:
    """Golden input stage for packed 64-bit beats (what the RTL sees)."""
    return _whole(cfg, [beat_fields(beats)])


def normalise(cfg: Config, events: np.ndarray) -> Normalised:
    """Golden input stage for a structured event array (efgcn.events), converted to beats as
    the host does it (`packing.BeatMaker`: ADVANCE beats inserted into gaps of 2^31 us or
    more); input indices (refusals, token src) are record indices."""
    return _whole(cfg, [packing.BeatMaker(cfg.sensor_w, cfg.sensor_h).fields(events)])
