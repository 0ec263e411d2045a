"""Run the whole core natively (efgcn.sim.build's harness) and read the results back.

    from efgcn.sim import native
    res = native.run(cfg, params, beats, pace="max")          # builds once, then cached
    native.check_against_golden(cfg, params, beats, res)      # raises SimMismatch

Pacing (`pace`): "max" (a beat whenever s_axis_tready allows), "realtime" (each beat not
before its stream time: contracts §3 extended time, clock_hz/1e6 cycles per us after the
handshake of the first timed beat of its segment; a RESET starts a new segment), or an event rate in events/s (a number: beat i not
before cycle floor(i * clock_hz / rate)). `stall=(n, m)`: m_axis_tready low for n of every
m cycles (output back-pressure).

Cycle numbers count rising edges from the first edge after reset (aresetn high).
Per-grid timing (`grid_timing`): the grid's closing beat is the input beat whose acceptance
closes the output period in the golden input stage (the first timed beat of a later period,
or the RESET that flushes it: the `src` of the CLOSE token of the period's last pool1
channel); latency = cycle of the grid's last output beat - cycle of the closing beat's
handshake.
"""
from __future__ import annotations

import dataclasses
import json
import resource
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from efgcn import regmap
from efgcn.sim.build import DEFAULT_FLAGS, NativeBuild, SimError, build, hw_sources

NEVER = np.uint64(0xFFFF_FFFF_FFFF_FFFF)


class SimMismatch(SimError):
    """The RTL's output or counters differ from the golden model."""


@dataclasses.dataclass
class NativeRun:
    bursts: list[np.ndarray]          # one uint64 array of 2*dim5 beats per output grid
    beats_out: np.ndarray             # every output beat, in order
    accept_cycles: np.ndarray         # per input beat, cycle of its handshake
    grid_first: np.ndarray            # per grid, cycle of its first output beat
    grid_last: np.ndarray             # per grid, cycle of its last output beat
    registers: dict[str, int]         # every readable register of efgcn.regmap (64-bit
                                      # counters whole), read over AXI-Lite at the end
    cycles: int                       # simulated cycles (reset excluded)
    wall_s: float                     # wall seconds of the simulation process
    cpu_s: float                      # its CPU seconds (user + system): load-independent
    build: NativeBuild
    pace: str
    stats: dict                       # the harness's counters.json

    @property
    def cycles_per_s(self) -> float:
        return self.cycles / max(self.wall_s, 1e-9)

    @property
    def cycles_per_cpu_s(self) -> float:
        return self.cycles / max(self.cpu_s, 1e-9)


def cycle_limit(cfg, beats: np.ndarray, pace="max") -> int:
    """A generous cycle limit for a stream: every closed channel swept three times by the
    slowest layer, every beat at 4 II, the NM clears, the last grid's drain, plus the span
    the pacing itself takes."""
    from efgcn.golden import stream
    toks = stream.normalise_beats(cfg, beats).tokens
    sweep = max(cfg.sweep_cycles(layer) + 16 for layer in (2, 3, 4, 5))
    n_close = int(np.sum(toks["kind"] == stream.TOK_CLOSE))
    n_rst = int(np.sum(toks["kind"] == stream.TOK_RESET))
    limit = (3 * n_close * sweep + 4 * len(beats) * cfg.ii + (n_rst + 2) * cfg.beta ** 2
             + 12 * sweep + 20_000)
    if pace == "realtime":                 # each segment's stream time span, in cycles
        ev = toks["kind"] == stream.TOK_EVENT
        cl = toks["kind"] == stream.TOK_CLOSE
        tick = np.where(ev, toks["tick"], np.where(cl, 4 * toks["chan"], -1))
        span_ticks = 0
        for s in np.unique(toks["seg"]):
            t = tick[(toks["seg"] == s) & (tick >= 0)]
            if len(t):
                span_ticks += int(t.max()) - int(t.min()) + 4
        limit += int(span_ticks * float(cfg.tick_us) * cfg.clock_hz / 1e6)
    elif pace != "max":
        limit += int(len(beats) * cfg.clock_hz / float(pace)) + 1
    return limit


