"""Golden `Channel` contents <-> feature memories, for the synchronous-half testbenches.

* configurations: `make_config("tiny-32-6bit-m2")` = efgcn.config.get_config; `gen_sources()`
  writes efgcn.hwgen's packages and weight files for it and returns the packages in
  compile order.
* channels: random golden Channels (random, empty, full, borders), memory words of a
  Channel (docs/rtl-interfaces.md: adjacency in [17:0], feature f at [18 + BITS*f +: BITS]),
  per-vertex records and their decoding.
* cocotb drivers: `FmLoader` writes a Channel into a feature_mem through its producer port
  and closes it; `read_block()` reads words back through the consumer port.
"""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

from efgcn.config import ADJ_BITS, ADJ_SELF_BIT, Config, get_config
from efgcn.golden.layers import Channel
from efgcn.golden.packing import feat_word, mem_word, unpack_feat_word

SELF = 1 << ADJ_SELF_BIT
ADJ_MASK = (1 << ADJ_BITS) - 1
GEN_ROOT = Path(__file__).resolve().parents[3] / "sim_build" / "gen" / "sync"


# ---- configurations ------------------------------------------------------------------------
def make_config(name: str) -> Config:
    """The configuration `name` in the one grammar (efgcn.config.get_config: a preset with
    `-<b>bit`, `-m<k>` or `-m<k2>.<k3>.<k4>.<k5>`, then schedule suffixes)."""
    return get_config(name)


def params_seed(default: int = 1) -> int:
    return int(os.environ.get("EFGCN_PARAMS_SEED", default))


def gen_dir(config: str, seed: int) -> Path:
    return GEN_ROOT / f"{config}.seed{seed}"


def gen_sources(config: str, seed: int) -> list[Path]:
    """efgcn_cfg_pkg, efgcn_params_pkg (random_params(cfg, seed)) in compile order; the
    weight files conv<l>_w.mem beside them (gen_dir), which the packages name (WFILE<l>) and
    a build reads from its working directory (efgcn_tb.top_build.build_dir copies them)."""
    from efgcn.golden.quant import random_params
    from efgcn.hwgen import generate
    cfg = make_config(config)
    return generate(cfg, gen_dir(config, seed), params=random_params(cfg, seed))


def golden_params(config: str, seed: int):
    from efgcn.golden.quant import random_params
    cfg = make_config(config)
    return cfg, random_params(cfg, seed)


# ---- channels ------------------------------------------------------------------------------
def random_channel(rng: np.random.Generator, size: int, dim: int, bits: int, kind: str = "random",
                   seg: int = 0, index: int = 0, density: float = 0.4,
                   adj_density: float = 0.5) -> Channel:
    """kind: random (vertices with probability `density`, random adjacency bits), empty,
    full (every vertex, every adjacency bit), border (only the outermost ring, full
    adjacency), sparse (a handful of vertices). Features are random codes; cells that do
    not exist hold 0 (as in the real memories)."""
    g = size
    if kind == "empty":
        return Channel.empty(seg, index, g, dim)
    if kind == "full":
        exists = np.ones((g, g), bool)
        adj = np.full((g, g), ADJ_MASK, np.int64)
    elif kind == "border":
        exists = np.zeros((g, g), bool)
        exists[0, :] = exists[-1, :] = exists[:, 0] = exists[:, -1] = True
        adj = np.full((g, g), ADJ_MASK, np.int64)
    else:
        p = density if kind == "random" else 3.0 / (g * g)
        exists = rng.random((g, g)) < p
        bitsv = rng.random((g, g, ADJ_BITS)) < adj_density
        adj = (bitsv.astype(np.int64) << np.arange(ADJ_BITS)).sum(axis=2)
    adj = np.where(exists, adj | SELF, 0).astype(np.int64)
    feat = rng.integers(0, 1 << bits, size=(g, g, dim)).astype(np.int64)
    feat = np.where(exists[..., None], feat, 0)
    return Channel(seg, index, adj, feat)


def channel_words(ch: Channel, bits: int, with_adj: bool = True) -> dict[int, int]:
    """Non-zero memory words of a channel by address y*G + x."""
    g = ch.adj.shape[0]
    out = {}
    for y in range(g):
        for x in range(g):
            a = int(ch.adj[y, x]) if with_adj else 0
            fw = feat_word(ch.feat[y, x], bits)
            w = mem_word(a, ch.feat[y, x], bits) if with_adj else fw
            if w:
                out[y * g + x] = w
    return out


def records(ch: Channel, bits: int) -> list[tuple[int, int, int]]:
    """(address, adjacency, feature word) per existing vertex, row-major: the golden side
    of a u_sync_conv output stream."""
    return [(a, adj, feat_word(f, bits)) for a, adj, f in ch.records()]


def decode_word(word: int, bits: int, dim: int, with_adj: bool = True) -> tuple[int, list[int]]:
    if with_adj:
        return word & ADJ_MASK, unpack_feat_word(word >> ADJ_BITS, bits, dim)
    return 0, unpack_feat_word(word, bits, dim)


