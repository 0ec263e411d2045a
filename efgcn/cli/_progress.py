"""Progress bars for the commands: tqdm on stderr, shown only when a step runs longer than
`DELAY_S` (short runs print nothing), off with --no-progress. tqdm is optional (the `train`
extra): without it the commands run the same, without bars."""
from __future__ import annotations

import sys

DELAY_S = 2.0


class _NoBar:
    def update(self, n: int = 1) -> None:
        pass

    def set_description(self, desc: str, refresh: bool = True) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass


def bar(enabled: bool = True, *, total: int | None = None, desc: str = "", unit: str = "it"):
    """A tqdm bar (a context manager with update/set_description) or a silent stand-in."""
    if not enabled:
        return _NoBar()
    try:
        from tqdm import tqdm
    except ImportError:
        return _NoBar()
    return tqdm(total=total, desc=desc, unit=unit, delay=DELAY_S, file=sys.stderr, leave=False,
                dynamic_ncols=True, mininterval=0.5)


def iter_bar(enabled: bool = True):
    """A factory `bar(iterable, desc="", total=None, leave=False)` wrapping an iterable in a
    delayed tqdm bar (the form efgcn.model's loops take as `progress=`), or None."""
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None

    def wrap(it, desc: str = "", total: int | None = None, leave: bool = False):
        return tqdm(it, desc=desc, total=total, leave=leave, delay=DELAY_S, file=sys.stderr,
                    dynamic_ncols=True, mininterval=0.5)
    return wrap


def add_flag(p) -> None:
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
