"""Event records in memory: the dtype, the record kinds, constructors and conversions.

A stream is a numpy structured array of `EVENT_DTYPE` records (t, x, y, p, kind): EVENT
records, ADVANCE records (time advances to t, no event) and RESET records (context reset).
See docs/event-format.md.
"""
from __future__ import annotations

import struct

import numpy as np

# a record's kind is its input beat's kind (one definition: the beat format)
from efgcn.golden.packing import KIND_ADVANCE, KIND_EVENT, KIND_RESET

KIND_NAMES = {KIND_EVENT: "EVENT", KIND_ADVANCE: "ADVANCE", KIND_RESET: "RESET"}

# In memory: packed (14 bytes), native byte order. On a little-endian host this is the file
# record itself, so reading an .evt file is one np.fromfile with no conversion.
EVENT_DTYPE = np.dtype([("t", "=u8"), ("x", "=u2"), ("y", "=u2"), ("p", "u1"), ("kind", "u1")])
# On disk: the same fields, explicitly little-endian, packed.
EVT_RECORD_DTYPE = np.dtype([("t", "<u8"), ("x", "<u2"), ("y", "<u2"), ("p", "u1"), ("kind", "u1")])
assert EVENT_DTYPE.itemsize == EVT_RECORD_DTYPE.itemsize == 14

EVT_MAGIC = b"EFGCNEV\0"
EVT_VERSION = 1
# magic[8], version u32, flags u32, sensor width u32, sensor height u32, record count u64
EVT_HEADER = struct.Struct("<8sIIIIQ")
EVT_HEADER_SIZE = EVT_HEADER.size
assert EVT_HEADER_SIZE == 32

MAX_SENSOR = 1 << 16           # x and y are uint16, so a sensor side is at most 65536
T_MAX = (1 << 64) - 1          # timestamps are uint64 microseconds
_FIELD_MAX = {"t": T_MAX, "x": 0xFFFF, "y": 0xFFFF, "p": 0xFF, "kind": 0xFF}
_FIELDS = ("t", "x", "y", "p", "kind")
_FIELD_ORDER = {"kind": 0, "t": 1, "x": 2, "y": 3, "p": 4}


class EventFileError(ValueError):
    """A malformed event file or stream. `source`, `line` (text, 1-based), `record` (0-based
    index) and `field` say where; the message says it too."""

    def __init__(self, message: str, *, source: str | None = None, line: int | None = None,
                 record: int | None = None, field: str | None = None):
        super().__init__(message)
        self.source, self.line, self.record, self.field = source, line, record, field


# ---------------------------------------------------------------------------------------------
# Construction
# ---------------------------------------------------------------------------------------------

def _as_uint(name: str, a, limit: int) -> np.ndarray:
    """An integer array in 0..limit, or an error; never a silent wrap or truncation."""
    arr = np.asarray(a)
    if not isinstance(a, np.ndarray) and arr.dtype.kind == "f":
        arr = np.array(a, dtype=object)      # e.g. [2**64 - 1, 5] becomes float64 otherwise
    if arr.dtype.kind == "b":
        return arr.astype(np.uint64)
    if arr.dtype.kind == "O":
        vals = arr.ravel().tolist()
        if not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in vals):
            raise TypeError(f"field {name}: values must be integers")
        if vals and (min(vals) < 0 or max(vals) > limit):
            raise ValueError(f"field {name}: values must be in 0..{limit}")
        return np.array(vals, dtype=np.uint64).reshape(arr.shape)
    if arr.dtype.kind not in "iu":
        raise TypeError(f"field {name}: values must be integers, got dtype {arr.dtype}")
    if arr.size:
        lo, hi = int(arr.min()), int(arr.max())
        if lo < 0 or hi > limit:
            raise ValueError(f"field {name}: values must be in 0..{limit}, got {lo}..{hi}")
    return arr


def make_events(x, y, t, p) -> np.ndarray:
    """EVENT records from equal-length (or broadcastable) integer arrays, in the order given
    (the text order x y t p). Values that do not fit the field raise; nothing else is checked
    here (use `validate` for the sensor, polarity and time order)."""
    cols = {"x": _as_uint("x", x, 0xFFFF), "y": _as_uint("y", y, 0xFFFF),
            "t": _as_uint("t", t, T_MAX), "p": _as_uint("p", p, 0xFF)}
    b = np.broadcast_arrays(*cols.values())
    out = np.zeros(b[0].size, EVENT_DTYPE)
    for name, col in zip(cols, b):
        out[name] = col.ravel()
    out["kind"] = KIND_EVENT
    return out


def advance(t: int) -> np.ndarray:
    """One ADVANCE record: time advances to t (µs), no event."""
    t = int(t)
    if not 0 <= t <= T_MAX:
        raise ValueError(f"advance: t = {t} must be in 0..{T_MAX}")
    out = np.zeros(1, EVENT_DTYPE)
    out["t"], out["kind"] = t, KIND_ADVANCE
    return out


def reset() -> np.ndarray:
    """One RESET record (context reset; all other fields 0)."""
    out = np.zeros(1, EVENT_DTYPE)
    out["kind"] = KIND_RESET
    return out


