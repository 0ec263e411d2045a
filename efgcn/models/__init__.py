"""Model bundles shipped with efgcn, so that a first run classifies with trained parameters.

Each bundle is an ordinary bundle folder (docs/bundle-format.md) below this package; its
`manifest.json` `meta` says which command made it, on which data, with which accuracy
(README, "The shipped model"). `resolve()` lets every `--model` option take either a path or
a shipped name.
"""
from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).resolve().parent

# name -> one line for help texts; the folder HERE / name holds the bundle
SHIPPED = {
    "synth-b": "EFGCN Base, b-128-100ms, 8-bit, trained on the synthetic DVS shapes "
               "(8 classes: disc ring square triangle cross bar ell chevron)",
}


def path(name: str) -> Path:
    """The folder of shipped bundle `name`."""
    if name not in SHIPPED:
        raise ValueError(f"no shipped model {name!r}; shipped: {', '.join(SHIPPED)}")
    return HERE / name


def resolve(model: str) -> Path:
    """`model` as a bundle folder: an existing path as it is, else a shipped model's name."""
    p = Path(model)
    if p.exists():
        return p
    if model in SHIPPED:
        return path(model)
    raise ValueError(f"--model {model}: no such bundle folder, and not a shipped model "
                     f"({', '.join(SHIPPED)})")