def _pace_arg(pace) -> str:
    if pace in ("max", "realtime"):
        return pace
    try:
        rate = float(pace)
    except (TypeError, ValueError):
        raise SimError(f"pace: want max, realtime or an event rate in events/s, got {pace!r}") \
            from None
    if not rate > 0:
        raise SimError(f"pace: an event rate must be > 0 events/s, got {pace!r}")
    return f"rate:{rate:.17g}"


def run(cfg, params, beats, *, pace="max", stall: tuple[int, int] | None = None,
        max_cycles: int | None = None, flags=DEFAULT_FLAGS, out_dir=None,
        native_build: NativeBuild | None = None, log=None, poll: int | None = None) -> NativeRun:
    """Stream `beats` (uint64) through efgcn_top built for (cfg, params); see the module doc.
    max_cycles: None = cycle_limit(cfg, beats, pace). out_dir: keep the harness's files
    there (default: a temporary folder). Raises SimError when the run does not finish."""
    beats = np.ascontiguousarray(np.asarray(beats, dtype="<u8"))
    pace_arg = _pace_arg(pace)                 # bad pacing fails before any build
    nb = native_build or build(hw_sources(cfg, params), flags, log=log)
    if max_cycles is None:
        max_cycles = cycle_limit(cfg, beats, pace)
    tmp = None
    if out_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="efgcn_sim_")
        out_dir = tmp.name
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    try:
        beats.tofile(out / "in_beats.u64")
        cmd = [str(nb.exe), "--in", str((out / "in_beats.u64").resolve()),
               "--out", str(out.resolve()), "--pace", pace_arg,
               "--clock-hz", str(int(cfg.clock_hz)), "--sensor", str(cfg.sensor_w),
               str(cfg.sensor_h), "--burst", str(2 * cfg.dim(5)),
               "--max-cycles", str(int(max_cycles))]
        if stall:
            n, m = stall
            cmd += ["--stall", f"{int(n)}:{int(m)}"]
        if poll:                               # STATUS read every `poll` cycles (harness: 1024)
            cmd += ["--poll", str(int(poll))]
        t0, c0 = time.time(), child_cpu_s()
        res = subprocess.run(cmd, cwd=nb.folder, capture_output=True, text=True)   # weights here
        wall, cpu = time.time() - t0, child_cpu_s() - c0
        if res.returncode:
            msg = " ".join(res.stderr.split()) or f"exit status {res.returncode}"
            raise SimError(f"native simulation of {cfg.name} failed: {msg}")
        return _read_back(cfg, out, nb, wall, cpu, str(pace))
    finally:
        if tmp is not None:
            tmp.cleanup()


def child_cpu_s() -> float:
    """CPU seconds of this process's finished children (the harness runs as one)."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _read_back(cfg, out: Path, nb: NativeBuild, wall: float, cpu: float,
               pace: str) -> NativeRun:
    stats = json.loads((out / "counters.json").read_text())
    beats_out = np.fromfile(out / "out_beats.u64", dtype="<u8").astype(np.uint64)
    gc = np.fromfile(out / "grid_cycles.u64", dtype="<u8").astype(np.uint64).reshape(-1, 2)
    burst = 2 * cfg.dim(5)
    if len(beats_out) != burst * len(gc):
        raise SimError(f"{out / 'out_beats.u64'}: {len(beats_out)} beats for {len(gc)} bursts "
                       f"of {burst}")
    return NativeRun(bursts=list(beats_out.reshape(-1, burst)), beats_out=beats_out,
                     accept_cycles=np.fromfile(out / "accept_cycles.u64", dtype="<u8"),
                     grid_first=gc[:, 0].astype(np.int64), grid_last=gc[:, 1].astype(np.int64),
                     registers=registers_from_words(stats["registers"]),
                     cycles=int(stats["cycles"]),
                     wall_s=wall, cpu_s=cpu, build=nb, pace=pace, stats=stats)


def registers_from_words(words: dict[str, int]) -> dict[str, int]:
    """Register values from the harness's word readings (LO/HI pairs joined)."""
    out = {}
    for r in regmap.REGISTERS:
        names = [n for n, _ in r.words()]
        if all(n in words for n in names):
            out[r.name] = sum(int(words[n]) << (32 * i) for i, n in enumerate(names))
    return out


