"""The event-file registry (efgcn.events.registry) and the one file writer (efgcn.fileio).

Readers are checked on files written by independent implementations: h5py and numpy
themselves, iniVation's dv-processing (AEDAT4), expelliarmus (EVT2), and EVT2 / EVT3 words
built by hand from Prophesee's published layouts (expected values worked out in the
comments). Writers are checked by round trips through `efgcn events convert`."""
import os
import stat
import sys

import numpy as np
import pytest

from efgcn import events as E
from efgcn.cli import main as cli_main
from efgcn.fileio import atomic_write


def err_of(fn, *a, **kw) -> E.EventFileError:
    with pytest.raises(E.EventFileError) as info:
        fn(*a, **kw)
    return info.value


def one_line(e: Exception, *parts: str) -> str:
    msg = str(e)
    assert "\n" not in msg, msg
    for p in parts:
        assert p in msg, msg
    return msg


def random_events(n=500, w=128, h=96, t0=1_000, seed=3):
    rng = np.random.default_rng(seed)
    return E.make_events(rng.integers(0, w, n), rng.integers(0, h, n),
                         t0 + np.cumsum(rng.integers(0, 40, n)), rng.integers(0, 2, n))


# ---- numpy and tonic-style arrays ------------------------------------------------------------

TONIC = np.dtype([("x", "<i2"), ("y", "<i2"), ("t", "<i8"), ("p", "?")])   # no kind field


def tonic_array(ev):
    a = np.zeros(len(ev), TONIC)
    a["x"], a["y"], a["t"], a["p"] = ev["x"], ev["y"], ev["t"], ev["p"] == 1
    return a


def test_as_events_tonic_arrays_and_dicts():
    ev = random_events(50)
    assert np.array_equal(E.as_events(tonic_array(ev)), ev)             # no kind: all EVENTs
    cols = {"t": ev["t"].astype(np.int64), "x": ev["x"], "y": ev["y"], "p": ev["p"]}
    assert np.array_equal(E.as_events(cols), ev)
    e = err_of(E.as_events, {"x": [1], "y": [1], "t": [0.5], "p": [1]}, "a.npz")
    one_line(e, "a.npz", "field t")
    assert e.field == "t"
    e = err_of(E.as_events, np.zeros(3, [("x", "u2"), ("y", "u2")]))
    one_line(e, "lacks field(s) t, p")


def test_npy_npz_written_by_numpy(tmp_path):
    ev = random_events()
    np.save(tmp_path / "tonic.npy", tonic_array(ev))
    got, wh = E.read_events(tmp_path / "tonic.npy", (128, 96))
    assert np.array_equal(got, ev) and wh == (128, 96)
    np.savez(tmp_path / "cols.npz", x=ev["x"].astype(np.int32), y=ev["y"], t=ev["t"],
             p=ev["p"], sensor_size=np.array([128, 96, 2]))              # tonic's sensor_size
    got, wh = E.read_events(tmp_path / "cols.npz")
    assert np.array_equal(got, ev) and wh == (128, 96)
    np.savez(tmp_path / "one.npz", events=tonic_array(ev))
    assert np.array_equal(E.read_events(tmp_path / "one.npz", "128x96")[0], ev)
    # validation runs on what numpy files hold: one line, the file, the record, the field
    bad = tonic_array(ev)
    bad["x"][7] = 200
    np.save(tmp_path / "bad.npy", bad)
    e = err_of(E.read_events, tmp_path / "bad.npy", (128, 96))
    one_line(e, "bad.npy: record 7: field x = 200 outside the sensor width 128")
    bad = tonic_array(ev)
    bad["t"][9] = 0
    np.save(tmp_path / "back.npy", bad)
    one_line(err_of(E.read_events, tmp_path / "back.npy", (128, 96)), "record 9", "backwards")


def test_npy_without_fields(tmp_path):
    np.save(tmp_path / "plain.npy", np.zeros((4, 4)))
    e = err_of(E.read_events, tmp_path / "plain.npy", (8, 8))
    one_line(e, "plain.npy", "lacks field(s) x, y, t, p")
    np.savez(tmp_path / "none.npz", a=np.zeros(3))
    one_line(err_of(E.read_events, tmp_path / "none.npz", (8, 8)), "none.npz", "members: a")


