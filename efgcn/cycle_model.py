"""Channel-level cycle model of the synchronous half: when does each output grid leave the core?

The event half keeps up with any stream the input FIFO accepts (II cycles per event), so the
latency a user sees is the synchronous half's: conv2 and conv3 sweep a pool1 channel, pool2
joins two conv3 channels, conv4 and conv5 sweep it, the final pool joins P_out conv5 channels
into a grid and out_serialise sends 2·dim5 beats. This module replays that schedule channel by
channel from the number of vertices present in each pool1 / pool2 channel, with the per-channel
busy cycles the RTL tests assert exactly (tb/cocotb/test_u_sync_conv.py, test_efgcn_top.py):

* a channel with vertices, paper schedule: 9·dim/m·SIZE² + 9 cycles, whatever it holds;
* a channel with vertices, ``-skip``: #absent + 9·dim/m·#present + 9;
* a channel with vertices, ``-sparse``: #absent + dim/m·Σ(1 + needed offsets) + 9 over the
  present vertices (`sweep_items`; an offset is needed when its adjacency bit of either
  channel is set), or with PAIR (an even dim/m) #absent + dim/(2m)·Σ(needed + those with
  both messages) + 9. This needs each channel's adjacency, so only `grid_timing` (a finished
  record) models it; the streaming observer raises ValueError;
* an empty channel: EMPTY_CHANNEL_CYCLES (the sweep is skipped, rtl/sv/u_sync_conv.sv).

A layer starts a channel when its input is complete and it has finished the previous one; a
pool1 channel closes at its end in real time, (c + 1 − c0)·ΔT(conv2) cycles after the
segment's first channel c0 opened. Fixed hand-offs between stages (a few hundred cycles, under
0.5 % of a paper-size latency) are not modelled, so the model is a slight lower bound;
tests/test_cycle_model.py holds it against latencies the RTL measured. ``-overlap`` (a
consumer starts on rows its producer finished) is not modelled: asking for it raises
ValueError.

`LatencyModel` is fed as the golden model runs (`efgcn.golden.pipeline.stream(...,
observer=model)`), in O(1) memory; `grid_timing` replays a finished `pipeline.run` record.
"""
from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from efgcn.config import ADJ_SELF_BIT, Config

# Busy cycles of a sync conv on a channel without any vertex (u_sync_conv EMPTY_BUSY: the
# sweep is skipped, done and close only; test_u_sync_conv conv_empty_channels asserts it).
EMPTY_CHANNEL_CYCLES = 2


@dataclasses.dataclass(frozen=True)
class GridTiming:
    seg: int
    period: int
    close_cycle: int        # the period's last pool1 channel closes (its end, real-time stream)
    done_cycle: int         # last output beat of the grid
    count: int = 1          # identical periods this entry stands for (a silence)

    @property
    def latency_cycles(self) -> int:
        return self.done_cycle - self.close_cycle


class SweepItems(NamedTuple):
    """-sparse sweep items per output group of a channel (`sweep_items`)."""
    single: int             # Σ over present vertices of the needed offsets (PAIR = 0)
    paired: int             # the same + the offsets that carry both messages (PAIR = 1, per
                            # pair of output groups)


def sweep_items(adj) -> SweepItems:
    """-sparse: the sweep items of a channel. An offset k is needed when adjacency bit k (this
    channel) or 9 + k (the previous one) is set; the centre (k = 4, the self loop) always is,
    for a present vertex. Without PAIR one item per needed offset and output group; with PAIR
    (`efgcn.config.neuron_pairs`) per pair of output groups two items for an offset with both
    messages and one for an offset with one."""
    a = np.asarray(adj, dtype=np.int64)
    present = (a & (1 << ADJ_SELF_BIT)) != 0
    cur = (a | (1 << ADJ_SELF_BIT)) & 0x1FF
    prev = (a >> 9) & 0x1FF
    either, both = np.zeros(a.shape, np.int64), np.zeros(a.shape, np.int64)
    for k in range(9):
        either += ((cur | prev) >> k) & 1
        both += ((cur & prev) >> k) & 1
    return SweepItems(int(either[present].sum()), int((either + both)[present].sum()))


