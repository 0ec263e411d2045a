"""Importer of the authors' model files (efgcn.import_reference, docs/import-reference.md).

The files are written here by hand from the format description (reference-hw.md §8.6: MSB ->
LSB the weight codes of inputs D+2 .. 0, then the int32 bias; leading zeros sometimes
omitted), and the expected numbers are worked out by hand in the comments."""
import json

import numpy as np
import pytest

from efgcn import cli
from efgcn import events as E
from efgcn import import_reference as R
from efgcn.bench import synthetic_events
from efgcn.config import get_config
from efgcn.golden import packing, pipeline
from efgcn.bundle import bundle_to_hw, load_bundle
from efgcn.runtime import GoldenBackend, Runtime

TINY = get_config("tiny-32")          # dims 8 everywhere, beta 32, 32x32 sensor, TW 3200 us
ZPW = 190


def mem_line(codes, bias, strip=False):
    """codes[k] = weight code of input k (0..D-1 features, D dx, D+1 dy, D+2 dt)."""
    s = "".join(f"{c:02X}" for c in reversed(codes)) + f"{bias & 0xFFFFFFFF:08X}"
    return s.lstrip("0") or "0" if strip else s


def write_mem(path, rows, strip_every=0):
    lines = [mem_line(c, b, strip=bool(strip_every) and i % strip_every == 0)
             for i, (c, b) in enumerate(rows)]
    path.write_text("\n".join(lines) + "\n")


def random_rows(rng, d_in, d_out, zpw, spread=3, bias=300):
    return [([zpw + int(v) for v in rng.integers(-spread, spread + 1, d_in + 3)],
             int(rng.integers(-bias, bias + 1))) for _ in range(d_out)]


def conv1_hand(dim):
    # neuron 1 differs so that a dt message can win; the rest share neuron 0's weights.
    w = [["3", "-9'd2", "9'h005", 7]] + [[0, 1, -4, -6]] + [[3, -2, 5, 7]] * (dim - 2)
    b = ["0x190"] + [0] + [400] * (dim - 2)
    return w, b


def write_reference(d, cfg, seed=0, head_rows=None, classes=3, conv2_rows=None,
                    strip_every=3, head=None, mults=(1 << 30, 1 << 30, 1 << 29, 1 << 29, 1 << 29)):
    rng = np.random.default_rng(seed)
    d.mkdir(parents=True, exist_ok=True)
    w1, b1 = conv1_hand(cfg.dim(1))
    C = {"format": "efgcn-reference-constants", "version": 1, "config": cfg.name,
         "precision": 8, "polarity": "01",
         "conv1": {"zp_out": 100, "mult": mults[0], "scale_in": [42, 85, 127],
                   "weight": w1, "bias": b1}}
    zps = [100, 120, 110, 105, 130]
    for i in range(2, 6):
        C[f"conv{i}"] = {"zp_out": zps[i - 1], "mult": f"32'd{mults[i - 1]}", "scale_in": 35,
                         "zpw": ZPW + i}
        rows = conv2_rows if (i == 2 and conv2_rows is not None) else \
            random_rows(rng, cfg.in_dim(i), cfg.dim(i), ZPW + i)
        write_mem(d / f"conv{i}_param.mem", rows, strip_every)
    if head is not None:
        C["head"] = head
    (d / "reference-constants.json").write_text(json.dumps(C, indent=1))
    n = head_rows if head_rows is not None else 16 * cfg.dim(5)
    hw = rng.integers(-20, 21, size=(n, classes))
    (d / "head.txt").write_text("# authors' head\n" + "\n".join(
        ",".join(str(v) for v in r) if i % 2 else " ".join(str(v) for v in r)
        for i, r in enumerate(hw)) + "\n")
    return d, hw


