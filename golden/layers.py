"""Integer reference of every compute stage (docs/contracts.md §5-§8).

Channel data is dense: `Channel.adj` [G, G] int64 (18-bit pooled adjacency, bit 4 = the vertex
exists) and `Channel.feat` [G, G, dim] codes, indexed [y, x]. Cells that do not exist hold 0.
"""
from __future__ import annotations

import dataclasses
import functools

import numpy as np

from efgcn.config import ADJ_BITS, ADJ_SELF_BIT, EDGE_OFFSETS, N_SLOTS, Config, adj_bit, adj_offset
from efgcn.golden.graph import EdgeSlots
from efgcn.golden.quant import LayerParams, requantise, signed_code

SELF = 1 << ADJ_SELF_BIT
DX = np.array([d[0] for d in EDGE_OFFSETS], np.int64)
DY = np.array([d[1] for d in EDGE_OFFSETS], np.int64)


@functools.lru_cache(maxsize=None)
def _shared_zeros(size: int, dim: int) -> tuple[np.ndarray, np.ndarray]:
    adj, feat = np.zeros((size, size), np.int64), np.zeros((size, size, dim), np.int64)
    adj.flags.writeable = feat.flags.writeable = False
    return adj, feat


@dataclasses.dataclass
class Channel:
    seg: int
    index: int                # absolute channel number within its segment
    adj: np.ndarray           # [G, G] int64
    feat: np.ndarray          # [G, G, dim] int64 codes

    @property
    def exists(self) -> np.ndarray:
        return (self.adj & SELF) != 0

    @classmethod
    def empty(cls, seg: int, index: int, size: int, dim: int) -> "Channel":
        return cls(seg, index, np.zeros((size, size), np.int64), np.zeros((size, size, dim), np.int64))

    @classmethod
    def empty_view(cls, seg: int, index: int, size: int, dim: int) -> "Channel":
        """An empty channel whose arrays are shared read-only zeros (one pair per shape): what
        a run of silence in a record hands out."""
        return cls(seg, index, *_shared_zeros(size, dim))

    def records(self) -> list[tuple[int, int, int, tuple[int, ...]]]:
        """One (address y*G + x, adj, features) per existing vertex, row-major."""
        g = self.adj.shape[0]
        ys, xs = np.nonzero(self.exists)
        return [(int(y) * g + int(x), int(self.adj[y, x]), tuple(int(v) for v in self.feat[y, x]))
                for y, x in zip(ys, xs)]


