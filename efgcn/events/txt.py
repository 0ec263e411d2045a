"""The native text file: `x y t p` lines (t in integer µs), `advance <t>`, `reset`, `#`
comments. Parsed in vectorised blocks; a block with a problem is re-read line by line to
name the exact line (grammar in docs/event-format.md)."""
from __future__ import annotations

import os

import numpy as np

from efgcn.events.records import (EVENT_DTYPE, KIND_ADVANCE, KIND_EVENT, KIND_RESET, T_MAX,
                                  EventFileError, _check_sensor, as_events)
from efgcn.events.validate import _first_problem, _raise_at, validate
from efgcn.fileio import atomic_write

_TXT_CHUNK = 8 << 20           # bytes of text parsed per vectorised step
_POW10 = np.array([10 ** k for k in range(20)], dtype=np.uint64)
_POW10_GE = _POW10[1:]                # 10, 100, ... 10**19: thresholds for digit counts
_T_MAX_TEXT = str(T_MAX).encode()
_TXT_FIELDS = ("x", "y", "t", "p")


def _ndigits(v: np.ndarray) -> np.ndarray:
    return 1 + np.searchsorted(_POW10_GE, v.astype(np.uint64, copy=False), side="right")


def _digits_into(rows: np.ndarray, end: int, v: np.ndarray, width: int) -> None:
    """Write the `width` low decimal digits of v right-aligned into rows[end-width+1:end+1]
    (leading zeros included; the caller masks them out)."""
    if width <= 9 or int(v.max(initial=0)) < 1 << 32:
        r = v.astype(np.uint32)
        for k in range(width):
            r, d = np.divmod(r, np.uint32(10))
            rows[end - k] = d
        return
    # wide values: limbs of 9 digits, so the digit loop runs on uint32
    v = v.astype(np.uint64)
    for base in range(0, width, 9):
        v, limb = np.divmod(v, np.uint64(10 ** 9))
        _digits_into(rows, end - base, limb.astype(np.uint32), min(9, width - base))


def _format_txt(ev: np.ndarray) -> bytes:
    """Text lines for validated records, vectorised: every record is rendered into a fixed-width
    row (prefix, x, y, t, p right-aligned, separators, newline) and the bytes that belong to its
    line are kept. Same bytes as the obvious Python loop (tests check it)."""
    n = len(ev)
    if n == 0:
        return b""
    kind = ev["kind"]
    is_ev, is_adv, is_rst = kind == KIND_EVENT, kind == KIND_ADVANCE, kind == KIND_RESET
    t = ev["t"]
    nd = {"x": _ndigits(ev["x"]), "y": _ndigits(ev["y"]), "t": _ndigits(t), "p": _ndigits(ev["p"])}
    wid = {f: int(nd[f].max()) for f in nd}
    pre = 8 if is_adv.any() else (5 if is_rst.any() else 0)
    # row layout: [prefix pre][x][ ][y][ ][t][ ][p][\n]
    ox = pre
    oy = ox + wid["x"] + 1
    ot = oy + wid["y"] + 1
    op = ot + wid["t"] + 1
    W = op + wid["p"] + 1
    rows = np.zeros((W, n), np.uint8)    # slot-major: every write below is contiguous
    keep = np.zeros((W, n), bool)
    for f, off in (("x", ox), ("y", oy), ("t", ot), ("p", op)):
        end = off + wid[f] - 1
        _digits_into(rows, end, ev[f], wid[f])
        live = is_ev if f != "t" else (is_ev | is_adv)
        for k in range(wid[f]):
            keep[end - k] = live & (nd[f] > k)
    rows += np.uint8(48)
    for off in (oy - 1, ot - 1, op - 1):            # separators of EVENT lines
        rows[off] = 32
        keep[off] = is_ev
    rows[W - 1] = 10
    keep[W - 1] = True
    for word, mask in ((b"advance ", is_adv), (b"reset", is_rst)):
        for c, ch in enumerate(word):
            if c < pre:
                rows[c, mask] = ch
                keep[c] |= mask
    return rows.T[keep.T].tobytes()


def write_txt(path, events, sensor_w: int, sensor_h: int, *, comment: bool = True) -> None:
    """Validate `events` and write them as text: `x y t p`, `advance <t>`, `reset`. A first
    comment line records the sensor for people (readers ignore it; they are given the sensor)."""
    ev = as_events(events)
    validate(ev, sensor_w, sensor_h, source=os.fspath(path))
    head = (f"# EFGCN events: x y t p (t in us); sensor {int(sensor_w)}x{int(sensor_h)}; "
            f"{len(ev)} records\n".encode() if comment else b"")
    body = _format_txt(ev)

    def write(f):
        f.write(head)
        f.write(body)
    atomic_write(path, write)


class _Syntax(Exception):
    """A syntax problem at a line (raised only inside the text parser)."""

    def __init__(self, line: int, field: str | None, msg: str):
        super().__init__(msg)
        self.line, self.field, self.msg = line, field, msg


