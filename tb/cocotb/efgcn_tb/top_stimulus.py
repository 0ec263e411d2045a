"""Input streams for efgcn_top (64-bit beats, efgcn.golden.packing): DVS-like random streams,
synthetic-dataset samples, heartbeats, one output period of realistic events (the dense
worst case and the period-end ADVANCE are efgcn.sim.streams'). Used by
tb/cocotb/test_efgcn_top.py, the benches (efgcn_tb.top_bench) and the debug aids."""
from __future__ import annotations

import numpy as np

from efgcn.golden import packing
from efgcn.sim.streams import advance_to_period_end


def random_stream(cfg, n: int, seed: int, windows: float = 1.5) -> np.ndarray:
    """A DVS-like stream (efgcn.bench.synthetic_events) of n events over `windows` windows,
    ending with an ADVANCE to the end of its output period (every grid closes)."""
    from efgcn.bench import synthetic_events
    rate = n / (windows * cfg.time_window_us * 1e-6)
    ev = synthetic_events(cfg, n, seed=seed, rate_hz=rate)
    beats = packing.pack_events(ev)
    return np.concatenate([beats, advance_to_period_end(cfg, int(ev["t"][-1]))])


def reset_beat() -> np.ndarray:
    return packing.pack_input([packing.KIND_RESET], [0], [0], [0], [0])


def synth_sample(cfg, seed: int, label: int = 2, max_events: int = 3000,
                 periods: int | None = None) -> np.ndarray:
    """One synthetic-dataset sample (efgcn.model.synth, its default 128x128 sensor and 100 ms
    window) scaled onto cfg's sensor and window, in sample mode: events, ADVANCE(TW), RESET
    (5 grids: the ADVANCE opens period 4, which the RESET flushes). periods = k: only the
    sample's first k output periods, then RESET (k grids). At most max_events events."""
    from efgcn.events import make_events
    from efgcn.model.synth import SynthSpec, make_sample
    spec = SynthSpec()
    ev = make_sample(spec, label, np.random.default_rng(seed))
    if periods is not None:                               # only the first output periods
        ev = ev[ev["t"] < periods * spec.window_us // 4]
    if len(ev) > max_events:
        ev = ev[np.linspace(0, len(ev) - 1, max_events).astype(np.int64)]
    x = ev["x"].astype(np.int64) * cfg.sensor_w // spec.sensor_w
    y = ev["y"].astype(np.int64) * cfg.sensor_h // spec.sensor_h
    t = ev["t"].astype(np.int64) * cfg.time_window_us // spec.window_us
    beats = packing.pack_events(make_events(x, y, t, ev["p"]))
    adv = packing.pack_input([packing.KIND_ADVANCE], [cfg.time_window_us], [0], [0], [0])
    return np.concatenate([beats, adv if periods is None else beats[:0], reset_beat()])


def heartbeats(cfg, beats: np.ndarray) -> np.ndarray:
    """beats with an ADVANCE at every pool1 channel end inside the stream's time span, so no
    beat closes more than one channel (a sensor that sends time-advance beats when quiet)."""
    f = packing.unpack_input(beats)
    timed = np.flatnonzero((f["kind"] == packing.KIND_EVENT) | (f["kind"] == packing.KIND_ADVANCE))
    t = f["t"][timed]
    ch_us = cfg.tick_us * 4
    first, last = int(t[0] / ch_us) + 1, int(t[-1] / ch_us)
    hb_t = np.array([int(-(-(c * ch_us) // 1)) for c in range(first, last + 1)], np.int64)
    pos = timed[np.searchsorted(t, hb_t, side="left").clip(max=len(timed) - 1)]
    hb = packing.pack_input(np.full(len(hb_t), packing.KIND_ADVANCE), hb_t, 0 * hb_t, 0 * hb_t,
                            0 * hb_t)
    return np.insert(beats, pos, hb)


def realistic_events(cfg, rate_hz: float, seed: int = 0) -> np.ndarray:
    """One output period (TW/4) of synthetic-dataset events (efgcn.model.synth, as
    synth_sample: scaled onto cfg's sensor and window) at rate_hz: the first output period of
    as many samples (labels in turn, seeds seed, seed+1, ...) as the rate needs, superimposed
    (a busier scene: more objects), then thinned evenly to exactly rate * TW/4 events."""
    from efgcn.events import make_events
    from efgcn.model.synth import SynthSpec, make_sample
    spec = SynthSpec()
    per_us = cfg.time_window_us / 4
    n = max(1, int(round(rate_hz * per_us * 1e-6)))
    parts, have, i = [], 0, 0
    while have < n:
        ev = make_sample(spec, i % len(spec.classes), np.random.default_rng(seed + i))
        ev = ev[ev["t"] < spec.window_us // 4]
        parts.append(ev)
        have += len(ev)
        i += 1
    ev = np.concatenate(parts)
    ev = ev[np.argsort(ev["t"], kind="stable")]
    ev = ev[np.linspace(0, len(ev) - 1, n).astype(np.int64)]
    x = ev["x"].astype(np.int64) * cfg.sensor_w // spec.sensor_w
    y = ev["y"].astype(np.int64) * cfg.sensor_h // spec.sensor_h
    t = ev["t"].astype(np.int64) * cfg.time_window_us // spec.window_us
    return make_events(x, y, np.minimum(t, int(per_us) - 2), ev["p"])
