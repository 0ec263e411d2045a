"""The repository's dependency direction, read from the source (ast, no imports run):

* the installed package (efgcn/, golden/ = efgcn.golden, model/ = efgcn.model) imports nothing
  of the testbench (efgcn_tb, cocotb tests), the tests or scripts/;
* efgcn_tb (tb/cocotb/efgcn_tb), scripts/ and vivado/ import no test module, and no test
  module imports another (efgcn_tb.cli finds a test module's sim_args() by name, the
  `make sim` convention, as cocotb finds its tests);
* no import cycle inside the package, lazy (function-level) imports included;
* no Python file changes sys.path or loads a module by file path, and no shell or make
  recipe sets PYTHONPATH.
"""
from __future__ import annotations

import ast
import re
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGE_DIRS = {"efgcn": REPO / "efgcn", "efgcn.golden": REPO / "golden",
                "efgcn.model": REPO / "model"}
TB_LIB = REPO / "tb" / "cocotb" / "efgcn_tb"
# calls that load code by path or edit the module search path
PATH_LOADERS = {"spec_from_file_location", "module_from_spec", "SourceFileLoader", "run_path",
                "load_source", "SourcelessFileLoader"}


def _tracked(pattern: str) -> list[Path]:
    r = subprocess.run(["git", "ls-files", "-z", "--", pattern], cwd=REPO, capture_output=True,
                       check=True)
    return [REPO / p for p in r.stdout.decode().split("\0") if p and (REPO / p).is_file()]


def _package_modules() -> dict[str, Path]:
    mods = {}
    for pkg, folder in PACKAGE_DIRS.items():
        for f in folder.rglob("*.py"):
            parts = [p for p in f.relative_to(folder).with_suffix("").parts if p != "__init__"]
            mods[".".join([pkg, *parts])] = f
    return mods


def _imports(path: Path) -> list[tuple[int, str, list[str]]]:
    """(line, module, names) of every absolute import in the file, at any depth."""
    out = []
    for n in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(n, ast.Import):
            out += [(n.lineno, a.name, []) for a in n.names]
        elif isinstance(n, ast.ImportFrom) and n.level == 0 and n.module:
            out.append((n.lineno, n.module, [a.name for a in n.names]))
    return out


def _local_modules() -> set[str]:
    """Import names that only exist in the checkout: scripts, vivado helpers, test modules."""
    names = {p.stem for p in _tracked("scripts/*.py") + _tracked("vivado/*.py")}
    names |= {p.stem for p in _tracked("tb/cocotb/test_*.py") + _tracked("tests/*.py")}
    return names | {"tests", "scripts", "conftest"}


def test_package_imports_no_testbench_tests_or_scripts():
    local = _local_modules()
    bad = []
    for mod, f in _package_modules().items():
        for line, name, _ in _imports(f):
            top = name.split(".")[0]
            if top == "efgcn_tb" or top in local or top.startswith("test_"):
                bad.append(f"{f.relative_to(REPO)}:{line}: imports {name}")
    assert not bad, "\n".join(bad)


def test_testbench_library_scripts_and_tests_import_no_test_module():
    files = (list(TB_LIB.glob("*.py")) + _tracked("tb/cocotb/test_*.py") + _tracked("tests/*.py")
             + _tracked("scripts/*.py") + _tracked("vivado/*.py"))
    bad = [f"{f.relative_to(REPO)}:{line}: imports {name}"
           for f in files for line, name, _ in _imports(f)
           if name.split(".")[0].startswith("test_") or name.split(".")[0] == "tests"]
    assert not bad, "\n".join(bad)


def test_no_import_cycle_in_the_package():
    mods = _package_modules()
    graph: dict[str, set[str]] = {}
    for mod, f in mods.items():
        deps = set()
        for _, name, names in _imports(f):
            subs = {f"{name}.{n}" for n in names} & set(mods)
            # `from pkg import submodule` depends on the submodule, not on pkg/__init__
            deps |= subs or ({name} & set(mods))
        graph[mod] = deps - {mod}
    state: dict[str, int] = {}
    cycles = []

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                cycles.append(" -> ".join(stack[stack.index(d):] + [d]))
            elif d not in state:
                visit(d, stack + [d])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def _path_hacks(path: Path) -> list[str]:
    hits = []
    for n in ast.walk(ast.parse(path.read_text(), str(path))):
        target = n.func if isinstance(n, ast.Call) else None
        if isinstance(target, ast.Attribute) and isinstance(target.value, ast.Attribute) \
                and target.value.attr == "path" and isinstance(target.value.value, ast.Name) \
                and target.value.value.id == "sys":
            hits.append(f"{n.lineno}: sys.path.{target.attr}(...)")
        if isinstance(n, (ast.Assign, ast.AugAssign)):
            for t in (n.targets if isinstance(n, ast.Assign) else [n.target]):
                if isinstance(t, (ast.Attribute, ast.Subscript)) and "sys.path" in ast.unparse(t):
                    hits.append(f"{n.lineno}: assigns {ast.unparse(t)}")
        name = (target.attr if isinstance(target, ast.Attribute) else
                target.id if isinstance(target, ast.Name) else None)
        if name in PATH_LOADERS:
            hits.append(f"{n.lineno}: {name}(...)")
        if isinstance(n, ast.Subscript) and ast.unparse(n.value) == "os.environ" \
                and isinstance(n.slice, ast.Constant) and n.slice.value == "PYTHONPATH" \
                and isinstance(getattr(n, "ctx", None), ast.Store):
            hits.append(f"{n.lineno}: sets os.environ['PYTHONPATH']")
    return hits


def test_no_sys_path_changes_or_loading_by_path():
    files = _tracked("*.py")
    assert len(files) > 50                       # the scan sees the repository
    bad = [f"{f.relative_to(REPO)}:{h}" for f in files for h in _path_hacks(f)]
    for f in _tracked("*.sh") + _tracked("*Makefile*"):
        for i, line in enumerate(f.read_text().splitlines(), 1):
            if re.search(r"\bPYTHONPATH\s*[:+]?=", line):
                bad.append(f"{f.relative_to(REPO)}:{i}: sets PYTHONPATH")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("source,hit", [
    ("import sys\nsys.path.insert(0, 'x')\n", "sys.path.insert"),
    ("import sys\nsys.path += ['x']\n", "assigns sys.path"),
    ("import importlib.util as u\ns = u.spec_from_file_location('m', 'm.py')\n",
     "spec_from_file_location"),
    ("import runpy\nrunpy.run_path('x.py')\n", "run_path"),
    ("import os\nos.environ['PYTHONPATH'] = 'x'\n", "PYTHONPATH"),
])
def test_the_path_hack_scan_finds_each_kind(tmp_path, source, hit):
    f = tmp_path / "m.py"
    f.write_text(source)
    assert any(hit in h for h in _path_hacks(f)), _path_hacks(f)
