#!/usr/bin/env python3
"""Build rate of the graph cache on 1 and 2 worker processes, and the per-sample cost of
training, for the time-per-epoch figures of the README ("Training at scale").

    python scripts/bench_graph_cache.py [--recordings 192] [--variant b] [--out DIR]

On synthetic recordings (efgcn data synth's defaults, 128x128 sensor, 100 ms windows):
  * cache build: `split_graphs` into an empty cache folder with --workers 1 and 2:
    recordings/s and events/s (reading the files is not included: it is the same for both);
  * training cost per sample (one process, one torch thread, batch 32): a float step, a QAT
    step (forward, backward, Adam), a prediction, and the augmentation of a sample with its
    graph rebuilt (what every epoch pays for each sample with aug-refresh 1, the recorded
    datasets' default).
Prints a table and merges a row per run into docs/results/bench_graph_cache.json (--results).
The machine's load is not controlled: compare numbers from one run only.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results" / "bench_graph_cache.json"
# (train, test) recordings of the paper's Table 4 data sets as efgcn.model.data splits them:
# N-Cars its published train/test folders (Sironi et al., CVPR 2018: 15,422 / 8,607),
# N-Caltech101 every 5th file of a class as test (8,709 without BACKGROUND_Google),
# CIFAR10-DVS every 10th (10,000)
DATASETS = {"ncaltech101": (6967, 1742), "ncars": (15422, 8607), "cifar10dvs": (9000, 1000)}


def log(msg: str) -> None:
    print(f"[bench_graph_cache {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def cache_rate(cfg, split, workers: int, tmp: Path) -> dict:
    from efgcn.model import data as D
    folder = tmp / f"cache-{workers}"
    shutil.rmtree(folder, ignore_errors=True)
    stats = {}
    t0 = time.perf_counter()
    D.split_graphs(cfg, split, D.GraphCache(folder), workers=workers, stats=stats)
    dt = time.perf_counter() - t0
    events = int(sum(len(s) for s in split.samples))
    return {"workers": workers, "recordings": len(split), "chunks": stats["chunks"],
            "seconds": round(dt, 3), "recordings_per_s": round(len(split) / dt, 2),
            "events_per_s": round(events / dt)}


def train_cost(cfg, split, graphs, batch: int, steps: int, device: str = "cpu") -> dict:
    import torch
    import torch.nn.functional as F

    from efgcn.model import data as D
    from efgcn.model import net as N
    from efgcn.model import train as T
    from efgcn.model.graphs import build_graphs
    torch.set_num_threads(1)
    torch.manual_seed(0)
    dev = torch.device(device)
    model = N.EFGCN(cfg, len(split.classes), dropout=0.1).to(dev)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    rng = np.random.default_rng(0)

    def steps_per_sample(mode: str) -> float:
        model.train()
        n = 0
        t0 = time.perf_counter()
        for k in range(steps):
            idx = rng.choice(graphs.n, min(batch, graphs.n), replace=False)
            b = N.to_torch(graphs.batch(idx)).to(dev)
            loss = F.cross_entropy(model(b, mode=mode, observe=(mode == "qat")), b.labels)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            n += len(idx)
        if dev.type == "cuda":
            torch.cuda.synchronize()
        return (time.perf_counter() - t0) / n

    float_s = steps_per_sample("float")
    T.calibrate(model, graphs, dev, 2, batch)
    qat_s = steps_per_sample("qat")
    t0 = time.perf_counter()
    T.predict(model, graphs, "qat", dev)
    predict_s = (time.perf_counter() - t0) / graphs.n
    t0 = time.perf_counter()
    aug = [D.augment(s, cfg.sensor_w, cfg.sensor_h, rng, True, 15.0) for s in split.samples]
    build_graphs(cfg, aug, split.labels, keep_events=False)
    aug_s = (time.perf_counter() - t0) / len(split)
    return {"device": str(dev) if dev.type == "cpu" else torch.cuda.get_device_name(dev),
            "batch_size": batch, "threads": 1, "float_step_ms_per_sample": round(1e3 * float_s, 3),
            "qat_step_ms_per_sample": round(1e3 * qat_s, 3),
            "predict_ms_per_sample": round(1e3 * predict_s, 3),
            "augment_and_graph_ms_per_sample": round(1e3 * aug_s, 3)}


def estimates(row: dict) -> list[dict]:
    """Seconds per float and per QAT epoch of each data set for one process at the measured
    per-sample cost: every training sample's step and (aug-refresh 1) its augmented graph,
    and every test sample's prediction (the epoch's evaluation)."""
    c = row["train_cost"]
    aug, pred = c["augment_and_graph_ms_per_sample"], c["predict_ms_per_sample"]
    out = []
    for name, (n_train, n_test) in DATASETS.items():
        f = n_train * (c["float_step_ms_per_sample"] + aug) + n_test * pred
        q = n_train * (c["qat_step_ms_per_sample"] + aug) + n_test * pred
        out.append({"dataset": name, "train": n_train, "test": n_test,
                    "float_epoch_s": round(f / 1e3), "qat_epoch_s": round(q / 1e3),
                    "run_100_50_h": round((100 * f + 50 * q) / 3.6e6, 1)})
    return out


def print_estimates(row: dict) -> None:
    print(f"estimated time per epoch, one process, one thread, batch "
          f"{row['train_cost']['batch_size']}, {row['train_cost'].get('device', 'cpu')} "
          f"({row['config']} costs of {row['events_per_recording']}-event synthetic samples, "
          f"{row['measured']}):")
    print("| data set | train / test | float epoch | QAT epoch | 100 + 50 epochs |\n"
          "|---|---|---|---|---|")
    for e in estimates(row):
        print(f"| {e['dataset']} | {e['train']:,} / {e['test']:,} | "
              f"{e['float_epoch_s'] / 60:.0f} min | {e['qat_epoch_s'] / 60:.0f} min | "
              f"{e['run_100_50_h']} h |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recordings", type=int, default=192)
    ap.add_argument("--variant", default="b", choices=["s", "b", "l"])
    ap.add_argument("--steps", type=int, default=6, help="training steps timed per mode")
    ap.add_argument("--device", default="cpu", help="where the steps run (cpu, cuda); the "
                                                    "graphs are always built on the CPU")
    ap.add_argument("--out", help="scratch folder (default: a temporary one, removed)")
    ap.add_argument("--results", default=str(RESULTS))
    ap.add_argument("--note", default="", help="the machine and its load, for the row")
    ap.add_argument("--table", action="store_true",
                    help="only print the estimates of --results' least loaded row")
    a = ap.parse_args(argv)
    if a.table:
        try:
            rows = json.loads(Path(a.results).read_text())["rows"]
            # the least disturbed measurement: the lowest load average
            print_estimates(min(rows, key=lambda r: r.get("load_average_1min", 1e9)))
        except (OSError, ValueError, KeyError, IndexError) as exc:
            print(f"bench_graph_cache: {a.results}: no measured row ({exc})", file=sys.stderr)
            return 1
        return 0
    if a.recordings < 2:
        print("bench_graph_cache: --recordings must be >= 2", file=sys.stderr)
        return 2
    from efgcn.fileio import atomic_write
    from efgcn.model import data as D
    from efgcn.model import synth as S
    tmp = Path(a.out) if a.out else Path(tempfile.mkdtemp(prefix="bench-cache-"))
    try:
        log(f"writing {a.recordings} synthetic recordings")
        root = S.write_dataset(tmp / "synth", S.SynthSpec(), n_train=a.recordings, n_test=2,
                               seed=3)
        spec = D.dataset_spec("synth", root)
        cfg = D.dataset_config(spec, a.variant)
        split = D.load_split(spec, root, "train")
        ev = float(np.mean([len(s) for s in split.samples]))
        rows = []
        for w in (1, 2):
            log(f"cache build, {w} worker(s)")
            rows.append(cache_rate(cfg, split, w, tmp))
        log("training cost per sample")
        graphs = D.split_graphs(cfg, split, D.GraphCache(tmp / "cache-1"))
        cost = train_cost(cfg, split, graphs, 32, a.steps, a.device)
    finally:
        if not a.out:
            shutil.rmtree(tmp, ignore_errors=True)
    load = os.getloadavg()[0]
    row = {"measured": f"{time.strftime('%Y-%m-%d %H:%M', time.gmtime())} UTC: "
                       f"python scripts/bench_graph_cache.py "
                       f"--recordings {a.recordings} --variant {a.variant}"
                       + (f" --device {a.device}" if a.device != "cpu" else ""),
           "machine": f"{platform.machine()}, {os.cpu_count()} CPUs"
                      + (f", {a.note}" if a.note else ""),
           "load_average_1min": round(load, 1),
           "config": cfg.name, "events_per_recording": round(ev), "cache_build": rows,
           "speedup_2_workers": round(rows[1]["recordings_per_s"] / rows[0]["recordings_per_s"], 2),
           "train_cost": cost}
    print(f"{cfg.name}, {len(split)} recordings of {ev:.0f} events")
    print("| workers | recordings/s | events/s | s |\n|---|---|---|---|")
    for r in rows:
        print(f"| {r['workers']} | {r['recordings_per_s']} | {r['events_per_s']:,} | "
              f"{r['seconds']} |")
    print("per sample (ms): " + ", ".join(f"{k} {v}" for k, v in cost.items()))
    row["estimates"] = estimates(row)
    print_estimates(row)
    path = Path(a.results)
    data = json.loads(path.read_text()) if path.exists() else {"rows": []}
    data["rows"] = [r for r in data["rows"] if r["measured"] != row["measured"]] + [row]
    atomic_write(path, json.dumps(data, indent=2) + "\n")
    log(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
