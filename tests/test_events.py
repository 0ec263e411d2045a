"""efgcn.events: memory / .evt / .txt round trips, validation and its messages, the CLI."""
from __future__ import annotations

import os
import re
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from efgcn import events as E
from efgcn.events import txt as TXT
from efgcn.cli import main as cli_main

SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])


# ---------------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------------

def records(*rows) -> np.ndarray:
    """Records (t, x, y, p, kind) without any checking (for building bad streams)."""
    return np.array(list(rows), dtype=E.EVENT_DTYPE)


def raw_evt(path, recs, w=16, h=16, *, count=None, magic=E.EVT_MAGIC, version=E.EVT_VERSION,
            flags=0, extra=b"", cut=0):
    recs = np.asarray(recs, dtype=E.EVT_RECORD_DTYPE)
    data = struct.pack("<8sIIIIQ", magic, version, flags, w, h,
                       len(recs) if count is None else count) + recs.tobytes() + extra
    with open(path, "wb") as f:
        f.write(data[:len(data) - cut])
    return path


def ref_text(ev) -> str:
    """The obvious Python formatter (what write_txt must produce after its comment line)."""
    out = []
    for t, x, y, p, k in ev.tolist():
        out.append(f"{x} {y} {t} {p}" if k == E.KIND_EVENT else
                   f"advance {t}" if k == E.KIND_ADVANCE else "reset")
    return "".join(s + "\n" for s in out)


@st.composite
def streams(draw, max_segments=4, max_len=25):
    """(events, w, h): valid streams with EVENT/ADVANCE records in segments split by RESET,
    timestamps anywhere in uint64 (including 20-digit ones)."""
    w = draw(st.sampled_from([1, 2, 7, 128, 240, 65536]))
    h = draw(st.sampled_from([1, 3, 128, 180, 65536]))
    parts = []
    nseg = draw(st.integers(0, max_segments))
    lead_reset = draw(st.booleans())
    if lead_reset:
        parts.append(E.reset())
    for s in range(nseg):
        if s:
            parts.append(E.reset())
        n = draw(st.integers(0, max_len))
        base = draw(st.one_of(st.integers(0, 1000), st.integers(0, 2 ** 40),
                              st.integers(E.T_MAX - 2 ** 20, E.T_MAX - 2 ** 16)))
        steps = draw(st.lists(st.integers(0, 2000), min_size=n, max_size=n))
        kinds = draw(st.lists(st.sampled_from([0, 0, 0, 1]), min_size=n, max_size=n))
        t = base + np.cumsum(np.array(steps, dtype=np.uint64), dtype=np.uint64)
        xs = draw(st.lists(st.integers(0, w - 1), min_size=n, max_size=n))
        ys = draw(st.lists(st.integers(0, h - 1), min_size=n, max_size=n))
        ps = draw(st.lists(st.integers(0, 1), min_size=n, max_size=n))
        for i in range(n):
            if kinds[i] == 1:
                parts.append(E.advance(int(t[i])))
            else:
                parts.append(E.make_events([xs[i]], [ys[i]], [int(t[i])], [ps[i]]))
    if draw(st.booleans()):
        parts.append(E.reset())
    return E.concat(*parts), w, h


def err_of(fn, *a, **kw) -> E.EventFileError:
    with pytest.raises(E.EventFileError) as ei:
        fn(*a, **kw)
    return ei.value


# ---------------------------------------------------------------------------------------------
# construction
# ---------------------------------------------------------------------------------------------

