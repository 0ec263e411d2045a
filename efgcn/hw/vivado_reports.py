"""Vivado reports -> JSON, and the build's timing gate.

    vivado/parse_reports.py --reports <build>/reports [--out summary.json] [--check-timing]
                            [--ensure-hwh <build>/out]

Reads what vivado/build.tcl (or ooc_synth.tcl) wrote:
* `report_utilization` text (UltraScale+: sections "1. CLB Logic", "3. BLOCKRAM",
  "4. ARITHMETIC"; columns found by their header, so the pre-2020 layout without
  "Prohibited" reads too; 7-series names "Slice LUTs"/"Slice Registers" as well);
* `report_utilization -hierarchical` text ("Instance | Module | Total LUTs | Logic LUTs |
  LUTRAMs | SRLs | FFs | RAMB36 | RAMB18 | URAM | DSP Blocks", depth from the indentation;
  report_utilization writes no XML in 2024.1, UG835);
* `report_timing_summary` text: the "Design Timing Summary" row (WNS TNS ... TPWS Total
  Endpoints; "NA" when nothing is constrained), the verdict line ("All user specified timing
  constraints are met." / "Timing constraints are not met."), the "Clock Summary" (generated
  clocks indented under their master).

--check-timing exits 1 unless the routed summary has WNS >= 0, WHS >= 0, WPWS >= 0 and no
"not met" verdict (a summary with nothing constrained fails too); with --build-info it also
needs a clock at the build's core_clock_mhz in the Clock Summary (timing met at another
clock says nothing about the core's). --ensure-hwh puts
<name>.hwh next to every <name>.bit in the folder, taking it out of <name>.xsa (a zip) when
Vivado left none (PYNQ's Overlay needs the .hwh beside the .bit).
"""
from __future__ import annotations

import argparse
import json
import re
import sys
import zipfile
from pathlib import Path


class ReportError(ValueError):
    pass


def _num(s: str):
    s = s.strip().replace(",", "")
    if s in ("", "-", "NA", "n/a"):
        return None
    if s.startswith("<"):
        s = s[1:]
    try:
        v = float(s)
    except ValueError:
        return s
    return int(v) if v.is_integer() and "." not in s else v


def header_fields(text: str) -> dict:
    """The `| Key : value` block at the top of every report."""
    out = {}
    for m in re.finditer(r"^\|\s*(Tool Version|Date|Command|Design|Device|Speed File|"
                         r"Design State)\s*:\s*(.*?)\s*$", text, flags=re.M):
        out[m.group(1).lower().replace(" ", "_")] = m.group(2)
    return out


def _tables(text: str) -> list[tuple[str, list[list[str]], list[list[str]]]]:
    """(section title, header rows, body rows) of every +---+ table, with cells stripped of
    the right padding only (left indentation kept: it is the hierarchy depth)."""
    lines = text.splitlines()
    out = []
    section = ""
    i = 0
    while i < len(lines):
        line = lines[i]
        if re.match(r"^\d+(\.\d+)*\.? \S", line) and i + 1 < len(lines) and \
                re.match(r"^-{3,}\s*$", lines[i + 1]):
            section = line.strip()
        if line.startswith("+-") and i + 1 < len(lines) and lines[i + 1].startswith("|"):
            rows, seps = [], 0
            j = i
            head: list[list[str]] = []
            while j < len(lines) and (lines[j].startswith("|") or lines[j].startswith("+")):
                if lines[j].startswith("+"):
                    seps += 1
                    if seps == 2 and rows:
                        head, rows = rows, []
                else:
                    cells = [c.rstrip() for c in lines[j].strip()[1:-1].split("|")]
                    rows.append(cells)
                j += 1
            if not head and rows:
                head, rows = rows[:1], rows[1:]
            out.append((section, head, rows))
            i = j
            continue
        i += 1
    return out


_FLAT_KEYS = {   # summary key -> site-type names (first found wins)
    "lut": ("CLB LUTs", "CLB LUTs*", "Slice LUTs", "Slice LUTs*"),
    "lut_logic": ("LUT as Logic",),
    "lut_memory": ("LUT as Memory",),
    "ff": ("CLB Registers", "Slice Registers"),
    "bram36": ("Block RAM Tile",),
    "ramb36": ("RAMB36/FIFO*", "RAMB36/FIFO"),
    "ramb18": ("RAMB18",),
    "uram": ("URAM",),
    "dsp": ("DSPs", "DSP Slices", "DSP48E2 only"),
}


