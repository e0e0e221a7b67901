"""MCAP layout constants from the MCAP specification (no dependency, no mcap import).

The magic, the opcodes the writer and the reader handle as plain ints in their hot loops, and
the fixed record headers as ``struct`` formats.  ``PUBLIC_ONLY`` is the switch that makes every
module with a fallback pick the public path (environment ``SMCTL_RUNLOG_PUBLIC_API=1``).
"""

from __future__ import annotations

import os
import struct

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_ATTACHMENT = 0x09
OP_ATTACHMENT_INDEX = 0x0A
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_METADATA_INDEX = 0x0D
OP_SUMMARY_OFFSET = 0x0E
OP_DATA_END = 0x0F

REC = struct.Struct("<BQ")  # opcode, record length
MSG = struct.Struct("<BQHIQ")  # opcode, length, channel id, sequence, log_time
MSG_REC = struct.Struct("<BQHIQQ")  # the same + publish_time: a message record's header
MSG_BODY = struct.Struct("<HIQQ")  # channel id, sequence, log_time, publish_time
MSG_INDEX = struct.Struct("<BQHI")  # opcode, length, channel id, records length
CHUNK_REC = struct.Struct("<BQQQQII")  # opcode, length, start, end, uncompressed size, crc, len(compression)
CHUNK_HDR = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, len(compression)
MSG_DATA = 9 + 2 + 4 + 8 + 8  # payload offset inside a message record
U64 = struct.Struct("<Q")
FOOTER_LEN = 9 + 8 + 8 + 4
T_MAX = 1 << 64  # log times are uint64; exclusive upper bound of "no limit"
U64_MAX = T_MAX - 1

#: every module with a fallback takes its public path (for checking the fallbacks)
PUBLIC_ONLY = os.environ.get("SMCTL_RUNLOG_PUBLIC_API", "") not in ("", "0")


def append_message(buf: bytearray, chunk_index: dict, channel_id: int, log_time: int, data: bytes,
                   sequence: int) -> int:
    """Append one message record to the open chunk ``buf`` and its (log time, offset) to the chunk's
    index of ``channel_id``, as the logger's hot paths do inline; returns the chunk's new length."""
    header = MSG_REC.pack(OP_MESSAGE, 22 + len(data), channel_id, sequence & 0xFFFFFFFF, log_time, log_time)
    index = chunk_index.get(channel_id)
    if index is None:
        index = chunk_index[channel_id] = []
    index += (log_time, len(buf))
    buf += header
    buf += data
    return len(buf)
