"""One registry of event-file formats: every command that takes an event file reads it with
`read_events` (or `read_file`) and writes with `write_events`, whatever the format.

The format is `fmt` when given, else the extension, else (for the ambiguous `.dat`, `.raw`,
`.txt`, `.aedat` and unknown extensions) the content: see `detect_format`. Every reader's
records go through `validate` against the sensor, which comes from the file where the format
records it (it must then equal a sensor the caller gives) and from the caller otherwise.
"""
from __future__ import annotations

import dataclasses
import os
import re
from pathlib import Path

import numpy as np

from efgcn.events import aedat4, arrays, dataset_formats as DF, hdf5, prophesee_raw, txt_seconds
from efgcn.events.evt import read_evt, write_evt
from efgcn.events.records import EVT_MAGIC, KIND_EVENT, EventFileError, as_events, parse_sensor
from efgcn.events.txt import read_txt, write_txt
from efgcn.events.validate import validate


@dataclasses.dataclass(frozen=True)
class Format:
    name: str
    description: str
    extensions: tuple[str, ...]
    readable: bool
    writable: bool
    library: str | None          # the optional library ('formats' extra) it needs, if any
    library_use: str             # what the library does for it: "read, write", "write" or ""
    sensor: str                  # where the sensor size comes from when reading
    controls: bool               # holds ADVANCE / RESET records


FORMATS: dict[str, Format] = {f.name: f for f in (
    Format("evt", "EFGCN binary, version 1 (all record kinds)", (".evt",), True, True,
           None, "", "header", True),
    Format("txt", "EFGCN text: x y t p, t in integer us, advance/reset lines", (".txt",),
           True, True, None, "", "given (--sensor)", True),
    Format("txt-seconds", "text t x y p, t in float seconds (RPG / ESIM / tonic)",
           (".txt", ".seconds.txt"), True, True, None, "", "given (--sensor)", False),
    Format("dat", "Prophesee DAT (N-Cars), Event2D / CD", (".dat",), True, True, None, "",
           "header % Width/% Height, else given", False),
    Format("ncaltech-bin", "N-Caltech101 / N-MNIST 40-bit .bin", (".bin",), True, True, None,
           "", "given (240x180 N-Caltech101, 34x34 N-MNIST)", False),
    Format("aedat", "jAER AEDAT 1.0 / 2.0, DVS128 (CIFAR10-DVS, MNIST-DVS; authors' axes)",
           (".aedat",), True, True, None, "", "128x128 (DVS128)", False),
    Format("aedat4", "AEDAT 4.0 (iniVation DV), first event stream", (".aedat4", ".aedat"),
           True, True, "faery", "read, write", "event stream resolution", False),
    Format("evt2", "Prophesee EVT 2.0 .raw", (".raw", ".evt2.raw"), True, True, "faery",
           "write", "header % geometry, else given", False),
    Format("evt3", "Prophesee EVT 3.0 .raw", (".raw", ".evt3.raw"), True, True, "faery",
           "write", "header % geometry, else given", False),
    Format("npy", "numpy structured array with x, y, t, p (kind optional)", (".npy",), True,
           True, None, "", "given (--sensor)", True),
    Format("npz", "numpy archive: x, y, t, p (kind) members or one structured array",
           (".npz",), True, True, None, "", "member sensor_size, else given", True),
    Format("hdf5", "HDF5: group or compound dataset 'events' with x, y, t, p",
           (".h5", ".hdf5"), True, True, "h5py", "read, write",
           "attributes width/height, else given", True),
)}

_BY_EXT = {".evt": "evt", ".txt": "txt", ".dat": "dat", ".bin": "ncaltech-bin",
           ".aedat": "aedat", ".aedat4": "aedat4", ".raw": "evt3", ".npy": "npy",
           ".npz": "npz", ".h5": "hdf5", ".hdf5": "hdf5"}
_SNIFF = 1 << 16


def _known() -> str:
    return ", ".join(FORMATS)


def _sniff_text(head: bytes) -> str | None:
    """'txt' or 'txt-seconds' when `head` looks like an event text file, else None."""
    if b"\0" in head:
        return None
    lines = head.split(b"\n")
    if len(head) == _SNIFF and len(lines) > 1:
        lines = lines[:-1]                     # the last line may be cut
    for raw in lines:
        if raw.startswith(b"# EFGCN events"):
            return "txt"
        toks = raw.split(b"#", 1)[0].split()
        if not toks:
            continue
        if toks[0] in (b"advance", b"reset"):
            return "txt"
        if len(toks) == 4 and all(re.fullmatch(rb"[0-9.eE+-]+", t) for t in toks):
            return "txt-seconds" if re.search(rb"[.eE]", toks[0]) else "txt"
        return None
    return "txt"                               # blank / comments only: an empty stream


