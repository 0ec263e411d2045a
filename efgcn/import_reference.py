"""Import a model trained in the authors' repository into an ordinary bundle
(docs/import-reference.md).

Inputs (formats: docs/import-reference.md):
* `CONFIG_DIR/conv2_param.mem` .. `conv5_param.mem`: one hex number per line and output neuron;
  MSB -> LSB the weight codes of inputs D+2 (dt), D+1 (dy), D (dx), D-1 .. 0 (features), 8 bits
  each, then the int32 bias in the low 32 bits; leading zero digits may be missing.
  Effective weight = code - ZPW (per layer).
* `CONFIG_DIR/reference-constants.json` (or `constants=`): the per-layer numbers that the
  authors keep in top.sv (ZP out, M with shift 32, position codes S, ZPW, polarity codes) and
  conv1's signed weights and biases (or conv1_param.mem plus its ZPW).
* HEAD_FILE: integer head weights, one row per head input, one column per class.

Integer contract: ours saturates (contracts §5), the authors' hardware wraps mod 2^b. The two
agree on every message whose requantised value lies in [0, 2^b - 1]. `wrap_check` bounds that
value over every input the layer can receive (exact for conv1, box-tight for conv2..5) and
names the neurons that could leave the range; `audit_wrap` counts the messages that actually do
on a golden run. The import never changes the contract: the bundle runs our arithmetic.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import re
from pathlib import Path

import numpy as np

from efgcn.config import ADJ_SELF_BIT, EDGE_OFFSETS, Config, adj_offset, get_config
from efgcn.golden.quant import (HEAD_FORMS, INT32_MAX, INT32_MIN, HeadParams, LayerParams,
                                QuantParams, head_in_dim)

CONSTANTS_FORMAT = "efgcn-reference-constants"
CONSTANTS_VERSION = 1
CONSTANTS_NAME = "reference-constants.json"
WEIGHT_FIELD_BITS = 8            # every shipped .mem uses 8-bit weight fields (6-bit config too)
SHIFT = 32                       # their requantisation always shifts by 32
FORM_ALIASES = {"max4": "max4", "paper": "max4", "concat4": "concat4", "demo": "concat4"}


class ReferenceImportError(ValueError):
    """A problem with the authors' files (message names the file and line)."""


# ---------------------------------------------------------------------------------------------
# Numbers
# ---------------------------------------------------------------------------------------------
_SV = re.compile(r"^([+-]?)(?:(\d*)'([sS]?)([hHdDbBoO])([0-9a-fA-F]+)|0[xX]([0-9a-fA-F]+)|(\d+))$")
_BASE = {"h": 16, "d": 10, "b": 2, "o": 8}


def parse_int(v, what: str) -> int:
    """An integer from JSON: a number, or a string "0x..", decimal, or an SV literal such as
    "32'hFFFFFEA7", "-9'd13", "9'sh1F3". A sized literal of width w is read as w-bit two's
    complement (every target in top.sv is signed), then the leading sign applies."""
    if isinstance(v, bool) or not isinstance(v, (int, str)):
        raise ReferenceImportError(f"{what}: {v!r} is not an integer")
    if isinstance(v, int):
        return v
    m = _SV.match(v.strip().replace("_", ""))
    if not m:
        raise ReferenceImportError(f"{what}: cannot read {v!r} as an integer")
    sign = -1 if m[1] == "-" else 1
    if m[5] is not None:
        base = _BASE[m[4].lower()]
        try:
            val = int(m[5], base)
        except ValueError:
            raise ReferenceImportError(f"{what}: {v!r} has digits outside base {base}") from None
        if m[2]:
            w = int(m[2])
            if not 1 <= w <= 64 or val >= 1 << w:
                raise ReferenceImportError(f"{what}: {v!r} does not fit its width {w}")
            if val >= 1 << (w - 1):
                val -= 1 << w
        return sign * val
    return sign * int(m[6] if m[6] is not None else m[7], 16 if m[6] is not None else 10)


