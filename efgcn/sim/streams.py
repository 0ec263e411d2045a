"""Whole-window input streams for the native regression (tests/test_native_regression.py) and
benchmarks: synthetic-dataset events at a chosen event rate over whole TIME_WINDOWs, and the
dense worst case (one event in every pool1 cell of every channel).

PAPER_RATES_HZ: the event rates the README's latency tables use, rounded from the paper's
dataset rates (throughput section: 0.063 M events/s MNIST-DVS, 0.34 CIFAR10-DVS, 0.59
N-Cars, 1.35 N-Caltech101).
"""
from __future__ import annotations

import numpy as np

from efgcn.golden import packing

PAPER_RATES_HZ = (0.06e6, 0.3e6, 1.35e6)
_R06, _R03, _R135 = PAPER_RATES_HZ
# preset -> the event rate of its whole-window run (the regression's and the per-preset
# benchmark's): the three paper rates spread over the presets
WINDOW_RATE_HZ = {
    "s-128-100ms": _R06, "s-256-50ms": _R03, "b-128-100ms": _R135, "b-256-50ms": _R06,
    "l-128-100ms": _R03, "l-256-50ms": _R135, "s-128-100ms-6bit": _R06,
    "s-128-100ms-7bit": _R03, "s-128-100ms-m2": _R135, "s-128-100ms-m4": _R06,
    "tiny-32": _R135, "tiny-64": _R03, "b-128-100ms-ii4-skip-overlap": _R135,
    "tiny-32-sparse-overlap": _R135, "tiny-32-proj": _R135, "tiny-64-proj-sparse-overlap": _R03,
}


def realistic_events(cfg, rate_hz: float, windows: int = 1, seed: int = 0) -> np.ndarray:
    """`windows` consecutive TIME_WINDOWs of synthetic-dataset events (efgcn.model.synth
    samples, scaled onto cfg's sensor and window) at rate_hz: per window as many samples
    (labels in turn, seeds seed, seed+1, ...) as the rate needs, superimposed (a busier scene:
    more objects), then thinned evenly to exactly rate * TW events; time-sorted."""
    from efgcn.events import make_events
    from efgcn.model.synth import SynthSpec, make_sample
    spec = SynthSpec()
    tw = int(cfg.time_window_us)
    n = max(1, int(round(rate_hz * tw * 1e-6)))
    xs, ys, ts, ps = [], [], [], []
    k = 0
    for w in range(windows):
        parts, have = [], 0
        while have < n:
            ev = make_sample(spec, k % len(spec.classes), np.random.default_rng(seed + k))
            parts.append(ev)
            have += len(ev)
            k += 1
        ev = np.concatenate(parts)
        ev = ev[np.argsort(ev["t"], kind="stable")]
        ev = ev[np.linspace(0, len(ev) - 1, n).astype(np.int64)]
        xs.append(ev["x"].astype(np.int64) * cfg.sensor_w // spec.sensor_w)
        ys.append(ev["y"].astype(np.int64) * cfg.sensor_h // spec.sensor_h)
        ts.append(w * tw + np.minimum(ev["t"].astype(np.int64) * tw // spec.window_us, tw - 1))
        ps.append(ev["p"])
    return make_events(*(np.concatenate(v) for v in (xs, ys, ts, ps)))


def dense_events(cfg, channels, seed: int = 0) -> np.ndarray:
    """One event in every pool1 cell (every vertex of conv2..conv5 present: the worst case
    of every schedule) in each of the given pool1 channel indices, at random pixels of the
    cell and times spread over the channel, time-sorted."""
    from efgcn.events import make_events
    rng = np.random.default_rng(seed)
    g = cfg.beta // 4
    ch_us = cfg.tick_us * 4
    xs, ys, ts = [], [], []
    for c in channels:
        t0, t1 = int(-(-(c * ch_us) // 1)) + 1, int((c + 1) * ch_us) - 1
        cells = rng.permutation(g * g)
        # a random sensor pixel of the cell: x with floor(x * beta / W) // 4 == cell x
        for out, cc, w in ((xs, cells % g, cfg.sensor_w), (ys, cells // g, cfg.sensor_h)):
            lo = -(-4 * cc * w // cfg.beta)
            hi = -(-4 * (cc + 1) * w // cfg.beta)          # exclusive
            out.append(lo + (rng.random(g * g) * (hi - lo)).astype(np.int64))
        ts.append(np.sort(rng.integers(t0, t1, g * g)))
    x, y, t = (np.concatenate(v).astype(np.int64) for v in (xs, ys, ts))
    order = np.argsort(t, kind="stable")
    return make_events(x[order], y[order], t[order], rng.integers(0, 2, len(t)))


def advance_to_period_end(cfg, t_us: int) -> np.ndarray:
    """An ADVANCE beat to the start of the output period after the one holding t_us (that
    period's last channel closes: its grid comes out)."""
    per = cfg.tick_us * cfg.ticks_per_output                   # Fraction, TW/4
    k = int(t_us / per)
    t_end = int(-(-(k + 1) * per // 1))
    return packing.pack_input([packing.KIND_ADVANCE], [t_end], [0], [0], [0])


def with_flush(cfg, ev: np.ndarray) -> np.ndarray:
    """Packed events, then an ADVANCE to the end of the last event's output period (every
    period with events yields its grid)."""
    return np.concatenate([packing.pack_events(ev), advance_to_period_end(cfg, int(ev["t"][-1]))])
