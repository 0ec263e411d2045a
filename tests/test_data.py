"""Dataset readers, splits, windows, augmentation and the graph cache (efgcn.model.data).

The reader tests build their files byte by byte from the formats' published layouts (Prophesee
DAT documentation, Orchard's N-Caltech101 page, jAER's AEDAT 1.0 / 2.0 and DVS128 extractor);
the expected values are worked out by hand in the comments, not taken from the readers."""
import dataclasses
import os

import numpy as np
import pytest

from efgcn import events as E
from efgcn.model import data as D
from efgcn.model import graphs as G

# ---- Prophesee .dat (N-Cars) --------------------------------------------------------------
DAT_HEADER = (b"% Data file containing Event2D events\n% Date 2017-06-01 10:00:00\n"
              b"% Version 2\n% Width 120\n% Height 100\n")
# event 1: t = 1234 = 0x4d2, x = 119 (0x77), y = 99, p = 1:
#   w = 0x77 | 99 << 14 (0x18c000) | 1 << 28 = 0x1018c077, little-endian 77 c0 18 10
# event 2: t = 100000 = 0x186a0, x = 0, y = 1, p = 0: w = 0x4000 -> 00 40 00 00
DAT_BODY = bytes.fromhex("d2040000" "77c01810" "a0860100" "00400000")
DAT_EXPECT = [(119, 99, 1234, 1), (0, 1, 100000, 0)]


def _xytp(ev):
    return [(int(e["x"]), int(e["y"]), int(e["t"]), int(e["p"])) for e in ev]


def test_prophesee_dat_published_layout(tmp_path):
    for ev_type in (0x00, 0x0C):                              # Event2d, EventCD
        f = tmp_path / f"obj_{ev_type}_td.dat"
        f.write_bytes(DAT_HEADER + bytes([ev_type, 8]) + DAT_BODY)
        ev = D.read_prophesee_dat(f)
        assert _xytp(ev) == DAT_EXPECT
        assert np.all(ev["kind"] == E.KIND_EVENT)
    legacy = tmp_path / "legacy.dat"                          # no header: no type/size bytes
    legacy.write_bytes(DAT_BODY)
    assert _xytp(D.read_prophesee_dat(legacy)) == DAT_EXPECT
    # the writer produces exactly that layout
    out = tmp_path / "w.dat"
    D.write_prophesee_dat(out, E.make_events([119, 0], [99, 1], [1234, 100000], [1, 0]))
    data = out.read_bytes()
    assert data.endswith(bytes([0, 8]) + DAT_BODY)
    head = data[:-len(DAT_BODY) - 2].split(b"\n")[:-1]
    assert all(line.startswith(b"% ") for line in head)
    assert b"% Width 120" in head and b"% Height 100" in head and b"% Version 2" in head


def test_prophesee_dat_errors_name_the_problem(tmp_path):
    f = tmp_path / "bad.dat"
    f.write_bytes(DAT_HEADER + bytes([0x0E, 8]) + DAT_BODY)
    with pytest.raises(E.EventFileError, match="external trigger"):
        D.read_prophesee_dat(f)
    f.write_bytes(DAT_HEADER + bytes([0, 16]) + DAT_BODY)
    with pytest.raises(E.EventFileError, match="event size 16"):
        D.read_prophesee_dat(f)
    f.write_bytes(DAT_HEADER + bytes([0, 8]) + DAT_BODY[:-3])
    with pytest.raises(E.EventFileError, match="not a whole number"):
        D.read_prophesee_dat(f)
    f.write_bytes(DAT_HEADER + bytes([0, 8]) + bytes.fromhex("00000000" "00000020"))  # p = 2
    with pytest.raises(E.EventFileError, match="polarity field 2"):
        D.read_prophesee_dat(f)
    f.write_bytes(b"% Version 2")                             # header cut inside a line
    with pytest.raises(E.EventFileError, match="no newline"):
        D.read_prophesee_dat(f)
    f.write_bytes(DAT_HEADER)
    with pytest.raises(E.EventFileError, match="type / size"):
        D.read_prophesee_dat(f)


