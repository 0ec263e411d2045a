"""`t x y p` text with float seconds (the order and unit of the RPG / ESIM `events.txt`
files and of tonic's text exports): one EVENT per line, `#` comments and blank lines
ignored. Timestamps are converted to integer microseconds, rounded to the nearest µs (exact
for t below about 4·10⁹ s: float64 spacing there is under 0.5 µs). The form has no ADVANCE
or RESET records and no sensor size."""
from __future__ import annotations

import os
import warnings

import numpy as np

from efgcn.events.records import KIND_EVENT, EventFileError, as_events, make_events
from efgcn.fileio import atomic_write

FIELDS = ("t", "x", "y", "p")
T_MAX_S = 4e9                  # below it float64 seconds resolve 0.5 µs, so t is exact


def _first_bad_line(path, src: str) -> EventFileError | None:
    """The exact problem, line by line (only run when the fast parser refused the file)."""
    with open(path, "rb") as f:
        for no, raw in enumerate(f, 1):
            toks = raw.split(b"#", 1)[0].split()
            if not toks:
                continue
            if len(toks) != 4:
                return EventFileError(f"{src}:{no}: expected 4 fields (t x y p, t in seconds), "
                                      f"got {len(toks)}", source=src, line=no, field="fields")
            for tok, name in zip(toks, FIELDS):
                shown = tok.decode("utf-8", "backslashreplace")
                try:
                    v = float(tok)
                except ValueError:
                    return EventFileError(f"{src}:{no}: field {name} = {shown!r} is not a "
                                          f"number", source=src, line=no, field=name)
                if not np.isfinite(v) or v < 0 or (name != "t" and v != int(v)):
                    what = "a non-negative integer" if name != "t" else \
                        "a non-negative, finite number of seconds"
                    return EventFileError(f"{src}:{no}: field {name} = {shown} is not {what}",
                                          source=src, line=no, field=name)
    return None


def read_txt_seconds(path) -> np.ndarray:
    """EVENT records of a `t x y p` seconds text file (not validated against a sensor: the
    registry does that, it knows the sensor)."""
    src = os.fspath(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)          # "input contained no data"
            cols = np.loadtxt(path, dtype=np.float64, comments="#", ndmin=2)
    except ValueError as exc:
        raise _first_bad_line(path, src) or EventFileError(f"{src}: {exc}", source=src) from None
    if cols.size == 0:
        return make_events([], [], [], [])
    if cols.shape[1] != 4:
        raise _first_bad_line(path, src) or EventFileError(
            f"{src}: expected 4 fields (t x y p), got {cols.shape[1]}", source=src,
            field="fields")
    t, x, y, p = cols.T
    whole = cols[:, 1:] == np.floor(cols[:, 1:])             # x, y, p are integers
    bad = ~np.isfinite(cols).all(1) | (cols < 0).any(1) | ~whole.all(1)
    if bad.any():
        raise _first_bad_line(path, src) or EventFileError(
            f"{src}: record {int(np.argmax(bad))}: bad value", source=src)
    late = t >= T_MAX_S
    if late.any():
        i = int(np.argmax(late))
        raise EventFileError(f"{src}: record {i}: field t = {t[i]!r} s is beyond {T_MAX_S:.0e} "
                             f"s, where float seconds no longer give exact microseconds",
                             source=src, record=i, field="t")
    return make_events(x.astype(np.int64), y.astype(np.int64),
                       np.rint(t * 1e6).astype(np.uint64), p.astype(np.int64))


def write_txt_seconds(path, events) -> None:
    """`t x y p` lines, t in seconds with 6 decimals (exact µs; t < 4·10⁹ s). EVENT records
    only (the registry refuses ADVANCE / RESET records before calling this)."""
    ev = as_events(events)
    assert not np.any(ev["kind"] != KIND_EVENT)
    t = ev["t"]
    late = t >= np.uint64(T_MAX_S * 1e6)
    if late.any():
        i, src = int(np.argmax(late)), os.fspath(path)
        raise EventFileError(f"{src}: record {i}: field t = {int(t[i])} us is beyond "
                             f"{T_MAX_S:.0e} s, which t x y p seconds text cannot read back "
                             f"exactly", source=src, record=i, field="t")
    sec, us = (t // np.uint64(1_000_000)).tolist(), (t % np.uint64(1_000_000)).tolist()
    body = "".join(f"{s}.{u:06d} {x} {y} {p}\n" for s, u, x, y, p in
                   zip(sec, us, ev["x"].tolist(), ev["y"].tolist(), ev["p"].tolist()))
    atomic_write(path, "# t x y p (t in seconds)\n" + body)