def parse_utilization(text: str) -> dict:
    """Flat report_utilization: {"header", "sites": {site type: {column: value}},
    "summary": {lut, lut_logic, lut_memory, ff, bram36, ramb36, ramb18, uram, dsp}}."""
    if "Utilization Design Information" not in text and "Site Type" not in text:
        raise ReportError("not a report_utilization text")
    sites: dict[str, dict] = {}
    for _section, head, rows in _tables(text):
        if not head or head[0][0].strip() != "Site Type":
            continue
        cols = [c.strip() for c in head[0]]
        for row in rows:
            if len(row) != len(cols):
                continue
            name = row[0].strip()
            sites.setdefault(name, {c.lower(): _num(v) for c, v in zip(cols[1:], row[1:])})
    summary = {}
    for key, names in _FLAT_KEYS.items():
        summary[key] = next((sites[n]["used"] for n in names if n in sites), None)
    if summary["lut"] is None:
        raise ReportError("no 'CLB LUTs' / 'Slice LUTs' row: not a utilization report")
    return {"header": header_fields(text), "sites": sites, "summary": summary}


_HIER_COLS = {"total luts": "lut", "logic luts": "lut_logic", "lutrams": "lutram",
              "srls": "srl", "ffs": "ff", "ramb36": "ramb36", "ramb18": "ramb18",
              "uram": "uram", "dsp blocks": "dsp", "dsp48 blocks": "dsp"}


def _hier_row(names: list[str], cells: list[str]) -> dict:
    inst_raw = cells[0]
    depth = (len(inst_raw) - len(inst_raw.lstrip())) // 2
    row = {"depth": depth, "instance": inst_raw.strip(), "module": cells[1].strip()}
    for n, v in zip(names[2:], cells[2:]):
        key = _HIER_COLS.get(n.lower())
        if key:
            row[key] = _num(v) or 0
    row["local"] = row["instance"].startswith("(")
    row["bram36"] = row.get("ramb36", 0) + row.get("ramb18", 0) / 2
    return row


def parse_hier_utilization(text: str) -> list[dict]:
    """report_utilization -hierarchical text -> rows in report order."""
    for _section, head, rows in _tables(text):
        if head and [c.strip() for c in head[0][:2]] == ["Instance", "Module"]:
            names = [c.strip() for c in head[0]]
            # the instance column: drop exactly the one space after the bar
            return [_hier_row(names, [r[0][1:]] + r[1:]) for r in rows if len(r) == len(names)]
    raise ReportError("no 'Instance | Module' table: not a hierarchical utilization report")


_TS_KEYS = ("wns", "tns", "tns_failing", "tns_total", "whs", "ths", "ths_failing", "ths_total",
            "wpws", "tpws", "tpws_failing", "tpws_total")


def parse_timing_summary(text: str) -> dict:
    """report_timing_summary text -> {"wns", "tns", ..., "met" (verdict or None), "clocks"}."""
    i = text.find("| Design Timing Summary")
    if i < 0:
        raise ReportError("no 'Design Timing Summary' section: not a timing summary")
    lines = text[i:].splitlines()
    out: dict = {}
    for j, line in enumerate(lines):
        if line.split()[:2] == ["WNS(ns)", "TNS(ns)"]:
            vals = None
            for nxt in lines[j + 1:j + 6]:
                if nxt.strip() and not set(nxt.strip()) <= set("- "):
                    vals = nxt.split()
                    break
            if not vals:
                raise ReportError("the Design Timing Summary has no value row")
            for k, v in zip(_TS_KEYS, vals):
                out[k] = _num(v)
            break
    else:
        raise ReportError("no WNS(ns) header in the Design Timing Summary")
    if "All user specified timing constraints are met." in text:
        out["met"] = True
    elif "Timing constraints are not met." in text:
        out["met"] = False
    else:
        out["met"] = None
    clocks = []
    k = text.find("| Clock Summary")
    if k >= 0:
        for line in text[k:].splitlines()[4:]:
            # generated clocks are indented under the clock they derive from
            m = re.match(r"^( *)(\S+)\s+(\{[^}]*\})\s+(\d+\.\d+)\s+(\d+\.\d+)\s*$", line)
            if m:
                clocks.append({"name": m.group(2), "waveform": m.group(3),
                               "period_ns": float(m.group(4)), "freq_mhz": float(m.group(5)),
                               "generated": bool(m.group(1))})
            elif clocks and not line.strip():
                break
    out["clocks"] = clocks
    out["header"] = header_fields(text)
    return out


