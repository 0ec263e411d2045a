"""Validation of event streams: the first problem, by position, raises one EventFileError that
names the file, the line or record, and the field (rules in docs/event-format.md)."""
from __future__ import annotations

import os

import numpy as np

from efgcn.events.records import (KIND_ADVANCE, KIND_EVENT, KIND_RESET, _FIELD_ORDER,
                                  EventFileError, _check_sensor, as_events)

def _first(mask: np.ndarray) -> int | None:
    if mask.size == 0:
        return None
    i = int(np.argmax(mask))
    return i if mask[i] else None


def _first_problem(t, x, y, p, kind, w: int, h: int, prev_t):
    """The first bad record of a block of integer columns, given the last timed timestamp
    before the block (`prev_t`, None at a segment start).

    Returns (problem, state): problem is None or (index, field, message, prev_index) where
    prev_index is the index in the block (-1 = before it) of the timestamp it went back from;
    state is the last timed timestamp after the block, or None at a segment start.
    Checks per record, in this order: kind, t, x, y, p. Written for speed: a block of plain
    EVENT records costs a handful of reductions."""
    n = len(kind)
    if n == 0:
        return None, prev_t
    kmax = int(kind.max())
    cand = []   # (index, order, field, message builder, prev index)

    def add(i, order, field, msg, prev=None):
        cand.append((int(i), order, field, msg, prev))

    if kmax > KIND_RESET:
        i = _first(kind > KIND_RESET)
        add(i, 0, "kind", lambda i: f"field kind = {int(kind[i])} is not a known kind "
                                    f"(0 = EVENT, 1 = ADVANCE, 2 = RESET)")
    timed = None if kmax == KIND_EVENT else kind <= KIND_ADVANCE
    is_ev = None if kmax == KIND_EVENT else kind == KIND_EVENT
    # Timestamps: non-decreasing over EVENT/ADVANCE records between RESETs. The timed record
    # before a timed record of the same segment is the record just before it (a RESET between
    # them starts a new segment; an unknown kind between them is itself reported first).
    if n > 1:
        back = t[1:] < t[:-1]
        if timed is not None:
            back &= timed[1:] & timed[:-1]
        j = _first(back)
        if j is not None:
            add(j + 1, 1, "t", lambda i: f"field t: timestamp {int(t[i])} goes backwards "
                                         f"(previous {int(t[i - 1])}{{prev}})", j)
    if prev_t is not None and (timed is None or timed[0]) and int(t[0]) < prev_t:
        add(0, 1, "t", lambda i: f"field t: timestamp {int(t[0])} goes backwards "
                                 f"(previous {prev_t}{{prev}})", -1)
    # EVENT records: inside the sensor, polarity 0/1 (the maximum rules most blocks out)
    for order, f, col, limit, what in ((2, "x", x, w, f"outside the sensor width {w}"),
                                       (3, "y", y, h, f"outside the sensor height {h}")):
        if int(col.max()) >= limit:
            bad = col >= limit
            if is_ev is not None:
                bad &= is_ev
            i = _first(bad)
            if i is not None:
                add(i, order, f, lambda i, f=f, col=col, what=what:
                    f"field {f} = {int(col[i])} {what}")
    if int(p.max()) > 1:
        bad = p > 1
        if is_ev is not None:
            bad &= is_ev
        i = _first(bad)
        if i is not None:
            add(i, 4, "p", lambda i: f"field p: polarity {int(p[i])} not in {{0, 1}}")
    # ADVANCE records: x = y = p = 0; RESET records: t = x = y = p = 0
    if kmax >= KIND_ADVANCE:
        for k, name, fields in ((KIND_ADVANCE, "an ADVANCE", ("x", "y", "p")),
                                (KIND_RESET, "a RESET", ("t", "x", "y", "p"))):
            idx = np.flatnonzero(kind == k)
            if not idx.size:
                continue
            for f in fields:
                col = {"t": t, "x": x, "y": y, "p": p}[f]
                j = _first(col[idx] != 0)
                if j is not None:
                    add(idx[j], _FIELD_ORDER[f], f, lambda i, f=f, col=col, name=name:
                        f"field {f} = {int(col[i])} must be 0 in {name} record")
    # the last timed timestamp after the block, None when a RESET follows it
    if timed is None:
        state = int(t[-1])
    else:
        lt = n - 1 - int(np.argmax(timed[::-1])) if timed.any() else -1
        rs = kind == KIND_RESET
        lr = n - 1 - int(np.argmax(rs[::-1])) if rs.any() else -1
        state = int(t[lt]) if lt > lr else (None if lr >= 0 else prev_t)
    if not cand:
        return None, state
    i, _, field, msg, prev = min(cand, key=lambda c: (c[0], c[1]))
    return (i, field, msg(i), prev), state



def _raise_at(problem, source: str, lines=None, prev_loc: str = ""):
    """Raise the EventFileError for a _first_problem result: at a line when `lines` (one
    1-based line number per record) is given, else at a record index. `prev_loc` names the
    previous timestamp's place when it lies before the block."""
    i, field, msg, prev_i = problem
    if lines is not None:
        line = int(lines[i])
        where, kw = f"{source}:{line}", {"line": line}
        here = (lambda j: f" at line {int(lines[j])}")
    else:
        where, kw = f"{source}: record {i}", {"record": i}
        here = (lambda j: f" at record {j}")
    prev = "" if prev_i is None else (prev_loc if prev_i < 0 else here(prev_i))
    raise EventFileError(f"{where}: {msg.replace('{prev}', prev)}", source=source, field=field,
                         **kw)


def validate(events, sensor_w: int, sensor_h: int, source: str = "<events>", *,
             lines=None) -> None:
    """Raise EventFileError for the first problem (by position) in a stream, else return None.

    Rules (docs/event-format.md): kind in {EVENT, ADVANCE, RESET}; EVENT: x < sensor_w,
    y < sensor_h, p in {0, 1}; ADVANCE: x = y = p = 0; RESET: t = x = y = p = 0; t of
    EVENT/ADVANCE records non-decreasing between RESETs. `lines` (1-based line numbers, one per
    record) makes the messages name lines instead of record indices."""
    source = os.fspath(source)
    w, h = _check_sensor(sensor_w, sensor_h, source)
    try:
        arr = as_events(events)
    except (TypeError, ValueError) as exc:
        raise EventFileError(f"{source}: {exc}", source=source) from None
    if lines is not None and len(lines) != len(arr):
        raise ValueError(f"validate: {len(lines)} line numbers for {len(arr)} records")
    problem, _ = _first_problem(arr["t"], arr["x"], arr["y"], arr["p"], arr["kind"], w, h, None)
    if problem is not None:
        _raise_at(problem, source, lines)
