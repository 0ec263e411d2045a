"""Float / QAT model: parameter counts, graphs equal to the golden model's, the fast forward
equal to the per-edge definition, fake quantisation bit-exact with the golden model, bundles."""
import json

import numpy as np
import pytest
import torch

from efgcn.config import EDGE_OFFSETS, Config, get_config
from efgcn.flops import param_count
from efgcn.golden import pipeline
from efgcn.golden import quant as gquant
from efgcn.model import export as X
from efgcn.model import graphs as G
from efgcn.model import integer as I
from efgcn.model import net as N
from efgcn.model import quant as Q
from efgcn.model import synth as S

torch.set_num_threads(1)
SMALL_SYNTH = S.SynthSpec(sensor_w=64, sensor_h=64, size=(5.0, 9.0), speed=(100.0, 300.0))


def cfg64(variant="s", bits=(8,) * 5) -> Config:
    return get_config(f"{variant}-64-100ms").replace(sensor_w=64, sensor_h=64, bits=bits,
                                                    name=f"{variant}-64-test")


@pytest.fixture(scope="module")
def samples64():
    ev, labels = S.make_dataset(SMALL_SYNTH, 10, seed=3)
    ev.append(ev[0][:0])                                  # an empty sample
    return ev, np.append(labels, 1)


# ---- parameter counts (paper) ------------------------------------------------------------
@pytest.mark.parametrize("variant,classes,count", [
    ("s", 2, 5202), ("b", 2, 10578), ("l", 2, 20178),
    ("s", 100, 55476), ("b", 100, 111028), ("l", 100, 220980)])
def test_parameter_counts_equal_the_paper(variant, classes, count):
    cfg = get_config(f"{variant}-128-100ms")
    m = N.EFGCN(cfg, classes)
    assert m.param_count() == count == param_count(cfg, classes)["total"]
    n_lin = sum(p.numel() for name, p in m.named_parameters() if ".bn." not in name)
    assert n_lin == count                      # BatchNorm is folded away for the count


# ---- graphs -------------------------------------------------------------------------------
def _golden_vertices(chans):
    out = set()
    for ch in chans:
        ys, xs = np.nonzero(ch.exists)
        out |= {(ch.seg, ch.index, int(y), int(x), int(ch.adj[y, x])) for y, x in zip(ys, xs)}
    return out


