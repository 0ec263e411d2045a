"""`efgcn train` and `efgcn eval`: the float/QAT model (efgcn.model)."""
from __future__ import annotations

import zipfile
from pathlib import Path

CHECKPOINTS = ("checkpoint.pt", "float_model.pt")     # what train writes and eval/resume read
_PARSER = {}          # the train parser, to write an invocation back as arguments (--nproc)


def _argv_of(args) -> list[str]:
    """`efgcn train` arguments that reproduce `args` (every option that differs from its
    default), without --nproc."""
    out = []
    for act in _PARSER["train"]._actions:
        if not act.option_strings or act.dest in ("help", "nproc"):
            continue
        v = getattr(args, act.dest, None)
        if v is None or v == act.default:
            continue
        if act.nargs == 0:
            out.append(act.option_strings[0])
        else:
            out += [act.option_strings[0], str(v)]
    return out


def _launch(args) -> int:
    """`efgcn train --nproc N`: the same training as N ranks on this machine: torchrun's
    launcher (`torchrun --standalone`: a rendezvous on a free localhost port), run here so a
    failed rank ends in its own one-line error rather than the launcher's traceback."""
    import logging
    import os
    import sys
    import uuid

    from torch.distributed.elastic.multiprocessing.api import SignalException
    from torch.distributed.elastic.multiprocessing.errors import ChildFailedError
    from torch.distributed.launcher.api import LaunchConfig, elastic_launch
    argv = ["-m", "efgcn", "train", *_argv_of(args)]
    print(f"efgcn: {args.nproc} ranks: torchrun --standalone --nproc-per-node {args.nproc} "
          + " ".join(argv), file=sys.stderr)
    os.environ.setdefault("OMP_NUM_THREADS", "1")        # torchrun's default for N > 1
    for name in list(logging.root.manager.loggerDict):   # the ranks report their own errors
        if name.startswith("torch.distributed.elastic"):
            logging.getLogger(name).setLevel(logging.CRITICAL)
    cfg = LaunchConfig(min_nodes=1, max_nodes=1, nproc_per_node=args.nproc,
                       run_id=str(uuid.uuid4()), rdzv_backend="c10d",
                       rdzv_endpoint="localhost:0", max_restarts=0)
    try:
        elastic_launch(cfg, sys.executable)(*argv)
    except ChildFailedError as exc:                       # the rank printed its error line
        code = exc.get_first_failure()[1].exitcode
        return code if code > 0 else 128 - code           # killed by a signal: 128 + signal
    except SignalException:
        print("efgcn: interrupted; resume with --resume", file=sys.stderr)
        return 130
    return 0


def check_checkpoints(run_dir) -> None:
    """Refuse a damaged or truncated checkpoint in `run_dir` with one line, before torch.load
    would fail with an unpickling traceback. torch.save writes zip archives: the central
    directory sits at the end (a truncated file loses it), and every member has a CRC."""
    if run_dir is None:
        return
    for name in CHECKPOINTS:
        path = Path(run_dir) / name
        if not path.is_file():
            continue
        try:
            with zipfile.ZipFile(path) as z:
                bad = z.testzip()
        except (zipfile.BadZipFile, OSError, EOFError) as exc:
            raise ValueError(f"{path}: not a readable torch checkpoint (truncated or damaged: "
                             f"{exc})") from None
        if bad is not None:
            raise ValueError(f"{path}: damaged torch checkpoint (member {bad} fails its CRC)")


def _model_train(args) -> int:
    import dataclasses

    from efgcn._optional import require
    from efgcn.model.options import TrainConfig
    require("torch", "train", "efgcn train")
    if args.nproc < 1:
        raise ValueError(f"--nproc must be an integer >= 1, got {args.nproc}")
    if args.resume:
        check_checkpoints(args.out)
    kw = {f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig)
          if hasattr(args, f.name) and getattr(args, f.name) is not None}
    if args.no_augment:
        kw["augment"] = False
    if args.no_golden:
        kw["golden"] = False
    if args.no_progress:
        kw["progress"] = False
    if args.no_cache:
        kw["cache"] = None
    if args.flip is not None:
        kw["flip"] = args.flip == "on"
    import os
    if args.nproc > 1 and int(os.environ.get("WORLD_SIZE", "1")) <= 1:     # not yet a rank
        TrainConfig(**kw)                 # option nonsense: one line here, not once per rank
        return _launch(args)
    from efgcn.model.train import train
    try:
        res = train(TrainConfig(**kw), resume=args.resume)
    except KeyboardInterrupt:         # checkpoints are atomic: the last one is whole
        import sys
        print("efgcn: interrupted; resume with --resume", file=sys.stderr)
        return 130
    if res:                           # rank 0 (the other ranks of a distributed run: {})
        print(f"metrics: {args.out}/metrics.json; bundle: {res['bundle']}")
    return 0


