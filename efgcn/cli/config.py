"""`efgcn config`: show a configuration and everything derived from it; list the presets."""
from __future__ import annotations


def _config_show(args) -> int:
    import sys

    from efgcn.config import get_config, show
    cfg = get_config(args.name, allow_overload=args.allow_overload)
    for problem in cfg.overloads():       # only with --allow-overload; else refused above
        print(f"efgcn: WARNING: {cfg.name} is OVERLOADED (the RTL will overrun): {problem}",
              file=sys.stderr)
    print(show(cfg))
    return 0


def _config_list(args) -> int:
    from efgcn.config import PRESETS
    for name, cfg in PRESETS.items():
        print(f"{name:20s} dims {'-'.join(map(str, cfg.dims)):16s} beta {cfg.beta:3d} "
              f"window {cfg.time_window_us // 1000} ms")
    return 0


def register(sub) -> None:
    cfg = sub.add_parser("config", help="configurations").add_subparsers(dest="sub", required=True)
    s = cfg.add_parser("show", help="print a configuration and everything derived from it")
    s.add_argument("name")
    s.add_argument("--allow-overload", action="store_true",
                   help="show a configuration whose sync convs cannot keep up (experiments)")
    s.set_defaults(func=_config_show)
    cfg.add_parser("list", help="list the presets").set_defaults(func=_config_list)
