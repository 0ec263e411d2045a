"""Golden model: hand-computed cases per stage, invariants, and reference == vectorised."""
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from efgcn.config import EDGE_OFFSETS, SELF_SLOT, get_config
from efgcn.golden import graph, layers, packing, pipeline, quant, stream
from efgcn.golden.layers import Channel
from efgcn.golden.stream import TOK_CLOSE, TOK_EVENT, TOK_RESET
from efgcn.events import EVENT_DTYPE

TINY = get_config("tiny-32")          # beta 32, TW 3200 us: tick = 100 us, channel = 400 us


def beats(rows):
    """rows of (kind, t, x, y, p) -> packed input beats."""
    k, t, x, y, p = (np.array(c) for c in zip(*rows))
    return packing.pack_input(k, t, x, y, p)


def ev(t, x, y, p=1):
    return (packing.KIND_EVENT, t, x, y, p)


def slot(dx, dy):
    return EDGE_OFFSETS.index((dx, dy))


# ---- input stage --------------------------------------------------------------------------
def test_normalisation_floor():
    cfg = get_config("b-128-100ms").replace(sensor_w=120, sensor_h=100)
    n = stream.normalise_beats(cfg, beats([ev(0, 119, 99), ev(781, 1, 1), ev(782, 60, 50)]))
    e = n.events
    assert e["x"].tolist() == [119 * 128 // 120, 1, 64] == [126, 1, 64]
    assert e["y"].tolist() == [126, 1, 64]
    assert e["tick"].tolist() == [0, 0, 1]         # 781.25 us per tick


def test_tokens_close_channels_in_order_including_empty_ones():
    # ticks 100 us; channel = 4 ticks; output period = 8 ticks = 2 channels (beta/16).
    n = stream.normalise_beats(TINY, beats([ev(150, 1, 1), ev(950, 2, 2),
                                            (packing.KIND_ADVANCE, 2000, 0, 0, 0), ev(2000, 3, 3)]))
    kinds = [(int(t["kind"]), int(t["chan"])) for t in n.tokens]
    assert kinds == [(TOK_EVENT, 0), (TOK_CLOSE, 0), (TOK_CLOSE, 1), (TOK_EVENT, 2),
                     (TOK_CLOSE, 2), (TOK_CLOSE, 3), (TOK_CLOSE, 4), (TOK_EVENT, 5)]


def test_timeline_starts_at_the_output_period_of_the_first_beat():
    n = stream.normalise_beats(TINY, beats([ev(1_000_000 + 500, 1, 1)]))   # tick 10005
    assert n.tokens["kind"].tolist() == [TOK_CLOSE, TOK_EVENT]     # period starts at channel 2500
    assert n.tokens["chan"].tolist() == [2500, 2501]


def test_reset_flushes_to_period_end_then_clears():
    n = stream.normalise_beats(TINY, beats([ev(100, 1, 1), (packing.KIND_RESET, 0, 0, 0, 0),
                                            ev(50, 1, 1)]))
    got = [(int(t["kind"]), int(t["chan"]), int(t["seg"])) for t in n.tokens]
    assert got == [(TOK_EVENT, 0, 0), (TOK_CLOSE, 0, 0), (TOK_CLOSE, 1, 0), (TOK_RESET, 0, 0),
                   (TOK_EVENT, 0, 1)]
    assert n.refused_idx.size == 0          # 50 < 100 is fine after a reset


def test_refusals_are_reported_and_change_nothing():
    rows = [ev(1000, 1, 1), ev(900, 1, 1), ev(1000, 32, 0), ev(1000, 0, 32), ev(1001, 2, 2)]
    b = beats(rows)
    b = np.append(b, np.uint64(3 << 62))                            # malformed kind
    b = np.append(b, packing.pack_input([0], [1002], [1], [1], [0]) | np.uint64(1 << 58))
    n = stream.normalise_beats(TINY, b)
    assert n.refused_idx.tolist() == [1, 2, 3, 5, 6]
    assert n.refused_counts() == {"malformed": 2, "out_of_sensor": 2, "backwards": 1}
    assert len(n.events) == 2


def test_timestamp_wrap_is_continuous():
    t0 = (1 << 32) - 150
    n = stream.normalise_beats(TINY, beats([ev(t0, 1, 1), ev(50, 2, 2)]))   # 200 us later
    e = n.events
    assert n.refused_idx.size == 0
    assert e["tick"][1] - e["tick"][0] == (t0 + 200) // 100 - t0 // 100


# ---- graph ------------------------------------------------------------------------------
def test_edge_slots_hand_case():
    rows = [ev(0, 5, 5, 1), ev(100, 6, 5, 0), ev(500, 8, 5, 1), ev(500, 8, 5, 0),
            ev(550, 8, 8, 1)]
    n = stream.normalise_beats(TINY, beats(rows))
    s = graph.edge_slots_reference(TINY, n.tokens)
    assert not s.connected[0].any()
    # event 1 at (6,5) tick 1 sees (5,5) tick 0: dx = -1, dt = 1, polarity 1
    assert np.flatnonzero(s.connected[1]).tolist() == [slot(-1, 0)]
    assert s.dt[1, slot(-1, 0)] == 1 and s.pol[1, slot(-1, 0)] == 1
    # event 2 at (8,5) tick 5: (6,5) is dx=-2 with dt=4 -> too old
    assert not s.connected[2].any()
    # event 3 duplicates event 2 (same pixel, same tick): kept, linked by slot 14 with dt 0
    assert np.flatnonzero(s.connected[3]).tolist() == [SELF_SLOT]
    assert s.dt[3, SELF_SLOT] == 0 and s.pol[3, SELF_SLOT] == 1
    # event 4 at (8,8): (8,5) is dy = -3, dt = 0 -> on the sphere, connected to the latest
    assert np.flatnonzero(s.connected[4]).tolist() == [slot(0, -3)]
    assert s.pol[4, slot(0, -3)] == 0


def test_borders_clip_instead_of_wrapping():
    rows = [ev(0, 31, 0), ev(0, 0, 31), ev(0, 31, 31), ev(10, 0, 0)]
    s = graph.edge_slots_reference(TINY, stream.normalise_beats(TINY, beats(rows)).tokens)
    assert not s.connected.any()


def test_tick_aliasing_is_the_documented_rule():
    cfg = TINY.replace(tick_bits=4)            # 16 ticks stored
    rows = [ev(0, 4, 4), ev(1600, 4, 4)]       # 16 ticks later: aliases to dt = 0
    s = graph.edge_slots_reference(cfg, stream.normalise_beats(cfg, beats(rows)).tokens)
    assert s.connected[1, SELF_SLOT] and s.dt[1, SELF_SLOT] == 0


def random_beats(seed, n, cfg, resets=True, span=None):
    rng = np.random.default_rng(seed)
    span = span or 3 * cfg.time_window_us
    t = np.sort(rng.integers(0, span, n))
    kind = np.zeros(n, np.int64)
    kind[rng.random(n) < 0.02] = packing.KIND_ADVANCE
    if resets:
        kind[rng.random(n) < 0.005] = packing.KIND_RESET
    cx = rng.integers(0, cfg.sensor_w, n // 50 + 1).repeat(50)[:n]
    x = np.clip(cx + rng.integers(-4, 5, n), 0, cfg.sensor_w + 1)       # a few off-sensor
    y = np.clip(rng.integers(0, cfg.sensor_h, n // 50 + 1).repeat(50)[:n] + rng.integers(-4, 5, n),
                0, cfg.sensor_h - 1)
    t[rng.random(n) < 0.01] -= 300                                        # a few backwards
    return packing.pack_input(kind, np.maximum(t, 0), x, y, rng.integers(0, 2, n))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), tick_bits=st.sampled_from([3, 4, 6, 12]),
       n=st.integers(0, 1500))
def test_reference_and_vectorised_graph_agree(seed, tick_bits, n):
    cfg = TINY.replace(tick_bits=tick_bits)
    toks = stream.normalise_beats(cfg, random_beats(seed, n, cfg)).tokens
    a, b = graph.edge_slots_reference(cfg, toks), graph.edge_slots(cfg, toks)
    assert np.array_equal(a.connected, b.connected)
    assert np.array_equal(a.dt, b.dt) and np.array_equal(a.pol, b.pol)


def test_reference_and_vectorised_agree_on_a_dense_paper_config():
    cfg = get_config("b-128-100ms")
    toks = stream.normalise_beats(cfg, random_beats(7, 20_000, cfg, span=100_000)).tokens
    a, b = graph.edge_slots_reference(cfg, toks), graph.edge_slots(cfg, toks)
    assert np.array_equal(a.connected, b.connected) and a.connected.sum() > 20_000
    assert np.array_equal(a.dt, b.dt) and np.array_equal(a.pol, b.pol)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_graph_invariants(seed):
    """reference-sw §9.3: one self loop, 1 <= in-degree <= 30, offsets inside the R=3 ball,
    edges point to the past (tick_bits wide enough that no stored tick aliases)."""
    cfg = TINY.replace(tick_bits=12)
    n = stream.normalise_beats(cfg, random_beats(seed, 800, cfg))
    e, s = n.events, graph.edge_slots(cfg, n.tokens)
    tgt, src = graph.edge_list(cfg, s, e)
    deg = np.bincount(tgt, minlength=len(e))
    assert np.all(deg >= 1) and np.all(deg <= 30)
    assert np.sum(tgt == src) == len(e)                    # exactly one self loop each
    nb = tgt != src
    dx = e["x"][src[nb]].astype(int) - e["x"][tgt[nb]]
    dy = e["y"][src[nb]].astype(int) - e["y"][tgt[nb]]
    dt = e["tick"][tgt[nb]] - e["tick"][src[nb]]
    assert np.all(src[nb] < tgt[nb]) and np.all(dt >= 0)
    assert np.all(dx ** 2 + dy ** 2 + dt ** 2 <= 9)
    assert np.all(e["seg"][src] == e["seg"][tgt])


# ---- numerics -----------------------------------------------------------------------------
def test_requantise_rounds_half_up_and_saturates():
    m = 1 << 30                                              # 0.25
    assert quant.requantise(np.array([100, -10, -6, 2]), m, 32, 0, 8).tolist() == [25, 0, 0, 1]
    assert quant.requantise(np.array([100, -10, -6, 2]), m, 32, 10, 8).tolist() == [35, 8, 9, 11]
    assert quant.requantise(np.array([10_000, -10_000]), m, 32, 128, 8).tolist() == [255, 0]
    assert quant.requantise(np.array([10_000]), m, 32, 30, 6).tolist() == [63]


def small_params(cfg, seed=3):
    return quant.random_params(cfg, seed)


def test_conv1_hand_computed():
    cfg = TINY
    qp = small_params(cfg)
    lp = qp.layers[0]
    rows = [ev(0, 5, 5, 1), ev(100, 6, 5, 0)]
    n = stream.normalise_beats(cfg, beats(rows))
    s = graph.edge_slots(cfg, n.tokens)
    out = layers.conv1(lp, qp.pol_code, n.events, s)

    def q(vec):
        acc = [int(lp.bias[o]) + sum(int(lp.weight[o][j]) * vec[j] for j in range(4))
               for o in range(lp.dim)]
        return [min(max(((a * lp.mult + (1 << (lp.shift - 1))) >> lp.shift) + lp.zp_out, 0), 255)
                for a in acc]
    self1 = q([qp.pol_code[1], 0, 0, 0])
    assert out[0].tolist() == [max(lp.zp_out, v) for v in self1]
    self0 = q([qp.pol_code[0], 0, 0, 0])
    nbr = q([qp.pol_code[1], -lp.pos_code[1], 0, -lp.dt_code[1]])   # (5,5) seen from (6,5)
    assert out[1].tolist() == [max(lp.zp_out, a, b) for a, b in zip(self0, nbr)]


def test_event_adjacency_bits():
    cfg = TINY
    rows = [ev(300, 3, 4), ev(400, 4, 4)]                 # tick 3 -> tick 4: channel 0 -> 1
    n = stream.normalise_beats(cfg, beats(rows))
    s = graph.edge_slots(cfg, n.tokens)
    adj = layers.event_adjacency(cfg, n.events, s)
    assert adj[0] == 1 << 4
    assert adj[1] == (1 << 4) | (1 << (9 + 3 + 0))         # pdx = -1, pdy = 0, previous channel


def test_pool1_writes_are_running_max_and_or():
    cfg = TINY
    qp = small_params(cfg)
    rows = [ev(0, 1, 1, 1), ev(10, 2, 2, 0), ev(20, 3, 3, 1), ev(30, 9, 9, 1)]
    r = pipeline.run(cfg, qp, beats=beats(rows))
    addr, adj, feat = r.pool1_writes
    assert addr.tolist() == [0, 0, 0, 2 * 8 + 2]
    f = r.conv1
    assert feat[2].tolist() == np.max(f[:3], axis=0).tolist()
    eadj = layers.event_adjacency(cfg, r.events, r.slots)
    assert adj[2] == eadj[0] | eadj[1] | eadj[2] and adj[3] == eadj[3]


def sync_conv_loops(lp, zp_in, cur, prev):
    """Per-vertex, per-message loops straight from contracts §7 (independent of layers.py)."""
    g = cur.adj.shape[0]
    out = np.zeros((g, g, lp.dim), np.int64)
    for y in range(g):
        for x in range(g):
            a = int(cur.adj[y, x])
            if not a & 16:
                continue
            best = [lp.zp_out] * lp.dim
            for bit in range(18):
                if not (a >> bit) & 1:
                    continue
                dt, r = divmod(bit, 9)
                dy, dx = r // 3 - 1, r % 3 - 1
                src = cur if dt == 0 else prev
                feat = [int(v) - zp_in for v in src.feat[y + dy, x + dx]]
                vec = feat + [int(np.sign(dx)) * lp.pos_code[abs(dx)],
                              int(np.sign(dy)) * lp.pos_code[abs(dy)], -lp.dt_code[dt]]
                for o in range(lp.dim):
                    acc = int(lp.bias[o]) + sum(int(w) * v for w, v in zip(lp.weight[o], vec))
                    qv = ((acc * lp.mult + (1 << (lp.shift - 1))) >> lp.shift) + lp.zp_out
                    best[o] = max(best[o], min(max(qv, 0), (1 << lp.bits) - 1))
            out[y, x] = best
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_sync_conv_equals_loops(seed):
    cfg = get_config("tiny-64")
    r = pipeline.run(cfg, small_params(cfg, seed), beats=random_beats(seed, 4000, cfg, resets=False))
    assert len(r.pool1) >= 4
    lp = r.params.layers[1]
    for i in range(1, 4):
        want = sync_conv_loops(lp, r.params.zp_in(2), r.pool1[i], r.pool1[i - 1])
        assert np.array_equal(r.conv2[i].feat, want)


def test_pool_channels_hand_case():
    g = 4
    a = Channel.empty(0, 0, g, 1)
    b = Channel.empty(0, 1, g, 1)
    a.adj[1, 1], a.feat[1, 1] = 16, 7
    b.adj[1, 1], b.feat[1, 1] = 16 | (1 << 13), 9             # from (1,1) of the previous channel
    b.adj[2, 2], b.feat[2, 2] = 16 | (1 << 0), 5              # from (1,1), same channel
    p = layers.pool_channels([a, b], 2, 0, 0)
    assert p.adj[0, 0] == 16 and p.feat[0, 0, 0] == 9         # inside one cluster: no edge
    assert p.adj[1, 1] == 16 | (1 << 0) and p.feat[1, 1, 0] == 5


def test_output_grid_empty_cells_hold_zp_and_beat_order():
    cfg = TINY                                    # p_out = 1: one conv5 channel per grid
    ch = Channel.empty(0, 0, 4, 8)
    ch.adj[2, 1] = 16
    ch.feat[2, 1] = np.arange(40, 48)
    grid = layers.output_grid(cfg, [ch], zp5=30)
    assert grid[0, 0].tolist() == [30] * 8 and grid[2, 1].tolist() == list(range(40, 48))
    b = packing.grid_to_beats(grid)
    assert b.size == 16 * 8 // 8
    v = 4 * 2 + 1                                 # cell (gx=1, gy=2); dim 8 -> one beat per cell
    assert int(b[v]) == sum(c << (8 * i) for i, c in enumerate(range(40, 48)))
    assert np.array_equal(packing.beats_to_grid(b, 8), grid)


def test_head_uses_max_of_last_four_grids():
    cfg = TINY
    qp = small_params(cfg)
    zp = qp.layers[4].zp_out
    grids = [(0, k, np.full((4, 4, 8), zp + k)) for k in range(6)] + [(1, 0, np.full((4, 4, 8), zp))]
    preds = pipeline.head_predictions(qp, grids, zp)
    w, b = qp.head.weight, qp.head.bias
    for p in preds[:6]:
        want = b + w @ np.full(128, p.period)             # max of the last four = the newest
        assert p.logits.tolist() == want.tolist() and p.label == int(np.argmax(want))
    assert preds[6].logits.tolist() == b.tolist()         # new segment: history forgotten


# ---- whole pipeline invariants -------------------------------------------------------------
@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 1000))
def test_pipeline_invariants(seed):
    cfg = get_config("tiny-64")
    qp = small_params(cfg, seed % 5)
    r = pipeline.run(cfg, qp, beats=random_beats(seed, 3000, cfg))
    for i, name in enumerate(["conv1"], start=1):
        f = getattr(r, name)
        assert f.min(initial=255) >= qp.layers[0].zp_out and f.max(initial=0) <= 255
    for layer, chans in ((2, r.conv2), (3, r.conv3), (4, r.conv4), (5, r.conv5)):
        for ch in chans:
            ex = ch.exists
            assert np.all(ch.feat[ex] >= qp.layers[layer - 1].zp_out)      # ReLU floor
            assert np.all(ch.feat[ex] < 256) and np.all(ch.feat[~ex] == 0)
    for chans in (r.pool1, r.pool2):
        for ch in chans:
            assert np.all(ch.adj < (1 << 18))
            assert np.all((ch.adj[ch.exists] & 16) == 16) and np.all(ch.adj[~ch.exists] == 0)
    # Every output period of every segment comes, in order, none skipped.
    per_seg = {}
    for seg, k, _ in r.grids:
        per_seg.setdefault(seg, []).append(k)
    for ks in per_seg.values():
        assert ks == list(range(ks[0], ks[0] + len(ks)))
    assert len(r.predictions) == len(r.grids)


