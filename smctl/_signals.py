"""Ctrl-C (SIGINT) held or ignored for a block: used where an interruption would leave something half
done (a batch half through a pipe, a record chunk half handed to the metrics, the end of a run)."""

from __future__ import annotations

import contextlib
import signal
import threading


@contextlib.contextmanager
def sigint_held(deliver=True):
    """Hold Ctrl-C (SIGINT) for the block and deliver it right after, to its own handler (or, with
    ``deliver=False``, drop it).

    A signal's exception can come after any call; inside a pipe write or a wait for an answer it
    would leave half a message, or an answer for a later call. In the main thread the handler is
    swapped for one that only notes the signal; elsewhere no handler runs (Python runs signal
    handlers in the main thread only), so nothing needs holding. Blocks nest: an inner block hands a
    signal it held to the outer one's handler.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.SIG_DFL if old is None else old)  # (None: set outside Python)
        if caught and deliver:
            signal.raise_signal(signal.SIGINT)  # now the run's own handler (Ctrl-C: KeyboardInterrupt)


def sigint_ignored():
    """Ctrl-C has no effect in the block (a run finishing its log and metrics: it is complete)."""
    return sigint_held(deliver=False)
