"""Training, evaluation, resume, bundles and `efgcn show` on a tiny synthetic run, and the
FLOPs-per-event figure on the model's graphs against the golden run's."""
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from efgcn import events as E
from efgcn.cli import main
from efgcn.flops import flops_per_event, param_count
from efgcn.golden import pipeline
from efgcn.golden import quant as gquant
from efgcn.model import data as D
from efgcn.model import export as X
from efgcn.model import graphs as G
from efgcn.model import synth as S
from efgcn.model.options import TrainConfig
from efgcn.model.train import CheckpointError, load_checkpoint, train

torch.set_num_threads(1)
TINY = S.SynthSpec(classes=("disc", "cross", "bar"), size=(10.0, 14.0), noise_hz=0.05)


class Interrupt(Exception):
    pass


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    base = tmp_path_factory.mktemp("tiny")
    root = S.write_dataset(base / "synth", TINY, n_train=36, n_test=24, seed=5)
    # the synthetic schedule's own augmentation (a quarter of the set re-augmented per epoch)
    tc = TrainConfig(root=str(root), variant="s", epochs=2, qat_epochs=2, batch_size=12,
                     lr=3e-3, calib_batches=2, out=str(base / "run"),
                     cache=str(base / "cache"), progress=False, seed=1)
    res = train(tc, log=lambda *a: None)
    return base, tc, res


def test_tiny_run_metrics_side_by_side_and_bundle(tiny):
    base, tc, res = tiny
    run = base / "run"
    m = json.loads((run / "metrics.json").read_text())
    for k in ("float_acc", "fake_quant_acc", "integer_acc", "integer_vs_fake_quant_agreement",
              "flops_per_event", "train_seconds", "params", "epochs"):
        assert k in m, k
    assert [(r["phase"], r["epoch"]) for r in m["epochs"]] == \
        [("float", 1), ("float", 2), ("qat", 1), ("qat", 2)]
    cfg = D.dataset_config(D.DATASETS["synth"], "s")
    assert m["integer_samples"] == 24 and m["params"] == param_count(cfg, 3)["total"]
    # the golden model runs the exported bundle and agrees with fake quantisation
    assert m["integer_vs_fake_quant_agreement"] >= 0.99
    if m["integer_vs_fake_quant_agreement"] == 1.0:
        assert m["integer_acc"] == m["fake_quant_acc"]
    b = X.load_bundle(run / "bundle")
    assert b.manifest["version"] == X.VERSION and b.class_names == list(TINY.classes)
    assert (run / "checkpoint.pt").exists() and (run / "float_model.pt").exists()


def _stop_at(prefix):
    """A log that interrupts the run when it reports the epoch `prefix` (that epoch's
    checkpoint is not written yet: the resumed run must redo it)."""
    def log(msg):
        if str(msg).startswith(prefix):
            raise Interrupt
    return log


def test_resume_is_exact_byte_for_byte(tiny):
    base, tc, res = tiny
    assert tc.resolved().aug_refresh == 0.25          # partial refresh: the pool carries state
    tc2 = dataclasses.replace(tc, out=str(base / "run2"), golden=False)
    ck = base / "run2" / "checkpoint.pt"
    with pytest.raises(Interrupt):                    # in the float phase
        train(tc2, log=_stop_at("float epoch 2/"))
    assert (load_checkpoint(ck)["phase"], load_checkpoint(ck)["epoch"]) == ("float", 0)
    with pytest.raises(Interrupt):                    # in QAT, after calibration
        train(tc2, resume=True, log=_stop_at("qat epoch 2/"))
    st = load_checkpoint(ck)
    assert (st["phase"], st["epoch"]) == ("qat", 0) and bool(st["model"]["observed"])
    res2 = train(tc2, resume=True, log=lambda *a: None)
    files = sorted(f.name for f in (base / "run" / "bundle").iterdir())
    assert files == sorted(f.name for f in (base / "run2" / "bundle").iterdir())
    for name in files:
        assert (base / "run2" / "bundle" / name).read_bytes() == \
            (base / "run" / "bundle" / name).read_bytes(), name
    assert [r["loss"] for r in res2["epochs"]] == [r["loss"] for r in res["epochs"]]
    a, b = load_checkpoint(base / "run" / "checkpoint.pt"), load_checkpoint(ck)
    for k, v in a["model"].items():
        assert torch.equal(v, b["model"][k]), k


class _Evil:
    """Unpickling this runs os.mkdir(marker)."""
    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return os.mkdir, (self.marker,)