# ---- format details ----------------------------------------------------------------------
def test_decode_example_line_of_base_conv2(tmp_path):
    """reference-hw.md §8.6: Base_100ms_128 conv2 line 0: bias 0xFFFFFEA7 = -345, dt code 0xC0 ->
    +2 with ZPW = 190, dy 0xBD -> -1, dx 0xBF -> +1, input-0 code 0xBB -> -3."""
    cfg = get_config("b-128-100ms")
    rng = np.random.default_rng(1)
    rows = random_rows(rng, 16, 32, 190)
    codes = [0xBB] + [190 + k for k in range(1, 16)] + [0xBF, 0xBD, 0xC0]
    rows[0] = (codes, -345)
    rows[1] = ([0x00] * 19, 0x0000002A)         # all-zero codes: the line is just "2A"
    d = tmp_path / "base"
    write_reference(d, cfg, 1, head_rows=64 * 64, classes=10, strip_every=0)
    write_mem(d / "conv2_param.mem", rows)
    text = (d / "conv2_param.mem").read_text().splitlines()
    assert len(text[0]) == 46 and text[0].endswith("FFFFFEA7") and text[0].startswith("C0BDBF")
    text[1] = "2A"                               # leading zeros omitted
    (d / "conv2_param.mem").write_text("\n".join(text) + "\n")
    # the constants the spec gives for Base_100ms_128 conv2
    C = json.loads((d / "reference-constants.json").read_text())
    C["conv2"] = {"zp_out": 200, "mult": 40012032, "scale_in": 35, "zpw": 190}
    C["conv1"]["zp_out"] = 149
    (d / "reference-constants.json").write_text(json.dumps(C))
    imp = R.import_reference(d, d / "head.txt")
    lp = imp.params.layers[1]
    assert lp.bias[0] == -345 and lp.weight[0, 0] == -3
    assert lp.weight[0, 16:].tolist() == [1, -1, 2]                    # dx, dy, dt
    assert lp.weight[0, 1:16].tolist() == list(range(1, 16))
    assert lp.bias[1] == 42 and lp.weight[1].tolist() == [-190] * 19
    assert (lp.mult, lp.shift, lp.zp_out, lp.pos_code, lp.dt_code) == (40012032, 32, 200, (0, 35),
                                                                       (0, 35))
    assert imp.params.head.form == "concat4" and imp.params.head.weight.shape == (10, 4096)
    out = R.write_bundle(imp, tmp_path / "bundle")
    b = load_bundle(out)
    assert b.params.layers[1].weight[0].tolist() == lp.weight[0].tolist()
    assert b.manifest["meta"]["files"]["conv2"]["short_lines"] >= 1
    assert b.params.head.form == "concat4"


def test_mem_reader_errors(tmp_path):
    with pytest.raises(R.ReferenceImportError, match="x.mem:2: not one hex"):
        R.read_mem_lines("00FF\nZZ\n", 16, "x.mem")
    with pytest.raises(R.ReferenceImportError, match="x.mem:1: 5 hex digits"):
        R.read_mem_lines("1FFFF\n", 16, "x.mem")
    vals, short = R.read_mem_lines("// comment\n0FFFF\n\nA_BC // tail\n", 16, "x.mem")
    assert vals == [0xFFFF, 0xABC] and short == 1
    d, _ = write_reference(tmp_path / "r", TINY)
    p = d / "conv3_param.mem"
    p.write_text("\n".join(p.read_text().splitlines()[:-1]) + "\n")
    with pytest.raises(R.ReferenceImportError, match="conv3_param.mem: 7 lines"):
        R.import_reference(d, d / "head.txt")


@pytest.mark.parametrize("text,want", [("32'hFFFFFEA7", -345), ("-9'd13", -13), ("9'h1F3", -13),
                                       ("9'sh00D", 13), ("0x2A", 42), ("-17", -17), (7, 7)])
def test_parse_int_literals(text, want):
    assert R.parse_int(text, "t") == want


