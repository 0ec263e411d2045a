"""RTL mutation campaign: one mutation at a time in a scratch clone, the owning tests run.

`candidates()` lists the mutants of one SystemVerilog file (comparisons, arithmetic, logic
operators, constants, 1'b0/1'b1, off-by-one; comments, declarations and elaboration-time
`initial` checks are skipped). `campaign()` clones the repository into a scratch folder
(never touching the source checkout), runs the tests that own each file unmutated (the
baseline must pass), then applies each selected mutant, runs the same tests by subprocess
(`pytest -x`, a wall-clock bound from the baseline), restores the file and records who
killed it. The map from RTL file to owning tests is data: tb/rtl_tests.toml (`load_map`).
The package never imports the tests: it only starts pytest in the scratch clone.
"""
from __future__ import annotations

import dataclasses
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

MAP_FILE = Path("tb") / "rtl_tests.toml"
RTL = Path("rtl") / "sv"

# statements that only declare (their constants are widths/parameters, not behaviour)
_DECL = re.compile(r"^\s*(input|output|inout|logic|wire|reg|bit|int|integer|genvar|parameter|"
                   r"localparam|typedef|import|module|endmodule|package|endpackage|function|"
                   r"endfunction|`|\)|\(|#\()")
# (operator class, pattern, replacement); applied to the code part of one line, one match at
# a time. Binary operators need an operand-like character before them.
_OPS: list[tuple[str, str, str]] = [
    ("cmp", r"==", "!="),
    ("cmp", r"!=", "=="),
    ("cmp", r"(?<![<>=!])>=", ">"),
    ("cmp", r"(?<![<>=!-])>(?![>=])", ">="),
    ("cmp", r"(?<![<])<(?![<=])", "<="),
    ("logic", r"&&", "||"),
    ("logic", r"\|\|", "&&"),
    ("logic", r"(?<=[\w)\]] )&(?![&=])(?= )", "|"),
    ("logic", r"(?<=[\w)\]] )\|(?![|=])(?= )", "&"),
    ("logic", r"(?<=[\w)\]] )\^(?= )", "&"),
    ("logic", r"!(?!=)(?=[\w(])", ""),
    ("logic", r"~(?=[\w(])", ""),
    ("arith", r"(?<=[\w)\]] )\+(?= )", "-"),
    ("arith", r"(?<=[\w)\]] )-(?= )", "+"),
    ("const", r"1'b0", "1'b1"),
    ("const", r"1'b1", "1'b0"),
    ("const", r"'0\b", "'1"),
    ("const", r"'1\b", "'0"),
]
_NUM = re.compile(r"(?<![\w'.$])(\d+)(?![\w'.])")   # a bare decimal literal (not 8'd3, not a name)


@dataclasses.dataclass
class Mutant:
    file: str          # relative to rtl/sv
    line: int          # 1-based
    op: str            # operator class
    before: str        # the code fragment replaced
    after: str
    text: str          # the mutated line
    col: int = 0

    @property
    def key(self) -> str:
        return f"{self.file}:{self.line}:{self.col}:{self.before}->{self.after}"

    def describe(self) -> str:
        return f"`{self.before}` → `{self.after}`" if self.after else f"drop `{self.before}`"


def _code_spans(lines: list[str]):
    """(line index, code part) of the lines that hold behaviour: comments stripped, no
    declaration, nothing inside an `initial` block (elaboration checks of parameters)."""
    in_block = False
    initial_depth = 0
    for i, raw in enumerate(lines):
        line = raw
        if in_block:
            end = line.find("*/")
            if end < 0:
                continue
            line = " " * (end + 2) + line[end + 2:]
            in_block = False
        while "/*" in line:
            s = line.find("/*")
            e = line.find("*/", s + 2)
            if e < 0:
                line, in_block = line[:s], True
                break
            line = line[:s] + " " * (e + 2 - s) + line[e + 2:]
        line = re.sub(r'"[^"]*"', lambda m: " " * len(m.group()), line.split("//")[0])
        if not line.strip():
            continue
        words = re.findall(r"\b(begin|end|initial)\b", line)
        if initial_depth or "initial" in words:
            for w in words:
                initial_depth += {"begin": 1, "end": -1}.get(w, 0)
            if "initial" in words and "begin" not in words:
                continue        # a one-statement initial
            initial_depth = max(initial_depth, 0)
            continue
        if _DECL.match(line) or re.search(r"\$(fatal|error|warning|info|display)", line):
            continue
        yield i, line