# ---- N-Caltech101 .bin --------------------------------------------------------------------
# x = 200 (c8), y = 150 (96), p = 1, t = 0x123456: byte 2 = 0x80 | 0x12 = 0x92, then 34 56
# x = 0, y = 5, p = 0, t = 0x7fffff (the largest): 00 05 7f ff ff
BIN_BODY = bytes.fromhex("c896923456" "00057fffff")
BIN_EXPECT = [(200, 150, 0x123456, 1), (0, 5, 0x7FFFFF, 0)]


def test_ncaltech_bin_published_layout(tmp_path):
    f = tmp_path / "image_0001.bin"
    f.write_bytes(BIN_BODY)
    assert _xytp(D.read_ncaltech_bin(f)) == BIN_EXPECT
    D.write_ncaltech_bin(tmp_path / "w.bin", E.make_events([200, 0], [150, 5],
                                                           [0x123456, 0x7FFFFF], [1, 0]))
    assert (tmp_path / "w.bin").read_bytes() == BIN_BODY
    f.write_bytes(BIN_BODY[:7])
    with pytest.raises(E.EventFileError, match="5-byte"):
        D.read_ncaltech_bin(f)
    with pytest.raises(ValueError):
        D.write_ncaltech_bin(f, E.make_events([1], [1], [1 << 23], [0]))


# ---- AEDAT 1.0 / 2.0 (CIFAR10-DVS, MNIST-DVS) ---------------------------------------------
AEDAT_HEADER = (b"#!AER-DAT2.0\r\n# This is a raw AE data file - do not edit\r\n"
                b"# Data format is int32 address, int32 timestamp (8 bytes total), repeated "
                b"for each event\r\n# Timestamps tick is 1 us\r\n")
# event 1: x_raw = 5, y_raw = 100, raw polarity bit 0 (= ON in jAER's DVS128 extractor):
#   address = 100 << 8 | 5 << 1 = 0x640a; t = 100000 = 0x186a0 (big-endian)
# event 2: an external (sync) event, address bit 15: skipped
# event 3: x_raw = 127, y_raw = 0, raw polarity 1 (OFF): address 0xff; t = 100007 = 0x186a7
AEDAT2_BODY = bytes.fromhex("0000640a000186a0" "00008000000186a5" "000000ff000186a7")
AEDAT1_BODY = bytes.fromhex("640a000186a0" "8000000186a5" "00ff000186a7")
# authors' remap x = 127 - y_raw, y = 127 - x_raw: (27, 122) ON and (127, 0) OFF
AEDAT_AUTHORS = [(27, 122, 100000, 1), (127, 0, 100007, 0)]
# jAER: x = 127 - x_raw, y = y_raw
AEDAT_JAER = [(122, 100, 100000, 1), (0, 0, 100007, 0)]


def test_aedat_published_layout(tmp_path):
    f = tmp_path / "cifar10_airplane_0.aedat"
    f.write_bytes(AEDAT_HEADER + AEDAT2_BODY)
    stats = {}
    assert _xytp(D.read_aedat(f, stats=stats)) == AEDAT_AUTHORS
    assert stats == {"version": "2.0", "events": 2, "skipped_special": 1}
    assert _xytp(D.read_aedat(f, remap="jaer")) == AEDAT_JAER
    assert _xytp(D.read_aedat(f, remap="raw")) == [(5, 100, 100000, 1), (127, 0, 100007, 0)]
    f1 = tmp_path / "v1.aedat"
    f1.write_bytes(b"#!AER-DAT1.0\r\n# old\r\n" + AEDAT1_BODY)
    assert _xytp(D.read_aedat(f1)) == AEDAT_AUTHORS
    # the writer produces that layout (the external event is not an event record)
    ev = E.make_events([27, 127], [122, 0], [100000, 100007], [1, 0])
    D.write_aedat(tmp_path / "w.aedat", ev)
    data = (tmp_path / "w.aedat").read_bytes()
    assert data.startswith(b"#!AER-DAT2.0\r\n")
    assert data.endswith(AEDAT2_BODY[:8] + AEDAT2_BODY[16:])
    D.write_aedat(tmp_path / "w1.aedat", ev, version="1.0")
    assert (tmp_path / "w1.aedat").read_bytes().endswith(AEDAT1_BODY[:6] + AEDAT1_BODY[12:])


