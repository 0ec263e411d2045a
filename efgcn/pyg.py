"""EFGCN event graphs as PyTorch Geometric `Data`, for users who train their own networks with
PyG on exactly the graph the accelerator builds (the `train` extra: torch, torch-geometric).

The graph is the golden model's (efgcn.model.graphs, built with the hardware's rules): one
vertex per event of a window, an edge from every neighbour the neighbourhood matrix connects
(radius 3, within the last four ticks) to the event, plus one self loop per event.
"""
from __future__ import annotations

import numpy as np

from efgcn._optional import require


def event_graph_data(events, cfg, label: int | None = None, *, self_loops: bool = True):
    """A `torch_geometric.data.Data` for one window of events (an efgcn.events array,
    time-sorted, 0 <= t < cfg.time_window_us: cut one with `efgcn.model.data.window`):

    * `x` [N, 1] float32: the polarity p (0 or 1) of each event
    * `pos` [N, 3] float32: (x, y, tick) of each event; the tick is the hardware's time
      quantum, `cfg.tick_us` microseconds, counted from the window's start
    * `edge_index` [2, E] int64: (source, target) pairs in PyG's "source_to_target" flow:
      source j is a neighbour whose message reaches event i; ordered by target; the self
      loops (i, i) included when `self_loops`
    * `edge_attr` [E, 3] float32: pos[source] - pos[target] (dx, dy, dtick; dtick <= 0)
    * `y` [1] int64: `label`, when given

    Events the golden input stage refuses (outside the sensor) raise ValueError."""
    torch = require("torch", "train", "efgcn.pyg")
    data_mod = require("torch_geometric.data", "train", "efgcn.pyg")
    from efgcn.model.graphs import build_graphs
    gs = build_graphs(cfg, [events], keep_events=True)
    src = gs.src0.astype(np.int64)
    dst = gs.dst0.astype(np.int64)
    if not self_loops:
        keep = src != dst
        src, dst = src[keep], dst[keep]
    pos = gs.pos0.astype(np.float32)
    d = data_mod.Data(x=torch.from_numpy(gs.pol.astype(np.float32)[:, None]),
                      pos=torch.from_numpy(pos),
                      edge_index=torch.from_numpy(np.stack([src, dst])),
                      edge_attr=torch.from_numpy(pos[src] - pos[dst]))
    if label is not None:
        d.y = torch.tensor([int(label)], dtype=torch.int64)
    return d