def test_dtype_and_helpers():
    assert E.EVENT_DTYPE.names == ("t", "x", "y", "p", "kind")
    assert E.EVENT_DTYPE.itemsize == 14 and E.EVT_RECORD_DTYPE.itemsize == 14
    assert [E.EVENT_DTYPE[f] for f in E.EVENT_DTYPE.names] == [
        np.dtype(np.uint64), np.dtype(np.uint16), np.dtype(np.uint16), np.dtype(np.uint8),
        np.dtype(np.uint8)]
    ev = E.make_events([1, 2], [3, 4], [10, 11], [0, 1])
    assert ev.dtype == E.EVENT_DTYPE and ev["kind"].tolist() == [0, 0]
    assert ev["x"].tolist() == [1, 2] and ev["y"].tolist() == [3, 4]
    assert ev["t"].tolist() == [10, 11] and ev["p"].tolist() == [0, 1]
    a, r = E.advance(99), E.reset()
    assert a.tolist() == [(99, 0, 0, 0, E.KIND_ADVANCE)]
    assert r.tolist() == [(0, 0, 0, 0, E.KIND_RESET)]
    s = E.concat(ev, a, r)
    assert len(s) == 4 and s["kind"].tolist() == [0, 0, 1, 2]
    assert len(E.concat()) == 0 and E.concat().dtype == E.EVENT_DTYPE
    # scalars broadcast; big timestamps are exact
    ev = E.make_events([0, 1], 0, [E.T_MAX, 5], 1)
    assert ev["t"].tolist() == [E.T_MAX, 5] and ev["p"].tolist() == [1, 1]


def test_make_events_refuses_what_does_not_fit():
    with pytest.raises(ValueError, match="field x"):
        E.make_events([-1], [0], [0], [0])
    with pytest.raises(ValueError, match="field y"):
        E.make_events([0], [70000], [0], [0])
    with pytest.raises(ValueError, match="field t"):
        E.make_events([0], [0], [-5], [0])
    with pytest.raises(TypeError, match="field t"):
        E.make_events([0], [0], [1.5], [0])
    with pytest.raises(ValueError):
        E.advance(-1)


def test_as_events_converts_by_name():
    other = np.array([(1, 2, 0, 7, 30)], dtype=[("kind", "i4"), ("p", "i8"), ("t", "i8"),
                                                  ("x", "i2"), ("y", ">u4")])
    ev = E.as_events(other)
    assert ev.dtype == E.EVENT_DTYPE
    assert ev.tolist() == [(0, 7, 30, 2, 1)]
    with pytest.raises(E.EventFileError, match="lacks field"):
        E.as_events(np.zeros(2, dtype=[("t", "u8"), ("x", "u2")]))


# ---------------------------------------------------------------------------------------------
# round trips
# ---------------------------------------------------------------------------------------------

@SETTINGS
@given(streams())
def test_round_trip_memory_evt_txt(tmp_path, s):
    ev, w, h = s
    E.validate(ev, w, h)
    evt, txt, evt2 = tmp_path / "a.evt", tmp_path / "a.txt", tmp_path / "b.evt"
    E.write_evt(evt, ev, w, h)
    back, wh = E.read_evt(evt)
    assert wh == (w, h) and back.dtype == E.EVENT_DTYPE and np.array_equal(back, ev)
    assert os.path.getsize(evt) == 32 + 14 * len(ev)
    E.write_txt(txt, back, w, h)
    back2 = E.read_txt(txt, w, h)
    assert back2.dtype == E.EVENT_DTYPE and np.array_equal(back2, ev)
    # tiny blocks: every line boundary case of the block reader
    assert np.array_equal(E.read_txt(txt, w, h, _chunk=5), ev)
    assert np.array_equal(E.read_txt(txt, w, h, _fast=False), ev)
    E.write_events(evt2, back2, w, h)
    assert evt2.read_bytes() == evt.read_bytes()
    got, wh2 = E.read_events(txt, (w, h))
    assert wh2 == (w, h) and np.array_equal(got, ev)


@SETTINGS
@given(streams())
def test_txt_writer_matches_reference(tmp_path, s):
    ev, w, h = s
    path = tmp_path / "a.txt"
    E.write_txt(path, ev, w, h, comment=False)
    assert path.read_text() == ref_text(ev)
    E.write_txt(path, ev, w, h)
    first, rest = path.read_text().split("\n", 1)
    assert first.startswith("#") and f"{w}x{h}" in first
    assert rest == ref_text(ev)