def test_aedat_errors(tmp_path):
    f = tmp_path / "x.aedat"
    f.write_bytes(b"#!AER-DAT3.1\r\n#Format: RAW\r\n#!END-HEADER\r\n" + bytes(28))
    with pytest.raises(E.EventFileError, match="version 3.1"):
        D.read_aedat(f)
    f.write_bytes(AEDAT_HEADER + AEDAT2_BODY[:-4])
    with pytest.raises(E.EventFileError, match="8-byte"):
        D.read_aedat(f)
    with pytest.raises(ValueError):
        D.read_aedat(f, remap="mirror")


@pytest.mark.parametrize("ext", [".dat", ".bin", ".aedat", ".evt"])
def test_random_round_trip_every_format(tmp_path, ext):
    rng = np.random.default_rng(7)
    n = 500
    w, h = {".dat": (120, 100), ".bin": (240, 180), ".aedat": (128, 128), ".evt": (128, 128)}[ext]
    ev = E.make_events(rng.integers(0, w, n), rng.integers(0, h, n),
                       np.sort(rng.integers(0, 1 << 22, n)), rng.integers(0, 2, n))
    f = tmp_path / f"s{ext}"
    {".dat": lambda: D.write_prophesee_dat(f, ev, w, h), ".bin": lambda: D.write_ncaltech_bin(f, ev),
     ".aedat": lambda: D.write_aedat(f, ev),
     ".evt": lambda: E.write_evt(f, ev, w, h)}[ext]()
    back = D.READERS[ext](f)
    assert _xytp(back) == _xytp(ev)


# ---- dataset specifications (paper Table 4) -----------------------------------------------
@pytest.mark.parametrize("name,w,h,beta,window_ms,flip", [
    ("ncars", 120, 100, 128, 100, True), ("ncaltech101", 240, 180, 256, 50, True),
    ("cifar10dvs", 128, 128, 128, 100, True), ("mnistdvs", 128, 128, 128, 100, False)])
def test_dataset_specs_follow_table_4(name, w, h, beta, window_ms, flip):
    spec = D.DATASETS[name]
    assert (spec.sensor_w, spec.sensor_h, spec.beta, spec.window_us, spec.flip) == \
        (w, h, beta, window_ms * 1000, flip)
    cfg = D.dataset_config(spec, "b", 6)
    assert (cfg.sensor_w, cfg.sensor_h, cfg.beta, cfg.time_window_us) == (w, h, beta, window_ms * 1000)
    assert cfg.dims == (16, 32, 32, 64, 64) and cfg.bits == (6,) * 5


# ---- folder layouts, splits and windows ---------------------------------------------------
def _ev(n, w, h, seed, t0=0):
    rng = np.random.default_rng(seed)
    return E.make_events(rng.integers(0, w, n), rng.integers(0, h, n),
                         t0 + np.sort(rng.integers(0, 150_000, n)), rng.integers(0, 2, n))


def test_splits_of_the_published_folder_layouts(tmp_path):
    # N-Cars: n-cars_train / n-cars_test with cars / background
    root = tmp_path / "ncars"
    for split, n in (("n-cars_train", 3), ("n-cars_test", 2)):
        for c in ("background", "cars"):
            (root / split / c).mkdir(parents=True)
            for i in range(n):
                D.write_prophesee_dat(root / split / c / f"obj_{i:06d}_td.dat", _ev(50, 120, 100, i))
    spec = D.DATASETS["ncars"]
    files, labels, classes = D.list_samples(spec, root, "train")
    assert classes == ["background", "cars"] and len(files) == 6
    assert sorted(labels.tolist()) == [0, 0, 0, 1, 1, 1]
    assert all(("cars" in f.parts) == bool(c) for f, c in zip(files, labels))
    assert len(D.list_samples(spec, root, "test")[0]) == 4
    # N-Caltech101: class folders, BACKGROUND_Google excluded, every 5th file of a class test
    root = tmp_path / "Caltech101"
    for c in ("accordion", "airplanes", "BACKGROUND_Google"):
        (root / c).mkdir(parents=True)
        for i in range(10):
            D.write_ncaltech_bin(root / c / f"image_{i + 1:04d}.bin", _ev(20, 240, 180, i))
    spec = D.DATASETS["ncaltech101"]
    tr, te = D.list_samples(spec, root, "train"), D.list_samples(spec, root, "test")
    assert tr[2] == ["accordion", "airplanes"] and len(tr[0]) == 16 and len(te[0]) == 4
    assert {f.name for f in te[0]} == {"image_0005.bin", "image_0010.bin"}
    assert not set(tr[0]) & set(te[0])
    # MNIST-DVS: the class from the file name (grabbed_data<k>/scale<s>/mnist_<d>_...)
    root = tmp_path / "mnist"
    for d in (0, 7):
        (root / f"grabbed_data{d}" / "scale4").mkdir(parents=True)
        for i in range(10):
            D.write_aedat(root / f"grabbed_data{d}" / "scale4" / f"mnist_{d}_scale04_{i + 1:04d}.aedat",
                          _ev(20, 128, 128, i))
    files, labels, classes = D.list_samples(D.DATASETS["mnistdvs"], root, "test")
    assert classes == [str(i) for i in range(10)] and sorted(labels.tolist()) == [0, 7]
    with pytest.raises(D.DatasetError, match="does not exist"):
        D.list_samples(spec, tmp_path / "nowhere", "train")
    with pytest.raises(D.DatasetError, match="no .bin files"):
        D.list_samples(spec, tmp_path / "ncars", "train")