# ---- conv1 (event by event) -----------------------------------------------------------------
def conv1_tables(lp: LayerParams, pol_code: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Every possible conv1 message is one of 29 slots x 4 dt x 2 polarities, plus 2 self
    loops: precompute their requantised codes. Returns (nb [29, 4, 2, dim], self [2, dim])."""
    pc = np.asarray(pol_code, np.int64)
    s, dt, p = np.meshgrid(np.arange(N_SLOTS), np.arange(4), np.arange(2), indexing="ij")
    vin = np.stack([pc[p], signed_code(lp.pos_code, DX[s]), signed_code(lp.pos_code, DY[s]),
                    -signed_code(lp.dt_code, dt)], axis=-1)            # [29, 4, 2, 4]
    nb = requantise(vin @ lp.weight.T + lp.bias, lp.mult, lp.shift, lp.zp_out, lp.bits)
    vself = np.stack([pc, np.zeros(2, np.int64), np.zeros(2, np.int64), np.zeros(2, np.int64)], -1)
    me = requantise(vself @ lp.weight.T + lp.bias, lp.mult, lp.shift, lp.zp_out, lp.bits)
    return nb, me


def conv1(lp: LayerParams, pol_code: tuple[int, int], events: np.ndarray,
          slots: EdgeSlots) -> np.ndarray:
    """[N, dim] output codes: max over the self loop and the connected slots, floored at zp."""
    return conv1_records(lp, pol_code, events, slot_record_array(slots))


def slot_record_array(slots: EdgeSlots) -> np.ndarray:
    """[N, 29] uint8 records {pol, dt[1:0], connected}, 0 when not connected."""
    c = slots.connected.astype(np.uint8)
    return (c | slots.dt.astype(np.uint8) << 1 | slots.pol.astype(np.uint8) << 3) * c


SUB = 1 << 15            # events per vectorised step: bounds the [n, 29, dim] temporaries


def _slot_pairs(rec: np.ndarray) -> np.ndarray:
    """[15, n] index of (slot pair j, record of slot 2j, record of slot 2j+1) into a pair
    table of 15 x 256 rows (slot 29 pairs with an always-unconnected slot)."""
    r = np.zeros((len(rec), 2 * _PAIRS), np.int32)
    r[:, :N_SLOTS] = rec
    return (r[:, 0::2] << 4 | r[:, 1::2]).T + (np.arange(_PAIRS, dtype=np.int32) * 256)[:, None]


_PAIRS = (N_SLOTS + 1) // 2
_R = np.arange(256)


def conv1_records(lp: LayerParams, pol_code: tuple[int, int], events: np.ndarray,
                  rec: np.ndarray, dtype=np.int64) -> np.ndarray:
    """conv1 from slot records: every message code is looked up in a table (unconnected
    records give 0, below every code), two slots per look-up, then max over the pairs.
    dtype: of the result (codes fit uint8; the streaming pipeline keeps them so)."""
    nb, me = conv1_tables(lp, pol_code)
    r = np.arange(16)
    single = np.where((r & 1)[None, :, None] != 0, nb[:, (r >> 1) & 3, r >> 3], 0)  # [29, 16, d]
    single = np.concatenate([single, np.zeros((2 * _PAIRS - N_SLOTS,) + single.shape[1:],
                                              single.dtype)])
    pair = np.maximum(single[0::2][:, _R >> 4], single[1::2][:, _R & 15])     # [15, 256, d]
    dim = pair.shape[-1]
    table = np.ascontiguousarray(pair.reshape(_PAIRS * 256, dim).astype(np.uint8))
    # a row of codes as one item: take() of whole rows is far faster than fancy indexing
    rows = table.view(np.uint64) if dim % 8 == 0 else table.view(f"V{dim}")
    out = np.maximum(me[events["p"].astype(np.int64)], lp.zp_out).astype(dtype)
    for a in range(0, len(rec), SUB):
        idx = _slot_pairs(rec[a:a + SUB])
        m = rows.take(idx, axis=0).view(np.uint8).reshape(_PAIRS, -1, dim).max(axis=0)
        out[a:a + SUB] = np.maximum(out[a:a + SUB], m)
    return out


# ---- pool1 (4x4x4, event by event read-modify-write) ----------------------------------------
def event_adjacency(cfg: Config, events: np.ndarray, slots: EdgeSlots) -> np.ndarray:
    """18-bit pooled adjacency contributed by each event (contracts §6)."""
    return event_adjacency_records(events, slot_record_array(slots))


def _adjacency_table() -> np.ndarray:
    """[64 (x%4, y%4, tick%4), 15 slot pairs, 256 record pairs] -> the adjacency bits the two
    slots set (0 for unconnected records): pdx = (x%4 + dx)//4, pdt = 1 iff tick%4 < dt."""
    ctx = np.arange(64)
    xm, ym, tm = ctx[:, None, None] >> 4, (ctx[:, None, None] >> 2) & 3, ctx[:, None, None] & 3
    r = np.arange(16)[None, None, :]
    dt = (r >> 1) & 3
    pdx = (xm + DX[None, :, None]) // 4
    pdy = (ym + DY[None, :, None]) // 4
    pdt = (tm < dt).astype(np.int64)
    bit = 9 * pdt + 3 * (pdy + 1) + (pdx + 1)
    single = np.where((r & 1) != 0, np.left_shift(1, bit), 0)              # [64, 29, 16]
    single = np.concatenate([single, np.zeros((64, 2 * _PAIRS - N_SLOTS, 16), single.dtype)], 1)
    return (single[:, 0::2][:, :, _R >> 4] | single[:, 1::2][:, :, _R & 15]).astype(np.int32)


_ADJ_TABLE = _adjacency_table().reshape(-1)


def event_adjacency_records(events: np.ndarray, rec: np.ndarray) -> np.ndarray:
    """event_adjacency from slot records (one table look-up per pair of slots)."""
    x, y, tick = (events[k].astype(np.int32) for k in ("x", "y", "tick"))
    ctx = ((x & 3) << 4 | (y & 3) << 2 | (tick & 3)) * (_PAIRS * 256)
    adj = np.full(len(events), SELF, np.int64)
    for a in range(0, len(rec), SUB):
        idx = _slot_pairs(rec[a:a + SUB]) + ctx[a:a + SUB]
        adj[a:a + SUB] |= np.bitwise_or.reduce(_ADJ_TABLE.take(idx), axis=0)
    return adj


def group_ids(*keys: np.ndarray) -> np.ndarray:
    """Dense id of each row's key tuple (equal tuples, equal ids; ids in sorted key order).
    No packing of keys into one integer, so no key ever collides."""
    n = len(keys[0])
    if n == 0:
        return np.zeros(0, np.int64)
    order = np.lexsort(keys[::-1])
    change = np.zeros(n, bool)
    for k in keys:
        ks = k[order]
        change[1:] |= ks[1:] != ks[:-1]
    ids = np.empty(n, np.int64)
    ids[order] = np.cumsum(change)
    return ids


def running_max_by_group(group: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Running max of `values` within runs of equal `group`, in array order (values >= 0).
    Rows are sorted stably by group; an offset per group makes one accumulate do it."""
    if len(group) == 0:
        return values.copy()
    order = np.argsort(group, kind="stable")
    g = group[order]
    rank = np.cumsum(np.concatenate([[0], g[1:] != g[:-1]]))
    big = int(values.max(initial=0)) + 1
    v = values[order] + (rank * big).reshape((-1,) + (1,) * (values.ndim - 1))
    acc = np.maximum.accumulate(v, axis=0) - (rank * big).reshape(v.shape[:1] + (1,) * (v.ndim - 1))
    out = np.empty_like(values)
    out[order] = acc
    return out


def pool1_writes(cfg: Config, events: np.ndarray, feats: np.ndarray,
                 slots: EdgeSlots) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per event, the value the read-modify-write puts into its pool1 cell:
    (address (y//4)*G1 + x//4, adjacency after OR, features after max)."""
    g1 = cfg.beta // 4
    addr = (events["y"].astype(np.int64) // 4) * g1 + events["x"].astype(np.int64) // 4
    group = group_ids(events["seg"].astype(np.int64), events["chan"].astype(np.int64), addr)
    eadj = event_adjacency(cfg, events, slots)
    bits = (eadj[:, None] >> np.arange(ADJ_BITS)) & 1
    adj_run = (running_max_by_group(group, bits) << np.arange(ADJ_BITS)).sum(axis=1)
    feat_run = running_max_by_group(group, feats.astype(np.int64))
    return addr, adj_run, feat_run


def pool1_channel(cfg: Config, seg: int, chan: int, events: np.ndarray, feats: np.ndarray,
                  eadj: np.ndarray) -> Channel:
    """Contents of the pool1 memory when channel (seg, chan) closes."""
    g1 = cfg.beta // 4
    ch = Channel.empty(seg, chan, g1, feats.shape[1])
    sel = (events["seg"] == seg) & (events["chan"] == chan)
    y1, x1 = events["y"][sel].astype(np.int64) // 4, events["x"][sel].astype(np.int64) // 4
    np.bitwise_or.at(ch.adj, (y1, x1), eadj[sel])
    np.maximum.at(ch.feat, (y1, x1), feats[sel].astype(np.int64))
    return ch


class Pool1Cells:
    """pool1 contents of every (seg, chan) that has events in one chunk of events (in stream
    order, so grouped by channel): one sort, then OR / max per cell, stored compactly as
    cells; `channel(key)` builds the dense Channel when it is needed (when it closes), so
    memory follows the events, not the channels."""

    def __init__(self, cfg: Config, events: np.ndarray, feats: np.ndarray, eadj: np.ndarray):
        n = len(events)
        self.g1, self.dim = cfg.beta // 4, feats.shape[1]
        g2 = self.g1 * self.g1
        self.where: dict[tuple[int, int], tuple[int, int]] = {}
        if n == 0:
            return
        seg, chan = events["seg"].astype(np.int64), events["chan"].astype(np.int64)
        first = np.ones(n, bool)
        first[1:] = (seg[1:] != seg[:-1]) | (chan[1:] != chan[:-1])
        lid = np.cumsum(first) - 1                          # channel, local to this chunk
        addr = (events["y"].astype(np.int64) // 4) * self.g1 + events["x"].astype(np.int64) // 4
        key = lid * g2 + addr                               # lid < n, addr < g1^2: no collision
        order = np.argsort(key, kind="stable")
        k = key[order]
        cut = np.flatnonzero(np.concatenate([[True], k[1:] != k[:-1]]))
        self.adj = np.bitwise_or.reduceat(eadj[order], cut)
        self.feat = np.maximum.reduceat(feats[order], cut, axis=0)
        self.addr = k[cut] % g2
        heads = np.flatnonzero(first)
        bounds = np.searchsorted(k[cut] // g2, np.arange(len(heads) + 1))
        self.where = {(int(seg[h]), int(chan[h])): (int(bounds[j]), int(bounds[j + 1]))
                      for j, h in enumerate(heads)}

    def keys(self):
        return self.where.keys()

    def channel(self, key: tuple[int, int]) -> Channel:
        a, b = self.where[key]
        ch = Channel.empty(key[0], key[1], self.g1, self.dim)
        ch.adj.reshape(-1)[self.addr[a:b]] = self.adj[a:b]
        ch.feat.reshape(-1, self.dim)[self.addr[a:b]] = self.feat[a:b]
        return ch


def pool1_channels(cfg: Config, events: np.ndarray, feats: np.ndarray,
                   eadj: np.ndarray) -> list[Channel]:
    """pool1 contents of every (seg, chan) that has events in `events`, in order."""
    cells = Pool1Cells(cfg, events, feats, eadj)
    return [cells.channel(k) for k in cells.keys()]


def merge_channels(a: Channel, b: Channel) -> Channel:
    """One channel from two parts of its events (OR of adjacency, max of features)."""
    return Channel(a.seg, a.index, a.adj | b.adj, np.maximum(a.feat, b.feat))


# ---- synchronous conv (one temporal channel) ------------------------------------------------
def _matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b as int64 without BLAS: these products are small, and a threaded BLAS on a busy
    machine spins for many times the work (einsum's own loop runs on the calling thread)."""
    return np.einsum("ij,jk->ik", a, b).astype(np.int64)


@functools.lru_cache(maxsize=None)
def _inner_cells(g: int) -> np.ndarray:
    """Padded-grid indices of the G x G cells (row-major)."""
    return ((np.arange(g)[:, None] + 1) * (g + 2) + np.arange(g)[None, :] + 1).reshape(-1)


@dataclasses.dataclass
class Projection:
    """Feature part of every message a channel sends, (q - zp_in) @ Wf, for every cell of the
    grid padded by 1: cell i (row-major in the padded [G+2, G+2] grid) sends rows[lut[i]].
    Compact: one row per existing vertex, plus row 0 (zeros: padding, or no channel) and, for
    a real channel, row 1 (an absent cell holds 0, so it sends (0 - zp_in) @ Wf)."""
    lut: np.ndarray             # [(G+2)^2] int64
    rows: np.ndarray            # [k, dim] int64


def project(lp: LayerParams, zp_in: int, ch: Channel | None, g: int) -> Projection:
    """The projection of channel ch (None: no channel, every message part 0). Exact: integer
    partial sums, float32 only while they stay below 2^24 (|q - zp|, |w| <= 255)."""
    gp = g + 2
    lut = np.zeros(gp * gp, np.int64)
    if ch is None:
        return Projection(lut, np.zeros((1, lp.dim), np.int64))
    d_in = ch.feat.shape[2]
    ft = np.float32 if d_in * 255 * 255 < 1 << 24 else np.float64
    wf = lp.weight[:, :d_in].T.astype(ft)
    ex = ch.exists
    if ch.feat[~ex].any():                   # unusual: data in cells that do not exist
        ys, xs = np.mgrid[0:g, 0:g].reshape(2, -1)
    else:                                    # absent cells hold 0: one row for them all
        ys, xs = np.nonzero(ex)
    lut[_inner_cells(g)] = 1
    lut[(ys + 1) * gp + xs + 1] = np.arange(2, 2 + ys.size)
    rows = np.empty((2 + ys.size, lp.dim), np.int64)
    rows[0] = 0
    rows[1] = _matmul(np.full((1, d_in), -zp_in, ft), wf)[0]
    rows[2:] = _matmul((ch.feat[ys, xs] - zp_in).astype(ft), wf)
    return Projection(lut, rows)


def adjacency_bits(adj: np.ndarray) -> np.ndarray:
    """[n, 18] uint8 0/1: bit b of each 18-bit adjacency word."""
    b = np.ascontiguousarray(adj, dtype="<u4").view(np.uint8).reshape(-1, 4)
    return np.unpackbits(b, axis=1, count=ADJ_BITS, bitorder="little")


_BIT_DX = np.array([adj_offset(b)[0] for b in range(ADJ_BITS)], np.int64)
_BIT_DY = np.array([adj_offset(b)[1] for b in range(ADJ_BITS)], np.int64)
_BIT_DT = np.array([adj_offset(b)[2] for b in range(ADJ_BITS)], np.int64)


def message_constants(lp: LayerParams) -> np.ndarray:
    """[18, dim]: bias + the position part of the message of each adjacency bit."""
    pos = np.stack([signed_code(lp.pos_code, _BIT_DX), signed_code(lp.pos_code, _BIT_DY),
                    -signed_code(lp.dt_code, _BIT_DT)], axis=1)
    d_in = lp.weight.shape[1] - 3
    return pos @ lp.weight[:, d_in:].T + lp.bias


def sync_conv(lp: LayerParams, zp_in: int, cur: Channel, prev: Channel | None) -> Channel:
    """PointNetConv over one channel (contracts §7). Linear, so the feature part of every
    message is computed once per source vertex and looked up per adjacency bit."""
    g = cur.adj.shape[0]
    return sync_conv_projected(lp, cur, project(lp, zp_in, cur, g), project(lp, zp_in, prev, g))


def sync_conv_projected(lp: LayerParams, cur: Channel, proj_cur: Projection,
                        proj_prev: Projection, consts: np.ndarray | None = None) -> Channel:
    """sync_conv with the projections of cur and prev given (the streaming pipeline keeps the
    projection of a channel for the next one). Work per message, none for absent vertices.
    Requantisation is monotone (M >= 0), so the max over messages is taken on the
    accumulators and each vertex is requantised once."""
    g = cur.adj.shape[0]
    exists = cur.exists
    out = np.zeros((g, g, lp.dim), np.int64)
    ys, xs = np.nonzero(exists)
    if ys.size:
        consts = message_constants(lp) if consts is None else consts
        a = cur.adj[ys, xs]
        vi, bi = np.nonzero(adjacency_bits(a))
        gp = g + 2
        cell = (ys[vi] + 1 + _BIT_DY[bi]) * gp + xs[vi] + 1 + _BIT_DX[bi]
        prev = _BIT_DT[bi] != 0
        # one table of both projections' rows: prev rows after cur rows
        rows = np.concatenate([proj_cur.rows, proj_prev.rows])
        r = np.where(prev, proj_prev.lut[cell] + len(proj_cur.rows), proj_cur.lut[cell])
        acc = rows.take(r, axis=0)
        acc += consts.take(bi, axis=0)
        starts = np.flatnonzero(np.concatenate([[True], vi[1:] != vi[:-1]]))
        best = np.maximum.reduceat(acc, starts, axis=0)
        out[ys, xs] = np.maximum(requantise(best, lp.mult, lp.shift, lp.zp_out, lp.bits),
                                 lp.zp_out)
    return Channel(cur.seg, cur.index, np.where(exists, cur.adj, 0), out)


# ---- pool2 (2x2x2) and the final pool --------------------------------------------------------
def _pool_bit_table(factor: int) -> np.ndarray:
    """[factor (t position), factor (x % f), factor (y % f), 18 bits] -> the pooled bit of an
    input bit (dx, dy, dt): pdx = (x%f + dx)//f, pdy likewise, pdt = 1 iff tpos - dt < 0;
    the self bit maps to itself."""
    t = np.arange(factor)[:, None, None, None]
    xm = np.arange(factor)[None, :, None, None]
    ym = np.arange(factor)[None, None, :, None]
    pdx = (xm + _BIT_DX) // factor
    pdy = (ym + _BIT_DY) // factor
    pdt = ((t - _BIT_DT) < 0).astype(np.int64)
    return 9 * pdt + 3 * (pdy + 1) + (pdx + 1)


_POOL_TABLES: dict[int, np.ndarray] = {}


def pool_channels(parts: list[Channel | None], factor: int, seg: int, index: int) -> Channel:
    """Pool `factor` consecutive channels by `factor` in x, y, t (contracts §8); parts are
    the input channels index*factor ... index*factor + factor - 1 in order (None: an empty
    channel, which contributes nothing)."""
    real = [ch for ch in parts if ch is not None]
    g = real[0].adj.shape[0] if real else 0
    dim = real[0].feat.shape[2] if real else 0
    out = Channel.empty(seg, index, g // factor, dim)
    table = _POOL_TABLES.get(factor)
    if table is None:
        table = _POOL_TABLES[factor] = _pool_bit_table(factor)
    for tpos, ch in enumerate(parts):
        if ch is None:
            continue
        ys, xs = np.nonzero(ch.exists)
        if not ys.size:
            continue
        a = ch.adj[ys, xs]
        bits = adjacency_bits(a).astype(np.int64)
        masks = bits << table[tpos, xs % factor, ys % factor]
        adj = np.bitwise_or.reduce(masks, axis=1) | SELF
        np.bitwise_or.at(out.adj, (ys // factor, xs // factor), adj)
        np.maximum.at(out.feat, (ys // factor, xs // factor), ch.feat[ys, xs])
    return out


def output_grid(cfg: Config, parts: list[Channel | None], zp5: int) -> np.ndarray:
    """Final pool of p_out conv5 channels into the [4, 4, dim] grid; empty cells hold zp5
    (a None part is an empty channel; at least one part is a Channel)."""
    grid = pool_channels(parts, cfg.p_out, next(p.seg for p in parts if p is not None), 0)
    return np.where(grid.exists[..., None], np.maximum(grid.feat, zp5), zp5)


__all__ = ["Channel", "conv1", "conv1_tables", "event_adjacency", "pool1_writes", "pool1_channel",
           "sync_conv", "pool_channels", "output_grid", "adj_bit"]