def _paren_depth_at(code: str, pos: int) -> int:
    return code[:pos].count("(") - code[:pos].count(")")


def _in_brackets(code: str, pos: int) -> bool:
    return code[:pos].count("[") > code[:pos].count("]")


def candidates(path: Path, name: str | None = None) -> list[Mutant]:
    """Every single-point mutant of one SV file."""
    lines = path.read_text().splitlines(keepends=True)
    out: list[Mutant] = []
    name = name or path.name
    for i, code in _code_spans(lines):
        raw = lines[i]
        found: list[tuple[int, str, str, str]] = []
        for op, pat, rep in _OPS:
            for m in re.finditer(pat, code):
                p = m.start()
                if _in_brackets(code, p) and op != "cmp":
                    continue           # part selects: widths, not behaviour
                if m.group() == "<=" or (pat.startswith("(?<![<])<") and code[p:p + 2] == "<="):
                    continue
                found.append((p, m.group(), rep, op))
        # `<=` is a comparison only inside parentheses (else a non-blocking assignment)
        for m in re.finditer(r"(?<![<>=!])<=", code):
            if _paren_depth_at(code, m.start()) > 0:
                found.append((m.start(), "<=", "<", "cmp"))
        for m in _NUM.finditer(code):
            if _in_brackets(code, m.start()) or re.match(r"\s*'", code[m.end():]):
                continue
            v = int(m.group(1))
            found.append((m.start(), m.group(1), str(v + 1), "off-by-one"))
            if v > 0:
                found.append((m.start(), m.group(1), str(v - 1), "off-by-one"))
        # a condition inverted, and a right-hand side stuck at 0 (one-line statements)
        for m in re.finditer(r"\bif\s*\(", code):
            depth, j = 0, m.end() - 1
            for j in range(m.end() - 1, len(code)):
                depth += {"(": 1, ")": -1}.get(code[j], 0)
                if depth == 0:
                    break
            if depth == 0:
                cond = raw[m.end() - 1:j + 1]
                found.append((m.end() - 1, cond, f"(!{cond})", "cond"))
        m = re.match(r"(\s*(?:assign\s+)?[\w.\[\]:+\-*$()' ]+?\s*(?:<=|=)\s*)([^;]+);", code)
        if m and not re.fullmatch(r"\s*(\d*'[bdh]?0+|0)\s*", m.group(2)) and "?" not in m.group(2) \
                and not re.match(r"\s*(if|for|case|unique|else)\b", code):
            rhs = m.group(2).rstrip()
            found.append((m.end(1), rhs, "'0", "stuck-0"))
        for p, before, after, op in sorted(found):
            text = raw[:p] + after + raw[p + len(before):]
            out.append(Mutant(name, i + 1, op, before, after, text, p))
    return out


def select(cands: list[Mutant], n: int, seed: int) -> list[Mutant]:
    """Up to n mutants spread over the operator classes (round-robin, random order)."""
    rng = random.Random(seed)
    by_op: dict[str, list[Mutant]] = {}
    for m in cands:
        by_op.setdefault(m.op, []).append(m)
    for v in by_op.values():
        rng.shuffle(v)
    ops = sorted(by_op)
    rng.shuffle(ops)
    out: list[Mutant] = []
    while len(out) < min(n, len(cands)):
        for op in ops:
            if by_op[op] and len(out) < n:
                out.append(by_op[op].pop())
    return out


# ---- the map ------------------------------------------------------------------------------
def load_map(root: Path) -> dict[str, dict]:
    """tb/rtl_tests.toml: per RTL file its owning tests ('fast': what the campaign runs)."""
    path = root / MAP_FILE
    with open(path, "rb") as f:
        data = tomllib.load(f)
    files = data.get("files", {})
    for name, entry in files.items():
        if not entry.get("fast"):
            raise ValueError(f"{path}: files.{name!r}: 'fast' must list at least one test")
    return files


# ---- running ------------------------------------------------------------------------------
_BUILD_ERROR = re.compile(r"%Error: Exiting due to|native build failed|syntax error|"
                          r"error\(s\) during elaboration|I give up|Unknown module type")
_COCOTB_FAIL = re.compile(r"\*\*\s+(\S+)\s+FAIL\b")
_PYTEST_FAIL = re.compile(r"^(?:FAILED|ERROR) (\S+)", re.M)      # a test, or its fixture


