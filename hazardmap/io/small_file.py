"""Reading a small text input that someone else wrote (a workflow file), with a bound.

:func:`read_small_file` reads a regular file of at most a given number of bytes. It opens
without blocking (a FIFO named as a workflow would otherwise wait for a writer forever),
checks on the open descriptor that it is a regular file (no device such as ``/dev/zero``,
which never ends, no FIFO or socket), and reads at most one byte past the bound, so a
huge file is refused without being read into memory. Standard library only: the command
line peeks at a workflow with it before the rest of the stack is imported.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

#: The largest workflow file read (bytes). Workflows are a few kB (the bundled ones are
#: 0.4-2.3 kB); a time series lives in its NetCDF/Zarr file, not in the workflow.
MAX_WORKFLOW_BYTES = 1 << 20


class NotRegularFileError(OSError):
    """The path names a FIFO, a device, a socket or a directory, not a regular file."""


class FileTooLargeError(ValueError):
    """The file has more bytes than the bound."""


def read_small_file(path: Path, limit: int) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them.

    Raises:
        FileNotFoundError, PermissionError, OSError: as ``open`` does.
        NotRegularFileError: ``path`` is not a regular file (read nothing).
        FileTooLargeError: the file holds more than ``limit`` bytes (read ``limit + 1``).
    """
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = "a directory" if stat.S_ISDIR(mode) else "a FIFO, device or socket"
            raise NotRegularFileError(f"{path} is {kind}, not a regular file")
        chunks: list[bytes] = []
        left = limit + 1
        while left > 0 and (chunk := os.read(fd, min(left, 1 << 16))):
            chunks.append(chunk)
            left -= len(chunk)
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > limit:
        raise FileTooLargeError(f"{path} holds more than {limit} bytes")
    return data