def as_events(a, source: str | None = None) -> np.ndarray:
    """`a` as a 1-D EVENT_DTYPE array. Accepted, converted by field name:

    * any structured array with the fields x, y, t, p and optionally kind (without kind every
      record is an EVENT: the tonic / numpy convention of `t` in integer microseconds);
    * a mapping of equal-length arrays with those keys (e.g. a dict, an `np.load` of an .npz).

    t, x, y, kind must be integers; p may be integer or bool. Values that do not fit the field
    (negative, too large, float timestamps) raise EventFileError naming `source` and the field;
    the sensor, polarity and time order are `validate`'s job. Returns `a` itself when already
    right."""
    if isinstance(a, np.ndarray) and a.dtype == EVENT_DTYPE and a.ndim == 1:
        return a
    where = f"{source}: " if source else ""
    if hasattr(a, "keys") and not isinstance(a, np.ndarray):
        names = tuple(a.keys())
        cols = {f: np.asarray(a[f]).reshape(-1) for f in _FIELDS if f in names}
        desc = f"keys {', '.join(map(str, names)) or '(none)'}"
    else:
        arr = np.asarray(a)
        cols = {f: arr[f].reshape(-1) for f in _FIELDS if f in (arr.dtype.names or ())}
        desc = f"dtype {arr.dtype}"
    missing = [f for f in ("x", "y", "t", "p") if f not in cols]
    if missing:
        raise EventFileError(f"{where}not an event array: {desc} lacks field(s) "
                             f"{', '.join(missing)} (kind is optional)",
                             source=source, field=missing[0])
    n = cols["t"].size
    for f, col in cols.items():
        if col.size != n:
            raise EventFileError(f"{where}field {f} has {col.size} values, field t has {n}",
                                 source=source, field=f)
    out = np.zeros(n, EVENT_DTYPE)
    for f, col in cols.items():
        try:
            out[f] = _as_uint(f, col, _FIELD_MAX[f])
        except (TypeError, ValueError) as exc:
            raise EventFileError(f"{where}{exc}", source=source, field=f) from None
    if "kind" not in cols:
        out["kind"] = KIND_EVENT
    return out


def concat(*parts) -> np.ndarray:
    """Streams (arrays, or results of make_events/advance/reset) one after the other."""
    if not parts:
        return np.zeros(0, EVENT_DTYPE)
    return np.concatenate([as_events(p) for p in parts])


# ---------------------------------------------------------------------------------------------
# Sensor
# ---------------------------------------------------------------------------------------------

def _check_sensor(w, h, source: str = "<sensor>") -> tuple[int, int]:
    for name, v in (("width", w), ("height", h)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise EventFileError(f"{source}: sensor {name} {v!r} must be an integer",
                                 source=source, field=f"sensor {name}")
        if not 1 <= int(v) <= MAX_SENSOR:
            raise EventFileError(f"{source}: sensor {name} {v} must be in 1..{MAX_SENSOR}",
                                 source=source, field=f"sensor {name}")
    return int(w), int(h)


def parse_sensor(sensor) -> tuple[int, int] | None:
    """(w, h) from None, a (w, h) pair, a 'WxH' string or anything with sensor_w/sensor_h
    (an efgcn.config.Config)."""
    if sensor is None:
        return None
    if hasattr(sensor, "sensor_w") and hasattr(sensor, "sensor_h"):
        return _check_sensor(sensor.sensor_w, sensor.sensor_h)
    if isinstance(sensor, str):
        parts = sensor.lower().split("x")
        if len(parts) != 2 or not all(s.strip().isdigit() for s in parts):
            raise EventFileError(f"sensor {sensor!r} must be written WxH, e.g. 128x128")
        return _check_sensor(int(parts[0]), int(parts[1]))
    try:
        w, h = sensor
    except (TypeError, ValueError):
        raise EventFileError(f"sensor {sensor!r} must be (width, height) or 'WxH'") from None
    return _check_sensor(w, h)



def summary(events) -> dict:
    """Counts per kind and polarity, segments (runs between RESETs holding a timed record),
    first/last timed timestamp and the time span (sum over segments of last - first)."""
    ev = as_events(events)
    kind = ev["kind"]
    is_ev = kind == KIND_EVENT
    timed = np.flatnonzero(is_ev | (kind == KIND_ADVANCE))
    out = {"records": int(len(ev)), "events": int(is_ev.sum()),
           "advances": int((kind == KIND_ADVANCE).sum()), "resets": int((kind == KIND_RESET).sum()),
           "on": int((is_ev & (ev["p"] == 1)).sum()), "off": int((is_ev & (ev["p"] == 0)).sum()),
           "segments": 0, "first_t": None, "last_t": None, "span_us": 0}
    if timed.size:
        seg = np.cumsum(kind == KIND_RESET)[timed]
        t = ev["t"][timed]
        first = np.flatnonzero(np.diff(seg, prepend=seg[0] - 1))
        last = np.concatenate((first[1:] - 1, [seg.size - 1]))
        out.update(segments=int(first.size), first_t=int(t[0]), last_t=int(t[-1]),
                   span_us=int((t[last] - t[first]).sum()))
    return out