# ---- HDF5 (files written with h5py) ----------------------------------------------------------

def test_hdf5_layouts_written_by_h5py(tmp_path):
    h5py = pytest.importorskip("h5py")
    ev = random_events()
    with h5py.File(tmp_path / "group.h5", "w") as f:                    # DSEC-like
        g = f.create_group("events")
        for k in "xytp":
            g[k] = ev[k] if k != "t" else ev["t"] - 1000
        f["t_offset"] = np.int64(1000)
        g.attrs["width"], g.attrs["height"] = 128, 96
    got, wh = E.read_events(tmp_path / "group.h5")
    assert np.array_equal(got, ev) and wh == (128, 96)
    with h5py.File(tmp_path / "compound.hdf5", "w") as f:
        f["events"] = tonic_array(ev)
    assert np.array_equal(E.read_events(tmp_path / "compound.hdf5", (128, 96))[0], ev)
    with h5py.File(tmp_path / "root.h5", "w") as f:
        for k in "xytp":
            f[k] = ev[k]
        f.attrs["sensor_size"] = (128, 96, 2)
    assert E.read_events(tmp_path / "root.h5")[1] == (128, 96)
    # a given sensor must equal the file's
    one_line(err_of(E.read_events, tmp_path / "group.h5", (64, 64)), "group.h5",
             "sensor 128x96 differs from the expected 64x64")


def test_hdf5_without_xytp(tmp_path):
    h5py = pytest.importorskip("h5py")
    with h5py.File(tmp_path / "a.h5", "w") as f:
        f["frames"] = np.zeros((2, 4, 4))
    one_line(err_of(E.read_events, tmp_path / "a.h5", (8, 8)), "a.h5", "no events", "frames")
    with h5py.File(tmp_path / "b.h5", "w") as f:
        g = f.create_group("events")
        g["x"], g["y"], g["t"] = [1], [1], [1]
    e = err_of(E.read_events, tmp_path / "b.h5", (8, 8))
    one_line(e, "b.h5", "group 'events' lacks dataset(s) p")
    assert e.field == "p"


# ---- AEDAT4 (written by iniVation's dv-processing) -------------------------------------------

def test_aedat4_written_by_dv_processing(tmp_path):
    pytest.importorskip("faery")
    dv = pytest.importorskip("dv_processing")
    ev = random_events(300, 346, 260, t0=1_700_000_000_000_000)
    store = dv.EventStore()
    for r in ev:
        store.push_back(int(r["t"]), int(r["x"]), int(r["y"]), bool(r["p"]))
    writer = dv.io.MonoCameraWriter(str(tmp_path / "dv.aedat4"),
                                    dv.io.MonoCameraWriter.EventOnlyConfig("test", (346, 260)))
    writer.writeEvents(store)
    del writer                                                          # closes the file
    assert E.detect_format(tmp_path / "dv.aedat4") == "aedat4"
    got, wh = E.read_events(tmp_path / "dv.aedat4")
    assert wh == (346, 260) and np.array_equal(got, ev)


# ---- Prophesee EVT2 / EVT3 -------------------------------------------------------------------

EVT3_HEADER = b"% evt 3.0\n% format EVT3;height=128;width=128\n% geometry 128x128\n% end\n"
# TIME_HIGH 1 (t = 1 << 12 = 4096), TIME_LOW 5 (t = 4101), ADDR_Y 10,
# ADDR_X p=1 x=3 -> (3, 10, 4101, 1); VECT_BASE_X p=0 x=100; VECT_12 mask 0b101 -> x 100, 102
# (base += 12 -> 112); VECT_8 mask 0x80 -> x 119; TIME_LOW 6 (t = 4102); ADDR_X p=0 x=7
EVT3_WORDS = [0x8001, 0x6005, 0x000A, 0x2803, 0x3064, 0x4005, 0x5080, 0x6006, 0x2007]
EVT3_EXPECT = [(3, 10, 4101, 1), (100, 10, 4101, 0), (102, 10, 4101, 0), (119, 10, 4101, 0),
               (7, 10, 4102, 0)]
