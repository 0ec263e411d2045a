"""A list that stores runs of identical-looking items compactly (a long silence produces
millions of empty channels and all-zp grids; each run is one entry, expanded on access)."""
from __future__ import annotations

import bisect
from collections.abc import Callable, Sequence
from typing import Any


class RunList(Sequence):
    """Sequence of items; `add(item)` stores one, `add_run(count, make)` stores `count` items
    whose i-th is `make(i)` (made when read, never stored)."""

    def __init__(self):
        self._starts: list[int] = []          # index of the first item of each entry
        self._entries: list[tuple[int, Any, Callable[[int], Any] | None]] = []
        self._n = 0

    def add(self, item) -> None:
        self._starts.append(self._n)
        self._entries.append((1, item, None))
        self._n += 1

    def add_run(self, count: int, make: Callable[[int], Any]) -> None:
        if count > 0:
            self._starts.append(self._n)
            self._entries.append((count, None, make))
            self._n += count

    def __len__(self) -> int:
        return self._n

    def _get(self, i: int):
        j = bisect.bisect_right(self._starts, i) - 1
        count, item, make = self._entries[j]
        return item if make is None else make(i - self._starts[j])

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self._get(k) for k in range(*i.indices(self._n))]
        if i < 0:
            i += self._n
        if not 0 <= i < self._n:
            raise IndexError("RunList index out of range")
        return self._get(i)

    def __iter__(self):
        for count, item, make in self._entries:
            if make is None:
                yield item
            else:
                for k in range(count):
                    yield make(k)

    def entries(self):
        """(count, item or None, make or None) per stored entry: runs without expanding them."""
        return iter(self._entries)

    def __repr__(self) -> str:
        return f"RunList({self._n} items in {len(self._entries)} entries)"
