"""The whole accelerator, stage by stage, as transactions a scoreboard can compare.

One streaming core (`_Core`) processes the input chunk by chunk, carrying exactly the state
the hardware carries: the input stage (`instage.Normaliser`), the neighbourhood matrix
(`graph.NeighbourhoodMatrix`), the open pool1 channel, the previous input channel of each
sync layer (dt = 1 messages), the open pool2 / final-pool groups and the head history.
Cost is linear in the events; an empty channel costs O(1), and once the whole context is
empty (every layer's last channel empty, the head's four grids all zp_out5) a run of empty
output periods is one item, however long the silence.

`stream(cfg, params, events=... | beats=...)` yields one `Period` per output grid (bounded
memory); `run(...)` returns a `GoldenRun` holding every stage's output (the transaction
record the cocotb scoreboards and tests compare): normalised tokens, edge slots, conv1
features, pool1 per-event writes and per-channel contents, conv2..conv5 channels, pool2
channels, output grids, output beats and head predictions.
"""
from __future__ import annotations

import dataclasses
import sys
from collections.abc import Iterator
from fractions import Fraction

import numpy as np

from efgcn.config import Config
from efgcn.golden import graph, layers, packing
from efgcn.golden import stream as instage      # `stream` is this module's streaming API
from efgcn.golden.layers import Channel
from efgcn.golden.quant import QuantParams
from efgcn.golden.runs import RunList

CHUNK = 1 << 18          # input records (or beats) per step: bounds the memory


@dataclasses.dataclass
class Prediction:
    seg: int
    period: int               # output period k (TIME_WINDOW/4 units) within the segment
    logits: np.ndarray
    label: int


@dataclasses.dataclass
class Period:
    """One output period of the stream: its grid [4, 4, dim5] and the head's prediction after
    it (None without a head). end_us: end of the period in the segment's stream time."""
    seg: int
    period: int
    end_us: int
    grid: np.ndarray
    prediction: Prediction | None


@dataclasses.dataclass
class PeriodRun:
    """`count` consecutive identical periods (silence: grid all zp_out5, the same prediction),
    from period `period` on; `stream(..., runs=True)` yields these instead of expanding them."""
    seg: int
    period: int
    count: int
    end_us: int               # end of the first period of the run
    period_us: Fraction       # length of one period (TW/4)
    grid: np.ndarray
    prediction: Prediction | None

    def expand(self) -> Iterator[Period]:
        for i in range(self.count):
            k, p = self.period + i, self.prediction
            if p is not None:
                p = Prediction(p.seg, k, p.logits, p.label)
            yield Period(self.seg, k, int((k + 1) * self.period_us), self.grid, p)


@dataclasses.dataclass
class Counters:
    """Totals of a run so far (what the core's status counters count)."""
    records: int = 0                      # input records (or beats) consumed
    events: int = 0                       # EVENT beats accepted
    edges: int = 0                        # connected slots (self loops not counted)
    channels_closed: int = 0              # pool1 channels closed (CLOSE tokens)
    resets: int = 0                       # RESET tokens
    grids: int = 0                        # output grids
    refused: dict = dataclasses.field(
        default_factory=lambda: {name: 0 for name in instage.REFUSE_NAMES.values()})


@dataclasses.dataclass
class GoldenRun:
    cfg: Config
    params: QuantParams
    norm: instage.Normalised
    events: np.ndarray                    # EVENT tokens
    slots: graph.EdgeSlots
    conv1: np.ndarray                     # [N, dim1]
    pool1_writes: tuple[np.ndarray, np.ndarray, np.ndarray]   # addr, adj, feat per event
    pool1: RunList = dataclasses.field(default_factory=RunList)   # Channel per closed channel
    conv2: RunList = dataclasses.field(default_factory=RunList)
    conv3: RunList = dataclasses.field(default_factory=RunList)
    pool2: RunList = dataclasses.field(default_factory=RunList)
    conv4: RunList = dataclasses.field(default_factory=RunList)
    conv5: RunList = dataclasses.field(default_factory=RunList)
    grids: RunList = dataclasses.field(default_factory=RunList)  # (seg, k, grid)
    predictions: RunList = dataclasses.field(default_factory=RunList)
    counters: Counters = dataclasses.field(default_factory=Counters)

    def output_beats(self) -> RunList:
        """One burst of uint64 beats per output grid, in stream order (runs of identical
        grids stay runs until read)."""
        out = RunList()
        for count, item, make in self.grids.entries():
            if make is None:
                out.add(packing.grid_to_beats(item[2]))
            else:
                b = packing.grid_to_beats(make(0)[2])
                out.add_run(count, lambda i, b=b: b)
        return out


