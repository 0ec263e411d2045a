"""Benchmarks that print numbers and write them to a JSON file (never timed tests)."""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from efgcn.config import get_config
from efgcn.golden import graph, packing, pipeline, quant, stream


def synthetic_events(cfg, n: int, seed: int = 0, rate_hz: float = 1e6) -> np.ndarray:
    """A DVS-like event array (efgcn.events): a few moving blobs plus 10 % uniform noise, at
    `rate_hz` events per second, so graph density resembles real recordings."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.exponential(1e6 / rate_hz, n)).astype(np.int64)
    blob = rng.integers(0, 4, n)
    phase = rng.random(4) * 6.28
    w, h = cfg.sensor_w, cfg.sensor_h
    cx = w / 2 + w / 3 * np.sin(t / 2e5 + phase[blob])
    cy = h / 2 + h / 3 * np.cos(t / 3e5 + phase[blob])
    x = cx + rng.normal(0, w / 25, n)
    y = cy + rng.normal(0, h / 25, n)
    noise = rng.random(n) < 0.1
    x[noise] = rng.integers(0, w, noise.sum())
    y[noise] = rng.integers(0, h, noise.sum())
    x = np.clip(x, 0, w - 1).astype(np.int64)
    y = np.clip(y, 0, h - 1).astype(np.int64)
    from efgcn.events import make_events
    return make_events(x, y, t, rng.integers(0, 2, n))


def synthetic_stream(cfg, n: int, seed: int = 0, rate_hz: float = 1e6) -> np.ndarray:
    """The same stream as packed input beats."""
    return packing.pack_events(synthetic_events(cfg, n, seed, rate_hz))


def _timed(fn, *a):
    t0 = time.process_time()           # CPU time of this process: one core
    out = fn(*a)
    return out, time.process_time() - t0


def bench_golden(config: str = "b-128-100ms", n: int = 1_000_000, out: str | None = None) -> dict:
    cfg = get_config(config)
    beats = synthetic_stream(cfg, n)
    norm, t_norm = _timed(stream.normalise_beats, cfg, beats)
    slots, t_graph = _timed(graph.edge_slots, cfg, norm.tokens)
    n_ref = min(n, 20_000)
    ref_toks = norm.tokens[: np.searchsorted(np.cumsum(norm.tokens["kind"] == 0), n_ref) + 1]
    _, t_ref = _timed(graph.edge_slots_reference, cfg, ref_toks)
    qp = quant.random_params(cfg, 0)
    sub = beats[: min(n, 200_000)]
    run, t_pipe = _timed(pipeline.run, cfg, qp, None, sub)
    from efgcn.flops import flops_per_event
    res = {
        "config": config, "events": n, "edges_per_event": float(slots.connected.sum() / n) + 1,
        "normalise_events_per_s": n / t_norm,
        "graph_vectorised_events_per_s": n / t_graph,
        "graph_reference_events_per_s": n_ref / t_ref,
        "pipeline_events": len(sub), "pipeline_events_per_s": len(sub) / t_pipe,
        "pipeline_grids": len(run.grids),
        "flops_per_event": flops_per_event(cfg, run)["total"],
    }
    print("| measure | value |\n|---|---|")
    for k, v in res.items():
        print(f"| {k} | {v:,.3f} |" if isinstance(v, float) else f"| {k} | {v} |")
    path = Path(out or "out/bench_golden.json")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(res, indent=2))
    print(f"written {path}")
    return res


# ---- the whole golden pipeline, streaming (efgcn bench golden --pipeline) -----------------
GAPS_US = (1_000_000, 60_000_000, (1 << 31) - 1)     # 1 s, 60 s, the largest legal beat step


def _gap_events(cfg, gap_us: int, n_side: int = 10_000) -> np.ndarray:
    """n_side events at 1 M events/s, a silence of gap_us, n_side events more."""
    from efgcn.events import concat
    a = synthetic_events(cfg, n_side, seed=1)
    b = synthetic_events(cfg, n_side, seed=2)
    b["t"] += a["t"][-1] + gap_us
    return concat(a, b)


def pipeline_child(config: str, n: int, gap_us: int | None = None) -> dict:
    """One measurement in a fresh process: golden `pipeline.stream` over synthetic events,
    CPU seconds of this process (one core) and its peak RSS (ru_maxrss, input included)."""
    import resource
    cfg = get_config(config)
    ev = synthetic_events(cfg, n) if gap_us is None else _gap_events(cfg, gap_us)
    qp = quant.random_params(cfg, 0)
    rss_input = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t0 = time.process_time()
    w0 = time.perf_counter()
    s = pipeline.stream(cfg, qp, events=ev)
    periods = sum(1 for _ in s)
    cpu = time.process_time() - t0
    return {"config": config, "events": len(ev), "gap_us": gap_us, "cpu_s": cpu,
            "wall_s": time.perf_counter() - w0, "events_per_s_cpu": len(ev) / cpu,
            "periods": periods, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
            / 1024, "rss_after_input_mb": rss_input,
            "channels_closed": s.counters.channels_closed, "edges": s.counters.edges}


def _in_child(fn, *args) -> dict:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as ex:
        return ex.submit(fn, *args).result()


def bench_pipeline(config: str = "b-128-100ms", sizes=(500_000, 5_000_000), gaps=GAPS_US,
                   out: str | None = None) -> dict:
    """Events/s (CPU, one core) and peak RSS of the streaming golden pipeline per stream size,
    and time and memory for silences of each length; every figure from its own process."""
    rows = [_in_child(pipeline_child, config, n) for n in sizes]
    rows += [_in_child(pipeline_child, config, 0, g) for g in gaps]
    print("| input | events | CPU s | events/s (CPU) | periods | peak RSS MB |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        what = f"{r['events']:,} events" if r["gap_us"] is None else \
            f"gap {r['gap_us'] / 1e6:g} s"
        print(f"| {what} | {r['events']:,} | {r['cpu_s']:.2f} | {r['events_per_s_cpu']:,.0f} | "
              f"{r['periods']:,} | {r['peak_rss_mb']:.0f} |")
    res = {"config": config, "runs": rows}
    path = Path(out or "out/bench_golden_pipeline.json")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(res, indent=2))
    print(f"written {path}")
    return res
