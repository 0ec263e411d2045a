"""The one vocabulary of valid/ready pause patterns, for the token driver and monitor
(efgcn_tb.tokens) and the input-beat driver (efgcn_tb.events_driver), with the share of
cycles each holds (for cycle bounds)."""
from __future__ import annotations

import itertools
import random
from typing import Iterator


def pauses(kind: str, rng: random.Random) -> Iterator[bool]:
    """Stall patterns, True = hold this cycle (valid or ready low): none, random (40 %),
    rare (10 %), heavy (75 %), cycle (3 of 4), burst (runs of 1..40 either way), bursty (runs
    of 1..64 active cycles, then 1..200 held ones: idle gaps in an input stream)."""
    if kind == "none":
        return itertools.repeat(False)
    if kind == "cycle":
        return itertools.cycle([True, True, True, False])
    if kind in ("random", "rare", "heavy"):
        pr = {"random": 0.4, "rare": 0.1, "heavy": 0.75}[kind]
        return (rng.random() < pr for _ in itertools.count())
    if kind == "burst":
        def gen():
            state = False
            while True:
                state = not state
                for _ in range(rng.randint(1, 40)):
                    yield state
        return gen()
    if kind == "bursty":
        def gen_bursty():
            while True:
                yield from itertools.repeat(False, rng.randint(1, 64))
                yield from itertools.repeat(True, rng.randint(1, 200))
        return gen_bursty()
    raise ValueError(f"unknown pause pattern {kind!r}")


PAUSES = ("none", "random", "burst")
# the share of cycles each pattern holds (burst: runs of 1..40 either way), for deadlines
PAUSE_SHARE = {"none": 0.0, "random": 0.4, "rare": 0.1, "heavy": 0.75, "cycle": 0.75,
               "burst": 0.5}
PAUSE_RUN = 40          # the longest run a token pattern holds (burst), for handshake watchdogs
