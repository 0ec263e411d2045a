"""Datasets from local folders (nothing is downloaded): splits, windows, augmentation and a
cache of built graphs. The protocol is documented in docs/model.md ("Datasets").

The readers of the data sets' own formats (N-Cars Prophesee `.dat`, N-Caltech101 `.bin`,
CIFAR10-DVS / MNIST-DVS AEDAT 1.0 / 2.0) live in the torch-free `efgcn.events` package
(`efgcn.events.dataset_formats`, layouts documented there) and are re-exported here; they
return efgcn.events arrays (EVENT records, file order, timestamps in µs) and raise
`efgcn.events.EventFileError`. The synthetic data set is the project's `.evt` files
(efgcn.model.synth).
"""
from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import hashlib
import json
import os
import re
import signal
import socket
import time
import zipfile
from pathlib import Path

import numpy as np

from efgcn import events as E
from efgcn.config import Config, get_config
from efgcn.fileio import atomic_write
from efgcn.events.dataset_formats import (AEDAT_REMAPS, DAT_EVENT2D, DAT_EVENT_CD,  # noqa: F401
                                          DAT_EXT_TRIGGER, DAT_RECORD, read_aedat, read_aedat2,
                                          read_ncaltech_bin, read_prophesee_dat, write_aedat,
                                          write_aedat2, write_ncaltech_bin, write_prophesee_dat)


class DatasetError(ValueError):
    """A data set folder that does not hold what the data set needs (the files' own problems
    are efgcn.events.EventFileError)."""


# ---------------------------------------------------------------------------------------------
# Dataset specifications (paper Table 4)
# ---------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class DatasetSpec:
    name: str
    sensor_w: int
    sensor_h: int
    beta: int
    window_us: int
    ext: str
    classes: tuple[str, ...] | None      # None: the subfolders of the class root
    flip: bool                           # augmentation: flip along x
    test_every: int = 10                 # folder-less split: every k-th file (per class) is test
    exclude: tuple[str, ...] = ()

    def read(self, path) -> np.ndarray:
        return READERS[self.ext](path)


READERS = {".dat": read_prophesee_dat, ".bin": read_ncaltech_bin, ".aedat": read_aedat,
           ".evt": lambda p: E.read_evt(p)[0]}
DATASETS = {
    "ncars": DatasetSpec("ncars", 120, 100, 128, 100_000, ".dat", ("background", "cars"), True),
    "ncaltech101": DatasetSpec("ncaltech101", 240, 180, 256, 50_000, ".bin", None, True,
                               test_every=5, exclude=("BACKGROUND_Google",)),
    "cifar10dvs": DatasetSpec("cifar10dvs", 128, 128, 128, 100_000, ".aedat",
                              ("airplane", "automobile", "bird", "cat", "deer", "dog", "frog",
                               "horse", "ship", "truck"), True),
    "mnistdvs": DatasetSpec("mnistdvs", 128, 128, 128, 100_000, ".aedat",
                            tuple(str(d) for d in range(10)), False),
    "synth": DatasetSpec("synth", 128, 128, 128, 100_000, ".evt", None, True),
}
SPLIT_DIRS = {"train": ("train", "Train", "training", "n-cars_train"),
              "test": ("test", "Test", "testing", "n-cars_test")}


def dataset_spec(name: str, root=None) -> DatasetSpec:
    if name not in DATASETS:
        raise KeyError(f"unknown dataset {name!r}; known: {', '.join(DATASETS)}")
    spec = DATASETS[name]
    if name == "synth" and root is not None and (Path(root) / "synth.json").exists():
        meta = json.loads((Path(root) / "synth.json").read_text())
        spec = dataclasses.replace(spec, sensor_w=meta["sensor_w"], sensor_h=meta["sensor_h"],
                                   window_us=meta["window_us"], classes=tuple(meta["classes"]))
    return spec


def dataset_config(spec: DatasetSpec, variant: str = "b", bits=8, tick_bits: int = 12) -> Config:
    """The hardware/model configuration of a dataset: variant dims, the dataset's beta, window
    and sensor; `bits` one width or five per-layer widths."""
    bits = (bits,) * 5 if isinstance(bits, int) else tuple(bits)
    base = get_config(f"{variant}-{spec.beta}-{spec.window_us // 1000}ms")
    tag = "" if set(bits) == {8} else "-" + "".join(map(str, bits)) + "bit"
    return base.replace(name=f"{variant}-{spec.name}{tag}", sensor_w=spec.sensor_w,
                        sensor_h=spec.sensor_h, bits=bits, tick_bits=tick_bits)


