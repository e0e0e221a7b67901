"""The progress bars of long work on the terminal (stderr): what :mod:`smctl._progress` reports, drawn
with rich. :func:`smctl.cli.main` hands :func:`terminal_bar` to the library when stderr is a
terminal; otherwise nothing is drawn (a pipe or a file gets no bar). The bars are transient: they go
away when the work is over, leaving the command's own output."""

from __future__ import annotations

import threading

_lock = threading.Lock()
_live = None  # the one rich Progress showing every open bar, while one is open
_open = 0


class _Bar:
    def __init__(self, label, total, unit):
        global _live, _open
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        self.unit, self.total = unit, total
        with _lock:
            if _live is None:
                _live = Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.fields[count]}"),
                                 TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn(),
                                 console=Console(stderr=True), transient=True, auto_refresh=False)
                _live.start()
            self._live = _live
            self._task = _live.add_task(label, total=total, count=self._count(0))
            _open += 1

    def _count(self, done):
        if self.unit == "bytes":
            return f"{done / 1e6:.1f}/{self.total / 1e6:.1f} MB"
        return f"{done}/{self.total}{' ' + self.unit if self.unit else ''}"

    def update(self, done):
        self._live.update(self._task, completed=done, count=self._count(done))
        self._live.refresh()

    def close(self):
        global _live, _open
        with _lock:
            self._live.remove_task(self._task)
            _open -= 1
            if _open == 0 and _live is not None:
                _live.stop()
                _live = None


def terminal_bar(label: str, total: int, unit: str):
    """A bar for :func:`smctl._progress.set_sink`: ``update(done)``, ``close()``."""
    return _Bar(label, total, unit)