def test_window_rebases_sorts_and_drops_outside_the_sensor():
    ev = E.make_events([1, 2, 130, 3, 4], [1, 2, 2, 3, 4], [5000, 2000, 2500, 102_000, 101_999],
                       [0, 1, 1, 0, 1])
    win, dropped = D.window(ev, 128, 128, 100_000)
    assert dropped == 1                                          # x = 130 is off a 128 sensor
    # t0 = 2000 (the first event in time); kept t < 102000, rebased
    assert _xytp(win) == [(2, 2, 0, 1), (1, 1, 3000, 0), (4, 4, 99_999, 1)]
    win0, _ = D.window(ev, 128, 128, 100_000, start="zero")
    assert _xytp(win0) == [(2, 2, 2000, 1), (1, 1, 5000, 0)]


def test_load_split_reads_and_windows(tmp_path):
    root = tmp_path / "cifar"
    for c in ("airplane", "truck"):
        (root / c).mkdir(parents=True)
        for i in range(10):
            D.write_aedat(root / c / f"cifar10_{c}_{i}.aedat", _ev(300, 128, 128, i, t0=7_000_000))
    spec = D.DATASETS["cifar10dvs"]
    s = D.load_split(spec, root, "test")
    assert len(s) == 2 and s.classes[9] == "truck" and sorted(s.labels.tolist()) == [0, 9]
    for ev in s.samples:
        assert ev["t"].min() == 0 and ev["t"].max() < spec.window_us
    s = D.load_split(spec, root, "train", limit=5)
    assert len(s) == 5


# ---- augmentation -------------------------------------------------------------------------
def test_flip_along_x_only_and_timestamps_unchanged():
    ev = _ev(400, 128, 128, 1)
    flipped = kept = 0
    for seed in range(12):
        out = D.augment(ev, 128, 128, np.random.default_rng(seed), flip=True, rotate_deg=0)
        assert np.array_equal(out["t"], ev["t"]) and np.array_equal(out["p"], ev["p"])
        assert np.array_equal(out["y"], ev["y"])
        if np.array_equal(out["x"], 127 - ev["x"]):
            flipped += 1
        else:
            assert np.array_equal(out["x"], ev["x"])
            kept += 1
        out = D.augment(ev, 128, 128, np.random.default_rng(seed), flip=False, rotate_deg=0)
        assert np.array_equal(out, ev)
    assert flipped and kept


