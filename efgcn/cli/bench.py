"""`efgcn bench`: benchmarks."""
from __future__ import annotations


def _bench_golden(args) -> int:
    from efgcn.bench import bench_golden, bench_pipeline
    if args.pipeline:
        sizes = [int(v) for v in args.sizes.split(",")] if args.sizes else (500_000, 5_000_000)
        if min(sizes) < 1:
            raise ValueError(f"bench golden: --sizes must be at least 1 event each, got {sizes}")
        bench_pipeline(args.config, sizes, out=args.out or "out/bench_golden_pipeline.json")
        return 0
    if args.n < 1:
        raise ValueError(f"bench golden: -n must be at least 1 event, got {args.n}")
    bench_golden(args.config, args.n, args.out or "out/bench_golden.json")
    return 0


def register(sub) -> None:
    b = sub.add_parser("bench", help="benchmarks (print a table, write JSON)").add_subparsers(
        dest="sub", required=True)
    p = b.add_parser("golden", help="golden model speed: graph generation events/s on one core")
    p.add_argument("--config", default="b-128-100ms")
    p.add_argument("-n", type=int, default=1_000_000, help="events (>= 1)")
    p.add_argument("--out", help="JSON file (default out/bench_golden.json, with --pipeline "
                                 "out/bench_golden_pipeline.json)")
    p.add_argument("--pipeline", action="store_true",
                   help="the whole streaming golden pipeline instead: events/s (CPU, one core) "
                        "and peak RSS per stream size, each in its own process, and silences "
                        "of 1 s, 60 s and 2^31 - 1 us")
    p.add_argument("--sizes", help="with --pipeline: comma-separated event counts "
                                   "(default 500000,5000000)")
    p.set_defaults(func=_bench_golden)
