"""Writing files atomically: a crash mid-write leaves the old file intact.

Shared by PNG screenshots, save files and replays.
"""

from __future__ import annotations

import os


def atomic_write(dest: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``dest`` via a temporary file and os.replace.

    The temporary file lives in the destination directory because os.replace
    is only atomic within one filesystem.  It is opened with mode 0o666 and
    O_EXCL (rather than tempfile.mkstemp's 0o600) so the result gets the same
    umask-derived permissions as a file written with open().
    """
    directory, base = os.path.split(os.path.abspath(os.fspath(dest)))
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    for _ in range(100):
        temp = os.path.join(directory, f".{base}.{os.urandom(4).hex()}.tmp")
        try:
            fd = os.open(temp, flags, 0o666)
            break
        except FileExistsError:
            continue
    else:
        raise FileExistsError(f"{dest}: could not create a temporary file next to it")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())  # Data must be on disk before the rename makes it visible.
        os.replace(temp, dest)
    except BaseException:
        try:
            os.unlink(temp)
        except OSError:
            pass
        raise
