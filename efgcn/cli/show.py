"""`efgcn show`: render one window of an event file and its graphs (PNG), or animate a sliding
window with the model's predictions (GIF/MP4). The pictures: `efgcn.plots.show`."""
from __future__ import annotations

from pathlib import Path

from efgcn.cli._progress import add_flag, bar

# Default configuration (beta, TIME_WINDOW) per file: the recorded dataset its format or its
# sensor belongs to (paper Table 4), else the synthetic set's (beta 128, 100 ms).
_DATASET_BY_FORMAT = {"dat": "ncars", "ncaltech-bin": "ncaltech101", "aedat": "cifar10dvs"}
_DATASET_BY_SENSOR = ("synth", "ncars", "ncaltech101")


def _load(path: str, sensor):
    """(events, (w, h), dataset whose defaults fit the file)."""
    from efgcn import events as E
    from efgcn.model import data as D
    f = E.read_file(path, sensor)
    name = _DATASET_BY_FORMAT.get(f.fmt) or next(
        (n for n in _DATASET_BY_SENSOR
         if (D.DATASETS[n].sensor_w, D.DATASETS[n].sensor_h) == tuple(f.sensor)), "synth")
    return f.events, tuple(f.sensor), name


def _config(args, w: int, h: int, dataset: str | None):
    """--model: the bundle's configuration on this sensor (hw_config warns where the graph
    differs from training); --config: that preset; else the dataset's."""
    from efgcn.config import get_config
    model = None
    if args.model:
        from efgcn.bundle import hw_config, load_bundle
        from efgcn.models import resolve
        from efgcn.plots.show import Model
        b = load_bundle(resolve(args.model))
        cfg, warn = hw_config(b, b.cfg.replace(sensor_w=w, sensor_h=h))
        for line in warn:
            print(f"warning: {line}")
        model = Model(b.params, b.class_names)
    elif args.config:
        cfg = get_config(args.config).replace(sensor_w=w, sensor_h=h)
    else:
        from efgcn.model import data as D
        cfg = D.dataset_config(D.DATASETS[dataset]).replace(sensor_w=w, sensor_h=h)
    if args.window_us:
        cfg = cfg.replace(time_window_us=args.window_us)
    return cfg, model


def _show(args) -> int:
    from efgcn.plots import show as S
    if args.model and not args.animate:
        raise S.ShowError("--model draws predictions per frame: use it with --animate OUT.gif")
    ev, (w, h), dataset = _load(args.file, args.sensor)
    cfg, model = _config(args, w, h, dataset)
    try:
        if args.animate:
            if args.window is not None:
                raise S.ShowError("--window picks one picture; an animation starts at the "
                                  "first event or at --t0")
            with bar(not args.no_progress, total=args.frames, desc=f"frames of {args.animate}",
                     unit="frame") as pb:
                info = S.animate(ev, cfg, args.animate, frames=args.frames, t0_us=args.t0,
                                 model=model, max_edges=args.max_edges or 4000, fps=args.fps,
                                 still=args.still, progress=pb.update)
            print(f"wrote {args.animate}: {info['frames']} frames (output periods "
                  f"{info['periods'][0]}..{info['periods'][-1]}, TW/4 = "
                  f"{cfg.time_window_us // 4} us each)"
                  + ("; predicted per period: " + ", ".join(
                      f"{k} {model.class_names[v]}" for k, v in info["predictions"].items())
                     if model else "")
                  + (f"; last frame {args.still}" if args.still else ""))
            return 0
        out = args.out or str(Path(args.file).with_suffix(".png"))
        info = S.render_window(ev, cfg, out, window=args.window, t0_us=args.t0,
                               max_edges=args.max_edges or 20_000,
                               title=f"{args.file} ({cfg.name}, β {cfg.beta}, TIME_WINDOW "
                                     f"{cfg.time_window_us / 1000:g} ms)")
    except S.ShowError as exc:
        raise S.ShowError(f"{args.file}: {exc}") from None
    print(f"wrote {out}: " + ", ".join(f"{k} {v}" for k, v in info.items()))
    return 0


def register(sub) -> None:
    p = sub.add_parser("show", help="render a window of an event file and its graphs (PNG), "
                                    "or animate the stream (GIF/MP4)")
    p.add_argument("file", help="an event file of any format efgcn reads (docs/event-format.md)")
    p.add_argument("--config", help="configuration (beta, window); default: the dataset's")
    p.add_argument("--sensor", help="WxH")
    p.add_argument("--window-us", dest="window_us", type=int, help="TIME_WINDOW override (us)")
    p.add_argument("--window", type=int, metavar="K",
                   help="draw window K (windows of TIME_WINDOW from the first event of each "
                        "segment between RESETs; default 0)")
    p.add_argument("--t0", type=int, metavar="US", help="draw the window starting at US "
                   "(file time; a file's segments between RESETs are laid end to end); with "
                   "--animate: start the animation there")
    p.add_argument("--max-edges", dest="max_edges", type=int, metavar="N",
                   help="edges drawn per graph, evenly subsampled (default 20000; animation "
                        "4000)")
    p.add_argument("-o", "--out", help="PNG path (default: next to the file)")
    p.add_argument("--animate", metavar="OUT", help="write an animation (.gif, or .mp4 with "
                   "ffmpeg): a sliding TIME_WINDOW in steps of TW/4")
    p.add_argument("--frames", type=int, default=20, help="animation frames (default 20)")
    p.add_argument("--fps", type=float, default=3.0, help="animation frames per second")
    p.add_argument("--model", metavar="BUNDLE", help="with --animate: the golden model runs "
                   "this bundle (a folder or a shipped name, e.g. synth-b) and each frame "
                   "shows its prediction")
    p.add_argument("--still", metavar="PNG", help="with --animate: also write the last frame")
    add_flag(p)
    p.set_defaults(func=_show)
