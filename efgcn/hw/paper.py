"""The paper's Vivado resource numbers, for comparison with our estimates (efgcn.hw.estimate).

The numbers are data: efgcn/hw/data/paper_resources.json, transcribed from the paper's
tables; each table names its section and LaTeX label there.

* PER_MODULE: supplementary tables "Resource utilisation for the EFGCN-B model on ZCU104
  platform for TIME_WINDOW = 100 ms / 50 ms" (table:utilisation100 / 50): one row per
  module instance of the authors' design, plus their "GCN accelerator (sum)" row. The 100 ms
  table has no URAM column (None here).
* TOTALS: the main text's comparison table (table:utils_acc), whole design per model.
* SCALABILITY: table:scalability (EFGCN-S, beta = 128: m = 1, 2, 4 and 6-bit).
Resources are (LUT, FF, BRAM in 36 Kb blocks, URAM, DSP).

PAPER_INSTANCES maps each paper row to our module (docs/rtl-interfaces.md names) and its
ordinal among the instances of that module below efgcn_top (sorted by the first number in
their hierarchical path, then by path): u_sync_conv3 is the second u_sync_conv
(g_stage[3].u_stage.u_conv), FM4 (g_stage[5].u_stage.u_fm) comes before FM5 (u_fm5).
"""
from __future__ import annotations

import json
import re
from pathlib import Path

DATA = Path(__file__).resolve().parent / "data" / "paper_resources.json"
_D = json.loads(DATA.read_text())
SOURCE = _D["source"]
KEYS = tuple(_D["keys"])

PER_MODULE = {c: {k: t[k] for k in ("label", "title", "sum", "rows")}
              for c, t in _D["per_module"].items()}
TOTALS_LABEL = _D["totals"]["label"]
TOTALS = _D["totals"]["rows"]
SCALABILITY_LABEL = _D["scalability"]["label"]
SCALABILITY = {   # preset -> (row name in the paper, resources; no URAM column)
    k: (v["row"], {r: v[r] for r in KEYS}) for k, v in _D["scalability"]["rows"].items()}

# paper row -> ((our module names, first that exists wins), ordinal among its instances)
PAPER_INSTANCES = {
    "u_gen_graph": (("u_generate_graph",), 0),
    "u_async_conv1": (("u_async_conv",), 0),
    "u_maxpool1": (("u_maxpool",), 0),
    "u_feature_mem1": (("feature_mem",), 0),
    "u_sync_conv2": (("u_sync_conv", "u_proj_conv"), 0),
    "u_feature_mem2": (("feature_mem",), 1),
    "u_sync_conv3": (("u_sync_conv", "u_proj_conv"), 1),
    "u_maxpool2": (("u_sync_pool",), 0),
    "u_feature_mem3": (("feature_mem",), 2),
    "u_sync_conv4": (("u_sync_conv", "u_proj_conv"), 2),
    "u_feature_mem4": (("feature_mem",), 3),
    "u_sync_conv5": (("u_sync_conv", "u_proj_conv"), 3),
    "u_maxpool3": (("u_sync_pool",), 1),
    "u_feature_mem5": (("feature_mem",), 4),
    "u_out_serialise": (("out_serialise",), 0),
}


def paper_rows_for_module(module: str) -> list[str]:
    """Paper rows that are instances of our `module` (u_sync_conv -> u_sync_conv2..5)."""
    return [row for row, (mods, _) in PAPER_INSTANCES.items() if module in mods]


def _num_key(name: str):
    m = re.search(r"\d+", name)
    return (int(m.group()) if m else 1 << 30, name)


def join_instances(instances: list[dict]) -> dict[str, dict | None]:
    """Paper row -> our instance ({"instance", "module", "resources"}) of efgcn_top's direct
    children, or None when the top has no such instance."""
    by_module: dict[str, list[dict]] = {}
    for inst in instances:
        by_module.setdefault(inst["module"], []).append(inst)
    for insts in by_module.values():
        insts.sort(key=lambda i: _num_key(i.get("path") or i["instance"]))
    rows_of: dict[str, int] = {}
    for mods, _k in PAPER_INSTANCES.values():
        rows_of[mods[0]] = rows_of.get(mods[0], 0) + 1
    out = {}
    for row, (mods, k) in PAPER_INSTANCES.items():
        hit = None
        for mod in mods:
            insts = by_module.get(mod, [])
            # ordinals mean the paper's only when every instance of the module is there
            if k < len(insts) and len(insts) >= rows_of.get(mods[0], 0):
                hit = insts[k]
                break
        out[row] = hit
    return out


def reference(config: str) -> dict:
    """Everything the paper says about `config`'s resources (possibly nothing)."""
    out: dict = {"per_module": None, "total": None, "scalability": None}
    if config in PER_MODULE:
        out["per_module"] = PER_MODULE[config]
    if config in TOTALS:
        out["total"] = {"label": TOTALS_LABEL, **TOTALS[config]}
    if config in SCALABILITY:
        row, res = SCALABILITY[config]
        out["scalability"] = {"label": SCALABILITY_LABEL, "row": row, **res}
    return out
