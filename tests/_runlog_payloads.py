"""A real run of a spec in this process, its log read back with mcap's own reader (the contract tests)."""

from __future__ import annotations

import pathlib

from mcap.reader import make_reader

ROOT = pathlib.Path(__file__).resolve().parents[1]


def run_payloads(spec_name, out_dir) -> dict:
    """{topic: [(log_time, payload bytes), ...] in file order} of ``smctl run`` of ``spec_name``
    through :func:`smctl.sim.loop.run` (log written in this process)."""
    from smctl.experiment import prepare
    from smctl.sim import loop as runner

    spec, text, res = prepare(ROOT / "experiments" / spec_name)
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result = runner.run(res, out / "run.mcap", text, progress=False, writer="inline")
    assert result.status == "ok", result.message
    topics = {}
    with open(out / "run.mcap", "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            topics.setdefault(channel.topic, []).append((message.log_time, bytes(message.data)))
    return topics
