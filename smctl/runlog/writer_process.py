"""A run log written by a second process: the run hands over values, the writer encodes.

Encoding the log is about half of a run's work (JSON of every CAN frame and its decoded
signals, the axis messages, zstd, the file), and none of it feeds back into the simulation. On a
machine with two cores :class:`ProcessLog` moves it to a forked writer process. It has the
interface of :class:`~smctl.runlog.logger.McapLogger` that runs use (``channel``, ``writer_for``,
``pair_writer``, ``records_writer``, ``bind``, ``log``, ``log_bytes``, ``metadata``, ``attachment``,
``close``); every call becomes an operation in a batch, and full batches go to the writer through
a pipe. The writer holds an ordinary ``McapLogger`` and applies the operations in the order they
were made, so the file is byte for byte the one the run would have written itself
(``tests/test_logproc.py`` compares them).

- Hot calls (the writers, bound methods) return at once; ``channel`` waits for the writer's answer
  (the id, or what ``McapLogger.channel`` raised). An error in the writer (a full disk, a bad
  argument) is raised in the run at a later batch hand-over, or by ``close``, as the exception
  the writer got; the operations after the failing one are not applied.
- The hot calls' values must be plain (int, float, bool, str, bytes, None, and tuples of them):
  such batches go as one ``marshal`` string, which is twice as fast as pickle; a batch holding
  a generic call (``log``, ``metadata``, a registration) goes as a pickle, whatever its values.
- ``close`` hands over the rest, waits for the writer to finish the file and reaps it.
- Ctrl-C: a batch hand-over and a call waiting for its answer finish first (the signal is held
  and delivered right after), so the pipe never carries half a batch and no answer is left for a
  later call. The writer ignores SIGINT, SIGTERM and SIGHUP: the run finishes its log as before.
  When the run dies without closing (SIGKILL, or an interpreter exit without ``close``), its end of
  the pipe closes and the writer applies everything it received and finishes the file. What the
  run had not handed over (at most one batch, :attr:`ProcessLog.BATCH` operations) is lost then.
  If both processes are killed, the open chunk, the batch the writer was applying, and whatever
  the pipe held are lost.
- Full batches block the run while the writer is behind (the pipe is the buffer): memory stays
  bounded.

:func:`open_log` picks this logger when a second CPU is there to run it and the caller may fork a
child (one thread, not a daemonic pool worker), and the in-process ``McapLogger`` otherwise.
"""

from __future__ import annotations

import marshal
import multiprocessing
import multiprocessing.util
import os
import pathlib
import pickle
import signal
import threading
import weakref

from smctl._signals import sigint_held, sigint_ignored  # noqa: F401  (sigint_ignored: for the run)

from smctl.runlog.logger import McapLogger

_OPEN = weakref.WeakSet()  # this process's open ProcessLogs (their pipe ends are closed in a new writer)

# fixed operations; handlers registered later take the next numbers
_REG, _CALL, _CLOSE = 0, 1, 2
_FIRST_HANDLER = 3


