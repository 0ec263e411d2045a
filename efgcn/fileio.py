"""Writing files whole or not at all: `atomic_write(path, data_or_writer)`.

Every writer of the project goes through it, so all of them share one behaviour:

* missing parent folders are created;
* the data go to a hidden temporary file in the target's folder, which then replaces the
  target with `os.replace` (a reader never sees a half-written file; a failed write leaves
  the old file as it was and no temporary file behind);
* the new file gets normal permissions: an existing file's mode is kept, a new file gets
  0666 & ~umask (0644 under the usual umask 022), not mkstemp's 0600;
* a path that is a symlink is resolved first, so the symlink's *target* is replaced and the
  link stays a link (writing `latest.evt -> runs/7.evt` rewrites `runs/7.evt`);
* an OSError names the user's path, never the temporary file.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable, Union

Writer = Callable   # writer(file object), or writer(temporary path) with to_path=True


def _umask() -> int:
    try:                      # Linux says it without changing it (no window for other threads)
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)    # elsewhere the only way to read it is to set it and put it back
    os.umask(mask)
    return mask


def atomic_write(path, data_or_writer: Union[bytes, bytearray, memoryview, str, Writer], *,
                 to_path: bool = False) -> Path:
    """Write `path` atomically. `data_or_writer` is the bytes (or text, written as UTF-8) or a
    callable: `writer(f)` gets the open binary temporary file; with `to_path=True`,
    `writer(tmp)` gets the temporary file's path instead (for libraries that open files by
    name; the file exists, empty, when it is called). Returns the path written (the symlink's
    target when `path` is a symlink)."""
    user = os.fspath(path)
    target = Path(os.path.realpath(user))
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        try:
            mode = target.stat().st_mode & 0o7777
        except FileNotFoundError:
            mode = 0o666 & ~_umask()
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, user) from None
    try:
        with os.fdopen(fd, "wb") as f:
            if callable(data_or_writer):
                if not to_path:
                    data_or_writer(f)
            else:
                data = data_or_writer
                f.write(data.encode() if isinstance(data, str) else data)
        if callable(data_or_writer) and to_path:
            data_or_writer(tmp)
        os.chmod(tmp, mode)
        os.replace(tmp, target)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError) and exc.filename in (tmp, None, os.fspath(target)):
            raise OSError(exc.errno, exc.strerror, user) from None    # the user's name
        raise
    return target
