"""Training and evaluation: float epochs, then quantisation-aware epochs, export, and the
float / fake-quant / integer (golden) accuracies side by side (docs/model.md).

Adam with an ExponentialLR schedule (paper §5.1), float epochs then QAT epochs (defaults:
the paper's 100 + 50 for recorded datasets, 24 + 6 for synth; options.SCHEDULES),
augmentation (flip along x except MNIST-DVS, rotation about the event centroid, timestamps
unchanged), a checkpoint after every epoch (resume continues it exactly: the
resumed run writes the same bundle, byte for byte), a metrics JSON per run, CPU by default and
CUDA when present.

Checkpoints hold plain data only (tensors, numbers, strings, containers) and are read with
`torch.load(weights_only=True)`: a run folder from someone else cannot run code on load.
"""
from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import os
import pickle
import random
import signal
import time
import zipfile
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from efgcn.model import data as D
from efgcn.model import distributed as DD
from efgcn.model import export as X
from efgcn.model import integer as I
from efgcn.model import net as N
from efgcn.model.graphs import GraphSet, build_graphs, graph_flops
from efgcn.model.options import TrainConfig
from efgcn.model.options import progress_bar as _progress
from efgcn.model.quant import QuantSpec

CHECKPOINT = "checkpoint.pt"
FLOAT_MODEL = "float_model.pt"
METRICS = "metrics.json"
BUNDLE = "bundle"
# Fields every checkpoint holds (name: type); the RNG states of python/numpy's global
# generators and CUDA are optional (older checkpoints lack them).
_CKPT_FIELDS = {"model": dict, "opt": dict, "sched": dict, "phase": str, "epoch": int,
                "rng": dict, "torch_rng": torch.Tensor, "metrics": dict, "train_config": dict}


class CheckpointError(ValueError):
    """A checkpoint or model file that is missing, truncated, corrupted, or holds more than
    plain data (a pickled object that would run code)."""


def _reason(exc: BaseException) -> str:
    """The informative line of a torch.load error (its first sentence, without the advice)."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()
             and "weights_only" not in ln and "torch.load" not in ln]
    text = lines[0] if lines else type(exc).__name__
    return text.split(". ")[0].rstrip(".")


def load_torch_file(path) -> object:
    """torch.load of a file we wrote, as untrusted input: plain data only, on the CPU."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such file")
    damaged = f"{path}: not a readable checkpoint, truncated or corrupted"
    if not zipfile.is_zipfile(path):      # torch.save writes a zip; its directory is at the end
        raise CheckpointError(f"{damaged} (no zip directory)")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        if "global" in _reason(exc).lower():          # a class or function to call on load
            raise CheckpointError(f"{path}: refused: holds a pickled object, not plain data "
                                  f"({_reason(exc)})") from None
        raise CheckpointError(f"{damaged} ({_reason(exc)})") from None
    except Exception as exc:              # torch/zip/pickle errors of a damaged file
        raise CheckpointError(f"{damaged} ({_reason(exc)})") from None


def load_checkpoint(path) -> dict:
    """A training checkpoint, its fields checked (CheckpointError names the file and field)."""
    st = load_torch_file(path)
    if not isinstance(st, dict):
        raise CheckpointError(f"{path}: not a training checkpoint (a {type(st).__name__})")
    for name, typ in _CKPT_FIELDS.items():
        if not isinstance(st.get(name), typ):
            raise CheckpointError(f"{path}: field {name!r} is missing or not a "
                                  f"{typ.__name__}")
    if st["phase"] not in ("float", "qat"):
        raise CheckpointError(f"{path}: field 'phase' is {st['phase']!r}, not float or qat")
    try:
        st["train_config"] = TrainConfig(**st["train_config"])
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f"{path}: field 'train_config': {exc}") from None
    return st


