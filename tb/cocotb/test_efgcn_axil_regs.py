"""cocotb tests for rtl/sv/efgcn_axil_regs.sv; the pytest entry and sim_args() are at the bottom.

The simulation top is tb/cocotb/hdl/efgcn_axil_regs_tb.sv: the bridge (with the real register
map's decode masks, REGMAP_RD/REGMAP_WR of the generated efgcn_cfg_pkg) in front of a model
of efgcn_top's register port (64 words, word 0 the read-only ID, read data valid only the
cycle after reg_rd, poison otherwise). The model answers every word; which accesses pass is
the bridge's decision, and the test takes the map from efgcn.regmap. A monitor watches the
register port every cycle (sampled at the falling edge, where the inputs driven after the
rising edge have settled) and checks:

* reg_rd and reg_wr never in the same cycle;
* the register writes are exactly the AXI writes with a strobe to a writable word, in order,
  with the address's word bits and the unstrobed bytes zeroed; no write for wstrb = 0;
* exactly one register read per AXI read of a mapped word, and every such R beat carries the
  model's word at the time of its register read, with OKAY;
* SLVERR, and no register access, for everything else: a read of an unmapped word (rdata 0),
  a write of an unmapped or read-only word, and any address above the 64-word map in the
  4 KiB window (no aliasing).

Traffic: cocotbext-axi's AxiLiteMaster with pause generators on all five channels (AW/W skew,
B/R back-pressure), plus pin-level tests for the orderings a BFM does not produce (W long
before AW, AW long before W, wstrb = 0, held B/R with a second request waiting, reset with
everything pending).
"""
from __future__ import annotations

import itertools
import random
from collections import deque
from pathlib import Path

import cocotb
import pytest
from cocotb.triggers import FallingEdge, ReadOnly, RisingEdge

from efgcn_tb.clock import TB

from efgcn import regmap

ID = 0xEFC0_0001                  # the tb model's word 0 (not the core's id)
N_WORDS = regmap.N_WORDS
OKAY, SLVERR = 0, 2
READABLE = [w for w in range(N_WORDS) if regmap.readable(w)]
WRITABLE = [w for w in range(N_WORDS) if regmap.writable(w)]
UNMAPPED = [w for w in range(N_WORDS) if not regmap.readable(w)]
RO = [w for w in READABLE if w not in WRITABLE]
RW = [w for w in WRITABLE if regmap.WORDS.get("CTRL") != w]   # read/write words (not CTRL)
WR_A, WR_B = RW[0], RW[-1]        # two of them for the pin tests


def initial_word(i: int) -> int:
    return ID if i == 0 else 0x5A00_0000 + i


def strobe_mask(strb: int) -> int:
    return sum(0xFF << (8 * b) for b in range(4) if strb >> b & 1)


