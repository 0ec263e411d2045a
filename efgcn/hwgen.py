"""Generate the hardware view of a configuration: the SV package the RTL imports.

The package is written, never hand-edited: every constant comes from `efgcn.config.Config`.
It stays inside the SV subset of Icarus 11 (plain `parameter int`, packed-vector tables, no
unpacked-array parameters).
"""
from __future__ import annotations

import os
from pathlib import Path

from efgcn import regmap
from efgcn.config import EDGE_OFFSETS, N_SLOTS, SELF_SLOT, SYNC_LAYERS, Config
from efgcn.nm_schedule import NO_READ, schedule as nm_schedule

PKG_NAME = "efgcn_cfg_pkg"
PARAMS_PKG_NAME = "efgcn_params_pkg"
W_BITS = 9                     # signed weight field
B_BITS = 32                    # bias field


def _packed_table(name: str, values: list[int], width: int) -> str:
    """A table as one packed vector: entry i at bits [width*i +: width] (two's complement)."""
    mask = (1 << width) - 1
    word = 0
    for i, v in enumerate(values):
        word |= (v & mask) << (width * i)
    total = width * len(values)
    return (f"  // {name}[i] = {name}_W'({name} >> ({width}*i)), i = 0..{len(values) - 1}\n"
            f"  parameter logic [{total - 1}:0] {name} = {total}'h{word:0{(total + 3) // 4}x};\n"
            f"  parameter int {name}_W = {width};")


def weight_file(layer: int) -> str:
    """The weight ROM file of sync conv `layer`, as generate() writes it and the package
    names it (WFILE<layer>): a bare name, read from the simulator's or tool's working
    directory."""
    return f"conv{layer}_w.mem"


def rom_files(cfg: Config) -> list[str]:
    """Every $readmemh file of `cfg` that generate() writes (bare names, read from the
    simulator's or tool's working directory): the u_sync_conv weights, and with -proj
    u_proj_conv's projection weights and message constants."""
    out = [weight_file(i) for i in SYNC_LAYERS]
    if cfg.project:
        out += [f(i) for i in SYNC_LAYERS for f in (proj_weight_file, proj_const_file)]
    return out


def layer_tables(cfg: Config) -> list[str]:
    """Per-layer values as tables for u_sync_stage (one module for conv2..5): entry l =
    layer l (FM_*: feature memory b = 1..5); entries without a layer hold 0."""
    rng = range(0, 6)
    styles = {b: cfg.feature_mem(b)["style"] for b in range(1, 6)}
    if set(styles.values()) - {"block", "ultra", "distributed"}:
        raise ValueError(f"feature memory styles {styles}: efgcn_ram_dp knows block, ultra "
                         "and distributed")
    if any(styles[b] == "distributed" for b in range(1, 5)):
        raise ValueError(f"feature memory styles {styles}: u_sync_stage builds FM1-FM4 from "
                         "FM_ULTRA (block or ultra) only")
    def t(name, f, width=32):
        return _packed_table(name, [f(i) for i in rng], width)
    return [t("L_DIM", lambda l: cfg.dim(l) if l else 0),
            t("L_IN_DIM", lambda l: cfg.in_dim(l) if l else 0),
            t("L_SIZE", lambda l: cfg.size(l) if l else 0),
            t("L_BITS", lambda l: cfg.bits[l - 1] if l else 0),
            t("L_ACC_W", lambda l: cfg.acc_bits(l) if l else 0),
            t("L_M", lambda l: cfg.m(l) if l in SYNC_LAYERS else 0),
            t("L_PAIR", lambda l: int(l in SYNC_LAYERS and cfg.pairs_neurons(l)), 1),
            t("FM_DEPTH", lambda b: cfg.feature_mem(b)["depth"] if b else 0),
            t("FM_WIDTH", lambda b: cfg.feature_mem(b)["width"] if b else 0),
            t("FM_ULTRA", lambda b: int(b > 0 and styles[b] == "ultra"), 1)]


