"""The efgcn_top testbench: `TopTB` drives s_axis and the register port, collects m_axis
bursts and checks a stream against the golden model (beats, predictions, counters); the
cycle budgets a stream may take. Used by tb/cocotb/test_efgcn_top.py, efgcn_tb.top_bench and
efgcn_tb.top_debug."""
from __future__ import annotations

import os
import random
import time

import cocotb
import numpy as np
from cocotb.triggers import Event, FallingEdge, First, ReadOnly, RisingEdge, Timer
from cocotb.utils import get_sim_time

from efgcn import regmap
from efgcn.golden import packing, pipeline, stream
from efgcn_tb.channels import golden_params
from efgcn_tb.clock import CLK_PERIOD_NS, TB
from efgcn_tb.scoreboard import Scoreboard
from efgcn_tb.watchdog import Stall

REG = regmap.WORDS                  # word name -> word address (efgcn.regmap)
OVERRUNS = regmap.OVERRUNS
CORE_ID = regmap.CORE_ID


def expected_counters(run) -> dict:
    """The status counters a golden run predicts (the one definition, efgcn.sim.native)."""
    from efgcn.sim.native import golden_counters
    return golden_counters(run)


def check_predictions(cfg, qp, run, bursts) -> int:
    """The integer head on the RTL's grids (positions from the golden run) == golden."""
    dim = cfg.dim(5)
    grids = [(seg, k, packing.beats_to_grid(np.asarray(b, np.uint64), dim).astype(np.int64))
             for (seg, k, _), b in zip(run.grids, bursts)]
    preds = pipeline.head_predictions(qp, grids, qp.layers[4].zp_out)
    assert len(preds) == len(run.predictions)
    for got, exp in zip(preds, run.predictions):
        assert (got.seg, got.period, got.label) == (exp.seg, exp.period, exp.label), \
            f"prediction {got} != golden {exp}"
        assert np.array_equal(got.logits, exp.logits)
    return len(preds)


def max_sweep(cfg) -> int:
    return max(cfg.sweep_cycles(layer) + 16 for layer in (2, 3, 4, 5))


def cycle_budget(cfg, beats: np.ndarray) -> int:
    """A generous simulation limit for a stream: every closed channel swept by the slowest
    layer, every event at II, the NM clears, plus the drain of the last grid."""
    norm = stream.normalise_beats(cfg, beats)
    n_close = int(np.sum(norm.tokens["kind"] == stream.TOK_CLOSE))
    n_rst = int(np.sum(norm.tokens["kind"] == stream.TOK_RESET))
    return (3 * n_close * max_sweep(cfg) + 4 * len(beats) * cfg.ii
            + (n_rst + 2) * cfg.beta ** 2 + 12 * max_sweep(cfg) + 20_000)