class RegsTB(TB):
    def __init__(self, dut):
        super().__init__(dut)
        self.addr_w = len(dut.s_axil_awaddr)
        self.rng = random.Random(cocotb.RANDOM_SEED)
        self.model = [initial_word(i) for i in range(N_WORDS)]
        self.reg_writes: list[tuple[int, int]] = []   # (word, data) as seen on the port
        self.reg_reads: deque[tuple[int, int]] = deque()  # (word, model value then)
        self.n_reg_reads = 0
        self.cycle = 0
        self.monitor = None
        # a request waits at most for the response ahead of it, which the tests hold for a
        # pause run (<= 8 cycles) or a few pin-level cycles: far below the whole map's reads
        for ch in ("aw", "w", "ar"):
            self.watch(ch, f"s_axil_{ch}valid", f"s_axil_{ch}ready", 4 * N_WORDS)

    async def reset(self, cycles: int = 4) -> None:
        await super().reset(cycles)
        self.model = [initial_word(i) for i in range(N_WORDS)]  # the HDL model resets too

    def start_monitor(self) -> None:
        self.monitor = cocotb.start_soon(self._monitor())

    async def _monitor(self) -> None:
        dut = self.dut
        while True:
            await FallingEdge(self.clk)
            await ReadOnly()
            self.cycle += 1
            if int(dut.rst_i.value):
                continue
            rd, wr = int(dut.reg_rd_o.value), int(dut.reg_wr_o.value)
            assert not (rd and wr), f"cycle {self.cycle}: reg_rd and reg_wr together"
            if wr:
                word, data = int(dut.reg_addr_o.value), int(dut.reg_wdata_o.value)
                self.reg_writes.append((word, data))
                if word != 0:
                    self.model[word] = data
            if rd:
                word = int(dut.reg_addr_o.value)
                self.reg_reads.append((word, self.model[word]))
                self.n_reg_reads += 1

    def addr(self, word: int, byte: int = 0) -> int:
        """The byte address of `word` (inside the 256-byte map)."""
        return (word << 2) | byte

    def addr_above(self, word: int) -> int:
        """An address of the window above the map (random non-zero upper bits) whose low
        bits are `word`: SLVERR, never an alias of `word`."""
        assert self.addr_w > 8
        hi = 0
        while hi == 0:
            hi = self.rng.getrandbits(self.addr_w - 8)
        return hi << 8 | (word << 2)

    def idle_inputs(self) -> None:
        dut = self.dut
        for name in ("awaddr", "awprot", "awvalid", "wdata", "wstrb", "wvalid", "bready",
                     "araddr", "arprot", "arvalid", "rready"):
            getattr(dut, f"s_axil_{name}").value = 0


def pauses(kind: str, rng: random.Random):
    if kind == "none":
        return None
    if kind == "cycle":
        return itertools.cycle([1, 1, 0])
    if kind == "long":
        return itertools.cycle([1] * 7 + [0])
    return (rng.random() < 0.45 for _ in itertools.count())


# cycles of one AXI-Lite access through the master: two beats, each behind a pause run of
# up to 8 cycles ("long"), and the response
TXN_CYCLES = 2 * 8 + 4


async def new_master_tb(dut, aw="none", w="none", b="none", ar="none", r="none", *, txns: int):
    from cocotbext.axi import AxiLiteBus, AxiLiteMaster
    tb = RegsTB(dut)
    tb.bound(txns * TXN_CYCLES, f"{txns} AXI-Lite accesses")
    tb.master = AxiLiteMaster(AxiLiteBus.from_prefix(dut, "s_axil"), dut.clk_i, dut.rst_i)
    wr, rd = tb.master.write_if, tb.master.read_if
    for chan, kind in ((wr.aw_channel, aw), (wr.w_channel, w), (wr.b_channel, b),
                       (rd.ar_channel, ar), (rd.r_channel, r)):
        gen = pauses(kind, tb.rng)
        if gen is not None:
            chan.set_pause_generator(gen)
    await tb.reset()
    tb.start_monitor()
    return tb


async def read_word(tb: RegsTB, word: int) -> int:
    resp = await tb.master.read(tb.addr(word), 4)
    assert resp.resp == OKAY, f"read of word {word}: resp {resp.resp}"
    return int.from_bytes(resp.data, "little")


async def read_err(tb: RegsTB, addr: int) -> None:
    """A read that must answer SLVERR with data 0 and not reach the register port."""
    n = tb.n_reg_reads
    resp = await tb.master.read(addr, 4)
    got = int.from_bytes(resp.data, "little")
    assert resp.resp == SLVERR and got == 0, f"read of 0x{addr:x}: resp {resp.resp}, 0x{got:08x}"
    assert tb.n_reg_reads == n, f"read of 0x{addr:x} reached the register port"


def test_the_map_has_every_kind_of_word():
    """The cases below are meaningful only if the map has RO, writable and unmapped words."""
    assert RO and WRITABLE and UNMAPPED and 0 in RO and N_WORDS - 1 in UNMAPPED


