"""`efgcn config`: show a configuration and everything derived from it; list the presets."""
from __future__ import annotations

import json


def _config_show(args) -> int:
    import sys

    from efgcn.config import get_config, show
    cfg = get_config(args.name, allow_overload=args.allow_overload)
    for problem in cfg.overloads():       # only with --allow-overload; else refused above
        print(f"efgcn: WARNING: {cfg.name} is OVERLOADED (the RTL will overrun): {problem}",
              file=sys.stderr)
    if args.json:
        print(json.dumps(config_json(cfg), indent=2))
        return 0
    print(show(cfg))
    return 0


def config_json(cfg) -> dict:
    """`config show --json` (docs/cli.md): the fields (as in a bundle manifest), then what is
    derived from them, from the Config methods rather than the printed tables."""
    from efgcn.bundle import config_to_dict
    layers = []
    for layer in range(1, 6):
        row = {"layer": f"conv{layer}", "size": cfg.size(layer), "in_dim": cfg.in_dim(layer),
               "dim": cfg.dim(layer), "bits": cfg.bits[layer - 1],
               "acc_bits": cfg.acc_bits(layer)}
        if layer > 1:
            row.update({"delta_t_us": float(cfg.delta_t_us(layer)),
                        "delta_t_cycles": cfg.delta_t_cycles(layer), "m": cfg.m(layer),
                        "cycles_per_vertex": cfg.cycles_per_vertex(layer),
                        "sweep_cycles": cfg.sweep_cycles(layer),
                        "sweep_us": float(cfg.sweep_us(layer))})
        layers.append(row)
    return {"config": config_to_dict(cfg),
            "derived": {"tick_us": float(cfg.tick_us),
                        "output_period_us": float(cfg.tick_us * cfg.ticks_per_output),
                        "events_per_second": cfg.events_per_second, "p_out": cfg.p_out,
                        "nm_width": cfg.nm_width},
            "layers": layers, "memories": cfg.memory_rows(), "overloads": cfg.overloads()}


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
    s.add_argument("--json", action="store_true", help="print one JSON object (docs/cli.md)")
    s.set_defaults(func=_config_show)
    cfg.add_parser("list", help="list the presets").set_defaults(func=_config_list)