EVT2_HEADER = b"% evt 2.0\n% format EVT2;width=64;height=32\n% geometry 64x32\n"
# TIME_HIGH 100 (t = 100 << 6 = 6400); CD_ON t_low 5, x 3, y 4 -> (3, 4, 6405, 1);
# EXT_TRIGGER (skipped, counted); CD_OFF t_low 9, x 63, y 31 -> (63, 31, 6409, 0)
EVT2_WORDS = [0x80000064, (0x1 << 28) | (5 << 22) | (3 << 11) | 4, 0xA0000000,
              (0x0 << 28) | (9 << 22) | (63 << 11) | 31]
EVT2_EXPECT = [(3, 4, 6405, 1), (63, 31, 6409, 0)]


def xytp(ev):
    return [(int(e["x"]), int(e["y"]), int(e["t"]), int(e["p"])) for e in ev]


def test_evt3_and_evt2_published_layouts(tmp_path):
    pytest.importorskip("faery")
    f3 = tmp_path / "rec3.raw"
    f3.write_bytes(EVT3_HEADER + np.array(EVT3_WORDS, "<u2").tobytes())
    assert E.detect_format(f3) == "evt3"
    got, wh = E.read_events(f3)
    assert xytp(got) == EVT3_EXPECT and wh == (128, 128)
    f2 = tmp_path / "rec2.raw"
    f2.write_bytes(EVT2_HEADER + np.array(EVT2_WORDS, "<u4").tobytes())
    r = E.read_file(f2)
    assert r.fmt == "evt2" and xytp(r.events) == EVT2_EXPECT and r.sensor == (64, 32)
    assert r.notes == {"external triggers skipped": 1}


def test_evt2_written_by_expelliarmus(tmp_path):
    pytest.importorskip("faery")
    expelliarmus = pytest.importorskip("expelliarmus")
    ev = random_events(2000, 640, 480, t0=5_000_000)
    a = np.zeros(len(ev), [("t", "<i8"), ("x", "<i2"), ("y", "<i2"), ("p", "u1")])
    for k in "txyp":
        a[k] = ev[k]
    expelliarmus.Wizard(encoding="evt2").save(tmp_path / "ex.raw", a)
    assert E.detect_format(tmp_path / "ex.raw") == "evt2"             # its '% evt 2.0' line
    # its header has no geometry: the caller gives the sensor
    one_line(err_of(E.read_events, tmp_path / "ex.raw"), "ex.raw", "no '% geometry' line")
    got, wh = E.read_events(tmp_path / "ex.raw", (640, 480))
    assert np.array_equal(got, ev) and wh == (640, 480)
    # without any header, EVT2 and EVT3 cannot be told apart: fmt says which
    body = (tmp_path / "ex.raw").read_bytes()
    (tmp_path / "bare.raw").write_bytes(body[prophesee_body(body):])
    one_line(err_of(E.read_events, tmp_path / "bare.raw", (640, 480)), "bare.raw", "fmt='evt2'")
    got, _ = E.read_events(tmp_path / "bare.raw", (640, 480), fmt="evt2")
    assert np.array_equal(got, ev)


def prophesee_body(data: bytes) -> int:
    """Offset of the first byte after the '%' header lines."""
    pos = 0
    while data[pos:pos + 1] == b"%":
        pos = data.index(b"\n", pos) + 1
    return pos


def test_malformed_evt(tmp_path):
    pytest.importorskip("faery")
    f = tmp_path / "cut.raw"
    f.write_bytes(EVT3_HEADER + np.array(EVT3_WORDS, "<u2").tobytes()[:-1])
    e = err_of(E.read_events, f)
    one_line(e, "cut.raw", "field word", "truncated")
    words = list(EVT2_WORDS)
    words[3] = (0x5 << 28) | 12                                         # type 0x5: not EVT2
    f = tmp_path / "unknown.raw"
    f.write_bytes(EVT2_HEADER + np.array(words, "<u4").tobytes())
    e = err_of(E.read_events, f)
    one_line(e, "unknown.raw: word 3", "field type = 0x5 is not an EVT2 event type")
    assert e.field == "type"
    f = tmp_path / "v21.raw"
    f.write_bytes(b"% format EVT21;width=4;height=4\n" + bytes(8))
    one_line(err_of(E.read_events, f), "v21.raw", "EVT21")


