#!/usr/bin/env python3
"""RTL mutation campaign (efgcn.mutation): one mutant at a time in a scratch clone, the
tests that own the file (tb/rtl_tests.toml) run on it; JSON + markdown table out.

    python scripts/mutate_rtl.py [--files u_sync_pool.sv,...] [--per-file 6] [--seed 1]
        [--scratch /tmp/efgcn-mutation/repo] [--json docs/results/mutation.json]
        [--doc docs/verification.md] [--no-refresh] [--report-only]
    python scripts/mutate_rtl.py --targeted     # tb/mutation_targeted.toml, hand-made ones

The scratch clone is made (or refreshed) from this checkout's HEAD: commit first. Results are
saved after every mutant; a rerun with the same --json skips the mutants already there.
--report-only rewrites the table in --doc from --json and tb/mutation_equivalent.toml. Every
run also rewrites --doc's coverage table (efgcn.rtl_coverage: tests per RTL module, simulators,
presets, default suite vs EFGCN_LONG=1) from tb/rtl_tests.toml and pytest's collection.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from efgcn import mutation, rtl_coverage

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--files", default="", help="comma list of rtl/sv file names (default: all)")
    p.add_argument("--per-file", type=int, default=6)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--margin", type=float, default=3.0,
                   help="a mutant run may take margin x the baseline + 30 s")
    p.add_argument("--scratch", default="/tmp/efgcn-mutation/repo")
    p.add_argument("--json", default=str(ROOT / "docs" / "results" / "mutation.json"))
    p.add_argument("--doc", default=str(ROOT / "docs" / "verification.md"))
    p.add_argument("--no-refresh", action="store_true",
                   help="use the scratch clone as it is (no fetch of HEAD)")
    p.add_argument("--report-only", action="store_true")
    p.add_argument("--targeted", action="store_true",
                   help="run tb/mutation_targeted.toml's hand-made mutants instead")
    p.add_argument("--targeted-json",
                   default=str(ROOT / "docs" / "results" / "mutation_targeted.json"))
    a = p.parse_args()
    out = Path(a.json)
    if a.targeted:
        try:
            res = mutation.targeted(ROOT, Path(a.scratch), Path(a.targeted_json),
                                    python=sys.executable, fresh=not a.no_refresh,
                                    log=lambda s: print(s, flush=True))
            mutation.update_doc(Path(a.doc), mutation.targeted_markdown(res),
                                mutation.TARGETED_BEGIN, mutation.TARGETED_END)
        except (ValueError, RuntimeError, OSError) as e:
            print(f"mutate_rtl: error: {e}", file=sys.stderr)
            return 1
        left = [m["name"] for m in res["mutants"] if m["status"] == "survived"]
        print(f"{len(res['mutants']) - len(left)} of {len(res['mutants'])} targeted mutants "
              f"killed" + (f"; survived: {', '.join(left)}" if left else ""))
        return 0
    try:
        if not a.report_only:
            files = [f.strip() for f in a.files.split(",") if f.strip()] or None
            mutation.campaign(ROOT, Path(a.scratch), files, a.per_file, a.seed, out,
                              python=sys.executable, margin=a.margin, fresh=not a.no_refresh,
                              log=lambda s: print(s, flush=True))
        result = json.loads(out.read_text())
        table = mutation.markdown(result, mutation.load_equivalent(ROOT))
        mutation.update_doc(Path(a.doc), table)
        files, core = rtl_coverage.load(ROOT)
        cover = rtl_coverage.markdown(files, core, rtl_coverage.collect(ROOT, sys.executable))
        mutation.update_doc(Path(a.doc), cover, rtl_coverage.DOC_BEGIN, rtl_coverage.DOC_END)
    except (ValueError, RuntimeError, OSError) as e:
        print(f"mutate_rtl: error: {e}", file=sys.stderr)
        return 1
    s = mutation.summary(result, mutation.load_equivalent(ROOT))["all"]
    print(f"{s['killed']} of {s['mutants'] - s['equivalent']} non-equivalent mutants killed "
          f"({s['score']} %), {s['equivalent']} equivalent, {s['stillborn']} did not build")
    return 0


if __name__ == "__main__":
    sys.exit(main())