@cocotb.test
async def regs_id_and_reset_values(dut):
    """Every mapped word reads its reset value (word 0 the ID) with OKAY; every unmapped one
    answers SLVERR with 0, without a register read."""
    tb = await new_master_tb(dut, txns=N_WORDS)
    for word in range(N_WORDS):
        if word in READABLE:
            got = await read_word(tb, word)
            assert got == initial_word(word), f"word {word}: 0x{got:08x}"
        else:
            await read_err(tb, tb.addr(word))
    assert tb.n_reg_reads == len(READABLE) and not tb.reg_writes


@cocotb.test
@cocotb.parametrize(aw=["none", "random"], w=["none", "long"], b=["none", "random"])
async def regs_write_read_back(dut, aw, w, b):
    """Write every word once with random data: writable words answer OKAY and are written,
    read-only and unmapped ones answer SLVERR and are not; read all back."""
    tb = await new_master_tb(dut, aw=aw, w=w, b=b, ar="random", r="cycle",
                             txns=N_WORDS + len(READABLE))
    sent = []
    for word in tb.rng.sample(range(N_WORDS), N_WORDS):
        data = tb.rng.getrandbits(32)
        resp = await tb.master.write(tb.addr(word), data.to_bytes(4, "little"))
        assert resp.resp == (OKAY if word in WRITABLE else SLVERR), f"word {word}: {resp.resp}"
        if word in WRITABLE:
            sent.append((word, data))
    assert tb.reg_writes == sent, "register writes differ from the writable AXI writes"
    for word in READABLE:
        want = dict(sent).get(word, initial_word(word))
        got = await read_word(tb, word)
        assert got == want, f"word {word}: 0x{got:08x}, want 0x{want:08x}"
    assert tb.n_reg_reads == len(READABLE)


@cocotb.test
async def regs_no_aliasing_above_the_map(dut):
    """ADDR_W > 8: every address above the 64-word map answers SLVERR (read 0, write
    ignored), also where its low bits name a mapped, writable word."""
    tb = await new_master_tb(dut, txns=3 * len(WRITABLE) + 14)
    if tb.addr_w <= 8:
        return
    for word in [0, *WRITABLE, *tb.rng.sample(READABLE, 4), UNMAPPED[0]]:
        await read_err(tb, tb.addr_above(word))
        resp = await tb.master.write(tb.addr_above(word), (0x1234_5678).to_bytes(4, "little"))
        assert resp.resp == SLVERR, f"write above the map (word {word}): {resp.resp}"
    await read_err(tb, (1 << tb.addr_w) - 4)          # the last word of the window
    assert not tb.reg_writes and tb.n_reg_reads == 0
    for word in WRITABLE:                             # the words themselves are untouched
        if word in READABLE:
            assert await read_word(tb, word) == initial_word(word)


@cocotb.test
@cocotb.parametrize(stall=["none", "cycle", "random"])
async def regs_concurrent_traffic(dut, stall):
    """Many reads and writes in flight at once with stalls everywhere: the register port
    sees each write once, in order; each R beat has the word as it was at its register read."""
    tb = await new_master_tb(dut, aw=stall, w="random" if stall != "none" else "none",
                             b=stall, ar=stall, r="random" if stall != "none" else "none",
                             txns=120)
    # hot words, so reads and writes collide: writable ones, a read-only one, unmapped ones
    words = [*WRITABLE, *WRITABLE, RO[0], RO[-1], UNMAPPED[0], UNMAPPED[-1]]
    writes, reads = [], []
    for _ in range(120):
        word = tb.rng.choice(words)
        if tb.rng.random() < 0.5:
            data = tb.rng.getrandbits(32)
            writes.append(((word, data), tb.master.init_write(tb.addr(word),
                                                               data.to_bytes(4, "little"))))
        else:
            reads.append((word, tb.master.init_read(tb.addr(word), 4)))
    for _, ev in writes + reads:
        await ev.wait()
    for (word, _), ev in writes:
        assert ev.data.resp == (OKAY if word in WRITABLE else SLVERR), f"write of word {word}"
    assert tb.reg_writes == [wd for wd, _ in writes if wd[0] in WRITABLE], \
        "register writes differ from the writable AXI writes"
    n_mapped = sum(word in READABLE for word, _ in reads)
    assert tb.n_reg_reads == n_mapped, f"{tb.n_reg_reads} register reads for {n_mapped}"
    for word, ev in reads:  # reads complete in order, one register read each mapped one
        got = int.from_bytes(ev.data.data, "little")
        if word not in READABLE:
            assert ev.data.resp == SLVERR and got == 0, f"read of unmapped word {word}"
            continue
        reg_word, want = tb.reg_reads.popleft()
        assert ev.data.resp == OKAY
        assert reg_word == word, f"read of word {word} went to word {reg_word}"
        assert got == want, f"word {word}: read 0x{got:08x}, the register held 0x{want:08x}"
    assert len(tb.reg_writes) > 20 and n_mapped > 20


