"""`efgcn golden run`: the whole accelerator's bit-exact golden model on an event file, with a
trained bundle (or random parameters), one prediction per output period, the per-segment
verdict against `--expect`, and the hardware latency from the cycle model."""
from __future__ import annotations

import json
import sys


def _load_model(args):
    """(cfg, params, class names, model description, warnings)."""
    from efgcn.config import get_config
    from efgcn.golden import quant
    if args.model:
        from efgcn.bundle import hw_config, load_bundle
        from efgcn.models import resolve
        path = resolve(args.model)
        b = load_bundle(path)
        cfg, warns = hw_config(b, get_config(args.config) if args.config else None)
        return cfg, b.params, list(b.class_names), f"bundle {path}", warns
    cfg = get_config(args.config or "b-128-100ms")
    if args.classes < 1:
        raise ValueError(f"--classes {args.classes}: needs at least 1 class")
    params = quant.random_params(cfg, args.seed, classes=args.classes)
    return (cfg, params, [str(i) for i in range(args.classes)],
            f"random parameters (seed {args.seed})",
            [f"no --model: random integer parameters (seed {args.seed}); the predictions mean "
             "nothing (try --model synth-b)"])


def _segment_verdicts(preds, end_period: dict, expect: list[str] | None,
                      names: list[str]) -> list[dict]:
    """Per segment, the prediction of the period in which its time ends (`_end_periods`); in
    sample mode (events, ADVANCE(TW), RESET) that is the period covering the whole window."""
    by_seg: dict = {}
    for p in preds:
        by_seg.setdefault(p.seg, []).append(p)
    out = []
    for i, seg in enumerate(sorted(by_seg)):
        ps = by_seg[seg]
        upto = [p for p in ps if p.period <= end_period.get(seg, ps[-1].period)]
        p = (upto or ps)[-1]
        row = {"segment": seg, "period": p.period, "predicted": names[p.label]}
        if expect is not None:
            row["expected"] = expect[i] if i < len(expect) else None
            row["correct"] = row["expected"] == row["predicted"]
        out.append(row)
    return out