@st.composite
def messy_text(draw):
    """Valid text written in every allowed way: comments, blank lines, tabs, CR LF, leading
    zeros, extra spaces, no final newline."""
    ev, w, h = draw(streams(max_segments=3, max_len=12))
    ws = st.sampled_from([" ", "  ", "\t", " \t ", "\x0b", "\x0c"])
    lines = []
    for t, x, y, p, k in ev.tolist():
        for _ in range(draw(st.integers(0, 1))):
            lines.append(draw(st.sampled_from(["", "   ", "# a comment 1 2 3 4", "#", "\t# x"])))
        z = lambda v: "0" * draw(st.integers(0, 2)) + str(v)   # noqa: E731
        if k == E.KIND_EVENT:
            body = draw(ws).join([z(x), z(y), z(t), z(p)])
        elif k == E.KIND_ADVANCE:
            body = "advance" + draw(ws) + z(t)
        else:
            body = "reset"
        pre, post = draw(st.sampled_from(["", " ", "\t"])), draw(st.sampled_from(["", " ", "\r"]))
        tail = draw(st.sampled_from(["", "", " # comment: advance 5", "#reset"]))
        lines.append(pre + body + post + tail)
    text = "\n".join(lines) + draw(st.sampled_from(["", "\n", "\r\n", "\n\n"]))
    return text, ev, w, h


@SETTINGS
@given(messy_text())
def test_txt_reader_accepts_the_grammar_fast_equals_slow(tmp_path, m):
    text, ev, w, h = m
    path = tmp_path / "m.txt"
    path.write_bytes(text.encode())
    fast = E.read_txt(path, w, h)
    assert np.array_equal(fast, ev)
    assert np.array_equal(E.read_txt(path, w, h, _fast=False), ev)
    assert np.array_equal(E.read_txt(path, w, h, _chunk=3), ev)


def test_txt_long_tokens():
    cols, err = TXT._parse_slow(b"0000000000000000000000000007 1 5 1\n", 0)
    assert err is None and cols["x"].tolist() == [7]
    assert TXT._parse_fast(b"0000000000000000000000000007 1 5 1\n", 0) is None   # slow path decides
    ok = TXT._parse_fast(b"1 1 18446744073709551615 1\nadvance 18446744073709551615\n", 0)
    assert ok["t"].tolist() == [E.T_MAX, E.T_MAX]
    assert TXT._parse_fast(b"1 1 18446744073709551616 1\n", 0) is None


def test_empty_files(tmp_path):
    p = tmp_path / "e.txt"
    p.write_text("")
    assert len(E.read_txt(p, 4, 4)) == 0
    p.write_text("# nothing\n\n   \n")
    assert len(E.read_txt(p, 4, 4)) == 0
    q = tmp_path / "e.evt"
    E.write_evt(q, E.concat(), 4, 4)
    ev, wh = E.read_evt(q)
    assert len(ev) == 0 and wh == (4, 4) and os.path.getsize(q) == 32


def test_binary_layout_is_little_endian_and_packed(tmp_path):
    p = tmp_path / "l.evt"
    E.write_evt(p, E.concat(E.make_events([0x0102], [0x0304], [0x0A0B0C0D0E0F1011], [1]),
                            E.advance(0x0A0B0C0D0E0F1011), E.reset()), 0x0200, 0x0400)
    b = p.read_bytes()
    assert b[:8] == b"EFGCNEV\0"
    assert b[8:32] == struct.pack("<IIIIQ", 1, 0, 0x200, 0x400, 3)
    assert b[32:46] == bytes.fromhex("11100f0e0d0c0b0a" "0201" "0403" "01" "00")
    assert b[46:60] == bytes.fromhex("11100f0e0d0c0b0a" "0000" "0000" "00" "01")
    assert b[60:74] == bytes(13) + b"\x02"
    assert len(b) == 74