def test_missing_optional_library(tmp_path, monkeypatch):
    f3 = tmp_path / "rec3.raw"
    f3.write_bytes(EVT3_HEADER + np.array(EVT3_WORDS, "<u2").tobytes())
    (tmp_path / "rec.aedat4").write_bytes(b"#!AER-DAT4.0\r\n")
    for mod in ("faery", "faery.extension", "h5py"):
        monkeypatch.setitem(sys.modules, mod, None)                   # import now fails
    e = err_of(E.read_events, tmp_path / "rec.aedat4")
    assert str(e) == (f"{tmp_path / 'rec.aedat4'}: reading AEDAT4 needs the 'formats' extra: "
                      f"pip install 'efgcn[formats]'")
    assert xytp(E.read_events(f3)[0]) == EVT3_EXPECT                 # our decoder: numpy only
    one_line(err_of(E.write_events, tmp_path / "o.raw", random_events(5), 128, 96),
             "o.raw: writing EVT3 (Prophesee .raw) needs the 'formats' extra")
    one_line(err_of(E.write_events, tmp_path / "o.h5", random_events(5), 128, 96),
             "o.h5: writing HDF5 needs the 'formats' extra")
    assert not (tmp_path / "o.h5").exists()


# ---- t x y p text with float seconds ---------------------------------------------------------

def test_txt_seconds(tmp_path):
    f = tmp_path / "events.txt"                                         # RPG / ESIM layout
    f.write_text("# t x y p\n0.000001 1 2 1\n0.5 3 4 0\n\n1700000000.123456 7 0 1\n")
    assert E.detect_format(f) == "txt-seconds"
    got, _ = E.read_events(f, (8, 8))
    assert xytp(got) == [(1, 2, 1, 1), (3, 4, 500_000, 0), (7, 0, 1_700_000_000_123_456, 1)]
    # the same numbers as integers are the native x y t p text unless fmt says otherwise
    f.write_text("1 2 3 1\n")
    assert E.detect_format(f) == "txt"
    assert xytp(E.read_events(f, (8, 8), fmt="txt-seconds")[0]) == [(2, 3, 1_000_000, 1)]
    f.write_text("0.1 1 2 1\n0.2 1 2\n")
    e = err_of(E.read_events, f, (8, 8), fmt="txt-seconds")
    one_line(e, "events.txt:2: expected 4 fields")
    f.write_text("0.1 1 2 1\n0.2 1.5 2 1\n")
    e = err_of(E.read_events, f, (8, 8), fmt="txt-seconds")
    one_line(e, "events.txt:2: field x = 1.5")
    assert e.field == "x" and e.line == 2
    f.write_text("0.1 1 2 1\n0.2 9 2 1\n")
    one_line(err_of(E.read_events, f, (8, 8)), "events.txt: record 1: field x = 9 outside")


# ---- every writable format through `efgcn events convert` ------------------------------------

ALL_KINDS = ("evt", "txt", "npy", "npz", "hdf5")        # formats that hold ADVANCE / RESET
OUT_NAME = {"evt": "o.evt", "txt": "o.txt", "txt-seconds": "o.seconds.txt", "dat": "o.dat",
            "ncaltech-bin": "o.bin", "aedat": "o.aedat", "aedat4": "o.aedat4",
            "evt2": "o.evt2.raw", "evt3": "o.evt3.raw", "npy": "o.npy", "npz": "o.npz",
            "hdf5": "o.h5"}