def _class_of(spec: DatasetSpec, rel: Path, classes: list[str]) -> int | None:
    for part in rel.parts[:-1][::-1]:
        if part in classes:
            return classes.index(part)
    if spec.name == "mnistdvs":
        m = re.match(r"mnist_(\d)", rel.name)
        if m:
            return int(m.group(1))
    return None


def list_samples(spec: DatasetSpec, root, split: str) -> tuple[list[Path], np.ndarray, list[str]]:
    """(files, labels, class names) of a split. With `root/<train|test>` folders the split is
    theirs; otherwise every `test_every`-th file of each class (sorted by path) is test."""
    if split not in SPLIT_DIRS:
        raise ValueError("split must be 'train' or 'test'")
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"dataset folder {root} does not exist")
    split_dir = next((root / d for d in SPLIT_DIRS[split] if (root / d).is_dir()), None)
    base = split_dir if split_dir is not None else root
    files = sorted(p for p in base.rglob(f"*{spec.ext}") if p.is_file())
    if spec.classes is not None:
        classes = list(spec.classes)
    else:
        names = set()
        for p in files:
            rel = p.relative_to(base)
            if len(rel.parts) > 1:
                names.add(rel.parts[-2])
        classes = sorted(n for n in names if n not in spec.exclude)
    out, labels = [], []
    per_class: dict[int, int] = {}
    for p in files:
        rel = p.relative_to(base)
        c = _class_of(spec, rel, classes)
        if c is None:
            continue
        if split_dir is None:
            k = per_class.get(c, 0)
            per_class[c] = k + 1
            is_test = k % spec.test_every == spec.test_every - 1
            if is_test != (split == "test"):
                continue
        out.append(p)
        labels.append(c)
    if not out:
        raise DatasetError(f"{root}: no {spec.ext} files of split {split!r}")
    return out, np.asarray(labels, np.int64), classes


# ---------------------------------------------------------------------------------------------
# Windows and augmentation
# ---------------------------------------------------------------------------------------------
def window(ev: np.ndarray, sensor_w: int, sensor_h: int, window_us: int,
           start: str = "first") -> tuple[np.ndarray, int]:
    """One TIME_WINDOW of a recording, rebased: events with t0 <= t < t0 + TW (t0 = the first
    event's timestamp, or 0 with start='zero'), stably sorted by time, t -= t0. Events outside
    the sensor are dropped. Returns (events, number dropped outside the sensor)."""
    ev = E.as_events(ev)
    ev = ev[ev["kind"] == E.KIND_EVENT]
    inside = (ev["x"] < sensor_w) & (ev["y"] < sensor_h) & (ev["p"] <= 1)
    dropped = int((~inside).sum())
    ev = ev[inside]
    if not len(ev):
        return ev.copy(), dropped
    ev = ev[np.argsort(ev["t"], kind="stable")]
    t0 = int(ev["t"][0]) if start == "first" else 0
    keep = (ev["t"] >= t0) & (ev["t"] < t0 + window_us)
    out = ev[keep].copy()
    out["t"] -= np.uint64(t0)
    return out, dropped


def augment(ev: np.ndarray, sensor_w: int, sensor_h: int, rng: np.random.Generator,
            flip: bool = True, rotate_deg: float = 15.0) -> np.ndarray:
    """Training augmentation (paper §5.1): flip along x with probability 1/2 (if `flip`), then
    rotation of (x, y) about the event cloud's centroid by an angle uniform in
    [−rotate_deg, rotate_deg]; timestamps unchanged; events rotated off the sensor dropped."""
    if not len(ev):
        return ev
    x = ev["x"].astype(np.float64)
    y = ev["y"].astype(np.float64)
    if flip and rng.random() < 0.5:
        x = sensor_w - 1 - x
    if rotate_deg > 0:
        a = np.deg2rad(rng.uniform(-rotate_deg, rotate_deg))
        cx, cy = x.mean(), y.mean()
        c, s = np.cos(a), np.sin(a)
        x, y = cx + c * (x - cx) - s * (y - cy), cy + s * (x - cx) + c * (y - cy)
    xi, yi = np.rint(x).astype(np.int64), np.rint(y).astype(np.int64)
    ok = (xi >= 0) & (xi < sensor_w) & (yi >= 0) & (yi < sensor_h)
    out = ev[ok].copy()
    out["x"], out["y"] = xi[ok], yi[ok]
    return out


# ---------------------------------------------------------------------------------------------
# Loading a split, with a cache of built graphs
# ---------------------------------------------------------------------------------------------
@dataclasses.dataclass
class Split:
    spec: DatasetSpec
    name: str
    files: list[Path]
    samples: list[np.ndarray]      # windowed, rebased events
    labels: np.ndarray
    classes: list[str]
    dropped: int                   # events outside the sensor

    def __len__(self):
        return len(self.samples)


