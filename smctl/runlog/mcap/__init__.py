"""MCAP files of a run: writing, reading, and the dependency internals they lean on.

What is where:

* :mod:`~smctl.runlog.mcap.format`: the MCAP layout constants of the specification (magic,
  opcodes, record headers as ``struct`` formats); no dependency.
* :mod:`~smctl.runlog.mcap._records`: the only module touching mcap's record-level
  internals (``mcap.records``' ``write``/``read``, ``mcap.data_stream``, ``mcap.opcode``);
  record parsing falls back to mcap's public ``StreamReader``.
* :mod:`~smctl.runlog.mcap._json`: the only module touching CPython's private JSON
  accelerators (``json.encoder.c_make_encoder``, ``json.scanner.c_make_scanner``) and orjson;
  falls back to ``json.dumps``/``json.loads``.
* :mod:`~smctl.runlog.mcap.stream`: the flush-through output stream.
* :mod:`~smctl.runlog.mcap.writer`: the lean chunk writer (byte for byte mcap's ``Writer``),
  and which writer a logger gets (:data:`~smctl.runlog.mcap.writer.ChunkWriter`).
* :mod:`~smctl.runlog.mcap.public_writer`: the same interface over mcap's public ``Writer``
  (the fallback).
* :mod:`~smctl.runlog.mcap.chunks`: chunk and record-area parsing for the reader.
* :mod:`~smctl.runlog.mcap.reader`: :class:`RunLog`, :func:`open_run`, :class:`RunLogError`.

The logger a run writes with is :class:`smctl.runlog.logger.McapLogger`.

Each module with a fallback picks its implementation once, at import; setting the environment
variable ``SMCTL_RUNLOG_PUBLIC_API=1`` makes all of them pick the public one (a check that the
fallbacks work, e.g. a test suite run under it).
"""