def params_layer_tables(cfg: Config, qp) -> list[str]:
    """The quantised model's per-layer values as tables (entry l = layer l, as
    layer_tables; POS/DTC only for the sync layers 2..5, conv1's are above), and the weight
    file names WFILE<l> as string parameters: $readmemh in yosys-slang takes a string, not a
    slice of a packed table."""
    lay = {i: lp for i, lp in enumerate(qp.layers, start=1)}
    sync = [l in SYNC_LAYERS for l in range(6)]
    return [_packed_table("L_MULT", [lay[l].mult if l in lay else 0 for l in range(6)], 64),
            _packed_table("L_SHIFT", [lay[l].shift if l in lay else 0 for l in range(6)], 32),
            _packed_table("L_ZP", [lay[l].zp_out if l in lay else 0 for l in range(6)], 32),
            _packed_table("L_POS", [_packed(lay[l].pos_code, 9) if s else 0
                                    for l, s in enumerate(sync)], 18),
            _packed_table("L_DTC", [_packed(lay[l].dt_code, 9) if s else 0
                                    for l, s in enumerate(sync)], 18)] + \
        [f'  parameter WFILE{l} = "{weight_file(l)}";' for l in SYNC_LAYERS] + \
        [f'  parameter PFILE{l} = "{proj_weight_file(l)}";' for l in SYNC_LAYERS] + \
        [f'  parameter CFILE{l} = "{proj_const_file(l)}";' for l in SYNC_LAYERS]


def regmap_lines() -> list[str]:
    """The register map's SV constants (efgcn.regmap), part of efgcn_cfg_pkg: word addresses
    REG_<word>, the decode masks efgcn_axil_regs answers SLVERR from (bit w = word w),
    counter indices CNT_<name> (the counters' LO/HI pairs are consecutive from REG_CNT_BASE),
    CTRL bit positions."""
    n = regmap.N_WORDS
    lines = ["  // register map: efgcn.regmap (docs/rtl-interfaces.md \"Register map\")",
             f"  parameter int REGMAP_ADDR_W = {regmap.REG_ADDR_W};",
             f"  parameter logic [31:0] REGMAP_CORE_ID = 32'h{regmap.CORE_ID:08x};",
             f"  parameter logic [{n - 1}:0] REGMAP_RD = {n}'h{regmap.read_mask():0{n // 4}x};",
             f"  parameter logic [{n - 1}:0] REGMAP_WR = {n}'h{regmap.write_mask():0{n // 4}x};"]
    lines += [f"  parameter int REG_{name} = {addr};" for name, addr in regmap.WORDS.items()]
    lines += [f"  parameter int N_CNT = {len(regmap.COUNTERS)};",
              f"  parameter int CNT_W = {regmap.COUNTER_WIDTH};",
              f"  parameter int REG_CNT_BASE = {regmap.CNT_BASE};"]
    lines += [f"  parameter int CNT_{name} = {i};" for i, name in enumerate(regmap.COUNTERS)]
    lines += [f"  parameter int CTRL_{name} = {bit};" for name, bit in regmap.CTRL_BITS.items()]
    return lines


def package_text(cfg: Config) -> str:
    lines = [
        "// SPDX-License-Identifier: MIT",
        f"// GENERATED by efgcn.hwgen from configuration '{cfg.name}'. Do not edit.",
        "`resetall",
        "`timescale 1ns / 1ps",
        "`default_nettype none",
        "/* verilator lint_off UNUSEDPARAM */",
        f"package {PKG_NAME};",
        f"  parameter int BETA = {cfg.beta};",
        f"  parameter int BETA_W = {cfg.log2_beta};",
        f"  parameter int TIME_WINDOW_US = {cfg.time_window_us};",
        f"  parameter int SENSOR_W = {cfg.sensor_w};",
        f"  parameter int SENSOR_H = {cfg.sensor_h};",
        f"  parameter int TICK_BITS = {cfg.tick_bits};",
        f"  parameter int II = {cfg.ii};",
        # u_sync_conv SKIP: 0 paper, 1 -skip (absent vertices), 2 -sparse (and absent offsets)
        f"  parameter int SKIP_EMPTY = {cfg.skip_level};",
        f"  parameter bit OVERLAP = 1'b{int(cfg.overlap)};",
        f"  parameter bit PROJECT = 1'b{int(cfg.project)};",
        f"  parameter int FIFO_DEPTH = {cfg.fifo_depth};",
        f"  parameter int N_SLOTS = {N_SLOTS};",
        f"  parameter int SELF_SLOT = {SELF_SLOT};",
        f"  parameter int P_OUT = {cfg.p_out};",
        f"  parameter int TICKS_PER_OUTPUT = {cfg.ticks_per_output};",
        f"  parameter int IN_FEATURES = {cfg.in_features};",
    ]
    for layer in range(1, 6):
        lines += [f"  parameter int DIM{layer} = {cfg.dim(layer)};",
                  f"  parameter int IN_DIM{layer} = {cfg.in_dim(layer)};",
                  f"  parameter int SIZE{layer} = {cfg.size(layer)};",
                  f"  parameter int BITS{layer} = {cfg.bits[layer - 1]};",
                  f"  parameter int ACC_W{layer} = {cfg.acc_bits(layer)};"]
    for layer in SYNC_LAYERS:
        lines += [f"  parameter int M{layer} = {cfg.m(layer)};",
                  f"  parameter int DT_CYCLES{layer} = {cfg.delta_t_cycles(layer)};"]
    for b in range(1, 6):
        fm = cfg.feature_mem(b)
        lines += [f"  parameter int FM{b}_DEPTH = {fm['depth']};",
                  f"  parameter int FM{b}_WIDTH = {fm['width']};",
                  f'  parameter FM{b}_STYLE = "{fm["style"]}";']
    lines += layer_tables(cfg)
    lines += [_packed_table("SLOT_DX", [dx for dx, _ in EDGE_OFFSETS], 3),
              _packed_table("SLOT_DY", [dy for _, dy in EDGE_OFFSETS], 3)]
    lines += regmap_lines()
    nm = nm_schedule(cfg.ii)   # banked NM schedule of u_gg_edges (efgcn.nm_schedule)
    lines += [f"  parameter int NM_BANKS = {nm.banks};",
              f"  parameter int NM_BANK_A = {nm.a};",
              f"  parameter int NM_WR_PORT = {nm.write_vp};",
              f"  // NM_SCHED[vp*II + k]: slot read by virtual port vp = 2*bank + port at step k "
              f"({NO_READ} = none)",
              _packed_table("NM_SCHED", [s for row in nm.sched for s in row], 5),
              _packed_table("NM_SLOT_VP", list(nm.slot_vp), 5),
              _packed_table("NM_SLOT_K", list(nm.slot_k), 8),
              "endpackage",
              "/* verilator lint_on UNUSEDPARAM */",
              "`resetall", ""]
    return "\n".join(lines)


