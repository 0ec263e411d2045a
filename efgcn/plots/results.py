"""Benchmark results as committed data (`docs/results/*.json`), read by the benchmark plots and
written by `scripts/bench_top.py` / `scripts/bench_latency.py` (a rerun refreshes the file).

One format for every benchmark file:

    {"format": "efgcn-bench-results", "version": 1, "benchmark": "bench_top" | "bench_latency",
     "description": "...", "results": [ {"config": ..., "measured": "<date>, <command>"}, ...]}

Every row says where it comes from (`measured`: date and command, or the README table it was
transcribed from).

* bench_top rows: config, sim, cycles_per_event, latency_ms (last event -> last output beat,
  paper schedule), optional latency_cycles, m / busy_last_channel / budget_cycles per layer.
* bench_latency rows: config, schedule (overlap, skip, skip-overlap), case (dense or the event
  rate in M events/s), latency_ms, optional latency_cycles.

The paper's PL latencies (Table 5) are data too: `paper_latency.json` (`paper_latency_ms`).
No numpy, matplotlib or torch: the benchmark scripts import it next to their simulations.
"""
from __future__ import annotations

import json
from pathlib import Path

from efgcn.fileio import atomic_write

FORMAT, VERSION = "efgcn-bench-results", 1
RESULTS_DIR = Path("docs/results")
TOP, LATENCY, PAPER = "bench_top.json", "bench_latency.json", "paper_latency.json"
RESOURCES = "resources-b-128-100ms.json"      # `efgcn estimate` output, kept as written
_ROW_FIELDS = {"bench_top": ("config", "cycles_per_event"),
               "bench_latency": ("config", "schedule", "case", "latency_ms")}


class ResultsError(ValueError):
    """A results file that is missing or not in the format above (names file and field)."""


def _read_json(path) -> dict:
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise ResultsError(f"{path}: no such results file") from None
    except json.JSONDecodeError as exc:
        raise ResultsError(f"{path}: not JSON ({exc.msg}, line {exc.lineno})") from None
    if not isinstance(doc, dict):
        raise ResultsError(f"{path}: top level must be an object")
    return doc


def load(path, benchmark: str) -> dict:
    """A benchmark results file, checked: format, version, benchmark and the fields per row."""
    doc = _read_json(path)
    for key, want in (("format", FORMAT), ("version", VERSION), ("benchmark", benchmark)):
        if doc.get(key) != want:
            raise ResultsError(f"{path}: field '{key}' is {doc.get(key)!r}, expected {want!r}")
    rows = doc.get("results")
    if not isinstance(rows, list):
        raise ResultsError(f"{path}: field 'results' must be a list of rows")
    for i, row in enumerate(rows):
        for f in _ROW_FIELDS[benchmark]:
            if not isinstance(row, dict) or f not in row:
                raise ResultsError(f"{path}: results[{i}] has no field '{f}'")
        if "latency_ms" in row and not (isinstance(row["latency_ms"], (int, float))
                                        and row["latency_ms"] > 0):
            raise ResultsError(f"{path}: results[{i}].latency_ms must be a positive number, "
                               f"got {row['latency_ms']!r}")
    return doc


def paper_latency_ms(path=None) -> dict[str, float | tuple[float, float]]:
    """{preset: ms or (low, high)}: the paper's PL latency, Table 5 (paper_latency.json)."""
    path = Path(path) if path is not None else RESULTS_DIR / PAPER
    doc = _read_json(path)
    table = doc.get("latency_ms")
    if not isinstance(table, dict) or not doc.get("source"):
        raise ResultsError(f"{path}: needs fields 'source' and 'latency_ms' {{preset: ms}}")
    out = {}
    for k, v in table.items():
        if isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) for x in v):
            out[k] = (float(v[0]), float(v[1]))
        elif isinstance(v, (int, float)):
            out[k] = float(v)
        else:
            raise ResultsError(f"{path}: latency_ms.{k} must be ms or [low, high], got {v!r}")
    return out


RESOURCE_KINDS = ("lut", "ff", "bram36", "dsp")