# ---- golden comparison -------------------------------------------------------------------------
def golden_counters(golden_run) -> dict[str, int]:
    """The status registers a golden run predicts (its input stage and output)."""
    from efgcn.golden import stream
    toks = golden_run.norm.tokens
    ref = golden_run.norm.refused_counts()
    return {"EVENTS_IN": int(np.sum(toks["kind"] == stream.TOK_EVENT)),
            "REFUSED_MALFORMED": ref["malformed"], "REFUSED_SENSOR": ref["out_of_sensor"],
            "REFUSED_BACKWARDS": ref["backwards"],
            "CHANNELS_CLOSED": int(np.sum(toks["kind"] == stream.TOK_CLOSE)),
            "GRIDS_OUT": len(golden_run.grids),
            "RESETS": int(np.sum(toks["kind"] == stream.TOK_RESET))}


def compare_beats(expected, got, limit: int = 5) -> list[str]:
    """Differences between two burst lists, beat by beat (at most `limit` listed, then the
    counts); [] when equal."""
    diffs: list[str] = []
    exp = [np.asarray(b, np.uint64) for b in expected]
    for g, (e, r) in enumerate(zip(exp, got)):
        r = np.asarray(r, np.uint64)
        if e.shape != r.shape:
            diffs.append(f"grid {g}: {len(r)} beats, golden {len(e)}")
            continue
        for i in np.flatnonzero(e != r):
            diffs.append(f"grid {g} beat {i}: 0x{int(r[i]):016x}, golden 0x{int(e[i]):016x}")
    if len(exp) != len(got):
        diffs.append(f"{len(got)} grids out, golden {len(exp)}")
    if len(diffs) > limit:
        diffs = diffs[:limit] + [f"... {len(diffs) - limit} more differences"]
    return diffs


def compare_counters(expected: dict[str, int], registers: dict[str, int]) -> list[str]:
    """Registers that differ from the golden prediction; STATUS must read idle, no error;
    a sticky overrun flag must agree with its count."""
    diffs = [f"{k}: register {registers.get(k)}, golden {v}" for k, v in expected.items()
             if registers.get(k) != v]
    if registers.get("ID") != regmap.CORE_ID:
        diffs.append(f"ID: 0x{registers.get('ID', 0):08x}, want 0x{regmap.CORE_ID:08x}")
    st = registers.get("STATUS", 0)
    if st & regmap.STATUS_INTERNAL_ERROR:
        diffs.append(f"STATUS 0x{st:x}: internal error flag set")
    flags = registers.get("OVERRUN_FLAGS", 0)
    for i, k in enumerate(regmap.OVERRUNS):
        if bool(flags >> i & 1) != (registers.get(k, 0) > 0):
            diffs.append(f"OVERRUN_FLAGS bit {i} = {flags >> i & 1} but {k} = {registers.get(k)}")
    return diffs


@dataclasses.dataclass
class Verdict:
    exact: bool
    beat_diffs: list[str]
    counter_diffs: list[str]
    golden_grids: int

    def message(self) -> str:
        return "; ".join(self.beat_diffs + self.counter_diffs) or "bit-exact"


def golden_verdict(cfg, params, beats, res: NativeRun, golden_run=None) -> Verdict:
    """Beat-for-beat and counter comparison of a native run with the golden model."""
    from efgcn.golden import pipeline
    g = golden_run or pipeline.run(cfg, params, beats=np.asarray(beats, np.uint64))
    bd = compare_beats(list(g.output_beats()), res.bursts)
    cd = compare_counters(golden_counters(g), res.registers)
    return Verdict(not bd and not cd, bd, cd, len(g.grids))


