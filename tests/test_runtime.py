"""Runtime: golden backend predictions, and the pynq backend against a fake overlay."""
import numpy as np
import pytest

from efgcn import events as E
from efgcn import regmap
from efgcn.bench import synthetic_events
from efgcn.config import get_config
from efgcn.golden import packing, pipeline, quant
from efgcn.golden import stream as gstream
from efgcn.runtime import GoldenBackend, PynqBackend, Runtime

CFG = get_config("tiny-64")


class FakeOverlay:
    """Stands in for pynq.Overlay with a core that back-pressures like the hardware.

    The DMA channels are non-blocking (`transfer`, `.idle`, `wait`). The fake core consumes
    input beats one at a time, but only while it holds no finished grid that the S2MM side
    has not taken (no output buffering: the strictest core the contract allows). Which input
    beat finishes which grid comes from the golden input stage (token `src`); the grid
    contents from the golden pipeline on the input seen so far. A `wait()` that cannot
    finish is a hang on the board, so it raises here.

    Registers as efgcn.regmap defines them: ID, STATUS, CTRL and the 64-bit counters behind
    a snapshot shadow (LO/HI words read the values of the last CTRL snapshot). GRIDS_OUT
    starts at `grids_start` (what CTRL preset would load) and wraps modulo 2^64. Every
    other access raises: the core would answer SLVERR, which PYNQ's MMIO does not show."""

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

    def __init__(self, cfg, params, grids_start=0, core_id=regmap.CORE_ID):
        self.cfg, self.params = cfg, params
        self.grids_start, self.core_id = grids_start, core_id
        self.shadow = {k: 0 for k in regmap.COUNTERS}
        self.snapshots = 0
        self.known = np.zeros(0, np.uint64)       # every input beat handed to MM2S so far
        self.consumed = 0                         # beats the core has taken
        self.taken = 0                            # grids S2MM has taken
        self.sent = []                            # MM2S transfers
        self.busy = {"send": None, "recv": None}
        self.ready_at = np.zeros(0, np.int64)     # grid g exists once ready_at[g] beats are in
        self._grids, self._grids_n = None, -1
        self.axi_dma_0 = type("Dma", (), {})()
        self.axi_dma_0.sendchannel = self._Chan(self, "send")
        self.axi_dma_0.recvchannel = self._Chan(self, "recv")
        self.efgcn_ip_wrap_0 = self

    def start(self, kind, buf):
        self.busy[kind] = buf
        if kind == "send":
            self.sent.append(np.array(buf))
            self.known = np.concatenate([self.known, np.asarray(buf, np.uint64)])
            toks = gstream.normalise_beats(self.cfg, self.known).tokens
            per = gstream.channels_per_output(self.cfg)
            last = toks[(toks["kind"] == gstream.TOK_CLOSE) & (toks["chan"] % per == per - 1)]
            self.ready_at = last["src"].astype(np.int64) + 1
            self.send_end = len(self.known)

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
            if self.busy["recv"] is not None and self.produced(self.consumed) > self.taken:
                self.busy["recv"][:] = self.grid(self.taken)
                self.taken += 1
                self.busy["recv"] = None
                moved = True
            while self.busy["send"] is not None and self.produced(self.consumed) == self.taken:
                self.consumed += 1
                moved = True
                if self.consumed == self.send_end:
                    self.busy["send"] = None
            if not moved:
                return

    def live(self):
        return {k: (self.grids_start + self.taken) % regmap.COUNTER_MOD if k == "GRIDS_OUT"
                else 0 for k in regmap.COUNTERS}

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
