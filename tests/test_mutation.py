"""The mutation campaign's parts (efgcn.mutation): the RTL-to-test map covers every RTL file
with tests that exist, mutants land only in behaviour, outcomes are classified from real
pytest runs, and the recorded table in docs/verification.md is the one the JSON gives."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from efgcn import mutation

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results" / "mutation.json"


def test_every_rtl_file_has_owning_tests_and_they_exist():
    tmap = mutation.load_map(ROOT)
    assert sorted(tmap) == sorted(p.name for p in (ROOT / mutation.RTL).glob("*.sv"))
    nodes = sorted({n for e in tmap.values() for n in e["fast"] + e.get("strong", [])})
    files = sorted({n.split("::")[0] for n in nodes})
    out = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q",
                          "-m", "slow or not slow", "-p", "no:cacheprovider", *files],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    collected = set(out.stdout.split())
    assert [n for n in nodes if n not in collected] == []


SV = """\
// a comment with a == b and 1'b1
module m #(parameter int W = 4) (input logic a_i, b_i, output logic y_o, z_o);
  logic [W-1:0] c_q;
  initial begin
    if (W < 2) $fatal(1, "W = %0d", W);
  end
  assign y_o = a_i && b_i;            /* block == comment */
  always_ff @(posedge a_i) begin
    if (c_q == 4'd3) c_q <= c_q + 1;
  end
endmodule
"""


def test_mutants_land_in_behaviour_only(tmp_path):
    path = tmp_path / "m.sv"
    path.write_text(SV)
    cands = mutation.candidates(path)
    lines = SV.splitlines(keepends=True)
    assert {m.line for m in cands} == {7, 9}        # not comments, declarations or `initial`
    got = {(m.line, m.before, m.after) for m in cands}
    assert {(7, "&&", "||"), (9, "==", "!="), (9, "+", "-"), (9, "1", "2"), (9, "1", "0"),
            (9, "(c_q == 4'd3)", "(!(c_q == 4'd3))")} <= got
    for m in cands:
        orig = lines[m.line - 1]
        assert m.text == orig[:m.col] + m.after + orig[m.col + len(m.before):]
        if m.line == 7:
            assert m.text.endswith("/* block == comment */\n")   # the comment is untouched
    chosen = mutation.select(cands, 4, seed=1)
    assert len(chosen) == 4 and len({m.op for m in chosen}) >= 3   # spread over classes


def test_outcomes_come_from_real_runs(tmp_path):
    (tmp_path / "test_pass.py").write_text("def test_ok():\n    assert True\n")
    (tmp_path / "test_fail.py").write_text("def test_bad():\n    assert 1 == 2\n")
    (tmp_path / "test_hang.py").write_text("import time\ndef test_hang():\n    time.sleep(60)\n")
    run = lambda t, s=60: mutation.run_tests(tmp_path, [t], timeout=s, python=sys.executable)
    assert run("test_pass.py").status == "survived"
    bad = run("test_fail.py")
    assert bad.status == "killed" and bad.by == "test_fail.py::test_bad"
    hang = run("test_hang.py", 5)
    assert hang.status == "timeout" and hang.seconds < 20


def test_summary_counts_and_the_document(tmp_path):
    rec = lambda k, s: dict(key=k, file="a.sv", line=1, col=0, op="cmp", before="==",
                            after="!=", text="", status=s, by="t" if s == "killed" else "")
    result = {"commit": "abc", "seed": 1, "mutants": [
        rec("1", "killed"), rec("2", "timeout"), rec("3", "survived"), rec("4", "survived"),
        rec("5", "stillborn")]}
    s = mutation.summary(result, {"4": "same function"})
    assert s["a.sv"] == dict(mutants=4, killed=2, survived=1, equivalent=1, stillborn=1,
                             score=66.7)
    table = mutation.markdown(result, {"4": "same function"})
    assert "**survived**" in table and "equivalent: same function" in table
    doc = tmp_path / "v.md"
    doc.write_text(f"x\n{mutation.DOC_BEGIN}\nold\n{mutation.DOC_END}\ny\n")
    mutation.update_doc(doc, table)
    assert doc.read_text() == f"x\n{mutation.DOC_BEGIN}\n{table}{mutation.DOC_END}\ny\n"
    doc.write_text("no markers")
    with pytest.raises(ValueError):
        mutation.update_doc(doc, table)


def test_the_recorded_campaign_is_the_documented_one():
    """docs/verification.md carries exactly the table that docs/results/mutation.json and the
    equivalence arguments give, every RTL file was mutated, and every survivor is argued."""
    result = json.loads(RESULTS.read_text())
    equivalent = mutation.load_equivalent(ROOT)
    table = mutation.markdown(result, equivalent)
    doc = (ROOT / "docs" / "verification.md").read_text()
    assert mutation.DOC_BEGIN + "\n" + table + mutation.DOC_END in doc
    files = {m["file"] for m in result["mutants"] if m["status"] != "stillborn"}
    assert files == {p.name for p in (ROOT / mutation.RTL).glob("*.sv")}
    unargued = [m["key"] for m in result["mutants"]
                if m["status"] == "survived" and m["key"] not in equivalent]
    assert not unargued, f"survivors neither killed nor argued: {unargued}"
    survivors = {m["key"] for m in result["mutants"] if m["status"] == "survived"}
    assert set(equivalent) <= survivors, f"arguments for no survivor: {set(equivalent) - survivors}"


def test_targeted_mutants_apply_and_are_recorded():
    """Every hand-made mutant of tb/mutation_targeted.toml still applies to the RTL (its
    fragment occurs exactly once), the recorded run (docs/results/mutation_targeted.json)
    holds exactly those mutants with every one killed, and docs/verification.md carries its
    table."""
    targets = mutation.load_targeted(ROOT)
    assert targets
    for t in targets:
        text = (ROOT / mutation.RTL / t["file"]).read_text()
        assert text.count(t["before"]) == 1, (t["name"], text.count(t["before"]))
    rec = json.loads((ROOT / "docs" / "results" / "mutation_targeted.json").read_text())
    assert [(m["file"], m["before"], m["after"]) for m in rec["mutants"]] == \
        [(t["file"], t["before"], t["after"]) for t in targets]
    assert all(m["status"] == "killed" for m in rec["mutants"]), \
        [m["name"] for m in rec["mutants"] if m["status"] != "killed"]
    doc = (ROOT / "docs" / "verification.md").read_text()
    table = mutation.targeted_markdown(rec)
    assert mutation.TARGETED_BEGIN + "\n" + table + mutation.TARGETED_END in doc
