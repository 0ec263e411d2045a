"""Prophesee `.raw` recordings in EVT 2.0 and EVT 3.0: decoded here with numpy, encoded with
faery (the `formats` extra).

We decode ourselves because faery's decoder repairs what it should refuse: it skips words of
unknown type and a cut-off last word, and raises a timestamp that goes backwards to the
previous one. Ours refuses the first two (one line naming the word and the field) and keeps
the timestamps as recorded (`validate` then refuses a backwards one). The layouts, from
Prophesee's format documentation:

* EVT2, 32-bit little-endian words, type in bits 31-28: CD_OFF 0x0 / CD_ON 0x1 (bits 27-22
  the 6 low time bits, 21-11 x, 10-0 y), EVT_TIME_HIGH 0x8 (bits 27-0: time bits 33-6),
  EXT_TRIGGER 0xA, OTHERS 0xE, CONTINUED 0xF.
* EVT3, 16-bit little-endian words, type in bits 15-12: EVT_ADDR_Y 0x0 (y in 10-0),
  EVT_ADDR_X 0x2 (p in 11, x in 10-0: one event), VECT_BASE_X 0x3 (p in 11, base x in
  10-0), VECT_12 0x4 / VECT_8 0x5 (a mask of 12 / 8 events at base x + bit, after which the
  base moves on by 12 / 8), EVT_TIME_LOW 0x6 (time bits 11-0), CONTINUED_4 0x7,
  EVT_TIME_HIGH 0x8 (time bits 23-12; the low bits restart at 0), EXT_TRIGGER 0xA, OTHERS
  0xE, CONTINUED_12 0xF.

A TIME_HIGH value below the previous one is a wrap of the time counter (2^34 µs in EVT2,
2^24 µs in EVT3). Pixel words before the first TIME_HIGH (no time base), before the first
ADDR_Y or VECT_BASE_X (no row or base) and external triggers are not EFGCN records: they
are skipped and counted (`notes`). Header: `%` lines up to an optional `% end`; `% evt 2.0` /
`% evt 3.0` or `% format EVT2|EVT3` name the encoding, `% geometry WxH` (or `width=` /
`height=` in the format line) the sensor, `% t0 <us>` (faery's) an offset added to t.
"""
from __future__ import annotations

import os
import re

import numpy as np

from efgcn.events.faery_io import faery_to_file
from efgcn.events.optional import need
from efgcn.events.records import KIND_EVENT, EventFileError, as_events, make_events

# word type (EVT2: bits 31-28 of a 32-bit word; EVT3: bits 15-12 of a 16-bit word) -> name
EVT2_TYPES = {0x0: "CD_OFF", 0x1: "CD_ON", 0x8: "EVT_TIME_HIGH", 0xA: "EXT_TRIGGER",
              0xE: "OTHERS", 0xF: "CONTINUED"}
EVT3_TYPES = {0x0: "EVT_ADDR_Y", 0x2: "EVT_ADDR_X", 0x3: "VECT_BASE_X", 0x4: "VECT_12",
              0x5: "VECT_8", 0x6: "EVT_TIME_LOW", 0x7: "CONTINUED_4", 0x8: "EVT_TIME_HIGH",
              0xA: "EXT_TRIGGER", 0xE: "OTHERS", 0xF: "CONTINUED_12"}
HEADER_MAX = 1 << 20
MAX_SPAN_US = 1 << 40


def _err(src: str, msg: str, field: str) -> EventFileError:
    return EventFileError(f"{src}: {msg}", source=src, field=field)


def read_header(path) -> tuple[int, str | None, tuple[int, int] | None, int]:
    """(offset of the first data byte, 'evt2' / 'evt3' / other text or None, sensor or None,
    t0 in µs or 0)."""
    with open(path, "rb") as f:
        head = f.read(HEADER_MAX)
    pos, version, sensor, t0 = 0, None, None, 0
    while pos < len(head) and head[pos:pos + 1] == b"%":
        nl = head.find(b"\n", pos)
        if nl < 0:
            nl = len(head) - 1
        line = head[pos:nl].rstrip(b"\r").decode("latin-1")
        pos = nl + 1
        if line.strip() == "% end":
            break
        m = re.match(r"%\s*evt\s+(\d)\.(\d)", line)
        if m:
            version = {"2.0": "evt2", "3.0": "evt3"}.get(f"{m[1]}.{m[2]}", f"EVT {m[1]}.{m[2]}")
        m = re.match(r"%\s*format\s+([A-Za-z0-9.]+)", line)
        if m:
            version = {"EVT2": "evt2", "EVT3": "evt3"}.get(m[1].upper(), m[1])
            wh = dict(re.findall(r"(width|height)=(\d+)", line))
            if len(wh) == 2:
                sensor = (int(wh["width"]), int(wh["height"]))
        m = re.match(r"%\s*geometry\s+(\d+)x(\d+)", line)
        if m:
            sensor = (int(m[1]), int(m[2]))
        m = re.match(r"%\s*t0\s+(\d+)\s*$", line)
        if m:
            t0 = int(m[1])
    return pos, version, sensor, t0