def test_reset_restarts_time_and_equal_timestamps_are_fine():
    ev = E.concat(E.make_events([1, 1], [1, 1], [100, 100], [0, 1]), E.advance(100), E.reset(),
                  E.make_events([0], [0], [5], [0]), E.advance(5), E.reset(), E.reset(),
                  E.advance(0))
    E.validate(ev, 2, 2)


# ---------------------------------------------------------------------------------------------
# text errors: file, line and field named
# ---------------------------------------------------------------------------------------------

TXT_ERRORS = [
    # text, line, field, message fragment
    ("1 1 1 1\n1 1 2\n", 2, "fields", "expected 4 fields (x y t p), got 3"),
    ("1 1 1 1 1\n", 1, "fields", "got 5"),
    ("1 a 3 1\n", 1, "y", "field y = 'a' is not an integer"),
    ("1 1 3.5 1\n", 1, "t", "field t = '3.5' is not an integer"),
    ("1 1 +3 1\n", 1, "t", "field t = '+3' is not an integer"),
    ("-1 1 3 1\n", 1, "x", "field x = -1 is negative"),
    ("1 1 3 -0\n", 1, "p", "field p = -0 is negative"),
    ("1 1 18446744073709551616 1\n", 1, "t", "does not fit in 64 bits"),
    ("# c\n\n130 1 5 1\n", 3, "x", "field x = 130 outside the sensor width 128"),
    ("1 128 5 1\n", 1, "y", "field y = 128 outside the sensor height 100"),
    ("1 1 5 2\n", 1, "p", "polarity 2 not in {0, 1}"),
    ("1 1 1000 1\n\n1 1 900 1\n", 3, "t", "timestamp 900 goes backwards (previous 1000 at line 1)"),
    ("advance 1000\nadvance 999\n", 2, "t", "timestamp 999 goes backwards"),
    ("1 1 10 1\nreset\n1 1 5 1\nadvance 4\n", 4, "t", "(previous 5 at line 3)"),
    ("foo 1 2\n", 1, "kind", "unknown control word 'foo'"),
    ("Reset\n", 1, "kind", "unknown control word 'Reset'"),
    ("advance\n", 1, "t", "control line 'advance' takes one value"),
    ("advance 1 2\n", 1, "t", "got 2"),
    ("advance x\n", 1, "t", "field t = 'x' is not an integer"),
    ("reset 0\n", 1, "kind", "control line 'reset' takes no values, got 1"),
    ("1 1 1 1\n1 1 \xff 1\n", 2, "t", "is not an integer"),
    ("1 1 1 1\n1 1 1 1", 0, None, None),          # valid: no final newline
]


@pytest.mark.parametrize("fast", [True, False])
@pytest.mark.parametrize("text,line,field,frag", TXT_ERRORS)
def test_txt_errors(tmp_path, text, line, field, frag, fast):
    path = tmp_path / "events.txt"
    path.write_bytes(text.encode("latin-1"))
    if line == 0:
        E.read_txt(path, 128, 100, _fast=fast)
        return
    e = err_of(E.read_txt, path, 128, 100, _fast=fast)
    msg = str(e)
    assert msg.startswith(f"{path}:{line}: "), msg
    assert "events.txt" in msg and frag in msg, msg
    assert e.line == line and e.field == field and e.source == str(path)
    if field in ("x", "y", "t", "p"):
        assert f"field {field}" in msg or field == "p"
    assert isinstance(e, ValueError)


def test_txt_first_problem_wins(tmp_path):
    path = tmp_path / "f.txt"
    # semantic problem (line 2) before a syntax problem (line 3): line 2 is reported
    path.write_text("1 1 5 1\n9 1 6 1\n1 1 x 1\n")
    e = err_of(E.read_txt, path, 4, 4)
    assert e.line == 2 and e.field == "x"
    # syntax problem first
    path.write_text("1 1 5 1\n1 1 x 1\n9 1 6 1\n")
    e = err_of(E.read_txt, path, 4, 4)
    assert e.line == 2 and e.field == "t"
    # within a record: t before x
    path.write_text("1 1 5 1\n9 1 4 2\n")
    e = err_of(E.read_txt, path, 4, 4)
    assert e.line == 2 and e.field == "t"


