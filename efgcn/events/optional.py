"""Optional file-format libraries (the `formats` extra): one import point, one error line."""
from __future__ import annotations

import importlib
import os

from efgcn.events.records import EventFileError

EXTRA = "pip install 'efgcn[formats]'"


def need(module: str, path, what: str):
    """`module` imported, or an EventFileError `<file>: <what> needs the 'formats' extra`."""
    try:
        return importlib.import_module(module)
    except ImportError:
        src = os.fspath(path)
        raise EventFileError(f"{src}: {what} needs the 'formats' extra: {EXTRA}",
                             source=src, field="format") from None