def test_bias32_and_bad_literals():
    assert R.bias32(0xFFFFFEA7, "b") == -345 and R.bias32(345, "b") == 345
    for bad in ("4'h1F", "12q", 1.5, True):
        with pytest.raises(R.ReferenceImportError):
            R.parse_int(bad, "t")
    with pytest.raises(R.ReferenceImportError):
        R.bias32(1 << 32, "b")


# ---- arithmetic by hand ------------------------------------------------------------------
def hand_conv2_rows(rng):
    zpw = ZPW + 2
    rows = random_rows(rng, 8, 8, zpw)
    rows[0] = ([zpw + 2] + [zpw] * 10, 345)
    rows[1] = ([zpw + 1, zpw + 50] + [zpw] * 9, -100)
    rows[2] = ([zpw] * 10 + [zpw + 60], 0)
    return rows


def test_imported_arithmetic_matches_hand_values(tmp_path):
    d, _ = write_reference(tmp_path / "r", TINY,
                           conv2_rows=hand_conv2_rows(np.random.default_rng(2)))
    qp = R.import_reference(d, d / "head.txt").params
    assert qp.pol_code == (0, 42)
    assert qp.layers[0].weight[0].tolist() == [3, -2, 5, 7] and qp.layers[0].bias[0] == 400
    tw = TINY.time_window_us
    # A: one event at (5, 5), p = 1. conv1 self loop only: input [P1 = 42, 0, 0, 0].
    #    neuron 0: 400 + 3*42 = 526; *2^30/2^32 = 131.5 -> half up 132; + zp 100 = 232
    #    neuron 1: bias 0 -> 0 + 100 = 100 (the ReLU floor)
    ra = pipeline.run(TINY, qp, events=E.concat(E.make_events([5], [5], [0], [1]), E.advance(tw)))
    assert ra.conv1[0].tolist() == [232, 100] + [232] * 6
    # conv2 at pool1 cell (1, 1), zp_in = 100 so inputs are [132, 0, 132, ...]:
    #    neuron 0: 345 + 2*132 = 609 -> 152.25 -> 152 + 120 = 272 -> saturates to 255
    #              (the authors' wrap would give 272 - 256 = 16, then max with zp = 120)
    #    neuron 1: -100 + 1*132 + 50*0 = 32 -> 8 + 120 = 128
    #    neuron 2: 0 (the dt weight 60 meets a 0 position input) -> 120
    ch = next(c for c in ra.conv2 if c.exists[1, 1])
    assert ch.feat[1, 1, :3].tolist() == [255, 128, 120]
    # B: (5,5) p=1 and (6,5) p=0 at tick 0, then (5,6) p=1 at tick 1 (100 us).
    ev = E.concat(E.make_events([5, 6, 5], [5, 5, 6], [0, 0, 100], [1, 0, 1]), E.advance(tw))
    rb = pipeline.run(TINY, qp, events=ev)
    # event 2, neuron 0: self [0,0,0,0] -> 400 -> 100 + 100 = 200; neighbour (5,5) at dx = -1,
    #   dt 0, pol 1: [42, -42, 0, 0] -> 400 + 126 + 84 = 610 -> 152.5 -> 153 + 100 = 253
    assert rb.conv1[1, 0] == 253
    # event 3, neuron 1 (w = [0, 1, -4, -6], b = 0): self -> 100;
    #   (5,5): dx 0, dy -1, dt 1, pol 1: [42, 0, -42, -42] -> 168 + 252 = 420 -> 105 -> 205
    #   (6,5): dx 1, dy -1, dt 1, pol 0: [0, 42, -42, -42] -> 42 + 420 = 462 -> 115.5 -> 116 -> 216
    assert rb.conv1[2, 1] == 216
    # event 3, neuron 0: self 526 -> 232 beats (5,5): 400+126-210-294 = 22 -> 5.5 -> 6 -> 106
    assert rb.conv1[2, 0] == 232


