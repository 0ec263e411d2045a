"""The parallel graph cache (efgcn.model.data.split_graphs): worker processes, every chunk
built once however many builders share the folder, the same graphs as a serial build, and
abandoned claims broken."""
import multiprocessing as mp
import subprocess
import sys

import numpy as np
import pytest

from efgcn import events as E
from efgcn.model import data as D
from efgcn.model import graphs as G

SPEC = D.DATASETS["mnistdvs"]


@pytest.fixture(scope="module")
def split(tmp_path_factory):
    root = tmp_path_factory.mktemp("rec")
    (root / "3").mkdir()
    for i in range(24):
        rng = np.random.default_rng(i)
        n = 300 + 20 * i
        ev = E.make_events(rng.integers(0, 128, n), rng.integers(0, 128, n),
                           np.sort(rng.integers(0, 90_000, n)), rng.integers(0, 2, n))
        D.write_aedat(root / "3" / f"mnist_3_scale04_{i:04d}.aedat", ev)
    return D.load_split(SPEC, root, "train")


def _same(a, b):
    assert a.n == b.n and set(a.arrays) == set(b.arrays)
    for k in a.arrays:
        assert np.array_equal(a.arrays[k], b.arrays[k]), k
    for c in a.ptr:
        assert np.array_equal(a.ptr[c], b.ptr[c]), c
    assert np.array_equal(a.hist0, b.hist0) and np.array_equal(a.labels, b.labels)


def _builder(folder, split, cfg, workers, barrier, queue):
    barrier.wait()                       # every builder starts at the same moment
    stats = {}
    gs = D.split_graphs(cfg, split, D.GraphCache(folder), workers=workers, stats=stats,
                        chunk=2, poll_s=0.02)
    queue.put((stats, {k: v for k, v in gs.to_npz_dict().items()}))


def test_concurrent_builders_build_every_chunk_once_and_agree(split, tmp_path):
    cfg = D.dataset_config(SPEC, "s")
    serial = G.build_graphs(cfg, split.samples, split.labels, keep_events=False)
    ctx = mp.get_context("fork")
    n_jobs = 3
    barrier, queue = ctx.Barrier(n_jobs), ctx.Queue()
    # three jobs (one with two worker processes) fill one folder at once
    procs = [ctx.Process(target=_builder, args=(tmp_path / "c", split, cfg, w, barrier, queue))
             for w in (0, 2, 1)]
    for p in procs:
        p.start()
    results = [queue.get(timeout=120) for _ in procs]
    for p in procs:
        p.join(30)
        assert p.exitcode == 0
    chunks = list(range((len(split) + 1) // 2))          # chunks of 2 recordings
    assert len(chunks) >= 10
    built = [i for stats, _ in results for i in stats["built"]]
    assert sorted(built) == chunks                       # each built once, by one of them
    for stats, arrays in results:
        assert sorted(stats["built"] + stats["loaded"]) == chunks
        _same(G.GraphSet.from_npz_dict(arrays), serial)
    assert not list((tmp_path / "c").glob("*.lock")) and not list((tmp_path / "c").glob(".*tmp"))
    # a later run loads everything; the default chunking gives the same graphs as well
    stats = {}
    _same(D.split_graphs(cfg, split, D.GraphCache(tmp_path / "c"), stats=stats, chunk=2), serial)
    assert stats["built"] == [] and stats["loaded"] == chunks
    _same(D.split_graphs(cfg, split, D.GraphCache(tmp_path / "d"), workers=2), serial)


def test_abandoned_claims_are_broken(split, tmp_path):
    cfg = D.dataset_config(SPEC, "s")
    cache = D.GraphCache(tmp_path)
    keys = [k for _, _, k in D.chunk_keys(cfg, split, chunk=12)]
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.split()[0]
    assert cache.claim(keys[0]) and cache.claim(keys[1])
    import socket
    cache._lock(keys[0]).write_text(f"{socket.gethostname()} {dead} 0\n")   # its owner died
    cache._lock(keys[1]).write_text("elsewhere 1 1e18\n")    # another host's, still fresh
    assert not cache.break_if_stale(keys[1], stale_s=60.0)
    stats = {}
    gs = D.split_graphs(cfg, split, cache, stats=stats, chunk=12, poll_s=0.02, stale_s=-1e19)
    assert stats["built"] == [0, 1]          # the dead owner's at once, the other's once stale
    _same(gs, G.build_graphs(cfg, split.samples, split.labels, keep_events=False))
    assert not list(tmp_path.glob("*.lock*"))
