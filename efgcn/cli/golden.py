"""`efgcn golden`: the bit-exact golden model on an event file."""
from __future__ import annotations

def _golden_run(args) -> int:
    from efgcn import events as E
    from efgcn.config import get_config
    from efgcn.golden import pipeline, quant
    cfg = get_config(args.config)
    ev, _ = E.read_events(args.file, (cfg.sensor_w, cfg.sensor_h))
    qp = quant.random_params(cfg, args.seed, classes=args.classes)
    r = pipeline.run(cfg, qp, events=ev, reference_graph=args.reference)
    refused = r.norm.refused_counts()
    period_us = float(cfg.tick_us * cfg.ticks_per_output)
    print(f"config {cfg.name}: {len(r.events)} events accepted, refused {refused}")
    print(f"edges per event {r.slots.connected.sum() / max(len(r.events), 1) + 1:.2f} "
          f"(self loop included); pool1 channels {len(r.pool1)}, pool2 channels "
          f"{len(r.pool2)}, output grids {len(r.grids)}")
    from efgcn.flops import flops_per_event
    print(f"FLOPs per event (supplementary formula, this graph): "
          f"{flops_per_event(cfg, r)['total']:,.0f}")
    print("segment  period  end [us]  prediction  logits")
    for p in r.predictions:
        print(f"{p.seg:7d} {p.period:7d} {int((p.period + 1) * period_us):9d} {p.label:11d}  "
              f"{p.logits.tolist()}")
    print("(parameters: random_params seed %d; a trained bundle replaces them)" % args.seed)
    return 0


def register(sub) -> None:
    g = sub.add_parser("golden", help="the bit-exact golden model").add_subparsers(
        dest="sub", required=True)
    p = g.add_parser("run", help="run the whole accelerator's golden model on an event file")
    p.add_argument("file")
    p.add_argument("--config", default="b-128-100ms")
    p.add_argument("--seed", type=int, default=0, help="random integer parameters seed")
    p.add_argument("--classes", type=int, default=10)
    p.add_argument("--reference", action="store_true",
                   help="use the per-event sequential graph reference (slow)")
    p.set_defaults(func=_golden_run)