@dataclasses.dataclass
class Outcome:
    status: str               # killed | survived | timeout | stillborn
    by: str = ""              # the pytest node (and cocotb tests) that failed
    seconds: float = 0.0
    stage: str = "fast"       # fast | strong (run because the mutant survived `fast`)


def run_tests(scratch: Path, tests: list[str], timeout: float, python: str) -> Outcome:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(scratch)       # the scratch clone's efgcn (its RTL paths)
    env.pop("EFGCN_SIM_CACHE", None)       # native builds under the clone's sim_build
    cmd = [python, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-p", "no:randomly",
           "-o", "addopts=--import-mode=importlib", "-m", "slow or not slow", *tests]
    t0 = time.monotonic()
    # its own process group: a timeout kills the simulators pytest started, too
    p = subprocess.Popen(cmd, cwd=scratch, env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        out, _ = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.communicate()
        return Outcome("timeout", f"no result within {timeout:.0f} s", time.monotonic() - t0)
    dt = time.monotonic() - t0
    if p.returncode == 0:
        return Outcome("survived", "", dt)
    if _BUILD_ERROR.search(out):
        return Outcome("stillborn", "build failed", dt)
    node = _PYTEST_FAIL.search(out)
    cocotb = sorted(set(_COCOTB_FAIL.findall(out)))
    by = node.group(1) if node else f"pytest exit {p.returncode}"
    if cocotb:
        by += " (" + ", ".join(c.rsplit(".", 1)[-1] for c in cocotb[:3]) + \
              (", …" if len(cocotb) > 3 else "") + ")"
    return Outcome("killed", by, dt)


def prepare_scratch(repo: Path, scratch: Path) -> None:
    """A fresh clone of repo's HEAD at scratch (refuses to work inside repo itself)."""
    repo, scratch = repo.resolve(), scratch.resolve()
    if scratch == repo or repo in scratch.parents:
        raise ValueError(f"scratch {scratch} must lie outside the repository {repo}")
    if (scratch / ".git").is_dir():
        subprocess.run(["git", "-C", str(scratch), "fetch", "-q", str(repo), "HEAD"], check=True)
        subprocess.run(["git", "-C", str(scratch), "checkout", "-q", "--force", "FETCH_HEAD"],
                       check=True)
        subprocess.run(["git", "-C", str(scratch), "clean", "-q", "-fdx", "-e", "sim_build"],
                       check=True)
    else:
        if scratch.exists():
            raise ValueError(f"scratch {scratch} exists and is not a git clone")
        subprocess.run(["git", "clone", "-q", str(repo), str(scratch)], check=True)


def campaign(repo: Path, scratch: Path, files: list[str] | None, per_file: int, seed: int,
             out_json: Path, python: str = sys.executable, margin: float = 3.0,
             log=print, fresh: bool = True) -> dict:
    """Run the campaign; results are rewritten to out_json after every mutant (a partial
    run is kept; mutants already in out_json are not run again)."""
    if fresh:
        prepare_scratch(repo, scratch)
    tmap = load_map(scratch)
    rtl_files = sorted(p.name for p in (scratch / RTL).glob("*.sv"))
    missing = [f for f in rtl_files if f not in tmap]
    if missing:
        raise ValueError(f"{MAP_FILE}: no entry for {', '.join(missing)}")
    todo = files or rtl_files
    rev = subprocess.run(["git", "-C", str(scratch), "rev-parse", "--short", "HEAD"],
                         capture_output=True, text=True, check=True).stdout.strip()
    result = {"commit": rev, "seed": seed, "per_file": per_file, "baseline": {}, "mutants": []}
    if out_json.is_file():
        old = json.loads(out_json.read_text())
        result["mutants"] = old.get("mutants", [])
        result["baseline"] = old.get("baseline", {})
    done = {m["key"] for m in result["mutants"]}

    def save():
        out_json.parent.mkdir(parents=True, exist_ok=True)
        out_json.write_text(json.dumps(result, indent=1) + "\n")

    for name in todo:
        tests, strong = tmap[name]["fast"], tmap[name].get("strong", [])
        # every mutant rebuilds the simulators: so must the baseline its time limit comes from
        shutil.rmtree(scratch / "sim_build", ignore_errors=True)
        base = run_tests(scratch, tests, timeout=1800, python=python)
        if base.status != "survived":
            raise RuntimeError(f"baseline of {name} does not pass ({base.status}: {base.by})")
        result["baseline"].setdefault(name, {}).update(tests=tests, seconds=round(base.seconds, 1))
        limit = margin * base.seconds + 30
        log(f"{name}: baseline {base.seconds:.0f} s, limit {limit:.0f} s")
        path = scratch / RTL / name
        original = path.read_text()
        valid = sum(1 for m in result["mutants"] if m["file"] == name
                    and m["status"] != "stillborn")
        for m in select(candidates(path), 10 * per_file, seed):
            if valid >= per_file:
                break
            if m.key in done:
                continue
            lines = original.splitlines(keepends=True)
            lines[m.line - 1] = m.text
            try:
                path.write_text("".join(lines))
                o = run_tests(scratch, tests, timeout=limit, python=python)
                if o.status == "survived" and strong:
                    if "strong_seconds" not in result["baseline"][name]:
                        path.write_text(original)
                        shutil.rmtree(scratch / "sim_build", ignore_errors=True)
                        sb = run_tests(scratch, strong, timeout=3600, python=python)
                        if sb.status != "survived":
                            raise RuntimeError(f"baseline of {name}'s strong tests does not "
                                               f"pass ({sb.status}: {sb.by})")
                        result["baseline"][name]["strong_seconds"] = round(sb.seconds, 1)
                        path.write_text("".join(lines))
                    o = run_tests(scratch, strong, python=python, timeout=margin
                                  * result["baseline"][name]["strong_seconds"] + 30)
                    o.stage = "strong"
            finally:
                path.write_text(original)
            valid += o.status != "stillborn"
            rec = dataclasses.asdict(m) | dataclasses.asdict(o)
            rec["key"], rec["seconds"] = m.key, round(o.seconds, 1)
            result["mutants"].append(rec)
            save()
            log(f"  {name}:{m.line} {m.describe()} [{m.op}]: {o.status} {o.by} "
                f"({o.seconds:.0f} s)")
        save()
    return result


# ---- reports ------------------------------------------------------------------------------
def summary(result: dict, equivalent: dict[str, str] | None = None) -> dict[str, dict]:
    """Per file: mutants, killed, survived, equivalent, stillborn; plus 'all'."""
    equivalent = equivalent or {}
    rows: dict[str, dict] = {}
    for m in result["mutants"]:
        r = rows.setdefault(m["file"], dict(mutants=0, killed=0, survived=0, equivalent=0,
                                            stillborn=0))
        if m["status"] == "stillborn":
            r["stillborn"] += 1
            continue
        r["mutants"] += 1
        if m["status"] in ("killed", "timeout"):
            r["killed"] += 1
        elif m["key"] in equivalent:
            r["equivalent"] += 1
        else:
            r["survived"] += 1
    tot = {k: sum(r[k] for r in rows.values()) for k in
           ("mutants", "killed", "survived", "equivalent", "stillborn")}
    rows = dict(sorted(rows.items()))
    rows["all"] = tot
    for r in rows.values():
        live = r["mutants"] - r["equivalent"]
        r["score"] = round(100.0 * r["killed"] / live, 1) if live else 100.0
    return rows


def markdown(result: dict, equivalent: dict[str, str] | None = None) -> str:
    equivalent = equivalent or {}
    s = summary(result, equivalent)
    out = [f"Commit {result['commit']}, seed {result['seed']}.", "",
           "| file | mutants | killed | equivalent | survived | killed / non-equivalent |",
           "| --- | ---: | ---: | ---: | ---: | ---: |"]
    for f, r in s.items():
        out.append(f"| {f} | {r['mutants']} | {r['killed']} | {r['equivalent']} | "
                   f"{r['survived']} | {r['score']} % |")
    out += ["", "| file | line | mutation | class | result |", "| --- | ---: | --- | --- | --- |"]
    for m in sorted(result["mutants"], key=lambda m: (m["file"], m["line"], m["col"])):
        if m["status"] == "stillborn":
            res = "does not build (not counted)"
        elif m["status"] == "survived":
            res = "equivalent: " + equivalent[m["key"]] if m["key"] in equivalent \
                else "**survived**"
        elif m["status"] == "timeout":
            res = f"killed: {m['by']}"
        else:
            res = f"killed by {m['by']}"
        mut = Mutant(m["file"], m["line"], m["op"], m["before"], m["after"], m["text"])
        out.append(f"| {m['file']} | {m['line']} | {mut.describe()} | {m['op']} | "
                   f"{res.replace('|', '/')} |")
    return "\n".join(out) + "\n"


# ---- equivalents and the document -----------------------------------------------------------
EQUIV_FILE = Path("tb") / "mutation_equivalent.toml"
DOC_BEGIN, DOC_END = "<!-- mutation-table:begin -->", "<!-- mutation-table:end -->"


def load_equivalent(root: Path) -> dict[str, str]:
    """tb/mutation_equivalent.toml: mutant key -> the one-line argument that it is equivalent."""
    path = root / EQUIV_FILE
    if not path.is_file():
        return {}
    with open(path, "rb") as f:
        data = tomllib.load(f)
    out = {}
    for e in data.get("mutant", []):
        if not e.get("key") or not e.get("why"):
            raise ValueError(f"{path}: every [[mutant]] needs 'key' and 'why'")
        out[e["key"]] = e["why"]
    return out


# ---- targeted mutants (hand-made, one per design decision) --------------------------------
TARGETED_FILE = Path("tb") / "mutation_targeted.toml"
TARGETED_BEGIN = "<!-- mutation-targeted:begin -->"
TARGETED_END = "<!-- mutation-targeted:end -->"


def load_targeted(root: Path) -> list[dict]:
    """tb/mutation_targeted.toml: [[mutant]] file (in rtl/sv), name (the decision broken),
    before (a fragment that occurs exactly once in the file) and after."""
    path = root / TARGETED_FILE
    with open(path, "rb") as f:
        data = tomllib.load(f)
    out = data.get("mutant", [])
    for e in out:
        if not all(isinstance(e.get(k), str) for k in ("file", "name", "before", "after")):
            raise ValueError(f"{path}: every [[mutant]] needs strings 'file', 'name', "
                             "'before' and 'after'")
    return out


def targeted(repo: Path, scratch: Path, out_json: Path, python: str = sys.executable,
             log=print, fresh: bool = True) -> dict:
    """Run every targeted mutant on the tests that own its file (fast, then strong if it
    survived); the results are rewritten to out_json after every mutant."""
    if fresh:
        prepare_scratch(repo, scratch)
    tmap = load_map(scratch)
    rev = subprocess.run(["git", "-C", str(scratch), "rev-parse", "--short", "HEAD"],
                         capture_output=True, text=True, check=True).stdout.strip()
    result = {"commit": rev, "mutants": []}
    for t in load_targeted(scratch):
        path = scratch / RTL / t["file"]
        original = path.read_text()
        n = original.count(t["before"])
        if n != 1:
            raise ValueError(f"{TARGETED_FILE}: {t['name']!r}: the 'before' fragment occurs "
                             f"{n} times in {t['file']} (must be once)")
        try:
            path.write_text(original.replace(t["before"], t["after"]))
            o = run_tests(scratch, tmap[t["file"]]["fast"], timeout=1800, python=python)
            if o.status == "survived" and tmap[t["file"]].get("strong"):
                o = run_tests(scratch, tmap[t["file"]]["strong"], timeout=3600, python=python)
                o.stage = "strong"
        finally:
            path.write_text(original)
        result["mutants"].append(t | dataclasses.asdict(o) | {"seconds": round(o.seconds, 1)})
        out_json.parent.mkdir(parents=True, exist_ok=True)
        out_json.write_text(json.dumps(result, indent=1) + "\n")
        log(f"  {t['file']}: {t['name']}: {o.status} {o.by} ({o.seconds:.0f} s)")
    return result


def targeted_markdown(result: dict) -> str:
    killed = sum(m["status"] in ("killed", "timeout") for m in result["mutants"])
    out = [f"Commit {result['commit']}: {killed} of {len(result['mutants'])} killed.", "",
           "| file | decision broken | mutation | result |", "| --- | --- | --- | --- |"]
    for m in result["mutants"]:
        res = "**survived**" if m["status"] == "survived" else (
            "does not build" if m["status"] == "stillborn" else f"killed by {m['by']}")
        mut = f"`{m['before']}` → `{m['after']}`" if m["after"] else f"drop `{m['before']}`"
        out.append(f"| {m['file']} | {m['name']} | {mut.replace('|', '/')} | "
                   f"{res.replace('|', '/')} |")
    return "\n".join(out) + "\n"


def update_doc(doc: Path, table: str, begin: str = DOC_BEGIN, end: str = DOC_END) -> None:
    """Replace the generated table between the markers in doc (they must be there)."""
    text = doc.read_text()
    b, e = text.find(begin), text.find(end)
    if b < 0 or e < b:
        raise ValueError(f"{doc}: markers {begin} ... {end} not found")
    doc.write_text(text[:b + len(begin)] + "\n" + table + text[e:])