def test_txt_errors_across_blocks(tmp_path):
    n = 20000
    ev = E.make_events(np.arange(n) % 100, np.arange(n) % 50, np.arange(n) * 3, np.arange(n) % 2)
    path = tmp_path / "big.txt"
    E.write_txt(path, ev, 100, 50, comment=False)
    lines = path.read_text().split("\n")
    assert np.array_equal(E.read_txt(path, 100, 50, _chunk=4096), ev)
    for at, bad, field in ((15000, "1 1 2 1", "t"), (17000, "1 1 1", "fields"),
                           (19999, "100 1 999999 1", "x")):
        mod = list(lines)
        mod[at] = bad
        path.write_text("\n".join(mod))
        for chunk in (4096, 1 << 20):
            e = err_of(E.read_txt, path, 100, 50, _chunk=chunk)
            assert e.line == at + 1 and e.field == field, (str(e), chunk)
    # backwards right at a block boundary names the previous line of the previous block
    mod = list(lines)
    mod[15000] = "1 1 0 1"
    path.write_text("\n".join(mod))
    for chunk in range(4000, 4200, 13):
        e = err_of(E.read_txt, path, 100, 50, _chunk=chunk)
        assert e.line == 15001 and "(previous 44997 at line 15000)" in str(e), str(e)


FAULTS_TXT = ["x", "y", "p", "fields", "nonint", "neg", "word", "back"]


@SETTINGS
@given(streams(max_segments=3, max_len=20), st.data())
def test_txt_reports_the_first_of_several_faults(tmp_path, s, data):
    ev, w, h = s
    assume(w < 65536 and h < 65536 and len(ev) > 0)
    lines = ref_text(ev).split("\n")[:-1]
    picks = data.draw(st.lists(st.tuples(st.integers(0, len(ev) - 1),
                                         st.sampled_from(FAULTS_TXT)), min_size=1, max_size=3))
    faults = {}
    for i, f in picks:
        t, x, y, p, k = ev[i].tolist()
        if f in ("x", "y", "p", "back") and k != E.KIND_EVENT:
            continue
        if f == "back":
            # previous timed record in the same segment with t >= 1
            j = i - 1
            if j < 0 or ev["kind"][j] == E.KIND_RESET or ev["t"][j] == 0 or i + 1 in faults:
                continue
            lines[i] = f"{x} {y} {int(ev['t'][j]) - 1} {p}"
        else:
            lines[i] = {"x": f"{w + data.draw(st.integers(0, 5))} {y} {t} {p}",
                        "y": f"{x} {h} {t} {p}", "p": f"{x} {y} {t} 2",
                        "fields": f"{x} {y} {t}", "nonint": f"{x} {y}z {t} {p}",
                        "neg": f"{x} -{y} {t} {p}", "word": "jump 5"}[f]
        faults[i] = f
    assume(faults)
    path = tmp_path / "faults.txt"
    path.write_text("\n".join(lines) + "\n")
    first = min(faults)
    for kw in ({}, {"_fast": False}, {"_chunk": 16}):
        e = err_of(E.read_txt, path, w, h, **kw)
        assert e.line == first + 1, (str(e), faults)
        assert str(e).startswith(f"{path}:{first + 1}: ")


# ---------------------------------------------------------------------------------------------
# binary and memory errors: file, record and field named
# ---------------------------------------------------------------------------------------------

GOOD = [(10, 1, 1, 0, 0), (20, 2, 2, 1, 0), (30, 0, 0, 0, 1), (0, 0, 0, 0, 2), (5, 3, 3, 1, 0)]

