"""The RTL file set, shared by efgcn.hw.estimate, vivado/prepare.py and the testbenches.

Conventions (sim/Makefile, scripts/lint.sh): rtl/sv/**/*.sv holds one module per file, named
like the file; *_pkg.sv files are packages. The configuration packages (efgcn_cfg_pkg,
efgcn_params_pkg) and the weight files are generated per configuration by efgcn.hwgen and are
not in rtl/sv. rtl/wrap/efgcn_ip_wrap.v is the Verilog-2001 Vivado wrapper (not an SV module,
so the SV lint does not take it as one).

A module's file list is its instantiation closure: the module plus every rtl/sv module it
instantiates, directly or not, found by scanning the comment-stripped source for
`<known module name> [#(...)] <instance> (`. Order: generated packages, rtl/sv packages,
then modules with every module after the ones it instantiates.
"""
from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]              # repository checkout
RTL_SV = ROOT / "rtl" / "sv"
WRAPPER = ROOT / "rtl" / "wrap" / "efgcn_ip_wrap.v"
TOP = "efgcn_top"
TOP_STUB = ROOT / "vivado" / "stubs" / "efgcn_top_stub.sv"

_MODULE_DECL = re.compile(r"^\s*module\s+([A-Za-z_]\w*)", re.M)


def strip_comments(text: str) -> str:
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    return re.sub(r"//[^\n]*", " ", text)


def packages(rtl_dir: Path = RTL_SV) -> list[Path]:
    return sorted(p for p in rtl_dir.rglob("*_pkg.sv"))


def discover(rtl_dir: Path = RTL_SV, extra: list[Path] | None = None) -> dict[str, Path]:
    """Module name -> file, for every module declared in rtl/sv (packages excluded) and in
    `extra` files. A name declared twice is an error (one module per file)."""
    found: dict[str, Path] = {}
    files = [p for p in sorted(rtl_dir.rglob("*.sv")) if not p.name.endswith("_pkg.sv")]
    for path in files + list(extra or []):
        for name in _MODULE_DECL.findall(strip_comments(path.read_text())):
            if name in found and found[name] != path:
                raise ValueError(f"module {name} declared in {found[name]} and in {path}")
            found[name] = path
    return found


def instantiated(path: Path, known: dict[str, Path]) -> list[str]:
    """Known modules that `path` instantiates (in order of first appearance)."""
    text = strip_comments(path.read_text())
    hits = []
    own = set(_MODULE_DECL.findall(text))
    for name in known:
        if name in own:
            continue
        m = re.search(r"\b%s\b\s*(?:#\s*\(|[A-Za-z_]\w*\s*\()" % re.escape(name), text)
        if m:
            hits.append((m.start(), name))
    return [n for _, n in sorted(hits)]


def closure(top: str, known: dict[str, Path]) -> list[str]:
    """`top` and everything below it, each module after the modules it instantiates."""
    if top not in known:
        raise KeyError(f"module {top!r} not found in {RTL_SV} ({len(known)} modules there)")
    order: list[str] = []
    active: set[str] = set()

    def visit(name: str) -> None:
        if name in order:
            return
        if name in active:
            raise ValueError(f"recursive instantiation through {name}")
        active.add(name)
        for child in instantiated(known[name], known):
            visit(child)
        active.discard(name)
        order.append(name)

    visit(top)
    return order


def file_list(top: str, generated: list[Path], known: dict[str, Path] | None = None,
              rtl_dir: Path = RTL_SV) -> list[Path]:
    """Ordered sources for `top`: generated packages, rtl/sv packages, the module closure."""
    known = discover(rtl_dir) if known is None else known
    files = [Path(p) for p in generated] + packages(rtl_dir)
    for name in closure(top, known):
        if known[name] not in files:
            files.append(known[name])
    return files


def relpath(path: Path, start: Path = ROOT) -> str:
    try:
        return str(Path(path).resolve().relative_to(start))
    except ValueError:
        return str(path)