@cocotb.test
async def regs_byte_strobes(dut):
    """Partial writes: the strobed bytes land, the others are written as zero."""
    tb = await new_master_tb(dut, txns=20)
    w = WR_A
    for byte in range(4):
        for length in range(1, 5 - byte):
            payload = bytes(tb.rng.getrandbits(8) for _ in range(length))
            await tb.master.write(tb.addr(w, byte), payload)
            word, data = tb.reg_writes[-1]
            want = int.from_bytes(payload, "little") << (8 * byte)
            assert word == w and data == want, f"byte {byte} len {length}: 0x{data:08x}"
            assert await read_word(tb, w) == want


# ---- pin-level tests ---------------------------------------------------------------------

class Pins:
    """Drive the AXI-Lite pins by hand: set on the falling edge, sample at ReadOnly after it."""

    def __init__(self, tb: RegsTB):
        self.tb, self.dut = tb, tb.dut

    async def cycle(self, **drive) -> dict:
        """One clock: apply `drive` (s_axil_<name> = value) at the falling edge, then return
        the outputs as the rising edge will see them."""
        dut = self.dut
        await FallingEdge(self.tb.clk)
        for name, value in drive.items():
            getattr(dut, f"s_axil_{name}").value = value
        await ReadOnly()
        return {n: int(getattr(dut, f"s_axil_{n}").value)
                for n in ("awready", "wready", "bvalid", "bresp", "arready", "rvalid",
                          "rresp", "rdata")}


async def new_pin_tb(dut, cycles: int) -> tuple[RegsTB, Pins]:
    """cycles: the pin-level cycles the test steps (its deadline)."""
    tb = RegsTB(dut)
    tb.bound(cycles, f"{cycles} pin-level cycles")
    tb.idle_inputs()
    await tb.reset()
    tb.start_monitor()
    return tb, Pins(tb)


@cocotb.test
async def pins_w_before_aw_and_held_b(dut):
    """W long before AW; B held by bready low while a second write waits in the holding
    registers: exactly one register write per AXI write, the second only after B is taken."""
    tb, p = await new_pin_tb(dut, 40)      # the cycles stepped below
    o = await p.cycle(wvalid=1, wdata=0x1111_2222, wstrb=0xF)
    assert o["wready"] == 1
    o = await p.cycle(wvalid=0)                     # W taken; AW not yet
    assert o["wready"] == 0 and o["awready"] == 1
    for _ in range(6):
        o = await p.cycle()
        assert o["bvalid"] == 0 and o["wready"] == 0
    assert not tb.reg_writes, "a write was issued without its address"
    o = await p.cycle(awvalid=1, awaddr=tb.addr(WR_A))
    assert o["awready"] == 1
    await p.cycle(awvalid=0)
    for _ in range(3):
        o = await p.cycle()
        if o["bvalid"]:
            break
    assert o["bvalid"] == 1 and o["bresp"] == OKAY
    assert tb.reg_writes == [(WR_A, 0x1111_2222)]
    # a second write arrives while B is held: accepted, not issued
    await p.cycle(awvalid=1, awaddr=tb.addr(WR_B), wvalid=1, wdata=0x3333_4444, wstrb=0xF)
    await p.cycle(awvalid=0, wvalid=0)
    for _ in range(10):
        o = await p.cycle()
        assert o["bvalid"] == 1 and o["awready"] == 0 and o["wready"] == 0
    assert tb.reg_writes == [(WR_A, 0x1111_2222)], "second write issued while B was held"
    await p.cycle(bready=1)                         # first B taken at this edge
    seen_second = False
    for _ in range(4):
        o = await p.cycle(bready=0)
        seen_second |= bool(o["bvalid"])
    assert seen_second and tb.reg_writes == [(WR_A, 0x1111_2222), (WR_B, 0x3333_4444)]
    await p.cycle(bready=1)
    o = await p.cycle(bready=0)
    assert o["bvalid"] == 0
    assert len(tb.reg_writes) == 2