def _uint_token(tok: bytes, field: str, line: int) -> int:
    if tok.isdigit():
        v = int(tok)
        if v > T_MAX:
            raise _Syntax(line, field, f"field {field} = {v} does not fit in 64 bits "
                                       f"(max {T_MAX})")
        return v
    shown = tok.decode("utf-8", "backslashreplace")
    if tok[:1] == b"-" and tok[1:].isdigit():
        raise _Syntax(line, field, f"field {field} = {shown} is negative")
    raise _Syntax(line, field, f"field {field} = {shown!r} is not an integer")


def _parse_line(raw: bytes, line: int):
    """(kind, t, x, y, p) for one line, None for a blank or comment line, or _Syntax."""
    toks = raw.split(b"#", 1)[0].split()
    if not toks:
        return None
    word = toks[0]
    if word == b"advance":
        if len(toks) != 2:
            raise _Syntax(line, "t", f"control line 'advance' takes one value (field t), got "
                                     f"{len(toks) - 1}")
        return KIND_ADVANCE, _uint_token(toks[1], "t", line), 0, 0, 0
    if word == b"reset":
        if len(toks) != 1:
            raise _Syntax(line, "kind", f"control line 'reset' takes no values, got "
                                        f"{len(toks) - 1}")
        return KIND_RESET, 0, 0, 0, 0
    if word[:1].isalpha():
        shown = word.decode("utf-8", "backslashreplace")
        raise _Syntax(line, "kind", f"unknown control word {shown!r} (expected 'advance <t>', "
                                    f"'reset' or the 4 fields x y t p)")
    if len(toks) != 4:
        raise _Syntax(line, "fields", f"expected 4 fields (x y t p), got {len(toks)}")
    x, y, t, p = (_uint_token(tok, f, line) for tok, f in zip(toks, _TXT_FIELDS))
    return KIND_EVENT, t, x, y, p


def _parse_slow(data: bytes, line0: int):
    """Reference parser, line by line. Returns (columns, syntax problem or None): the columns
    of the records before the first syntax problem."""
    recs, err = [], None
    for i, raw in enumerate(data.split(b"\n")):
        try:
            r = _parse_line(raw, line0 + i + 1)
        except _Syntax as e:
            err = e
            break
        if r is not None:
            recs.append((line0 + i + 1, *r))
    return _columns(recs), err


def _columns(recs) -> dict:
    if not recs:
        return {"line": np.zeros(0, np.int64), "kind": np.zeros(0, np.uint8),
                **{f: np.zeros(0, np.uint64) for f in ("t", "x", "y", "p")}}
    line, kind, t, x, y, p = zip(*recs)
    return {"line": np.array(line, np.int64), "kind": np.array(kind, np.uint8),
            "t": np.array(t, np.uint64), "x": np.array(x, np.uint64),
            "y": np.array(y, np.uint64), "p": np.array(p, np.uint64)}


