"""efgcn.rtl_coverage: the per-module coverage table of docs/verification.md."""
from __future__ import annotations

from pathlib import Path

import pytest

from efgcn import rtl_coverage

ROOT = Path(__file__).resolve().parents[1]

NODES = {
    ("default", "icarus"): ["tb/cocotb/test_a.py::test_a[icarus-tiny-32]",
                            "tb/cocotb/test_a.py::test_a_stuck"],
    ("default", "other"): ["tb/cocotb/test_a.py::test_a[verilator-tiny-32]",
                           "tb/cocotb/test_a.py::test_a[verilator-b-128-100ms]",
                           "tests/test_native_x.py::test_window[l-256-50ms]"],
    ("long", "icarus"): [],
    ("long", "other"): ["tb/cocotb/test_a.py::test_a[verilator-l-256-50ms]"],
}


def test_runs_split_suite_simulator_and_preset():
    r = rtl_coverage.runs(NODES, "tb/cocotb/test_a.py::test_a")
    assert r == {"default": {"Icarus": ["tiny-32"], "Verilator": ["b-128-100ms", "tiny-32"]},
                 "long": {"Verilator": ["l-256-50ms"]}}
    # a whole file takes every function in it; tests/ runs the native harness
    assert rtl_coverage.runs(NODES, "tb/cocotb/test_a.py")["default"]["Icarus"] == \
        ["-", "tiny-32"]
    assert rtl_coverage.runs(NODES, "tests/test_native_x.py") == \
        {"default": {"native Verilator": ["l-256-50ms"]}, "long": {}}


def test_the_table_names_every_file_and_refuses_a_test_that_collects_nothing():
    table = rtl_coverage.markdown({"a.sv": ["tb/cocotb/test_a.py::test_a"], "b.sv": []},
                                  ["tests/test_native_x.py"], NODES)
    assert "| a.sv | `test_a` | Icarus: tiny-32<br>Verilator: b-128-100ms, tiny-32 | " \
           "Verilator: l-256-50ms |" in table
    assert "| b.sv | whole core only | | |" in table
    with pytest.raises(ValueError, match="collects nothing"):
        rtl_coverage.markdown({"a.sv": ["tb/cocotb/test_gone.py::test_gone"]}, [], NODES)


def test_the_map_has_a_coverage_entry_for_every_rtl_file():
    files, core = rtl_coverage.load(ROOT)
    assert sorted(files) == sorted(p.name for p in (ROOT / "rtl" / "sv").glob("*.sv"))
    for name, tests in list(files.items()) + [("whole_core", core)]:
        for t in tests:
            assert (ROOT / t.split("::")[0]).is_file(), (name, t)