@cocotb.test
async def pins_aw_before_w_and_zero_strobe(dut):
    """AW long before W; a write with wstrb = 0 is answered OKAY and writes nothing."""
    tb, p = await new_pin_tb(dut, 30)      # the cycles stepped below
    await p.cycle(awvalid=1, awaddr=tb.addr(WR_A), bready=1)
    o = await p.cycle(awvalid=0)
    assert o["awready"] == 0 and o["wready"] == 1
    for _ in range(8):
        assert (await p.cycle())["bvalid"] == 0
    await p.cycle(wvalid=1, wdata=0xCAFE_F00D, wstrb=0xF)
    await p.cycle(wvalid=0)
    for _ in range(3):
        await p.cycle()
    assert tb.reg_writes == [(WR_A, 0xCAFE_F00D)]
    # zero strobes
    await p.cycle(awvalid=1, awaddr=tb.addr(WR_A), wvalid=1, wdata=0x0BAD_0BAD, wstrb=0)
    await p.cycle(awvalid=0, wvalid=0, bready=0)
    for _ in range(3):
        o = await p.cycle()
        if o["bvalid"]:
            break
    assert o["bvalid"] == 1 and o["bresp"] == OKAY
    await p.cycle(bready=1)
    assert tb.reg_writes == [(WR_A, 0xCAFE_F00D)], "a wstrb = 0 write reached the register port"
    assert tb.model[WR_A] == 0xCAFE_F00D


@cocotb.test
async def pins_held_r_and_second_read(dut):
    """R held by rready low: rvalid and rdata stay; a second AR waits in the holding register
    and is issued only once R is taken; one register read per AR."""
    tb, p = await new_pin_tb(dut, 35)      # the cycles stepped below
    await p.cycle(arvalid=1, araddr=tb.addr(0))
    await p.cycle(arvalid=0)
    for _ in range(4):
        o = await p.cycle()
        if o["rvalid"]:
            break
    assert o["rvalid"] == 1 and o["rdata"] == ID and o["rresp"] == OKAY
    o = await p.cycle(arvalid=1, araddr=tb.addr(7))
    assert o["arready"] == 1
    await p.cycle(arvalid=0)
    for _ in range(10):
        o = await p.cycle()
        assert o["rvalid"] == 1 and o["rdata"] == ID, "R changed while held"
        assert o["arready"] == 0
    assert tb.n_reg_reads == 1, "second read issued while R was held"
    await p.cycle(rready=1)
    o = await p.cycle(rready=0)
    for _ in range(4):
        if o["rvalid"]:
            break
        o = await p.cycle()
    assert o["rvalid"] == 1 and o["rdata"] == initial_word(7)
    await p.cycle(rready=1)
    o = await p.cycle(rready=0)
    assert o["rvalid"] == 0 and tb.n_reg_reads == 2