def detect_format(path) -> str:
    """The format name of an existing file: by extension, and by content where the extension
    is ambiguous (`.txt`: txt unless the first record's first field is decimal seconds; `.dat`:
    Prophesee DAT unless it is event text; `.raw`: the EVT header; `.aedat`: version line) or
    unknown (magic numbers). Raises EventFileError when it cannot tell."""
    src = os.fspath(path)
    ext = Path(src).suffix.lower()
    try:
        with open(path, "rb") as f:
            head = f.read(_SNIFF)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, src) from None
    if ext == ".evt":
        return "evt"
    if ext in (".txt", ".dat"):
        text = _sniff_text(head)
        if ext == ".dat" and (head.startswith(b"% ") or text is None or not head):
            return "dat"
        return text or "txt"             # the native parser names the bad line exactly
    if ext == ".raw" or head.startswith(b"% evt") or head.startswith(b"% format"):
        version = prophesee_raw.read_header(path)[1]
        if version in ("evt2", "evt3"):
            return version
        raise EventFileError(f"{src}: header: " + (f"encoding {version!r} is not supported "
                             f"(EVT 2.0 and 3.0 are)" if version else "no '% evt' / '% format' "
                             "line, so EVT2 and EVT3 cannot be told apart; choose fmt='evt2' "
                             "or 'evt3'"), source=src, field="format")
    if ext in (".aedat", ".aedat4") or head.startswith(b"#!AER-DAT"):
        return "aedat4" if head.startswith(b"#!AER-DAT4") else "aedat"
    if ext in _BY_EXT:
        return _BY_EXT[ext]
    for magic, name in ((EVT_MAGIC, "evt"), (b"\x93NUMPY", "npy"), (b"PK\x03\x04", "npz"),
                        (b"\x89HDF\r\n\x1a\n", "hdf5")):
        if head.startswith(magic):
            return name
    raise EventFileError(f"{src}: unknown event file type {ext!r} (known extensions: "
                         f"{', '.join(sorted(_BY_EXT))}; or choose fmt: {_known()})",
                         source=src, field="format")


def _format(fmt, src: str) -> Format:
    if fmt not in FORMATS:
        raise EventFileError(f"{src}: unknown format {fmt!r} (known: {_known()})", source=src,
                             field="format")
    return FORMATS[fmt]


@dataclasses.dataclass
class EventFile:
    """What `read_file` found: the records, the sensor, the format and what it skipped that
    is not an EFGCN record (e.g. external triggers), as {what: count}."""
    events: np.ndarray
    sensor: tuple[int, int]
    fmt: str
    notes: dict


def _foreign(fmt: str, path, want):
    """(events, sensor in the file or None, notes) of a format without its own validation."""
    if fmt == "txt-seconds":
        return txt_seconds.read_txt_seconds(path), None, {}
    if fmt == "dat":
        ev, sensor = DF.read_prophesee_dat_with_sensor(path)
        return ev, sensor, {}
    if fmt == "ncaltech-bin":
        return DF.read_ncaltech_bin(path), None, {}
    if fmt == "aedat":
        stats = {}
        ev = DF.read_aedat(path, stats=stats)
        return ev, DF.DVS128, {"external / special events skipped": stats["skipped_special"]}
    if fmt == "aedat4":
        return aedat4.read_aedat4(path)
    if fmt in ("evt2", "evt3"):
        return prophesee_raw.read_raw(path, fmt, want)
    if fmt == "npy":
        return arrays.read_npy(path)
    if fmt == "npz":
        return arrays.read_npz(path)
    if fmt == "hdf5":
        return hdf5.read_hdf5(path)
    raise AssertionError(fmt)


