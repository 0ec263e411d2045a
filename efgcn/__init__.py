"""EFGCN: an event-camera graph convolutional network accelerator and its software.

The public API (docs/api.md), imported lazily so that `import efgcn` needs numpy only and
costs nothing until a name is used:

- `efgcn.__version__`
- `get_config(name)`, `Config` (efgcn.config)
- `read_events(path, sensor=None, *, fmt=None)`, `write_events(...)`, `as_events(array)`
  (efgcn.events)
- `load_bundle(path)`, `write_bundle(...)`, `Bundle`, `BundleError` (efgcn.bundle)
- `Runtime`, `make_backend(name, cfg, params)` (efgcn.runtime)
"""
from __future__ import annotations

import importlib

from efgcn._version import __version__

# name -> module that defines it
_API = {
    "Config": "efgcn.config", "get_config": "efgcn.config",
    "read_events": "efgcn.events", "write_events": "efgcn.events", "as_events": "efgcn.events",
    "Bundle": "efgcn.bundle", "BundleError": "efgcn.bundle", "load_bundle": "efgcn.bundle",
    "write_bundle": "efgcn.bundle",
    "Runtime": "efgcn.runtime", "make_backend": "efgcn.runtime",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'efgcn' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
