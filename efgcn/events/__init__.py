"""Event streams in memory and on disk (see docs/event-format.md).

In memory a stream is a numpy structured array of `EVENT_DTYPE` records (t, x, y, p, kind):
EVENT records, ADVANCE records (time advances to t, no event) and RESET records (context
reset). On disk: the native `.evt` (binary) and `.txt` forms hold exactly the same records;
the registry (`read_events`, `write_events`, `detect_format`, `FORMATS`) reads and writes
every other format users record in (Prophesee DAT / EVT2 / EVT3, AEDAT 1-2 and 4, N-Caltech
.bin, `t x y p` seconds text, numpy, HDF5).

Every reader validates (`validate`): the first problem, by position, raises `EventFileError`
naming the file, the line or record and the field. Nothing is dropped or clipped.

Modules: records (dtype, constructors, sensor, summary), validate, evt, txt, txt_seconds,
dataset_formats (.dat, .bin, AEDAT 1/2), prophesee_raw (EVT2/EVT3), aedat4, arrays (.npy,
.npz), hdf5, registry, bench; optional (the `formats` extra's imports) and faery_io.
"""
from efgcn.events.records import (EVENT_DTYPE, EVT_HEADER, EVT_HEADER_SIZE, EVT_MAGIC,
                                  EVT_RECORD_DTYPE, EVT_VERSION, KIND_ADVANCE, KIND_EVENT,
                                  KIND_NAMES, KIND_RESET, MAX_SENSOR, T_MAX, EventFileError,
                                  advance, as_events, concat, make_events, parse_sensor, reset,
                                  summary)
from efgcn.events.validate import validate
from efgcn.events.evt import read_evt, write_evt
from efgcn.events.txt import read_txt, write_txt
from efgcn.events.registry import (FORMATS, EventFile, Format, detect_format, read_events,
                                   read_file, write_events, write_format)
from efgcn.events.bench import bench_io

__all__ = [
    "EVENT_DTYPE", "EVT_RECORD_DTYPE", "EVT_MAGIC", "EVT_VERSION", "EVT_HEADER", "EVT_HEADER_SIZE",
    "KIND_EVENT", "KIND_ADVANCE", "KIND_RESET", "KIND_NAMES", "MAX_SENSOR", "T_MAX",
    "EventFileError", "make_events", "advance", "reset", "concat", "as_events", "validate",
    "write_evt", "read_evt", "write_txt", "read_txt", "read_events", "write_events",
    "read_file", "EventFile", "detect_format", "write_format", "FORMATS", "Format",
    "parse_sensor", "summary", "bench_io",
]