def timing_ok(t: dict) -> tuple[bool, str]:
    if t.get("wns") is None or t.get("whs") is None:
        return False, "no constrained paths (WNS/WHS are NA): the clock constraint is missing"
    bad = [f"{k.upper()} {t[k]} ns" for k in ("wns", "whs", "wpws")
           if isinstance(t.get(k), (int, float)) and t[k] < 0]
    if bad:
        return False, "timing not met: " + ", ".join(bad)
    if t.get("met") is False:
        return False, "the report says: Timing constraints are not met."
    return True, f"timing met: WNS {t['wns']} ns, WHS {t['whs']} ns"


def core_clock_timed(t: dict, mhz: float) -> tuple[bool, str]:
    """The Clock Summary lists a clock at `mhz` (as Vivado prints it, 3 decimals)."""
    have = [c["freq_mhz"] for c in t.get("clocks", [])]
    if any(abs(f - mhz) <= 0.0005 + 1e-9 for f in have):
        return True, f"core clock {mhz:.3f} MHz is timed"
    return False, (f"no clock at the core clock {mhz:.3f} MHz in the timing summary "
                   f"(clocks: {', '.join(f'{f:.3f}' for f in have) or 'none'} MHz)")


def ensure_hwh(outdir: Path) -> list[Path]:
    """<name>.hwh beside each <name>.bit, from <name>.xsa when missing."""
    done = []
    bits = sorted(Path(outdir).glob("*.bit"))
    if not bits:
        raise ReportError(f"no .bit in {outdir}")
    for bit in bits:
        hwh = bit.with_suffix(".hwh")
        if not hwh.exists():
            xsa = bit.with_suffix(".xsa")
            if not xsa.exists():
                raise ReportError(f"{hwh.name} missing and no {xsa.name} to take it from")
            with zipfile.ZipFile(xsa) as z:
                names = [n for n in z.namelist() if n.endswith(".hwh")]
                if not names:
                    raise ReportError(f"{xsa.name} holds no .hwh")
                hwh.write_bytes(z.read(sorted(names, key=len)[0]))
        done.append(hwh)
    return done


def collect(reports: Path) -> dict:
    """Every known report in the folder, parsed; keyed by file stem."""
    out: dict = {"utilization": {}, "hierarchy": {}, "timing": {}}
    for p in sorted(reports.glob("*.rpt")):
        text = p.read_text(errors="replace")
        try:
            if p.stem.endswith("_utilization_hier"):
                out["hierarchy"][p.stem] = parse_hier_utilization(text)
            elif p.stem.endswith("_utilization"):
                out["utilization"][p.stem] = parse_utilization(text)
            elif p.stem.endswith("_timing_summary"):
                out["timing"][p.stem] = parse_timing_summary(text)
        except ReportError as e:
            raise ReportError(f"{p}: {e}") from None
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reports", required=True, type=Path)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--check-timing", action="store_true",
                    help="exit 1 unless route_timing_summary.rpt meets timing")
    ap.add_argument("--ensure-hwh", type=Path, default=None, metavar="OUTDIR")
    ap.add_argument("--build-info", type=Path, default=None,
                    help="build_info.json: --check-timing also needs its core_clock_mhz timed")
    a = ap.parse_args(argv)
    try:
        data = collect(a.reports)
    except ReportError as e:
        print(f"parse_reports: {e}", file=sys.stderr)
        return 1
    status = 0
    if a.check_timing:
        t = data["timing"].get("route_timing_summary")
        if t is None:
            print(f"parse_reports: no route_timing_summary.rpt in {a.reports}", file=sys.stderr)
            return 1
        ok, why = timing_ok(t)
        if ok and a.build_info:
            try:
                mhz = float(json.loads(a.build_info.read_text())["core_clock_mhz"])
            except (OSError, ValueError, KeyError) as e:
                print(f"parse_reports: {a.build_info}: no core_clock_mhz ({e})", file=sys.stderr)
                return 1
            ok, why = core_clock_timed(t, mhz)
        data["timing_met"] = ok
        print(f"parse_reports: {why}", file=sys.stderr if not ok else sys.stdout)
        status = 0 if ok else 1
    if a.ensure_hwh and status == 0:
        try:
            data["hwh"] = [str(p) for p in ensure_hwh(a.ensure_hwh)]
        except (ReportError, zipfile.BadZipFile) as e:
            print(f"parse_reports: {e}", file=sys.stderr)
            status = 1
    for stem, u in data["utilization"].items():
        s = u["summary"]
        print(f"{stem}: LUT {s['lut']}, FF {s['ff']}, BRAM {s['bram36']}, URAM {s['uram']}, "
              f"DSP {s['dsp']}")
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(data, indent=1) + "\n")
    return status


if __name__ == "__main__":
    sys.exit(main())