def read_file(path, sensor=None, *, fmt=None) -> EventFile:
    """Read and validate any event file (see `read_events`), with its format and notes."""
    src = os.fspath(path)
    name = _format(fmt, src).name if fmt is not None else detect_format(path)
    want = parse_sensor(sensor)
    if name == "evt":
        ev, wh = read_evt(path, want)
        return EventFile(ev, wh, name, {})
    if name == "txt":
        if want is None:
            raise EventFileError(f"{src}: a .txt event file does not record the sensor size; "
                                 f"give it (sensor=(w, h), or --sensor WxH)", source=src,
                                 field="sensor")
        return EventFile(read_txt(path, *want), want, name, {})
    ev, have, notes = _foreign(name, path, want)
    if have is not None and want is not None and tuple(have) != want:
        raise EventFileError(f"{src}: header: sensor {have[0]}x{have[1]} differs from the "
                             f"expected {want[0]}x{want[1]}", source=src, field="sensor")
    wh = want or (tuple(have) if have is not None else None)
    if wh is None:
        raise EventFileError(f"{src}: a {name} event file does not record the sensor size; "
                             f"give it (sensor=(w, h), or --sensor WxH)", source=src,
                             field="sensor")
    wh = parse_sensor(wh)
    validate(ev, *wh, source=src)
    return EventFile(ev, wh, name, {k: v for k, v in notes.items() if v})


def read_events(path, sensor=None, *, fmt=None) -> tuple[np.ndarray, tuple[int, int]]:
    """(events, (w, h)) from an event file of any registered format (`FORMATS`), validated.
    `sensor` ((w, h), 'WxH' or a Config) is needed where the file does not record it and must
    match it where it does; `fmt` overrides the detection (`detect_format`)."""
    r = read_file(path, sensor, fmt=fmt)
    return r.events, r.sensor


# A second suffix picks the variant an extension alone cannot: x.evt2.raw, x.seconds.txt.
_BY_TWO_EXT = {(".evt2", ".raw"): "evt2", (".evt3", ".raw"): "evt3",
               (".seconds", ".txt"): "txt-seconds"}


def write_format(path) -> str:
    """The format `write_events` picks for `path` without `fmt`: by extension (.txt is the
    native text, .raw is EVT3, .aedat is AEDAT 2.0), or by the last two suffixes for the
    variants (`x.evt2.raw`, `x.evt3.raw`, `x.seconds.txt`)."""
    src = os.fspath(path)
    ext = Path(src).suffix.lower()
    two = tuple(s.lower() for s in Path(src).suffixes[-2:])
    if two in _BY_TWO_EXT:
        return _BY_TWO_EXT[two]
    if ext not in _BY_EXT:
        raise EventFileError(f"{src}: unknown event file extension {ext!r} (known: "
                             f"{', '.join(sorted(_BY_EXT))}; or choose fmt: {_known()})",
                             source=src, field="format")
    return _BY_EXT[ext]


def write_events(path, events, sensor_w: int, sensor_h: int, *, fmt=None) -> None:
    """Validate `events` against the sensor and write them in `fmt` (default: by extension,
    `write_format`). Formats without ADVANCE / RESET records refuse streams that hold them
    (one line naming the first such record), and each format refuses values it cannot hold;
    nothing is dropped. The file is written atomically (efgcn.fileio.atomic_write)."""
    src = os.fspath(path)
    name = _format(fmt, src).name if fmt is not None else write_format(path)
    ev = as_events(events, src)
    validate(ev, sensor_w, sensor_h, source=src)
    w, h = int(sensor_w), int(sensor_h)
    if not FORMATS[name].controls and len(ev) and np.any(ev["kind"] != KIND_EVENT):
        i = int(np.argmax(ev["kind"] != KIND_EVENT))
        raise EventFileError(f"{src}: record {i}: field kind: {name} holds only EVENT records "
                             f"(ADVANCE / RESET need evt, txt, npy, npz or hdf5)", source=src,
                             record=i, field="kind")
    if name == "evt":
        write_evt(path, ev, w, h)
    elif name == "txt":
        write_txt(path, ev, w, h)
    elif name == "txt-seconds":
        txt_seconds.write_txt_seconds(path, ev)
    elif name == "dat":
        DF.write_prophesee_dat(path, ev, w, h, DF.DAT_EVENT_CD)
    elif name == "ncaltech-bin":
        DF.write_ncaltech_bin(path, ev)
    elif name == "aedat":
        if (w, h) != DF.DVS128:
            raise EventFileError(f"{src}: field sensor: AEDAT 1/2 holds a DVS128 (128x128) "
                                 f"stream, not {w}x{h}", source=src, field="sensor")
        DF.write_aedat(path, ev)
    elif name == "aedat4":
        aedat4.write_aedat4(path, ev, w, h)
    elif name in ("evt2", "evt3"):
        prophesee_raw.write_raw(path, ev, w, h, name)
    elif name == "npy":
        arrays.write_npy(path, ev)
    elif name == "npz":
        arrays.write_npz(path, ev, w, h)
    elif name == "hdf5":
        hdf5.write_hdf5(path, ev, w, h)
    else:
        raise AssertionError(name)
