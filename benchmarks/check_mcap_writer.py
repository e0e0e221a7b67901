"""Check that McapLogger writes the same bytes as mcap's own Writer, through both chunk writers.

    python benchmarks/check_mcap_writer.py

McapLogger (smctl.runlog.logger) builds its records itself (a lean message path, through
smctl.runlog.mcap.writer.LeanWriter), or, where mcap's internals are not what that expects,
through smctl.runlog.mcap.public_writer.PublicWriter over mcap's public Writer. This script
replays randomised sequences of logger calls (schemas, channels registered early and late,
messages of many sizes and out-of-order times, metadata and attachments in between, several
chunk sizes and all three compressions; messages through ``log``, ``log_bytes``, ``writer_for``,
``pair_writer`` and ``records_writer``) through McapLogger with each chunk writer and through
``mcap.writer.Writer`` configured as the logger documents, and compares the files byte for byte.
The cases are tests/_contract_cases.py's, as in tests/test_contract_mcap.py (which runs fewer).
Exit status 0 if all are identical.
"""

from __future__ import annotations

import pathlib
import sys
import tempfile

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from _common import ROOT  # noqa: E402

sys.path.insert(0, str(ROOT / "tests"))

import _contract_cases as cases  # noqa: E402

from smctl.runlog.logger import LIBRARY  # noqa: E402
from smctl.runlog.mcap.public_writer import PublicWriter  # noqa: E402
from smctl.runlog.mcap.writer import LeanWriter  # noqa: E402


def main():
    bad = 0
    n = 0
    with tempfile.TemporaryDirectory() as tmp:
        expected = pathlib.Path(tmp) / "mcap.mcap"
        got = pathlib.Path(tmp) / "logger.mcap"
        for seed in range(12):
            ops = cases.script(seed)
            for chunk_size in (1, 700, 4096, 64 * 1024):
                for compression in ("zstd", "lz4", "none"):
                    cases.write_mcap(expected, ops, chunk_size, compression, LIBRARY)
                    want = expected.read_bytes()
                    for cls in (LeanWriter, PublicWriter):
                        cases.write_logger(got, ops, chunk_size, compression, cls)
                        n += 1
                        if got.read_bytes() != want:
                            bad += 1
                            print(f"DIFFERENT: {cls.__name__}, seed {seed}, chunk_size {chunk_size}, {compression}")
    print(f"{n - bad} of {n} files identical to mcap.writer.Writer's")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