def test_wrap_check_and_audit_flag_the_saturating_neuron(tmp_path):
    d, _ = write_reference(tmp_path / "r", TINY,
                           conv2_rows=hand_conv2_rows(np.random.default_rng(2)))
    imp = R.import_reference(d, d / "head.txt")
    wc = {w["layer"]: w for w in R.wrap_check(imp.params)}
    # conv1 is exact over the reachable messages (dx^2 + dy^2 + dt^2 <= 9): neuron 0
    # (w = [3, -2, 5, 7], b = 400) peaks at p = 1, dx = 0, dy = +3, dt = 0: 400 + 126 + 5*127
    # = 1161 -> 290.75 -> 290 + 100 = 390 (a plain box bound would say 1415 -> 454)
    assert 0 in wc["conv1"]["may_wrap_high"] and wc["conv1"]["value_range"][1] == 390
    # its lowest: p = 0, dx = 1, dy = -2, dt = 2 (1 + 4 + 4 = 9): 400 + 3*0 - 2*42 + 5*(-85)
    # + 7*(-85) = -704 -> -175.5 -> half up -175.5 + 0.5 = -175, floor -> -176 + 100 = -76 < 0
    assert wc["conv1"]["value_range"][0] == -76 and 0 in wc["conv1"]["may_wrap_low"]
    # conv2 neuron 0 (feature-0 weight 2, bias 345, nothing else): 345 + 2*(255 - 100) = 655
    # -> 164 + 120 = 284 > 255; its smallest value 345 -> 86 + 120 = 206
    assert 0 in wc["conv2"]["may_wrap_high"] and 0 not in wc["conv2"]["may_wrap_low"]
    tw = TINY.time_window_us
    run = pipeline.run(TINY, imp.params,
                       events=E.concat(E.make_events([5], [5], [0], [1]), E.advance(tw)))
    au = {a["layer"]: a for a in R.audit_wrap(run)}
    assert au["conv1"] == {"layer": "conv1", "messages": 1, "messages_out_of_range": 0,
                           "values_below": 0, "values_above": 0}
    assert au["conv2"]["messages"] == 1 and au["conv2"]["values_above"] >= 1


def test_wrap_check_clean_layer_and_strict_cli(tmp_path, capsys):
    # all-zero effective weights and zero bias: every value is exactly zp_out, nothing can wrap
    d, _ = write_reference(tmp_path / "r", TINY)
    for i in range(2, 6):
        write_mem(d / f"conv{i}_param.mem", [([ZPW + i] * (TINY.in_dim(i) + 3), 0)] * TINY.dim(i))
    imp = R.import_reference(d, d / "head.txt")
    wc = R.wrap_check(imp.params)
    for w in wc[1:]:
        assert w["may_wrap_low"] == w["may_wrap_high"] == [] and w["value_range"][0] == \
            w["value_range"][1] == imp.params.layers[int(w["layer"][-1]) - 1].zp_out
    # conv1's hand weights can wrap (see above): --strict refuses and writes nothing
    rc = cli.main(["import-reference", str(d), str(d / "head.txt"), "-o", str(tmp_path / "b"),
                   "--strict"])
    assert rc == 1 and not (tmp_path / "b").exists()
    err = capsys.readouterr().err
    assert "warning: conv1: 8 neuron(s)" in err and "conv2" not in err.split("error")[0]
    assert "efgcn: error: --strict" in err


