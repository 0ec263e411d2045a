"""Board runtime: one API, several backends, the network head on the host (contracts §9).

A backend turns packed input beats into output bursts (uint64 beats, one burst per 4x4xdim
grid, in order); `Runtime` splits the stream into segments at RESET beats, numbers the grids
of each segment from the output period of its first timed beat, runs the integer head (max
over the last four grids, Linear 16*dim -> classes) and yields one prediction every
TIME_WINDOW/4 with the period's end time.

Backends: `golden` (the bit-exact model), `sim` (the RTL in Verilator through cocotb, see
efgcn_tb/top_runtime.py), `pynq` (the ZCU104 overlay; needs the `pynq` package on the board).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from efgcn import regmap
from efgcn.config import Config
from efgcn.golden import packing, pipeline, stream
from efgcn.golden.quant import QuantParams


@dataclasses.dataclass
class TimedPrediction:
    segment: int
    period: int
    end_us: int                 # end of the output period, in the segment's stream time
    label: int
    logits: list[int]


class GoldenBackend:
    """The bit-exact golden model, streaming (`efgcn.golden.pipeline.stream`): memory stays
    bounded however long the stream, and a long silence costs O(1) per output period."""
    name = "golden"

    def __init__(self, cfg: Config, params: QuantParams):
        self.cfg, self.params = cfg, params

    def periods(self, beats: np.ndarray):
        """(segment, period, burst) of every output grid, in order, as they are produced."""
        for p in pipeline.stream(self.cfg, self.params, beats=beats):
            yield p.seg, p.period, packing.grid_to_beats(p.grid)

    def process(self, beats: np.ndarray) -> list[np.ndarray]:
        return [b for _, _, b in self.periods(beats)]


# AXI DMA v7.1 in direct register mode (PG021 v7.1 "Register Space"): byte offsets of the
# registers the runtime reads, and the DMASR bits (MM2S_DMASR and S2MM_DMASR alike).
DMA_REGS = {"MM2S_DMACR": 0x00, "MM2S_DMASR": 0x04, "MM2S_LENGTH": 0x28,
            "S2MM_DMACR": 0x30, "S2MM_DMASR": 0x34, "S2MM_LENGTH": 0x58}
DMASR_BITS = {0: "Halted", 1: "Idle", 3: "SGIncld", 4: "DMAIntErr", 5: "DMASlvErr",
              6: "DMADecErr", 8: "SGIntErr", 9: "SGSlvErr", 10: "SGDecErr", 12: "IOC_Irq",
              13: "Dly_Irq", 14: "Err_Irq"}
DMASR_HALTED, DMASR_IDLE = 1 << 0, 1 << 1
DMASR_ERRORS = sum(1 << b for b in (4, 5, 6, 8, 9, 10))


def describe_dmasr(value: int) -> str:
    """0x00004011 (Halted, DMAIntErr, Err_Irq)."""
    names = [n for b, n in DMASR_BITS.items() if value >> b & 1]
    return f"{value:#010x} ({', '.join(names) or 'running'})"


class BoardError(RuntimeError):
    """The overlay did something the runtime can detect as wrong: a DMA error or halt, a
    short or long transfer, a wrong core, no progress. The message is one line with the
    register state."""


class PynqBackend:
    """ZCU104 overlay built by vivado/ (efgcn_ip_wrap + AXI DMA in simple mode).

    The input and output DMA channels run together: one S2MM transfer (one grid, 2*dim
    beats) is kept armed while the MM2S transfers go out, because the core back-pressures
    its input while a finished grid cannot leave (a send-everything-then-receive loop would
    hang as soon as the core holds a grid). Channels are polled through `.idle` (pynq's
    DMASR idle bit); `timeout_s` without progress raises with the status registers.

    What it detects (each raises BoardError naming the register state): an error bit in
    MM2S_DMASR or S2MM_DMASR (PG021: DMAIntErr, DMASlvErr, DMADecErr; checked at every poll,
    since a channel that stops on an error never turns idle), a channel that halted while a
    transfer was due, an S2MM transfer whose S2MM_LENGTH (the bytes the DMA really wrote,
    PG021) is not one grid of 2*dim beats of 8 bytes (a TLAST early or late), more or fewer
    grids than the input closes (GRIDS_OUT), an ID or CONFIG word of another core.
    Buffers: the input is flushed before MM2S reads it; a received grid is read only after
    `recv.wait()` (pynq invalidates a cacheable buffer there) and an explicit invalidate.

    Limits: MM2S transfers of at most `max_beats` beats (the DMA's buffer-length register,
    c_sg_length_width = 26 bits, allows 8 Mi beats); the number of grids to expect is
    computed from the input with the golden input stage, so the caller must end a stream
    with ADVANCE/RESET beats that close its last period; polling costs one CPU core.
    Tested against a fake overlay with back-pressure and injected faults
    (tests/test_runtime.py), never on a board.

    Registers (efgcn.regmap): the ID word is checked once (a bitstream with another register
    map is refused); counters are read after a CTRL snapshot (LO, HI of one consistent set)
    and differenced modulo 2^64. PYNQ's MMIO read returns the data only, not RRESP, so an
    access the core answers with SLVERR (unmapped word, read-only write) reads as 0 here
    unnoticed: every word this class touches is a mapped one."""
    name = "pynq"

    def __init__(self, cfg: Config, params: QuantParams, bitfile: str | None = None,
                 overlay=None, allocate=None, max_beats: int = 1 << 20,
                 timeout_s: float = 10.0):
        if overlay is None:
            import pynq                                   # only on the board
            overlay, allocate = pynq.Overlay(bitfile), pynq.allocate
        self.cfg, self.ov, self.allocate, self.max_beats = cfg, overlay, allocate, max_beats
        self.timeout_s = timeout_s
        self.dma = overlay.axi_dma_0
        self.regs = overlay.efgcn_ip_wrap_0
        core_id = self.read_reg(regmap.word("ID"))
        if core_id != regmap.CORE_ID:
            raise BoardError(f"pynq: the core's ID word is {core_id:#010x}, this runtime "
                             f"speaks register map {regmap.CORE_ID:#010x} (rebuild the "
                             f"bitstream or use a matching efgcn)")
        word = self.read_reg(regmap.word("CONFIG"))
        if word != regmap.config_word(cfg):
            raise BoardError(f"pynq: the core's CONFIG word is {word:#010x}, configuration "
                             f"{cfg.name} needs {regmap.config_word(cfg):#010x}: the "
                             f"bitstream was built for another configuration")

    def read_reg(self, word: int) -> int:
        return int(self.regs.read(4 * word))

    def write_reg(self, word: int, value: int) -> None:
        self.regs.write(4 * word, int(value))

    def read_dma(self, name: str) -> int:
        return int(self.dma.read(DMA_REGS[name]))

    def read_counters(self) -> dict[str, int]:
        """Every 64-bit status counter, from one CTRL snapshot (consistent with each other)."""
        self.write_reg(regmap.word("CTRL"), 1 << regmap.CTRL_SNAPSHOT)
        out = {}
        for name in regmap.COUNTERS:
            lo = self.read_reg(regmap.word(f"{name}_LO"))
            out[name] = lo | self.read_reg(regmap.word(f"{name}_HI")) << 32
        return out

    def grids_out(self) -> int:
        return self.read_counters()["GRIDS_OUT"]

    def state(self) -> str:
        """The register state for an error line: both DMASRs, S2MM_LENGTH, core STATUS."""
        return (f"MM2S_DMASR={describe_dmasr(self.read_dma('MM2S_DMASR'))}, "
                f"S2MM_DMASR={describe_dmasr(self.read_dma('S2MM_DMASR'))}, "
                f"S2MM_LENGTH={self.read_dma('S2MM_LENGTH')}, "
                f"core STATUS={self.read_reg(regmap.word('STATUS')):#x}")

    def check_channel(self, ch: str, what: str) -> int:
        """Raise if `ch` (MM2S or S2MM) shows an error bit or has halted; its DMASR."""
        sr = self.read_dma(f"{ch}_DMASR")
        if sr & DMASR_ERRORS:
            raise BoardError(f"pynq: {what}: the AXI DMA {ch} channel stopped with an error, "
                             f"{ch}_DMASR={describe_dmasr(sr)} (PG021: DMAIntErr = a stream "
                             f"longer than the buffer or a zero length, DMASlvErr/DMADecErr = "
                             f"the memory side answered SLVERR/DECERR); {self.state()}")
        if sr & DMASR_HALTED:
            raise BoardError(f"pynq: {what}: the AXI DMA {ch} channel is halted "
                             f"({ch}_DMASR={describe_dmasr(sr)}: reset or stopped); "
                             f"{self.state()}")
        return sr

    def process(self, beats: np.ndarray) -> list[np.ndarray]:
        import time
        beats = np.asarray(beats, dtype=np.uint64)
        expect = expected_grids(self.cfg, beats)
        grids_before = self.grids_out()
        send, recv = self.dma.sendchannel, self.dma.recvchannel
        burst = 2 * self.cfg.dim(5)
        out: list[np.ndarray] = []
        rbuf = None
        last = time.monotonic()

        def pump() -> None:
            nonlocal rbuf, last
            if rbuf is not None:
                what = f"grid {len(out)} of {expect}"
                self.check_channel("S2MM", what)
                if recv.idle:
                    recv.wait()                       # pynq invalidates a cacheable buffer
                    n = self.read_dma("S2MM_LENGTH")
                    if n != 8 * burst:
                        raise BoardError(
                            f"pynq: {what}: S2MM wrote {n} bytes, one grid is {8 * burst} "
                            f"(2*dim = {burst} beats of 8 bytes): TLAST came "
                            f"{'early' if n < 8 * burst else 'late'}; {self.state()}")
                    _invalidate(rbuf)
                    out.append(np.array(rbuf, dtype=np.uint64))
                    _free(rbuf)
                    rbuf, last = None, time.monotonic()
            if rbuf is None and len(out) < expect:
                rbuf = self.allocate(shape=(burst,), dtype=np.uint64)
                recv.transfer(rbuf)
            if time.monotonic() - last > self.timeout_s:
                raise BoardError(
                    f"pynq: no progress for {self.timeout_s} s ({len(out)}/{expect} grids; "
                    f"grids out {regmap.counter_delta(self.grids_out(), grids_before)}; "
                    f"{self.state()})")

        try:
            pump()
            for k, lo in enumerate(range(0, len(beats), self.max_beats)):
                chunk = beats[lo:lo + self.max_beats]
                inbuf = self.allocate(shape=(len(chunk),), dtype=np.uint64)
                inbuf[:] = chunk
                _flush(inbuf)                          # MM2S reads memory, not the cache
                send.transfer(inbuf)
                what = f"input transfer {k} ({len(chunk)} beats from beat {lo})"
                while not send.idle:
                    self.check_channel("MM2S", what)
                    pump()
                self.check_channel("MM2S", what)
                send.wait()
                last = time.monotonic()
                _free(inbuf)
            while len(out) < expect:
                pump()
        finally:
            if rbuf is not None:
                _free(rbuf)
        done = regmap.counter_delta(self.grids_out(), grids_before)
        if done != expect:
            raise BoardError(f"pynq: the core reports {done} grids (GRIDS_OUT), the input "
                             f"closes {expect}; {self.state()}")
        return out


def _flush(buf) -> None:
    """Write a cacheable pynq buffer back to memory before the DMA reads it."""
    flush = getattr(buf, "flush", None)
    if flush is not None:
        flush()


def _invalidate(buf) -> None:
    """Drop a cacheable pynq buffer's cache lines before the CPU reads what the DMA wrote."""
    inv = getattr(buf, "invalidate", None)
    if inv is not None:
        inv()


