"""The writers' output stream: every ``write`` goes straight to the OS (no dependency).

A normal ``open(path, "wb")`` would keep writes that fit in its 8 KiB buffer in Python, so a
SIGKILL could lose finished chunks and the run-start records.  The writers only write at record
boundaries (never per message: the open chunk lives in memory), so writing through costs a few
``write(2)`` calls per chunk, and whatever a writer has emitted is in the kernel.  No fsync: this
is about process death, not power loss.
"""

from __future__ import annotations

import os
from typing import Union


class FlushThroughFile:
    """Write-only stream for the writers (and :class:`mcap.writer.Writer`): every write reaches the OS.

    It is deliberately *not* an ``io.RawIOBase``: mcap's writer would wrap one in a
    ``BufferedWriter`` again.  ``tell`` is answered from a counter (no lseek).
    """

    __slots__ = ("_raw", "_pos")

    def __init__(self, path: Union[str, os.PathLike]):
        self._raw = open(path, "wb", buffering=0)
        self._pos = 0

    def write(self, data) -> int:
        n = len(data)
        if n:
            view = memoryview(data)
            done = self._raw.write(view)
            while done < n:  # short writes: disk full, signals
                done += self._raw.write(view[done:])
            self._pos += n
        return n

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:  # nothing is buffered here
        pass

    def close(self) -> None:
        self._raw.close()

    @property
    def closed(self) -> bool:
        return self._raw.closed