def _packed(values, width: int) -> int:
    word, mask = 0, (1 << width) - 1
    for i, v in enumerate(values):
        word |= (int(v) & mask) << (width * i)
    return word


def weight_line(weights, bias: int) -> int:
    """One ROM line: weight j at [9j +: 9] (two's complement), bias at [9K +: 32]."""
    return _packed(list(weights) + [bias], W_BITS) & ((1 << (W_BITS * len(weights))) - 1) | \
        ((int(bias) & 0xFFFFFFFF) << (W_BITS * len(weights)))


def _groups(lp, m: int) -> int:
    """Output groups DIM/m of a layer (m must divide DIM)."""
    if m < 1 or lp.dim % m:
        raise ValueError(f"m = {m} must divide the layer width {lp.dim}")
    return lp.dim // m


def weight_rom_text(lp, m: int) -> str:
    """conv<l>_w.mem as u_sync_conv's ROM holds it: one line per output group g (DIM/m lines),
    neuron g*m + i's weight line (weight_line) at [LW*i +: LW], LW = 9*K + 32. Written
    pre-packed so the RTL only needs a plain $readmemh (yosys-slang cannot evaluate a
    repacking loop in an initial block)."""
    ng = _groups(lp, m)
    k = lp.weight.shape[1]
    lw = W_BITS * k + B_BITS
    digits = (lw * m + 3) // 4
    lines = []
    for g in range(ng):
        word = 0
        for i in range(m):
            o = g * m + i
            word |= weight_line(lp.weight[o], lp.bias[o]) << (lw * i)
        lines.append(f"{word:0{digits}x}\n")
    return "".join(lines)



PROJ_PHASES = 3                # u_proj_conv PH: IN_DIM / 3 packed products per lane


def proj_weight_file(layer: int) -> str:
    """u_proj_conv's projection-weight ROM of sync conv `layer` (PFILE<layer>)."""
    return f"conv{layer}_p.mem"


def proj_const_file(layer: int) -> str:
    """u_proj_conv's message-constant ROM of sync conv `layer` (CFILE<layer>)."""
    return f"conv{layer}_c.mem"