def bias32(v: int, what: str) -> int:
    """A bias as int32: values in [2^31, 2^32) are the low 32 bits of a negative number."""
    if 1 << 31 <= v < 1 << 32:
        v -= 1 << 32
    if not INT32_MIN <= v <= INT32_MAX:
        raise ReferenceImportError(f"{what}: bias {v} does not fit 32 bits")
    return v


# ---------------------------------------------------------------------------------------------
# .mem files
# ---------------------------------------------------------------------------------------------
@dataclasses.dataclass
class MemLayer:
    codes: np.ndarray            # int64 [OD, D+3] raw unsigned weight codes, our input order
    bias: np.ndarray             # int64 [OD]
    short_lines: int             # lines written with leading zero digits omitted


def read_mem_lines(text: str, width_bits: int, name: str) -> tuple[list[int], int]:
    """The numbers of a $readmemh file (one per line; `//` comments, blank lines and `_`
    allowed; `@address` is not). Returns (values, number of lines shorter than full width)."""
    digits = -(-width_bits // 4)
    vals, short = [], 0
    for no, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("//", 1)[0].strip().replace("_", "")
        if not line:
            continue
        if line.startswith("@"):
            raise ReferenceImportError(f"{name}:{no}: address records (@...) are not supported")
        if len(line.split()) != 1 or not re.fullmatch(r"[0-9a-fA-F]+", line):
            raise ReferenceImportError(f"{name}:{no}: not one hex number: {raw.strip()!r}")
        v = int(line, 16)
        if v >> width_bits:
            raise ReferenceImportError(f"{name}:{no}: {len(line)} hex digits, more than the "
                                       f"{width_bits} bits ({digits} digits) of this layer's lines")
        short += len(line) < digits
        vals.append(v)
    return vals, short


def decode_line(v: int, d_in: int) -> tuple[list[int], int]:
    """One line -> (weight codes in our order: features 0..D-1, dx, dy, dt; signed bias)."""
    bias = v & 0xFFFFFFFF
    bias = bias - (1 << 32) if bias >> 31 else bias
    codes = [(v >> (32 + WEIGHT_FIELD_BITS * k)) & ((1 << WEIGHT_FIELD_BITS) - 1)
             for k in range(d_in + 3)]
    return codes, bias


def read_mem(path: Path, d_in: int, d_out: int) -> MemLayer:
    width = (d_in + 3) * WEIGHT_FIELD_BITS + 32
    vals, short = read_mem_lines(Path(path).read_text(), width, str(path))
    if len(vals) != d_out:
        raise ReferenceImportError(f"{path}: {len(vals)} lines, the configuration's layer has "
                                   f"{d_out} output neurons ({d_in}+3 inputs, {width // 4} hex "
                                   f"digits a line)")
    rows = [decode_line(v, d_in) for v in vals]
    return MemLayer(np.array([r[0] for r in rows], np.int64),
                    np.array([r[1] for r in rows], np.int64), short)


# ---------------------------------------------------------------------------------------------
# Constants file
# ---------------------------------------------------------------------------------------------
def _get(d: dict, key: str, what: str, default=...):
    if key in d:
        return d[key]
    if default is ...:
        raise ReferenceImportError(f"{what}: missing {key!r}")
    return default


def _pol_code(spec, s1: int, what: str) -> tuple[tuple[int, int], str]:
    if spec == "pm1":
        return (-s1, s1), "pm1"
    if spec == "01":
        return (0, s1), "01"
    if isinstance(spec, str) and "," in spec:
        spec = spec.split(",")
    if isinstance(spec, list) and len(spec) == 2:
        code = tuple(parse_int(v, f"{what}[{i}]") for i, v in enumerate(spec))
        name = "pm1" if code == (-s1, s1) else "01" if code == (0, s1) else "custom"
        return code, name
    raise ReferenceImportError(f"{what}: polarity must be \"pm1\" (-S1/+S1, what their RTL feeds), "
                               f"\"01\" (0/+S1) or two integers, got {spec!r}")


@dataclasses.dataclass
class Imported:
    cfg: Config
    params: QuantParams
    pol_name: str
    classes: int
    class_names: list[str] | None
    head_zp_file: int
    reversed_classes: bool
    notes: list[str]
    sources: dict


def _conv1(c1: dict, cfg: Config, cdir: Path, what: str,
           sources: dict) -> tuple[np.ndarray, np.ndarray]:
    dim, k = cfg.dim(1), cfg.in_dim(1) + 3
    if "weight" in c1:
        w = np.array([[parse_int(v, f"{what}.weight[{o}][{j}]") for j, v in enumerate(row)]
                      for o, row in enumerate(_get(c1, "weight", what))], dtype=object)
        if w.shape != (dim, k):
            raise ReferenceImportError(f"{what}.weight: shape {w.shape}, the configuration wants "
                                       f"{(dim, k)} (inputs: polarity, dx, dy, dt)")
        b = [parse_int(v, f"{what}.bias[{o}]") for o, v in enumerate(_get(c1, "bias", what))]
        if len(b) != dim:
            raise ReferenceImportError(f"{what}.bias: {len(b)} values, want {dim}")
        b = [bias32(v, f"{what}.bias[{o}]") for o, v in enumerate(b)]
        sources["conv1"] = "constants (signed weights)"
        return w.astype(np.int64), np.array(b, np.int64)
    mem = cdir / "conv1_param.mem"
    if not mem.exists():
        raise ReferenceImportError(f"{what}: give 'weight' and 'bias', or put conv1_param.mem in "
                                   f"{cdir} and give its 'zpw'")
    zpw = parse_int(_get(c1, "zpw", what), f"{what}.zpw")
    ml = read_mem(mem, cfg.in_dim(1), dim)
    sources["conv1"] = _file_entry(mem, ml.short_lines)
    return ml.codes - zpw, ml.bias


def _file_entry(path: Path, short: int) -> dict:
    return {"file": Path(path).name, "sha256": hashlib.sha256(Path(path).read_bytes()).hexdigest(),
            "short_lines": short}


def read_head_file(path, classes: int | None = None) -> np.ndarray:
    """Integer matrix [rows = head inputs, columns = classes]; whitespace, comma or semicolon
    separated, `#` comments and blank lines allowed."""
    rows = []
    for no, raw in enumerate(Path(path).read_text().splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        try:
            rows.append([int(t) for t in re.split(r"[\s,;]+", line) if t])
        except ValueError:
            raise ReferenceImportError(f"{path}:{no}: not a row of integers: "
                                       f"{raw.strip()[:60]!r}") from None
        if len(rows[-1]) != len(rows[0]):
            raise ReferenceImportError(f"{path}:{no}: {len(rows[-1])} columns, the first row has "
                                       f"{len(rows[0])}")
    if not rows:
        raise ReferenceImportError(f"{path}: no rows")
    return np.array(rows, dtype=np.int64)


def head_from_file(mat: np.ndarray, dim5: int, zp5: int, *, zp_file: int, reversed_classes: bool,
                   bias=None, form: str | None = None, name: str = "head") -> HeadParams:
    """Our head from the file's matrix. Rows are in the authors' x-major order: [x][y][f]
    (max4, 16*dim rows) or [x][y][t][f] (concat4, 64*dim rows); the form follows from the row
    count. Column j is class j, or class C-1-j with `reversed_classes`. Their logits
    sum_i W[i][j] (z_i - zp_file) (+ bias_j) become ours, bias + W (z - zp5), by folding
    W (zp5 - zp_file) into the bias (exact)."""
    n, classes = mat.shape
    found = {head_in_dim(f, dim5): f for f in HEAD_FORMS}.get(n)
    if found is None:
        raise ReferenceImportError(f"{name}: {n} rows; a head over dim5 = {dim5} has "
                                   f"16*{dim5} = {16 * dim5} (max4, the paper's) or "
                                   f"64*{dim5} = {64 * dim5} rows (concat4, the authors' demo)")
    if form is not None and FORM_ALIASES.get(form, form) != found:
        raise ReferenceImportError(f"{name}: {n} rows make a {found} head, not "
                                   f"{FORM_ALIASES.get(form, form)} ({form})")
    b = np.zeros(classes, np.int64) if bias is None else np.array(
        [parse_int(v, f"{name} bias[{j}]") for j, v in enumerate(bias)], np.int64)
    if b.shape != (classes,):
        raise ReferenceImportError(f"{name}: {b.size} bias values for {classes} classes")
    w = mat.T.copy()                                       # [classes, rows]
    if found == "max4":                                    # [x][y][f] -> ours [y][x][f]
        w = w.reshape(classes, 4, 4, dim5).transpose(0, 2, 1, 3).reshape(classes, -1)
    b = b + w.sum(axis=1) * (zp5 - zp_file)
    if reversed_classes:
        w, b = w[::-1].copy(), b[::-1].copy()
    return HeadParams(w, b, found)


def import_reference(config_dir, head_file, config: str | Config | None = None,
                     constants=None, *, head_form: str | None = None,
                     reversed_classes: bool | None = None, head_zp: int | None = None,
                     polarity=None, class_names: list[str] | None = None) -> Imported:
    """Read the authors' files into our QuantParams (arguments override the constants file)."""
    cdir = Path(config_dir)
    cpath = Path(constants) if constants is not None else cdir / CONSTANTS_NAME
    try:
        C = json.loads(cpath.read_text())
    except FileNotFoundError:
        raise ReferenceImportError(f"{cpath}: no constants file "
                                   f"(docs/import-reference.md §2)") from None
    except json.JSONDecodeError as exc:
        raise ReferenceImportError(f"{cpath}: not JSON: {exc}") from None
    if C.get("format") != CONSTANTS_FORMAT or C.get("version") != CONSTANTS_VERSION:
        raise ReferenceImportError(f"{cpath}: format/version must be {CONSTANTS_FORMAT!r}/"
                                   f"{CONSTANTS_VERSION}")
    if isinstance(config, Config):
        cfg = config
    else:
        name = config or C.get("config")
        if not name:
            raise ReferenceImportError(f"{cpath}: no 'config' and none given (--config)")
        cfg = get_config(name)
    if cfg.in_features != 1:
        raise ReferenceImportError(f"{cfg.name}: conv1 must have one input feature (polarity)")
    prec = C.get("precision")
    if prec is not None and any(b != prec for b in cfg.bits):
        raise ReferenceImportError(f"{cpath}: precision {prec} but configuration {cfg.name} "
                                   f"has bits {cfg.bits}")
    notes, sources = [], {"constants": _file_entry(cpath, 0)}

    layers = []
    for i in range(1, 6):
        what = f"{cpath.name}: conv{i}"
        L = _get(C, f"conv{i}", cpath.name)
        zp_out = parse_int(_get(L, "zp_out", what), f"{what}.zp_out")
        mult = parse_int(_get(L, "mult", what), f"{what}.mult")
        shift = parse_int(L.get("shift", SHIFT), f"{what}.shift")
        if i == 1:
            s = [parse_int(v, f"{what}.scale_in") for v in _get(L, "scale_in", what)]
            if len(s) != 3:
                raise ReferenceImportError(f"{what}.scale_in: want [S1, S2, S3], got {s}")
            sn = [parse_int(v, f"{what}.scale_in_t") for v in L.get("scale_in_t", s)]
            pos, dtc = (0, *s), (0, *sn)
            w, b = _conv1(L, cfg, cdir, what, sources)
        else:
            s = parse_int(_get(L, "scale_in", what), f"{what}.scale_in")
            sn = parse_int(L.get("scale_in_neg", s), f"{what}.scale_in_neg")
            pos, dtc = (0, s), (0, sn)
            zpw = parse_int(_get(L, "zpw", what), f"{what}.zpw")
            if not 0 <= zpw < 1 << WEIGHT_FIELD_BITS:
                raise ReferenceImportError(f"{what}.zpw: {zpw} is not an 8-bit code")
            mem = cdir / f"conv{i}_param.mem"
            if not mem.exists():
                raise ReferenceImportError(f"{mem}: missing")
            ml = read_mem(mem, cfg.in_dim(i), cfg.dim(i))
            sources[f"conv{i}"] = _file_entry(mem, ml.short_lines)
            w, b = ml.codes - zpw, ml.bias
            zp_prev = layers[-1].zp_out
            zp_in = parse_int(L.get("zp_in", zp_prev), f"{what}.zp_in")
            if zp_in != zp_prev:
                # W (q - zp_in) = W (q - zp_prev) + W (zp_prev - zp_in): fold into the bias.
                d_in = cfg.in_dim(i)
                b = b + w[:, :d_in].sum(axis=1) * (zp_prev - zp_in)
                notes.append(f"conv{i}: zp_in {zp_in} differs from conv{i - 1} zp_out {zp_prev}; "
                             f"folded into the bias")
                if b.min() < INT32_MIN or b.max() > INT32_MAX:
                    raise ReferenceImportError(f"{what}: the folded bias leaves int32")
        try:
            layers.append(LayerParams(w, b, mult, shift, zp_out, cfg.bits[i - 1], pos, dtc))
        except ValueError as exc:
            raise ReferenceImportError(f"{what}: {exc}") from None

    pol, pol_name = _pol_code(polarity if polarity is not None else _get(C, "polarity", cpath.name),
                              layers[0].pos_code[1], f"{cpath.name}: polarity")
    H = C.get("head", {})
    zp5 = layers[4].zp_out
    zp_file = head_zp if head_zp is not None else parse_int(H.get("zp_in", zp5), "head.zp_in")
    rev = reversed_classes if reversed_classes is not None else bool(H.get("reversed", False))
    mat = read_head_file(head_file)
    sources["head"] = _file_entry(Path(head_file), 0)
    head = head_from_file(mat, cfg.dim(5), zp5, zp_file=zp_file, reversed_classes=rev,
                          bias=H.get("bias"), form=head_form or H.get("form"),
                          name=str(head_file))
    if H.get("bias") is None:
        notes.append("head: no bias given (the authors' demo uses none)")
    if zp_file != zp5:
        notes.append(f"head: input zero point {zp_file} differs from conv5 zp_out {zp5}; "
                     f"W*(zp5 - zp) folded into the head bias")
    names = class_names if class_names is not None else H.get("class_names")
    if names is not None and len(names) != head.weight.shape[0]:
        raise ReferenceImportError(f"{len(names)} class names for {head.weight.shape[0]} classes")
    qp = QuantParams(layers, pol, head)
    try:
        qp.check(cfg)
    except ValueError as exc:
        raise ReferenceImportError(str(exc)) from None
    return Imported(cfg, qp, pol_name, head.weight.shape[0], names, zp_file, rev, notes, sources)


# ---------------------------------------------------------------------------------------------
# Saturate (ours) vs wrap (theirs)
# ---------------------------------------------------------------------------------------------
def _raw(acc, lp: LayerParams):
    """Requantised value before any clamp or wrap (exact in int64, see LayerParams)."""
    acc = np.asarray(acc, np.int64)
    return ((acc * np.int64(lp.mult) + np.int64(1 << (lp.shift - 1))) >> np.int64(lp.shift)) \
        + lp.zp_out


def conv1_messages(lp: LayerParams, pol_code) -> np.ndarray:
    """Every input vector conv1 can receive: self loops and each reachable (dx, dy, dt, pol)."""
    vin = [[p, 0, 0, 0] for p in pol_code]
    sc = lambda tab, d: int(np.sign(d)) * tab[abs(d)]               # noqa: E731
    for dx, dy in EDGE_OFFSETS:
        for dt in range(4):
            if dx * dx + dy * dy + dt * dt <= 9:
                for p in pol_code:
                    vin.append([p, sc(lp.pos_code, dx), sc(lp.pos_code, dy), -lp.dt_code[dt]])
    return np.array(vin, np.int64)


def wrap_check(qp: QuantParams) -> list[dict]:
    """Per layer: the range of requantised values (before clamp/wrap) over every possible input
    (conv1: all its messages, exact; conv2..5: features anywhere in [0, 2^b - 1 - zp_in] and all
    18 position vectors, box-tight), and the neurons whose values could leave [0, 2^b - 1] —
    there, and only there, saturation (ours) and wrap-around (theirs) can differ. Also flags
    accumulators that could leave int32 (theirs is 32-bit; ours is sized from the bounds)."""
    out = []
    for i, lp in enumerate(qp.layers, start=1):
        top = (1 << lp.bits) - 1
        if i == 1:
            acc = conv1_messages(lp, qp.pol_code) @ lp.weight.T + lp.bias     # [msgs, dim]
            lo, hi = acc.min(axis=0), acc.max(axis=0)
        else:
            d_in = lp.weight.shape[1] - 3
            span = (1 << qp.layers[i - 2].bits) - 1 - qp.zp_in(i)
            wf, wp = lp.weight[:, :d_in], lp.weight[:, d_in:]
            pos = np.array([[dx * lp.pos_code[1], dy * lp.pos_code[1], -dt * lp.dt_code[1]]
                            for dx, dy, dt in map(adj_offset, range(18))], np.int64)
            pacc = pos @ wp.T + lp.bias                                        # [18, dim]
            lo = pacc.min(axis=0) + np.minimum(wf, 0).sum(axis=1) * span
            hi = pacc.max(axis=0) + np.maximum(wf, 0).sum(axis=1) * span
        vlo, vhi = _raw(lo, lp), _raw(hi, lp)
        low, high = np.nonzero(vlo < 0)[0], np.nonzero(vhi > top)[0]
        out.append({"layer": f"conv{i}", "value_range": [int(vlo.min()), int(vhi.max())],
                    "acc_range": [int(lo.min()), int(hi.max())],
                    "may_wrap_low": low.tolist(), "may_wrap_high": high.tolist(),
                    "acc_may_leave_int32": bool(lo.min() < INT32_MIN or hi.max() > INT32_MAX)})
    return out


def audit_wrap(run) -> list[dict]:
    """On a golden run (efgcn.golden.pipeline.run with the imported params): per layer, how many
    messages the layer computed and how many values fell below 0 or above 2^b - 1 before the
    clamp — the messages where the authors' wrapping hardware would compute something else."""
    qp = run.params
    res = []
    lp = qp.layers[0]
    ev, sl = run.events, run.slots
    vin = [np.stack([np.asarray(qp.pol_code, np.int64)[ev["p"].astype(np.int64)]]
                    + [np.zeros(len(ev), np.int64)] * 3, axis=1)]
    sc = lambda tab, d: np.sign(d) * np.asarray(tab, np.int64)[np.abs(d)]   # noqa: E731
    for s, (dx, dy) in enumerate(EDGE_OFFSETS):
        c = sl.connected[:, s]
        dt = sl.dt[c, s].astype(np.int64)
        p = np.asarray(qp.pol_code, np.int64)[sl.pol[c, s].astype(np.int64)]
        n = int(c.sum())
        vin.append(np.stack([p, np.full(n, sc(lp.pos_code, dx)), np.full(n, sc(lp.pos_code, dy)),
                             -np.asarray(lp.dt_code, np.int64)[dt]], axis=1))
    res.append(_count("conv1", _raw(np.concatenate(vin) @ lp.weight.T + lp.bias, lp), lp.bits))
    for i, chans in ((2, run.pool1), (3, run.conv2), (4, run.pool2), (5, run.conv4)):
        lp, zp_in = qp.layers[i - 1], qp.zp_in(i)
        vals, prev = [], None
        for ch in chans:
            pr = prev if prev is not None and prev.seg == ch.seg and prev.index == ch.index - 1 \
                else None
            vals.extend(_sync_messages(lp, zp_in, ch, pr))
            prev = ch
        v = np.concatenate(vals) if vals else np.zeros((0, lp.dim), np.int64)
        res.append(_count(f"conv{i}", v, lp.bits))
    return res


def _sync_messages(lp: LayerParams, zp_in: int, cur, prev) -> list[np.ndarray]:
    g, d_in = cur.adj.shape[0], cur.feat.shape[2]
    exists = (cur.adj & (1 << ADJ_SELF_BIT)) != 0
    out = []
    for bit in range(18):
        dx, dy, dt = adj_offset(bit)
        ys, xs = np.nonzero(exists & (((cur.adj >> bit) & 1) != 0))
        if ys.size == 0:
            continue
        src = cur if dt == 0 else prev
        if src is None:
            raise ValueError("adjacency names a previous channel that is not there")
        ny, nx = ys + dy, xs + dx
        if (ny < 0).any() or (nx < 0).any() or (ny >= g).any() or (nx >= g).any():
            raise ValueError("adjacency names a neighbour outside the grid")
        x = np.concatenate([src.feat[ny, nx] - zp_in,
                            np.tile([dx * lp.pos_code[1], dy * lp.pos_code[1], -dt * lp.dt_code[1]],
                                    (ys.size, 1))], axis=1)
        out.append(_raw(x @ lp.weight.T + lp.bias, lp))
    return out


def _count(name: str, v: np.ndarray, bits: int) -> dict:
    top = (1 << bits) - 1
    bad = (v < 0) | (v > top)
    return {"layer": name, "messages": int(v.shape[0]),
            "messages_out_of_range": int(bad.any(axis=1).sum()) if v.size else 0,
            "values_below": int((v < 0).sum()), "values_above": int((v > top).sum())}


# ---------------------------------------------------------------------------------------------
# Bundle
# ---------------------------------------------------------------------------------------------
def write_bundle(imp: Imported, path, wrap: list[dict] | None = None) -> Path:
    """An ordinary bundle (docs/bundle-format.md) holding the imported integers, written by the
    one bundle writer (efgcn.bundle.write_bundle). No scales: the authors' files have none."""
    from efgcn import bundle
    return bundle.write_bundle(
        path, imp.cfg, imp.params, polarity_coding=imp.pol_name, classes=imp.classes,
        class_names=imp.class_names, zero_point_mode="relu",
        meta={"source": "import-reference (the authors' per-layer files)",
              "integer_contract": "saturating (ours); the authors' hardware wraps mod "
                                  "2^b: identical where no message leaves [0, 2^b - 1]",
              "files": imp.sources, "head_zp_in_file": imp.head_zp_file,
              "head_reversed_classes": imp.reversed_classes, "notes": imp.notes,
              "wrap_check": wrap if wrap is not None else wrap_check(imp.params)})


def wrap_summary(wrap: list[dict]) -> list[str]:
    lines = []
    for w in wrap:
        n = len(set(w["may_wrap_low"]) | set(w["may_wrap_high"]))
        if n or w["acc_may_leave_int32"]:
            lines.append(f"{w['layer']}: {n} neuron(s) could leave the code range (values "
                         f"{w['value_range'][0]}..{w['value_range'][1]}): saturation (ours) and "
                         f"wrap-around (theirs) may differ there"
                         + ("; accumulator could leave int32" if w["acc_may_leave_int32"] else ""))
    return lines
