"""The package version, one source: `version` in pyproject.toml, read from the installed
package's metadata, or from pyproject.toml itself in a source tree that was never installed."""
from __future__ import annotations

from importlib import metadata
from pathlib import Path


def _from_source_tree() -> str:
    try:
        import tomllib                                   # Python >= 3.11
        with open(Path(__file__).resolve().parent.parent / "pyproject.toml", "rb") as f:
            return str(tomllib.load(f)["project"]["version"])
    except (ImportError, OSError, KeyError, ValueError):
        return "0+unknown"


try:
    __version__ = metadata.version("efgcn")
except metadata.PackageNotFoundError:
    __version__ = _from_source_tree()
