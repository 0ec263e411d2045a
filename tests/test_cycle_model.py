"""efgcn.cycle_model against latencies the RTL measured (Verilator, efgcn_top, 200 MHz).

The RTL figures below were produced by the RTL, not by the model:
  * tiny shapes, exact cycles: `python scripts/bench_top.py --configs tiny-32,tiny-32-skip,tiny-64
    --icarus ''` (16 Dec 2026), latency = handshake of the period's last event -> last output
    beat of its grid, on the bench's stimulus (rebuilt below the same way);
  * paper presets, ms rounded to 10 µs: README "Performance" (`scripts/bench_top.py`).
The model leaves out fixed hand-offs between stages, so it may only be below the RTL, by a
few hundred cycles (under 0.5 % at paper sizes)."""
from __future__ import annotations

import numpy as np
import pytest

from efgcn import cycle_model as cm
from efgcn import events as E
from efgcn.bench import synthetic_events
from efgcn.config import get_config
from efgcn.golden import pipeline, quant

RTL_TINY_CYCLES = {"tiny-32": 11_911, "tiny-32-skip": 9_639, "tiny-64": 55_942}
RTL_PAPER_MS = {"s-128-100ms": 3.70, "b-128-100ms": 4.43, "l-128-100ms": 6.65,
                "s-256-50ms": 4.43, "b-256-50ms": 4.43, "l-256-50ms": 4.43}


