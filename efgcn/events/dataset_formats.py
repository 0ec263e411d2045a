"""The recorded data sets' own formats (moved here from efgcn.model.data, so the torch-free
package reads every format). Layouts, from the formats' own documentation:

* Prophesee `.dat` (N-Cars `*_td.dat`). Little-endian. ASCII header lines that start with
  "% " (keyword, value; `% Width` / `% Height` give the sensor when present), then one byte
  event type (Event2d 0x00 or EventCD 0x0C; external trigger 0x0E is refused) and one byte
  event size (8), then 8-byte records: `ts u32` (µs), then `w u32` with x = bits 0-13,
  y = bits 14-27, p = bits 28-31 (0 OFF, 1 ON). A file with no header at all (legacy) has no
  type/size bytes either.
* N-Caltech101 (and N-MNIST) `.bin`, 40 bits per event, most significant byte first:
  bits 39-32 x, 31-24 y, bit 23 polarity (1 ON), bits 22-0 timestamp (µs). No sensor size.
* AEDAT 1.0 / 2.0 (jAER, DVS128 chip class; CIFAR10-DVS, MNIST-DVS): header lines starting
  with '#' (the first is the version line "#!AER-DAT2.0"), then big-endian
  `(address i32, timestamp i32)` pairs (1.0: 16-bit addresses, 6 bytes per event),
  timestamps in µs. DVS128 address: bit 0 the raw polarity, bits 1-7 x_raw, bits 8-14 y_raw,
  bit 15 an external (sync) event. jAER's DVS128 extractor flips the type bit: raw polarity
  0 is an ON event (p = 1 − bit 0); external events (bit 15) and special events (bit 31) are
  not pixel events and are skipped (counted in `stats`). 3.x and 4.x are refused here (4.x is
  the `aedat4` format). Coordinates: `remap="authors"` (default) is the data set authors' axis
  remap x = 127 − y_raw, y = 127 − x_raw; "jaer" is jAER's (x = 127 − x_raw, y = y_raw, origin
  bottom left); "raw" keeps (x_raw, y_raw). The sensor is the DVS128's 128 x 128.

Readers return EVENT records in file order (validation against a sensor is the registry's
job); problems raise EventFileError naming the file and the field.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from efgcn.events.records import EventFileError, as_events, make_events
from efgcn.fileio import atomic_write

DAT_RECORD = np.dtype([("t", "<u4"), ("w", "<u4")])
DAT_EVENT2D, DAT_EVENT_CD, DAT_EXT_TRIGGER = 0x00, 0x0C, 0x0E
AEDAT_REMAPS = ("authors", "jaer", "raw")
DVS128 = (128, 128)


def _err(path, msg: str, field: str | None = None) -> EventFileError:
    src = os.fspath(path)
    return EventFileError(f"{src}: {msg}", source=src, field=field)


def _events(x, y, t, p) -> np.ndarray:
    return make_events(np.asarray(x, np.int64), np.asarray(y, np.int64),
                       np.asarray(t, np.int64), np.asarray(p, np.int64))


def _header_end(path, data: bytes, mark: bytes) -> tuple[int, list[bytes]]:
    """Offset of the first byte after the header lines that start with `mark`, and the lines."""
    pos, lines = 0, []
    while pos < len(data) and data[pos:pos + len(mark)] == mark:
        nl = data.find(b"\n", pos)
        if nl < 0:
            raise _err(path, f"header line at byte {pos} has no newline (truncated file?)",
                       "header")
        lines.append(data[pos:nl].rstrip(b"\r"))
        pos = nl + 1
    return pos, lines


def dat_header_sensor(lines: list[bytes]) -> tuple[int, int] | None:
    """(w, h) from a Prophesee header's `% Width` / `% Height` lines (or `% geometry WxH`)."""
    keys = {}
    for ln in lines:
        parts = ln[1:].decode("latin-1").split()
        if len(parts) >= 2:
            keys[parts[0].lower()] = parts[1]
    m = re.fullmatch(r"(\d+)x(\d+)", keys.get("geometry", ""))
    if m:
        return int(m.group(1)), int(m.group(2))
    if keys.get("width", "").isdigit() and keys.get("height", "").isdigit():
        return int(keys["width"]), int(keys["height"])
    return None