# ---- the head (PS side, contracts §9) -------------------------------------------------------
def head_input(form: str, hist, k: int, zp5: int) -> np.ndarray:
    """z of the head after grid k from the grids (seg, k_i, grid) of periods k-3..k (contracts
    §9; missing grids count as all zp5). "max4": max over them, [gy][gx][f]; "concat4" (the
    authors' demo): the four grids side by side, [gx][gy][t][f], t = k_i - (k - 3)."""
    if form == "max4":
        return np.max(np.stack([h[2] for h in hist]), axis=0).reshape(-1).astype(np.int64)
    four = np.full((4,) + hist[-1][2].shape, zp5, np.int64)          # [t, gy, gx, f]
    for _, ki, g in hist:
        four[ki - (k - 3)] = g
    return four.transpose(2, 1, 0, 3).reshape(-1)


class Head:
    """The head over a stream of grids: keeps the last four grids of the segment."""

    def __init__(self, params: QuantParams, zp5: int):
        self.params, self.zp5 = params, zp5
        self.hist: list[tuple[int, int, np.ndarray]] = []
        self.quiet = 0            # how many of the newest grids in hist are all zp5

    def push(self, seg: int, k: int, g: np.ndarray) -> Prediction:
        self.hist = [h for h in self.hist if h[0] == seg and h[1] > k - 4] + [(seg, k, g)]
        zp = bool(np.all(g == self.zp5))
        self.quiet = min(self.quiet + 1, len(self.hist)) if zp else 0
        z = head_input(self.params.head.form, self.hist, k, self.zp5)
        logits = self.params.head.bias + self.params.head.weight @ (z - self.zp5)
        return Prediction(seg, k, logits, int(np.argmax(logits)))

    def silent(self) -> bool:
        """Every grid the next prediction can see is all zp5 (so it is the bias's argmax)."""
        return self.quiet >= len(self.hist)

    def skip_to(self, seg: int, k_last: int, grid: np.ndarray) -> None:
        """After a run of all-zp5 grids ending at k_last."""
        self.hist = [(seg, k, grid) for k in range(k_last - 3, k_last + 1)]
        self.quiet = 4


def head_predictions(params: QuantParams, grids, zp5: int) -> list[Prediction]:
    """The PS head (contracts §9): the last four grids of the segment, then Linear."""
    h = Head(params, zp5)
    return [h.push(seg, k, g) for seg, k, g in grids]


# ---- the synchronous half, one pool1 channel at a time ------------------------------------
@dataclasses.dataclass
class _Prev:
    seg: int
    index: int
    ch: Channel | None            # None: an empty channel
    proj: layers.Projection | None    # its projection, once computed


