"""`efgcn show`: render an event file's first window and its graphs."""
from __future__ import annotations

def _model_show(args) -> int:
    from efgcn.config import get_config
    from efgcn.model import data as D
    from efgcn.model.show import load_event_file, render
    ev, (w, h), ds = load_event_file(args.file, args.sensor)
    if args.config:
        cfg = get_config(args.config).replace(sensor_w=w, sensor_h=h)
    else:
        spec = D.DATASETS[ds or "synth"]
        cfg = D.dataset_config(spec).replace(sensor_w=w, sensor_h=h)
    if args.window_us:
        cfg = cfg.replace(time_window_us=args.window_us)
    out = args.out or (args.file.rsplit(".", 1)[0] + ".png")
    info = render(ev, cfg, out, title=f"{args.file} ({cfg.name})")
    print(f"wrote {out}: " + ", ".join(f"{k} {v}" for k, v in info.items()))
    return 0


def register(sub) -> None:
    p = sub.add_parser("show", help="render an event file's first window and its graphs (PNG)")
    p.add_argument("file", help=".evt, .txt (needs --sensor), .dat (N-Cars), .bin (N-Caltech), "
                                ".aedat (DVS128)")
    p.add_argument("--config", help="configuration (beta, window); default: the dataset's")
    p.add_argument("--sensor", help="WxH")
    p.add_argument("--window-us", dest="window_us", type=int)
    p.add_argument("-o", "--out", help="PNG path (default: next to the file)")
    p.set_defaults(func=_model_show)