def _words(path, src: str, fmt: str, offset: int) -> tuple[np.ndarray, np.ndarray]:
    """(words, their types), refusing a cut-off last word and unknown types."""
    size = os.path.getsize(path) - offset
    wbytes = 4 if fmt == "evt2" else 2
    if size % wbytes:
        raise _err(src, f"field word: the file ends inside a {wbytes}-byte {fmt.upper()} word "
                        f"({size % wbytes} of {wbytes} bytes; truncated file?)", "word")
    words = np.fromfile(path, "<u4" if fmt == "evt2" else "<u2", offset=offset)
    kind = (words >> (28 if fmt == "evt2" else 12)).astype(np.uint8)
    known = EVT2_TYPES if fmt == "evt2" else EVT3_TYPES
    bad = ~np.isin(kind, np.fromiter(known, np.uint8))
    if bad.any():
        i = int(np.argmax(bad))
        names = ", ".join(f"{k:#x} {v}" for k, v in known.items())
        raise _err(src, f"word {i} (byte {offset + wbytes * i}): field type = {int(kind[i]):#x} "
                        f"is not an {fmt.upper()} event type (known: {names})", "type")
    return words, kind


def _last(mask: np.ndarray) -> np.ndarray:
    """For every position, the index of the last True at or before it (-1: none yet)."""
    idx = np.arange(mask.size, dtype=np.int32 if mask.size < 1 << 31 else np.int64)
    return np.maximum.accumulate(np.where(mask, idx, -1))


def _time_high(words, kind, bits: int, shift: int) -> tuple[np.ndarray, np.ndarray]:
    """(index of the governing TIME_HIGH word for every word, -1 before the first; the time
    base in µs at every TIME_HIGH word's index), counting a decrease of the TIME_HIGH value
    as a wrap of its `bits`-bit counter."""
    is_th = kind == 0x8
    th = words[is_th].astype(np.int64) & ((1 << bits) - 1)
    if th.size:
        th += np.concatenate(([0], np.cumsum(np.diff(th) < 0))) << bits
    base = np.zeros(words.size, np.int64)
    base[is_th] = th << shift
    return _last(is_th), base


def _decode_evt2(words, kind):
    lh, base = _time_high(words, kind, 28, 6)
    cd = kind <= 0x1
    timed = cd & (lh >= 0)
    w = words[timed].astype(np.int64)
    ev = make_events((w >> 11) & 0x7FF, w & 0x7FF, base[lh[timed]] + ((w >> 22) & 0x3F),
                     kind[timed])
    return ev, int((cd & (lh < 0)).sum())


