"""Child process for the SIGKILL test in test_mcaplog.py (not a test module).

Usage: python _mcap_writer_child.py OUT.mcap REPORT_EVERY MAX_MESSAGES

Writes metadata and an attachment, then logs messages continuously with the
default 64 KiB chunks and prints ``logged <n>`` (flushed) after every
REPORT_EVERY messages.  It is meant to be SIGKILLed; reaching MAX_MESSAGES
means the parent failed to kill it.
"""

import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from smctl.runlog.logger import McapLogger  # noqa: E402

SCHEMA = {
    "type": "object",
    "properties": {
        "i": {"type": "integer"},
        "omega": {"type": "number"},
        "tag": {"type": "string"},
        "status": {"type": "string"},
    },
}
METADATA = {"spec": "kill-test", "seed": "7"}
DBC = b'VERSION ""\nBO_ 291 DriveState: 8 Drive\n SG_ omega : 0|16@1- (0.01,0) [-327|327] "rad/s" Host\n'
STEP_NS = 1000


def make_message(i: int) -> dict:
    # large and repetitive on purpose: ~70 messages per 64 KiB chunk, compressed
    # chunk + message index well under 8 KiB, so the loss bound is tight and a
    # writer that left data in an 8 KiB io.BufferedWriter would usually exceed it
    return {"i": i, "omega": (i % 64) * 0.25, "tag": "drive-state-sample", "status": "nominal " * 100}


def main() -> None:
    out, every, limit = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    log = McapLogger(out, chunk_size=64 * 1024)
    log.metadata("run", METADATA)
    log.attachment("drive.dbc", "text/x-dbc", DBC)
    ch = log.channel("/drive/state", "DriveState", SCHEMA)
    print("ready", flush=True)
    for i in range(limit):
        log.log(ch, i * STEP_NS, make_message(i))
        if (i + 1) % every == 0:
            print(f"logged {i + 1}", flush=True)
    print("done", flush=True)
    log.close()


if __name__ == "__main__":
    main()