def channel_busy(cfg: Config, layer: int, present: int, items: SweepItems | None = None) -> int:
    """Busy cycles of sync conv `layer` (2..5) on one channel with `present` vertices
    (`items`: its `sweep_items`, needed for -sparse)."""
    if present == 0:
        return EMPTY_CHANNEL_CYCLES
    if cfg.project:
        if cfg.skip_level:
            raise ValueError(f"{cfg.name}: -proj with skipping needs each channel's adjacency "
                             "(proj_busy)")
        return cfg.proj_sweep_cycles(layer)
    per_vertex = cfg.cycles_per_vertex(layer)
    if cfg.skip_offsets:
        if items is None:
            raise ValueError(f"{cfg.name}: -sparse busy needs the channel's sweep items")
        groups = per_vertex // 9
        swept = groups // 2 * items.paired if cfg.pairs_neurons(layer) else groups * items.single
        return (cfg.size(layer) ** 2 - present) + swept + 9
    if cfg.skip_empty:
        return (cfg.size(layer) ** 2 - present) + per_vertex * present + 9
    return per_vertex * cfg.size(layer) ** 2 + 9


PROJ_DRAIN = 9      # u_proj_conv: busy cycles after the back engine's last item is issued


def proj_busy(g: int, ng: int, skip: int, adj, prev_present=None) -> int:
    """Busy cycles of u_proj_conv (-proj, PH = 3) on one channel with at least one vertex:
    the two engines of rtl/sv/u_proj_conv.sv ("Cost", "Coupling") replayed item run by item
    run, exact for the RTL (test_u_sync_conv asserts it on every channel).

    adj: [g, g] adjacency words of the channel; prev_present: [g, g] bools, the previous
    channel's vertices (None: a first channel). ng = DIM/M, skip = SKIP (0, 1, 2).
    The front takes T = 3*ng cycles per cell (1 with SKIP >= 1 for a cell without a vertex
    in either channel); cell c counts as done 4 cycles after its last item. The back takes,
    per vertex, 3*ng items (SKIP 0 / 1), ng*(1 + columns dx = -1, +1 with a message) (SKIP 2)
    or 1 (absent, SKIP >= 1), consecutively, once cells 0 .. min(v + G + 1, G^2 - 1) are
    done. A front cell of row y >= 3 waits until the back's counters reach row y - 2: one
    cycle after the back's last item of row y - 3 when that item is a dx = +1 one, else
    two. Cost: O(G^2) per channel."""
    a = np.asarray(adj, dtype=np.int64).reshape(-1)
    n = g * g
    cur = (a >> ADJ_SELF_BIT) & 1 != 0
    prev = (np.zeros(n, bool) if prev_present is None
            else np.asarray(prev_present, bool).reshape(-1))
    t_cell = 3 * ng
    side_m = np.zeros(n, bool)
    side_p = np.zeros(n, bool)
    for dy in range(3):
        for dt in (0, 1):
            side_m |= (a >> (9 * dt + 3 * dy)) & 1 != 0
            side_p |= (a >> (9 * dt + 3 * dy + 2)) & 1 != 0
    side_m &= cur
    side_p &= cur
    if skip >= 1 and t_cell > 1:
        d_front = np.where(cur | prev, t_cell, 1)
    else:
        d_front = np.full(n, t_cell)
    if skip == 0:
        d_back = np.full(n, t_cell)
        last_k2 = np.ones(n, bool)
    elif skip == 1:
        d_back = np.where(cur, t_cell, 1)
        last_k2 = cur.copy()
    else:
        d_back = np.where(cur, ng * (1 + side_m.astype(int) + side_p), 1)
        last_k2 = side_p
    d_front, d_back = d_front.tolist(), d_back.tolist()
    last_k2 = last_k2.tolist()
    done_t = [0] * n                       # cycle from which front cell c counts as done
    row_t = [0] * (g + 1)                  # cycle from which the back's row counter >= y
    t_front, t_back, v_next, last = 0, 0, 0, 0

    def back_upto(v_end: int):
        nonlocal t_back, v_next, last
        while v_next < v_end:
            v = v_next
            need = min(v + g + 2, n)
            start = max(t_back, done_t[need - 1])
            last = start + d_back[v] - 1
            t_back = last + 1
            if v % g == g - 1:
                row_t[v // g + 1] = last + (1 if last_k2[v] else 2)
            v_next += 1

    for c in range(n):
        y = c // g
        if y >= 3:
            back_upto((y - 2) * g)         # the back's rows <= y - 3
            start = max(t_front, row_t[y - 2])
        else:
            start = t_front
        t_front = start + d_front[c]
        done_t[c] = t_front - 1 + 5
    back_upto(n)
    return last + PROJ_DRAIN


class LatencyModel:
    """Observer of the golden model's synchronous half (pool1 / pool2 channels in the order the
    golden model forms them); collects one `GridTiming` per output grid in `timings`."""

    def __init__(self, cfg: Config, items: bool = False):
        if cfg.overlap:
            raise ValueError(f"{cfg.name}: the cycle model covers the paper, -skip and -sparse "
                             "schedules, not -overlap (measure it with the RTL: efgcn sim)")
        if cfg.project and cfg.skip_level:
            raise ValueError(f"{cfg.name}: -proj with skipping needs each channel's adjacency; "
                             "the streaming observer has only vertex counts")
        if cfg.skip_offsets and not items:
            raise ValueError(f"{cfg.name}: -sparse needs each channel's adjacency; the "
                             "streaming observer has only vertex counts (use grid_timing)")
        self.cfg = cfg
        self.dt2 = cfg.delta_t_cycles(2)
        self.beats = 2 * cfg.dim(5)
        self.timings: list[GridTiming] = []
        self._seg = None

    def _start(self, seg: int, c: int) -> None:
        self._seg, self.base = seg, c
        self.free = {2: 0, 3: 0, 4: 0, 5: 0}        # cycle each layer finishes its last channel
        self.fin3: dict[int, int] = {}
        self.fin5: dict[int, int] = {}

    def _close_cycle(self, c: int) -> int:
        return (c - self.base + 1) * self.dt2

    def _run(self, layer: int, ready: int, present: int, items: SweepItems | None) -> int:
        self.free[layer] = max(ready, self.free[layer]) + channel_busy(self.cfg, layer, present,
                                                                        items)
        return self.free[layer]

    # conv3's input (conv2's records) and conv5's (conv4's) carry their producer's adjacency,
    # so one item count serves both convs of a pair
    def pool1(self, seg: int, c: int, present: int, items: SweepItems | None = None) -> None:
        if seg != self._seg:
            self._start(seg, c)
        done2 = self._run(2, self._close_cycle(c), present, items)
        self.fin3[c] = self._run(3, done2, present, items)

    def pool2(self, seg: int, i: int, present: int, items: SweepItems | None = None) -> None:
        ready = self.fin3.pop(2 * i + 1)
        self.fin3.pop(2 * i, None)
        done4 = self._run(4, ready, present, items)
        self.fin5[i] = self._run(5, done4, present, items)
        f = self.cfg.p_out
        if (i + 1) % f == 0 and all(j in self.fin5 for j in range(i + 1 - f, i + 1)):
            done = max(self.fin5.pop(j) for j in range(i + 1 - f, i + 1)) + self.beats
            self.timings.append(GridTiming(seg, i // f, self._close_cycle(2 * i + 1), done))

    def silence(self, seg: int, c: int, periods: int) -> None:
        """`periods` empty output periods from pool1 channel c (every layer idle on empty
        channels): the first is replayed channel by channel, the others cost the same."""
        if seg != self._seg:
            self._start(seg, c)
        cpo = self.cfg.ticks_per_output // 4
        for j in range(c, c + cpo):
            self.pool1(seg, j, 0)
            if j % 2:
                self.pool2(seg, j // 2, 0)
        first = self.timings.pop()
        self.timings.append(dataclasses.replace(first, count=periods))
        shift = (periods - 1) * cpo * self.dt2
        self.free = {k: v + shift for k, v in self.free.items()}

    def worst(self) -> GridTiming | None:
        return max(self.timings, key=lambda t: t.latency_cycles, default=None)


def grid_timing(cfg: Config, pool1, pool2) -> list[GridTiming]:
    """Per output grid, from a finished `efgcn.golden.pipeline.run(...)` record's `pool1` and
    `pool2` channels (each with `seg`, `index`, `exists`), one entry per grid."""
    model = LatencyModel(cfg, items=True)
    p2 = {(c.seg, c.index): c for c in pool2}
    for c in pool1:
        model.pool1(c.seg, c.index, int(c.exists.sum()), sweep_items(c.adj))
        if c.index % 2 and (c.seg, c.index // 2) in p2:
            q = p2[(c.seg, c.index // 2)]
            model.pool2(c.seg, c.index // 2, int(q.exists.sum()), sweep_items(q.adj))
    return model.timings


def cycles_to_us(cfg: Config, cycles: int) -> float:
    return cycles * 1e6 / cfg.clock_hz