def _token_values(buf: np.ndarray, s: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Values of the digit runs buf[s:e] (each at most 20 digits and below 2**64), by Horner's
    rule over the digit places, right-aligned (exact in uint64)."""
    v = np.zeros(s.size, np.uint64)
    if not s.size:
        return v
    lens = e - s
    lo, hi = int(lens.min()), int(lens.max())
    for k in range(hi, 0, -1):               # k-th digit from the right
        d = buf[np.maximum(e - k, 0)] - np.uint8(48)
        if k > lo:
            d = np.where(lens >= k, d, np.uint8(0))
        v *= np.uint64(10)
        v += d
    return v


def _parse_fast(data: bytes, line0: int):
    """Vectorised parser for a block of whole lines. Returns the columns, or None when the
    block has any syntax problem (the caller then asks _parse_slow for the exact one)."""
    buf = np.frombuffer(data, np.uint8)
    n = buf.size
    nl = np.flatnonzero(buf == 10)
    n_lines = nl.size + (1 if n and buf[-1] != 10 else 0)
    nl_end = np.append(nl, n)                    # end of every line (the last may lack \n)
    digit = (buf - np.uint8(48)) < 10
    other = ~(digit | (buf == 32) | ((buf - np.uint8(9)) < 5))     # not digit, not white space
    hashes = np.flatnonzero(buf == 35)
    if hashes.size:                              # comments run from the first # to the end of line
        eol = nl_end[np.searchsorted(nl, hashes)]
        eol, first = np.unique(eol, return_index=True)
        mark = np.zeros(n + 1, np.int8)
        mark[hashes[first]] = 1
        mark[eol] = -1
        in_comment = np.cumsum(mark[:-1], dtype=np.int8).view(bool)
        digit &= ~in_comment
        other &= ~in_comment
    is_ctrl = np.zeros(n_lines, bool)
    ctrl_kind = np.zeros(n_lines, np.uint8)
    oth = np.flatnonzero(other)
    if oth.size:                                 # only control lines may hold other bytes
        starts = np.concatenate(([0], nl + 1))
        for ln in np.unique(np.searchsorted(nl, oth)).tolist():
            toks = data[int(starts[ln]):int(nl_end[ln])].split(b"#", 1)[0].split()
            if len(toks) == 2 and toks[0] == b"advance" and toks[1].isdigit():
                ctrl_kind[ln] = KIND_ADVANCE
            elif toks == [b"reset"]:
                ctrl_kind[ln] = KIND_RESET
            else:
                return None
            is_ctrl[ln] = True
    edges = np.flatnonzero(np.diff(digit.view(np.int8), prepend=np.int8(0), append=np.int8(0)))
    tok_s, tok_e = edges[0::2], edges[1::2]      # digit runs [s, e)
    lens = tok_e - tok_s
    before = np.searchsorted(tok_s, nl)          # tokens before each newline
    line_first = np.concatenate(([0], before))[:n_lines]
    ntok = np.diff(np.concatenate(([0], before, [tok_s.size])))[:n_lines]
    want = np.where(is_ctrl, np.where(ctrl_kind == KIND_ADVANCE, 1, 0), 4)
    if np.any((ntok != want) & ((ntok != 0) | is_ctrl)):
        return None
    if lens.size and int(lens.max()) >= 20:
        if int(lens.max()) > 20:
            return None
        for s in tok_s[lens == 20].tolist():
            if data[s:s + 20] > _T_MAX_TEXT:
                return None
    rec_line = np.flatnonzero((ntok > 0) | is_ctrl)      # one record per such line, in order
    kind = np.where(is_ctrl[rec_line], ctrl_kind[rec_line], KIND_EVENT).astype(np.uint8)
    first_tok = line_first[rec_line]
    nrec = rec_line.size
    ev = kind == KIND_EVENT
    all_ev = bool(ev.all())
    ft = first_tok if all_ev else first_tok[ev]
    cols = {}
    for j, f in enumerate(_TXT_FIELDS):
        idx = ft + j
        v = _token_values(buf, tok_s[idx], tok_e[idx])
        if all_ev:
            cols[f] = v
        else:
            cols[f] = np.zeros(nrec, np.uint64)
            cols[f][ev] = v
    if not all_ev:
        adv = kind == KIND_ADVANCE
        idx = first_tok[adv]
        cols["t"][adv] = _token_values(buf, tok_s[idx], tok_e[idx])
    return {"line": rec_line.astype(np.int64) + line0 + 1, "kind": kind, **cols}


def _txt_blocks(f, chunk: int):
    """Blocks of whole lines: (bytes, number of lines before the block)."""
    line0, rest = 0, b""
    while True:
        data = f.read(chunk)
        if not data:
            if rest:
                yield rest, line0
            return
        data = rest + data
        cut = data.rfind(b"\n")
        if cut < 0:
            rest = data
            continue
        block, rest = data[:cut + 1], data[cut + 1:]
        yield block, line0
        line0 += block.count(b"\n")


def _read_txt_blocks(f, src: str, w: int, h: int, chunk: int, fast: bool) -> np.ndarray:
    parts, prev_t, prev_line = [], None, None
    for block, line0 in _txt_blocks(f, chunk):
        cols = _parse_fast(block, line0) if fast else None
        err = None
        if cols is None:
            cols, err = _parse_slow(block, line0)
        problem, state = _first_problem(cols["t"], cols["x"], cols["y"], cols["p"], cols["kind"],
                                        w, h, prev_t)
        if problem is not None:
            _raise_at(problem, src, cols["line"],
                      prev_loc=f" at line {prev_line}" if prev_line is not None else "")
        if err is not None:
            raise EventFileError(f"{src}:{err.line}: {err.msg}", source=src, line=err.line,
                                 field=err.field)
        kind = cols["kind"]
        timed = np.flatnonzero((kind == KIND_EVENT) | (kind == KIND_ADVANCE))
        if state is not None and timed.size:
            prev_line = int(cols["line"][timed[-1]])
        prev_t = state
        ev = np.empty(kind.size, EVENT_DTYPE)
        for f_ in ("t", "x", "y", "p", "kind"):
            ev[f_] = cols[f_]
        parts.append(ev)
    return np.concatenate(parts) if parts else np.zeros(0, EVENT_DTYPE)


def read_txt(path, sensor_w: int, sensor_h: int, *, _chunk: int = _TXT_CHUNK,
             _fast: bool = True) -> np.ndarray:
    """Events from a text file, validated against the sensor (text files do not carry it)."""
    src = os.fspath(path)
    w, h = _check_sensor(sensor_w, sensor_h, src)
    with open(path, "rb") as f:
        return _read_txt_blocks(f, src, w, h, _chunk, _fast)