def load_split(spec: DatasetSpec, root, split: str, limit: int | None = None,
               window_start: str = "first", progress=None) -> Split:
    files, labels, classes = list_samples(spec, root, split)
    if limit is not None and limit < len(files):
        rng = np.random.default_rng(12345)          # a fixed, class-mixed subset
        keep = np.sort(rng.choice(len(files), limit, replace=False))
        files, labels = [files[i] for i in keep], labels[keep]
    samples, dropped = [], 0
    it = files if progress is None else progress(files, desc=f"read {spec.name} {split}")
    for p in it:
        ev, d = window(spec.read(p), spec.sensor_w, spec.sensor_h, spec.window_us, window_start)
        samples.append(ev)
        dropped += d
    return Split(spec, split, files, samples, labels, classes, dropped)


def files_fingerprint(spec_name: str, split_name: str, window_start: str, window_us: int,
                      files, labels) -> str:
    """Identity of recordings: file paths, sizes and modification times, labels, window."""
    h = hashlib.sha256()
    h.update(json.dumps([spec_name, split_name, window_start, window_us]).encode())
    for p, c in zip(files, labels):
        st = os.stat(p)
        h.update(f"{os.path.abspath(p)}|{st.st_size}|{st.st_mtime_ns}|{int(c)}\n".encode())
    return h.hexdigest()


def split_fingerprint(split: Split, window_start: str) -> str:
    """Identity of a split's data: file paths, sizes and modification times, labels, window."""
    return files_fingerprint(split.spec.name, split.name, window_start, split.spec.window_us,
                             split.files, split.labels)


# Recordings per cache file: the unit of parallel work and of claiming (a lock per file).
CHUNK = 32
# A lock older than this whose owner cannot be checked (another host) is taken as abandoned.
STALE_LOCK_S = 1800.0


class GraphCache:
    """Built graphs on disk, one file per chunk of CHUNK recordings, keyed by every graph
    parameter (beta, window, radius, sensor, tick bits, graph rules version) and by the
    chunk's data fingerprint: a changed parameter or file never serves a stale graph (the
    key is stored in the file and compared on load).

    Several builders (worker processes, ranks of a distributed run, separate jobs) may fill
    one folder at once: a builder claims a chunk by creating its `.lock` file exclusively
    (O_EXCL), writes the graphs atomically (efgcn.fileio.atomic_write), then removes the
    lock; the others skip claimed chunks and wait for their files. A lock whose process is
    gone (same host) or that is older than STALE_LOCK_S (another host) is broken and the
    chunk built again, so a crashed builder never blocks the folder."""

    def __init__(self, directory):
        self.dir = Path(directory)

    def path(self, key: dict) -> Path:
        digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:20]
        return self.dir / f"graphs-{key.get('dataset', 'x')}-{key.get('split', 'x')}-{digest}.npz"

    def load(self, key: dict):
        """The graphs stored under `key`, or None (no file, another key, a damaged file)."""
        from efgcn.model.graphs import GraphSet
        p = self.path(key)
        if not p.exists():
            return None
        try:
            with np.load(p, allow_pickle=False) as d:
                if json.loads(str(d["cache_key"])) != key:
                    return None
                return GraphSet.from_npz_dict(d)
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            return None             # damaged (e.g. a copy cut short): rebuilt and replaced

    def save(self, key: dict, gs) -> Path:
        arrays = dict(cache_key=np.array(json.dumps(key, sort_keys=True)), **gs.to_npz_dict())
        return atomic_write(self.path(key), lambda f: np.savez(f, **arrays))

    # ---- claims --------------------------------------------------------------------------
    def _lock(self, key: dict) -> Path:
        return self.path(key).with_suffix(".lock")

    def claim(self, key: dict) -> bool:
        """Claim the chunk of `key` for building: True when this process now holds it."""
        self.dir.mkdir(parents=True, exist_ok=True)
        lock = self._lock(key)
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            return False
        with os.fdopen(fd, "w") as f:
            f.write(f"{socket.gethostname()} {os.getpid()} {time.time():.3f}\n")
        return True

    def release(self, key: dict) -> None:
        self._lock(key).unlink(missing_ok=True)

    def break_if_stale(self, key: dict, stale_s: float = STALE_LOCK_S) -> bool:
        """Remove the chunk's lock when its builder is gone; True when it was removed."""
        lock = self._lock(key)
        try:
            host, pid, t = lock.read_text().split()
            pid, t = int(pid), float(t)
        except FileNotFoundError:
            return False
        except (OSError, ValueError):           # half-written by a builder that died at once
            host, pid, t = "", 0, lock.stat().st_mtime if lock.exists() else 0.0
        alive = True
        if host == socket.gethostname() and pid > 0:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                alive = False
            except PermissionError:
                pass
        if alive and time.time() - t < stale_s:
            return False
        # rename first: of two builders breaking the same lock only one succeeds
        gone = lock.with_name(f"{lock.name}.broken-{socket.gethostname()}-{os.getpid()}")
        try:
            os.rename(lock, gone)
        except FileNotFoundError:
            return False
        gone.unlink(missing_ok=True)
        return True