def proj_rom_text(lp, m: int, phases: int = PROJ_PHASES) -> str:
    """conv<l>_p.mem as u_proj_conv's PFILE: DIM/m * phases lines, line g*phases + p holds
    lane i's TP = ceil(IN_DIM/phases) feature weights W[g*m + i][p*TP + t] (9-bit two's
    complement, 0 past IN_DIM) at [9*(TP*i + t) +: 9]."""
    d_in = lp.weight.shape[1] - 3
    tp = -(-d_in // phases)
    digits = (W_BITS * tp * m + 3) // 4
    lines = []
    for g in range(_groups(lp, m)):
        for p in range(phases):
            word = 0
            for i in range(m):
                row = lp.weight[g * m + i]
                w = [int(row[p * tp + t]) if p * tp + t < d_in else 0 for t in range(tp)]
                word |= _packed(w, W_BITS) << (W_BITS * tp * i)
            lines.append(f"{word:0{digits}x}\n")
    return "".join(lines)


# u_proj_conv column k -> dx + 1 (k = 0: the centre column, 1: dx = -1, 2: dx = +1)
PROJ_COLUMNS = (1, 0, 2)


def const_rom_text(lp, m: int, zp_in: int, acc_w: int) -> str:
    """conv<l>_c.mem as u_proj_conv's CFILE: DIM/m * 3 lines, line g*3 + k holds lane i's
    message constants (golden message_constants: bias + position part) of column k, row dy
    and channel dt at [acc_w*(7*i + 2*(dy+1) + dt) +: acc_w], and at [acc_w*(7*i + 6)] the
    feature part of a cell without a vertex (all-zero codes): -zp_in * sum_f W[o][f]."""
    import numpy as np
    from efgcn.golden.layers import message_constants
    d_in = lp.weight.shape[1] - 3
    consts = message_constants(lp)                             # [18, dim]
    zero = -int(zp_in) * lp.weight[:, :d_in].astype(np.int64).sum(axis=1)
    lim = 1 << (acc_w - 1)
    if max(abs(int(consts.min())), int(consts.max()), abs(int(zero.min())),
           int(zero.max())) >= lim:
        raise ValueError(f"a message constant does not fit {acc_w} signed bits")
    digits = (acc_w * 7 * m + 3) // 4
    lines = []
    for g in range(_groups(lp, m)):
        for dxi in PROJ_COLUMNS:
            vals = []
            for i in range(m):
                o = g * m + i
                vals += [int(consts[9 * (j % 2) + 3 * (j // 2) + dxi, o]) for j in range(6)]
                vals.append(int(zero[o]))
            lines.append(f"{_packed(vals, acc_w):0{digits}x}\n")
    return "".join(lines)

CONV1_TPOS_BITS = 19           # |w1*pos(dx) + w2*pos(dy)| <= 2 * 256 * 256 = 2^17
CONV1_TPOS_ROW = 64            # entries per neuron: every unit's STEPS-entry slice fits
                               # (M0 + STEPS <= N_UNITS * STEPS < 30 + STEPS <= 60)


def conv1_term_tables(cfg: Config, qp) -> list[str]:
    """conv1's messages as two tables (u_ac_unit adds one entry of each, no multiplier), both
    neuron-major, so that a unit slices its neuron's row by constants and indexes it by the
    step or the record:
    CONV1_TPOS, neuron o, entry m at 64*o + m (slot m; the self loop m = N_SLOTS and the
    padding up to 64 are 0):
        w[o][1] * pos(dx_m) + w[o][2] * pos(dy_m),     pos(d) = sign(d) * POS1[|d|]
    CONV1_TB, neuron o, entry e = {self, p, dt} (4 bits) at 16*o + e:
        bias[o] + w[o][0] * pol_code[p] - (0 if self else w[o][3] * DTC1[dt])
    Computed here from the quantised parameters, not by the golden model, which sums the
    products itself: the RTL tests compare the two."""
    l1 = qp.layers[0]
    w = [[int(v) for v in row] for row in l1.weight]
    bias = [int(b) for b in l1.bias]

    def pos(d: int) -> int:
        c = int(l1.pos_code[abs(d)])
        return -c if d < 0 else (c if d > 0 else 0)

    tpos, tb = [], []
    for wo, bo in zip(w, bias):
        tpos += [wo[1] * pos(EDGE_OFFSETS[m][0]) + wo[2] * pos(EDGE_OFFSETS[m][1])
                 if m < N_SLOTS else 0 for m in range(CONV1_TPOS_ROW)]
        for e in range(16):
            self_loop, p, dt = e >> 3, (e >> 2) & 1, e & 3
            tb.append(bo + wo[0] * int(qp.pol_code[p])
                      - (0 if self_loop else wo[3] * int(l1.dt_code[dt])))
    acc = cfg.acc_bits(1)
    # bounds that the bundle checks (9-bit weights and codes, 32-bit bias) already imply
    if not all(abs(v) < 1 << (CONV1_TPOS_BITS - 1) for v in tpos) or \
            not all(-(1 << (acc - 1)) <= v < 1 << (acc - 1) for v in tb):
        raise ValueError(f"conv1 term tables exceed {CONV1_TPOS_BITS} / {acc} bits: the "
                         "quantised parameters are outside their 9-bit / 32-bit fields")
    return [_packed_table("CONV1_TPOS", tpos, CONV1_TPOS_BITS),
            f"  parameter int CONV1_TPOS_ROW = {CONV1_TPOS_ROW};",
            _packed_table("CONV1_TB", tb, acc)]


def params_package_text(cfg: Config, qp) -> str:
    """Quantised-model constants. conv1's weights are small and needed all at once, so they
    live here; conv2..5 weights go to $readmemh files (`conv<l>_w.mem`)."""
    qp.check(cfg)
    l1 = qp.layers[0]
    k1 = l1.weight.shape[1]
    lines = ["// SPDX-License-Identifier: MIT",
             f"// GENERATED by efgcn.hwgen for configuration '{cfg.name}'. Do not edit.",
             "`resetall", "`timescale 1ns / 1ps", "`default_nettype none",
             "/* verilator lint_off UNUSEDPARAM */",
             f"package {PARAMS_PKG_NAME};",
             f"  parameter int POL_CODE0 = {qp.pol_code[0]};",
             f"  parameter int POL_CODE1 = {qp.pol_code[1]};",
             f"  // conv1 weight [o][j] at [9*(o*{k1} + j) +: 9], bias[o] at [32*o +: 32]",
             f"  parameter logic [{W_BITS * k1 * l1.dim - 1}:0] CONV1_W = "
             f"{W_BITS * k1 * l1.dim}'h{_packed(l1.weight.reshape(-1), W_BITS):x};",
             f"  parameter logic [{B_BITS * l1.dim - 1}:0] CONV1_B = "
             f"{B_BITS * l1.dim}'h{_packed(l1.bias, B_BITS):x};"]
    for i, lp in enumerate(qp.layers, start=1):
        lines += [f"  parameter longint MULT{i} = {lp.mult};",
                  f"  parameter int SHIFT{i} = {lp.shift};",
                  f"  parameter int ZP{i} = {lp.zp_out};",
                  f"  parameter logic [{9 * len(lp.pos_code) - 1}:0] POS{i} = "
                  f"{9 * len(lp.pos_code)}'h{_packed(lp.pos_code, 9):x};  // code of |d|, 9-bit",
                  f"  parameter logic [{9 * len(lp.dt_code) - 1}:0] DTC{i} = "
                  f"{9 * len(lp.dt_code)}'h{_packed(lp.dt_code, 9):x};"]
    lines += params_layer_tables(cfg, qp)
    lines += conv1_term_tables(cfg, qp)
    lines += ["endpackage", "/* verilator lint_on UNUSEDPARAM */", "`resetall", ""]
    return "\n".join(lines)


def generate(cfg: Config, outdir: str | Path, params=None) -> list[Path]:
    """Write the configuration package and, given quantised parameters, the parameter package
    and the conv2..5 weight files into `outdir`; return the SV files in compile order.
    Every text is made before anything is written, then each changed file is written to a
    temporary folder inside `outdir` and renamed into place: a failure leaves the old files
    intact (never new conv2 files beside an old conv5 one). Unchanged files are not touched,
    so simulator builds stay cached."""
    import shutil
    import tempfile
    outdir = Path(outdir)
    texts = {f"{PKG_NAME}.sv": package_text(cfg)}
    if params is not None:
        texts[f"{PARAMS_PKG_NAME}.sv"] = params_package_text(cfg, params)
        for i in range(2, 6):
            lp = params.layers[i - 1]
            texts[weight_file(i)] = weight_rom_text(lp, cfg.m(i))
            if cfg.project:
                texts[proj_weight_file(i)] = proj_rom_text(lp, cfg.m(i))
                texts[proj_const_file(i)] = const_rom_text(lp, cfg.m(i), params.zp_in(i),
                                                           cfg.acc_bits(i))
    outdir.mkdir(parents=True, exist_ok=True)
    changed = {n: t for n, t in texts.items()
               if not (outdir / n).is_file() or (outdir / n).read_text() != t}
    if changed:
        tmp = Path(tempfile.mkdtemp(prefix=".efgcn-hw-", dir=outdir))
        try:
            for name, text in changed.items():
                (tmp / name).write_text(text)
                (tmp / name).chmod(0o644)
            for name in changed:
                os.replace(tmp / name, outdir / name)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return [outdir / n for n in texts if n.endswith(".sv")]