def test_flops_per_event_on_a_hand_graph():
    from efgcn.flops import flops_per_event
    cfg = TINY
    r = pipeline.run(cfg, small_params(cfg), beats=beats([ev(0, 5, 5), ev(100, 6, 5),
                                                          (packing.KIND_ADVANCE, 800, 0, 0, 0)]))
    f = flops_per_event(cfg, r)
    # conv1: N = 2, E = 2 self loops + 1 edge = 3, K = 1.5, F_in = 1 + 3, F_out = 8
    assert f["conv1"] == 3 * 8 * (2 * 4 + 1.5 + 1) / 2
    # both events share pool1 cell (1, 1) of channel 0: one vertex, its self bit only
    assert f["conv2"] == 1 * 8 * (2 * (8 + 3) + 1 + 1) / 2
    assert f["total"] == sum(f[f"conv{i}"] for i in range(1, 6))


# ---- streaming core: chunking, empty streams, silence, gaps, keys ----------------------------
def assert_same_record(a, b):
    assert np.array_equal(a.norm.tokens, b.norm.tokens)
    assert np.array_equal(a.norm.refused_idx, b.norm.refused_idx)
    assert np.array_equal(a.slots.connected, b.slots.connected) and np.array_equal(a.conv1, b.conv1)
    for x, y in zip(a.pool1_writes, b.pool1_writes):
        assert np.array_equal(x, y)
    for name in ("pool1", "conv2", "conv3", "pool2", "conv4", "conv5"):
        la, lb = getattr(a, name), getattr(b, name)
        assert len(la) == len(lb)
        for ca, cb in zip(la, lb):
            assert (ca.seg, ca.index) == (cb.seg, cb.index)
            assert np.array_equal(ca.adj, cb.adj) and np.array_equal(ca.feat, cb.feat)
    assert [(s, k, g.tolist()) for s, k, g in a.grids] == [(s, k, g.tolist()) for s, k, g in b.grids]
    assert [(p.seg, p.period, p.logits.tolist()) for p in a.predictions] == \
        [(p.seg, p.period, p.logits.tolist()) for p in b.predictions]