REC_ERRORS = [
    # record index, replacement record, field, fragment
    (1, (20, 16, 2, 1, 0), "x", "field x = 16 outside the sensor width 16"),
    (1, (20, 2, 17, 1, 0), "y", "field y = 17 outside the sensor height 16"),
    (4, (5, 3, 3, 2, 0), "p", "polarity 2 not in {0, 1}"),
    (1, (9, 2, 2, 1, 0), "t", "timestamp 9 goes backwards (previous 10 at record 0)"),
    (2, (19, 0, 0, 0, 1), "t", "timestamp 19 goes backwards (previous 20 at record 1)"),
    (2, (30, 0, 0, 0, 3), "kind", "field kind = 3 is not a known kind"),
    (2, (30, 0, 0, 0, 255), "kind", "field kind = 255"),
    (2, (30, 4, 0, 0, 1), "x", "field x = 4 must be 0 in an ADVANCE record"),
    (2, (30, 0, 1, 0, 1), "y", "must be 0 in an ADVANCE record"),
    (2, (30, 0, 0, 1, 1), "p", "field p = 1 must be 0 in an ADVANCE record"),
    (3, (7, 0, 0, 0, 2), "t", "field t = 7 must be 0 in a RESET record"),
    (3, (0, 1, 0, 0, 2), "x", "must be 0 in a RESET record"),
    (3, (0, 0, 0, 1, 2), "p", "must be 0 in a RESET record"),
]


@pytest.mark.parametrize("idx,rec,field,frag", REC_ERRORS)
def test_evt_record_errors(tmp_path, idx, rec, field, frag):
    good = list(GOOD)
    E.validate(records(*good), 16, 16)
    good[idx] = rec
    path = raw_evt(tmp_path / "rec.evt", records(*good))
    e = err_of(E.read_evt, path)
    msg = str(e)
    assert msg.startswith(f"{path}: record {idx}: "), msg
    assert "rec.evt" in msg and frag in msg and f"field {field}" in msg, msg
    assert e.record == idx and e.field == field
    # the same rules in memory, with the caller's name
    e = err_of(E.validate, records(*good), 16, 16, source="<mine>")
    assert str(e).startswith(f"<mine>: record {idx}: ") and frag in str(e)
    # and the writers refuse to write it
    e = err_of(E.write_evt, tmp_path / "out.evt", records(*good), 16, 16)
    assert e.record == idx
    e = err_of(E.write_txt, tmp_path / "out.txt", records(*good), 16, 16)
    assert e.record == idx
    assert not (tmp_path / "out.evt").exists() and not (tmp_path / "out.txt").exists()


def test_evt_backwards_example(tmp_path):
    recs = records(*[(100 * i, 0, 0, 0, 0) for i in range(5)], (900, 0, 0, 0, 0))
    recs["t"][4] = 1000
    path = raw_evt(tmp_path / "rec.evt", recs)
    e = err_of(E.read_evt, path)
    assert str(e) == f"{path}: record 5: field t: timestamp 900 goes backwards " \
                     f"(previous 1000 at record 4)"


HEADER_ERRORS = [
    # kwargs for raw_evt, field, fragment
    ({"magic": b"EFGCNEV1"}, "magic", "not an .evt file"),
    ({"version": 2}, "version", "field version = 2 is not supported"),
    ({"flags": 1}, "flags", "field flags = 0x1 must be 0"),
    ({"w": 0}, "width", "field width = 0"),
    ({"h": 70000}, "height", "field height = 70000"),
    ({"count": 6}, "count", "truncated"),
    ({"count": 4}, "count", "trailing bytes"),
    ({"cut": 1}, "count", "truncated"),
    ({"cut": 14}, "count", "(4 records; truncated)"),
    ({"extra": b"\0"}, "count", "trailing bytes"),
    ({"cut": 5 * 14 + 10}, "header", "an .evt header needs 32"),
]


