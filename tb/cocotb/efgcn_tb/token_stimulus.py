"""Golden-model stimulus for the token ports: random sensor streams, the golden tokens and edge
slots of a stream, random slot records, and Token beats for golden tokens."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from efgcn.config import N_SLOTS, Config
from efgcn.golden import graph, packing, stream
from efgcn.golden.graph import EdgeSlots
from efgcn_tb.tokens import TOK_EVENT, Token

EVENTS_DTYPE = np.dtype([("t", "<i8"), ("x", "<i8"), ("y", "<i8"), ("p", "<i8"), ("kind", "u1")])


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