def test_rotation_about_the_centroid():
    rng = np.random.default_rng(3)
    n = 2000                                    # a cloud well inside the sensor
    ev = E.make_events(rng.integers(40, 90, n), rng.integers(30, 80, n),
                       np.sort(rng.integers(0, 100_000, n)), rng.integers(0, 2, n))
    angles = []
    for seed in range(6):
        out = D.augment(ev, 128, 128, np.random.default_rng(seed), flip=False, rotate_deg=30)
        assert len(out) == n and np.array_equal(out["t"], ev["t"])
        assert np.array_equal(out["p"], ev["p"])
        x0, y0 = ev["x"].astype(float), ev["y"].astype(float)
        x1, y1 = out["x"].astype(float), out["y"].astype(float)
        cx, cy = x0.mean(), y0.mean()
        assert abs(x1.mean() - cx) < 0.5 and abs(y1.mean() - cy) < 0.5   # the centroid stays
        r0, r1 = np.hypot(x0 - cx, y0 - cy), np.hypot(x1 - cx, y1 - cy)
        assert np.abs(r1 - r0).max() <= 0.75                            # rounding only
        a = np.angle((x1 - cx + 1j * (y1 - cy)) / (x0 - cx + 1j * (y0 - cy) + 1e-9))
        far = r0 > 10
        ang = np.rad2deg(np.median(a[far]))
        assert abs(ang) <= 30.5 and np.std(np.rad2deg(a[far])) < 3      # one rigid rotation
        angles.append(ang)
    assert np.std(angles) > 3                                            # random angles
    # events rotated off the sensor are dropped, the rest kept
    edge = E.make_events([0, 127, 64], [0, 127, 64], [0, 1, 2], [0, 1, 1])
    out = D.augment(edge, 128, 128, np.random.default_rng(0), flip=False, rotate_deg=45)
    assert len(out) <= 3 and np.all(out["x"] < 128) and np.all(out["y"] < 128)


# ---- the graph cache ----------------------------------------------------------------------
def test_graph_cache_never_serves_a_stale_graph(tmp_path, monkeypatch):
    root = tmp_path / "mnist"
    (root / "3").mkdir(parents=True)
    for i in range(10):
        D.write_aedat(root / "3" / f"mnist_3_scale04_{i:04d}.aedat", _ev(400, 128, 128, i))
    spec = D.DATASETS["mnistdvs"]
    split = D.load_split(spec, root, "train")
    cache = D.GraphCache(tmp_path / "cache")
    cfg = D.dataset_config(spec, "s")
    built = []
    real = G.build_graphs

    def counting(*a, **k):
        built.append(a[0])
        return real(*a, **k)
    monkeypatch.setattr(G, "build_graphs", counting)
    g1 = D.split_graphs(cfg, split, cache)
    g2 = D.split_graphs(cfg, split, cache)
    assert len(built) == 1                                     # the second came from the cache
    for k in g1.arrays:
        assert np.array_equal(g1.arrays[k], g2.arrays[k])
    # every graph parameter changes the key: each change builds anew, and the graph differs
    split50 = D.load_split(dataclasses.replace(spec, window_us=50_000), root, "train")
    variants = [(cfg.replace(beta=64), split), (cfg.replace(time_window_us=50_000), split50),
                (cfg.replace(sensor_w=256, sensor_h=256), split), (cfg.replace(tick_bits=14), split)]
    for c, sp in variants:
        g = D.split_graphs(c, sp, cache)
        assert built[-1] is c
        fresh = real(c, sp.samples, sp.labels, keep_events=False)
        for k in fresh.arrays:
            assert np.array_equal(g.arrays[k], fresh.arrays[k])
    assert len(built) == 1 + len(variants)
    assert not np.array_equal(D.split_graphs(cfg.replace(beta=64), split, cache).pos1, g1.pos1)
    assert len(built) == 1 + len(variants)                     # (that one was cached)
    key3 = D.cache_key(cfg, split)                              # the radius is in the key too
    monkeypatch.setattr(G, "RADIUS", 4)
    key4 = D.cache_key(cfg, split)
    assert key3["radius"] == 3 and key4["radius"] == 4 and cache.path(key3) != cache.path(key4)
    monkeypatch.undo()
    monkeypatch.setattr(G, "build_graphs", counting)
    # a changed file changes the data fingerprint
    f = split.files[0]
    D.write_aedat(f, _ev(401, 128, 128, 99))
    os.utime(f, ns=(1, 1))
    split2 = D.load_split(spec, root, "train")
    D.split_graphs(cfg, split2, cache)
    assert len(built) == 2 + len(variants)
    # a cache file whose stored key differs (e.g. a digest collision) is not served
    (_, _, key), = D.chunk_keys(cfg, split)                     # 10 files: one chunk
    path = cache.path(key)
    with np.load(path) as d:
        arrays = dict(d)
    arrays["cache_key"] = np.array('{"beta": 1}')
    np.savez(path, **arrays)
    D.split_graphs(cfg, split, cache)
    assert len(built) == 3 + len(variants)
