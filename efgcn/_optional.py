"""Optional dependencies: import one, or fail with one line naming the extra that installs it
(pyproject.toml [project.optional-dependencies]; the core needs numpy only)."""
from __future__ import annotations

import importlib

# import name -> (distribution, extra)
EXTRAS = {
    "torch": ("torch", "train"), "tqdm": ("tqdm", "train"),
    "torch_geometric": ("torch-geometric", "train"),
    "matplotlib": ("matplotlib", "plot"), "PIL": ("pillow", "plot"),
    "cocotb": ("cocotb", "sim"), "cocotb_bus": ("cocotb-bus", "sim"),
    "cocotbext": ("cocotbext-axi", "sim"), "pytest": ("pytest", "sim"),
    "pynq": ("pynq", "board"),
}


class MissingDependency(ImportError):
    """An optional dependency is not installed; the message says which extra to install."""


def hint(module: str, what: str | None = None, extra: str | None = None) -> str:
    """`<what> needs <dist>: pip install 'efgcn[<extra>]'` for an import name."""
    top = module.split(".")[0]
    dist, known = EXTRAS.get(top, (top, None))
    extra = extra or known
    how = f"pip install 'efgcn[{extra}]'" if extra else f"pip install {dist}"
    return f"{what or 'this'} needs {dist}: {how}"


def require(module: str, extra: str | None = None, what: str | None = None):
    """Import and return `module`, or raise MissingDependency with the pip line of `extra`
    (default: the extra EXTRAS names); `what`, e.g. "efgcn show", names who needs it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        top = module.split(".")[0]
        if exc.name is not None and exc.name.split(".")[0] != top:
            raise                     # the module is there but itself broken: not ours to hide
        raise MissingDependency(hint(module, what, extra)) from None
