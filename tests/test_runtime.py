"""Runtime: golden backend predictions, and the pynq backend against a fake overlay."""
import json
import re

import numpy as np
import pytest

from efgcn import events as E
from efgcn import regmap
from efgcn.bench import synthetic_events
from efgcn.config import get_config
from efgcn.golden import packing, pipeline, quant
from efgcn.golden import stream as gstream
from efgcn.runtime import BoardError, GoldenBackend, PynqBackend, Runtime

CFG = get_config("tiny-64")


class FakeBuffer(np.ndarray):
    """A pynq contiguous buffer. cached=True: the CPU sees its cache, the DMA sees memory
    (`memory`); flush() writes the cache back, invalidate() reloads it. So a runtime that
    skips either reads or sends stale data."""

    def __new__(cls, shape, dtype, cached=False):
        obj = np.zeros(shape, dtype).view(cls)
        obj.cached, obj.memory = cached, np.zeros(shape, dtype)
        obj.flushes = obj.invalidates = 0
        return obj

    def __array_finalize__(self, obj):
        self.cached = getattr(obj, "cached", False)

    def flush(self):
        self.flushes += 1
        self.memory[:] = np.asarray(self)

    def invalidate(self):
        self.invalidates += 1
        np.asarray(self)[:] = self.memory

    def dma_read(self):
        return np.array(self.memory if self.cached else np.asarray(self))

    def dma_write(self, data, n):
        (self.memory if self.cached else np.asarray(self))[:n] = data[:n]


