"""Input-stream driver: event arrays, native event files or raw words as 64-bit AXI-Stream beats.

One beat per input record, packed by `efgcn.golden.packing` (docs/contracts.md §2): the same
words the golden `stream.normalise_beats` reads, so a test hands the identical array to both.
Built on cocotbext-axi's `AxiStreamSource` with `byte_size=64`, so a frame's `tdata` is a list
of 64-bit words (one word per beat) and there is no tkeep; the DUT needs `<prefix>_tdata`,
`<prefix>_tvalid`, `<prefix>_tready` (tlast is driven when present and means nothing).

    drv = EventsDriver(dut, dut.clk_i, dut.rst_i)      # s_axis_* ports
    drv.set_pause("random", rng)                        # any efgcn_tb.pauses name, or an iterable
    await drv.send_beats(words)                         # returns once every beat is queued
    await drv.send_events(events)                       # efgcn.events structured array
    await drv.send_file("rec.evt")                      # .evt/.txt via efgcn.events
    await drv.wait()                                    # every queued beat has been taken
    drv.abort()                                         # drop what is queued (before rst_i)

Pause patterns: True = tvalid held low in that cycle (the beat waits, nothing is skipped).
"""
from __future__ import annotations

import logging
import random
from typing import Iterable, Iterator

import numpy as np
from cocotbext.axi import AxiStreamBus, AxiStreamFrame, AxiStreamSource

from efgcn.golden import packing
from efgcn_tb.pauses import pauses

BEAT_BITS = 64
WORD_MASK = (1 << BEAT_BITS) - 1


def pause_pattern(kind, rng: random.Random | None = None) -> Iterator[bool] | None:
    """A pause generator by name (efgcn_tb.pauses; None for "none"), or the given iterable
    unchanged. "bursty" (runs of 1..64 active cycles, then 1..200 idle ones) makes idle gaps
    in the stream."""
    if kind is None or kind == "none":
        return None
    if isinstance(kind, str):
        return pauses(kind, rng or random.Random(1))
    return iter(kind)


class EventsDriver:
    """Streams packed input beats into `<prefix>_t*` of `dut` (see the module docstring)."""

    def __init__(self, dut, clock, reset=None, prefix: str = "s_axis", chunk: int = 256,
                 log_level: int = logging.WARNING):
        self.source = AxiStreamSource(AxiStreamBus.from_prefix(dut, prefix), clock, reset,
                                      reset_active_level=True, byte_size=BEAT_BITS)
        self.source.log.setLevel(log_level)  # it logs every frame at INFO
        self.chunk = chunk
        self.queued = 0

    # ---- pauses -------------------------------------------------------------------------
    def set_pause(self, kind="none", rng: random.Random | None = None) -> None:
        gen = pause_pattern(kind, rng)
        if gen is None:
            self.source.clear_pause_generator()
            self.source.pause = False
        else:
            self.source.set_pause_generator(gen)

    # ---- sending ------------------------------------------------------------------------
    async def send_beats(self, words: Iterable[int]) -> int:
        """Queue raw 64-bit words, in order, as frames of up to `chunk` beats (a frame's
        beats go back to back; frames follow each other without a gap). Returns the count."""
        arr = [int(w) & WORD_MASK for w in words]
        for i in range(0, len(arr), self.chunk):
            await self.source.send(AxiStreamFrame(arr[i:i + self.chunk]))
        self.queued += len(arr)
        return len(arr)

    async def send_events(self, events: np.ndarray) -> np.ndarray:
        """Queue a structured event array (fields t, x, y, p, kind; efgcn.events). Returns
        the beats sent (feed the same array to the golden model)."""
        beats = packing.pack_events(events)
        await self.send_beats(beats)
        return beats

    async def send_file(self, path, sensor=None) -> np.ndarray:
        """Queue the records of a native event file (.evt or .txt; efgcn.events.read_events).
        Returns the beats sent."""
        from efgcn.events import read_events
        events, _ = read_events(path, sensor)
        return await self.send_events(events)

    async def wait(self) -> None:
        """Until every queued beat has been taken by the DUT."""
        await self.source.wait()

    def idle(self) -> bool:
        return self.source.idle()

    def abort(self) -> None:
        """Drop every queued beat (before a DUT reset: the source itself stops on reset and
        loses the frame it is sending, but would go on with the queue afterwards)."""
        self.source.clear()
