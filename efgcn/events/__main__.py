"""`python -m efgcn.events [n]`: the read/write benchmark (efgcn.events.bench_io)."""
import sys

from efgcn.events.bench import bench_io


if __name__ == "__main__":
    r = bench_io(int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000)
    for k, v in r.items():
        print(f"{k:10s} {v:14,.0f}" + (" bytes" if k.endswith("bytes") else " records/s"))