def _decode_evt3(words, kind):
    pay = words & np.uint16(0x0FFF)
    lh, base = _time_high(words, kind, 12, 12)
    ll, ly, lb = _last(kind == 0x6), _last(kind == 0x0), _last(kind == 0x3)
    is_x = kind == 0x2
    pix = np.flatnonzero(is_x | (kind == 0x4) | (kind == 0x5))    # words that hold events
    k = kind[pix]
    # vector words: base x = their VECT_BASE_X's + the sizes of the vectors in between
    size = np.where(k == 0x4, 12, np.where(k == 0x5, 8, 0)).astype(np.int64)
    upto = np.concatenate(([0], np.cumsum(size)))                   # sizes before pix[j]
    lb_p = lb[pix]
    vbase = ((pay[np.maximum(lb_p, 0)] & 0x7FF).astype(np.int64) + upto[:-1]
             - upto[np.searchsorted(pix, lb_p)])
    vpol = (pay[np.maximum(lb_p, 0)] >> 11) & 1
    ok = (lh[pix] >= 0) & (ly[pix] >= 0) & ((k == 0x2) | (lb_p >= 0))
    mask = (pay[pix] & np.where(k == 0x4, 0xFFF, np.where(k == 0x5, 0xFF, 0))).astype("<u2")
    bits = np.unpackbits(mask.view(np.uint8).reshape(-1, 2), axis=1, bitorder="little")
    nbits = bits.sum(1, dtype=np.int64)
    per = np.where(k == 0x2, 1, nbits)                                # events per word
    n_all = int(per.sum())
    per[~ok] = 0
    bits[~ok] = 0
    nbits[~ok] = 0
    # events in file order, then bit order, each put at its position (no sort)
    start = np.cumsum(per) - per
    jx = np.flatnonzero(ok & (k == 0x2))
    row, bit = np.nonzero(bits)                                       # by word, then bit
    rank = np.arange(row.size) - (np.cumsum(nbits) - nbits)[row]
    total = int(per.sum())
    src, x, p = (np.empty(total, np.int64) for _ in range(3))
    at = start[jx]
    src[at], x[at], p[at] = jx, pay[pix[jx]] & 0x7FF, (pay[pix[jx]] >> 11) & 1
    at = start[row] + rank
    src[at], x[at], p[at] = row, vbase[row] + bit, vpol[row]
    w = pix[src]
    lh_w, ll_w = lh[w], ll[w]
    t = base[lh_w] + np.where(ll_w > lh_w, pay[np.maximum(ll_w, 0)], 0)   # TIME_HIGH: low = 0
    ev = make_events(x, pay[ly[w]] & 0x7FF, t, p)
    return ev, n_all - total


def read_raw(path, fmt: str | None, sensor: tuple[int, int] | None):
    """(events, sensor from the header or None, notes) of an EVT2 / EVT3 `.raw` file. `fmt`
    ('evt2' / 'evt3') is needed only when the header does not name the encoding; `sensor`
    only when it has no geometry."""
    src = os.fspath(path)
    offset, version, head_sensor, t0 = read_header(path)
    if version is None:
        version = fmt
    if version not in ("evt2", "evt3"):
        what = f"encoding {version!r}" if version else "no '% evt' / '% format' header line"
        raise _err(src, f"header: {what}; EVT 2.0 and 3.0 are supported (for a file without "
                        f"a header, choose fmt='evt2' or 'evt3')", "format")
    if fmt in ("evt2", "evt3") and fmt != version:
        raise _err(src, f"header: the file is {version.upper()}, not {fmt.upper()}", "format")
    if head_sensor is None and sensor is None:
        raise _err(src, "header: no '% geometry' line and no sensor given (sensor=(w, h), "
                        "--sensor WxH)", "sensor")
    words, kind = _words(path, src, version, offset)
    ev, untimed = (_decode_evt2 if version == "evt2" else _decode_evt3)(words, kind)
    if t0:
        ev["t"] += np.uint64(t0)
    return ev, head_sensor, {"external triggers skipped": int((kind == 0xA).sum()),
                             "pixel events before a time base or address skipped": untimed}


def write_raw(path, events, sensor_w: int, sensor_h: int, fmt: str) -> None:
    """An EVT2 / EVT3 `.raw` file (header with geometry and `% t0`), written by faery. EVENT
    records only. faery puts TIME_HIGH words through every silence, so any step reads back
    exactly, but a silence costs words (EVT2 one per 2^26 µs, EVT3 about four per 2^24 µs):
    a stream may span at most MAX_SPAN_US (2^40 µs, 12.7 days), not a file of gigabytes."""
    src = os.fspath(path)
    ev = as_events(events)
    assert not np.any(ev["kind"] != KIND_EVENT)
    if len(ev) and int(ev["t"][-1]) - int(ev["t"][0]) >= MAX_SPAN_US:
        i = int(np.argmax(ev["t"] - ev["t"][0] >= np.uint64(MAX_SPAN_US)))
        raise EventFileError(f"{src}: record {i}: field t = {int(ev['t'][i])} is "
                             f"{int(ev['t'][i]) - int(ev['t'][0])} us after the first event; "
                             f"{fmt.upper()} files written here span less than 2^40 us "
                             f"(12.7 days; silences are stored as time words)", source=src,
                             record=i, field="t")
    faery = need("faery", path, f"writing {fmt.upper()} (Prophesee .raw)")
    faery_to_file(faery, path, ev, sensor_w, sensor_h, version=fmt, zero_t0=True,
                  file_type="evt")
