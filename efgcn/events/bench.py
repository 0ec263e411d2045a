"""`bench_io`: records per second for writing and reading the native forms (validation
included); also `python -m efgcn.events [n]`."""
from __future__ import annotations

import os
import tempfile
import time

import numpy as np

from efgcn.events.records import KIND_ADVANCE, make_events
from efgcn.events.registry import read_events, write_events

def _bench_stream(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    ev = make_events(rng.integers(0, 240, n), rng.integers(0, 180, n),
                     1_700_000_000_000 + np.cumsum(rng.integers(0, 20, n)), rng.integers(0, 2, n))
    adv = np.arange(n) % 1000 == 999                      # one ADVANCE every 1000 records
    for f in ("x", "y", "p"):
        ev[f][adv] = 0
    ev["kind"][adv] = KIND_ADVANCE
    return ev


def bench_io(n: int = 1_000_000, directory=None) -> dict:
    """Records per second for writing and reading n records in both formats (validation
    included): {'evt_write', 'evt_read', 'txt_write', 'txt_read'} plus file sizes."""
    ev = _bench_stream(n)
    out = {}
    with tempfile.TemporaryDirectory(dir=directory) as d:
        for fmt in ("evt", "txt"):
            path = os.path.join(d, f"bench.{fmt}")
            t0 = time.perf_counter()
            write_events(path, ev, 240, 180)
            t1 = time.perf_counter()
            back, _ = read_events(path, (240, 180))
            t2 = time.perf_counter()
            if not np.array_equal(back, ev):
                raise AssertionError(f"bench_io: {fmt} round trip differs")
            out[f"{fmt}_write"] = n / max(t1 - t0, 1e-9)
            out[f"{fmt}_read"] = n / max(t2 - t1, 1e-9)
            out[f"{fmt}_bytes"] = os.path.getsize(path)
    return out