def _free(buf) -> None:
    """Give a pynq contiguous buffer back (plain numpy arrays have nothing to free)."""
    free = getattr(buf, "freebuffer", None)
    if free is not None:
        free()


def _period_runs(cfg: Config, beats: np.ndarray):
    """(segment, first period, end period) per run of CLOSE tokens, from the golden input stage
    chunk by chunk (a run closes channels lo..hi-1, so it ends periods lo//cpo .. hi//cpo - 1:
    period k ends with channel k*cpo + cpo - 1)."""
    norm = stream.Normaliser(cfg)
    per = stream.channels_per_output(cfg)
    chunk = pipeline.CHUNK
    for a in range(0, len(beats), chunk):
        ops = norm.feed(*stream.beat_fields(beats[a:a + chunk], a)).ops
        for op in ops[ops["kind"] == stream.TOK_CLOSE]:
            lo, hi = int(op["lo"]) // per, int(op["hi"]) // per
            if hi > lo:
                yield int(op["seg"]), lo, hi


def expected_grids(cfg: Config, beats: np.ndarray) -> int:
    """How many output bursts a stream produces (from the golden input stage alone)."""
    return sum(hi - lo for _, lo, hi in _period_runs(cfg, np.asarray(beats, np.uint64)))


def segment_periods(cfg: Config, beats: np.ndarray):
    """(segment, period) of every output grid, in order, from the golden input stage
    (an iterator: a long silence is many periods)."""
    for seg, lo, hi in _period_runs(cfg, np.asarray(beats, np.uint64)):
        for k in range(lo, hi):
            yield seg, k


