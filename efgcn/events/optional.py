"""Optional file-format libraries (the `formats` extra): one import point, one error line.

The import itself is efgcn._optional.require (shared by the whole package: a module that is
installed but broken raises its own error); here a missing one becomes an EventFileError
that names the file, as every other problem with an event file does."""
from __future__ import annotations

import os

from efgcn._optional import MissingDependency, require
from efgcn.events.records import EventFileError

EXTRA = "pip install 'efgcn[formats]'"


def need(module: str, path, what: str):
    """`module` imported, or an EventFileError `<file>: <what> needs the 'formats' extra`."""
    try:
        return require(module, "formats", what)
    except MissingDependency:
        src = os.fspath(path)
        raise EventFileError(f"{src}: {what} needs the 'formats' extra: {EXTRA}",
                             source=src, field="format") from None