# ---- head forms --------------------------------------------------------------------------
def authors_logits(hw, grids_xyzt_bursts, zp):
    """Their PS head on the bursts of one window (burst t = grid of period t): byte i of burst t
    goes to x*16*dim + y*4*dim + t*dim + f with x = (i // dim) % 4, y = i // (4 * dim), then
    logit_j = sum_i W[i][j] * (z_i - zp)."""
    dim = len(grids_xyzt_bursts[0]) // 16
    z = np.full(64 * dim, zp, np.int64)
    for t, burst in enumerate(grids_xyzt_bursts):
        for i, v in enumerate(burst):
            f, x, y = i % dim, (i // dim) % 4, i // (4 * dim)
            z[x * 16 * dim + y * 4 * dim + t * dim + f] = v
    return [int(sum(int(hw[i, j]) * int(z[i] - zp) for i in range(len(z))))
            for j in range(hw.shape[1])]


def paper_logits(hw, grids, zp):
    """max over the grids, rows [x][y][f] of the file."""
    dim = grids[0].shape[2]
    m = np.max(np.stack(grids), axis=0)                   # [gy, gx, f]
    return [int(sum(int(hw[(x * 4 + y) * dim + f, j]) * int(m[y, x, f] - zp)
                    for x in range(4) for y in range(4) for f in range(dim)))
            for j in range(hw.shape[1])]


def test_head_forms_against_the_authors_rules(tmp_path):
    dim, zp5 = TINY.dim(5), 130
    rng = np.random.default_rng(4)
    grids = [rng.integers(zp5, 256, size=(4, 4, dim)) for _ in range(4)]
    hist = [(0, k, g) for k, g in enumerate(grids)]
    # demo form: 64*dim rows, reversed classes, file zero point 140 (folded into the bias)
    hw = rng.integers(-20, 21, size=(64 * dim, 4))
    head = R.head_from_file(hw, dim, zp5, zp_file=140, reversed_classes=True)
    assert head.form == "concat4"
    qp = type("P", (), {"head": head})()
    ours = pipeline.head_predictions(qp, hist, zp5)[-1]
    theirs = authors_logits(hw, [g.reshape(-1) for g in grids], 140)
    assert ours.logits.tolist() == theirs[::-1]           # our class c = their column C-1-c
    # the first prediction: grids of periods -3..-1 are missing and count as all zp5
    first = pipeline.head_predictions(qp, hist[:1], zp5)[0]
    empty = np.full((4, 4, dim), zp5)
    assert first.logits.tolist() == authors_logits(
        hw, [g.reshape(-1) for g in (empty, empty, empty, grids[0])], 140)[::-1]
    # paper form: 16*dim rows, in order, with a bias
    hw = rng.integers(-20, 21, size=(16 * dim, 3))
    head = R.head_from_file(hw, dim, zp5, zp_file=zp5, reversed_classes=False, bias=[5, -6, 7])
    assert head.form == "max4"
    qp = type("P", (), {"head": head})()
    ours = pipeline.head_predictions(qp, hist, zp5)[-1]
    assert ours.logits.tolist() == (np.array(paper_logits(hw, grids, zp5)) + [5, -6, 7]).tolist()
    with pytest.raises(R.ReferenceImportError, match="rows"):
        R.head_from_file(hw[:-1], dim, zp5, zp_file=zp5, reversed_classes=False)
    with pytest.raises(R.ReferenceImportError, match="not concat4"):
        R.head_from_file(hw, dim, zp5, zp_file=zp5, reversed_classes=False, form="demo")


@pytest.mark.parametrize("form", ["max4", "concat4"])
def test_end_to_end_import_golden_runtime(tmp_path, form):
    rows = 16 * TINY.dim(5) if form == "max4" else 64 * TINY.dim(5)
    head = {"zp_in": 133, "reversed": form == "concat4", "class_names": ["a", "b", "c"]}
    d, hw = write_reference(tmp_path / "r", TINY, seed=7, head_rows=rows, head=head,
                            mults=(1 << 28, 1 << 28, 1 << 27, 1 << 27, 1 << 27))
    out = tmp_path / "bundle"
    assert cli.main(["import-reference", str(d), str(d / "head.txt"), "-o", str(out),
                     "--head-form", "demo" if form == "concat4" else "paper"]) == 0
    b = load_bundle(out)
    assert b.params.head.form == form and b.class_names == ["a", "b", "c"]
    tw = TINY.time_window_us
    ev = E.concat(synthetic_events(TINY, 3000, 3, rate_hz=4e5), E.advance(3 * tw))
    run = pipeline.run(b.cfg, b.params, events=ev)
    assert len(run.predictions) >= 8
    zp5 = b.params.layers[4].zp_out
    bursts = [packing.beats_to_grid(bt, TINY.dim(5)).reshape(-1).astype(np.int64)
              for bt in run.output_beats()]
    ks = [k for _, k, _ in run.grids]
    for p, k in zip(run.predictions, ks):
        last = {kk: bu for kk, bu in zip(ks, bursts) if k - 4 < kk <= k}
        empty = np.full(16 * TINY.dim(5), zp5)
        if form == "concat4":
            want = authors_logits(hw, [last.get(kk, empty) for kk in range(k - 3, k + 1)], 133)
            want = want[::-1]
        else:
            want = paper_logits(hw, [g.reshape(4, 4, -1) for g in last.values()], 133)
        assert p.logits.tolist() == want
    # the runtime (golden backend) reads the same bundle and gives the same predictions
    rt = Runtime(b.cfg, b.params, GoldenBackend(b.cfg, b.params)).run(ev)
    assert [(p.period, p.logits) for p in rt] == [(p.period, p.logits.tolist())
                                                 for p in run.predictions]
    # and hardware files come out of it like any bundle's
    files, _ = bundle_to_hw(out, tmp_path / "hw")
    assert (tmp_path / "hw" / "conv5_w.mem").exists() and files


def test_zp_in_that_differs_is_folded_exactly(tmp_path):
    d, _ = write_reference(tmp_path / "r", TINY, seed=5)
    C = json.loads((d / "reference-constants.json").read_text())
    C["conv3"]["zp_in"] = 118                             # conv2 zp_out is 120
    (d / "reference-constants.json").write_text(json.dumps(C))
    imp = R.import_reference(d, d / "head.txt")
    assert any("conv3: zp_in 118" in n for n in imp.notes)
    lp = imp.params.layers[2]
    lines = (d / "conv3_param.mem").read_text().split()
    rng = np.random.default_rng(0)
    for o in (0, 5):
        v = int(lines[o], 16)
        codes = [(v >> (32 + 8 * k)) & 255 for k in range(11)]
        w = [c - (ZPW + 3) for c in codes]
        b = (v & 0xFFFFFFFF) - ((v & 0x80000000) << 1)
        for _ in range(5):
            q = rng.integers(120, 256, size=8)
            pos = [35, -35, 0]
            theirs = b + sum(w[f] * int(q[f] - 118) for f in range(8)) + sum(
                w[8 + j] * pos[j] for j in range(3))
            ours = int(lp.bias[o]) + sum(int(lp.weight[o, f]) * int(q[f] - 120) for f in range(8)) \
                + sum(int(lp.weight[o, 8 + j]) * pos[j] for j in range(3))
            assert ours == theirs


def test_cli_audit_counts_every_message(tmp_path, capsys):
    d, _ = write_reference(tmp_path / "r", TINY, seed=6)
    ev = E.concat(synthetic_events(TINY, 800, 2, rate_hz=4e5), E.advance(3 * TINY.time_window_us))
    E.write_events(tmp_path / "ev.evt", ev, TINY.sensor_w, TINY.sensor_h)
    js = tmp_path / "audit.json"
    assert cli.main(["import-reference", str(d), str(d / "head.txt"), "-o", str(tmp_path / "b"),
                     "--audit", str(tmp_path / "ev.evt"), "--audit-json", str(js)]) == 0
    au = json.loads(js.read_text())
    run = pipeline.run(TINY, load_bundle(tmp_path / "b").params, events=ev)
    assert [a["layer"] for a in au] == [f"conv{i}" for i in range(1, 6)]
    assert au[0]["messages"] == len(run.events) + int(run.slots.connected.sum())
    n2 = sum(bin(int(a)).count("1") for ch in run.pool1 for a in ch.adj[ch.exists])
    assert au[1]["messages"] == n2 > 0
    assert "audit conv5" in capsys.readouterr().out