class Runtime:
    def __init__(self, cfg: Config, params: QuantParams, backend):
        if params.head is None:
            raise ValueError("the model bundle has no head")
        self.cfg, self.params, self.backend = cfg, params, backend

    def run(self, events: np.ndarray | None = None, beats: np.ndarray | None = None
            ) -> list[TimedPrediction]:
        return list(self.stream(events, beats))

    def stream(self, events: np.ndarray | None = None, beats: np.ndarray | None = None):
        """Predictions one by one as the backend produces grids. Events are converted to beats
        as the host sends them (`packing.events_to_beats`: ADVANCE beats fill gaps of 2^31 us
        or more, so any gap in a file reaches the core exactly)."""
        cfg = self.cfg
        beats = packing.events_to_beats(events, cfg.sensor_w, cfg.sensor_h) if beats is None \
            else np.asarray(beats, np.uint64)
        if hasattr(self.backend, "periods"):             # a streaming backend numbers its grids
            where_bursts = self.backend.periods(beats)
        else:
            bursts = self.backend.process(beats)
            where = list(segment_periods(cfg, beats))
            if len(bursts) != len(where):
                raise RuntimeError(f"{self.backend.name}: {len(bursts)} grids, expected "
                                   f"{len(where)}")
            where_bursts = ((seg, k, b) for (seg, k), b in zip(where, bursts))
        dim = cfg.dim(5)
        head = pipeline.Head(self.params, self.params.layers[4].zp_out)
        period_us = cfg.tick_us * cfg.ticks_per_output
        for seg, k, b in where_bursts:
            p = head.push(seg, k, packing.beats_to_grid(b, dim).astype(np.int64))
            yield TimedPrediction(p.seg, p.period, int((p.period + 1) * period_us), p.label,
                                  p.logits.tolist())


def make_backend(name: str, cfg: Config, params: QuantParams, **kw):
    if name == "golden":
        return GoldenBackend(cfg, params)
    if name == "pynq":
        return PynqBackend(cfg, params, **kw)
    if name == "sim":
        from efgcn.sim_backend import SimBackend       # needs the RTL and a simulator
        return SimBackend(cfg, params, **kw)
    raise ValueError(f"unknown backend {name!r} (golden, sim, pynq)")