def cache_key(cfg: Config, split: Split, window_start: str = "first") -> dict:
    """The key of a whole split (its graph parameters and data fingerprint)."""
    from efgcn.model.graphs import graph_key
    k = graph_key(cfg)
    k.update(dataset=split.spec.name, split=split.name,
             data=split_fingerprint(split, window_start))
    return k


def chunk_keys(cfg: Config, split: Split, window_start: str = "first",
               keep_events: bool = False, chunk: int | None = None) -> list[tuple[int, int, dict]]:
    """(first, end, key) of every cache chunk of a split (`chunk` recordings, default
    CHUNK): recordings [first, end)."""
    from efgcn.model.graphs import graph_key
    chunk = CHUNK if chunk is None else chunk
    base = dict(graph_key(cfg), dataset=split.spec.name, split=split.name,
                keep_events=keep_events)
    out = []
    for a in range(0, len(split), chunk):
        b = min(len(split), a + chunk)
        data = files_fingerprint(split.spec.name, split.name, window_start,
                                 split.spec.window_us, split.files[a:b], split.labels[a:b])
        out.append((a, b, dict(base, data=data, first=a, end=b)))
    return out


def _build_chunk(cache_dir, key, cfg, samples, labels, keep_events):
    """Build one claimed chunk, store it, release its claim (in a worker or in-process)."""
    from efgcn.model import graphs as G
    cache = GraphCache(cache_dir)
    try:
        gs = G.build_graphs(cfg, samples, labels, keep_events=keep_events)
        cache.save(key, gs)
        return gs
    finally:
        cache.release(key)


def _pool_init() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # Ctrl-C is the main process's to handle


def split_graphs(cfg: Config, split: Split, cache: GraphCache | None = None,
                 window_start: str = "first", keep_events: bool = False, workers: int = 0,
                 stats: dict | None = None, chunk: int | None = None, poll_s: float = 0.1,
                 stale_s: float = STALE_LOCK_S):
    """Graphs of a split (lean unless keep_events), from the cache when it holds them.

    With a cache the split is built chunk by chunk (CHUNK recordings each): every chunk
    once, by whichever builder claims it first, with `workers` processes (0: in this
    process); builders sharing the folder (ranks, jobs) divide the chunks between them.
    `stats`, when a dict, receives the chunks this call built and loaded."""
    from efgcn.model import graphs as G
    if cache is None:
        return G.build_graphs(cfg, split.samples, split.labels, keep_events=keep_events)
    chunks = chunk_keys(cfg, split, window_start, keep_events, chunk)
    done: dict[int, object] = {}
    built: list[int] = []
    pool = (cf.ProcessPoolExecutor(workers, initializer=_pool_init) if workers > 0 else None)
    inflight: dict = {}
    todo = list(range(len(chunks)))
    try:
        while todo or inflight:
            waiting = []
            for i in todo:
                a, b, key = chunks[i]
                gs = cache.load(key)
                if gs is not None:
                    done[i] = gs
                    continue
                if len(inflight) >= max(1, workers) or not cache.claim(key):
                    waiting.append(i)
                    continue
                gs = cache.load(key)          # finished by another between load and claim
                if gs is not None:
                    cache.release(key)
                    done[i] = gs
                    continue
                args = (cache.dir, key, cfg, split.samples[a:b], split.labels[a:b],
                        keep_events)
                if pool is None:
                    done[i] = _build_chunk(*args)
                    built.append(i)
                else:
                    inflight[pool.submit(_build_chunk, *args)] = i
            todo = waiting
            if inflight:
                fin, _ = cf.wait(inflight, timeout=poll_s, return_when=cf.FIRST_COMPLETED)
                for fut in fin:
                    i = inflight.pop(fut)
                    done[i] = fut.result()
                    built.append(i)
            elif todo:                        # every remaining chunk is another's: wait
                time.sleep(poll_s)
                for i in todo:
                    cache.break_if_stale(chunks[i][2], stale_s)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    if stats is not None:
        stats.update(chunks=len(chunks), built=sorted(built),
                     loaded=sorted(set(done) - set(built)))
    if not chunks:
        return G.build_graphs(cfg, [], split.labels, keep_events=keep_events)
    return G.GraphSet.concat([done[i] for i in range(len(chunks))])