def estimate(path=None) -> dict:
    """An `efgcn estimate --modules efgcn_top` JSON (efgcn.hw.estimate), checked for what the
    resources plot reads: {"config", "ours": {paper row: {kind: n}}, "paper": {row: ...},
    "total": {"ours": ..., "paper": ...}} with the paper's rows in their order."""
    path = Path(path) if path is not None else RESULTS_DIR / RESOURCES
    doc = _read_json(path)
    try:
        join = doc["top_join"]
        rows = doc["paper"]["per_module"]["rows"]
        total = {"ours": doc["modules"]["efgcn_top"]["resources"],
                 "paper": doc["paper"]["total"]}
    except (KeyError, TypeError) as exc:
        raise ResultsError(f"{path}: no field {exc} (an `efgcn estimate --modules efgcn_top` "
                           "result with the kept hierarchy?)") from None
    ours = {}
    for row in rows:
        r = (join.get(row) or {}).get("resources")
        if not isinstance(r, dict):
            raise ResultsError(f"{path}: top_join.{row} has no resources (the kept-hierarchy "
                               "run failed and yosys flattened the design)")
        ours[row] = r
    for who, t in total.items():
        for k in RESOURCE_KINDS:
            if not isinstance(t.get(k), (int, float)):
                raise ResultsError(f"{path}: the {who} total has no number '{k}'")
    return {"config": doc.get("config"), "ours": ours, "paper": rows, "total": total}


_KEYS = {"bench_top": ("config", "sim"), "bench_latency": ("config", "schedule", "case")}
DESCRIPTION = {
    "bench_top": "efgcn_top in RTL simulation (Verilator, cocotb test `bench`), 200 MHz: "
                 "cycles/event with the input back to back; latency = handshake of a window's "
                 "last event -> last beat of its output burst (paper schedule); busy_o cycles "
                 "of the last channel per sync conv vs the channel period Delta-T",
    "bench_latency": "efgcn_top in RTL simulation (Verilator, cocotb test `latency_bench`), "
                     "200 MHz: latency last event -> last output beat per schedule; case "
                     "'dense' = every vertex of every layer present (worst case), a number = "
                     "synthetic-dataset stream at that rate in M events/s",
}


def document(benchmark: str, rows: list[dict]) -> dict:
    return {"format": FORMAT, "version": VERSION, "benchmark": benchmark,
            "description": DESCRIPTION[benchmark], "results": rows}


def top_rows(raw: list[dict], measured: str) -> list[dict]:
    """Rows of bench_top.json from scripts/bench_top.py's raw results (Verilator only);
    `measured` (date and command) is each row's provenance."""
    return [{"config": r["config"], "sim": r["sim"],
             "cycles_per_event": r["throughput_cycles_per_event"],
             "latency_ms": r["latency_ms"], "latency_cycles": r.get("latency_cycles"),
             "m": r.get("m"), "busy_last_channel": r.get("busy_last_channel"),
             "budget_cycles": r.get("budget_cycles"), "measured": measured}
            for r in raw if r.get("sim") == "verilator"]


def latency_rows(raw: list[dict], measured: str) -> list[dict]:
    """Rows of bench_latency.json from scripts/bench_latency.py's raw results (its paper
    schedule entries are copies of bench_top's, which bench_top.json holds)."""
    return [{"config": r["base"], "schedule": r["schedule"], "case": c["case"],
             "latency_ms": c["latency_ms"], "latency_cycles": c.get("latency_cycles"),
             "measured": measured}
            for r in raw if r["schedule"] != "paper" for c in r["cases"]]


def update(path, benchmark: str, rows: list[dict]) -> Path:
    """Merge `rows` into the results file `path` (a row replaces the one with its key:
    config/sim or config/schedule/case; the others stay), written atomically. Returns the
    path written."""
    path = Path(path)
    old = load(path, benchmark)["results"] if path.exists() else []
    key = _KEYS[benchmark]
    new = {tuple(r[k] for k in key) for r in rows}
    merged = [r for r in old if tuple(r.get(k) for k in key) not in new] + rows
    return atomic_write(path, json.dumps(document(benchmark, merged), indent=1) + "\n")