def bench_period(cfg, n: int = 1200, seed: int = 73) -> np.ndarray:
    """The first output period of scripts/bench_top.py's latency stimulus (params seed 1)."""
    per_us = float(cfg.tick_us * 4 * (cfg.ticks_per_output // 4))
    ev = synthetic_events(cfg, n, seed=seed, rate_hz=n / per_us * 1e6)
    ev = ev[ev["t"] < int(per_us) - 1]
    return E.concat(ev, E.advance(int(per_us)))


def dense_period(cfg) -> np.ndarray:
    """One event in every pool1 cell of every channel of output period 0 (all vertices present)."""
    g, ch_us = cfg.beta // 4, float(cfg.tick_us * 4)
    cells = np.arange(g * g)
    parts = []
    for c in range(cfg.ticks_per_output // 4):
        x = 4 * (cells % g) * cfg.sensor_w // cfg.beta
        y = 4 * (cells // g) * cfg.sensor_h // cfg.beta
        parts.append(E.make_events(x, y, np.full(g * g, int(c * ch_us) + 1), np.zeros(g * g, int)))
    return E.concat(*parts, E.advance(int(cfg.time_window_us // 4)))


def model_latency(cfg, ev) -> int:
    r = pipeline.run(cfg, quant.random_params(cfg, 1), events=ev)
    (t,) = cm.grid_timing(cfg, r.pool1, r.pool2)
    return t.latency_cycles


@pytest.mark.parametrize("name", sorted(RTL_TINY_CYCLES))
def test_tiny_latency_within_handoffs_of_rtl(name):
    cfg = get_config(name)
    model, rtl = model_latency(cfg, bench_period(cfg)), RTL_TINY_CYCLES[name]
    assert model <= rtl <= model + 600, (model, rtl)


@pytest.mark.parametrize("name", sorted(RTL_PAPER_MS))
def test_paper_presets_within_half_a_percent(name):
    cfg = get_config(name)
    model_ms = model_latency(cfg, dense_period(cfg)) / cfg.clock_hz * 1e3
    rtl = RTL_PAPER_MS[name]
    assert rtl - 0.005 <= model_ms * 1.005 and model_ms <= rtl + 0.005, (model_ms, rtl)


def test_paper_schedule_ignores_content_and_skip_does_not():
    cfg = get_config("tiny-32")
    sparse, dense = bench_period(cfg), dense_period(cfg)
    assert model_latency(cfg, sparse) == model_latency(cfg, dense)
    skip = get_config("tiny-32-skip")
    assert model_latency(skip, sparse) < model_latency(skip, dense) == model_latency(cfg, dense)


def test_channel_busy_matches_the_rtl_formulas():
    """The busy counts the RTL tests assert (u_sync_conv header, test_u_sync_conv): a channel with
    a vertex 9·dim/m·G² + 9 (paper) or #absent + 9·dim/m·#present + 9 (-skip), an empty one 2."""
    cfg, skip = get_config("b-128-100ms"), get_config("b-128-100ms-skip")
    assert cm.channel_busy(cfg, 2, 1) == 9 * 32 * 32 * 32 + 9
    assert cm.channel_busy(skip, 2, 100) == (1024 - 100) + 288 * 100 + 9
    assert cm.channel_busy(cfg, 4, 0) == cm.channel_busy(skip, 2, 0) == 2


def test_a_silence_is_one_entry_with_the_empty_periods_latency():
    cfg = get_config("tiny-32")
    model = cm.LatencyModel(cfg)
    model.silence(0, 0, 1000)
    (t,) = model.timings
    assert t.count == 1000
    # every layer skips its empty channel (2 cycles), then the grid's 2·dim5 beats
    assert t.latency_cycles == 4 * cm.EMPTY_CHANNEL_CYCLES + 2 * cfg.dim(5)


def test_overlap_is_refused_with_a_reason():
    cfg = get_config("tiny-32-overlap")
    r = pipeline.run(cfg, quant.random_params(cfg, 1), events=bench_period(cfg))
    with pytest.raises(ValueError, match="not -overlap"):
        cm.grid_timing(cfg, r.pool1, r.pool2)


def test_streaming_observer_equals_the_record_replay():
    """pipeline.stream(observer=LatencyModel) gives the timings grid_timing reads off a
    pipeline.run record, silences included (one entry standing for `count` periods)."""
    cfg = get_config("tiny-32")
    ev = bench_period(cfg)
    gap = E.make_events([3], [4], [int(ev["t"][-1]) + 40 * cfg.time_window_us], [1])
    ev = E.concat(ev, gap, E.advance(int(gap["t"][0]) + cfg.time_window_us))
    qp = quant.random_params(cfg, 1)
    model = cm.LatencyModel(cfg)
    items = list(pipeline.stream(cfg, qp, events=ev, runs=True, observer=model))
    assert any(getattr(i, "count", 1) > 1 for i in items), "the gap must come as a silence run"
    streamed = [(t.seg, t.period + j, t.latency_cycles) for t in model.timings
                for j in range(t.count)]
    r = pipeline.run(cfg, qp, events=ev)
    replayed = [(t.seg, t.period, t.latency_cycles) for t in cm.grid_timing(cfg, r.pool1, r.pool2)]
    assert streamed == replayed
    assert len(streamed) == len(r.grids)


def test_sparse_busy_counts_the_needed_offsets():
    """-sparse (u_sync_conv SKIP = 2). Vertex A has bit 0 (dx = dy = -1, this channel), 17
    (offset k = 8 of the previous channel) and 13 (the previous channel's centre: no offset of
    its own): 1 + 2 needed offsets, the centre with both messages; vertex B only itself: 1.
    Without PAIR #absent + dim/m·Σ(1 + needed offsets) + 9 = 4 items per group; with PAIR
    (b-128 conv2: dim/m = 32, even) dim/(2m)·Σ(needed + both) + 9: A 2 + 1 + 1, B 1."""
    cfg = get_config("b-128-100ms-sparse")
    adj = np.zeros((32, 32), np.int64)
    adj[3, 5] = (1 << 4) | (1 << 0) | (1 << 17) | (1 << 13)
    adj[9, 9] = 1 << 4
    assert cm.sweep_items(adj) == (4, 5)
    assert cfg.pairs_neurons(2)
    assert cm.channel_busy(cfg, 2, 2, cm.sweep_items(adj)) == (1024 - 2) + 16 * 5 + 9
    odd = get_config("tiny-32-sparse").replace(m_override=(8, 8, 8, 8))    # dim/m = 1
    assert not odd.pairs_neurons(2)
    assert cm.channel_busy(odd, 2, 2, cm.sweep_items(adj[3:11, 5:13])) \
        == (64 - 2) + 1 * 4 + 9
    with pytest.raises(ValueError, match="sweep items"):
        cm.channel_busy(cfg, 2, 2)
    with pytest.raises(ValueError, match="grid_timing"):
        cm.LatencyModel(cfg)


@pytest.mark.parametrize("name", ["tiny-32-proj", "b-128-100ms-proj", "l-256-50ms-proj"])
def test_proj_dense_busy(name):
    """u_proj_conv's replay (proj_busy) on a dense channel equals the configuration's dense
    sweep (SIZE^2 + SIZE + 2) * 3 * dim / m + 12 at every skip level (every cell and vertex
    present, every column carries a message), and skipping only ever saves cycles."""
    cfg = get_config(name)
    for layer in (2, 3, 4, 5):
        g, ng = cfg.size(layer), cfg.dim(layer) // cfg.m(layer)
        full = np.full((g, g), (1 << 18) - 1)
        want = cfg.proj_sweep_cycles(layer)
        assert cm.channel_busy(cfg, layer, g * g) == want
        for skip in (0, 1, 2):
            assert cm.proj_busy(g, ng, skip, full, np.ones((g, g), bool)) == want
        one = np.zeros((g, g), np.int64)
        one[g // 2, g // 2] = 1 << 4
        assert cm.proj_busy(g, ng, 0, one) == want
        assert cm.proj_busy(g, ng, 2, one) < cm.proj_busy(g, ng, 1, one) < want


def test_proj_busy_is_monotone():
    """The worst case of u_proj_conv's skip schedules is the dense channel: on random channels
    busy(SKIP 2) <= busy(SKIP 1) <= dense, and dropping vertices (of either channel) or
    adjacency bits never adds cycles (README "Projection": the worst-case column)."""
    rng = np.random.default_rng(5)
    for g, ng in ((4, 1), (8, 2), (16, 4)):
        dense = (g * g + g + 2) * 3 * ng + cm.PROJ_DRAIN + 3
        for _ in range(20):
            ex = rng.random((g, g)) < rng.random()
            bits = (rng.random((g, g, 18)) < rng.random()).astype(np.int64) << np.arange(18)
            adj = np.where(ex, bits.sum(axis=2) | 16, 0)
            prev = rng.random((g, g)) < rng.random()
            b1, b2 = cm.proj_busy(g, ng, 1, adj, prev), cm.proj_busy(g, ng, 2, adj, prev)
            assert b2 <= b1 <= dense == cm.proj_busy(g, ng, 0, adj, prev)
            keep = rng.random((g, g)) < 0.7
            fewer = np.where(keep, adj & rng.integers(0, 1 << 18, (g, g)) | 16, 0)
            fewer = np.where(ex & keep, fewer, 0)
            for skip in (1, 2):
                assert cm.proj_busy(g, ng, skip, fewer, prev & keep) <= \
                    cm.proj_busy(g, ng, skip, adj, prev)
