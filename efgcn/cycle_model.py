"""Channel-level cycle model of the synchronous half: when does each output grid leave the core?

The event half keeps up with any stream the input FIFO accepts (II cycles per event), so the
latency a user sees is the synchronous half's: conv2 and conv3 sweep a pool1 channel, pool2
joins two conv3 channels, conv4 and conv5 sweep it, the final pool joins P_out conv5 channels
into a grid and out_serialise sends 2·dim5 beats. This module replays that schedule per channel
from the golden model's channel contents, with the per-channel busy cycles the RTL tests assert
exactly (tb/cocotb/test_u_sync_conv.py, test_efgcn_top.py):

* paper schedule: 9·dim/m·SIZE² + 9 cycles per channel, present vertices or not;
* ``-skip``: #absent + 9·dim/m·#present + 9.

A layer starts a channel when its input is complete and it has finished the previous one.
Fixed pipeline delays between stages (tens of cycles, well under 0.1 % of a sweep) are not
modelled. ``-overlap`` (row-level overlap of consumer and producer) is not modelled: asking for
it raises ValueError. The model is checked against the RTL's measured latencies in
tests/test_cycle_model.py.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from efgcn.config import Config


@dataclasses.dataclass(frozen=True)
class GridTiming:
    seg: int
    period: int
    close_cycle: int        # the period's last pool1 channel closes (its end, real-time stream)
    done_cycle: int         # last output beat of the grid
    @property
    def latency_cycles(self) -> int:
        return self.done_cycle - self.close_cycle


def channel_busy(cfg: Config, layer: int, present: int) -> int:
    """Busy cycles of sync conv `layer` (2..5) on one channel with `present` vertices."""
    per_vertex = cfg.cycles_per_vertex(layer)
    total = cfg.size(layer) ** 2
    if cfg.skip_empty:
        return (total - present) + per_vertex * present + 9
    return per_vertex * total + 9


def _chain(cfg: Config, layers: tuple[int, int], ready: np.ndarray, present: np.ndarray) -> np.ndarray:
    """Two sync convs in a row over channels in order: finish cycles of the second."""
    for layer in layers:
        fin, prev = np.empty_like(ready), 0
        for i, (r, n) in enumerate(zip(ready, present)):
            prev = max(int(r), prev) + channel_busy(cfg, layer, int(n))
            fin[i] = prev
        ready = fin
    return ready


def grid_timing(cfg: Config, pool1, pool2) -> list[GridTiming]:
    """Per output grid: close and done cycles, from a golden run's pool1 and pool2 channels
    (`efgcn.golden.pipeline.run(...).pool1` / `.pool2`, one record per closed channel with
    `seg`, `index`, `exists`). Channel c closes at its end in real time:
    (c + 1)·ΔT(conv2) cycles after the segment's time origin."""
    if cfg.overlap:
        raise ValueError(f"{cfg.name}: the cycle model covers the paper and -skip schedules, "
                         "not -overlap (measure it with the RTL: efgcn bench latency)")
    dt2 = cfg.delta_t_cycles(2)
    out: list[GridTiming] = []
    for seg in sorted({int(c.seg) for c in pool1}):
        p1 = sorted((c for c in pool1 if c.seg == seg), key=lambda c: c.index)
        p2 = {c.index: c for c in pool2 if c.seg == seg}
        if not p1:
            continue
        base = p1[0].index
        close = np.array([(c.index - base + 1) * dt2 for c in p1], np.int64)
        done3 = _chain(cfg, (2, 3), close, np.array([int(c.exists.sum()) for c in p1]))
        fin3 = {c.index: int(f) for c, f in zip(p1, done3)}
        idx2 = sorted(i for i in p2 if 2 * i in fin3 and 2 * i + 1 in fin3)
        if not idx2:
            continue
        ready2 = np.array([fin3[2 * i + 1] for i in idx2], np.int64)
        done5 = _chain(cfg, (4, 5), ready2, np.array([int(p2[i].exists.sum()) for i in idx2]))
        fin5 = dict(zip(idx2, (int(v) for v in done5)))
        beats = 2 * cfg.dim(5)
        per_grid = cfg.p_out
        for k in sorted({i // per_grid for i in idx2}):
            members = [k * per_grid + j for j in range(per_grid)]
            if not all(i in fin5 for i in members):
                continue
            last1 = 2 * members[-1] + 1
            out.append(GridTiming(seg, k, int((last1 - base + 1) * dt2),
                                  max(fin5[i] for i in members) + beats))
    return out


def cycles_to_us(cfg: Config, cycles: int) -> float:
    return cycles * 1e6 / cfg.clock_hz
