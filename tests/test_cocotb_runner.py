"""efgcn_tb.runner's verdict on a cocotb results file: a run in which every selected cocotb
test was skipped fails (cocotb_tools alone counts it as passed), as do no tests and failures."""
from __future__ import annotations

import pytest

pytest.importorskip("cocotb_tools")
from efgcn_tb.runner import SimFailure, check_results  # noqa: E402


def results(tmp_path, cases: list[str]):
    """A results file in cocotb's JUnit layout: one testcase per entry ('pass', 'skip',
    'fail')."""
    body = []
    for i, c in enumerate(cases):
        inner = {"pass": "", "skip": '<skipped message="Test was skipped" />',
                 "fail": '<failure message="boom" />'}[c]
        body.append(f'<testcase classname="t" name="case{i}" time="0.0">{inner}</testcase>')
    f = tmp_path / "results.xml"
    f.write_text("<?xml version='1.0' encoding='utf-8'?>\n<testsuites name=\"cocotb tests\">"
                 f'<testsuite name="t" errors="0" failures="{cases.count("fail")}" '
                 f'skipped="{cases.count("skip")}" tests="{len(cases)}">{"".join(body)}'
                 "</testsuite></testsuites>\n")
    return f


def test_passes_when_one_test_ran(tmp_path):
    assert check_results(results(tmp_path, ["skip", "pass", "skip"]), "m on verilator") == 3


def test_every_test_skipped_fails(tmp_path):
    with pytest.raises(SimFailure, match="m on verilator: every cocotb test was skipped "
                                         r"\(2 selected, none ran"):
        check_results(results(tmp_path, ["skip", "skip"]), "m on verilator")


@pytest.mark.parametrize("cases,msg", [([], "no cocotb test ran"),
                                       (["pass", "fail"], "1 of 2 cocotb tests failed")])
def test_no_test_or_a_failure_fails(tmp_path, cases, msg):
    with pytest.raises(SimFailure, match=msg):
        check_results(results(tmp_path, cases), "m on verilator", seed=1)


def test_missing_file_fails(tmp_path):
    with pytest.raises(SimFailure, match="m on verilator: .*not found"):
        check_results(tmp_path / "results.xml", "m on verilator")
