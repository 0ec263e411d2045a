"""Board bring-up self-test: `efgcn board selftest --bitfile efgcn_<config>.bit` (docs/board.md).

Streams built-in vectors (generated here from the configuration, no files) through the
overlay with the pynq backend (efgcn.runtime.PynqBackend, which checks the DMA after every
transfer), compares every output beat with the golden model, reads the status counters
before and after (CTRL snapshot) and compares their differences with golden, and measures on
the PS with time.perf_counter: throughput of the whole stream, and the host-to-host latency
of one grid (a stimulus that closes exactly one output period, sent alone, repeated: from
the PS starting the input DMA to the grid in memory, polling included).

The overlay must be freshly loaded (pynq.Overlay downloads the bitstream, which resets the
PL): a core left with an open output period would add that period's grid to the first
stream, and the self-test would rightly fail.

Everything here needs numpy and the package only (no torch): it runs on PYNQ's Python.
"""
from __future__ import annotations

import dataclasses
import re
import time
from pathlib import Path

import numpy as np

from efgcn import events as E
from efgcn import regmap
from efgcn.config import Config
from efgcn.golden import packing, pipeline

VECTOR_SEED = 20240601          # the built-in vectors: fixed, so every board sees the same


@dataclasses.dataclass
class SelftestReport:
    config: str
    parameters: str
    events: int
    beats: int
    grids: int
    grids_equal: int
    differences: list[str]
    counters: dict[str, int]          # differences over the run (modulo 2^64)
    counter_differences: list[str]
    overruns: dict[str, int]
    seconds: float                    # the whole stream, PS timer
    latency_s: list[float]            # one grid, host to host, per repetition

    @property
    def passed(self) -> bool:
        return not self.differences and not self.counter_differences and self.grids > 0

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["passed"] = self.passed
        d["beats_per_s"] = self.beats / self.seconds if self.seconds > 0 else None
        d["events_per_s"] = self.events / self.seconds if self.seconds > 0 else None
        lat = sorted(self.latency_s)
        d["latency_median_s"] = lat[len(lat) // 2] if lat else None
        d["latency_max_s"] = lat[-1] if lat else None
        return d


def vectors(cfg: Config) -> np.ndarray:
    """Two segments: DVS-like events over two windows, a silence of three windows (ADVANCE
    steps), RESET, a short sparse segment, RESET (efgcn.bench's synthetic generator, seed
    VECTOR_SEED). Ending with RESET flushes the last open period: the core is left with no
    open period, so the next stream's grids are exactly the ones it closes itself."""
    from efgcn.bench import synthetic_events
    tw = cfg.time_window_us
    n = max(200, min(5000, cfg.sensor_w * cfg.sensor_h // 2))
    a = synthetic_events(cfg, n, seed=VECTOR_SEED, rate_hz=n / (2 * tw * 1e-6))
    b = synthetic_events(cfg, n // 4, seed=VECTOR_SEED + 1, rate_hz=n / 4 / (tw * 1e-6))
    ev = E.concat(a, E.advance(int(a["t"][-1]) + 3 * tw), E.reset(), b, E.reset())
    return packing.events_to_beats(ev, cfg.sensor_w, cfg.sensor_h)


def latency_vector(cfg: Config) -> np.ndarray:
    """A few events inside output period 0, then RESET, which flushes that period: exactly
    one grid, and the core is left as it was found (no open period)."""
    from efgcn.bench import synthetic_events
    period = float(cfg.tick_us * cfg.ticks_per_output)
    ev = synthetic_events(cfg, 50, seed=VECTOR_SEED + 2, rate_hz=50 / (0.5 * period * 1e-6))
    ev = ev[ev["t"] < int(period) - 1]
    return packing.events_to_beats(E.concat(ev, E.reset()), cfg.sensor_w, cfg.sensor_h)


def selftest(backend, cfg: Config, params, parameters: str = "", repeats: int = 20
             ) -> SelftestReport:
    """Run the self-test on `backend` (a PynqBackend, or anything with process(),
    read_counters())."""
    from efgcn.runtime import expected_grids
    from efgcn.sim.native import compare_beats, golden_counters
    beats = vectors(cfg)
    run = pipeline.run(cfg, params, beats=beats)
    want = run.output_beats()
    before = backend.read_counters()
    t0 = time.perf_counter()
    got = backend.process(beats)
    seconds = time.perf_counter() - t0
    after = backend.read_counters()
    delta = {k: regmap.counter_delta(after[k], before[k]) for k in regmap.COUNTERS}
    diffs = compare_beats(want, got)
    equal = sum(1 for w, g in zip(want, got) if np.array_equal(np.asarray(g, np.uint64), w))
    gold = golden_counters(run)
    cdiffs = [f"{k}: the core counted {delta[k]}, golden {v}" for k, v in gold.items()
              if delta[k] != v]
    overruns = {k: delta[k] for k in regmap.OVERRUNS}
    lat_beats = latency_vector(cfg)
    assert expected_grids(cfg, lat_beats) == 1, "the latency vector must close one grid"
    lat_want = pipeline.run(cfg, params, beats=lat_beats).output_beats()
    latency = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        g = backend.process(lat_beats)
        latency.append(time.perf_counter() - t0)
        d = compare_beats(lat_want, g)
        if d:
            diffs.append(f"latency run {len(latency)}: {d[0]}")
            break
    return SelftestReport(cfg.name, parameters, int(np.sum(
        packing.unpack_input(beats)["kind"] == packing.KIND_EVENT)), len(beats), len(want),
        equal, diffs, delta, cdiffs, overruns, seconds, latency)


def format_report(r: SelftestReport) -> list[str]:
    """What `efgcn board selftest` prints (docs/board.md shows it)."""
    d = r.as_dict()
    lines = [f"vectors: {r.events} events, {r.beats} beats, {r.grids} grids expected "
             f"(config {r.config}, parameters {r.parameters})",
             f"grids: {r.grids_equal}/{r.grids} equal to golden, beat for beat"]
    lines += [f"  {x}" for x in r.differences]
    c = r.counters
    lines.append("counters: " + ", ".join(f"{k} {c[k]}" for k in
                                           ("EVENTS_IN", "REFUSED_MALFORMED", "REFUSED_SENSOR",
                                            "REFUSED_BACKWARDS", "CHANNELS_CLOSED", "GRIDS_OUT",
                                            "RESETS"))
                 + (": equal to golden" if not r.counter_differences else ""))
    lines += [f"  {x}" for x in r.counter_differences]
    lines.append("overruns (closes that waited; not an error): "
                 + ", ".join(f"{k.removeprefix('OVERRUN_').lower()} {v}"
                             for k, v in r.overruns.items()))
    if d["beats_per_s"]:
        lines.append(f"throughput: {r.beats} beats in {r.seconds:.4f} s = "
                     f"{d['beats_per_s'] / 1e3:.1f} k beats/s, {d['events_per_s'] / 1e3:.1f} k "
                     f"events/s (PS timer, polling runtime, DMA included)")
    if r.latency_s:
        lines.append(f"latency: one grid host to host, median {d['latency_median_s'] * 1e3:.3f}"
                     f" ms, max {d['latency_max_s'] * 1e3:.3f} ms over {len(r.latency_s)} runs")
    lines.append("SELFTEST PASS" if r.passed else "SELFTEST FAIL")
    return lines


def build_info(bitfile: Path) -> dict:
    """vivado/build.tcl's out/build_info.json beside the .bit, or {}."""
    import json
    p = Path(bitfile).with_name("build_info.json")
    if not p.is_file():
        return {}
    try:
        return json.loads(p.read_text())
    except ValueError as e:
        raise ValueError(f"{p}: not JSON ({e})") from None


def random_seed(info: dict) -> int | None:
    """The seed of a random-parameter build, from build_info.json's `parameters` (the text
    efgcn.hw.sources writes: 'RANDOM (efgcn.golden.quant.random_params seed N)')."""
    if not int(info.get("random_params", 0)):
        return None
    m = re.search(r"\bseed (\d+)\b", str(info.get("parameters", "")))
    return int(m.group(1)) if m else None


def open_pynq(bitfile: str, cfg: Config, params):
    """The pynq backend on the real overlay (needs the `pynq` package: the board). The tests
    replace this function to run the self-test on a fake overlay."""
    from efgcn._optional import require
    from efgcn.runtime import PynqBackend
    require("pynq", what="efgcn board selftest")
    return PynqBackend(cfg, params, bitfile=bitfile)
