"""Old home of the run-log writer and reader: a re-export shim (to be removed).

Everything moved, by concern:

* :class:`McapLogger`: :mod:`smctl.runlog.logger`;
* :class:`RunLog`, :func:`open_run`, :class:`RunLogError`: :mod:`smctl.runlog.mcap.reader`;
* the lean writer and the flush-through stream: :mod:`smctl.runlog.mcap.writer`,
  :mod:`smctl.runlog.mcap.stream`;
* the JSON encoders: :mod:`smctl.runlog.mcap._json`.

Nothing in the tree imports this module any more; import from the modules above.
"""

from smctl.runlog.contract import RUN_FILE_NAME
from smctl.runlog.logger import McapLogger
from smctl.runlog.mcap._json import encode_json as _encode_json  # noqa: F401
from smctl.runlog.mcap._json import encode_json_fast
from smctl.runlog.mcap._json import json_default as _json_default  # noqa: F401
from smctl.runlog.mcap._json import orjson_dumps as _orjson_dumps  # noqa: F401
from smctl.runlog.mcap.reader import RunLog, RunLogError, open_run
from smctl.runlog.mcap.stream import FlushThroughFile as _FlushThroughFile  # noqa: F401
from smctl.runlog.mcap.writer import LeanWriter as _LeanWriter  # noqa: F401

__all__ = ["McapLogger", "RunLog", "RunLogError", "open_run", "RUN_FILE_NAME", "encode_json_fast"]
