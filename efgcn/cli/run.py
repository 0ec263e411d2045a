"""`efgcn run`: stream an event file through a backend (golden, sim, pynq)."""
from __future__ import annotations

def _run(args) -> int:
    from efgcn import events as E
    from efgcn import runtime
    from efgcn.config import get_config
    from efgcn.golden import quant
    if args.model:
        from efgcn.bundle import hw_config, load_bundle
        b = load_bundle(args.model)
        cfg, warns = hw_config(b, get_config(args.config) if args.config else None)
        params, names = b.params, b.class_names
    else:
        cfg, warns = get_config(args.config or "b-128-100ms"), []
        params = quant.random_params(cfg, args.seed, classes=args.classes)
        names = [str(i) for i in range(args.classes)]
        warns.append(f"no --model: random integer parameters (seed {args.seed})")
    for w in warns:
        print(f"warning: {w}")
    ev, _ = E.read_events(args.file, (cfg.sensor_w, cfg.sensor_h))
    kw = {"bitfile": args.bitfile} if args.backend == "pynq" else {}
    rt = runtime.Runtime(cfg, params, runtime.make_backend(args.backend, cfg, params, **kw))
    preds = rt.run(events=ev)
    print(f"backend {args.backend}, config {cfg.name}: {len(preds)} predictions")
    print("segment  period  end [us]  class  logits")
    for p in preds:
        print(f"{p.segment:7d} {p.period:7d} {p.end_us:9d}  {names[p.label]:>5}  {p.logits}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("run", help="stream an event file through a backend (golden, sim, pynq); "
                                   "print predictions with timestamps")
    p.add_argument("file", help="event file (.evt or text)")
    p.add_argument("--backend", choices=["golden", "sim", "pynq"], default="golden")
    p.add_argument("--model", help="quantised model bundle (default: random parameters)")
    p.add_argument("--config", help="preset (default: the bundle's own, else b-128-100ms)")
    p.add_argument("--bitfile", help="pynq backend: the overlay .bit (with its .hwh beside it)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--classes", type=int, default=10)
    p.set_defaults(func=_run)
