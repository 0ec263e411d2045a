"""`efgcn plot bench`: the benchmark figures (docs/img/latency.png, busy.png, resources.png) from
the committed results (docs/results/*.json). The figures: `efgcn.plots.bench`."""
from __future__ import annotations


def _plot_bench(args) -> int:
    from efgcn.plots.bench import plot_all
    for path in plot_all(args.results, args.out):
        print(f"wrote {path}")
    return 0


def register(sub) -> None:
    g = sub.add_parser("plot", help="figures from committed results (needs matplotlib)")
    s = g.add_subparsers(dest="sub", required=True)
    p = s.add_parser("bench", help="latency per preset vs the paper; sync-conv busy cycles vs "
                                   "the budget; resources per instance vs the paper (PNGs)")
    p.add_argument("--results", default="docs/results",
                   help="folder of bench_top.json, bench_latency.json, paper_latency.json, "
                        "resources-b-128-100ms.json")
    p.add_argument("--out", default="docs/img",
                   help="folder for latency.png, busy.png and resources.png")
    p.set_defaults(func=_plot_bench)
