"""Prophesee `.raw` recordings in EVT 2.0 and EVT 3.0, decoded and encoded with faery (the
`formats` extra).

faery decodes leniently: it skips words of unknown type and a cut-off last word. We scan the
words first (vectorised) and refuse both, so nothing is dropped silently, and we check that
faery returned as many pixel events as the words hold. External triggers and the other
non-pixel words are not EFGCN records; they are skipped and counted (`notes`).

Header: `%` lines up to an optional `% end`; `% evt 2.0` / `% evt 3.0` or `% format EVT2` /
`% format EVT3` name the encoding, `% geometry WxH` (or `width=`/`height=` in the format line)
the sensor, `% t0` an offset faery adds back.
"""
from __future__ import annotations

import os
import re

import numpy as np

from efgcn.events.optional import need
from efgcn.events.records import KIND_EVENT, EventFileError, as_events, make_events
from efgcn.fileio import atomic_write

# word type (EVT2: bits 31-28 of a 32-bit word; EVT3: bits 15-12 of a 16-bit word) -> name
EVT2_TYPES = {0x0: "CD_OFF", 0x1: "CD_ON", 0x8: "EVT_TIME_HIGH", 0xA: "EXT_TRIGGER",
              0xE: "OTHERS", 0xF: "CONTINUED"}
EVT3_TYPES = {0x0: "EVT_ADDR_Y", 0x2: "EVT_ADDR_X", 0x3: "VECT_BASE_X", 0x4: "VECT_12",
              0x5: "VECT_8", 0x6: "EVT_TIME_LOW", 0x7: "CONTINUED_4", 0x8: "EVT_TIME_HIGH",
              0xA: "EXT_TRIGGER", 0xE: "OTHERS", 0xF: "CONTINUED_12"}
EVT3_MAX_GAP = 1 << 24        # EVT3 time is 24 bits: a decoder sees a larger step as a wrap
HEADER_MAX = 1 << 20


def _err(src: str, msg: str, field: str) -> EventFileError:
    return EventFileError(f"{src}: {msg}", source=src, field=field)


def read_header(path) -> tuple[int, str | None, tuple[int, int] | None]:
    """(offset of the first data byte, 'evt2' / 'evt3' / other text or None, sensor or None)."""
    with open(path, "rb") as f:
        head = f.read(HEADER_MAX)
    pos, version, sensor = 0, None, None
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
    return pos, version, sensor


def _scan(path, src: str, fmt: str, offset: int) -> tuple[int, int]:
    """Refuse a cut-off word and unknown word types; (pixel events, external triggers)."""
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
    if fmt == "evt2":
        return int((kind <= 0x1).sum()), int((kind == 0xA).sum())
    bits = words & np.uint16(0x0FFF)
    v12 = bits[kind == 0x4]
    v8 = bits[kind == 0x5] & np.uint16(0xFF)
    pop = lambda v: int(np.unpackbits(v.astype(">u2").view(np.uint8)).sum())
    return int((kind == 0x2).sum()) + pop(v12) + pop(v8), int((kind == 0xA).sum())


def read_raw(path, fmt: str | None, sensor: tuple[int, int] | None):
    """(events, sensor from the header or None, notes) of an EVT2 / EVT3 `.raw` file. `fmt`
    ('evt2' / 'evt3') is needed only when the header does not name the encoding; `sensor`
    only when it has no geometry."""
    src = os.fspath(path)
    offset, version, head_sensor = read_header(path)
    if version is None:
        version = fmt
    if version not in ("evt2", "evt3"):
        what = f"encoding {version!r}" if version else "no '% evt' / '% format' header line"
        raise _err(src, f"header: {what}; EVT 2.0 and 3.0 are supported (for a file without "
                        f"a header, choose fmt='evt2' or 'evt3')", "format")
    if fmt in ("evt2", "evt3") and fmt != version:
        raise _err(src, f"header: the file is {version.upper()}, not {fmt.upper()}", "format")
    dims = head_sensor or sensor
    if dims is None:
        raise _err(src, "header: no '% geometry' line and no sensor given (sensor=(w, h), "
                        "--sensor WxH)", "sensor")
    n_pixel, n_trigger = _scan(path, src, version, offset)
    ext = need("faery.extension", path, f"reading {version.upper()} (Prophesee .raw)")
    try:
        with ext.evt.Decoder(path, dims, version) as dec:
            parts = [p["events"] for p in dec if "events" in p]
    except (RuntimeError, OSError) as exc:
        raise _err(src, f"{version.upper()} decoder: {exc}", "word") from None
    ev = _from_faery(parts)
    if len(ev) != n_pixel:
        raise _err(src, f"the decoder returned {len(ev)} pixel events, the words hold "
                        f"{n_pixel}", "count")
    return ev, head_sensor, {"external triggers skipped": n_trigger}


def _from_faery(parts) -> np.ndarray:
    if not parts:
        return make_events([], [], [], [])
    a = np.concatenate(parts)
    return make_events(a["x"], a["y"], a["t"], a["on"].astype(np.uint8))


def to_faery(ev: np.ndarray) -> np.ndarray:
    import faery
    out = np.zeros(len(ev), faery.EVENTS_DTYPE)
    out["t"], out["x"], out["y"], out["on"] = ev["t"], ev["x"], ev["y"], ev["p"] == 1
    return out


def write_raw(path, events, sensor_w: int, sensor_h: int, fmt: str) -> None:
    """An EVT2 / EVT3 `.raw` file (header with geometry and t0). EVENT records only; EVT3
    refuses steps of 2^24 µs or more between events (they would read back wrong)."""
    src = os.fspath(path)
    ev = as_events(events)
    assert not np.any(ev["kind"] != KIND_EVENT)
    if fmt == "evt3" and len(ev) > 1:
        step = np.diff(ev["t"])
        if int(step.max()) >= EVT3_MAX_GAP:
            i = int(np.argmax(step >= EVT3_MAX_GAP)) + 1
            raise EventFileError(f"{src}: record {i}: field t: a step of {int(step[i - 1])} us "
                                 f"is too long for EVT3 (its time is 24 bits: steps < 2^24 us); "
                                 f"use evt2 or .evt", source=src, record=i, field="t")
    faery = need("faery", path, f"writing {fmt.upper()} (Prophesee .raw)")
    arr = to_faery(ev)
    atomic_write(path, lambda tmp: faery.events_stream_from_array(arr, (sensor_w, sensor_h))
                 .to_file(tmp, version=fmt, zero_t0=True, file_type="evt"), to_path=True)