class FakeOverlay:
    """Stands in for pynq.Overlay with a core that back-pressures like the hardware.

    The DMA channels are non-blocking (`transfer`, `.idle`, `wait`). The fake core consumes
    input beats one at a time, but only while it holds no finished grid that the S2MM side
    has not taken (no output buffering: the strictest core the contract allows). Which input
    beat finishes which grid comes from the golden input stage (token `src`); the grid
    contents from the golden pipeline on the input seen so far. A `wait()` that cannot
    finish is a hang on the board, so it raises here.

    The DMA's registers follow PG021 (efgcn.runtime.DMA_REGS): MM2S_DMASR / S2MM_DMASR with
    Idle, Halted, IOC_Irq and the error bits, S2MM_LENGTH = the bytes the last S2MM transfer
    wrote. Faults can be injected: `fault=("mm2s_error", k, bits)` (MM2S transfer k stops
    with those DMASR error bits), `("s2mm_error", g, bits)` (grid g), `("short", g, beats)`
    (grid g ends after `beats` beats: TLAST early), `("halt", g, 0)` (the S2MM channel
    halts, no error, before grid g), `("corrupt", g, beat)` (bit 0 of that beat flipped).

    Registers as efgcn.regmap defines them: ID, CONFIG, STATUS, CTRL and the 64-bit counters
    behind a snapshot shadow (LO/HI words read the values of the last CTRL snapshot).
    GRIDS_OUT starts at `grids_start` (what CTRL preset would load) and wraps modulo 2^64.
    Every other access raises: the core would answer SLVERR, which PYNQ's MMIO does not
    show."""

    class _Chan:
        def __init__(self, fake, kind):
            self.fake, self.kind = fake, kind

        def transfer(self, buf):
            assert self.idle, f"{self.kind}: transfer while running"
            self.fake.start(self.kind, buf)

        @property
        def idle(self):
            self.fake.advance()
            return self.fake.busy[self.kind] is None

        def wait(self):
            if not self.idle:
                raise RuntimeError(f"fake DMA: {self.kind} would hang (core back-pressure)")
            self.fake.waits[self.kind] += 1

    class _Dma:
        def __init__(self, fake):
            self.fake = fake
            self.sendchannel = FakeOverlay._Chan(fake, "send")
            self.recvchannel = FakeOverlay._Chan(fake, "recv")

        def read(self, offset):
            from efgcn.runtime import DMA_REGS
            f = self.fake
            f.advance()
            for ch, kind in (("MM2S", "send"), ("S2MM", "recv")):
                if offset == DMA_REGS[f"{ch}_DMASR"]:
                    idle = f.busy[kind] is None and not f.sr_err[kind]
                    return (f.sr_err[kind] | (2 if idle else 0) | (1 if f.halted[kind] else 0)
                            | (1 << 12 if f.done[kind] else 0)
                            | (1 << 14 if f.sr_err[kind] else 0))
            if offset == DMA_REGS["S2MM_LENGTH"]:
                return f.s2mm_length
            raise AssertionError(f"the runtime reads DMA offset {offset:#x}")

    def __init__(self, cfg, params, grids_start=0, core_id=regmap.CORE_ID, fault=None,
                 config_word=None):
        self.cfg, self.params = cfg, params
        self.grids_start, self.core_id = grids_start, core_id
        self.config_word = regmap.config_word(cfg) if config_word is None else config_word
        self.fault = fault
        self.shadow = {k: 0 for k in regmap.COUNTERS}
        self.snapshots = 0
        self.known = np.zeros(0, np.uint64)       # every input beat handed to MM2S so far
        self.consumed = 0                         # beats the core has taken
        self.taken = 0                            # grids S2MM has taken
        self.sent = []                            # MM2S transfers
        self.busy = {"send": None, "recv": None}
        self.sr_err = {"send": 0, "recv": 0}      # DMASR error bits (sticky: the channel stops)
        self.halted = {"send": False, "recv": False}
        self.done = {"send": False, "recv": False}
        self.waits = {"send": 0, "recv": 0}
        self.s2mm_length = 0
        self.ready_at = np.zeros(0, np.int64)     # grid g exists once ready_at[g] beats are in
        self._grids, self._grids_n = None, -1
        self.axi_dma_0 = self._Dma(self)
        self.efgcn_ip_wrap_0 = self

    def _fault(self, kind, index):
        if self.fault and self.fault[0] == kind and self.fault[1] == index:
            return self.fault[2]
        return None

    def start(self, kind, buf):
        self.busy[kind], self.done[kind] = buf, False
        if kind == "send":
            data = buf.dma_read() if isinstance(buf, FakeBuffer) else np.array(buf)
            self.sent.append(data)
            bits = self._fault("mm2s_error", len(self.sent) - 1)
            if bits:                              # e.g. DMADecErr: nothing is read
                self.sr_err["send"], self.halted["send"] = bits, True
                return
            self.known = np.concatenate([self.known, np.asarray(data, np.uint64)])
            toks = gstream.normalise_beats(self.cfg, self.known).tokens
            per = gstream.channels_per_output(self.cfg)
            last = toks[(toks["kind"] == gstream.TOK_CLOSE) & (toks["chan"] % per == per - 1)]
            self.ready_at = last["src"].astype(np.int64) + 1
            self.send_end = len(self.known)
        elif self._fault("halt", self.taken) is not None:
            self.halted["recv"] = True

    def produced(self, n_beats):
        return int(np.sum(self.ready_at <= n_beats))

    def grid(self, g):
        if self._grids_n != self.consumed:
            self._grids = pipeline.run(self.cfg, self.params,
                                       beats=self.known[:self.consumed]).output_beats()
            self._grids_n = self.consumed
        return self._grids[g]

    def advance(self):
        while True:
            moved = False
            buf = self.busy["recv"]
            if buf is not None and not self.sr_err["recv"] and not self.halted["recv"] and \
                    self.produced(self.consumed) > self.taken:
                bits = self._fault("s2mm_error", self.taken)
                if bits:
                    self.sr_err["recv"], self.halted["recv"] = bits, True
                    return
                grid = self.grid(self.taken)
                flip = self._fault("corrupt", self.taken)
                if flip is not None:              # one bit of one beat wrong
                    grid = grid.copy()
                    grid[flip] ^= np.uint64(1)
                short = self._fault("short", self.taken)
                n = len(grid) if short is None else short
                if isinstance(buf, FakeBuffer):
                    buf.dma_write(grid, n)
                else:
                    buf[:n] = grid[:n]
                self.s2mm_length = 8 * n
                self.taken += 1
                self.busy["recv"], self.done["recv"] = None, True
                moved = True
            while self.busy["send"] is not None and not self.sr_err["send"] and \
                    self.produced(self.consumed) == self.taken:
                self.consumed += 1
                moved = True
                if self.consumed == self.send_end:
                    self.busy["send"], self.done["send"] = None, True
            if not moved:
                return

    def live(self):
        """The counters of the beats consumed so far (the golden input stage's counts)."""
        norm = gstream.normalise_beats(self.cfg, self.known[:self.consumed])
        kinds, ref = norm.tokens["kind"], norm.refused_counts()
        out = {k: 0 for k in regmap.COUNTERS}
        out.update(EVENTS_IN=int(np.sum(kinds == gstream.TOK_EVENT)),
                   CHANNELS_CLOSED=int(np.sum(kinds == gstream.TOK_CLOSE)),
                   RESETS=int(np.sum(kinds == gstream.TOK_RESET)),
                   REFUSED_MALFORMED=ref["malformed"], REFUSED_SENSOR=ref["out_of_sensor"],
                   REFUSED_BACKWARDS=ref["backwards"],
                   GRIDS_OUT=(self.grids_start + self.taken) % regmap.COUNTER_MOD)
        return out

    def write(self, offset, value):
        assert offset % 4 == 0 and regmap.writable(offset // 4), f"write of {offset:#x}: SLVERR"
        if offset // 4 == regmap.word("CTRL") and value >> regmap.CTRL_SNAPSHOT & 1:
            self.advance()
            self.shadow = self.live()
            self.snapshots += 1

    def read(self, offset):
        word = offset // 4
        assert offset % 4 == 0 and regmap.readable(word), f"read of {offset:#x}: SLVERR"
        if word == regmap.word("ID"):
            return self.core_id
        if word == regmap.word("CONFIG"):
            return self.config_word
        for k in regmap.COUNTERS:
            if word in (regmap.word(f"{k}_LO"), regmap.word(f"{k}_HI")):
                return self.shadow[k] >> (32 if word == regmap.word(f"{k}_HI") else 0) \
                    & 0xFFFF_FFFF
        assert word == regmap.word("STATUS"), f"the runtime reads word {word:#x}"
        return 0


def stream(seed=0):
    ev = synthetic_events(CFG, 4000, seed, rate_hz=2e5)
    tw = CFG.time_window_us
    return E.concat(ev, E.advance(int(ev["t"][-1]) + tw), E.reset(),
                    synthetic_events(CFG, 1000, seed + 1, rate_hz=2e5), E.advance(tw))


def test_golden_backend_predictions_follow_the_golden_head():
    qp = quant.random_params(CFG, 4)
    ev = stream()
    preds = Runtime(CFG, qp, GoldenBackend(CFG, qp)).run(ev)
    ref = pipeline.run(CFG, qp, events=ev).predictions
    assert [(p.segment, p.period, p.label) for p in preds] == [(p.seg, p.period, p.label) for p in ref]
    assert [p.logits for p in preds] == [p.logits.tolist() for p in ref]
    period = CFG.time_window_us // 4
    assert all(p.end_us == (p.period + 1) * period for p in preds)
    assert {p.segment for p in preds} == {0, 1}


def _alloc(shape, dtype):
    return np.zeros(shape, dtype)


@pytest.mark.parametrize("grids_start", [0, (1 << 32) - 2, (1 << 64) - 3])
def test_pynq_backend_on_a_fake_overlay_matches_golden(grids_start):
    """Also with GRIDS_OUT just below 2^32 (the HI word moves) and just below 2^64 (the
    counter wraps during the run: the runtime differences modulo 2^64)."""
    qp = quant.random_params(CFG, 5)
    ev = stream(3)
    fake = FakeOverlay(CFG, qp, grids_start=grids_start)
    pynq = PynqBackend(CFG, qp, overlay=fake, allocate=_alloc, max_beats=1000)
    got = Runtime(CFG, qp, pynq).run(ev)
    want = Runtime(CFG, qp, GoldenBackend(CFG, qp)).run(ev)
    assert got == want and len(fake.sent) == -(-len(ev) // 1000)
    assert len(got) > 4 and fake.taken == len(got)
    assert fake.snapshots >= 2
    assert pynq.read_counters()["GRIDS_OUT"] == (grids_start + len(got)) % (1 << 64)


def test_pynq_backend_needs_the_snapshot_and_the_modulo():
    """The fake can fail: without a snapshot the shadow never moves, and a plain difference
    across the 2^64 wrap is negative."""
    qp = quant.random_params(CFG, 5)
    fake = FakeOverlay(CFG, qp, grids_start=(1 << 64) - 1)
    fake.taken = 2
    lo, hi = (fake.read(4 * regmap.word(f"GRIDS_OUT_{h}")) for h in ("LO", "HI"))
    assert (lo, hi) == (0, 0)                                   # no snapshot yet
    pynq = PynqBackend(CFG, qp, overlay=fake, allocate=_alloc)
    after = pynq.read_counters()["GRIDS_OUT"]
    assert after == 1 and after - ((1 << 64) - 1) < 0
    assert regmap.counter_delta(after, (1 << 64) - 1) == 2


def test_pynq_backend_refuses_another_register_map():
    qp = quant.random_params(CFG, 5)
    with pytest.raises(RuntimeError, match="register map"):
        PynqBackend(CFG, qp, overlay=FakeOverlay(CFG, qp, core_id=0xEFC0_0001),
                    allocate=_alloc)


def test_send_then_receive_would_hang_on_the_fake():
    """The fake can fail: draining S2MM only after MM2S finished blocks the core."""
    qp = quant.random_params(CFG, 5)
    beats = packing.pack_events(stream(3))
    fake = FakeOverlay(CFG, qp)
    inbuf = _alloc((len(beats),), np.uint64)
    inbuf[:] = beats
    fake.axi_dma_0.sendchannel.transfer(inbuf)
    with pytest.raises(RuntimeError, match="would hang"):
        fake.axi_dma_0.sendchannel.wait()


def _cached_alloc(shape, dtype):
    return FakeBuffer(shape, dtype, cached=True)


def test_pynq_backend_synchronises_cached_buffers():
    """Cacheable buffers: the runtime flushes what MM2S reads and invalidates (recv.wait()
    and invalidate()) what S2MM wrote before reading it, so the result is golden's."""
    qp = quant.random_params(CFG, 5)
    ev = stream(3)
    fake = FakeOverlay(CFG, qp)
    bufs = []

    def alloc(shape, dtype):
        bufs.append(FakeBuffer(shape, dtype, cached=True))
        return bufs[-1]

    got = Runtime(CFG, qp, PynqBackend(CFG, qp, overlay=fake, allocate=alloc,
                                       max_beats=1000)).run(ev)
    assert got == Runtime(CFG, qp, GoldenBackend(CFG, qp)).run(ev)
    grids = [b for b in bufs if b.shape == (2 * CFG.dim(5),)]
    assert all(b.invalidates >= 1 for b in grids) and fake.waits["recv"] == len(got)
    assert all(b.flushes == 1 for b in bufs if b.shape != (2 * CFG.dim(5),))


def test_cached_buffers_are_stale_without_sync():
    """The fake can fail: a cacheable grid buffer read without invalidate holds zeros, and
    an input buffer sent without flush reaches the core as zeros."""
    qp = quant.random_params(CFG, 5)
    beats = packing.pack_events(stream(3))
    fake = FakeOverlay(CFG, qp)
    inbuf = FakeBuffer((len(beats),), np.uint64, cached=True)
    inbuf[:] = beats
    rbuf = FakeBuffer((2 * CFG.dim(5),), np.uint64, cached=True)
    fake.axi_dma_0.recvchannel.transfer(rbuf)
    fake.axi_dma_0.sendchannel.transfer(inbuf)           # no flush: the core reads zeros
    assert not fake.sent[0].any()
    fake2 = FakeOverlay(CFG, qp)
    inbuf.flush()
    fake2.axi_dma_0.recvchannel.transfer(rbuf)
    fake2.axi_dma_0.sendchannel.transfer(inbuf)
    assert fake2.axi_dma_0.recvchannel.idle             # one grid written, to memory only
    assert not np.asarray(rbuf).any() and rbuf.memory.any()


ERR = {"DMAIntErr": 1 << 4, "DMASlvErr": 1 << 5, "DMADecErr": 1 << 6}


@pytest.mark.parametrize("fault,message", [
    (("s2mm_error", 1, ERR["DMASlvErr"]),
     r"grid 1 of \d+: the AXI DMA S2MM channel stopped with an error, "
     r"S2MM_DMASR=0x00004021 \(Halted, DMASlvErr, Err_Irq\)"),
    (("s2mm_error", 0, ERR["DMAIntErr"]), r"S2MM_DMASR=0x00004011 \(Halted, DMAIntErr, Err_Irq\)"),
    (("mm2s_error", 1, ERR["DMADecErr"]),
     r"input transfer 1 \(1000 beats from beat 1000\): the AXI DMA MM2S channel stopped "
     r"with an error, MM2S_DMASR=0x00004041 \(Halted, DMADecErr, Err_Irq\)"),
    (("short", 2, 5), r"grid 2 of \d+: S2MM wrote 40 bytes, one grid is 256 \(2\*dim = 32 "
                      r"beats of 8 bytes\): TLAST came early; MM2S_DMASR="),
    (("halt", 1, 0), r"grid 1 of \d+: the AXI DMA S2MM channel is halted"),
])
def test_pynq_backend_reports_dma_faults(fault, message):
    """Each fault a board can show is injected into the fake overlay: the runtime stops at
    once (not after its no-progress timeout) with one line naming the register state."""
    import time
    qp = quant.random_params(CFG, 5)
    fake = FakeOverlay(CFG, qp, fault=fault)
    pynq = PynqBackend(CFG, qp, overlay=fake, allocate=_alloc, max_beats=1000, timeout_s=600)
    t0 = time.monotonic()
    with pytest.raises(BoardError, match=message) as e:
        Runtime(CFG, qp, pynq).run(stream(3))
    assert "\n" not in str(e.value) and "core STATUS=" in str(e.value)
    assert time.monotonic() - t0 < 300


def test_pynq_backend_refuses_another_configuration():
    qp = quant.random_params(CFG, 5)
    other = get_config("tiny-32")
    with pytest.raises(BoardError, match="CONFIG word is 0x.*configuration tiny-64 needs"):
        PynqBackend(CFG, qp, overlay=FakeOverlay(CFG, qp,
                                                 config_word=regmap.config_word(other)),
                    allocate=_alloc)


def test_runtime_refuses_a_bundle_without_head():
    qp = quant.random_params(CFG, 1)
    qp.head = None
    with pytest.raises(ValueError, match="no head"):
        Runtime(CFG, qp, GoldenBackend(CFG, qp))


def test_run_command_prints_the_golden_predictions(tmp_path, capsys):
    """`efgcn run --backend golden` prints every prediction of the golden pipeline, with the
    end time of its output period."""
    from efgcn.cli import main
    cfg = get_config("tiny-64")
    ev = synthetic_events(cfg, 4000, seed=5)
    path = tmp_path / "s.evt"
    E.write_events(path, ev, cfg.sensor_w, cfg.sensor_h)
    assert main(["run", "--config", "tiny-64", "--seed", "3", "--classes", "4", str(path)]) == 0
    rows = [line.split(None, 4) for line in capsys.readouterr().out.splitlines()
            if line[:1] == " " and line.split()[0].isdigit()]
    want = pipeline.run(cfg, quant.random_params(cfg, 3, classes=4),
                        events=E.read_events(path, (cfg.sensor_w, cfg.sensor_h))[0]).predictions
    period_us = cfg.tick_us * cfg.ticks_per_output
    assert len(want) > 0 and len(rows) == len(want)
    for r, p in zip(rows, want):
        assert (int(r[0]), int(r[1]), int(r[2]), int(r[3])) == (
            p.seg, p.period, int((p.period + 1) * period_us), p.label)
        assert r[4] == str(p.logits.tolist())


def test_golden_backend_streams_a_gap_beyond_the_beat_limit():
    """A file gap of 2^32 + 12,345 us: the runtime's beats carry it in ADVANCE steps (one beat
    could not: 2^32 looks like 0), the golden backend streams every period of the silence and
    the second event lands in its exact period."""
    cfg = get_config("tiny-32").replace(time_window_us=3_200_000)     # periods of 0.8 s
    qp = quant.random_params(cfg, 2, classes=3)
    t1 = (1 << 32) + 12_345
    ev = E.concat(E.make_events([5], [5], [0], [1]), E.make_events([6], [5], [t1], [0]),
                  E.advance(t1 + cfg.time_window_us))
    preds = Runtime(cfg, qp, GoldenBackend(cfg, qp)).run(ev)
    period = cfg.time_window_us // 4
    assert [p.period for p in preds] == list(range((t1 + cfg.time_window_us) // period))
    want = list(pipeline.stream(cfg, qp, events=ev))
    assert [p.logits for p in preds] == [p.prediction.logits.tolist() for p in want]
    assert [p.end_us for p in preds] == [p.end_us for p in want]


# ---- efgcn board selftest, end to end on the fake overlay ------------------------------------

def _board(tmp_path, monkeypatch, seed=0, fault=None, allocate=_cached_alloc):
    """A built bitstream's out/ folder (a .bit, its .hwh, build_info.json of a random-
    parameter tiny-32 build of `seed`) and efgcn.board.open_pynq on the fake overlay."""
    import json

    from efgcn import board
    out = tmp_path / "out"
    out.mkdir()
    (out / "efgcn_tiny-32.bit").write_bytes(b"bit")
    (out / "efgcn_tiny-32.hwh").write_text("<EDKSYSTEM/>")
    (out / "build_info.json").write_text(json.dumps({
        "config": "tiny-32", "random_params": 1, "core_clock_mhz": 199.998,
        "parameters": f"RANDOM (efgcn.golden.quant.random_params seed {seed})"}))
    fakes = []

    def open_fake(bitfile, cfg, params):
        assert bitfile == str(out / "efgcn_tiny-32.bit")
        fakes.append(FakeOverlay(cfg, quant.random_params(cfg, seed), fault=fault))
        return PynqBackend(cfg, params, overlay=fakes[-1], allocate=allocate)

    monkeypatch.setattr(board, "open_pynq", open_fake)
    return out / "efgcn_tiny-32.bit", fakes


def test_board_selftest_passes_on_a_good_overlay(tmp_path, monkeypatch, capsys):
    from efgcn.cli import main
    bit, fakes = _board(tmp_path, monkeypatch)
    assert main(["board", "selftest", "--bitfile", str(bit), "--repeats", "3"]) == 0
    out = capsys.readouterr().out
    n = int(re.search(r"(\d+) grids expected", out).group(1))
    assert n >= 10 and f"grids: {n}/{n} equal to golden, beat for beat" in out
    assert re.search(r"counters: EVENTS_IN \d+, .*GRIDS_OUT %d, RESETS 2: equal to golden" % n,
                     out)
    assert re.search(r"throughput: \d+ beats in [\d.]+ s = [\d.]+ k beats/s", out)
    assert re.search(r"latency: one grid host to host, median [\d.]+ ms, max [\d.]+ ms over 3 "
                     r"runs", out)
    assert "core ID and CONFIG match tiny-32, core clock 199.998 MHz (build_info.json)" in out
    assert out.rstrip().endswith("SELFTEST PASS")
    assert fakes[0].taken == n + 3                       # every grid went through S2MM
    assert main(["board", "selftest", "--bitfile", str(bit), "--repeats", "2", "--json"]) == 0
    js = json.loads(capsys.readouterr().out)
    assert js["passed"] and js["grids_equal"] == js["grids"] == n and len(js["latency_s"]) == 2


@pytest.mark.parametrize("kw,message", [
    ({"fault": ("corrupt", 3, 5)}, r"selftest failed: grid 3 beat 5: 0x[0-9a-f]{16}, golden 0x"),
    ({"fault": ("s2mm_error", 2, 1 << 5)}, r"pynq: grid 2 of \d+: the AXI DMA S2MM channel "
                                            r"stopped with an error, S2MM_DMASR=0x00004021"),
    ({"seed": 1}, r"selftest failed: grid \d+ beat \d+"),    # the board has other weights
])
def test_board_selftest_fails_with_one_line(tmp_path, monkeypatch, capsys, kw, message):
    from efgcn.cli import main
    seed = kw.get("seed", 0)
    bit, _ = _board(tmp_path, monkeypatch, seed=seed, fault=kw.get("fault"))
    argv = ["board", "selftest", "--bitfile", str(bit), "--repeats", "1", "--seed", "0"]
    assert main(argv) == 1
    cap = capsys.readouterr()
    err = [ln for ln in cap.err.splitlines() if ln.startswith("efgcn: error:")]
    assert len(err) == 1 and re.search(message, err[0]), cap.err
    assert "Traceback" not in cap.err


def test_board_selftest_needs_the_hwh_and_pynq(tmp_path, monkeypatch, capsys):
    from efgcn.cli import main
    bit, _ = _board(tmp_path, monkeypatch)
    bit.with_suffix(".hwh").unlink()
    assert main(["board", "selftest", "--bitfile", str(bit)]) == 1
    assert "efgcn_tiny-32.hwh: missing" in capsys.readouterr().err
    monkeypatch.undo()                                   # the real open_pynq: no pynq here
    bit.with_suffix(".hwh").write_text("<EDKSYSTEM/>")
    assert main(["board", "selftest", "--bitfile", str(bit)]) == 1
    assert "efgcn board selftest needs pynq: pip install 'efgcn[board]'" in \
        capsys.readouterr().err


def test_run_command_reports_a_board_error_in_one_line(tmp_path, monkeypatch, capsys):
    """`efgcn run --backend pynq`: a DMA fault is a failed check (exit 1, one line), not an
    internal error."""
    from efgcn import runtime
    from efgcn.cli import main
    from efgcn.cli import run as run_cli
    path = tmp_path / "s.evt"
    E.write_events(path, stream(3), CFG.sensor_w, CFG.sensor_h)
    monkeypatch.setattr(run_cli, "BACKEND_NEEDS", {})            # no pynq here: the fake
    monkeypatch.setattr(runtime, "make_backend", lambda name, cfg, params, **kw: PynqBackend(
        cfg, params, overlay=FakeOverlay(cfg, params, fault=("s2mm_error", 1, 1 << 6)),
        allocate=_alloc))
    assert main(["run", "--backend", "pynq", "--bitfile", "x.bit", "--config", "tiny-64",
                 "--seed", "5", str(path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("efgcn: error: pynq: grid 1 of ") and "DMADecErr" in err[-1]