class _SyncHalf:
    """conv2, conv3, pool2, conv4, conv5, the final pool and the head. Channels are pushed in
    order; an empty channel is None and costs O(1)."""

    def __init__(self, cfg: Config, params: QuantParams, rec: GoldenRun | None, out: list,
                 observer=None):
        self.cfg, self.params, self.rec, self.out = cfg, params, rec, out
        self.obs = observer           # e.g. efgcn.cycle_model.LatencyModel: channel sizes
        lp = params.layers
        self.lp = {i: lp[i - 1] for i in range(2, 6)}
        self.zp_in = {i: params.zp_in(i) for i in range(2, 6)}
        self.consts = {i: layers.message_constants(self.lp[i]) for i in range(2, 6)}
        g1 = cfg.beta // 4
        self.size = {2: g1, 3: g1, 4: g1 // 2, 5: g1 // 2}
        self.prev: dict[int, _Prev | None] = {i: None for i in range(2, 6)}
        self._zeros: dict[int, layers.Projection] = {}
        self._empty: dict[int, layers.Projection] = {}
        self.g2: list = []
        self.g2_key = None
        self.g5: list = []
        self.g5_key = None
        self.zp5 = lp[4].zp_out
        self.zp_grid = np.full((4, 4, cfg.dim(5)), self.zp5, np.int64)
        self.zp_grid.flags.writeable = False
        self.head = Head(params, self.zp5) if params.head is not None else None
        self.cpo = instage.channels_per_output(cfg)
        self.period_us = cfg.tick_us * cfg.ticks_per_output

    # -- one layer
    def _proj(self, layer: int, st: _Prev) -> layers.Projection:
        if st.proj is None:
            if st.ch is None:                  # an empty channel: every cell projects 0 - zp_in
                if layer not in self._empty:
                    e = Channel.empty(0, 0, self.size[layer], self.cfg.in_dim(layer))
                    self._empty[layer] = layers.project(self.lp[layer], self.zp_in[layer], e,
                                                        self.size[layer])
                st.proj = self._empty[layer]
            else:
                st.proj = layers.project(self.lp[layer], self.zp_in[layer], st.ch,
                                         self.size[layer])
        return st.proj

    def _conv(self, layer: int, seg: int, idx: int, cur: Channel | None) -> Channel | None:
        st = self.prev[layer]
        new = _Prev(seg, idx, cur, None)
        self.prev[layer] = new
        if cur is None:
            return None
        if st is not None and st.seg == seg and st.index == idx - 1:
            pp = self._proj(layer, st)
        else:
            if layer not in self._zeros:
                self._zeros[layer] = layers.project(self.lp[layer], 0, None, self.size[layer])
            pp = self._zeros[layer]
        return layers.sync_conv_projected(self.lp[layer], cur, self._proj(layer, new), pp,
                                          self.consts[layer])

    def _keep(self, name: str, seg: int, idx: int, ch: Channel | None) -> None:
        if self.rec is not None:
            lst = getattr(self.rec, name)
            if ch is None:
                g, d = self._shape(name)
                lst.add_run(1, lambda i, s=seg, x=idx, g=g, d=d: Channel.empty_view(s, x, g, d))
            else:
                lst.add(ch)

    def _shape(self, name: str) -> tuple[int, int]:
        g1, c = self.cfg.beta // 4, self.cfg
        return {"pool1": (g1, c.dim(1)), "conv2": (g1, c.dim(2)), "conv3": (g1, c.dim(3)),
                "pool2": (g1 // 2, c.dim(3)), "conv4": (g1 // 2, c.dim(4)),
                "conv5": (g1 // 2, c.dim(5))}[name]

    # -- the chain
    def push(self, seg: int, c: int, p1: Channel | None) -> None:
        self._keep("pool1", seg, c, p1)
        if self.obs is not None:
            self.obs.pool1(seg, c, 0 if p1 is None else int(np.count_nonzero(p1.exists)))
        c2 = self._conv(2, seg, c, p1)
        self._keep("conv2", seg, c, c2)
        c3 = self._conv(3, seg, c, c2)
        self._keep("conv3", seg, c, c3)
        if self.g2 and self.g2_key != (seg, c // 2):
            self.g2 = []
        self.g2_key = (seg, c // 2)
        self.g2.append(c3)
        if len(self.g2) == 2:
            parts, self.g2 = self.g2, []
            p2 = None if all(p is None for p in parts) else \
                layers.pool_channels(parts, 2, seg, c // 2)
            self._push2(seg, c // 2, p2)

    def _push2(self, seg: int, i: int, p2: Channel | None) -> None:
        self._keep("pool2", seg, i, p2)
        if self.obs is not None:
            self.obs.pool2(seg, i, 0 if p2 is None else int(np.count_nonzero(p2.exists)))
        c4 = self._conv(4, seg, i, p2)
        self._keep("conv4", seg, i, c4)
        c5 = self._conv(5, seg, i, c4)
        self._keep("conv5", seg, i, c5)
        f = self.cfg.p_out
        if self.g5 and self.g5_key != (seg, i // f):
            self.g5 = []
        self.g5_key = (seg, i // f)
        self.g5.append(c5)
        if len(self.g5) == f:
            parts, self.g5 = self.g5, []
            grid = self.zp_grid if all(p is None for p in parts) else \
                layers.output_grid(self.cfg, parts, self.zp5)
            self._grid(seg, i // f, grid)

    def _grid(self, seg: int, k: int, grid: np.ndarray) -> None:
        pred = self.head.push(seg, k, grid) if self.head is not None else None
        if self.rec is not None:
            self.rec.grids.add((seg, k, grid))
            if pred is not None:
                self.rec.predictions.add(pred)
        self.out.append(Period(seg, k, int((k + 1) * self.period_us), grid, pred))

    # -- silence
    def can_skip(self, seg: int, c: int) -> bool:
        """From channel c on, empty channels leave every layer empty and every grid all zp5
        with the same prediction: c starts an output period, no group is open, the previous
        channel of every layer is empty and the head sees only all-zp5 grids."""
        if c % self.cpo or self.g2 or self.g5:
            return False
        if self.head is not None and not self.head.silent():
            return False
        return all(st is None or st.ch is None for st in self.prev.values())

    def skip(self, seg: int, c: int, n: int) -> None:
        """n empty output periods from channel c (can_skip holds): one run item per stage."""
        cpo, k0 = self.cpo, c // self.cpo
        if self.obs is not None:
            self.obs.silence(seg, c, n)
        pred = self.head.push(seg, k0, self.zp_grid) if self.head is not None else None
        if self.rec is not None:
            for name, first, count in (("pool1", c, n * cpo), ("conv2", c, n * cpo),
                                       ("conv3", c, n * cpo), ("pool2", c // 2, n * cpo // 2),
                                       ("conv4", c // 2, n * cpo // 2),
                                       ("conv5", c // 2, n * cpo // 2)):
                g, d = self._shape(name)
                getattr(self.rec, name).add_run(
                    count, lambda i, s=seg, f=first, g=g, d=d: Channel.empty_view(s, f + i, g, d))
            zg = self.zp_grid
            self.rec.grids.add_run(n, lambda i, s=seg, k=k0, g=zg: (s, k + i, g))
            if pred is not None:
                self.rec.predictions.add_run(
                    n, lambda i, p=pred: Prediction(p.seg, p.period + i, p.logits, p.label))
        self.out.append(PeriodRun(seg, k0, n, int((k0 + 1) * self.period_us),
                                  Fraction(self.period_us), self.zp_grid, pred))
        last = c + n * cpo - 1
        for layer in (2, 3):
            self.prev[layer] = _Prev(seg, last, None, None)
        for layer in (4, 5):
            self.prev[layer] = _Prev(seg, last // 2, None, None)
        if self.head is not None:
            self.head.skip_to(seg, k0 + n - 1, self.zp_grid)


# ---- the streaming core ---------------------------------------------------------------------
class _Core:
    """Everything from input chunks to output periods. `feed(fields)` takes one chunk of
    Normaliser.feed arguments and yields the periods it completes (Period / PeriodRun) as
    they complete (consume it fully before the next chunk)."""

    def __init__(self, cfg: Config, params: QuantParams, record: bool = False,
                 reference_graph: bool = False, observer=None):
        params.check(cfg)
        self.cfg, self.params, self.reference = cfg, params, reference_graph
        self.norm = instage.Normaliser(cfg)
        self.nm = graph.NeighbourhoodMatrix(cfg)
        # pool1 channels with events, not closed yet: this chunk's cells, or a Channel carried
        self.open: dict[tuple[int, int], Channel | layers.Pool1Cells] = {}
        self.out: list = []
        self.counters = Counters()
        self.rec = None
        if record:
            self.rec = GoldenRun(cfg, params, None, None, None, None, None,
                                 counters=self.counters)
            self.parts: dict[str, list] = {k: [] for k in ("ev", "ops", "rec", "f1", "ri", "rw")}
        self.sync = _SyncHalf(cfg, params, self.rec, self.out, observer)
        self.cpo = instage.channels_per_output(cfg)

    def feed(self, fields):
        cfg, lp = self.cfg, self.params.layers
        nc = self.norm.feed(*fields)
        ev = nc.events
        if self.reference:
            toks = instage.expand_tokens(ev, nc.ops)
            rec = layers.slot_record_array(graph.edge_slots_reference(cfg, toks))
        else:
            rec = self.nm.records(ev)
        f1 = layers.conv1_records(lp[0], self.params.pol_code, ev, rec, np.uint8)
        eadj = layers.event_adjacency_records(ev, rec)
        cells = layers.Pool1Cells(cfg, ev, f1, eadj)
        for key in cells.keys():                 # at most one channel is still open from before
            if key in self.open:
                self.open[key] = layers.merge_channels(self.open[key], cells.channel(key))
            else:
                self.open[key] = cells
        self._count(nc, fields, rec)
        if self.rec is not None:
            p = self.parts
            op = nc.ops.copy()
            op["at"] += sum(len(e) for e in p["ev"])
            p["ev"].append(ev), p["ops"].append(op), p["rec"].append(rec), p["f1"].append(f1)
            p["ri"].append(nc.refused_idx), p["rw"].append(nc.refused_why)
        for op in nc.ops:                        # periods as they complete: bounded memory
            if op["kind"] != instage.TOK_RESET:
                self._close(int(op["seg"]), int(op["lo"]), int(op["hi"]))
                yield from self.out
                self.out.clear()
        self._carry()

    def _carry(self) -> None:
        """Channels still open after the chunk (at most one) become dense: the chunk's cells
        are then dropped."""
        for key, v in self.open.items():
            if isinstance(v, layers.Pool1Cells):
                self.open[key] = v.channel(key)

    def _take(self, seg: int, c: int) -> Channel | None:
        v = self.open.pop((seg, c), None)
        return v.channel((seg, c)) if isinstance(v, layers.Pool1Cells) else v

    def _close(self, seg: int, lo: int, hi: int) -> None:
        c = lo
        while c < hi:
            # a run lo..hi-1 comes from one beat whose predecessor was in channel lo, so no
            # channel after lo holds events: from an empty c on, all of them are empty
            if hi - c >= 2 * self.cpo and (seg, c) not in self.open and \
                    self.sync.can_skip(seg, c):
                n = (hi - c) // self.cpo
                self.sync.skip(seg, c, n)
                c += n * self.cpo
                continue
            self.sync.push(seg, c, self._take(seg, c))
            c += 1

    def _count(self, nc, fields, rec) -> None:
        k = self.counters
        if len(fields[-1]):                      # input index of the chunk's last beat + 1
            k.records = int(fields[-1][-1]) + 1
        k.events += len(nc.events)
        k.edges += int(np.count_nonzero(rec & 1))
        closes = nc.ops["kind"] == instage.TOK_CLOSE
        k.channels_closed += int((nc.ops["hi"][closes] - nc.ops["lo"][closes]).sum())
        k.resets += int(np.count_nonzero(nc.ops["kind"] == instage.TOK_RESET))
        for code, name in instage.REFUSE_NAMES.items():
            k.refused[name] += int(np.count_nonzero(nc.refused_why == code))

    def result(self) -> GoldenRun:
        """The full record (record=True), after the last chunk."""
        r, p, cfg = self.rec, self.parts, self.cfg
        ev = np.concatenate(p["ev"]) if p["ev"] else np.zeros(0, instage.TOKEN_DTYPE)
        ops = np.concatenate(p["ops"]) if p["ops"] else np.zeros(0, instage.OP_DTYPE)
        rec = np.concatenate(p["rec"]) if p["rec"] else np.zeros((0, 29), np.uint8)
        f1 = np.concatenate(p["f1"]) if p["f1"] else np.zeros((0, cfg.dim(1)), np.int64)
        r.norm = instage.Normalised(instage.expand_tokens(ev, ops),
                                   np.concatenate(p["ri"]) if p["ri"] else np.zeros(0, np.int64),
                                   np.concatenate(p["rw"]) if p["rw"] else np.zeros(0, np.int64))
        r.events, r.slots, r.conv1 = ev, graph.slots_from_records(rec), f1.astype(np.int64)
        r.pool1_writes = layers.pool1_writes(cfg, ev, f1, r.slots)
        r.counters.grids = len(r.grids)
        return r


def _input_chunks(cfg: Config, events, beats, chunk: int):
    """(Normaliser.feed arguments, number of input records) per chunk of the input."""
    if (events is None) == (beats is None):
        raise ValueError("golden: give exactly one of events= and beats=")
    if beats is not None:
        beats = np.asarray(beats, dtype=np.uint64)
        for a in range(0, len(beats), chunk):
            yield instage.beat_fields(beats[a:a + chunk], a), min(chunk, len(beats) - a)
    else:
        maker = packing.BeatMaker(cfg.sensor_w, cfg.sensor_h)
        for a in range(0, len(events), chunk):
            yield maker.fields(events[a:a + chunk]), min(chunk, len(events) - a)


class GoldenStream:
    """Iterator over the output periods of a stream (see `stream`); `counters` holds the
    totals so far (complete once the iterator is exhausted)."""

    def __init__(self, cfg, params, events, beats, progress: bool, runs: bool, chunk: int,
                 observer=None):
        self._core = _Core(cfg, params, observer=observer)
        self.counters = self._core.counters
        self._it = self._periods(cfg, events, beats, progress, runs, chunk)

    def _periods(self, cfg, events, beats, progress, runs, chunk):
        total = len(events if beats is None else beats) if (events is not None or
                                                              beats is not None) else 0
        bar = None
        if progress:
            try:                                  # optional (the `train` extra): no bar without
                from tqdm import tqdm
            except ImportError:
                tqdm = None
            if tqdm is not None:
                bar = tqdm(total=total, unit="rec", unit_scale=True, delay=2, file=sys.stderr,
                           desc="golden")
        try:
            for fields, n in _input_chunks(cfg, events, beats, chunk):
                for item in self._core.feed(fields):
                    if isinstance(item, PeriodRun) and not runs:
                        yield from item.expand()
                    else:
                        yield item
                if bar is not None:
                    bar.update(n)
        finally:
            if bar is not None:
                bar.close()

    def __iter__(self):
        return self

    def __next__(self):
        item = next(self._it)
        self.counters.grids += item.count if isinstance(item, PeriodRun) else 1
        return item


def stream(cfg: Config, params: QuantParams, events: np.ndarray | None = None,
           beats: np.ndarray | None = None, *, progress: bool = False, runs: bool = False,
           chunk: int = CHUNK, observer=None) -> GoldenStream:
    """The golden model over a stream of any length in bounded memory: yields a `Period` per
    output grid, in order, as the input is consumed. `events`: an efgcn.events array (the host
    conversion to beats inserts ADVANCE beats into gaps of 2^31 us or more); `beats`: packed
    input beats as the core receives them. runs=True: a run of identical empty periods comes
    as one `PeriodRun`. progress=True: a tqdm bar on stderr (only after 2 s; none without
    tqdm installed).
    The returned iterator's `.counters` (a `Counters`) holds the totals. observer: called as
    the synchronous half forms channels — `.pool1(seg, c, present)`, `.pool2(seg, i, present)`
    (vertex counts) and `.silence(seg, c, periods)` — e.g. efgcn.cycle_model.LatencyModel."""
    return GoldenStream(cfg, params, events, beats, progress, runs, chunk, observer)


def run(cfg: Config, params: QuantParams, events: np.ndarray | None = None,
        beats: np.ndarray | None = None, reference_graph: bool = False,
        chunk: int = CHUNK) -> GoldenRun:
    """The full transaction record of a stream (memory grows with the stream: for tests and
    scoreboards; `stream` is the bounded form). reference_graph: edges from the per-event
    sequential reference (the whole input in one chunk)."""
    if reference_graph:
        chunk = max(1, len(events if beats is None else beats)) if (
            events is not None or beats is not None) else 1
    core = _Core(cfg, params, record=True, reference_graph=reference_graph)
    for fields, _ in _input_chunks(cfg, events, beats, chunk):
        for _ in core.feed(fields):
            pass
    return core.result()