def test_pooled_graphs_equal_the_golden_model(samples64):
    ev, labels = samples64
    cfg = cfg64()
    gs = G.build_graphs(cfg, ev, labels)
    run = pipeline.run(cfg, gquant.random_params(cfg, 0), events=G.sample_stream(cfg, ev))
    assert set(gs.pooled_vertices(1)) == _golden_vertices(run.pool1)
    assert set(gs.pooled_vertices(2)) == _golden_vertices(run.pool2)
    # event level: the golden edge list, and conv1 message codes from the slots
    tgt, src = __import__("efgcn.golden.graph", fromlist=["x"]).edge_list(cfg, run.slots, run.events)
    assert sorted(zip(gs.dst0.tolist(), gs.src0.tolist())) == sorted(zip(tgt.tolist(), src.tolist()))
    assert gs.count("v0") == len(run.events)
    # pool1 cell of every event, output cell of every pool2 vertex
    x1 = gs.pos1[gs.up0, :2]
    assert np.array_equal(x1, gs.pos0[:, :2] // 4)
    assert np.array_equal(gs.pos1[gs.up0, 2], gs.pos0[:, 2] // 4)
    cell = gs.up2 % 16
    assert np.array_equal(cell, (gs.pos2[:, 1] // cfg.p_out) * 4 + gs.pos2[:, 0] // cfg.p_out)
    # every pool1 vertex has at least one conv1 pair; histogram counts every event edge
    assert np.array_equal(np.unique(gs.pv), np.arange(gs.count("v1")))
    assert gs.hist0.sum() == gs.count("e0")


def test_graph_set_batch_concat_and_npz_round_trip(samples64):
    ev, labels = samples64
    cfg = cfg64()
    gs = G.build_graphs(cfg, ev, labels)
    sub = gs.batch([4, 1, 7])
    direct = G.build_graphs(cfg, [ev[4], ev[1], ev[7]], labels[[4, 1, 7]])
    for k in direct.arrays:
        assert np.array_equal(sub.arrays[k], direct.arrays[k]), k
    assert np.array_equal(sub.hist0, direct.hist0)
    chunked = G.build_graphs(cfg, ev, labels, chunk_events=3000)       # several chunks
    for k in gs.arrays:
        assert np.array_equal(chunked.arrays[k], gs.arrays[k]), k
    back = G.GraphSet.from_npz_dict(gs.lean().to_npz_dict())
    assert not back.has_events and np.array_equal(back.src1, gs.src1)
    lean = G.build_graphs(cfg, ev, labels, keep_events=False)
    for k in lean.arrays:
        assert np.array_equal(lean.arrays[k], gs.arrays[k]), k


def test_sample_stream_rejects_unwindowed_samples():
    cfg = cfg64()
    from efgcn.events import make_events
    with pytest.raises(ValueError):
        G.sample_stream(cfg, [make_events([1], [1], [cfg.time_window_us], [0])])


# ---- the fast forward equals the per-edge definition -----------------------------------
def _reference_forward(model: N.EFGCN, gs: G.GraphSet) -> torch.Tensor:
    """PointNetConv by definition on every edge (eval mode: BN with running statistics)."""
    def conv(c, x, src, dst, dpos, n):
        w, b = c.folded()
        m = torch.cat([x[src], dpos], 1) @ w.T + b
        out = torch.full((n, w.shape[0]), -np.inf)
        for e in range(len(src)):
            out[dst[e]] = torch.maximum(out[dst[e]], m[e])
        return torch.relu(out)

    def pool(x, up, n):
        out = torch.zeros(n, x.shape[1])
        for i in range(len(up)):
            out[up[i]] = torch.maximum(out[up[i]], x[i])
        return out

    t = lambda a: torch.from_numpy(np.asarray(a, np.int64))   # noqa: E731
    x = Q.pol_value(model.spec, t(gs.pol))[:, None]
    src0, dst0 = t(gs.src0), t(gs.dst0)
    p0 = torch.from_numpy(gs.pos0.astype(np.float32))
    h = conv(model.convs[0], x, src0, dst0, p0[src0] - p0[dst0], gs.count("v0"))
    h = pool(h, t(gs.up0), gs.count("v1"))
    for lv, layers in ((1, (2, 3)), (2, (4, 5))):
        if lv == 2:
            h = pool(h, t(gs.up1), gs.count("v2"))
        n = gs.count(f"v{lv}")
        pos = torch.from_numpy(gs.arrays[f"pos{lv}"].astype(np.float32))
        src = torch.cat([torch.arange(n), t(gs.arrays[f"src{lv}"])])
        dst = torch.cat([torch.arange(n), t(gs.arrays[f"dst{lv}"])])
        for layer in layers:
            h = conv(model.convs[layer - 1], h, src, dst, pos[src] - pos[dst], n)
    z = pool(h, t(gs.up2), 16 * gs.n).reshape(gs.n, -1)
    return model.head(z)


def test_fast_float_forward_equals_the_per_edge_definition(samples64):
    ev, labels = samples64
    cfg = cfg64()
    gs = G.build_graphs(cfg, ev[:4], labels[:4])
    torch.manual_seed(1)
    m = N.EFGCN(cfg, 3)
    with torch.no_grad():                         # non-trivial BN statistics, negative scales
        for c in m.convs:
            c.bn.running_mean.uniform_(-0.5, 0.5)
            c.bn.running_var.uniform_(0.5, 2.0)
            c.bn.weight.uniform_(-1.5, 1.5)
            c.bn.bias.uniform_(-0.2, 0.2)
    m.eval()
    with torch.no_grad():
        fast = m(N.to_torch(gs.lean()))
        ref = _reference_forward(m, gs)
    assert torch.allclose(fast, ref, atol=1e-4, rtol=1e-4)


def test_training_mode_bn_statistics_and_gradients(samples64):
    ev, labels = samples64
    cfg = cfg64()
    b = N.to_torch(G.build_graphs(cfg, ev, labels, keep_events=False))
    m = N.EFGCN(cfg, 8)
    m.train()
    loss = torch.nn.functional.cross_entropy(m(b), b.labels)
    loss.backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in m.parameters())
    assert m.convs[1].bn.num_batches_tracked == 1
    # conv1 BN statistics are those of every conv1 message (the code histogram)
    c1 = m.convs[0]
    with torch.no_grad():
        t = m.x0 @ c1.lin.weight.T + c1.lin.bias
        w = b.hist0.float()
        mean = (w @ t) / w.sum()
    assert torch.allclose(c1.bn.running_mean, 0.9 * 0 + 0.1 * mean, atol=1e-5)


# ---- quantisation -------------------------------------------------------------------------
def test_requantise_matches_the_golden_formula():
    rng = np.random.default_rng(0)
    acc = rng.integers(-(1 << 31), 1 << 31, 2000)
    for mult, shift, zp, bits in ((123456789, 32, 7, 8), (1 << 30, 40, 0, 6), (5, 3, 100, 7)):
        got = Q.requantise_exact(torch.from_numpy(acc), mult, shift, zp, bits).numpy()
        assert np.array_equal(got, gquant.requantise(acc, mult, shift, zp, bits))


@pytest.mark.parametrize("m", [1e-9, 3.1e-4, 0.25, 0.7, 3.0])
def test_multiplier_is_accurate_and_in_range(m):
    mult, shift = Q.multiplier(m)
    assert 0 < mult < (1 << 31) and 1 <= shift <= 62
    assert abs(mult / 2 ** shift - m) <= m * 2 ** -19


def _calibrated(cfg, classes, spec, b, seed=0):
    torch.manual_seed(seed)
    m = N.EFGCN(cfg, classes, spec)
    m.train()
    m(b, observe=True)                    # BN statistics and observed ranges
    m.eval()
    return m


@pytest.mark.parametrize("variant,bits,spec", [
    ("s", (8,) * 5, Q.QuantSpec()),
    ("b", (6,) * 5, Q.QuantSpec(head_bits=8, pol="01", zero_point="messages")),
    ("s", (7,) * 5, Q.QuantSpec(head_bits=7)),
    ("l", (8, 8, 8, 6, 6), Q.QuantSpec(zero_point="messages"))])
def test_fake_quant_is_bit_exact_with_the_golden_model(samples64, variant, bits, spec):
    ev, labels = samples64
    cfg = cfg64(variant, bits)
    gs = G.build_graphs(cfg, ev, labels, keep_events=False)
    b = N.to_torch(gs)
    m = _calibrated(cfg, 5, spec, b)
    with torch.no_grad():
        codes = {}
        logits = m(b, mode="qat", codes=codes).double().numpy()
    qp = X.quant_params(m)
    run = pipeline.run(cfg, qp, events=G.sample_stream(cfg, ev))
    # every pooled stage: the codes of each existing vertex equal the golden channel memory
    for stage, chans, level in (("pool1", run.pool1, 1), ("conv3", run.conv3, 1),
                                ("pool2", run.pool2, 2), ("conv5", run.conv5, 2)):
        by_key = {(c.seg, c.index): c for c in chans}
        pos = gs.arrays[f"pos{level}"]
        seg = np.searchsorted(gs.ptr[f"v{level}"], np.arange(len(pos)), side="right") - 1
        got = codes[stage].numpy()
        for i in range(0, len(pos), 7):
            ch = by_key[(int(seg[i]), int(pos[i, 2]))]
            assert np.array_equal(ch.feat[pos[i, 1], pos[i, 0]], got[i]), (stage, i)
    hq = m.head_quant()
    ilog = np.rint(logits / (hq["s_w"] * hq["s_in"]))
    glog = I.golden_logits(cfg, qp, ev)
    assert np.array_equal(ilog, glog)
    assert np.array_equal(glog[-1], qp.head.bias)         # empty sample: the head bias


def test_qat_forward_has_gradients(samples64):
    ev, labels = samples64
    cfg = cfg64()
    b = N.to_torch(G.build_graphs(cfg, ev, labels, keep_events=False))
    m = _calibrated(cfg, 8, Q.QuantSpec(), b)
    m.train()
    loss = torch.nn.functional.cross_entropy(m(b, mode="qat", observe=True), b.labels)
    loss.backward()
    for c in m.convs:
        assert c.lin.weight.grad is not None and c.lin.weight.grad.abs().sum() > 0
    assert m.head.weight.grad.abs().sum() > 0


def test_layer_constants_respect_the_contract(samples64):
    ev, labels = samples64
    cfg = cfg64("b", (6,) * 5)
    b = N.to_torch(G.build_graphs(cfg, ev, labels, keep_events=False))
    m = _calibrated(cfg, 3, Q.QuantSpec(zero_point="messages"), b)
    qp = X.quant_params(m)
    for i, lp in enumerate(qp.layers, start=1):
        assert np.abs(lp.weight).max() <= 63                # |w| <= 2^b - 1
        assert lp.bits == 6 and 0 <= lp.zp_out < 64
        if i > 1:
            assert qp.zp_in(i) == qp.layers[i - 2].zp_out
    assert qp.layers[0].pos_code == (0, 21, 42, 63)
    assert qp.pol_code == (-21, 21)
    assert any(lp.zp_out > 0 for lp in qp.layers)


# ---- bundles -------------------------------------------------------------------------------
def test_bundle_round_trip_and_hardware_files(samples64, tmp_path):
    ev, labels = samples64
    cfg = cfg64()
    b = N.to_torch(G.build_graphs(cfg, ev, labels, keep_events=False))
    m = _calibrated(cfg, 4, Q.QuantSpec(), b)
    path = X.export_bundle(m, tmp_path / "bundle", ["a", "b", "c", "d"], {"note": "test"})
    bundle = X.load_bundle(path)
    qp = X.quant_params(m)
    assert bundle.cfg == cfg and bundle.class_names == ["a", "b", "c", "d"]
    for a, c in zip(bundle.params.layers, qp.layers):
        assert np.array_equal(a.weight, c.weight) and np.array_equal(a.bias, c.bias)
        assert (a.mult, a.shift, a.zp_out, a.pos_code) == (c.mult, c.shift, c.zp_out, c.pos_code)
    assert np.array_equal(bundle.params.head.weight, qp.head.weight)
    man = json.loads((path / "manifest.json").read_text())
    assert man["format"] == "efgcn-bundle" and man["version"] == X.VERSION
    # hardware files for the bundle's configuration and for another m
    files, warn = X.bundle_to_hw(path, tmp_path / "hw")
    assert not warn and {f.name for f in files} == {"efgcn_cfg_pkg.sv", "efgcn_params_pkg.sv"}
    assert len((tmp_path / "hw" / "conv2_w.mem").read_text().splitlines()) == cfg.dim(2) // cfg.m(2)
    _, warn = X.bundle_to_hw(path, tmp_path / "hw2", cfg.replace(m_override=(2, 2, 2, 2)))
    assert not warn
    _, warn = X.bundle_to_hw(path, tmp_path / "hw3", cfg.replace(beta=128))
    assert any("beta" in w for w in warn)
    with pytest.raises(X.BundleError):
        X.bundle_to_hw(path, tmp_path / "hw4", get_config("b-128-100ms"))
    # a changed array or version is refused
    man["version"] = 99
    (path / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(X.BundleError, match="version"):
        X.load_bundle(path)
    man["version"] = X.VERSION
    (path / "manifest.json").write_text(json.dumps(man))
    blob = bytearray((path / "params.npz").read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    (path / "params.npz").write_bytes(bytes(blob))
    with pytest.raises(X.BundleError, match="SHA-256"):
        X.load_bundle(path)


def test_code0_table_matches_slot_offsets():
    t = G.code0_table()
    assert t.shape == (G.N_CODES0, 4)
    for s, (dx, dy) in enumerate(EDGE_OFFSETS):
        assert tuple(t[2 + 8 * s + 2 * 3 + 1]) == (1, dx, dy, 3)
