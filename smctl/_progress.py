"""Progress of long work, reported by the library and drawn by whoever listens (the command line, on a
terminal).

A stage that does long work (the tick loop, reading a log) opens a :func:`task` with its total and
reports what it has done (:meth:`Task.update`, or a ``poll`` function that a watcher thread calls).
Nothing is drawn unless a *sink* is set (:func:`set_sink`; ``smctl.cli.main`` sets one when stderr
is a terminal) and only in the process that set it (a sweep's workers are forked from the command
line's process). Then every :data:`POLL_S` seconds the task looks at how far the work is and opens a
bar once the work has run :data:`AFTER_S` seconds and is expected to take at least :data:`LONG_S`
in all (projected from the share done so far; work that has reported nothing yet counts as long):
work of a few seconds gets a bar, short work never flashes one. Whatever the work's size in ticks or
bytes, its expected duration decides.

Without a sink a task costs an attribute write per report: no thread, no import.
"""

from __future__ import annotations

import os
import threading
import time
from typing import Callable, Optional

AFTER_S = 1.0  # s: no bar before the work has run this long
LONG_S = 2.0  # s: ... and then only if the whole of it is expected to take at least this long
POLL_S = 0.25  # s between two looks at the work (and two redraws of its bar)

#: ``sink(label, total, unit)`` -> a bar with ``update(done)`` and ``close()`` (or None: no bar)
_sink: Optional[Callable] = None
_pid: Optional[int] = None  # the process that set the sink


def set_sink(sink: Optional[Callable]) -> None:
    """Draw the progress of long work in this process with ``sink(label, total, unit)`` (None: stop)."""
    global _sink, _pid
    _sink, _pid = sink, os.getpid()


class Task:
    """One piece of long work of ``total`` units (ticks, bytes); a context manager that closes it.

    Work that reports often calls :meth:`update`, which also decides on and redraws the bar; work that
    reports rarely gives ``poll`` (how far it is), which a watcher thread asks every :data:`POLL_S`."""

    __slots__ = ("label", "total", "unit", "done", "_poll", "_sink", "_stop", "_thread", "_bar", "_t0",
                 "_next", "_shown")

    def __init__(self, label: str, total: int, unit: str = "", poll: Optional[Callable[[], int]] = None):
        self.label, self.total, self.unit = label, total, unit
        self.done = 0
        self._poll = poll
        self._bar = None
        self._thread = None
        self._shown = 0
        self._sink = _sink if (_sink is not None and _pid == os.getpid() and total > 0) else None
        if self._sink is not None:
            self._t0 = time.monotonic()
            self._next = self._t0 + AFTER_S  # the next look at the work
            if poll is not None:
                self._stop = threading.Event()
                self._thread = threading.Thread(target=self._watch, name="smctl-progress", daemon=True)
                self._thread.start()

    def update(self, done: int) -> None:
        """The work has done ``done`` of ``total`` units."""
        self.done = done
        if self._sink is not None and self._thread is None:
            now = time.monotonic()
            if now >= self._next:
                self._next = now + POLL_S
                self._look(done, now)

    def _look(self, done, now) -> None:
        """Open the bar if the work is long (see the module's docstring); redraw it."""
        done = max(self._shown, min(int(done), self.total))  # (a count read mid-hand-over may step back)
        try:
            if self._bar is None:
                elapsed = now - self._t0
                if elapsed < AFTER_S or (done and elapsed * self.total / done < LONG_S):
                    return
                self._bar = self._sink(self.label, self.total, self.unit)
                if self._bar is None:
                    self._sink = None
                    return
            self._shown = done
            self._bar.update(done)
        except Exception:  # drawing is never worth failing the work for
            self._sink = None

    def _watch(self) -> None:
        while not self._stop.wait(POLL_S) and self._sink is not None:
            self._look(self._poll(), time.monotonic())

    def close(self) -> None:
        """The work is over (done or not): stop watching, take the bar away."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            self._thread = None
        self._sink = None
        if self._bar is not None:
            bar, self._bar = self._bar, None
            try:
                bar.close()
            except Exception:
                pass

    def __enter__(self) -> "Task":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def task(label: str, total: int, unit: str = "", poll: Optional[Callable[[], int]] = None) -> Task:
    """Open a :class:`Task` (see the module's docstring): ``with task("reading x", n, "bytes") as t: ...``."""
    return Task(label, total, unit, poll)
