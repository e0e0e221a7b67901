"""Per-topic digests of the run logs of every shipped experiment: a refactor's behaviour check.

    python benchmarks/log_digest.py --save /tmp/before.json          # before a change
    python benchmarks/log_digest.py --check /tmp/before.json         # after it: exit 1 on a difference
    python benchmarks/log_digest.py --check before.json experiments/fig4_compliance.yaml

Each experiment is run through the command line as a user runs it (``smctl run SPEC --out DIR``,
with the log written in the run's own process, ``SMCTL_LOG_WRITER=inline``; ``--writer process``
for the writer process), and ``--controller float`` too where ``--float`` is given; a sweep spec is
run with ``smctl sweep --workers 1`` and every point's log is digested. The log is read with
mcap's own reader (not smctl's), and for every topic the script hashes, in file order, each
message's log time and payload: ``sha256`` over ``log_time (8 bytes LE) || len (4 bytes LE) ||
payload``, with the message count beside it. Metadata records are digested too (by name, over
their sorted keys and values), apart from the keys that name versions.

A change that keeps behaviour keeps every topic's digest: this is how the layout work of
issue 10 checked that the MCAP message payloads are byte-identical before and after.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import pathlib
import struct
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: metadata keys that legitimately change between versions of the code
VOLATILE_METADATA = {"versions"}


def digest_file(path) -> dict:
    """{"topics": {topic: [count, sha256]}, "metadata": {name: sha256}} of one MCAP file."""
    from mcap.reader import make_reader

    topics = {}
    meta = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            h = topics.get(channel.topic)
            if h is None:
                h = topics[channel.topic] = [0, hashlib.sha256()]
            h[0] += 1
            h[1].update(struct.pack("<QI", message.log_time, len(message.data)))
            h[1].update(message.data)
        f.seek(0)
        for record in make_reader(f).iter_metadata():
            items = sorted((k, v) for k, v in record.metadata.items() if k not in VOLATILE_METADATA)
            meta[record.name] = hashlib.sha256(json.dumps(items).encode()).hexdigest()
    return {"topics": {t: [n, h.hexdigest()] for t, (n, h) in sorted(topics.items())}, "metadata": meta}


def _is_sweep(spec: pathlib.Path) -> bool:
    import yaml

    data = yaml.safe_load(spec.read_text())
    return isinstance(data, dict) and "base" in data and "duration" not in data


def _smctl(args, writer):
    env = dict(os.environ, SMCTL_LOG_WRITER=writer)
    out = subprocess.run([sys.executable, "-m", "smctl.cli", *args], cwd=ROOT, env=env, capture_output=True,
                         text=True)
    if out.returncode not in (0, 1):  # 1: an assertion failed; the log is still the log
        raise RuntimeError(f"smctl {' '.join(args)} exited {out.returncode}:\n{out.stderr[-2000:]}")


_LIBRARY_RUN = """
import pathlib, sys
sys.path.insert(0, {root!r})
from smctl.experiment import prepare
from smctl.sim.loop import run
spec, text, res = prepare(pathlib.Path({spec!r}), {controller!r})
run(res, pathlib.Path({out!r}), text, progress=False, writer={writer!r})
"""


def digest_spec(spec: pathlib.Path, controller=None, writer="inline", library=False) -> dict:
    """{log name: digest} of one spec's run (a sweep: one entry per point)."""
    with tempfile.TemporaryDirectory() as d:
        out = pathlib.Path(d) / "out"
        if library and not _is_sweep(spec):  # the run function itself, without the command line
            mcap = pathlib.Path(d) / "run.mcap"
            code = _LIBRARY_RUN.format(root=str(ROOT), spec=str(spec.resolve()), controller=controller,
                                       out=str(mcap), writer=writer)
            subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True)
            return {"run": digest_file(mcap)}
        if _is_sweep(spec):
            args = ["sweep", str(spec), "--workers", "1", "--out", str(out)]
            if controller:
                return {}
            _smctl(args, writer)
            return {p.parent.name: digest_file(p) for p in sorted(out.rglob("run.mcap"))}
        args = ["run", str(spec), "--out", str(out)]
        if controller:
            args += ["--controller", controller]
        _smctl(args, writer)
        return {"run": digest_file(out / "run.mcap")}


def collect(specs, with_float=False, writer="inline", library=False) -> dict:
    result = {}
    for spec in specs:
        rel = str(spec.resolve().relative_to(ROOT)) if spec.resolve().is_relative_to(ROOT) else str(spec)
        for controller in (None, "float") if with_float else (None,):
            key = rel + (f" --controller {controller}" if controller else "")
            logs = digest_spec(spec, controller, writer, library)
            if logs:
                result[key] = logs
                print(f"{key}: {sum(len(v['topics']) for v in logs.values())} topics in {len(logs)} log(s)",
                      file=sys.stderr, flush=True)
    return result


def compare(before: dict, after: dict) -> list:
    """Differences, as lines (empty: the same)."""
    lines = []
    for key in sorted(set(before) & set(after)):
        for log in sorted(set(before[key]) | set(after[key])):
            a, b = before[key].get(log), after[key].get(log)
            if a is None or b is None:
                lines.append(f"{key} [{log}]: only {'after' if a is None else 'before'}")
                continue
            for section in ("topics", "metadata"):
                for name in sorted(set(a[section]) | set(b[section])):
                    if a[section].get(name) != b[section].get(name):
                        lines.append(f"{key} [{log}] {section} {name}: {a[section].get(name)} -> "
                                     f"{b[section].get(name)}")
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("specs", nargs="*", type=pathlib.Path, help="default: every experiments/*.yaml")
    ap.add_argument("--save", type=pathlib.Path, help="write the digests to this JSON file")
    ap.add_argument("--check", type=pathlib.Path, help="compare with digests saved earlier (exit 1 if they differ)")
    ap.add_argument("--float", action="store_true", help="also every experiment with --controller float")
    ap.add_argument("--writer", choices=("inline", "process"), default="inline")
    ap.add_argument("--library", action="store_true",
                    help="run experiments through smctl.sim.loop.run instead of the command line (sweeps still "
                         "go through the command line)")
    args = ap.parse_args(argv)
    specs = args.specs or sorted((ROOT / "experiments").glob("*.yaml"))
    result = collect(specs, args.float, args.writer, args.library)
    if args.save:
        args.save.write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")
    if args.check:
        before = json.loads(args.check.read_text())
        missing = sorted(set(result) - set(before))
        diffs = compare(before, result)
        for line in diffs:
            print(line)
        n_topics = sum(len(log["topics"]) for k in result if k in before for log in result[k].values())
        print(f"{len(set(result) & set(before))} runs compared, {n_topics} topics: "
              f"{'identical' if not diffs else f'{len(diffs)} difference(s)'}"
              + (f"; not in the saved digests: {', '.join(missing)}" if missing else ""))
        return 1 if diffs else 0
    if not args.save:
        json.dump(result, sys.stdout, indent=1, sort_keys=True)
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
