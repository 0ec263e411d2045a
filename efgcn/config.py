"""One source of truth for an EFGCN configuration.

A `Config` names the variant, graph size beta, time window, sensor, bits, m and the cadence II;
everything else (graph size per layer, channel periods, m by the budget rule, memory shapes,
accumulator widths) is derived here and nowhere else. The SV package, the golden model, the
float model and the tests all read it.
"""
from __future__ import annotations

import dataclasses
import math
import re
from fractions import Fraction

from efgcn.nm_schedule import schedule
# the shared neighbourhood geometry, re-exported: most code imports it from here
from efgcn.slots import (ADJ_BITS, ADJ_SELF_BIT, EDGE_OFFSETS, N_SLOTS, RADIUS,  # noqa: F401
                         SELF_SLOT, adj_bit, adj_offset)

# Widths the RTL's elaboration checks use (mirrored in Config._rtl_problems).
N_MSG = 30                      # conv1 messages per event: 29 slots + the self loop
OUT_BEAT_BYTES = 8              # out_serialise: 8 feature codes per 64-bit beat
ACC_W_MIN, ACC_W_MAX = 33, 96   # u_sc_mac needs >= 33, efgcn_requant accepts <= 96


class ConfigError(ValueError):
    """A configuration that cannot be built or cannot meet its real-time budget."""

# Layer widths (conv1..conv5 output features) from the paper's supplementary Table 1.
VARIANT_DIMS = {
    "s": (16, 32, 32, 32, 32),
    "b": (16, 32, 32, 64, 64),
    "l": (16, 32, 64, 64, 128),
}
SYNC_LAYERS = (2, 3, 4, 5)


