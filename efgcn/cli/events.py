"""`efgcn events`: inspect, convert and synthesise event files."""
from __future__ import annotations

def _events_info(args) -> int:
    from efgcn import events as E
    ev, (w, h) = E.read_events(args.file, args.sensor)     # validates; raises on a problem
    s = E.summary(ev)
    ext = args.file.rsplit(".", 1)[-1].lower()
    span = f"{s['span_us']} us" + (" (sum over segments)" if s["segments"] > 1 else "")
    rows = [("file", args.file),
            ("format", f"evt version {E.EVT_VERSION}" if ext == "evt" else "txt"),
            ("sensor", f"{w} x {h}"),
            ("records", str(s["records"])),
            ("EVENT", f"{s['events']} (on {s['on']}, off {s['off']})"),
            ("ADVANCE", str(s["advances"])),
            ("RESET", str(s["resets"])),
            ("segments", str(s["segments"])),
            ("first t", "-" if s["first_t"] is None else f"{s['first_t']} us"),
            ("last t", "-" if s["last_t"] is None else f"{s['last_t']} us"),
            ("time span", span),
            ("valid", "yes")]
    for k, v in rows:
        print(f"{k:10s} {v}")
    return 0


def _events_convert(args) -> int:
    from efgcn import events as E
    ev, (w, h) = E.read_events(args.input, args.sensor)
    E.write_events(args.output, ev, w, h)
    print(f"wrote {len(ev)} records ({w}x{h}) to {args.output}")
    return 0


def register(sub) -> None:
    from efgcn.events import parse_sensor

    def sensor(text):
        import argparse
        try:
            return parse_sensor(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    ev = sub.add_parser("events", help="event files (.evt, .txt): inspect, convert")
    es = ev.add_subparsers(dest="sub", required=True)
    help_sensor = "sensor size, e.g. 128x128 (required for .txt; checked against .evt)"
    p = es.add_parser("info", help="validate a file; print counts per kind, time span, sensor")
    p.add_argument("file")
    p.add_argument("--sensor", type=sensor, metavar="WxH", help=help_sensor)
    p.set_defaults(func=_events_info)
    p = es.add_parser("convert", help="convert between .txt and .evt (by extension)")
    p.add_argument("input", metavar="IN")
    p.add_argument("output", metavar="OUT")
    p.add_argument("--sensor", type=sensor, metavar="WxH", help=help_sensor)
    p.set_defaults(func=_events_convert)
    p = es.add_parser("synth", help="write a synthetic DVS-like stream (moving blobs + noise)")
    p.add_argument("output", metavar="OUT")
    p.add_argument("--config", default="b-128-100ms", help="sensor size comes from it")
    p.add_argument("-n", type=int, default=200_000, help="number of events")
    p.add_argument("--rate", type=float, default=1e6, help="events per second")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_events_synth)


def _events_synth(args) -> int:
    from efgcn import events as E
    from efgcn.bench import synthetic_events
    from efgcn.config import get_config
    cfg = get_config(args.config)
    ev = synthetic_events(cfg, args.n, args.seed, args.rate)
    E.write_events(args.output, ev, cfg.sensor_w, cfg.sensor_h)
    print(f"wrote {len(ev)} records ({cfg.sensor_w}x{cfg.sensor_h}, "
          f"{ev['t'][-1] / 1e6:.3f} s) to {args.output}")
    return 0