def _load_into(model, sd, path) -> None:
    try:
        model.load_state_dict(sd)
    except (RuntimeError, TypeError, KeyError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise CheckpointError(f"{path}: the model weights do not fit the model "
                              f"({first})") from None


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


# ---------------------------------------------------------------------------------------------
# Augmented graphs (optionally built in worker processes)
# ---------------------------------------------------------------------------------------------
def _augmented_events(samples, sensor, flip, rotate_deg, seed) -> list:
    rng = np.random.default_rng(seed)
    return [D.augment(s, sensor[0], sensor[1], rng, flip, rotate_deg) for s in samples]


def _augmented_graphs(cfg, samples, labels, sensor, flip, rotate_deg, seed,
                      rank: int = 0, world: int = 1) -> GraphSet:
    """The augmented graphs of `samples`; with `world` > 1 those of positions rank, rank +
    world, ... only (every rank augments all samples with the one generator, so each sample
    gets the augmentation one process gives it, and builds the graphs of its share)."""
    aug = _augmented_events(samples, sensor, flip, rotate_deg, seed)
    if world > 1:
        aug, labels = aug[rank::world], labels[rank::world]
    return build_graphs(cfg, aug, labels, keep_events=False)


def _gather_shares(share: GraphSet, k: int, d: DD.Dist) -> GraphSet:
    """The graphs of all k positions from every rank's share (positions r, r + world, ...):
    graphs are built per sample, so they equal one process's build of all k."""
    parts = DD.gather_objects(share, d)
    pos = np.concatenate([np.arange(r, k, d.world) for r in range(d.world)])
    where = np.empty(k, np.int64)
    where[pos] = np.arange(k)
    return GraphSet.concat(parts).batch(where)


def _worker_init() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # Ctrl-C is the main process's to handle


class AugmentedPool:
    """The training graphs: each epoch a fraction of the samples is re-augmented (its graph
    rebuilt with the golden rules); with workers, the next epoch's part is built meanwhile."""

    def __init__(self, cfg, split: D.Split, base: GraphSet, tc: TrainConfig, flip: bool,
                 d: DD.Dist | None = None):
        self.cfg, self.split, self.tc, self.flip = cfg, split, tc, flip
        self.d = d if d is not None and d.enabled else None      # ranks share the building
        self.graphs = base
        self.rng = np.random.default_rng(tc.seed + 7)
        self.pool = (cf.ProcessPoolExecutor(tc.workers, initializer=_worker_init)
                     if tc.workers > 0 else None)
        self.pending = None

    def _job(self, epoch: int):
        n = len(self.split)
        k = n if self.tc.aug_refresh >= 1 else int(round(self.tc.aug_refresh * n))
        idx = np.sort(self.rng.choice(n, k, replace=False)) if k < n else np.arange(n)
        args = (self.cfg, [self.split.samples[i] for i in idx], self.split.labels[idx],
                (self.cfg.sensor_w, self.cfg.sensor_h), self.flip, self.tc.rotate_deg,
                self.tc.seed * 100_003 + epoch)
        if self.d is not None:
            args += (self.d.rank, self.d.world)
        return idx, args

    def refresh(self, epoch: int) -> None:
        if not self.tc.augment:
            return
        if self.pool is None:
            idx, args = self._job(epoch)
            new = _augmented_graphs(*args)
        else:
            if self.pending is None:
                idx, args = self._job(epoch)
                self.pending = (idx, self.pool.submit(_augmented_graphs, *args))
            idx, fut = self.pending
            new = fut.result()
            nidx, nargs = self._job(epoch + 1)                      # build the next meanwhile
            self.pending = (nidx, self.pool.submit(_augmented_graphs, *nargs))
        if self.d is not None:
            new = _gather_shares(new, len(idx), self.d)
        self._merge(idx, new)

    def _merge(self, idx, new: GraphSet) -> None:
        n = self.graphs.n
        keep = np.setdiff1d(np.arange(n), idx)
        merged = GraphSet.concat([self.graphs.batch(keep), new])
        where = np.empty(n, np.int64)
        where[np.concatenate([keep, idx])] = np.arange(n)
        self.graphs = merged.batch(where)

    def replay(self, epochs: int) -> None:
        """The pool as `epochs` refreshes left it (resume): the same draws from the pool's
        generator, each sample's latest augmentation re-made with its job's seed, and their
        graphs built once (graphs are built per sample, so the grouping does not matter)."""
        if not self.tc.augment or epochs <= 0:
            return
        jobs = [self._job(e) for e in range(epochs)]             # advances self.rng as refresh
        first = max([e for e, (idx, _) in enumerate(jobs) if len(idx) == len(self.split)],
                    default=0)                                    # a full refresh hides earlier
        latest = {}
        for idx, (_, samples, _, sensor, flip, rot, seed, *_) in jobs[first:]:
            for i, ev in zip(idx, _augmented_events(samples, sensor, flip, rot, seed)):
                latest[int(i)] = ev
        if not latest:
            return
        idx = np.array(sorted(latest), np.int64)
        if self.d is None:
            new = build_graphs(self.cfg, [latest[i] for i in idx], self.split.labels[idx],
                               keep_events=False)
        else:                                   # each rank its share, as in refresh
            mine = idx[self.d.rank::self.d.world]
            new = _gather_shares(build_graphs(self.cfg, [latest[i] for i in mine],
                                              self.split.labels[mine], keep_events=False),
                                 len(idx), self.d)
        self._merge(idx, new)

    def close(self):
        if self.pool is not None:
            self.pool.shutdown(wait=False, cancel_futures=True)


# ---------------------------------------------------------------------------------------------
# Evaluation helpers
# ---------------------------------------------------------------------------------------------
@torch.no_grad()
def predict(model, graphs: GraphSet, mode: str, device, batch_size: int = 64) -> np.ndarray:
    model.eval()
    out = []
    for a in range(0, graphs.n, batch_size):
        b = N.to_torch(graphs.batch(np.arange(a, min(graphs.n, a + batch_size)))).to(device)
        out.append(model(b, mode=mode).argmax(1).cpu().numpy())
    return np.concatenate(out) if out else np.zeros(0, np.int64)


def accuracy(pred, labels) -> float:
    return float(np.mean(np.asarray(pred) == np.asarray(labels))) if len(labels) else 0.0


@torch.no_grad()
def calibrate(model, graphs: GraphSet, device, batches: int, batch_size: int, seed: int = 0):
    """Observe the activation ranges of the float model (BN running statistics)."""
    model.eval()
    model.reset_observers()
    rng = np.random.default_rng(seed)
    order = rng.permutation(graphs.n)
    for k in range(max(1, batches)):
        idx = order[k * batch_size:(k + 1) * batch_size]
        if not len(idx):
            break
        model(N.to_torch(graphs.batch(idx)).to(device), mode="float", observe=True)


# ---------------------------------------------------------------------------------------------
# The run
# ---------------------------------------------------------------------------------------------
def _save_ckpt(path: Path, state: dict) -> None:
    """Atomic: an interruption leaves the previous file whole."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        torch.save(state, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _rng_states(rng, device, own_device_only: bool = False) -> dict:
    """Every generator that influences a run, as plain data (weights_only loadable); a
    distributed run stores rank 0's own CUDA device's (every rank's is in that state)."""
    npg = np.random.get_state(legacy=False)
    st = {"rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
          "py_rng": random.getstate(),
          "np_global_rng": {**npg, "state": {"key": npg["state"]["key"].tolist(),
                                             "pos": int(npg["state"]["pos"])}}}
    if device.type == "cuda":
        st["cuda_rng"] = ([torch.cuda.get_rng_state(device)] if own_device_only
                          else torch.cuda.get_rng_state_all())
    return st


def _set_rng_states(st: dict, rng, path, own_device=None) -> None:
    """Restore the generators; with `own_device` (a distributed rank) the first stored
    CUDA state goes to this rank's device."""
    try:
        rng.bit_generator.state = st["rng"]
        torch.set_rng_state(st["torch_rng"])
        if "py_rng" in st:
            v, internal, gauss = st["py_rng"]
            random.setstate((v, tuple(internal), gauss))
        if "np_global_rng" in st:
            g = st["np_global_rng"]
            np.random.set_state({**g, "state": {"key": np.array(g["state"]["key"], np.uint32),
                                                "pos": g["state"]["pos"]}})
        if "cuda_rng" in st and torch.cuda.is_available():
            if own_device is not None and own_device.type == "cuda":
                torch.cuda.set_rng_state(st["cuda_rng"][0], own_device)
            else:
                torch.cuda.set_rng_state_all(st["cuda_rng"])
    except (TypeError, ValueError, KeyError, RuntimeError) as exc:
        raise CheckpointError(f"{path}: a random generator state is malformed ({exc})") from None


def _write_json(path: Path, obj) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    os.replace(tmp, path)


def load_data(tc: TrainConfig, progress=None):
    spec = D.dataset_spec(tc.dataset, tc.root)
    bits, head_bits = tc.bit_widths()
    cfg = D.dataset_config(spec, tc.variant, bits)
    cache = D.GraphCache(tc.cache) if tc.cache else None
    train = D.load_split(spec, tc.root, "train", tc.max_train, tc.window_start, progress)
    test = D.load_split(spec, tc.root, "test", tc.max_test, tc.window_start, progress)
    return spec, cfg, head_bits, cache, train, test


def _load_state(ck_path: Path, resume: bool, d: DD.Dist):
    """The checkpoint to resume (None: a new run); in a distributed run rank 0 reads it
    and hands it to the others (their run folder need not be shared)."""
    if not d.enabled:
        return load_checkpoint(ck_path) if resume and ck_path.exists() else None
    got = None
    if d.main:
        try:
            got = ("ok", load_checkpoint(ck_path) if resume and ck_path.exists() else None)
        except CheckpointError as exc:
            got = ("error", str(exc))
    kind, val = DD.broadcast(got, d)
    if kind == "error":
        raise CheckpointError(val)
    return val


def train(tc: TrainConfig, resume: bool = False, log=print) -> dict:
    """Train (or resume) a run in `tc.out`; returns the final metrics. Under torchrun with
    several ranks the run is data-parallel (efgcn.model.distributed): every rank trains, rank
    0 alone writes the run folder and returns the metrics (the others return {})."""
    if DD.launched():
        d, device = DD.init(tc.device)
        try:
            return _train(tc, resume, log if d.main else (lambda *a, **k: None), d, device)
        finally:
            DD.close()
    return _train(tc, resume, log, DD.Dist(), None)


def _train(tc: TrainConfig, resume: bool, log, d: DD.Dist, device) -> dict:
    torch.set_num_threads(max(1, tc.threads))
    out = Path(tc.out)
    if d.main:
        out.mkdir(parents=True, exist_ok=True)
    ck_path = out / CHECKPOINT
    state = _load_state(ck_path, resume, d)
    tc = tc.resolved()
    if state is not None:
        # the run's own options; only where it lives and how it reports may differ
        tc = dataclasses.replace(state["train_config"], out=tc.out, progress=tc.progress)
        log(f"resuming {out} after {state['phase']} epoch {state['epoch'] + 1}")
    bar = _progress(tc.progress and d.main)
    t_start = time.time()
    spec, cfg, head_bits, cache, train_split, test_split = load_data(tc, bar)
    classes = len(train_split.classes)
    t0 = time.time()
    # ranks sharing the cache folder divide its chunks between them
    train_g = D.split_graphs(cfg, train_split, cache, tc.window_start, workers=tc.workers)
    test_g = D.split_graphs(cfg, test_split, cache, tc.window_start, workers=tc.workers)
    t_graphs = time.time() - t0
    device = pick_device(tc.device) if device is None else device
    torch.manual_seed(tc.seed)
    qspec = QuantSpec(head_bits=head_bits, pol=tc.pol, zero_point=tc.zero_point)
    model = N.EFGCN(cfg, classes, qspec, dropout=tc.dropout).to(device)
    fwd = model                               # what the training steps call
    sampler = None
    if d.enabled:
        from torch.nn.parallel import DistributedDataParallel as DDP
        model.sync = DD.Sync(d.group)
        model.dropout = DD.ShardDropout(tc.dropout)
        # buffers (BN running statistics, observed ranges) stay equal: every rank updates
        # them from the same global statistics, so they need no broadcast per step
        fwd = DDP(model, forward_sync_buffers=False)
        sampler = DD.GlobalBatchSampler(train_g.n, tc.batch_size, d)
    flip = spec.flip if tc.flip is None else tc.flip
    log(f"{cfg.name}: {classes} classes, {len(train_split)} train / {len(test_split)} test "
        f"samples ({np.mean([len(s) for s in train_split.samples]):.0f} events each), "
        f"{model.param_count():,} parameters, device {device}"
        f"{f' x {d.world} ranks' if d.enabled else ''}; graphs {t_graphs:.1f} s")
    metrics = {"config": config_summary(cfg), "train_config": dataclasses.asdict(tc),
               "classes": train_split.classes, "params": model.param_count(), "epochs": [],
               "device": str(device), "train_seconds": 0.0}
    if d.enabled:
        metrics["world_size"] = d.world
    float_start, qat_start, in_qat = 0, 0, False
    rng = np.random.default_rng(tc.seed)
    if state is not None:
        _load_into(model, state["model"], ck_path)
        metrics = state["metrics"]
        _set_rng_states(state, rng, ck_path, device if d.enabled else None)
        if state["phase"] == "float":
            float_start = state["epoch"] + 1
        else:
            float_start, qat_start, in_qat = tc.epochs, state["epoch"] + 1, True
    pool = AugmentedPool(cfg, train_split, train_g, tc, flip, d)
    if state is not None:
        pool.replay(len(metrics["epochs"]))
    elapsed0 = metrics.get("train_seconds", 0.0)
    t_train = time.time()
    live_bar = None
    try:
        for ph in ("float", "qat"):
            n_ep = tc.epochs if ph == "float" else tc.qat_epochs
            start = float_start if ph == "float" else qat_start
            lr, gamma = (tc.lr, tc.gamma) if ph == "float" else (tc.qat_lr, tc.qat_gamma)
            opt = torch.optim.Adam(model.parameters(), lr=lr, weight_decay=tc.weight_decay)
            sched = torch.optim.lr_scheduler.ExponentialLR(opt, gamma)
            if state is not None and state["phase"] == ph:
                try:
                    opt.load_state_dict(state["opt"])
                    sched.load_state_dict(state["sched"])
                except (ValueError, KeyError, TypeError, RuntimeError) as exc:
                    raise CheckpointError(f"{ck_path}: optimiser or scheduler state does not "
                                          f"fit ({exc})") from None
            if ph == "qat" and not in_qat and n_ep > 0:
                calibrate(model, train_g, device, tc.calib_batches, tc.batch_size, tc.seed)
                if d.main:
                    metrics["calibrated_acc"] = accuracy(predict(model, test_g, "qat", device),
                                                         test_g.labels)
                    log(f"calibrated: fake-quant test accuracy before QAT "
                        f"{metrics['calibrated_acc']:.4f}")
            observe_n = tc.observe_qat_epochs if tc.observe_qat_epochs >= 0 else (n_ep + 1) // 2
            for ep in range(start, n_ep):
                te = time.time()
                pool.refresh(len(metrics["epochs"]))
                t_aug = time.time() - te
                g = pool.graphs
                model.train()
                order = rng.permutation(g.n)
                nb = (g.n + tc.batch_size - 1) // tc.batch_size
                it = range(nb) if bar is None else bar(range(nb), desc=f"{ph} {ep + 1}/{n_ep}")
                live_bar = it if bar is not None else None
                loss_sum = correct = seen = 0
                if sampler is not None:
                    sampler.set_order(order)
                    shards = sampler.batches()
                for k in it:
                    if sampler is None:
                        idx = order[k * tc.batch_size:(k + 1) * tc.batch_size]
                    else:                  # this rank's share of the global batch k
                        n_global, rows, idx = next(shards)
                        model.dropout.rows = torch.from_numpy(rows).to(device)
                        model.dropout.global_n = n_global
                    b = N.to_torch(g.batch(idx)).to(device)
                    logits = fwd(b, mode=ph, observe=(ph == "qat" and ep < observe_n))
                    if sampler is None:
                        loss = F.cross_entropy(logits, b.labels)
                    else:  # x world / global size: DDP's average is the global batch's mean
                        loss_local = F.cross_entropy(logits, b.labels, reduction="sum")
                        loss = loss_local * (d.world / n_global)
                    opt.zero_grad(set_to_none=True)
                    loss.backward()
                    opt.step()
                    if sampler is None:
                        loss_sum += float(loss.detach()) * len(idx)
                    else:
                        loss_sum += float(loss_local.detach())
                    correct += int((logits.argmax(1) == b.labels).sum())
                    seen += len(idx)
                    if bar is not None:
                        it.set_postfix(loss=f"{loss_sum / seen:.3f}", acc=f"{correct / seen:.3f}")
                if sampler is not None:
                    loss_sum, correct, seen = DD.reduce_sums([loss_sum, correct, seen], d, device)
                sched.step()
                acc = (accuracy(predict(model, test_g, ph, device), test_g.labels)
                       if d.main else None)
                row = {"phase": ph, "epoch": ep + 1, "loss": loss_sum / max(seen, 1),
                       "train_acc": correct / max(seen, 1), "test_acc": acc,
                       "lr": opt.param_groups[0]["lr"], "seconds": time.time() - te,
                       "augment_seconds": t_aug}
                metrics["epochs"].append(row)
                metrics["train_seconds"] = elapsed0 + time.time() - t_train
                if not d.main:
                    continue
                log(f"{ph} epoch {ep + 1}/{n_ep}: loss {row['loss']:.4f} train "
                    f"{row['train_acc']:.4f} test {acc:.4f} ({row['seconds']:.1f} s, "
                    f"augmentation {t_aug:.1f} s)")
                # the augmented pool is not stored: resume replays it (AugmentedPool.replay)
                _save_ckpt(ck_path, {"model": model.state_dict(), "opt": opt.state_dict(),
                                     "sched": sched.state_dict(), "phase": ph, "epoch": ep,
                                     "metrics": metrics, "train_config": dataclasses.asdict(tc),
                                     **_rng_states(rng, device, d.enabled)})
                _write_json(out / METRICS, metrics)
            if ph == "float" and "float_acc" not in metrics and d.main:
                metrics["float_acc"] = accuracy(predict(model, test_g, "float", device),
                                                test_g.labels)
                _save_ckpt(out / FLOAT_MODEL, model.state_dict())
    finally:
        if live_bar is not None:
            live_bar.close()          # clears the bar, so an interruption's line stands alone
        pool.close()
    metrics["train_seconds"] = elapsed0 + time.time() - t_train
    model.sync = None                 # what follows is rank 0's alone
    if not d.main:
        return {}
    if not bool(model.observed):                      # no QAT epochs: calibrate for export
        calibrate(model, train_g, device, tc.calib_batches, tc.batch_size, tc.seed)
    res = finish(model, cfg, train_split.classes, test_split, test_g, tc, out, log, metrics)
    res["total_seconds"] = time.time() - t_start
    _write_json(out / METRICS, res)
    return res


def config_summary(cfg) -> dict:
    return X.config_to_dict(cfg)


def finish(model, cfg, classes, test_split, test_g, tc: TrainConfig, out: Path, log,
           metrics: dict) -> dict:
    """Export the bundle and evaluate float, fake-quant and integer side by side (the float
    accuracy is the model's at the end of the float epochs)."""
    model = model.to("cpu")
    float_acc = metrics.get("float_acc")
    qat_pred = predict(model, test_g, "qat", torch.device("cpu"))
    fq_acc = accuracy(qat_pred, test_g.labels)
    meta = {"dataset": tc.dataset, "float_acc": float_acc, "fake_quant_acc": fq_acc}
    bundle = X.export_bundle(model, out / BUNDLE, classes, meta)
    res = dict(metrics)
    res.update(float_acc=float_acc, fake_quant_acc=fq_acc, bundle=str(bundle),
               flops_per_event=graph_flops(cfg, test_g))
    if tc.golden:
        n = len(test_split) if tc.golden_max is None else min(tc.golden_max, len(test_split))
        t0 = time.time()
        qp = X.load_bundle(bundle).params
        logits = I.golden_logits(cfg, qp, test_split.samples[:n])
        g_pred = logits.argmax(1)
        res.update(integer_acc=accuracy(g_pred, test_split.labels[:n]), integer_samples=n,
                   integer_vs_fake_quant_agreement=accuracy(g_pred, qat_pred[:n]),
                   fake_quant_acc_on_integer_samples=accuracy(qat_pred[:n], test_split.labels[:n]),
                   golden_seconds=time.time() - t0)
    log(summary_table(res))
    return res


def summary_table(res: dict) -> str:
    def f(v):
        return "-" if v is None else f"{100 * v:.2f} %"
    rows = [("float", f(res.get("float_acc"))), ("fake-quant (QAT)", f(res.get("fake_quant_acc")))]
    if "integer_acc" in res:
        rows.append((f"integer (golden, {res['integer_samples']} samples)", f(res["integer_acc"])))
        if "integer_vs_fake_quant_agreement" in res:
            rows.append(("integer = fake-quant predictions",
                         f(res["integer_vs_fake_quant_agreement"])))
    if "flops_per_event" in res:
        fl = res["flops_per_event"]
        rows.append(("FLOPs per event (test graphs)", f"{fl['total']:,.0f} (sample mean "
                                                      f"{fl['sample_mean']:,.0f})"))
    rows.append(("parameters", f"{res.get('params', 0):,}"))
    if "train_seconds" in res:
        rows.append(("training time", f"{res['train_seconds']:.0f} s"))
    w = max(len(r[0]) for r in rows)
    return "\n".join(f"{a:<{w}}  {b}" for a, b in rows)


# ---------------------------------------------------------------------------------------------
# Evaluation of a finished run or a bundle
# ---------------------------------------------------------------------------------------------
def evaluate(run_dir=None, bundle=None, dataset: str | None = None, root: str | None = None,
             max_test: int | None = None, golden: bool = True, golden_max: int | None = None,
             cache: str | None = "out/graph-cache", progress: bool = True, log=print) -> dict:
    """Accuracy of a run (float, fake-quant and integer) or of a bundle alone (integer)."""
    bar = _progress(progress)
    res: dict = {}
    if run_dir is not None:
        run_dir = Path(run_dir)
        st = load_checkpoint(run_dir / CHECKPOINT)
        tc = st["train_config"]
        dataset, root = dataset or tc.dataset, root or tc.root
        spec = D.dataset_spec(dataset, root)
        bits, head_bits = tc.bit_widths()
        cfg = D.dataset_config(spec, tc.variant, bits)
        test = D.load_split(spec, root, "test", max_test, tc.window_start, bar)
        test_g = D.split_graphs(cfg, test, D.GraphCache(cache) if cache else None)
        model = N.EFGCN(cfg, len(st["metrics"]["classes"]),
                        QuantSpec(head_bits=head_bits, pol=tc.pol, zero_point=tc.zero_point))
        if (run_dir / FLOAT_MODEL).exists():
            fm = load_torch_file(run_dir / FLOAT_MODEL)
            if not isinstance(fm, dict):
                raise CheckpointError(f"{run_dir / FLOAT_MODEL}: not a model state")
            _load_into(model, fm, run_dir / FLOAT_MODEL)
            res["float_acc"] = accuracy(predict(model, test_g, "float", torch.device("cpu")),
                                        test.labels)
        _load_into(model, st["model"], run_dir / CHECKPOINT)
        if bool(model.observed):
            qp_pred = predict(model, test_g, "qat", torch.device("cpu"))
            res["fake_quant_acc"] = accuracy(qp_pred, test.labels)
        bundle = bundle or (run_dir / BUNDLE)
    if bundle is None:
        raise ValueError("give a run folder or a bundle")
    b = X.load_bundle(bundle)
    if run_dir is None:
        if dataset is None or root is None:
            raise ValueError("evaluating a bundle alone needs --dataset and --root")
        spec = D.dataset_spec(dataset, root)
        test = D.load_split(spec, root, "test", max_test, "first", bar)
        test_g = D.split_graphs(b.cfg, test, D.GraphCache(cache) if cache else None)
    cfg = b.cfg
    res["flops_per_event"] = graph_flops(cfg, test_g)
    if golden:
        n = len(test) if golden_max is None else min(golden_max, len(test))
        t0 = time.time()
        logits = I.golden_logits(cfg, b.params, test.samples[:n])
        pred = logits.argmax(1)
        res.update(integer_acc=accuracy(pred, test.labels[:n]), integer_samples=n,
                   golden_seconds=time.time() - t0)
        if "fake_quant_acc" in res:
            res["integer_vs_fake_quant_agreement"] = accuracy(pred, qp_pred[:n])
    res["params"] = int(sum(lp.weight.size + lp.bias.size for lp in b.params.layers)
                        + b.params.head.weight.size + b.params.head.bias.size)
    log(summary_table(res))
    return res