@pytest.mark.parametrize("seed", [0, 1])
def test_chunked_core_equals_one_chunk(seed):
    """The state carried between chunks (input stage, NM, open pool1 channel, previous
    channels, groups, head) is the whole state: any chunking gives the same record."""
    cfg = get_config("tiny-64")
    qp = small_params(cfg, seed)
    b = random_beats(seed, 3000, cfg, span=12 * cfg.time_window_us)
    whole = pipeline.run(cfg, qp, beats=b)
    assert len(whole.grids) > 10 and len(whole.events) > 2000
    for chunk in (997, 64):
        assert_same_record(whole, pipeline.run(cfg, qp, beats=b, chunk=chunk))


def test_stream_yields_the_records_periods_and_counters():
    cfg = TINY
    qp = small_params(cfg)
    b = random_beats(5, 2000, cfg, span=8 * cfg.time_window_us)
    r = pipeline.run(cfg, qp, beats=b)
    s = pipeline.stream(cfg, qp, beats=b, chunk=300)
    got = list(s)
    assert [(p.seg, p.period) for p in got] == [(seg, k) for seg, k, _ in r.grids]
    assert all(np.array_equal(p.grid, g) for p, (_, _, g) in zip(got, r.grids))
    assert [p.prediction.logits.tolist() for p in got] == [p.logits.tolist() for p in r.predictions]
    assert [p.end_us for p in got] == [(p.period + 1) * cfg.time_window_us // 4 for p in got]
    toks = r.norm.tokens
    c = s.counters
    assert c.refused == r.norm.refused_counts() and c.events == len(r.events)
    assert c.channels_closed == int(np.sum(toks["kind"] == TOK_CLOSE)) == len(r.pool1)
    assert c.resets == int(np.sum(toks["kind"] == TOK_RESET)) and c.grids == len(got)
    assert c.edges == int(r.slots.connected.sum()) and c.records == len(b)


def test_progress_bar_is_silent_on_short_runs(capsys):
    list(pipeline.stream(TINY, small_params(TINY), beats=beats([ev(0, 1, 1)]), progress=True))
    assert capsys.readouterr().err == ""


# Streams without events (contracts §3): an ADVANCE starts the timeline and closes channels
# like any timed beat; a RESET on an unstarted core only clears.
def test_empty_stream_gives_nothing():
    for r in (pipeline.run(TINY, small_params(TINY), beats=np.zeros(0, np.uint64)),
              pipeline.run(TINY, small_params(TINY), events=np.zeros(0, EVENT_DTYPE))):
        assert len(r.norm.tokens) == 0 and len(r.grids) == 0 and len(r.predictions) == 0
        assert len(r.events) == 0 and r.conv1.shape == (0, TINY.dim(1))


def test_advance_only_stream_emits_zp_grids_and_bias_predictions():
    qp = small_params(TINY)
    adv = packing.KIND_ADVANCE
    # tick 100 us, channel 400 us, period 800 us: ADVANCE 8000 closes channels 0..19
    r = pipeline.run(TINY, qp, beats=beats([(adv, 0, 0, 0, 0), (adv, 8000, 0, 0, 0)]))
    assert [int(t["kind"]) for t in r.norm.tokens] == [TOK_CLOSE] * 20
    assert [k for _, k, _ in r.grids] == list(range(10))
    zp5 = qp.layers[4].zp_out
    assert all((g == zp5).all() for _, _, g in r.grids)
    # z - zp5 = 0 everywhere: the logits are the head bias
    assert all(p.logits.tolist() == qp.head.bias.tolist() for p in r.predictions)
    assert all(p.label == int(np.argmax(qp.head.bias)) for p in r.predictions)
    # a later ADVANCE in the same period closes nothing more; RESET flushes to the period end
    r2 = pipeline.run(TINY, qp, beats=beats([(adv, 8100, 0, 0, 0), (adv, 8150, 0, 0, 0),
                                            (packing.KIND_RESET, 0, 0, 0, 0)]))
    assert [(int(t["kind"]), int(t["chan"])) for t in r2.norm.tokens] == \
        [(TOK_CLOSE, 20), (TOK_CLOSE, 21), (TOK_RESET, 0)]
    assert [(s, k) for s, k, _ in r2.grids] == [(0, 10)]


def test_reset_only_stream_only_clears():
    rst = (packing.KIND_RESET, 0, 0, 0, 0)
    r = pipeline.run(TINY, small_params(TINY), beats=beats([rst, rst]))
    assert [(int(t["kind"]), int(t["seg"])) for t in r.norm.tokens] == [(TOK_RESET, 0), (TOK_RESET, 1)]
    assert len(r.grids) == 0 and len(r.pool1) == 0


def test_silence_is_one_run_item():
    """2 s of silence after some events: 2,500 empty periods; each stage holds them as a
    handful of run entries, and the events after the gap see the carried NM (aliasing, §4)."""
    cfg = TINY
    qp = small_params(cfg)
    a = [ev(t, 5 + t // 100 % 3, 5) for t in range(0, 3000, 50)]
    gap = 2_000_000
    b = [ev(gap + t, 5, 5) for t in range(0, 1600, 40)]
    r = pipeline.run(cfg, qp, beats=beats(a + b))
    n_per = (gap // 800) - 3
    assert len(r.grids) > n_per and len(list(r.grids.entries())) < 30
    assert len(list(r.conv5.entries())) < 60 and len(r.pool1) == len(r.norm.tokens) - len(r.events)
    whole = [g for g in r.grids]                               # expands lazily
    assert [k for _, k, _ in whole] == list(range(len(whole)))
    # the same stream in small chunks, and as a stream with runs
    assert_same_record(r, pipeline.run(cfg, qp, beats=beats(a + b), chunk=7))
    items = list(pipeline.stream(cfg, qp, beats=beats(a + b), runs=True))
    assert any(isinstance(i, pipeline.PeriodRun) and i.count > 2000 for i in items)
    assert sum(getattr(i, "count", 1) for i in items) == len(r.grids)


def _events(rows):
    from efgcn import events as E
    return E.concat(*[E.make_events([x], [y], [t], [p]) for t, x, y, p in rows])


@pytest.mark.parametrize("gap", [(1 << 31) - 1, 1 << 31, (1 << 32) - 1, 1 << 32, 1 << 40])
def test_gaps_of_any_length_from_events_are_exact(gap):
    """Events in a file may be any distance apart: the host conversion puts ADVANCE beats into
    gaps of 2^31 us or more, so the second event arrives at its exact time, from events and
    from the beats the host sends alike."""
    cfg = TINY
    qp = small_params(cfg)
    t0 = 123_456
    ev2 = _events([(t0, 4, 4, 1), (t0 + gap, 4, 5, 0)])
    b = packing.events_to_beats(ev2, cfg.sensor_w, cfg.sensor_h)
    f = packing.unpack_input(b)
    n_adv = int(np.sum(f["kind"] == packing.KIND_ADVANCE))
    assert n_adv == (0 if gap < 1 << 31 else -(-(gap - (1 << 31) + 1) // packing.MAX_STEP))
    d = (np.diff(f["t"]) % (1 << 32))
    assert np.all(d < 1 << 31)
    tick0, tick1 = t0 // 100, (t0 + gap) // 100                # tick = t * 32 / 3200
    k0, k1 = tick0 // 4 // 2, tick1 // 4 // 2                  # channel // cpo
    for src in ({"events": ev2}, {"beats": b}):
        s = pipeline.stream(cfg, qp, runs=True, **src)
        items = list(s)
        assert s.counters.events == 2 and s.counters.refused == {
            "malformed": 0, "out_of_sensor": 0, "backwards": 0}
        assert sum(getattr(i, "count", 1) for i in items) == k1 - k0    # periods before event 2
        assert items[0].period == k0 and len(items) < 20 + 3 * n_adv      # O(1) per beat
        last = items[-1]
        assert last.period + getattr(last, "count", 1) == k1


@pytest.mark.parametrize("gap,refused", [((1 << 31) - 1, 0), (1 << 31, 1), ((1 << 32) - 1, 1)])
def test_beats_carry_steps_below_2_31_only(gap, refused):
    """On the wire (32-bit ts) a step of 2^31 or more is BACKWARDS (contracts §3); 2^32 is
    indistinguishable from 0, which is why the host inserts ADVANCE beats."""
    b = packing.pack_events(_events([(0, 4, 4, 1), (gap, 4, 5, 0)]))
    c = stream.Normaliser(TINY).feed(*stream.beat_fields(b))      # CLOSE runs, not expanded
    assert c.refused_why.tolist() == [stream.REFUSE_BACKWARDS] * refused
    assert len(c.events) == 2 - refused


def test_pool1_keys_do_not_collide_across_segments_and_channels():
    """Channel 2^20 of segment 0 and channel 0 of segment 1, same pool1 cell: separate RMW
    runs (a packed (seg << 40) + (chan << 20) + addr key merged them)."""
    cfg = TINY
    qp = small_params(cfg)
    t_big = (1 << 20) * 400 + 50                               # channel 2^20
    rows = [ev(t_big, 1, 1, 1), ev(t_big + 10, 2, 2, 0), (packing.KIND_RESET, 0, 0, 0, 0),
            ev(50, 1, 2, 0), ev(60, 3, 3, 1), (packing.KIND_RESET, 0, 0, 0, 0),
            ev(t_big + 400 * (1 << 20), 2, 1, 1)]               # segment 2, channel 2^21
    r = pipeline.run(cfg, qp, beats=beats(rows))
    assert r.events["chan"].tolist() == [1 << 20, 1 << 20, 0, 0, 1 << 21]
    addr, adj, feat = r.pool1_writes
    assert addr.tolist() == [0] * 5
    f, eadj = r.conv1, layers.event_adjacency(cfg, r.events, r.slots)
    assert feat[2].tolist() == f[2].tolist() and adj[2] == eadj[2]      # first of its run
    assert feat[3].tolist() == np.maximum(f[2], f[3]).tolist()
    assert feat[4].tolist() == f[4].tolist() and adj[4] == eadj[4]
    assert feat[1].tolist() == np.maximum(f[0], f[1]).tolist()
    ids = layers.group_ids(np.array([0, 1, 0]), np.array([1 << 20, 0, 1 << 20]), np.array([0, 0, 0]))
    assert ids[0] == ids[2] != ids[1]


def test_run_on_the_sequential_graph_reference_gives_the_same_record():
    cfg = TINY
    qp = small_params(cfg)
    b = random_beats(3, 1500, cfg)
    assert_same_record(pipeline.run(cfg, qp, beats=b), pipeline.run(cfg, qp, beats=b,
                                                                     reference_graph=True))