class TopTB(TB):
    def __init__(self, dut):
        super().__init__(dut)
        self.config = os.environ["EFGCN_CONFIG"]
        self.seed = int(os.environ.get("EFGCN_PARAMS_SEED", "1"))
        self.cfg, self.qp = golden_params(self.config, self.seed)
        self.burst_len = 2 * self.cfg.dim(5)
        self.prng = random.Random(cocotb.RANDOM_SEED)
        dut.s_axis_tvalid.value = 0
        dut.s_axis_tdata.value = 0
        dut.m_axis_tready.value = 1
        dut.reg_rd_i.value = 0
        dut.reg_wr_i.value = 0
        dut.reg_addr_i.value = 0
        dut.reg_wdata_i.value = 0
        self.bursts: list[tuple[int, ...]] = []
        self.beat_cycles: list[int] = []       # cycle of every burst's last beat
        self.cur: list[int] = []
        self.hold_ready = False                # True: m_axis_tready low (back-pressure)
        self.release = Event()                 # set when hold_ready goes back to False
        self.out_stall = 0.0                   # probability of a random ready-low cycle
        self.grid_event = Event()
        self.sent = 0
        self.input_stalls = 0
        self.last_accept_cycle = 0
        self.x_errors = 0
        self.accept_log: list[int] | None = None
        self.sb = Scoreboard(f"efgcn_top[{self.config}]", self.log)
        self.held = 0                          # cycles a test holds m_axis_tready low
        # the input waits while the pipeline behind it sweeps (a few channels of the slowest
        # layer) or while the output is held
        self.watch("s_axis", "s_axis_tvalid", "s_axis_tready",
                   lambda: 4 * (self.held + 8 * max_sweep(self.cfg)))

    async def cycles(self, n: int) -> None:
        """About n clock periods as one timer (ClockCycles wakes Python every cycle), ending
        just after a rising edge like ClockCycles."""
        if n > 1:
            await Timer((n - 1) * CLK_PERIOD_NS, "ns")
        await RisingEdge(self.clk)

    def now(self) -> int:
        return int(get_sim_time("ns") // CLK_PERIOD_NS)

    async def start(self):
        await self.reset()
        self.mon = cocotb.start_soon(self._monitor())

    # ---- input ----------------------------------------------------------------------------
    async def send(self, beats, pace: np.ndarray | None = None, gap: int = 0) -> None:
        """Drive beats on s_axis in order, honouring tready (event-driven waits). pace: the
        earliest cycle (relative to the first beat) for each beat; gap: idle cycles between
        beats (0: back to back)."""
        d = self.dut
        t0 = self.now()
        for i, w in enumerate(np.asarray(beats, np.uint64).tolist()):
            wait = gap if pace is None else t0 + int(pace[i]) - self.now()
            if wait > 1:
                await FallingEdge(self.clk)
                d.s_axis_tvalid.value = 0          # no beat while waiting
                await self.cycles(wait - 1)
            await FallingEdge(self.clk)
            d.s_axis_tdata.value = int(w)
            d.s_axis_tvalid.value = 1
            await ReadOnly()
            if not int(d.s_axis_tready.value):
                self.input_stalls += 1
            while not int(d.s_axis_tready.value):
                await RisingEdge(d.s_axis_tready)
                await ReadOnly()
            await RisingEdge(self.clk)           # the handshake
            self.last_accept_cycle = self.now()
            if self.accept_log is not None:
                self.accept_log.append(self.last_accept_cycle)
            self.sent += 1
        await FallingEdge(self.clk)
        d.s_axis_tvalid.value = 0

    def pace_of(self, beats) -> np.ndarray:
        """Cycle offsets of beats at their timestamps (real time; RESET keeps the last)."""
        f = packing.unpack_input(beats)
        t = f["t"].astype(np.float64)
        timed = (f["kind"] == packing.KIND_EVENT) | (f["kind"] == packing.KIND_ADVANCE)
        t = np.where(timed, t, np.nan)
        t = np.fmax.accumulate(np.nan_to_num(t, nan=-1.0))
        t[t < 0] = t[t >= 0].min() if np.any(t >= 0) else 0
        return ((t - t[0]) * self.cfg.clock_hz / 1e6).astype(np.int64)

    # ---- output ---------------------------------------------------------------------------
    async def _monitor(self):
        d = self.dut
        while True:
            if not int(d.m_axis_tvalid.value):
                await RisingEdge(d.m_axis_tvalid)
            await FallingEdge(self.clk)
            if self.hold_ready:                       # held low: sleep until released
                d.m_axis_tready.value = 0
                self.release.clear()
                await self.release.wait()
                continue
            stall = self.out_stall and self.prng.random() < self.out_stall
            d.m_axis_tready.value = 0 if stall else 1
            await ReadOnly()
            if int(d.m_axis_tvalid.value) and int(d.m_axis_tready.value):
                if not d.m_axis_tdata.value.is_resolvable or \
                        not d.m_axis_tlast.value.is_resolvable:
                    self.x_errors += 1
                    raise AssertionError(f"X/Z on m_axis: {d.m_axis_tdata.value}")
                self.cur.append(int(d.m_axis_tdata.value))
                last = int(d.m_axis_tlast.value)
                if len(self.cur) == self.burst_len and not last:
                    raise AssertionError(f"burst {len(self.bursts)}: no tlast after "
                                         f"{self.burst_len} beats")
                if last:
                    burst = tuple(self.cur)
                    self.cur = []
                    self.bursts.append(burst)
                    self.beat_cycles.append(self.now())
                    self.sb.got(burst)
                    self.grid_event.set()

    async def wait_grids(self, n: int, limit: int) -> None:
        """Until n bursts have arrived; fails after `limit` cycles without reaching n."""
        t_end = self.now() + limit
        while len(self.bursts) < n:
            left = t_end - self.now()
            if left <= 0:
                raise Stall(f"watchdog: only {len(self.bursts)} of {n} grids after {limit} "
                            f"cycles{self.wd.pending()}")
            self.grid_event.clear()
            await First(self.grid_event.wait(), Timer(left * CLK_PERIOD_NS, "ns"))

    # ---- registers ------------------------------------------------------------------------
    async def read_reg(self, name_or_addr) -> int:
        a = REG[name_or_addr] if isinstance(name_or_addr, str) else name_or_addr
        d = self.dut
        await FallingEdge(self.clk)
        d.reg_addr_i.value = a
        d.reg_rd_i.value = 1
        await FallingEdge(self.clk)
        d.reg_rd_i.value = 0
        await ReadOnly()
        v = d.reg_rdata_o.value
        assert v.is_resolvable, f"register 0x{a:02x} reads {v}"
        return int(v)

    async def write_reg(self, name, value: int) -> None:
        d = self.dut
        await FallingEdge(self.clk)
        d.reg_addr_i.value = REG[name]
        d.reg_wdata_i.value = value
        d.reg_wr_i.value = 1
        await FallingEdge(self.clk)
        d.reg_wr_i.value = 0

    async def snapshot(self) -> None:
        await self.write_reg("CTRL", 1 << regmap.CTRL_SNAPSHOT)

    async def read_counter(self, name: str) -> int:
        """One counter from the shadow (as of the last snapshot): LO, then HI."""
        lo = await self.read_reg(f"{name}_LO")
        return lo | await self.read_reg(f"{name}_HI") << 32

    async def counters(self, snapshot: bool = True) -> dict:
        """Every 64-bit counter (after a CTRL snapshot unless told not to), OVERRUN_FLAGS and
        STATUS."""
        if snapshot:
            await self.snapshot()
        out = {k: await self.read_counter(k) for k in regmap.COUNTERS}
        for k in ("OVERRUN_FLAGS", "STATUS"):
            out[k] = await self.read_reg(k)
        return out

    # ---- one whole check --------------------------------------------------------------------
    def golden(self, beats):
        return pipeline.run(self.cfg, self.qp, beats=np.asarray(beats, np.uint64))

    def expect_run(self, run) -> int:
        for b in run.output_beats():
            self.sb.expect(tuple(int(v) for v in b))
        return len(run.grids)

    async def stream_and_check(self, beats, run=None, pace=None, gap=0, base=None,
                               settle: int = 2000) -> dict:
        """Send `beats`, wait for every golden grid, check beats, predictions and counters
        (relative to `base`, the counters before). Returns the counter values."""
        run = run or self.golden(beats)
        n0 = len(self.bursts)
        self.bound(cycle_budget(self.cfg, beats) + (int(pace[-1]) if pace is not None else 0)
                   + settle, f"{len(beats)} beats, {len(run.grids)} grids")
        self.expect_run(run)
        t0, w0 = self.now(), time.time()
        sender = cocotb.start_soon(self.send(beats, pace=pace, gap=gap))
        await self.wait_grids(n0 + len(run.grids), cycle_budget(self.cfg, beats)
                              + (int(pace[-1]) if pace is not None else 0))
        await sender
        await self.cycles(settle)                    # nothing more may come out
        assert len(self.bursts) == n0 + len(run.grids), \
            f"{len(self.bursts) - n0} grids, golden {len(run.grids)}"
        assert not self.sb.expected and not self.sb.received
        n_pred = check_predictions(self.cfg, self.qp, run, self.bursts[n0:])
        cnt = await self.counters()
        exp = expected_counters(run)
        for k, v in exp.items():
            got = regmap.counter_delta(cnt[k], (base or {}).get(k, 0))
            assert got == v, f"{k}: register says {got}, golden {v}"
        flags = cnt["OVERRUN_FLAGS"]
        for i, k in enumerate(OVERRUNS):
            moved = regmap.counter_delta(cnt[k], (base or {}).get(k, 0)) > 0
            assert bool(flags >> i & 1) == moved or \
                (base and base["OVERRUN_FLAGS"] >> i & 1), f"{k} {cnt[k]} vs flag {flags:05b}"
        cyc = self.now() - t0
        self.log.info("%s: %d beats, %d events, %d grids, %d predictions, %d cycles in %.1f s "
                      "(%.0f cycles/s), input stalls %d, overruns %s", self.config, len(beats),
                      exp["EVENTS_IN"], len(run.grids), n_pred, cyc, time.time() - w0,
                      cyc / max(time.time() - w0, 1e-9), self.input_stalls,
                      [cnt[k] for k in OVERRUNS])
        return cnt


def sig(dut, name: str):
    """dut.<name>, with one index: "fm_chv[1]"."""
    if "[" in name:
        base, idx = name[:-1].split("[")
        return getattr(dut, base)[int(idx)]
    return getattr(dut, name)
