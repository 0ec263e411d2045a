"""HDF5 event files (`.h5`, `.hdf5`), read and written with h5py (the `formats` extra).

Layouts read, tried in this order:

1. a group `events` with 1-D datasets x, y, t, p (kind optional), as DSEC and our writer use;
   a scalar `t_offset` dataset at the root (DSEC) is added to t;
2. a compound dataset `events` with fields x, y, t, p (kind optional);
3. a compound dataset `CD/events` (Prophesee's HDF5; their ECF codec must be installed as
   an HDF5 plugin, else the read fails with one line);
4. datasets x, y, t, p at the root.

The sensor comes from attributes `width` / `height` (or `sensor_width` / `sensor_height`) of
the events node or the file, or `sensor_size` (w, h[, p]); without them it must be given.
Written: layout 1 with x u2, y u2, t u8, p u1, kind u1 and the attributes width, height.
"""
from __future__ import annotations

import os

import numpy as np

from efgcn.events.optional import need
from efgcn.events.records import EventFileError, as_events
from efgcn.fileio import atomic_write

FIELDS = ("x", "y", "t", "p", "kind")


def _sensor(*nodes):
    for node in nodes:
        a = node.attrs
        for wk, hk in (("width", "height"), ("sensor_width", "sensor_height")):
            if wk in a and hk in a:
                return int(np.asarray(a[wk]).reshape(-1)[0]), int(np.asarray(a[hk]).reshape(-1)[0])
        if "sensor_size" in a:
            s = np.asarray(a["sensor_size"]).reshape(-1)
            return int(s[0]), int(s[1])
    return None


def _columns(src: str, group, where: str) -> dict:
    missing = [f for f in ("x", "y", "t", "p") if f not in group]
    if missing:
        raise EventFileError(f"{src}: {where} lacks dataset(s) {', '.join(missing)} (need x, "
                             f"y, t, p; kind optional)", source=src, field=missing[0])
    return {f: group[f][()] for f in FIELDS if f in group}


def read_hdf5(path):
    """(events, sensor or None, notes)."""
    src = os.fspath(path)
    h5py = need("h5py", path, "reading HDF5")
    try:
        with h5py.File(path, "r") as f:
            node = f.get("events")
            if isinstance(node, h5py.Group):
                cols = _columns(src, node, "group 'events'")
                if "t_offset" in f:
                    off = int(np.asarray(f["t_offset"][()]).reshape(-1)[0])
                    cols["t"] = cols["t"].astype(np.int64) + off
                where = node
            elif isinstance(node, h5py.Dataset) or isinstance(f.get("CD/events"), h5py.Dataset):
                if not isinstance(node, h5py.Dataset):
                    node = f["CD/events"]
                if not node.dtype.names:
                    raise EventFileError(f"{src}: dataset {node.name!r} is not a compound "
                                         f"dataset with fields x, y, t, p", source=src, field="x")
                cols = node[()]
                where = node
            elif all(k in f for k in ("x", "y", "t", "p")):
                cols = _columns(src, f, "the root")
                where = f
            else:
                raise EventFileError(
                    f"{src}: no events: expected a group 'events' with datasets x, y, t, p, a "
                    f"compound dataset 'events' or 'CD/events', or datasets x, y, t, p at the "
                    f"root; found: {', '.join(f.keys()) or 'nothing'}", source=src, field="x")
            sensor = _sensor(where, f)
    except OSError as exc:
        raise EventFileError(f"{src}: HDF5: {exc}", source=src, field="file") from None
    return as_events(cols, src), sensor, {}


def write_hdf5(path, events, sensor_w: int, sensor_h: int) -> None:
    """Layout 1 (group `events`), with the sensor as attributes."""
    ev = as_events(events)
    h5py = need("h5py", path, "writing HDF5")

    def write(tmp):
        with h5py.File(tmp, "w") as f:
            g = f.create_group("events")
            for name in FIELDS:
                g.create_dataset(name, data=ev[name])
            g.attrs["width"], g.attrs["height"] = int(sensor_w), int(sensor_h)
    atomic_write(path, write, to_path=True)
