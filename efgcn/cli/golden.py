"""`efgcn golden run`: the whole accelerator's bit-exact golden model on an event file, with a
trained bundle (or random parameters), one prediction per output period, the per-segment
verdict against `--expect`, and the hardware latency from the cycle model. Streams: memory
stays bounded whatever the file's length or silences (efgcn.golden.pipeline.stream)."""
from __future__ import annotations

import json
import sys

from efgcn.cli._progress import add_flag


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


def end_periods(cfg, ev) -> dict:
    """Segment (number of RESETs before it) -> output period of its last timed record, a record
    exactly on a period boundary counting to the period before (an ADVANCE to the window's end
    closes the window, it does not start the next one). Time as the core extends it: the
    segment's first 32-bit timestamp plus the steps (contracts §3)."""
    import numpy as np

    from efgcn import events as E
    kind = ev["kind"]
    reset = kind == E.KIND_RESET
    seg = np.cumsum(reset) - reset
    idx = np.flatnonzero(~reset)
    if not idx.size:
        return {}
    segs = seg[idx]
    first = idx[np.r_[True, segs[1:] != segs[:-1]]]
    last = idx[np.r_[segs[1:] != segs[:-1], True]]
    out = {}
    for f, la in zip(first.tolist(), last.tolist()):
        t0, t1 = int(ev["t"][f]), int(ev["t"][la])
        now = t1 - t0 + t0 % (1 << 32)
        tick = max(now - 1, 0) * cfg.beta // cfg.time_window_us
        out[int(seg[f])] = tick // cfg.ticks_per_output
    return out


class _Verdicts:
    """Per segment, the prediction of the period in which its time ends (`end_periods`); in
    sample mode (events, ADVANCE(TW), RESET) the period that covers the whole window."""

    def __init__(self, ends: dict, names: list[str]):
        self.ends, self.names, self.best = ends, names, {}

    def see(self, seg: int, period: int, count: int, label: int) -> None:
        end = self.ends.get(seg)
        last = period + count - 1
        if end is not None and period > end and seg in self.best:
            return
        k = last if end is None else min(last, max(end, period))
        self.best[seg] = (k, self.names[label])

    def rows(self, expect: list[str] | None) -> list[dict]:
        out = []
        for i, seg in enumerate(sorted(self.best)):
            k, name = self.best[seg]
            row = {"segment": seg, "period": k, "predicted": name}
            if expect is not None:
                row["expected"] = expect[i] if i < len(expect) else None
                row["correct"] = row["expected"] == name
            out.append(row)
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
    try:
        model, model_note = cycle_model.LatencyModel(cfg), None
    except ValueError as exc:
        model, model_note = None, str(exc)
    verdicts = _Verdicts(end_periods(cfg, ev), names)
    s = pipeline.stream(cfg, params, events=ev, runs=True, progress=not args.no_progress,
                        observer=model)
    rows, worst = [], None
    if not args.json:
        print(f"{args.file}: config {cfg.name}; {model_desc}")
        print(f"{'segment':>7} {'period':>6} {'end [ms]':>9} {'class':>10}  {'latency [ms]':>12}")
    for item in s:
        count = getattr(item, "count", 1)
        lat = None
        if model is not None and model.timings:
            t = model.timings.pop(0)
            lat = t.latency_cycles
            worst = lat if worst is None else max(worst, lat)
        p = item.prediction
        if p is None:
            continue
        verdicts.see(item.seg, item.period, count, p.label)
        row = {"segment": item.seg, "period": item.period, "count": count,
               "end_us": int(item.end_us), "class": names[p.label],
               "logits": [int(v) for v in p.logits], "latency_cycles": lat}
        if args.json:
            rows.append(row)
        else:
            _print_row(cfg, row)
    c = s.counters
    summary = {
        "file": args.file, "config": cfg.name, "model": model_desc,
        "events_accepted": c.events, "refused": dict(c.refused),
        "channels_closed": c.channels_closed, "output_grids": c.grids,
        "predictions": rows, "verdicts": verdicts.rows(expect),
        "worst_latency_cycles": worst,
        "latency_model": model_note or (f"cycle model of the RTL (efgcn.cycle_model), "
                                        f"{'-skip' if cfg.skip_empty else 'paper'} schedule, "
                                        f"{cfg.clock_hz / 1e6:g} MHz"),
    }
    if args.json:
        json.dump(summary, sys.stdout, indent=2)
        print()
    else:
        _print_summary(cfg, summary, had_timed=bool(verdicts.ends))
    if expect is not None and len(expect) != len(summary["verdicts"]):
        raise ValueError(f"--expect names {len(expect)} classes, the stream has "
                         f"{len(summary['verdicts'])} segments with a prediction")
    if expect is not None and not all(v["correct"] for v in summary["verdicts"]):
        return 1
    return 0


def _print_row(cfg, row: dict) -> None:
    lc = row["latency_cycles"]
    lat = "-" if lc is None else f"{lc / cfg.clock_hz * 1e3:.3f}"
    k = str(row["period"]) if row["count"] == 1 else \
        f"{row['period']}..{row['period'] + row['count'] - 1}"
    print(f"{row['segment']:7d} {k:>6} {row['end_us'] / 1e3:9.1f} {row['class']:>10}  {lat:>12}"
          + (f"  (silence: {row['count']} identical periods)" if row["count"] > 1 else ""))


def _print_summary(cfg, s: dict, had_timed: bool) -> None:
    refused = {k: v for k, v in s["refused"].items() if v}
    print(f"{s['events_accepted']} events accepted"
          + (f", refused {refused}" if refused else "")
          + f"; {s['channels_closed']} channels closed; {s['output_grids']} output grids")
    if not s["output_grids"]:
        tw4 = float(cfg.tick_us * cfg.ticks_per_output)
        why = ("the stream has no EVENT or ADVANCE record" if not had_timed
               else f"no output period of {tw4:g} us (TW/4) was closed: the stream must reach "
                    "the end of a period (a later event, an ADVANCE or a RESET record)")
        print(f"0 predictions: {why}")
    for v in s["verdicts"]:
        line = f"segment {v['segment']}: predicted {v['predicted']}"
        if "expected" in v:
            line += f", expected {v['expected']}: {'correct' if v['correct'] else 'WRONG'}"
        print(line)
    w = s["worst_latency_cycles"]
    if w is not None:
        print(f"hardware latency ({s['latency_model']}): a period's last channel closing -> "
              f"its grid's last output beat, worst {w:,} cycles = {w / cfg.clock_hz * 1e3:.3f} ms")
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
    add_flag(p)
    p.set_defaults(func=_golden_run)