def check_against_golden(cfg, params, beats, res: NativeRun, golden_run=None) -> Verdict:
    """golden_verdict, raising SimMismatch (naming the first differences) unless exact."""
    v = golden_verdict(cfg, params, beats, res, golden_run)
    if not v.exact:
        raise SimMismatch(f"{cfg.name}: RTL differs from golden: {v.message()}")
    return v


# ---- per-grid timing ---------------------------------------------------------------------------
@dataclasses.dataclass
class GridTiming:
    seg: int
    period: int
    close_beat: int                   # input index of the beat that closed the period
    close_cycle: int                  # its handshake cycle
    first_cycle: int                  # the grid's first output beat
    last_cycle: int                   # the grid's last output beat

    @property
    def latency_cycles(self) -> int:
        return self.last_cycle - self.close_cycle


def closing_beats(cfg, beats) -> list[tuple[int, int, int]]:
    """(segment, output period, input index of the closing beat) per output grid, in order,
    from the golden input stage: the CLOSE token of each period's last pool1 channel."""
    from efgcn.golden import stream
    toks = stream.normalise_beats(cfg, np.asarray(beats, np.uint64)).tokens
    cpo = stream.channels_per_output(cfg)
    cl = toks[(toks["kind"] == stream.TOK_CLOSE) & (toks["chan"] % cpo == cpo - 1)]
    return [(int(t["seg"]), int(t["chan"]) // cpo, int(t["src"])) for t in cl]


def grid_timing(cfg, beats, res: NativeRun) -> list[GridTiming]:
    """Per output grid of a native run: closing beat and output cycles (module doc)."""
    cb = closing_beats(cfg, beats)
    if len(cb) != len(res.bursts):
        raise SimError(f"{len(res.bursts)} grids out but the golden input stage closes "
                       f"{len(cb)} output periods")
    return [GridTiming(s, k, b, int(res.accept_cycles[b]), int(f), int(last))
            for (s, k, b), f, last in zip(cb, res.grid_first, res.grid_last)]


# ---- per-layer load --------------------------------------------------------------------------
def layer_busy(cfg, golden_run) -> dict[tuple[int, int], dict[int, int]]:
    """Per output period (segment, period): for each sync conv layer 2..5 the largest busy
    cycles it spends on one of the period's channels, from the golden record's vertex
    counts by efgcn.cycle_model.channel_busy (the exact per-channel count the RTL tests
    assert; with -overlap the same sweep, but its busy window opens on the producer's rows).
    Compare with cfg.delta_t_cycles(layer): above it, the layer falls behind real time."""
    from efgcn.cycle_model import EMPTY_CHANNEL_CYCLES, channel_busy, proj_busy, sweep_items
    cpo = cfg.ticks_per_output // 4                 # pool1 channels per output period
    out: dict[tuple[int, int], dict[int, int]] = {}
    for chans, per, layers in ((golden_run.pool1, cpo, (2, 3)),
                               (golden_run.pool2, cpo // 2, (4, 5))):
        for i, c in enumerate(chans):
            n = int(np.count_nonzero(c.exists))
            items = sweep_items(c.adj) if cfg.skip_offsets else None
            d = out.setdefault((int(c.seg), int(c.index) // per), {k: 0 for k in (2, 3, 4, 5)})
            for k in layers:
                if cfg.project:         # u_proj_conv: needs the previous channel's vertices
                    p = chans[i - 1] if i and chans[i - 1].seg == c.seg and \
                        chans[i - 1].index == c.index - 1 else None
                    busy = EMPTY_CHANNEL_CYCLES if n == 0 else proj_busy(
                        cfg.size(k), cfg.dim(k) // cfg.m(k), cfg.skip_level, c.adj,
                        None if p is None else p.exists)
                else:
                    busy = channel_busy(cfg, k, n, items)
                d[k] = max(d[k], busy)
    return out
