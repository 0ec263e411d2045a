"""Data-parallel training (efgcn.model.distributed): two gloo ranks on the CPU train the
model one process trains with the same global batch; a distributed run resumes exactly; on
CUDA (when present) training, QAT and evaluation give the CPU's results.

Tolerance (why not bit for bit): the ranks add two half-batch sums (the pooled layers'
BatchNorm sums, the gradient all-reduce) where one process adds one, so float32 results
differ in their last bits from the first step. Adam normalises each gradient by its own
size, so rounding noise on gradients that are zero in exact arithmetic (the conv biases
ahead of BatchNorm, which cancels them in training) becomes steps of the learning rate's
size: those biases drift apart by a few lr while the float model's training function does
not. The BatchNorm running means follow them with a lag, so the folded QAT model (and the
ranges calibrated on it) differ slightly more. The test compares what a user sees: the
float epochs' losses to FLOAT_RTOL and their training accuracies exactly, the QAT epochs'
losses to QAT_RTOL, and the integer (golden) accuracy of the exported bundle, identical.
That last one holds for this run, not for every run: with 2 float + 1 QAT epochs instead,
1 of the 16 integer test predictions differed, as the drift above can make it (a 4-epoch
tiny model sits close to its decision boundaries).
"""
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import pytest
import torch

from efgcn.model import synth as S
from efgcn.model.options import TrainConfig
from efgcn.model.train import load_checkpoint, train

FLOAT_RTOL = 1e-5       # measured: 2e-7 over 3 float epochs (15 Dec 2026 machine, CPU)
QAT_RTOL = 2e-3         # measured: 3e-4
GPU_FLOAT_RTOL = 1e-4   # CUDA against the CPU: chosen, not yet measured (no GPU so far)
TINY = S.SynthSpec(classes=("disc", "bar"), size=(10.0, 14.0), noise_hz=0.05)
# 25 samples in batches of 8: the last batch has one, so rank 1's share of it is empty
ARGS = dict(variant="s", epochs=3, qat_epochs=2, batch_size=8, lr=3e-3, calib_batches=2,
            max_train=25, seed=1, progress=False)


def _cli_args(tc: TrainConfig) -> list[str]:
    return ["--root", tc.root, "--variant", tc.variant, "--epochs", str(tc.epochs),
            "--qat-epochs", str(tc.qat_epochs), "--batch-size", str(tc.batch_size),
            "--lr", str(tc.lr), "--calib-batches", str(tc.calib_batches),
            "--seed", str(tc.seed), "--max-train", str(tc.max_train), "--cache", tc.cache,
            "--out", tc.out, "--no-progress"]


def _ranks(tc: TrainConfig, *extra, nproc=2, **kw):
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    return subprocess.Popen([sys.executable, "-m", "efgcn", "train", *_cli_args(tc),
                             "--nproc", str(nproc), *extra], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, **kw)


@pytest.fixture(scope="module")
def single(tmp_path_factory):
    base = tmp_path_factory.mktemp("dist")
    root = S.write_dataset(base / "synth", TINY, n_train=32, n_test=16, seed=5)
    tc = TrainConfig(root=str(root), out=str(base / "single"), cache=str(base / "cache"),
                     **ARGS)
    torch.set_num_threads(1)
    return base, tc, train(tc, log=lambda *a: None)


def _same_run(a: dict, b: dict, float_rtol: float = 0.0) -> None:
    float_rtol = float_rtol or FLOAT_RTOL
    ea, eb = a["epochs"], b["epochs"]
    assert [(r["phase"], r["epoch"]) for r in ea] == [(r["phase"], r["epoch"]) for r in eb]
    for ra, rb in zip(ea, eb):
        if ra["phase"] == "float":
            assert ra["loss"] == pytest.approx(rb["loss"], rel=float_rtol), ra
            assert ra["train_acc"] == rb["train_acc"], ra
        else:
            assert ra["loss"] == pytest.approx(rb["loss"], rel=QAT_RTOL), ra
    assert a["integer_samples"] == b["integer_samples"]
    assert a["integer_acc"] == b["integer_acc"]


def test_two_gloo_ranks_train_the_single_process_model(single):
    base, tc, res = single
    t0 = time.time()
    p = _ranks(dataclasses.replace(tc, out=str(base / "dist")))
    out, _ = p.communicate(timeout=600)
    assert p.returncode == 0, out
    m = json.loads((base / "dist" / "metrics.json").read_text())
    assert m["world_size"] == 2 and m["device"] == "cpu"
    _same_run(m, res)
    # rank 0 alone reports and writes: one summary, one final line, no leftovers
    assert out.count("metrics: ") == 1 and out.count("integer (golden") == 1, out
    assert sorted(f.name for f in (base / "dist").iterdir()) == \
        ["bundle", "checkpoint.pt", "float_model.pt", "metrics.json"]
    print(f"2 gloo ranks: {time.time() - t0:.1f} s wall, training {m['train_seconds']:.1f} s")


@pytest.mark.slow
def test_distributed_run_resumes_exactly(single):
    """Interrupted (SIGINT to torchrun during the float phase) and resumed with --resume:
    the same bundle as the uninterrupted distributed run, byte for byte."""
    base, tc, _ = single
    ref = base / "dist"
    if not (ref / "metrics.json").exists():
        p = _ranks(dataclasses.replace(tc, out=str(ref)))
        assert p.wait(timeout=600) == 0
    tc2 = dataclasses.replace(tc, out=str(base / "dist-resumed"))
    p = _ranks(tc2, start_new_session=True)
    for line in p.stdout:
        if line.startswith("float epoch 2/"):
            os.killpg(p.pid, signal.SIGINT)
            break
    p.communicate(timeout=120)
    st = load_checkpoint(base / "dist-resumed" / "checkpoint.pt")
    assert st["phase"] == "float"                      # interrupted before the end
    p = _ranks(tc2, "--resume")
    out, _ = p.communicate(timeout=600)
    assert p.returncode == 0 and "resuming" in out, out
    for name in ("params.npz", "manifest.json"):
        assert (ref / "bundle" / name).read_bytes() == \
            (base / "dist-resumed" / "bundle" / name).read_bytes(), name


@pytest.mark.skipif(not torch.cuda.is_available(),
                    reason="no CUDA device on this machine: GPU training is not checked here")
def test_cuda_gives_the_cpu_results(single):
    """Float training, QAT and evaluation on CUDA: the losses to float tolerance (CUDA's
    kernels sum in another order, its index_add backward with atomics), the integer
    accuracy of the exported bundle identical. Dropout is off in both runs: CUDA's random
    generator is not the CPU's, so the masks would differ as two seeds do.
    Not yet run: no GPU was available when it was written (README, Training at scale)."""
    base, tc, _ = single
    cpu = train(dataclasses.replace(tc, dropout=0.0, out=str(base / "cpu-nodrop")),
                log=lambda *a: None)
    t0 = time.time()
    m = train(dataclasses.replace(tc, dropout=0.0, device="cuda", out=str(base / "cuda")),
              log=lambda *a: None)
    assert m["device"].startswith("cuda")
    _same_run(m, cpu, float_rtol=GPU_FLOAT_RTOL)
    seconds = [r["seconds"] for r in m["epochs"]]
    print(f"CUDA ({torch.cuda.get_device_name()}): {sum(seconds) / len(seconds):.2f} s per "
          f"epoch of {tc.max_train} samples (CPU {cpu['train_seconds']:.1f} s, CUDA "
          f"{m['train_seconds']:.1f} s of training; run {time.time() - t0:.0f} s)")
