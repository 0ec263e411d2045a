"""numpy files: `.npy` holding one structured array, `.npz` holding either x, y, t, p
(optionally kind) members or one structured member. Fields are taken by name (tonic's
convention: `t` in integer µs; no kind means every record is an EVENT; see
`records.as_events`). An `.npz` may record the sensor as `sensor_size` ((w, h) or tonic's
(w, h, polarities)). Never unpickled (`allow_pickle=False`)."""
from __future__ import annotations

import io
import os

import numpy as np

from efgcn.events.records import EVT_RECORD_DTYPE, EventFileError, as_events
from efgcn.fileio import atomic_write


def _load(path, src: str):
    try:
        return np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise EventFileError(f"{src}: not a readable numpy file: {exc}", source=src,
                             field="file") from None


def read_npy(path):
    """(events, None, notes): an .npy file does not record the sensor."""
    src = os.fspath(path)
    arr = _load(path, src)
    if not isinstance(arr, np.ndarray):
        raise EventFileError(f"{src}: an .npz archive, not an .npy array", source=src,
                             field="file")
    return as_events(arr, src), None, {}


def read_npz(path):
    """(events, sensor or None, notes)."""
    src = os.fspath(path)
    with _load(path, src) as z:
        if not hasattr(z, "files"):
            raise EventFileError(f"{src}: an .npy array, not an .npz archive", source=src,
                                 field="file")
        names = z.files
        sensor = None
        if "sensor_size" in names:
            s = np.asarray(z["sensor_size"]).reshape(-1)
            if s.size not in (2, 3) or s.dtype.kind not in "iu":
                raise EventFileError(f"{src}: field sensor_size = {s.tolist()} is not (w, h) or "
                                     f"(w, h, p)", source=src, field="sensor_size")
            sensor = (int(s[0]), int(s[1]))
        if all(f in names for f in ("x", "y", "t", "p")):
            ev = as_events({f: z[f] for f in ("x", "y", "t", "p", "kind") if f in names}, src)
        else:
            structured = [n for n in names if z[n].dtype.names]
            if len(structured) != 1:
                raise EventFileError(
                    f"{src}: no events: expected members x, y, t, p (kind optional) or one "
                    f"structured array with those fields; members: {', '.join(names) or 'none'}",
                    source=src, field="x")
            ev = as_events(z[structured[0]], src)
    return ev, sensor, {}


def write_npy(path, events) -> None:
    """All records (kind included) as one little-endian structured array."""
    buf = io.BytesIO()
    np.save(buf, as_events(events).astype(EVT_RECORD_DTYPE))
    atomic_write(path, buf.getvalue())


def write_npz(path, events, sensor_w: int, sensor_h: int) -> None:
    """Members x, y, t, p, kind and sensor_size = (w, h), uncompressed."""
    ev = as_events(events)
    buf = io.BytesIO()
    np.savez(buf, x=ev["x"], y=ev["y"], t=ev["t"], p=ev["p"], kind=ev["kind"],
             sensor_size=np.array([sensor_w, sensor_h], np.int64))
    atomic_write(path, buf.getvalue())
