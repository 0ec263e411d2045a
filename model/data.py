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

import dataclasses
import hashlib
import json
import os
import re
from pathlib import Path

import numpy as np

from efgcn import events as E
from efgcn.config import Config, get_config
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


def split_fingerprint(split: Split, window_start: str) -> str:
    """Identity of a split's data: file paths, sizes and modification times, labels, window."""
    h = hashlib.sha256()
    h.update(json.dumps([split.spec.name, split.name, window_start, split.spec.window_us]).encode())
    for p, c in zip(split.files, split.labels):
        st = os.stat(p)
        h.update(f"{os.path.abspath(p)}|{st.st_size}|{st.st_mtime_ns}|{int(c)}\n".encode())
    return h.hexdigest()


class GraphCache:
    """Built graphs on disk, keyed by every graph parameter (beta, window, radius, sensor,
    tick bits, graph rules version) and by the data's fingerprint: a changed parameter or
    file never serves a stale graph (the key is stored in the file and compared on load)."""

    def __init__(self, directory):
        self.dir = Path(directory)

    def path(self, key: dict) -> Path:
        digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:20]
        return self.dir / f"graphs-{key.get('dataset', 'x')}-{key.get('split', 'x')}-{digest}.npz"

    def load(self, key: dict):
        from efgcn.model.graphs import GraphSet
        p = self.path(key)
        if not p.exists():
            return None
        with np.load(p, allow_pickle=False) as d:
            if json.loads(str(d["cache_key"])) != key:
                return None
            return GraphSet.from_npz_dict(d)

    def save(self, key: dict, gs) -> Path:
        self.dir.mkdir(parents=True, exist_ok=True)
        p = self.path(key)
        tmp = p.with_name(p.name + ".tmp.npz")
        np.savez(tmp, cache_key=np.array(json.dumps(key, sort_keys=True)), **gs.to_npz_dict())
        os.replace(tmp, p)
        return p


def cache_key(cfg: Config, split: Split, window_start: str = "first") -> dict:
    from efgcn.model.graphs import graph_key
    k = graph_key(cfg)
    k.update(dataset=split.spec.name, split=split.name,
             data=split_fingerprint(split, window_start))
    return k


def split_graphs(cfg: Config, split: Split, cache: GraphCache | None = None,
                 window_start: str = "first", keep_events: bool = False):
    """Graphs of a split (lean unless keep_events), from the cache when it holds them."""
    from efgcn.model.graphs import build_graphs
    key = dict(cache_key(cfg, split, window_start), keep_events=keep_events)
    if cache is not None:
        gs = cache.load(key)
        if gs is not None:
            return gs
    gs = build_graphs(cfg, split.samples, split.labels, keep_events=keep_events)
    if cache is not None:
        cache.save(key, gs)
    return gs