def _end_periods(cfg, ev) -> dict:
    """Segment (RESETs before it) -> output period of its last timed record, a record exactly on
    a period boundary counting to the period before (an ADVANCE to the window's end closes the
    window, it does not start the next one). Time as the core extends it: the segment's first
    32-bit timestamp plus the steps (contracts §3)."""
    import numpy as np

    from efgcn import events as E
    kind = ev["kind"]
    seg = np.cumsum(kind == E.KIND_RESET) - (kind == E.KIND_RESET)
    timed = kind != E.KIND_RESET
    out: dict = {}
    for s in np.unique(seg[timed]):
        t = ev["t"][timed & (seg == s)].astype(object)
        now = t[-1] - t[0] + t[0] % (1 << 32)
        tick = max(now - 1, 0) * cfg.beta // cfg.time_window_us
        out[int(s)] = int(tick // cfg.ticks_per_output)
    return out


def _golden_run(args) -> int:
    from efgcn import cycle_model, events as E
    from efgcn.golden import pipeline
    cfg, params, names, model_desc, warns = _load_model(args)
    for w in warns:
        print(f"efgcn: warning: {w}", file=sys.stderr)
    expect = args.expect.split(",") if args.expect else None
    if expect is not None:
        unknown = [c for c in expect if c not in names]
        if unknown:
            raise ValueError(f"--expect: {', '.join(unknown)} not among the model's classes "
                             f"({', '.join(names)})")
    ev, _ = E.read_events(args.file, (cfg.sensor_w, cfg.sensor_h))
    r = pipeline.run(cfg, params, events=ev, reference_graph=args.reference)
    period_us = float(cfg.tick_us * cfg.ticks_per_output)
    try:
        timing = cycle_model.grid_timing(cfg, r.pool1, r.pool2)
        timing_note = None
    except ValueError as exc:
        timing, timing_note = [], str(exc)
    lat = {(t.seg, t.period): t.latency_cycles for t in timing}
    verdicts = _segment_verdicts(r.predictions, _end_periods(cfg, ev), expect, names)
    summary = {
        "file": args.file, "config": cfg.name, "model": model_desc,
        "events_accepted": int(len(r.events)),
        "refused": {k: int(v) for k, v in r.norm.refused_counts().items()},
        "segments": len(verdicts), "output_grids": len(r.grids),
        "predictions": [{"segment": p.seg, "period": p.period,
                         "end_us": int((p.period + 1) * period_us),
                         "class": names[p.label], "logits": [int(v) for v in p.logits],
                         "latency_cycles": lat.get((p.seg, p.period))}
                        for p in r.predictions],
        "verdicts": verdicts,
        "latency_model": timing_note or ("cycle model (efgcn.cycle_model), "
                                         f"{cfg.clock_hz / 1e6:g} MHz"),
    }
    if args.json:
        json.dump(summary, sys.stdout, indent=2)
        print()
    else:
        _print_text(cfg, summary, r, timing)
    if expect is not None and len(expect) != len(verdicts):
        raise ValueError(f"--expect names {len(expect)} classes, the stream has "
                         f"{len(verdicts)} segments with a prediction")
    if expect is not None and not all(v["correct"] for v in verdicts):
        return 1
    return 0


def _print_text(cfg, s: dict, r, timing) -> None:
    print(f"{s['file']}: {s['events_accepted']} events accepted"
          + (f", refused {s['refused']}" if any(s["refused"].values()) else "")
          + f"; config {cfg.name}; {s['model']}")
    if not s["predictions"]:
        tw4 = float(cfg.tick_us * cfg.ticks_per_output)
        why = ("the stream has no timed record" if not len(r.norm.events) and not s["output_grids"]
               else f"no output period of {tw4:g} us (TW/4) was closed: the stream must reach "
                    "the end of a period (a later event or an ADVANCE record)")
        print(f"0 predictions: {why}")
        return
    print(f"{'segment':>7} {'period':>6} {'end [ms]':>9} {'class':>10}  {'latency [ms]':>12}")
    for p in s["predictions"]:
        lc = p["latency_cycles"]
        lat = "-" if lc is None else f"{lc / cfg.clock_hz * 1e3:.3f}"
        print(f"{p['segment']:7d} {p['period']:6d} {p['end_us'] / 1e3:9.1f} {p['class']:>10}  "
              f"{lat:>12}")
    for v in s["verdicts"]:
        line = f"segment {v['segment']}: predicted {v['predicted']}"
        if "expected" in v:
            line += f", expected {v['expected']}: {'correct' if v['correct'] else 'WRONG'}"
        print(line)
    if timing:
        worst = max(t.latency_cycles for t in timing)
        sched = "-skip schedule" if cfg.skip_empty else "paper schedule"
        print(f"hardware latency ({sched}; {s['latency_model']}): a period's last channel "
              f"closing -> its grid's last output beat, worst {worst:,} cycles = "
              f"{worst / cfg.clock_hz * 1e3:.3f} ms")
    else:
        print(f"hardware latency: {s['latency_model']}")


def register(sub) -> None:
    g = sub.add_parser("golden", help="the bit-exact golden model").add_subparsers(
        dest="sub", required=True)
    p = g.add_parser("run", help="run the whole accelerator's golden model on an event file: "
                                 "predictions per output period, latency from the cycle model")
    p.add_argument("file", help="event file (any format efgcn reads)")
    p.add_argument("--model", help="bundle folder or shipped model name (synth-b); default: "
                                   "random parameters")
    p.add_argument("--config", help="preset (default: the bundle's own, else b-128-100ms)")
    p.add_argument("--expect", metavar="CLASS[,CLASS...]",
                   help="expected class of each segment (sample mode); exit 1 if any differs")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--seed", type=int, default=0, help="random integer parameters seed")
    p.add_argument("--classes", type=int, default=10, help="classes of the random parameters")
    p.add_argument("--reference", action="store_true",
                   help="use the per-event sequential graph reference (slow)")
    p.set_defaults(func=_golden_run)
