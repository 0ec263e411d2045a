"""docs/api.md is a doctest: every example on the page runs as written. It runs in a fresh
interpreter, so its check that nothing before the PyG section imports torch means something
(other tests in this process import torch)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

DOC = Path(__file__).resolve().parent.parent / "docs" / "api.md"

RUNNER = """
import doctest, sys
r = doctest.testfile(sys.argv[1], module_relative=False, report=True,
                     optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
print(f"{r.attempted} examples, {r.failed} failed")
sys.exit(1 if r.failed or not r.attempted else 0)
"""


def test_api_md_examples_run_as_written():
    r = subprocess.run([sys.executable, "-c", RUNNER, str(DOC)], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert int(r.stdout.split()[-4]) >= 30          # the page's examples, not an empty run


def test_import_efgcn_is_cheap_and_the_api_is_lazy():
    code = ("import sys, efgcn; before = set(sys.modules); cfg = efgcn.get_config('tiny-32'); "
            "print(sorted(m for m in before if m.startswith('efgcn')), 'numpy' in before, "
            "'efgcn.config' in sys.modules, efgcn.Runtime.__module__, sorted(efgcn.__all__)[:3])")
    r = subprocess.run([sys.executable, "-I", "-c", code], capture_output=True, text=True,
                       timeout=120, cwd=DOC.parent)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["['efgcn',", "'efgcn._version']", "False", "True",
                                "efgcn.runtime", "['Bundle',", "'BundleError',", "'Config']"]


def test_pyg_graph_is_the_golden_graph():
    """edge_index against the golden model's own sequential graph reference: as many edges as
    it connects, each within the radius and the last four ticks, from an earlier event."""
    import numpy as np
    import torch

    from efgcn.bench import synthetic_events
    from efgcn.config import EDGE_OFFSETS, get_config
    from efgcn.golden import pipeline
    from efgcn.golden.quant import random_params
    from efgcn.model.graphs import sample_stream
    from efgcn.pyg import event_graph_data
    cfg = get_config("tiny-32")
    ev = synthetic_events(cfg, 400, seed=4, rate_hz=1e5)
    ev = ev[ev["t"] < cfg.time_window_us]
    g = event_graph_data(ev, cfg, label=1)
    ref = pipeline.run(cfg, random_params(cfg), events=sample_stream(cfg, [ev]),
                       reference_graph=True)
    n = len(ev)
    assert g.num_nodes == n == len(ref.events)
    assert g.edge_index.dtype == torch.int64 and g.x.dtype == torch.float32
    src, dst = g.edge_index.numpy()
    assert len(src) == n + int(ref.slots.connected.sum())
    assert np.array_equal(np.sort(src[src == dst]), np.arange(n))          # one self loop each
    d = g.edge_attr.numpy().astype(int)
    assert np.array_equal(d, (g.pos[src] - g.pos[dst]).numpy().astype(int))
    offsets = set(EDGE_OFFSETS)
    assert all((dx, dy) in offsets for dx, dy in d[:, :2])
    assert d[:, 2].min() >= -3 and d[:, 2].max() <= 0 and np.all(src <= dst)
    assert np.array_equal(g.x[:, 0].numpy(), ev["p"].astype(np.float32))
    no_loops = event_graph_data(ev, cfg, self_loops=False)
    assert no_loops.edge_index.shape[1] == len(src) - n
    from torch_geometric.nn import GCNConv                 # a PyG layer takes it as it is
    assert GCNConv(1, 4)(g.x, g.edge_index).shape == (n, 4)