@pytest.mark.parametrize("kw,field,frag", HEADER_ERRORS)
def test_evt_header_errors(tmp_path, kw, field, frag):
    path = raw_evt(tmp_path / "hdr.evt", records(*GOOD), **kw)
    e = err_of(E.read_evt, path)
    msg = str(e)
    assert msg.startswith(f"{path}: header: "), msg
    assert frag in msg and e.field == field, msg


def test_evt_count_message(tmp_path):
    path = raw_evt(tmp_path / "c.evt", records(*GOOD), count=100)
    assert str(err_of(E.read_evt, path)) == (
        f"{path}: header: field count = 100 records needs 1432 bytes, the file has 102 "
        f"(5 records; truncated)")


def test_evt_sensor_argument(tmp_path):
    path = raw_evt(tmp_path / "s.evt", records(*GOOD), 240, 180)
    assert E.read_evt(path, (240, 180))[1] == (240, 180)
    assert E.read_evt(path, "240x180")[1] == (240, 180)
    from efgcn.config import get_config
    assert E.read_evt(path, get_config("b-256-50ms"))[1] == (240, 180)
    e = err_of(E.read_evt, path, (128, 128))
    assert "sensor 240x180 differs from the expected 128x128" in str(e)
    assert e.field == "sensor"


@SETTINGS
@given(streams(max_segments=3, max_len=20), st.data())
def test_validate_reports_the_first_of_several_faults(s, data):
    ev, w, h = s
    assume(w < 65536 and h < 65536 and len(ev) > 0)
    ev = ev.copy()
    picks = data.draw(st.lists(st.tuples(st.integers(0, len(ev) - 1),
                                         st.sampled_from(["x", "y", "p", "kind", "t", "adv",
                                                          "rst"])), min_size=1, max_size=3))
    faults = set()
    for i, f in picks:
        k = int(ev["kind"][i])
        if f == "kind":
            ev["kind"][i] = data.draw(st.integers(3, 255))
        elif f == "t":
            if k == E.KIND_RESET:
                ev["t"][i] = 1
            elif i and int(ev["kind"][i - 1]) in (0, 1) and ev["t"][i - 1] > 0 \
                    and (i - 1) not in faults and (i + 1) not in faults:
                ev["t"][i] = ev["t"][i - 1] - 1
            else:
                continue
        elif f in ("x", "y", "p"):
            if k == E.KIND_EVENT:
                ev[f][i] = {"x": w, "y": h, "p": 2}[f]
            elif k in (E.KIND_ADVANCE, E.KIND_RESET):
                ev[f][i] = 1
            else:
                continue
        elif f == "adv" and k == E.KIND_ADVANCE:
            ev["p"][i] = 1
        elif f == "rst" and k == E.KIND_RESET:
            ev["x"][i] = 3
        else:
            continue
        faults.add(i)
    assume(faults)
    e = err_of(E.validate, ev, w, h, source="mem")
    assert e.record == min(faults), (str(e), faults)
    assert str(e).startswith(f"mem: record {min(faults)}: ")


def test_validate_lines_and_bad_input():
    ev = records((1, 0, 0, 0, 0), (0, 0, 0, 0, 0))
    e = err_of(E.validate, ev, 2, 2, source="x.txt", lines=[4, 9])
    assert str(e) == "x.txt:9: field t: timestamp 0 goes backwards (previous 1 at line 4)"
    assert err_of(E.validate, ev, 0, 2).field == "sensor width"
    assert err_of(E.validate, ev, 2, 65537).field == "sensor height"
    assert "not an event array" in str(err_of(E.validate, np.zeros(3), 2, 2))
    E.validate(records(), 1, 1)
    E.validate(records((0, 65535, 65535, 1, 0)), 65536, 65536)


# ---------------------------------------------------------------------------------------------
# dispatch and CLI
# ---------------------------------------------------------------------------------------------

