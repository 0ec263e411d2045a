"""`efgcn bench`: benchmarks."""
from __future__ import annotations


def _bench_golden(args) -> int:
    from efgcn.bench import bench_golden
    if args.n < 1:
        raise ValueError(f"bench golden: -n must be at least 1 event, got {args.n}")
    bench_golden(args.config, args.n, args.out)
    return 0


def register(sub) -> None:
    b = sub.add_parser("bench", help="benchmarks (print a table, write JSON)").add_subparsers(
        dest="sub", required=True)
    p = b.add_parser("golden", help="golden model speed: graph generation events/s on one core")
    p.add_argument("--config", default="b-128-100ms")
    p.add_argument("-n", type=int, default=1_000_000, help="events (>= 1)")
    p.add_argument("--out", default="out/bench_golden.json")
    p.set_defaults(func=_bench_golden)
