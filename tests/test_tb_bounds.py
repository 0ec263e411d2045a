"""Every cocotb test has a bound, and every DUT testbench shows its watchdog fire (issue 20).

Static (no simulator): in each tb/cocotb/test_*.py, every cocotb test must reach a
`.bound(...)` call (efgcn_tb.watchdog: a deadline from its stimulus), itself or through the
module's functions and methods it calls; and each module has a pytest test that runs a stuck
handshake through `expect_stall`. The stuck runs themselves are those pytest tests.
"""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

TB = Path(__file__).resolve().parents[1] / "tb" / "cocotb"
MODULES = sorted(TB.glob("test_*.py"))
LIBRARY = sorted((TB / "efgcn_tb").glob("*.py"))
# testbenches without a valid/ready handshake to hold (the bound still applies)
NO_HANDSHAKE = {"test_efgcn_requant": "a pure datapath (en_i, no valid/ready)"}


def _is_cocotb_test(fn: ast.AST) -> bool:
    for d in getattr(fn, "decorator_list", []):
        f = d.func if isinstance(d, ast.Call) else d
        if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) \
                and f.value.id == "cocotb" and f.attr in ("test", "parametrize"):
            return True
    return False


def _called_names(fn: ast.AST) -> set[str]:
    out = set()
    for n in ast.walk(fn):
        if isinstance(n, ast.Call):
            f = n.func
            if isinstance(f, ast.Attribute):
                out.add(f.attr)
            elif isinstance(f, ast.Name):
                out.add(f.id)
    return out


def _functions(tree: ast.AST, funcs: dict) -> None:
    for n in ast.walk(tree):
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
            funcs.setdefault(n.name, []).append(n)


def unbounded_tests(path: Path, library=LIBRARY) -> list[str]:
    """The cocotb tests of `path` from which no `.bound(` call is reached (by name, through
    the module's and the efgcn_tb library's functions and methods)."""
    tree = ast.parse(path.read_text())
    funcs: dict[str, list[ast.AST]] = {}
    _functions(tree, funcs)
    own = {id(f) for fs in funcs.values() for f in fs}
    for lib in library:
        _functions(ast.parse(lib.read_text()), funcs)
    # helpers only: a cocotb test is never called, so its name must not carry a bound
    calls = {name: set().union(*(_called_names(f) for f in fs))
             for name, fs in funcs.items() if not any(_is_cocotb_test(f) for f in fs)}
    # the functions (by name) from which a .bound() is reached
    reach = {"bound"} | {name for name, c in calls.items() if "bound" in c}
    grew = True
    while grew:
        new = {name for name, c in calls.items() if c & reach} - reach
        grew = bool(new)
        reach |= new
    return [f.name for fs in funcs.values() for f in fs
            if id(f) in own and _is_cocotb_test(f) and not _called_names(f) & reach]


@pytest.mark.parametrize("path", MODULES, ids=[p.stem for p in MODULES])
def test_every_cocotb_test_has_a_bound(path):
    assert unbounded_tests(path) == [], f"{path.name}: cocotb tests without a bound"


HANDSHAKE_MODULES = [p for p in MODULES if p.stem not in NO_HANDSHAKE]


def test_the_handshake_exemptions_are_current():
    """An exemption names an existing testbench whose DUT really has no valid/ready."""
    for stem in NO_HANDSHAKE:
        text = (TB / f"{stem}.py").read_text()
        assert not re.search(r"\b\w*(valid|ready)\w*_[io]\b", text), stem


@pytest.mark.parametrize("path", HANDSHAKE_MODULES, ids=[p.stem for p in HANDSHAKE_MODULES])
def test_every_testbench_shows_a_stuck_handshake(path):
    assert "expect_stall(" in path.read_text(), f"{path.name}: no stuck-handshake test"


def test_the_check_sees_a_missing_bound(tmp_path):
    p = tmp_path / "test_x.py"
    p.write_text("import cocotb\n"
                 "def helper(tb):\n    tb.bound(10, 'x')\n"
                 "@cocotb.test\nasync def a(dut):\n    helper(dut)\n"
                 "@cocotb.test\nasync def b(dut):\n    pass\n")
    assert unbounded_tests(p, library=[]) == ["b"]