def test_dispatch(tmp_path):
    ev = E.concat(E.make_events([1], [2], [3], [1]), E.advance(4))
    E.write_events(tmp_path / "a.EVT", ev, 4, 4)
    assert np.array_equal(E.read_events(tmp_path / "a.EVT")[0], ev)
    E.write_events(tmp_path / "a.txt", ev, 4, 4)
    e = err_of(E.read_events, tmp_path / "a.txt")
    assert "a.txt" in str(e) and "--sensor" in str(e)
    assert np.array_equal(E.read_events(tmp_path / "a.txt", "4x4")[0], ev)
    (tmp_path / "a.foo").write_bytes(b"\1\2\3")
    assert "unknown event file type '.foo'" in str(err_of(E.read_events, tmp_path / "a.foo"))
    assert "unknown event file extension '.foo'" in str(err_of(E.write_events, tmp_path / "b.foo",
                                                               ev, 4, 4))
    # a format without ADVANCE / RESET records refuses them rather than dropping them
    e = err_of(E.write_events, tmp_path / "b.bin", ev, 4, 4)
    assert e.source.endswith("b.bin") and e.field == "kind" and e.record == 1
    with pytest.raises(ValueError, match="WxH"):
        E.parse_sensor("4by4")


def test_summary():
    ev = E.concat(E.make_events([0, 1], [0, 0], [10, 30], [1, 0]), E.advance(50), E.reset(),
                  E.reset(), E.make_events([0], [0], [7], [1]), E.advance(9))
    s = E.summary(ev)
    assert s == {"records": 7, "events": 3, "advances": 2, "resets": 2, "on": 2, "off": 1,
                 "segments": 2, "first_t": 10, "last_t": 9, "span_us": 40 + 2}
    assert E.summary(E.concat())["first_t"] is None


def test_cli_info_and_convert(tmp_path, capsys):
    ev = E.concat(E.make_events([1, 2], [3, 4], [100, 250], [0, 1]), E.advance(300), E.reset(),
                  E.make_events([0], [0], [5], [1]))
    txt, evt, back = tmp_path / "a.txt", tmp_path / "a.evt", tmp_path / "b.txt"
    E.write_txt(txt, ev, 8, 6)
    assert cli_main(["events", "convert", str(txt), str(evt), "--sensor", "8x6"]) == 0
    assert np.array_equal(E.read_evt(evt)[0], ev)
    assert cli_main(["events", "info", str(evt)]) == 0
    out = capsys.readouterr().out
    for want in ("sensor     8 x 6", "records    5", "EVENT      3 (on 2, off 1)",
                 "ADVANCE    1", "RESET      1", "segments   2", "first t    100 us",
                 "last t     5 us", "time span  200 us", "valid      yes"):
        assert want in out, out
    assert cli_main(["events", "convert", str(evt), str(back)]) == 0
    assert np.array_equal(E.read_txt(back, 8, 6), ev)
    capsys.readouterr()
    # .txt needs --sensor; errors name the file and exit non-zero
    assert cli_main(["events", "info", str(txt)]) != 0
    assert "--sensor" in capsys.readouterr().err
    assert cli_main(["events", "info", str(txt), "--sensor", "8x6"]) == 0
    assert cli_main(["events", "info", str(evt), "--sensor", "9x9"]) != 0
    assert "differs" in capsys.readouterr().err
    txt.write_text("1 1 1 1\n9 1 2 1\n")
    assert cli_main(["events", "info", str(txt), "--sensor", "8x6"]) != 0
    err = capsys.readouterr().err
    assert re.search(r"a\.txt:2: field x = 9 outside the sensor width 8", err), err
    with pytest.raises(SystemExit):
        cli_main(["events", "info", str(txt), "--sensor", "8by6"])


def test_bench_io_small(tmp_path):
    r = E.bench_io(3000, directory=tmp_path)
    for k in ("evt_write", "evt_read", "txt_write", "txt_read"):
        assert r[k] > 0
    assert r["evt_bytes"] == 32 + 14 * 3000