@cocotb.test
async def pins_reset_with_everything_pending(dut):
    """Reset while AW, W, B, AR and R are all occupied: afterwards all idle, ready again,
    and no access from before the reset is issued."""
    tb, p = await new_pin_tb(dut, 35)      # the cycles stepped below
    await p.cycle(awvalid=1, awaddr=tb.addr(WR_A), wvalid=1, wdata=1, wstrb=0xF,
                  arvalid=1, araddr=tb.addr(RO[1]))
    for _ in range(5):                              # B and R come up and are held
        o = await p.cycle(awvalid=0, wvalid=0, arvalid=0)
    assert o["bvalid"] == 1 and o["rvalid"] == 1
    assert o["awready"] == 1 and o["wready"] == 1 and o["arready"] == 1
    await p.cycle(awvalid=1, awaddr=tb.addr(WR_B), wvalid=1, wdata=2, wstrb=0xF,
                  arvalid=1, araddr=tb.addr(RO[2]))  # taken into the holding registers
    o = await p.cycle(awvalid=0, wvalid=0, arvalid=0)
    assert o["bvalid"] == 1 and o["rvalid"] == 1
    assert o["awready"] == 0 and o["wready"] == 0 and o["arready"] == 0
    assert len(tb.reg_writes) == 1 and tb.n_reg_reads == 1
    writes, reads = len(tb.reg_writes), tb.n_reg_reads
    await FallingEdge(tb.clk)
    await tb.reset(2)
    for _ in range(6):
        o = await p.cycle()
        assert o["bvalid"] == 0 and o["rvalid"] == 0
        assert o["awready"] == 1 and o["wready"] == 1 and o["arready"] == 1
    assert len(tb.reg_writes) == writes and tb.n_reg_reads == reads
    await p.cycle(arvalid=1, araddr=tb.addr(0), rready=1)
    await p.cycle(arvalid=0)
    for _ in range(4):
        o = await p.cycle()
        if o["rvalid"]:
            break
    assert o["rvalid"] == 1 and o["rdata"] == ID


@cocotb.test
async def pins_throughput(dut):
    """With valid and ready always high: a write every 2 cycles, a read every 3, and a
    write plus a read every 3 when both stream (round robin, neither starves)."""
    tb, p = await new_pin_tb(dut, 6 * (3 * 24 + 8))   # 2 x 3 streams of n = 24, <= 3 cycles each

    async def stream(n: int, write: bool, read: bool, aw: int, ar: int) -> int:
        done_w = done_r = 0
        cycles = 0
        await p.cycle(bready=1, rready=1, wstrb=0xF, wdata=0x1234,
                      awaddr=tb.addr(aw), araddr=tb.addr(ar),
                      awvalid=int(write), wvalid=int(write), arvalid=int(read))
        while (write and done_w < n) or (read and done_r < n):
            o = await p.cycle()
            cycles += 1
            done_w += o["bvalid"]
            done_r += o["rvalid"]
            if o["bvalid"]:
                assert o["bresp"] == (OKAY if aw in WRITABLE else SLVERR)
            if o["rvalid"]:
                assert o["rresp"] == (OKAY if ar in READABLE else SLVERR)
            assert cycles < 10 * n, "stalled"
        await p.cycle(awvalid=0, wvalid=0, arvalid=0)
        for _ in range(6):
            await p.cycle()
        return cycles

    n = 24
    for kind, aw, ar in (("mapped", WR_A, RO[1]), ("SLVERR", RO[0], UNMAPPED[0])):
        cw = await stream(n, True, False, aw, ar)
        cr = await stream(n, False, True, aw, ar)
        cb = await stream(n, True, True, aw, ar)
        tb.log.info("%s: cycles for %d accesses: writes %d, reads %d, both %d", kind, n, cw,
                    cr, cb)
        assert cw <= 2 * n + 2, f"{kind} writes: {cw} cycles for {n}"
        assert cr <= 3 * n + 3, f"{kind} reads: {cr} cycles for {n}"
        assert cb <= 3 * n + 3, f"{kind} mixed: {cb} cycles for {n} of each"


