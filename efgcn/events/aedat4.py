"""AEDAT 4.0 (iniVation DV cameras and software), decoded and encoded with faery (the
`formats` extra). The first event stream of the file is read; its resolution is the sensor.
Frames, IMU samples, triggers and further event streams are not EFGCN records: they are
skipped and counted (`notes`)."""
from __future__ import annotations

import os

import numpy as np

from efgcn.events.faery_io import faery_to_file, from_faery
from efgcn.events.optional import need
from efgcn.events.records import KIND_EVENT, EventFileError, as_events


def read_aedat4(path):
    """(events, sensor, notes) of an AEDAT4 file."""
    src = os.fspath(path)
    ext = need("faery.extension", path, "reading AEDAT4")
    try:
        with ext.aedat.Decoder(path) as dec:
            tracks = [t for t in dec.tracks() if t.data_type == "events"]
            if not tracks:
                have = ", ".join(t.data_type for t in dec.tracks()) or "none"
                raise EventFileError(f"{src}: field stream: the file holds no event stream "
                                     f"(streams: {have})", source=src, field="stream")
            first = tracks[0]
            parts, skipped = [], 0
            for track, packet in dec:
                if track.id == first.id:
                    parts.append(packet)
                else:
                    skipped += 1
    except (RuntimeError, OSError) as exc:
        raise EventFileError(f"{src}: AEDAT4 decoder: {exc}", source=src, field="file") from None
    return (from_faery(parts), tuple(first.dimensions),
            {"other packets skipped (frames, IMU, triggers, other streams)": skipped})


def write_aedat4(path, events, sensor_w: int, sensor_h: int) -> None:
    """One event stream with the sensor as its resolution, LZ4 compressed. EVENT records
    only; AEDAT4 timestamps are int64, so t < 2^63."""
    src = os.fspath(path)
    ev = as_events(events)
    assert not np.any(ev["kind"] != KIND_EVENT)
    big = ev["t"] >= np.uint64(1 << 63)
    if big.any():
        i = int(np.argmax(big))
        raise EventFileError(f"{src}: record {i}: field t = {int(ev['t'][i])} does not fit "
                             f"AEDAT4 (int64 timestamps: t < 2^63 us)", source=src, record=i,
                             field="t")
    faery = need("faery", path, "writing AEDAT4")
    faery_to_file(faery, path, ev, sensor_w, sensor_h, file_type="aedat")