def chain_of(kinds: list[str], rng, size, dim, bits, first_every: int = 0, **kw) -> list[Channel]:
    """Consecutive channels (index 0, 1, ...) of the given kinds; with first_every = n a new
    segment starts every n channels."""
    out, seg, idx = [], 0, 0
    for i, k in enumerate(kinds):
        if first_every and i and i % first_every == 0:
            seg, idx = seg + 1, 0
        out.append(random_channel(rng, size, dim, bits, k, seg=seg, index=idx, **kw))
        idx += 1
    return out


def is_first(chans: list[Channel], i: int) -> bool:
    """The golden pipeline's rule: a channel's predecessor is the previous one of the same
    segment with index - 1; otherwise it has none (prev = None)."""
    if i == 0:
        return True
    p, c = chans[i - 1], chans[i]
    return not (p.seg == c.seg and p.index == c.index - 1)


# ---- cocotb drivers ------------------------------------------------------------------------
@dataclasses.dataclass
class ProducerPort:
    """Names of a feature_mem producer port (and its close handshake) on the DUT."""
    addr: str = "p_addr_i"
    we: str = "p_we_i"
    wdata: str = "p_wdata_i"
    close_valid: str = "close_valid_i"
    close_ready: str = "close_ready_o"
    close_first: str = "close_first_i"


class FmLoader:
    """Writes channels into a feature_mem through its producer port, then closes them.
    Drives on falling edges, samples at ReadOnly (no writes after ReadOnly)."""

    def __init__(self, dut, port: ProducerPort | None = None):
        self.dut = dut
        self.p = port or ProducerPort()
        self.clk = dut.clk_i
        self.stall_cycles = 0
        self.closes = 0
        self.period_ns = 5.0
        for n in (self.p.we, self.p.close_valid, self.p.close_first):
            getattr(dut, n).value = 0
        getattr(dut, self.p.addr).value = 0
        getattr(dut, self.p.wdata).value = 0

    async def write(self, words: dict[int, int]) -> None:
        from cocotb.triggers import FallingEdge
        d, p = self.dut, self.p
        for a, w in words.items():
            await FallingEdge(self.clk)
            getattr(d, p.addr).value = a
            getattr(d, p.wdata).value = w
            getattr(d, p.we).value = 1
        await FallingEdge(self.clk)
        getattr(d, p.we).value = 0

    async def close(self, first: bool, polite: bool = False) -> int:
        """Close handshake; returns the cycles close_valid waited for close_ready.
        polite: wait for close_ready before raising close_valid (no overrun is caused)."""
        from cocotb.triggers import FallingEdge, ReadOnly, RisingEdge
        from cocotb.utils import get_sim_time
        d, p = self.dut, self.p
        ready = getattr(d, p.close_ready)
        if polite:
            await wait_value(ready, 1)
        await FallingEdge(self.clk)
        getattr(d, p.close_valid).value = 1
        getattr(d, p.close_first).value = int(first)
        t0 = get_sim_time("ns")
        await ReadOnly()
        while not int(ready.value):
            await RisingEdge(ready)
            await ReadOnly()
        await RisingEdge(self.clk)          # the handshake
        waited = int((get_sim_time("ns") - t0 - self.period_ns / 2) // self.period_ns)
        await FallingEdge(self.clk)
        getattr(d, p.close_valid).value = 0
        getattr(d, p.close_first).value = 0
        self.stall_cycles += waited
        self.closes += 1
        return waited

    async def load(self, words: dict[int, int], first: bool, polite: bool = False) -> int:
        await self.write(words)
        return await self.close(first, polite)


async def sink(clk, valid, ready, on_beat, stall=lambda: False) -> None:
    """Event-driven sink of a valid/ready stream whose ready the TB drives: sleeps until
    `valid` rises, then per cycle drives `ready` (low where stall() says so) on the falling
    edge and calls on_beat() at ReadOnly for every handshake the next rising edge makes.
    Python runs only while valid is high, so long sweeps cost no per-cycle callbacks."""
    from cocotb.triggers import FallingEdge, ReadOnly, RisingEdge
    while True:
        if not int(valid.value):
            await RisingEdge(valid)
        await FallingEdge(clk)
        ready.value = 0 if stall() else 1
        await ReadOnly()
        if int(valid.value) and int(ready.value):
            on_beat()


async def wait_value(sig, value: int = 1) -> None:
    """Return in a ReadOnly phase in which `sig` reads `value` (at once if it does now).
    Sampled only once the time step settled: on Icarus a combinational output can pass
    through a value for a moment while the registers it comes from update one by one
    (seen: close_ready glitching high when ch_valid falls and the clear starts). Callers
    must await a clock edge before driving anything."""
    from cocotb.triggers import FallingEdge, ReadOnly, RisingEdge, current_gpi_trigger

    from efgcn_tb.watchdog import awaiting
    with awaiting(f"{sig._name} = {value}"):      # named if the test's bound passes
        while True:
            if not isinstance(current_gpi_trigger(), ReadOnly):
                await ReadOnly()
            if int(sig.value) == value:
                return
            await (RisingEdge(sig) if value else FallingEdge(sig))
