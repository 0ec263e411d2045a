"""The bridge to faery (the `formats` extra): its event dtype and its file encoder, written
through efgcn.fileio.atomic_write."""
from __future__ import annotations

import os
import warnings

import numpy as np

from efgcn.events.records import make_events
from efgcn.fileio import atomic_write


def from_faery(parts) -> np.ndarray:
    """EVENT records from faery packets (dtype faery.EVENTS_DTYPE: t, x, y, on)."""
    if not parts:
        return make_events([], [], [], [])
    a = np.concatenate(parts)
    return make_events(a["x"], a["y"], a["t"], a["on"].astype(np.uint8))


def to_faery(faery, ev: np.ndarray) -> np.ndarray:
    """EVENT records in faery's dtype."""
    out = np.zeros(len(ev), faery.EVENTS_DTYPE)
    out["t"], out["x"], out["y"], out["on"] = ev["t"], ev["x"], ev["y"], ev["p"] == 1
    return out


def faery_to_file(faery, path, events: np.ndarray, sensor_w: int, sensor_h: int, **kw) -> None:
    """Write EVENT records with faery's encoder through atomic_write. faery writes to
    `<tmp>.write` and renames it: a failure must not leave that file behind either."""
    arr = to_faery(faery, events)

    def write(tmp):
        try:
            with warnings.catch_warnings():     # faery's time range overflows near 2^64: harmless
                warnings.simplefilter("ignore", RuntimeWarning)
                faery.events_stream_from_array(arr, (sensor_w, sensor_h)).to_file(tmp, **kw)
        except BaseException:
            try:
                os.unlink(f"{tmp}.write")
            except OSError:
                pass
            raise
    atomic_write(path, write, to_path=True)