@pytest.mark.parametrize("fmt", sorted(E.FORMATS))
def test_convert_round_trip(tmp_path, fmt, capsys):
    spec = E.FORMATS[fmt]
    if spec.library:                    # installed from requirements.txt; skipped without it
        pytest.importorskip(spec.library)
    w, h = (128, 128) if fmt == "aedat" else (240, 180)
    ev = random_events(400, min(w, 128), min(h, 128), t0=0 if fmt == "ncaltech-bin" else 10_000)
    if fmt in ALL_KINDS:
        ev = E.concat(ev, E.advance(int(ev["t"][-1]) + 5), E.reset(), random_events(20))
    src = tmp_path / "in.evt"
    E.write_evt(src, ev, w, h)
    out, back = tmp_path / "sub" / OUT_NAME[fmt], tmp_path / "back.evt"
    assert cli_main(["events", "convert", str(src), str(out)]) == 0
    assert E.write_format(out) == fmt and E.detect_format(out) == fmt
    recorded = spec.sensor.startswith(("header", "event", "128", "member", "attr"))
    sensor = [] if recorded else ["--sensor", f"{w}x{h}"]
    assert cli_main(["events", "convert", str(out), str(back), *sensor]) == 0, \
        capsys.readouterr().err
    got, wh = E.read_evt(back)
    assert wh == (w, h) and np.array_equal(got, ev)


def test_formats_without_controls_refuse_them(tmp_path):
    ev = E.concat(random_events(5), E.advance(10_000))
    e = err_of(E.write_events, tmp_path / "o.dat", ev, 128, 96)
    one_line(e, "o.dat: record 5: field kind", "only EVENT records")
    assert not (tmp_path / "o.dat").exists()


def test_evt_time_wraps_and_backwards_timestamps(tmp_path):
    pytest.importorskip("faery")
    # long silences cross the 24-bit EVT3 / 34-bit EVT2 time counters several times
    t = [1_700_000_000_000_000, 1_700_000_000_000_001, 1_700_000_040_000_000,
         1_700_003_600_000_000, 1_700_003_600_004_095, 1_700_003_600_004_096]
    ev = E.make_events([1, 2, 3, 4, 5, 6], [0, 1, 2, 3, 4, 5], t, [0, 1, 0, 1, 0, 1])
    for name in ("o.evt3.raw", "o.evt2.raw"):
        E.write_events(tmp_path / name, ev, 8, 8)                        # faery's encoder
        assert np.array_equal(E.read_events(tmp_path / name)[0], ev), name
    # a timestamp that goes back is kept as recorded, so validation names it
    words = [0x80000064, (1 << 28) | (9 << 22) | (3 << 11) | 4, (1 << 28) | (5 << 22) | 4]
    f = tmp_path / "back.raw"
    f.write_bytes(EVT2_HEADER + np.array(words, "<u4").tobytes())
    one_line(err_of(E.read_events, f), "back.raw: record 1: field t: timestamp 6405 goes "
                                       "backwards (previous 6409 at record 0)")
    # pixel words before the first TIME_HIGH have no time base: skipped and counted
    words = [(1 << 28) | (9 << 22) | 4] + EVT2_WORDS
    f.write_bytes(EVT2_HEADER + np.array(words, "<u4").tobytes())
    r = E.read_file(f)
    assert xytp(r.events) == EVT2_EXPECT
    assert r.notes == {"external triggers skipped": 1,
                       "pixel events before a time base or address skipped": 1}