def can_fork_writer() -> bool:
    """A second CPU for the writer, and a process that may fork one: not a daemonic pool worker,
    and no other thread (a fork copies only the calling thread, with whatever locks the others held)."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (not Linux)
        cpus = os.cpu_count() or 1
    return (cpus >= 2 and "fork" in multiprocessing.get_all_start_methods()
            and not multiprocessing.current_process().daemon and threading.active_count() == 1)


_sigint_held = sigint_held  # (the name this module's code uses)


WRITERS = ("auto", "process", "inline")
#: the environment variable with which a user of ``smctl run`` chooses the writer (smctl.cli)
WRITER_ENV = "SMCTL_LOG_WRITER"


def open_log(path, chunk_size=64 * 1024, writer="auto", **kwargs):
    """A run's logger for ``path``: ``writer`` "process" (:class:`ProcessLog`), "inline"
    (:class:`McapLogger`), or "auto" (the process where :func:`can_fork_writer`)."""
    if writer not in WRITERS:
        raise ValueError(f"log writer must be one of {WRITERS}, got {writer!r}")
    if writer == "process" or (writer == "auto" and can_fork_writer()):
        return ProcessLog(path, chunk_size=chunk_size, **kwargs)
    return McapLogger(path, chunk_size=chunk_size, **kwargs)


class ProcessLog:
    """:class:`McapLogger`'s interface; the logger itself runs in a forked writer process."""

    #: operations per batch handed to the writer (Fig. 4: ~5 per 1 ms tick). Smaller batches cost
    #: more hand-overs; larger ones keep the writer busier after the run ends (Fig. 4: 2048 took
    #: 30 ms to close against 10-17 ms at 1024 and 256-512 were slower overall)
    BATCH = 1024

    def __init__(self, path, **kwargs):
        self.path = pathlib.Path(path)
        self._buf = []
        self._plain = True  # the batch holds hot calls only (marshal; see the module's docstring)
        self._ops = _FIRST_HANDLER
        self._closed = False
        self._failed = None  # the writer's error, once raised here
        self._fixed = {}  # McapLogger method name -> its queued call
        self._finalizer = None
        ctx = multiprocessing.get_context("fork")
        self._conn, child = ctx.Pipe(duplex=True)
        self._proc = ctx.Process(target=_serve, args=(child, self._conn, str(path), kwargs),
                                 name="smctl-log-writer")
        try:
            with _sigint_held():  # (the writer ignores SIGINT from its start; until then the held handler)
                self._proc.start()
                child.close()
                _OPEN.add(self)
                # at an interpreter exit without close(): close the pipe before multiprocessing joins
                # its children, so that the writer finishes the file and the exit does not wait forever
                self._finalizer = multiprocessing.util.Finalize(self, _close_quietly, args=(self._conn,),
                                                                exitpriority=10)
            self._sync("opened")  # the writer's McapLogger exists (or its error is raised here)
        except BaseException:
            child.close()
            self._shut()
            raise

    # -- plumbing -----------------------------------------------------------------------

    def _flush(self, poll=True):
        """Hand the batch over; raise the writer's error if it sent one."""
        if self._failed is not None:
            self._buf.clear()
            raise self._failed
        if self._closed:
            self._buf.clear()
            self._check_open()
        buf = self._buf
        if buf:
            data = None
            if self._plain:
                try:
                    data = b"M" + marshal.dumps(buf)
                except ValueError:  # not plain after all
                    pass
            if data is None:
                data = b"P" + pickle.dumps(buf, protocol=pickle.HIGHEST_PROTOCOL)
            with _sigint_held():
                buf.clear()
                self._plain = True
                try:
                    self._conn.send_bytes(data)
                except OSError:  # BrokenPipeError and the like: the writer is gone
                    self._writer_died()
        if poll and self._conn.poll():  # unasked, the writer speaks only to say it failed
            with _sigint_held():
                self._answer()

    def _answer(self):
        try:
            kind, value = self._conn.recv()
        except (EOFError, OSError):
            self._writer_died()
        except Exception as e:  # noqa: BLE001 (an answer that cannot be read back)
            kind, value = "error", RuntimeError(f"the log writer of {self.path} sent an unreadable answer: {e}")
        if kind == "error":  # the writer failed: every later call raises it too
            self._failed = value
            raise value
        if kind == "raise":  # the call raised (McapLogger.channel's ValueError): the writer goes on
            raise value
        return value

    def _writer_died(self):
        self._proc.join(5)
        self._failed = RuntimeError(f"the log writer of {self.path} stopped (exit code {self._proc.exitcode})")
        raise self._failed

    def _sync(self, name, *args):
        """Hand over the batch and ``name(*args)`` on the writer's logger; its result."""
        self._check_open()
        self._buf.append((_CALL, (name, args)))
        self._plain = False
        with _sigint_held():  # the answer is read by this call, whatever comes
            self._flush(poll=False)
            return self._answer()

    def _register(self, kind, name, args=()):
        """A new operation number, and its handler in the writer: ``kind`` "call" is the result of
        the logger's ``name(*args)``; "method" its method ``name``; "object" the object
        ``name(logger, *args)`` (numbered, not a handler); "of" the method ``name`` of object ``args``."""
        op = self._ops
        self._ops += 1
        self._buf.append((_REG, (op, kind, name, args)))
        self._plain = False
        return op

    def _hot(self, op):
        """``f(*args)``: the operation ``op`` with these arguments, queued."""
        buf = self._buf
        append = buf.append
        limit = self.BATCH
        flush = self._flush

        def call(*args):
            append((op, args))
            if len(buf) >= limit:
                flush()

        return call

    def _check_open(self):
        if self._closed:
            raise ValueError(f"McapLogger for {self.path} is closed")

    def _queued(self, name):
        """The queued call of the logger's method ``name`` (generic values: the batch is pickled)."""
        f = self._fixed.get(name)
        if f is None:
            f = self._fixed[name] = self._hot(self._register("method", name))
        self._plain = False
        return f

    # -- McapLogger's interface ---------------------------------------------------------------

    def channel(self, topic, schema_name, json_schema):
        return self._sync("channel", topic, schema_name, json_schema)

    def writer_for(self, channel_id):
        return self._hot(self._register("call", "writer_for", (channel_id,)))

    def pair_writer(self, channel_a, channel_b):
        return self._hot(self._register("call", "pair_writer", (channel_a, channel_b)))

    def records_writer(self, layout):
        return self._hot(self._register("call", "records_writer", (tuple((c, tuple(k)) for c, k in layout),)))

    def bind(self, factory, args, methods, results=()):
        obj = self._register("object", factory, tuple(args))
        hot = tuple(self._hot(self._register("of", name, obj)) for name in methods)
        return hot + tuple(self._result_call(obj, name) for name in results)

    def _result_call(self, obj, name):
        def call(*args):
            return self._sync((obj, name), *args)

        return call

    def log(self, channel_id, log_time_ns, msg):
        self._check_open()
        self._queued("log")(channel_id, log_time_ns, msg)

    def log_bytes(self, channel_id, log_time_ns, payload):
        self._check_open()
        self._queued("log_bytes")(channel_id, log_time_ns, bytes(payload))

    def metadata(self, name, data):
        self._check_open()
        self._queued("metadata")(name, dict(data))

    def attachment(self, name, media_type, data, log_time_ns=0):
        self._check_open()
        self._queued("attachment")(name, media_type, bytes(data), log_time_ns)

    def close(self):
        """Hand over the rest, have the writer finish the file, and reap it; idempotent. An error
        of the writer not raised before is raised here."""
        if self._closed:
            return
        try:
            if self._failed is None:
                self._buf.append((_CLOSE, ()))
                with _sigint_held():
                    self._flush(poll=False)
                    self._answer()
        finally:
            self._shut()

    def _shut(self):
        self._closed = True
        _OPEN.discard(self)
        if self._finalizer is not None:
            self._finalizer.cancel()
        try:
            self._conn.close()
        finally:
            if self._proc.pid is not None:  # (started)
                self._proc.join(60)
                if self._proc.exitcode is None:  # pragma: no cover (a writer that does not finish)
                    self._proc.kill()
                    self._proc.join()
                    raise RuntimeError(f"the log writer of {self.path} did not finish the file in 60 s; killed")

    @property
    def closed(self):
        return self._closed

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _serve(conn, parent_end, path, kwargs):
    """The writer: apply the batches to a McapLogger until close or the end of the pipe."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_IGN)
    parent_end.close()  # or the pipe would never end when the run dies
    for other in list(_OPEN):  # other runs' pipe ends, inherited by the fork
        try:
            other._conn.close()
        except OSError:  # pragma: no cover
            pass
    log = None
    error = None
    handlers = [None] * _FIRST_HANDLER  # by operation number (a bound object's number: None)
    objects = {}
    try:
        log = McapLogger(path, **kwargs)
    except Exception as e:  # noqa: BLE001 (raised in the run)
        error = e
    done = False
    while not done:
        try:
            data = conn.recv_bytes()
            batch = (marshal.loads if data[0] == 77 else pickle.loads)(memoryview(data)[1:])
        except Exception:  # noqa: BLE001 (EOF: the run is gone; or an unreadable batch)
            break  # finish the file with what came
        for op, args in batch:
            if op >= _FIRST_HANDLER:  # the common case: a registered operation
                if error is None:
                    try:
                        handlers[op](*args)
                    except Exception as e:  # noqa: BLE001
                        error = e
                        _reply(conn, "error", e)
                continue  # (after a failure: drained, not applied)
            if op == _CLOSE:
                done = True
                break
            if op == _CALL:
                name, a = args
                if error is not None:
                    _reply(conn, "error", error)
                    continue
                try:
                    if name == "opened":
                        value = None
                    elif name.__class__ is tuple:  # a bound object's method
                        value = getattr(objects[name[0]], name[1])(*a)
                    else:
                        value = getattr(log, name)(*a)
                    _reply(conn, "ok", value)
                except Exception as e:  # noqa: BLE001 (raised in the run, as McapLogger would)
                    _reply(conn, "raise", e)
                continue
            if error is not None:
                continue
            try:  # _REG
                num, kind, name, a = args
                handlers.append(None)  # numbers come in order: this is handlers[num]
                if kind == "call":
                    handlers[num] = getattr(log, name)(*a)
                elif kind == "method":
                    handlers[num] = getattr(log, name)
                elif kind == "object":
                    objects[num] = name(log, *a)
                else:
                    handlers[num] = getattr(objects[a], name)
            except Exception as e:  # noqa: BLE001
                error = e
                _reply(conn, "error", e)
    if log is not None:
        try:
            log.close()
        except Exception as e:  # noqa: BLE001
            if error is None:
                error = e
    if done:
        _reply(conn, "error" if error is not None else "ok", error)
    conn.close()


def _close_quietly(conn):
    try:
        conn.close()
    except OSError:  # pragma: no cover
        pass


def _reply(conn, kind, value):
    try:
        conn.send((kind, value))
    except (pickle.PicklingError, TypeError, AttributeError):
        conn.send((kind, RuntimeError(f"{type(value).__name__}: {value}")))
    except OSError:
        pass