@cocotb.test
async def pins_slverr_held_and_not_sticky(dut):
    """An unmapped read answers SLVERR with rdata 0, held stable under rready low, and never
    pulses reg_rd; a write of a read-only word answers SLVERR (also with wstrb = 0) and
    never pulses reg_wr; the next mapped accesses answer OKAY again."""
    tb, p = await new_pin_tb(dut, 50)      # the cycles stepped below
    await p.cycle(arvalid=1, araddr=tb.addr(UNMAPPED[0]))
    await p.cycle(arvalid=0)
    for _ in range(4):
        o = await p.cycle()
        if o["rvalid"]:
            break
    for _ in range(5):
        assert o["rvalid"] == 1 and o["rresp"] == SLVERR and o["rdata"] == 0, o
        o = await p.cycle()
    await p.cycle(rready=1)
    await p.cycle(rready=0, arvalid=1, araddr=tb.addr(RO[1]))
    await p.cycle(arvalid=0)
    for _ in range(4):
        o = await p.cycle()
        if o["rvalid"]:
            break
    assert o["rvalid"] == 1 and o["rresp"] == OKAY and o["rdata"] == initial_word(RO[1])
    await p.cycle(rready=1)
    assert tb.n_reg_reads == 1
    for strb in (0xF, 0x0):
        await p.cycle(rready=0, awvalid=1, awaddr=tb.addr(RO[0]), wvalid=1, wdata=0x5555,
                      wstrb=strb)
        await p.cycle(awvalid=0, wvalid=0)
        for _ in range(4):
            o = await p.cycle()
            if o["bvalid"]:
                break
        assert o["bvalid"] == 1 and o["bresp"] == SLVERR
        await p.cycle(bready=1)
        await p.cycle(bready=0)
    assert not tb.reg_writes
    await p.cycle(awvalid=1, awaddr=tb.addr(WR_A), wvalid=1, wdata=0x6666, wstrb=0xF)
    await p.cycle(awvalid=0, wvalid=0)
    for _ in range(4):
        o = await p.cycle()
        if o["bvalid"]:
            break
    assert o["bvalid"] == 1 and o["bresp"] == OKAY and tb.reg_writes == [(WR_A, 0x6666)]


# ----------------------------------------------------------------------------------------------
# Build/run conventions (efgcn_tb.cli and pytest)

HERE = Path(__file__).resolve().parent
RTL = HERE.parents[1] / "rtl" / "sv"
PARAM_SETS = {
    "a8": {"ADDR_W": 8},    # exactly the 64-word map
    "a12": {"ADDR_W": 12},  # the wrapper's 4 KiB window: SLVERR above the map
}
DEFAULT = "a12"
PKG_CONFIG = "tiny-32"      # any: the register map in efgcn_cfg_pkg is the same in every one


def sim_args(config: str | None = None) -> dict:
    """efgcn_tb.runner.run() arguments for a local parameter set (the bridge needs only the
    register-map constants of a generated efgcn_cfg_pkg, the same for every configuration)."""
    from efgcn_tb.runner import config_sources
    name = config or DEFAULT
    if name not in PARAM_SETS:
        raise KeyError(f"efgcn_axil_regs: parameter sets are {list(PARAM_SETS)}, got {name!r}")
    return {"sources": [*config_sources(PKG_CONFIG), RTL / "efgcn_axil_regs.sv",
                        HERE / "hdl" / "efgcn_axil_regs_tb.sv"],
            "toplevel": "efgcn_axil_regs_tb", "parameters": PARAM_SETS[name], "config": None}


@pytest.mark.parametrize("config", list(PARAM_SETS))
@pytest.mark.parametrize("sim", ["verilator", pytest.param("icarus", marks=pytest.mark.icarus)])
def test_efgcn_axil_regs(sim, config):
    from efgcn_tb.runner import run
    run("efgcn_axil_regs", test_module="test_efgcn_axil_regs", sim=sim, **sim_args(config))


@pytest.mark.icarus
def test_efgcn_axil_regs_stuck_aw():
    """s_axil_awready held at 0: the watchdog names the AW handshake within seconds."""
    from efgcn_tb.runner import SIM_BUILD, run
    from efgcn_tb.watchdog import expect_stall
    expect_stall(run, "aw", "s_axil_awready", wall_s=10, module="efgcn_axil_regs",
                 test_module="test_efgcn_axil_regs", sim="icarus", testcase="regs_byte_strobes",
                 build_dir=SIM_BUILD / "efgcn_axil_regs" / "icarus" / "stuck", **sim_args("a8"))