def test_untrusted_or_damaged_checkpoints_are_refused_in_one_line(tiny, tmp_path, capsys):
    base, tc, _ = tiny
    good = (base / "run" / "checkpoint.pt").read_bytes()
    run = tmp_path / "other"
    run.mkdir()
    ck = run / "checkpoint.pt"
    marker = tmp_path / "marker"
    st = torch.load(base / "run" / "checkpoint.pt", weights_only=True)
    st["metrics"]["note"] = _Evil(marker)
    torch.save(st, ck)
    commands = (["train", "--resume", "--out", str(run), "--no-progress", "--no-golden"],
                ["eval", str(run), "--no-progress", "--no-golden", "--cache", tc.cache])
    for argv in commands:
        assert main(argv) != 0
        err = capsys.readouterr().err
        assert not marker.exists(), argv
        assert err.count("\n") == 1 and str(ck) in err and "refused" in err, err
    with pytest.raises(CheckpointError, match="refused"):
        load_checkpoint(ck)
    assert not marker.exists()
    for damaged in (good[:len(good) // 2], b"not a checkpoint at all"):
        ck.write_bytes(damaged)
        for argv in commands:
            assert main(argv) != 0
            err = capsys.readouterr().err
            assert err.count("\n") == 1 and err.startswith("efgcn: error: ") and str(ck) in err
        with pytest.raises(CheckpointError, match="truncated or corrupted"):
            train(dataclasses.replace(tc, out=str(run)), resume=True)
    # plain data that is not a checkpoint
    torch.save({"model": {}}, ck)
    with pytest.raises(CheckpointError, match="field 'opt' is missing"):
        load_checkpoint(ck)


@pytest.mark.parametrize("argv", [["--epochs", "-1"], ["--batch-size", "0"], ["--bits", "9"],
                                  ["--max-train", "0"], ["--aug-refresh", "0"]])
def test_train_option_nonsense_is_one_line(argv, tmp_path, capsys):
    assert main(["train", *argv, "--out", str(tmp_path / "run")]) != 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"efgcn: error: {argv[0]}"), err
    assert not (tmp_path / "run").exists()


def test_sigint_during_train_is_one_line_and_keeps_the_checkpoint(tiny, tmp_path):
    base, tc, _ = tiny
    out = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-m", "efgcn", "train", "--root", tc.root,
                          "--variant", "s", "--epochs", "100", "--qat-epochs", "0",
                          "--batch-size", "12", "--max-train", "12", "--max-test", "6",
                          "--no-golden", "--no-progress", "--cache", tc.cache,
                          "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         # a terminal's Ctrl-C even where this process inherited SIGINT ignored
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        t0 = time.time()
        while not (out / "checkpoint.pt").exists():
            assert p.poll() is None and time.time() - t0 < 120, p.stderr.read()
            time.sleep(0.05)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        p.kill()
    assert p.returncode == 130
    assert err.splitlines() == ["efgcn: interrupted; resume with --resume"]
    st = load_checkpoint(out / "checkpoint.pt")          # whole: written atomically
    assert st["phase"] == "float" and st["epoch"] < 99
    assert not list(out.glob("*.tmp"))


def test_eval_command_reproduces_the_run_and_reports_flops(tiny, capsys):
    base, tc, res = tiny
    out = base / "eval.json"
    assert main(["eval", str(base / "run"), "--cache", str(base / "cache"), "--no-progress",
                 "--json", str(out)]) == 0
    ev = json.loads(out.read_text())
    for k in ("float_acc", "fake_quant_acc", "integer_acc", "integer_vs_fake_quant_agreement"):
        assert ev[k] == res[k], k
    fl = ev["flops_per_event"]
    assert fl == res["flops_per_event"] and fl["total"] > 0 and fl["samples"] == 24
    assert "FLOPs per event" in capsys.readouterr().out
    # a bundle alone (integer only)
    assert main(["eval", "--bundle", str(base / "run" / "bundle"), "--dataset", "synth",
                 "--root", tc.root, "--no-progress", "--cache", str(base / "cache"),
                 "--json", str(out)]) == 0
    assert json.loads(out.read_text())["integer_acc"] == res["integer_acc"]


def test_graph_flops_equal_the_golden_run_formula():
    cfg = D.dataset_config(D.DATASETS["synth"], "b")
    samples, _ = S.make_dataset(S.SynthSpec(), 3, seed=11)
    qp = gquant.random_params(cfg, 0, classes=4)
    gs = G.build_graphs(cfg, samples, keep_events=False)
    per = []
    for i, s in enumerate(samples):
        run = pipeline.run(cfg, qp, events=G.sample_stream(cfg, [s]))
        want = flops_per_event(cfg, run)
        got = G.graph_flops(cfg, gs.batch([i]))
        for k in ("conv1", "conv2", "conv3", "conv4", "conv5", "total", "K1", "K2", "K4"):
            assert got[k] == pytest.approx(want[k], rel=1e-12), k
        per.append((want["total"], len(run.events)))
    both = G.graph_flops(cfg, gs)
    assert both["sample_mean"] == pytest.approx(np.mean([f for f, _ in per]))
    assert both["total"] == pytest.approx(sum(f * n for f, n in per) / sum(n for _, n in per))


def test_show_writes_a_png(tmp_path, capsys):
    ev = S.make_sample(S.SynthSpec(), 2, np.random.default_rng(0))
    f = tmp_path / "one.evt"
    E.write_evt(f, ev, 128, 128)
    png = tmp_path / "one.png"
    assert main(["show", str(f), "-o", str(png)]) == 0
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    w, h = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert w > 1000 and h > 400
    out = capsys.readouterr().out
    win, _ = D.window(ev, 128, 128, 100_000)                   # show rebases to the first event
    gs = G.build_graphs(D.dataset_config(D.DATASETS["synth"]), [win])
    assert f"events {len(ev)}" in out and f"pool1_vertices {gs.count('v1')}" in out
    # an N-Cars file, and a bad one (a clear error naming the file)
    dat = tmp_path / "obj_000001_td.dat"
    D.write_prophesee_dat(dat, E.make_events([3, 50, 51], [4, 60, 60], [0, 10, 20_000], [1, 0, 1]))
    assert main(["show", str(dat), "-o", str(tmp_path / "car.png")]) == 0
    assert (tmp_path / "car.png").read_bytes()[:4] == b"\x89PNG"
    dat.write_bytes(dat.read_bytes()[:-3])
    assert main(["show", str(dat)]) == 1          # efgcn.cli.EXIT_ERROR: bad input
    assert str(dat) in capsys.readouterr().err