def neuron_pairs(skip_level: int, dim: int, m: int) -> bool:
    """u_sync_conv PAIR: with -sparse (SKIP 2) and an even number of output groups dim/m, the
    groups go in pairs and each cycle computes one message for both groups of a pair (the
    packed multiplier's two products: two weights, one input): per pair of groups an offset
    costs one cycle per message it carries, where without PAIR it costs one cycle per group
    for both messages (rtl/sv/u_sync_conv.sv)."""
    return skip_level == 2 and (dim // m) % 2 == 0


@dataclasses.dataclass(frozen=True)
class Config:
    """A hardware configuration. Only the fields are set by hand; the properties are derived."""

    name: str
    dims: tuple[int, int, int, int, int]
    beta: int
    time_window_us: int
    sensor_w: int
    sensor_h: int
    bits: tuple[int, int, int, int, int] = (8, 8, 8, 8, 8)
    m_override: tuple[int, int, int, int] | None = None   # conv2..conv5
    ii: int = 15                   # edge-generation cadence, cycles per event
    # Schedule options beyond the paper (README "Beyond the paper"); results are bit-exact.
    skip_empty: bool = False       # sync convs skip vertices that do not exist (1 cycle each)
    overlap: bool = False          # conv3/conv4/conv5 start on rows their producer finished
    # issue 18: inside a present vertex only the neighbour offsets that carry a message are
    # swept (implies skip_empty's 1 cycle per absent vertex); suffix -sparse
    skip_offsets: bool = False
    # issue 18: sync convs by projection (u_proj_conv: each cell projected once, a message is
    # one addition, PH = 3 phases per projection); suffix -proj
    project: bool = False
    clock_hz: int = 200_000_000
    tick_bits: int = 12            # bits of the tick stored in the neighbourhood matrix
    fifo_depth: int = 1024         # input event FIFO
    in_features: int = 1           # conv1 input features (polarity)
    # Escape hatch for experiments: accept a sync conv that cannot finish a channel within
    # its period (load > 100 %). Not a field (bundles and equality ignore it); kept by replace().
    allow_overload: dataclasses.InitVar[bool] = False

    def __post_init__(self, allow_overload: bool = False):
        object.__setattr__(self, "_allow_overload", bool(allow_overload))
        errs = self._field_problems()
        if not errs:
            errs = self._rtl_problems()
            if not errs and not allow_overload:
                errs = self.overloads()
        if errs:
            raise ConfigError(f"config {self.name!r}: " + "; ".join(errs))

    def _field_problems(self) -> list[str]:
        errs = []
        if self.beta < 32 or self.beta & (self.beta - 1):
            errs.append(f"beta must be a power of two >= 32, got {self.beta}")
        if len(self.dims) != 5 or any(d < 1 for d in self.dims):
            errs.append(f"dims must be 5 positive widths, got {self.dims}")
        if len(self.bits) != 5 or any(b not in (6, 7, 8) for b in self.bits):
            errs.append(f"bits per layer must be 6, 7 or 8, got {self.bits}")
        if self.time_window_us <= 0 or self.sensor_w <= 0 or self.sensor_h <= 0:
            errs.append("time window and sensor size must be positive")
        if self.sensor_w > 4095 or self.sensor_h > 4095:
            errs.append("sensor coordinates are 12-bit on the input stream (max 4095)")
        if not (3 <= self.tick_bits <= 16):
            errs.append(f"tick_bits must be in 3..16, got {self.tick_bits}")
        if not 2 <= self.ii <= 255:
            errs.append(f"ii must be in 2..255 cycles/event, got {self.ii}")
        if self.fifo_depth < 2 or self.fifo_depth & (self.fifo_depth - 1):
            errs.append(f"fifo_depth must be a power of two >= 2, got {self.fifo_depth}")
        if self.m_override is not None:
            for layer, m in zip(SYNC_LAYERS, self.m_override):
                if m < 1 or self.dims[layer - 1] % m:
                    errs.append(f"m for conv{layer} must divide {self.dims[layer - 1]}, got {m}")
        return errs

    def _rtl_problems(self) -> list[str]:
        """The RTL's elaboration checks ($fatal in rtl/sv/*.sv) on the values hwgen emits, so
        that no accepted configuration stops an RTL build. Checks on quantised parameters
        (MULT, SHIFT, ZP, position codes) belong to the bundle, not here."""
        errs = []
        bw = self.log2_beta
        # u_gg_normalise: tick counter wider than the stored tick and the channel index
        tw_w = self.time_window_us.bit_length()            # $clog2(TW + 1)
        q_w = 32 + bw - tw_w + 1
        if q_w + 2 <= self.tick_bits or q_w <= bw - 4:
            errs.append(f"time window {self.time_window_us} us leaves a {q_w + 2}-bit tick "
                        f"counter in u_gg_normalise, not wider than tick_bits {self.tick_bits} "
                        f"and the channel index; use a shorter window")
        if self.time_window_us >= 2 ** 31 // 3:
            errs.append("time window must be below 715,827,882 us (3*TW is a 32-bit SV int)")
        # u_gg_edges: the banked NM needs a power-of-two bank count below BETA; every ii in
        # 2..255 gets one of at most 16 banks (efgcn.nm_schedule, tested for each ii), and
        # beta >= 32.
        # u_async_conv: one input feature, 1..30 matrix units
        if self.in_features != 1:
            errs.append(f"conv1 takes one input feature (polarity), got in_features "
                        f"{self.in_features}")
        if not 1 <= (N_SLOTS + self.ii) // self.ii <= N_MSG:
            errs.append(f"ii {self.ii} gives {(N_SLOTS + self.ii) // self.ii} conv1 units, "
                        f"needs 1..{N_MSG}")
        # u_ac_unit, u_sc_mac, efgcn_requant: accumulator widths
        for layer in range(1, 6):
            need = (2 ** 31 + (self.in_dim(layer) + 3) * 255 * 255).bit_length() + 1
            if not max(need, ACC_W_MIN) <= self.acc_bits(layer) <= ACC_W_MAX:
                errs.append(f"conv{layer} needs a {self.acc_bits(layer)}-bit accumulator, the "
                            f"RTL takes {max(need, ACC_W_MIN)}..{ACC_W_MAX}")
        # u_sync_conv / u_sync_pool / feature_mem: power-of-two grids, pools below the grid
        for layer in SYNC_LAYERS:
            g = self.size(layer)
            if g < 2 or g & (g - 1):
                errs.append(f"conv{layer}: graph size {g} must be a power of two >= 2")
        if not 1 <= self.p_out < self.size(5):
            errs.append(f"final pool {self.p_out} must be below the conv5 graph size "
                        f"{self.size(5)}")
        # out_serialise: whole 64-bit beats of 8-bit codes
        d5 = self.dim(5)
        if d5 < OUT_BEAT_BYTES or d5 % OUT_BEAT_BYTES:
            errs.append(f"conv5 width (DIM5) {d5} must be a multiple of {OUT_BEAT_BYTES}: "
                        f"out_serialise sends {OUT_BEAT_BYTES} codes per 64-bit beat")
        return errs

    def overloads(self) -> list[str]:
        """The sync convs that cannot finish a dense channel within their period (the paper's
        budget rule on the sweep cost, 9*dim/m*SIZE^2 <= delta_T; the -overlap schedule's busy
        may exceed delta_T by its two-row lag and still keep up, so busy is not the rule)."""
        out = []
        for layer in SYNC_LAYERS:
            dt, dim, g = self.delta_t_cycles(layer), self.dim(layer), self.size(layer)
            m = self._m_or_none(layer)
            if m is None:                # derived m and even m = dim is too slow
                m = dim
            sweep = self.sweep_cycles(layer, m)
            if sweep <= dt:
                continue
            fits = [k for k in range(m + 1, dim + 1)
                    if dim % k == 0 and self.sweep_cycles(layer, k) <= dt]
            hint = (f"use m >= {fits[0]} (a divisor of {dim}) or a longer window" if fits
                    else "no m fits; use a longer window or a smaller beta")
            load = f"{100 * sweep / dt:,.1f} %" if dt else "infinite"
            out.append(f"conv{layer} needs 9*dim/m*SIZE^2 = 9*{dim}/{m}*{g}^2 = {sweep:,} "
                       f"cycles per channel, delta_T is {dt:,} cycles ({load} load); {hint}")
        return out

    # ---- graph geometry ----------------------------------------------------------------
    @property
    def log2_beta(self) -> int:
        return self.beta.bit_length() - 1

    @property
    def p_out(self) -> int:
        """Final pool factor in x, y and t: the graph always ends as a 4x4 grid."""
        return self.beta // 32

    def size(self, layer: int) -> int:
        """Graph SIZE (x = y extent) that conv `layer` (1..5) works on."""
        return {1: self.beta, 2: self.beta // 4, 3: self.beta // 4,
                4: self.beta // 8, 5: self.beta // 8}[layer]

    def in_dim(self, layer: int) -> int:
        return self.in_features if layer == 1 else self.dims[layer - 2]

    def dim(self, layer: int) -> int:
        return self.dims[layer - 1]

    # ---- time --------------------------------------------------------------------------
    @property
    def tick_us(self) -> Fraction:
        return Fraction(self.time_window_us, self.beta)

    def ticks_per_channel(self, layer: int) -> int:
        """Ticks per temporal channel at the input of conv `layer` (2..5)."""
        return 4 if layer in (2, 3) else 8

    @property
    def ticks_per_output(self) -> int:
        return self.beta // 4

    def delta_t_us(self, layer: int) -> Fraction:
        """Channel period of conv `layer` (2..5): TIME_WINDOW / (SIZE/4) after pool1, x2 after pool2."""
        return self.tick_us * self.ticks_per_channel(layer)

    def delta_t_cycles(self, layer: int) -> int:
        c = self.delta_t_us(layer) * self.clock_hz / 1_000_000
        return math.floor(c)

    # ---- synchronous convolution budget -----------------------------------------------
    def cycles_per_vertex(self, layer: int, m: int | None = None) -> int:
        m = self.m(layer) if m is None else m
        return 9 * self.dim(layer) // m

    @property
    def idle_quiet_cycles(self) -> int:
        """Quiet cycles after the last input beat before STATUS.idle may read 1: the event
        half's latency and its NM clear (efgcn_core_regs IDLE_QUIET, the same formula)."""
        return self.beta * self.beta // 2 + 4 * self.ii + 64

    def sweep_cycles(self, layer: int, m: int | None = None) -> int:
        """Dense sweep of one channel: CC_t = 9 * dim / m * SIZE^2 (paper Eq. 9)."""
        return self.cycles_per_vertex(layer, m) * self.size(layer) ** 2

    def proj_vertex_cycles(self, layer: int) -> int:
        """u_proj_conv (-proj): cycles per cell and per vertex, 3 * dim / m (PH = 3 phases)."""
        return 3 * self.dim(layer) // self.m(layer)

    def proj_sweep_cycles(self, layer: int) -> int:
        """u_proj_conv's dense channel: (SIZE^2 + SIZE + 2) * 3 * dim / m + 12 busy cycles
        (rtl/sv/u_proj_conv.sv "Cost"; efgcn.cycle_model.proj_busy)."""
        g = self.size(layer)
        return (g * g + g + 2) * self.proj_vertex_cycles(layer) + 12

    def budget_m(self, layer: int) -> int:
        """Smallest m dividing dim with 9*dim/m*SIZE^2 <= delta_T in cycles."""
        dim = self.dim(layer)
        for m in range(1, dim + 1):
            if dim % m == 0 and self.sweep_cycles(layer, m) <= self.delta_t_cycles(layer):
                return m
        raise ConfigError(f"config {self.name!r}: conv{layer} cannot meet its budget with any m")

    def _m_or_none(self, layer: int) -> int | None:
        if self.m_override is not None:
            return self.m_override[SYNC_LAYERS.index(layer)]
        try:
            return self.budget_m(layer)
        except ConfigError:
            return None

    def m(self, layer: int) -> int:
        m = self._m_or_none(layer)
        if m is None:
            if not self._allow_overload:
                return self.budget_m(layer)         # raises
            m = self.dim(layer)                      # overloaded on purpose: the fastest m
        return m

    def sweep_us(self, layer: int) -> Fraction:
        return Fraction(self.sweep_cycles(layer) * 1_000_000, self.clock_hz)

    @property
    def events_per_second(self) -> float:
        return self.clock_hz / self.ii

    @property
    def skip_level(self) -> int:
        """u_sync_conv SKIP (efgcn_cfg_pkg::SKIP_EMPTY): 0 dense sweeps (paper), 1 absent
        vertices cost 1 cycle (-skip), 2 and absent neighbour offsets are not swept (-sparse)."""
        return 2 if self.skip_offsets else int(self.skip_empty)

    def pairs_neurons(self, layer: int) -> bool:
        """u_sync_conv PAIR for conv `layer` (`neuron_pairs`); u_proj_conv has none."""
        return not self.project and neuron_pairs(self.skip_level, self.dim(layer), self.m(layer))

    # ---- numerics ----------------------------------------------------------------------
    def acc_bits(self, layer: int) -> int:
        """Signed accumulator width that cannot overflow: |bias| < 2^31, |w| <= 255 and every
        input term (feature minus zero point, or a position code) within +-255."""
        bound = 2 ** 31 + (self.in_dim(layer) + 3) * 255 * 255
        return bound.bit_length() + 1

    # ---- memories ----------------------------------------------------------------------
    @property
    def nm_width(self) -> int:
        return self.tick_bits + 2       # {tick, polarity, occupied}

    def feature_mem(self, boundary: int) -> dict:
        """Feature memory between stages; boundary 1..5 = after pool1, conv2, pool2, conv4,
        final pool. Three blocks each (write one channel, read the last two)."""
        layer_feat = {1: 1, 2: 2, 3: 3, 4: 4, 5: 5}[boundary]
        size = {1: self.beta // 4, 2: self.beta // 4, 3: self.beta // 8,
                4: self.beta // 8, 5: 4}[boundary]
        bits = self.bits[layer_feat - 1]
        dim = self.dims[layer_feat - 1]
        adj = 0 if boundary == 5 else ADJ_BITS
        depth, width = size * size, adj + bits * dim
        # UltraRAM for the big ones; LUT RAM for FM5 (16 words), where a block RAM would hold
        # 512 words and use 16 of them (43.5 BRAM36 for b-128's FM5)
        style = ("distributed" if boundary == 5 else
                 "ultra" if depth >= 4096 and width >= 256 else "block")
        return {"depth": depth, "width": width, "blocks": 3, "style": style}

    # ---- naming ------------------------------------------------------------------------
    def replace(self, **kw) -> "Config":
        kw.setdefault("allow_overload", self._allow_overload)
        return dataclasses.replace(self, **kw)

    def summary_rows(self) -> list[tuple[str, str]]:
        rows = [("name", self.name), ("dims", "-".join(map(str, self.dims))),
                ("beta", str(self.beta)), ("TIME_WINDOW", f"{self.time_window_us} us"),
                ("sensor", f"{self.sensor_w} x {self.sensor_h}"),
                ("bits per layer", "-".join(map(str, self.bits))),
                ("II", f"{self.ii} cycles/event = {self.events_per_second / 1e6:.2f} M events/s"),
                ("schedule", ", ".join(n for n, on in (
                    ("skip empty vertices", self.skip_empty or self.skip_offsets),
                    ("skip absent neighbour offsets", self.skip_offsets),
                    ("output groups in pairs, one cycle per message (conv"
                     + ",".join(str(l) for l in SYNC_LAYERS if self.pairs_neurons(l)) + ")",
                     any(self.pairs_neurons(l) for l in SYNC_LAYERS)),
                    ("row overlap", self.overlap),
                    ("sync convs by projection (u_proj_conv)", self.project)) if on)
                 or "dense sweeps, one layer after the other (paper)"),
                ("clock", f"{self.clock_hz / 1e6:g} MHz"),
                ("tick", f"{float(self.tick_us):g} us"),
                ("neighbourhood matrix", f"{self.beta ** 2} x {self.nm_width} bit"),
                ("input FIFO", f"{self.fifo_depth} events"),
                ("final pool", f"{self.p_out}x{self.p_out}x{self.p_out} -> 4x4 grid every "
                               f"{float(self.tick_us * self.ticks_per_output):g} us")]
        return rows

    def layer_rows(self) -> list[dict]:
        out = []
        for layer in range(1, 6):
            row = {"layer": f"conv{layer}", "SIZE": self.size(layer),
                   "in": f"{self.in_dim(layer)}+3", "dim": self.dim(layer),
                   "bits": self.bits[layer - 1], "acc bits": self.acc_bits(layer)}
            if layer == 1:
                row.update({"dT [us]": "-", "dT [cyc]": "-", "m": "-", "cyc/vertex": "-",
                            "sweep [cyc]": "-", "sweep [us]": "-",
                            "load": f"{self.ii} cyc/event"})
            else:
                # -proj: u_proj_conv's dense sweep; m is still the paper's budget m
                cpv, sweep = ((self.proj_vertex_cycles(layer), self.proj_sweep_cycles(layer))
                              if self.project else
                              (self.cycles_per_vertex(layer), self.sweep_cycles(layer)))
                row.update({"dT [us]": f"{float(self.delta_t_us(layer)):g}",
                            "dT [cyc]": self.delta_t_cycles(layer), "m": self.m(layer),
                            "cyc/vertex": cpv, "sweep [cyc]": sweep,
                            "sweep [us]": f"{sweep * 1e6 / self.clock_hz:g}",
                            "load": (f"{sweep / self.delta_t_cycles(layer):.1%}"
                                     if self.delta_t_cycles(layer) else "inf")})
            out.append(row)
        return out

    def memory_rows(self) -> list[dict]:
        nb = schedule(self.ii).banks
        rows = [{"memory": "neighbourhood matrix", "blocks": nb, "depth": self.beta ** 2 // nb,
                 "width": self.nm_width, "style": "block"},
                {"memory": "input FIFO", "blocks": 1, "depth": self.fifo_depth,
                 "width": 2 * self.log2_beta + self.tick_bits + 3, "style": "block"}]
        names = {1: "pool1 -> conv2", 2: "conv2 -> conv3", 3: "pool2 -> conv4",
                 4: "conv4 -> conv5", 5: "final pool -> out"}
        for b in range(1, 6):
            fm = self.feature_mem(b)
            rows.append({"memory": f"feature_mem{b} ({names[b]})", **fm})
        return rows


def _preset(variant: str, beta: int, window_ms: int, bits: int = 8,
            m: int | None = None, allow_overload: bool = False) -> Config:
    sensor = (128, 128) if beta == 128 else (240, 180)
    name = f"{variant}-{beta}-{window_ms}ms" + (f"-{bits}bit" if bits != 8 else "") + \
        (f"-m{m}" if m else "")
    return Config(name=name, dims=VARIANT_DIMS[variant], beta=beta,
                  time_window_us=window_ms * 1000, sensor_w=sensor[0], sensor_h=sensor[1],
                  bits=(bits,) * 5, m_override=None if m is None else (m,) * 4,
                  allow_overload=allow_overload)


PRESETS: dict[str, Config] = {}
for _v in ("s", "b", "l"):
    for _beta, _tw in ((128, 100), (256, 50)):
        _c = _preset(_v, _beta, _tw)
        PRESETS[_c.name] = _c
for _c in (_preset("s", 128, 100, bits=6), _preset("s", 128, 100, bits=7),
           _preset("s", 128, 100, m=2), _preset("s", 128, 100, m=4)):
    PRESETS[_c.name] = _c
# Small shapes for fast RTL and golden tests (not paper configurations).
PRESETS["tiny-32"] = Config(name="tiny-32", dims=(8, 8, 8, 8, 8), beta=32,
                            time_window_us=3200, sensor_w=32, sensor_h=32, tick_bits=6,
                            fifo_depth=16)
PRESETS["tiny-64"] = Config(name="tiny-64", dims=(16, 8, 8, 16, 16), beta=64,
                            time_window_us=6400, sensor_w=48, sensor_h=40, tick_bits=8,
                            fifo_depth=32)

_CUSTOM = re.compile(r"^(?P<v>[sbl])-(?P<beta>\d+)-(?P<tw>\d+)ms(-(?P<bits>[678])bit)?(-m(?P<m>\d+))?$")
# Schedule suffixes, accepted after any configuration name: -ii<N>, -skip, -sparse, -overlap,
# -proj.
_SCHED_SUFFIX = re.compile(r"-(ii(?P<ii>\d+)|(?P<skip>skip)|(?P<sparse>sparse)|(?P<overlap>overlap)|"
                           r"(?P<proj>proj))$")


# Modifiers of any preset, before the schedule suffixes: -<b>bit, -m<k>, -m<k2>.<k3>.<k4>.<k5>.
_MOD_SUFFIX = re.compile(r"-(?:(?P<bits>[678])bit|m(?P<m>\d+(?:\.\d+){3}|\d+))$")


def _modified_preset(base: str, name: str) -> Config:
    cfg_name, mods = base, {}
    while (mt := _MOD_SUFFIX.search(base)) and base not in PRESETS:
        if mt["bits"]:
            mods.setdefault("bits", (int(mt["bits"]),) * 5)
        else:
            ms = tuple(int(v) for v in mt["m"].split("."))
            mods.setdefault("m_override", ms * 4 if len(ms) == 1 else ms)
        base = base[:mt.start()]
    if base not in PRESETS or not mods:
        raise KeyError(f"unknown configuration {name!r}; presets: {', '.join(PRESETS)}")
    return PRESETS[base].replace(name=cfg_name, **mods)


def get_config(name: str, allow_overload: bool = False) -> Config:
    """A preset by name, or any `<s|b|l>-<beta>-<window>ms[-<b>bit][-m<k>]` spelled the same way,
    either followed by schedule suffixes `-ii<N>`, `-skip`, `-sparse`, `-overlap`, `-proj` (e.g.
    `tiny-32-ii4`, `b-128-100ms-skip-overlap`, `b-128-100ms-proj-sparse-overlap`). Raises
    ConfigError for a configuration the RTL cannot build
    or whose sync convs cannot keep up (`allow_overload=True` accepts the latter; see
    `Config.overloads()`). Any other preset takes the same `-<b>bit` and `-m<k>` (or
    `-m<k2>.<k3>.<k4>.<k5>`, one m per sync conv) before the suffixes: `tiny-64-6bit`."""
    base, sched = name, {}
    while (mt := _SCHED_SUFFIX.search(base)) and base not in PRESETS:
        if mt["ii"]:
            sched.setdefault("ii", int(mt["ii"]))
        else:
            sched.setdefault("skip_empty" if mt["skip"] else
                             "skip_offsets" if mt["sparse"] else
                             "project" if mt["proj"] else "overlap", True)
        base = base[:mt.start()]
    if base in PRESETS:
        cfg = PRESETS[base]
    elif mt := _CUSTOM.match(base):
        cfg = _preset(mt["v"], int(mt["beta"]), int(mt["tw"]), int(mt["bits"] or 8),
                      int(mt["m"]) if mt["m"] else None, allow_overload)
    else:
        cfg = _modified_preset(base, name)
    if sched or allow_overload:
        cfg = cfg.replace(name=name, allow_overload=allow_overload, **sched)
    return cfg


def format_table(rows: list[dict]) -> str:
    cols = list(rows[0])
    width = {c: max(len(c), *(len(str(r[c])) for r in rows)) for c in cols}
    line = "| " + " | ".join(c.ljust(width[c]) for c in cols) + " |"
    sep = "|" + "|".join("-" * (width[c] + 2) for c in cols) + "|"
    body = ["| " + " | ".join(str(r[c]).ljust(width[c]) for c in cols) + " |" for r in rows]
    return "\n".join([line, sep, *body])


def show(cfg: Config) -> str:
    parts = [format_table([{"field": k, "value": v} for k, v in cfg.summary_rows()]), "",
             format_table(cfg.layer_rows()), "", format_table(cfg.memory_rows())]
    return "\n".join(parts)
