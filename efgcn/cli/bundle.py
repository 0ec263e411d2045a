"""`efgcn bundle`: inspect a quantised model bundle; write its hardware files."""
from __future__ import annotations

import sys
from pathlib import Path


def _bundle_path(arg: str):
    """A bundle folder, or the folder of a shipped model (efgcn.models) of that name."""
    from efgcn.models import SHIPPED, path
    return path(arg) if arg in SHIPPED and not Path(arg).exists() else Path(arg)


def _model_bundle_info(args) -> int:
    from efgcn.bundle import load_bundle
    b = load_bundle(_bundle_path(args.bundle))
    m = b.manifest
    print(f"bundle {args.bundle}: format {m['format']} v{m['version']}, configuration "
          f"{b.cfg.name}, {b.classes} classes, polarity {m['polarity']['coding']} "
          f"codes {m['polarity']['code']}")
    for L in m["layers"]:
        print(f"  {L['name']}: {L['in_dim']}+3 -> {L['dim']}, {L['bits']} bit, M {L['mult']} "
              f">> {L['shift']}, zp {L['zp_in']} -> {L['zp_out']}, position codes "
              f"{L['pos_code']}")
    h = m["head"]
    print(f"  head: {h['in_dim']} -> {b.classes}, {h['bits']} bit weights, zp_in {h['zp_in']}")
    for k, v in (m.get("meta") or {}).items():
        print(f"  {k}: {v}")
    return 0


def _model_bundle_hw(args) -> int:
    from efgcn.config import get_config
    from efgcn.bundle import bundle_to_hw
    cfg = get_config(args.config) if args.config else None
    if cfg is not None and args.sensor:
        from efgcn.events import parse_sensor
        w, h = parse_sensor(args.sensor)
        cfg = cfg.replace(sensor_w=w, sensor_h=h)
    files, warn = bundle_to_hw(_bundle_path(args.bundle), args.outdir, cfg)
    for w in warn:
        print(f"efgcn: warning: {w}", file=sys.stderr)
    print("wrote " + ", ".join(str(f) for f in files)
          + f" and conv2..5 weight files in {args.outdir}")
    return 0


def register(sub) -> None:
    g = sub.add_parser("bundle", help="quantised model bundles").add_subparsers(
        dest="sub", required=True)
    p = g.add_parser("info", help="print a bundle's manifest")
    p.add_argument("bundle", help="bundle folder or shipped model name (synth-b)")
    p.set_defaults(func=_model_bundle_info)
    p = g.add_parser("hw", help="hardware files (SV packages, .mem) of a bundle")
    p.add_argument("bundle", help="bundle folder or shipped model name (synth-b)")
    p.add_argument("outdir")
    p.add_argument("--config", help="configuration to generate for (default: the bundle's; dims "
                                    "and bits must match, m / II may differ)")
    p.add_argument("--sensor", help="WxH with --config")
    p.set_defaults(func=_model_bundle_hw)