def _model_eval(args) -> int:
    import json

    from efgcn._optional import require
    require("torch", "train", "efgcn eval")
    check_checkpoints(args.run)
    from efgcn.model.train import evaluate
    res = evaluate(args.run, args.bundle, args.dataset, args.root, args.max_test,
                   not args.no_golden, args.golden_max, None if args.no_cache else args.cache,
                   not args.no_progress)
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    return 0


def register(sub) -> None:
    from efgcn.model.options import TrainConfig
    d = TrainConfig()
    p = sub.add_parser("train", help="train EFGCN (float, then QAT), export a bundle, evaluate")
    _PARSER["train"] = p
    p.add_argument("--dataset", default=d.dataset,
                   help="synth, ncars, ncaltech101, cifar10dvs, mnistdvs")
    p.add_argument("--root", default=d.root, help="dataset folder (local files only)")
    p.add_argument("--variant", default=d.variant, choices=["s", "b", "l"])
    p.add_argument("--bits", default=d.bits,
                   help="8, 7, 6, 6+8 (6-bit features, 8-bit head) or 5 widths like 8,8,8,6,6")
    p.add_argument("--pol", default=d.pol, choices=["pm1", "01"], help="polarity coding")
    p.add_argument("--zero-point", dest="zero_point", default=d.zero_point,
                   choices=["relu", "messages"])
    p.add_argument("--epochs", type=int, default=None,
                   help="float epochs (default: synth 24, recorded datasets 100 as the paper)")
    p.add_argument("--qat-epochs", dest="qat_epochs", type=int, default=None,
                   help="QAT epochs (default: synth 6, recorded datasets 50)")
    p.add_argument("--batch-size", dest="batch_size", type=int, default=d.batch_size)
    p.add_argument("--lr", type=float, default=None, help="Adam learning rate (synth 3e-3, "
                                                         "recorded datasets 1e-3)")
    p.add_argument("--gamma", type=float, default=None,
                   help="ExponentialLR factor per epoch (synth 0.92, recorded datasets 0.97)")
    p.add_argument("--qat-lr", dest="qat_lr", type=float, default=None)
    p.add_argument("--qat-gamma", dest="qat_gamma", type=float, default=None)
    p.add_argument("--weight-decay", dest="weight_decay", type=float, default=d.weight_decay)
    p.add_argument("--dropout", type=float, default=d.dropout)
    p.add_argument("--flip", choices=["on", "off"], default=None,
                   help="flip augmentation (default: the dataset's, off for MNIST-DVS)")
    p.add_argument("--rotate-deg", dest="rotate_deg", type=float, default=d.rotate_deg)
    p.add_argument("--no-augment", action="store_true")
    p.add_argument("--aug-refresh", dest="aug_refresh", type=float, default=None,
                   help="fraction of the training set re-augmented per epoch (synth 0.25, "
                        "recorded datasets 1)")
    p.add_argument("--workers", type=int, default=d.workers,
                   help="processes building the graph cache and, in the background, the "
                        "augmented graphs")
    p.add_argument("--max-train", dest="max_train", type=int, default=None)
    p.add_argument("--max-test", dest="max_test", type=int, default=None)
    p.add_argument("--golden-max", dest="golden_max", type=int, default=None,
                   help="test samples for the integer (golden) evaluation (default: all)")
    p.add_argument("--no-golden", action="store_true")
    p.add_argument("--calib-batches", dest="calib_batches", type=int, default=d.calib_batches,
                   help="batches observed to calibrate activation ranges before QAT")
    p.add_argument("--observe-qat-epochs", dest="observe_qat_epochs", type=int,
                   default=d.observe_qat_epochs,
                   help="QAT epochs that keep updating the ranges (-1: the first half)")
    p.add_argument("--window-start", dest="window_start", choices=["first", "zero"],
                   default=d.window_start,
                   help="window origin: the first event's timestamp (default) or t = 0")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--device", default=d.device, help="auto (CUDA when present), cpu, cuda")
    p.add_argument("--threads", type=int, default=d.threads, help="torch CPU threads")
    p.add_argument("--nproc", type=int, default=1,
                   help="data-parallel ranks on this machine (runs torchrun; one per GPU, "
                        "gloo on the CPU); several nodes: torchrun -m efgcn train, README")
    p.add_argument("--out", default=d.out, help="run folder (checkpoint, metrics, bundle)")
    p.add_argument("--cache", default=d.cache, help="graph cache folder")
    p.add_argument("--no-cache", action="store_true")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=_model_train)

    p = sub.add_parser("eval", help="accuracy of a run (float, fake-quant, integer) or a bundle")
    p.add_argument("run", nargs="?", help="run folder of efgcn train")
    p.add_argument("--bundle", help="a bundle folder (integer evaluation)")
    p.add_argument("--dataset")
    p.add_argument("--root")
    p.add_argument("--max-test", dest="max_test", type=int)
    p.add_argument("--golden-max", dest="golden_max", type=int)
    p.add_argument("--no-golden", action="store_true")
    p.add_argument("--cache", default=d.cache)
    p.add_argument("--no-cache", action="store_true")
    p.add_argument("--json", help="also write the results here")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=_model_eval)