def test_evt3_vector_words_from_faery(tmp_path):
    pytest.importorskip("faery")
    from efgcn.events import prophesee_raw
    n = 64                               # rows of neighbours at one time: faery writes vectors
    ev = E.make_events(np.arange(n) % 32, np.repeat([3, 4], 32),
                       np.repeat([100, 100, 200, 200], 16), (np.arange(n) // 8) % 2)
    f = tmp_path / "v.evt3.raw"
    E.write_events(f, ev, 64, 8)
    words = np.fromfile(f, "<u2", offset=prophesee_raw.read_header(f)[0])
    assert np.any((words >> 12) == 0x5)                               # VECT_8 words present
    assert np.array_equal(E.read_events(f)[0], ev)


def test_writers_refuse_times_their_format_cannot_give_back(tmp_path):
    pytest.importorskip("faery")
    ev = E.make_events([1, 2], [1, 2], [5, (1 << 63) + 5], [0, 1])
    one_line(err_of(E.write_events, tmp_path / "o.aedat4", ev, 8, 8),
             "o.aedat4: record 1: field t", "t < 2^63")                 # int64 in the file
    # a silence is stored as time words: a span of 2^40 us would be a file of gigabytes
    ev = E.make_events([1, 2], [1, 2], [5, (1 << 40) + 5], [0, 1])
    one_line(err_of(E.write_events, tmp_path / "o.raw", ev, 8, 8), "o.raw: record 1: field t")
    ev = E.make_events([1], [1], [4 * 10 ** 15], [0])
    one_line(err_of(E.write_events, tmp_path / "o.seconds.txt", ev, 8, 8), "record 0: field t")
    (tmp_path / "late.txt").write_text("4000000000.5 1 1 1\n")
    one_line(err_of(E.read_events, tmp_path / "late.txt", (8, 8)), "late.txt: record 0: field t")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["late.txt"]   # nothing half-written


def test_detect_format_by_content(tmp_path):
    f = tmp_path / "noext"
    E.write_evt(f, random_events(3), 128, 96)
    assert E.detect_format(f) == "evt"
    t = tmp_path / "text.dat"                               # .dat that is event text
    t.write_text("0.25 1 2 1\n")
    assert E.detect_format(t) == "txt-seconds"
    (tmp_path / "x.foo").write_bytes(b"abc")
    one_line(err_of(E.detect_format, tmp_path / "x.foo"), "x.foo", "unknown event file type")
    one_line(err_of(E.read_events, t, (8, 8), fmt="nope"), "unknown format 'nope'")
    for name, spec in E.FORMATS.items():
        assert spec.extensions and spec.description and spec.readable


# ---- the one writer: folders, modes, symlinks, error names -----------------------------------

def test_writer_creates_parent_folders(tmp_path, capsys):
    out = tmp_path / "out" / "deeper" / "example.evt"
    assert cli_main(["events", "synth", "--config", "tiny-32", "-n", "500", str(out)]) == 0
    assert E.read_events(out)[0].size == 500
    assert [p.name for p in out.parent.iterdir()] == ["example.evt"]   # no temporary left


@pytest.fixture
def umask022():
    old = os.umask(0o022)
    yield
    os.umask(old)


def test_writer_file_modes(tmp_path, umask022):
    f = tmp_path / "a.evt"
    E.write_events(f, random_events(3), 128, 96)
    assert stat.S_IMODE(f.stat().st_mode) == 0o644
    for mode in (0o600, 0o644):                     # replacing keeps the file's own mode
        f.chmod(mode)
        E.write_events(f, random_events(4), 128, 96)
        assert stat.S_IMODE(f.stat().st_mode) == mode and len(E.read_events(f)[0]) == 4
    os.umask(0o077)
    atomic_write(tmp_path / "b.bin", b"x")
    assert stat.S_IMODE((tmp_path / "b.bin").stat().st_mode) == 0o600


def test_writer_replaces_a_symlinks_target(tmp_path):
    target = tmp_path / "runs" / "7.evt"
    E.write_events(target, random_events(3), 128, 96)
    link = tmp_path / "latest.evt"
    link.symlink_to(os.path.relpath(target, tmp_path))
    E.write_events(link, random_events(6), 128, 96)
    assert link.is_symlink() and len(E.read_events(target)[0]) == 6
    dangling = tmp_path / "dangling.evt"
    dangling.symlink_to("made/later.evt")           # the target (and its folder) is created
    E.write_events(dangling, random_events(2), 128, 96)
    assert dangling.is_symlink() and len(E.read_events(tmp_path / "made" / "later.evt")[0]) == 2


def test_writer_errors_name_the_users_path(tmp_path):
    (tmp_path / "afile").write_text("not a folder")
    bad = tmp_path / "afile" / "x.evt"
    with pytest.raises(OSError) as info:
        E.write_events(bad, random_events(3), 128, 96)
    assert str(bad) in str(info.value) and ".tmp" not in str(info.value)
    out = tmp_path / "full.bin"

    def disk_full(tmp):
        raise OSError(28, "No space left on device", tmp)
    with pytest.raises(OSError) as info:
        atomic_write(out, disk_full, to_path=True)
    assert str(info.value) == f"[Errno 28] No space left on device: '{out}'"
    assert list(tmp_path.iterdir()) == [tmp_path / "afile"]          # nothing left behind
