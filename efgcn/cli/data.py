"""`efgcn data`: the synthetic dataset generator and dataset info."""
from __future__ import annotations


def _model_data_synth(args) -> int:
    from efgcn.cli._progress import iter_bar
    from efgcn.model import synth as S
    if args.train < 1 or args.test < 0:
        raise ValueError(f"data synth: --train must be >= 1 and --test >= 0, got {args.train} "
                         f"and {args.test}")
    spec = S.SynthSpec()
    root = S.write_dataset(args.output, spec, args.train, args.test, args.seed,
                           progress=iter_bar(not args.no_progress))
    print(f"wrote {args.train} train + {args.test} test samples ({len(spec.classes)} classes: "
          f"{', '.join(spec.classes)}) to {root}")
    return 0


def _model_data_sample(args) -> int:
    import numpy as np

    from efgcn import events as E
    from efgcn.config import get_config
    from efgcn.model import synth as S
    from efgcn.model.graphs import sample_stream
    spec = S.SynthSpec()
    names = args.classes.split(",")
    bad = [c for c in names if c not in spec.classes]
    if bad:
        raise ValueError(f"data sample: unknown class {', '.join(bad)}; the synthetic shapes are "
                         f"{', '.join(spec.classes)}")
    rng = np.random.default_rng(args.seed)
    samples = [S.make_sample(spec, spec.classes.index(c), rng) for c in names]
    cfg = get_config("b-128-100ms").replace(sensor_w=spec.sensor_w, sensor_h=spec.sensor_h,
                                            time_window_us=spec.window_us)
    E.write_events(args.output, sample_stream(cfg, samples), spec.sensor_w, spec.sensor_h)
    print(f"wrote {len(names)} synthetic-shapes sample(s) ({', '.join(names)}; "
          f"{sum(len(s) for s in samples)} events, one {spec.window_us // 1000} ms window each, "
          f"sample mode: events, ADVANCE, RESET) to {args.output}")
    return 0


def _model_data_info(args) -> int:
    import numpy as np

    from efgcn.model import data as D
    spec = D.dataset_spec(args.dataset, args.root)
    print(f"dataset {spec.name}: sensor {spec.sensor_w} x {spec.sensor_h}, beta {spec.beta}, "
          f"TIME_WINDOW {spec.window_us} us, flip augmentation {'on' if spec.flip else 'off'}")
    for split in ("train", "test"):
        files, labels, classes = D.list_samples(spec, args.root, split)
        counts = np.bincount(labels, minlength=len(classes))
        print(f"{split}: {len(files)} files, {len(classes)} classes, per class "
              f"{counts.min()}..{counts.max()}")
    if args.events:
        s = D.load_split(spec, args.root, "test", args.events)
        n = [len(e) for e in s.samples]
        print(f"events per window (first {len(n)} test samples): mean {np.mean(n):.0f}, "
              f"min {min(n)}, max {max(n)}; outside the sensor: {s.dropped}")
    return 0


def register(sub) -> None:
    g = sub.add_parser("data", help="datasets: synthetic generator, info").add_subparsers(
        dest="sub", required=True)
    p = g.add_parser("synth", help="write the synthetic DVS shapes dataset (.evt files)")
    p.add_argument("output", metavar="OUTDIR")
    p.add_argument("--train", type=int, default=2000)
    p.add_argument("--test", type=int, default=500)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=_model_data_synth)
    p = g.add_parser("sample", help="write synthetic-shapes samples of chosen classes as one "
                                    "event stream (sample mode), e.g. for the main job")
    p.add_argument("classes", metavar="CLASS[,CLASS...]",
                   help="disc, ring, square, triangle, cross, bar, ell, chevron")
    p.add_argument("output", metavar="OUT")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_model_data_sample)
    p = g.add_parser("info", help="files, classes and split of a local dataset")
    p.add_argument("--dataset", required=True)
    p.add_argument("--root", required=True)
    p.add_argument("--events", type=int, default=0, help="also read N test samples' windows")
    p.set_defaults(func=_model_data_info)
