"""The native binary `.evt` file (version 1): a 32-byte little-endian header and packed
14-byte records, read with a single `np.fromfile` (layout in docs/event-format.md)."""
from __future__ import annotations

import os

import numpy as np

from efgcn.events.records import (EVENT_DTYPE, EVT_HEADER, EVT_HEADER_SIZE, EVT_MAGIC,
                                  EVT_RECORD_DTYPE, EVT_VERSION, MAX_SENSOR, EventFileError,
                                  as_events, parse_sensor)
from efgcn.events.validate import validate
from efgcn.fileio import atomic_write

def write_evt(path, events, sensor_w: int, sensor_h: int) -> None:
    """Validate `events` against the sensor and write them as a version-1 .evt file."""
    ev = as_events(events)
    validate(ev, sensor_w, sensor_h, source=os.fspath(path))
    head = EVT_HEADER.pack(EVT_MAGIC, EVT_VERSION, 0, int(sensor_w), int(sensor_h), len(ev))

    def write(f):
        f.write(head)
        ev.astype(EVT_RECORD_DTYPE, copy=False).tofile(f)
    atomic_write(path, write)


def read_evt(path, sensor=None) -> tuple[np.ndarray, tuple[int, int]]:
    """(events, (w, h)) from an .evt file, validated. If `sensor` is given it must equal the
    sensor in the header."""
    src = os.fspath(path)
    want = parse_sensor(sensor)
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        head = f.read(EVT_HEADER_SIZE)
        if len(head) < EVT_HEADER_SIZE:
            raise EventFileError(f"{src}: header: file has {len(head)} bytes, an .evt header "
                                 f"needs {EVT_HEADER_SIZE}", source=src, field="header")
        magic, version, flags, w, h, count = EVT_HEADER.unpack(head)
        if magic != EVT_MAGIC:
            raise EventFileError(f"{src}: header: field magic = {magic!r} is not {EVT_MAGIC!r} "
                                 f"(not an .evt file)", source=src, field="magic")
        if version != EVT_VERSION:
            raise EventFileError(f"{src}: header: field version = {version} is not supported "
                                 f"(this reader knows version {EVT_VERSION})",
                                 source=src, field="version")
        if flags != 0:
            raise EventFileError(f"{src}: header: field flags = {flags:#x} must be 0 in "
                                 f"version {EVT_VERSION}", source=src, field="flags")
        for name, v in (("width", w), ("height", h)):
            if not 1 <= v <= MAX_SENSOR:
                raise EventFileError(f"{src}: header: field {name} = {v} must be in "
                                     f"1..{MAX_SENSOR}", source=src, field=name)
        expect = EVT_HEADER_SIZE + count * EVT_RECORD_DTYPE.itemsize
        if size != expect:
            have = (size - EVT_HEADER_SIZE) / EVT_RECORD_DTYPE.itemsize
            what = "truncated" if size < expect else "trailing bytes"
            raise EventFileError(
                f"{src}: header: field count = {count} records needs {expect} bytes, the file has "
                f"{size} ({have:g} records; {what})", source=src, field="count")
        if want is not None and want != (w, h):
            raise EventFileError(f"{src}: header: sensor {w}x{h} differs from the expected "
                                 f"{want[0]}x{want[1]}", source=src, field="sensor")
        ev = np.fromfile(f, dtype=EVT_RECORD_DTYPE, count=count)
    if len(ev) != count:   # the file changed under us
        raise EventFileError(f"{src}: read {len(ev)} of {count} records", source=src,
                             field="count")
    ev = ev.astype(EVENT_DTYPE, copy=False)
    validate(ev, w, h, source=src)
    return ev, (w, h)