def read_prophesee_dat_with_sensor(path) -> tuple[np.ndarray, tuple[int, int] | None]:
    """(events, sensor from the header or None) of a Prophesee .dat file."""
    data = Path(path).read_bytes()
    pos, lines = _header_end(path, data, b"% ")
    if lines:
        if len(data) - pos < 2:
            raise _err(path, "no event type / size bytes after the header", "event type")
        ev_type, ev_size = data[pos], data[pos + 1]
        pos += 2
        if ev_type not in (DAT_EVENT2D, DAT_EVENT_CD):
            what = "external trigger" if ev_type == DAT_EXT_TRIGGER else "unknown"
            raise _err(path, f"event type {ev_type} ({what}); only Event2d (0) and EventCD (12) "
                             f"files hold pixel events", "event type")
        if ev_size != 8:
            raise _err(path, f"event size {ev_size} bytes (type {ev_type}), expected 8",
                       "event size")
    body = len(data) - pos
    if body % 8:
        raise _err(path, f"{body} data bytes is not a whole number of 8-byte events "
                         f"(truncated file?)", "record")
    rec = np.frombuffer(data, DAT_RECORD, count=body // 8, offset=pos)
    w = rec["w"].astype(np.int64)
    p = (w >> 28) & 0xF
    if np.any(p > 1):
        i = int(np.flatnonzero(p > 1)[0])
        raise _err(path, f"event {i}: polarity field {int(p[i])} (expected 0 or 1)", "p")
    ev = _events(w & 0x3FFF, (w >> 14) & 0x3FFF, rec["t"].astype(np.int64), p)
    return ev, dat_header_sensor(lines)


def read_prophesee_dat(path) -> np.ndarray:
    """Events of a Prophesee .dat file (N-Cars TD recordings)."""
    return read_prophesee_dat_with_sensor(path)[0]


def read_ncaltech_bin(path) -> np.ndarray:
    """Events of an N-Caltech101 (or N-MNIST) .bin file."""
    raw = np.fromfile(path, np.uint8)
    if raw.size % 5:
        raise _err(path, f"{raw.size} bytes is not a whole number of 5-byte events "
                         f"(truncated file?)", "record")
    r = raw.reshape(-1, 5).astype(np.int64)
    t = ((r[:, 2] & 0x7F) << 16) | (r[:, 3] << 8) | r[:, 4]
    return _events(r[:, 0], r[:, 1], t, r[:, 2] >> 7)


def read_aedat(path, remap: str = "authors", stats: dict | None = None) -> np.ndarray:
    """Events of an AEDAT 1.0 / 2.0 DVS128 file (CIFAR10-DVS, MNIST-DVS). `stats`, when a
    dict, receives the version and the number of skipped external / special events."""
    if remap not in AEDAT_REMAPS:
        raise ValueError(f"remap must be one of {AEDAT_REMAPS}")
    data = Path(path).read_bytes()
    pos, lines = _header_end(path, data, b"#")
    version = "2.0"               # no version line: the authors' loaders read 32-bit pairs
    for ln in lines:
        m = re.match(rb"#!AER-DAT(\d+(?:\.\d+)?)", ln)
        if m:
            version = m.group(1).decode()
    major = version.split(".")[0]
    if major not in ("1", "2"):
        raise _err(path, f"AEDAT version {version} is not supported (only 1.0 and 2.0 "
                         f"address/timestamp files, and 4.0 as the aedat4 format)", "version")
    body = len(data) - pos
    size = 6 if major == "1" else 8
    if body % size:
        raise _err(path, f"{body} data bytes is not a whole number of {size}-byte AEDAT "
                         f"{version} events (truncated file?)", "record")
    if major == "1":
        rec = np.frombuffer(data, np.dtype([("a", ">u2"), ("t", ">i4")]), count=body // 6,
                            offset=pos)
    else:
        rec = np.frombuffer(data, np.dtype([("a", ">u4"), ("t", ">i4")]), count=body // 8,
                            offset=pos)
    a, t = rec["a"].astype(np.int64), rec["t"].astype(np.int64)
    special = ((a >> 15) & 1).astype(bool) | ((a >> 31) & 1).astype(bool)
    if np.any(t[~special] < 0):
        i = int(np.flatnonzero(~special & (t < 0))[0])
        raise _err(path, f"event {i}: field t: negative timestamp {int(t[i])}", "t")
    if stats is not None:
        stats.update(version=version, events=int((~special).sum()),
                     skipped_special=int(special.sum()))
    a, t = a[~special], t[~special]
    xr, yr, p = (a >> 1) & 0x7F, (a >> 8) & 0x7F, 1 - (a & 1)
    if remap == "authors":
        x, y = 127 - yr, 127 - xr
    elif remap == "jaer":
        x, y = 127 - xr, yr
    else:
        x, y = xr, yr
    return _events(x, y, t, p)


def _check_fits(path, ev: np.ndarray, what: str, limits: dict) -> None:
    """Refuse records a format cannot hold: one line naming the record and the field."""
    for f, (limit, why) in limits.items():
        bad = ev[f].astype(np.uint64) >= np.uint64(limit)
        if bad.any():
            i = int(np.argmax(bad))
            src = os.fspath(path)
            raise EventFileError(f"{src}: record {i}: field {f} = {int(ev[f][i])} does not fit "
                                 f"{what} ({why})", source=src, record=i, field=f)


def write_prophesee_dat(path, ev: np.ndarray, width: int = 120, height: int = 100,
                        ev_type: int = DAT_EVENT2D) -> None:
    """Write events as a Prophesee .dat file (header, type and size bytes, records)."""
    ev = as_events(ev)
    _check_fits(path, ev, "a Prophesee .dat", {"x": (1 << 14, "x < 2^14"),
                                               "y": (1 << 14, "y < 2^14"),
                                               "t": (1 << 32, "t < 2^32 us")})
    kind = "CD" if ev_type == DAT_EVENT_CD else "Event2D"
    head = (f"% Data file containing {kind} events\n% Date 2026-01-01 00:00:00\n% Version 2\n"
            f"% Width {width}\n% Height {height}\n").encode()
    rec = np.zeros(len(ev), DAT_RECORD)
    rec["t"] = ev["t"]
    rec["w"] = (ev["x"].astype(np.uint32) | (ev["y"].astype(np.uint32) << 14)
                | (ev["p"].astype(np.uint32) << 28))
    atomic_write(path, head + bytes([ev_type, 8]) + rec.tobytes())


def write_ncaltech_bin(path, ev: np.ndarray) -> None:
    """Write events as an N-Caltech101 .bin file (5 bytes per event)."""
    ev = as_events(ev)
    _check_fits(path, ev, "an N-Caltech101 .bin", {"x": (256, "x < 256"), "y": (256, "y < 256"),
                                                   "t": (1 << 23, "t < 2^23 us")})
    t = ev["t"].astype(np.int64)
    r = np.zeros((len(ev), 5), np.uint8)
    r[:, 0], r[:, 1] = ev["x"], ev["y"]
    r[:, 2] = (ev["p"].astype(np.int64) << 7) | (t >> 16)
    r[:, 3], r[:, 4] = (t >> 8) & 0xFF, t & 0xFF
    atomic_write(path, r.tobytes())


def write_aedat(path, ev: np.ndarray, remap: str = "authors", version: str = "2.0") -> None:
    """Write events as a jAER AEDAT 1.0 or 2.0 DVS128 file (the inverse of read_aedat)."""
    ev = as_events(ev)
    _check_fits(path, ev, "a DVS128 AEDAT file", {"x": (128, "x < 128"), "y": (128, "y < 128"),
                                                  "t": (1 << 31, "t < 2^31 us")})
    x, y = ev["x"].astype(np.int64), ev["y"].astype(np.int64)
    if remap == "authors":
        xr, yr = 127 - y, 127 - x
    elif remap == "jaer":
        xr, yr = 127 - x, y
    else:
        xr, yr = x, y
    a = (yr << 8) | (xr << 1) | (1 - ev["p"].astype(np.int64))
    if version.startswith("1"):
        rec = np.zeros(len(ev), np.dtype([("a", ">u2"), ("t", ">i4")]))
    else:
        rec = np.zeros(len(ev), np.dtype([("a", ">u4"), ("t", ">i4")]))
    rec["a"], rec["t"] = a, ev["t"]
    head = (f"#!AER-DAT{version}\r\n# This is a raw AE data file - do not edit\r\n"
            f"# Data format is int32 address, int32 timestamp (8 bytes total), repeated for "
            f"each event\r\n# Timestamps tick is 1 us\r\n# AEChip: ch.unizh.ini.jaer.chip."
            f"retina.DVS128\r\n").encode()
    atomic_write(path, head + rec.tobytes())


read_aedat2 = read_aedat
write_aedat2 = write_aedat
