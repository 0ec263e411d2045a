"""`efgcn events`: inspect, convert and synthesise event files."""
from __future__ import annotations

import json

from efgcn.cli._progress import add_flag, bar

# `events info --json` keys (docs/cli.md): stable, add only.
INFO_KEYS = ("file", "format", "format_description", "sensor_w", "sensor_h", "records",
             "events", "on", "off", "advances", "resets", "segments", "first_t_us",
             "last_t_us", "span_us", "skipped", "valid")


def info(path, sensor=None, fmt=None) -> dict:
    """The `events info` facts of a file as a dict with INFO_KEYS (raises on an invalid file)."""
    from efgcn import events as E
    r = E.read_file(path, sensor, fmt=fmt)          # validates; raises on a problem
    s = E.summary(r.events)
    w, h = r.sensor
    return {"file": str(path), "format": r.fmt,
            "format_description": E.FORMATS[r.fmt].description, "sensor_w": w, "sensor_h": h,
            "records": s["records"], "events": s["events"], "on": s["on"], "off": s["off"],
            "advances": s["advances"], "resets": s["resets"], "segments": s["segments"],
            "first_t_us": s["first_t"], "last_t_us": s["last_t"], "span_us": s["span_us"],
            "skipped": dict(r.notes), "valid": True}


def _events_info(args) -> int:
    d = info(args.file, args.sensor, args.format)
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    span = f"{d['span_us']} us" + (" (sum over segments)" if d["segments"] > 1 else "")
    rows = [("file", d["file"]),
            ("format", f"{d['format']} ({d['format_description']})"),
            ("sensor", f"{d['sensor_w']} x {d['sensor_h']}"),
            ("records", str(d["records"])),
            ("EVENT", f"{d['events']} (on {d['on']}, off {d['off']})"),
            ("ADVANCE", str(d["advances"])),
            ("RESET", str(d["resets"])),
            ("segments", str(d["segments"])),
            ("first t", "-" if d["first_t_us"] is None else f"{d['first_t_us']} us"),
            ("last t", "-" if d["last_t_us"] is None else f"{d['last_t_us']} us"),
            ("time span", span)]
    rows += [("skipped", f"{n} {what}") for what, n in d["skipped"].items()]
    rows.append(("valid", "yes"))
    for k, v in rows:
        print(f"{k:10s} {v}")
    return 0


def _events_convert(args) -> int:
    from efgcn import events as E
    # one call reads, one writes: the bar names the step (shown on big files only)
    with bar(not args.no_progress, total=2, desc=f"reading {args.input}", unit="step") as b:
        ev, (w, h) = E.read_events(args.input, args.sensor, fmt=args.format)
        b.update()
        b.set_description(f"writing {args.output}", refresh=False)   # refresh would skip delay
        E.write_events(args.output, ev, w, h, fmt=args.to)
        b.update()
    print(f"wrote {len(ev)} records ({w}x{h}) to {args.output}")
    return 0


def _events_synth(args) -> int:
    from efgcn import events as E
    from efgcn.bench import synthetic_events
    from efgcn.config import get_config
    if args.n < 1:
        raise ValueError(f"events synth: -n must be at least 1 event, got {args.n}")
    if not args.rate > 0:                       # also refuses nan
        raise ValueError(f"events synth: --rate must be > 0 events per second, got {args.rate}")
    cfg = get_config(args.config)
    ev = synthetic_events(cfg, args.n, args.seed, args.rate)
    E.write_events(args.output, ev, cfg.sensor_w, cfg.sensor_h)
    print(f"wrote {len(ev)} records ({cfg.sensor_w}x{cfg.sensor_h}, "
          f"{ev['t'][-1] / 1e6:.3f} s) to {args.output}")
    return 0


def register(sub) -> None:
    from efgcn.events import parse_sensor

    def sensor(text):
        import argparse
        try:
            return parse_sensor(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    from efgcn.events import FORMATS
    ev = sub.add_parser("events", help="event files (.evt, .txt and the formats in "
                                       "docs/event-format.md): inspect, convert")
    es = ev.add_subparsers(dest="sub", required=True)
    help_sensor = ("sensor size, e.g. 128x128 (required where the file does not record it, "
                   "as .txt; checked where it does)")
    help_format = "input format (default: detected from the extension and content)"
    p = es.add_parser("info", help="validate a file; print counts per kind, time span, sensor")
    p.add_argument("file")
    p.add_argument("--sensor", type=sensor, metavar="WxH", help=help_sensor)
    p.add_argument("--format", choices=list(FORMATS), help=help_format)
    p.add_argument("--json", action="store_true", help="print one JSON object (docs/cli.md)")
    p.set_defaults(func=_events_info)
    p = es.add_parser("convert", help="convert between formats (by extension, or --format/--to)")
    p.add_argument("input", metavar="IN")
    p.add_argument("output", metavar="OUT")
    p.add_argument("--sensor", type=sensor, metavar="WxH", help=help_sensor)
    p.add_argument("--format", choices=list(FORMATS), help=help_format)
    p.add_argument("--to", choices=[n for n, f in FORMATS.items() if f.writable],
                   help="output format (default: by the output's extension)")
    add_flag(p)
    p.set_defaults(func=_events_convert)
    p = es.add_parser("synth", help="write a synthetic DVS-like stream (moving blobs + noise)")
    p.add_argument("output", metavar="OUT")
    p.add_argument("--config", default="b-128-100ms", help="sensor size comes from it")
    p.add_argument("-n", type=int, default=200_000, help="number of events (>= 1)")
    p.add_argument("--rate", type=float, default=1e6, help="events per second (> 0)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_events_synth)
