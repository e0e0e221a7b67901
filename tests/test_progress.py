"""Progress of long work (issue 11): a bar on a terminal for work that takes more than a few seconds
(runs, long reads), nothing when stderr is not a terminal, and none for short work.

The library reports (:mod:`smctl._progress`); the command line draws (:mod:`smctl.cli.progress`,
only when stderr is a terminal). The end-to-end tests run the console script with stderr on a
pseudo-terminal."""

from __future__ import annotations

import os
import pathlib
import pty
import select
import subprocess
import sys
import threading
import time

import pytest

from smctl import _progress

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXP = ROOT / "experiments"


class FakeBar:
    made = []

    def __init__(self, label, total, unit):
        self.label, self.total, self.unit = label, total, unit
        self.seen = []
        self.closed = False
        FakeBar.made.append(self)

    def update(self, done):
        self.seen.append(done)

    def close(self):
        self.closed = True


@pytest.fixture
def fake_sink(monkeypatch):
    FakeBar.made = []
    monkeypatch.setattr(_progress, "AFTER_S", 0.05)
    monkeypatch.setattr(_progress, "LONG_S", 0.3)
    monkeypatch.setattr(_progress, "POLL_S", 0.01)
    _progress.set_sink(FakeBar)
    yield FakeBar
    _progress.set_sink(None)


def _work(task, total, seconds):
    t0 = time.monotonic()
    while (el := time.monotonic() - t0) < seconds:
        task.update(int(total * el / seconds))
        time.sleep(0.005)
    task.update(total)


def test_long_work_gets_a_bar_that_follows_it(fake_sink):
    with _progress.task("simulating x", 1000) as t:
        _work(t, 1000, 0.5)
    (bar,) = fake_sink.made
    assert bar.label == "simulating x" and bar.total == 1000 and bar.closed
    assert bar.seen and bar.seen == sorted(bar.seen) and 0 < bar.seen[0] < 1000


def test_short_work_gets_none(fake_sink):
    with _progress.task("quick", 1000) as t:
        _work(t, 1000, 0.15)  # over AFTER_S, but it says it ends well before LONG_S
    assert fake_sink.made == []


def test_work_that_reports_nothing_for_a_while_gets_a_bar(fake_sink):
    """A slow run reports its ticks only every 16384 ticks: the bar asks (``poll``) instead."""
    done = {"k": 0}
    with _progress.task("slow", 100, poll=lambda: done["k"]):
        for k in range(1, 41):
            time.sleep(0.01)
            done["k"] = k
    (bar,) = fake_sink.made
    assert bar.closed and max(bar.seen) > 0


def test_no_sink_no_thread_no_bar(monkeypatch):
    monkeypatch.setattr(_progress, "AFTER_S", 0.0)
    monkeypatch.setattr(_progress, "LONG_S", 0.0)
    _progress.set_sink(None)
    n = threading.active_count()
    with _progress.task("x", 10) as t:
        assert threading.active_count() == n
        t.update(5)


def test_a_forked_process_draws_nothing(fake_sink):
    """A sweep's pool workers are forked from the command line's process: only that process draws."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child
        try:
            with _progress.task("child", 100) as t:
                _work(t, 100, 0.4)
            os.write(w, str(len(FakeBar.made)).encode())
        finally:
            os._exit(0)
    os.close(w)
    os.waitpid(pid, 0)
    assert os.read(r, 10) == b"0"
    os.close(r)


# --------------------------------------------------------------------------- end to end, on a terminal


def _script(setup=""):
    return f"import sys; sys.argv[0] = 'smctl'\n{setup}\nfrom smctl.cli import main\nsys.exit(main())"


def run_on_terminal(args, setup="", cwd=ROOT, timeout=180):
    """Run smctl with stderr on a pseudo-terminal: (exit code, stdout, what the terminal showed)."""
    master, slave = pty.openpty()
    env = dict(os.environ, TERM="xterm-256color", COLUMNS="100", LINES="30")
    env.pop("NO_COLOR", None)
    p = subprocess.Popen([sys.executable, "-c", _script(setup), *args], cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                         stdout=subprocess.PIPE, stderr=slave)
    os.close(slave)
    shown = b""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([master], [], [], 0.2)
        if ready:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # the other end is closed
                break
            if not chunk:
                break
            shown += chunk
        elif p.poll() is not None:
            break
    out = p.stdout.read()
    p.wait(timeout=30)
    os.close(master)
    return p.returncode, out.decode(), shown.decode(errors="replace")


def run_piped(args, setup="", cwd=ROOT):
    env = dict(os.environ, TERM="xterm-256color")
    return subprocess.run([sys.executable, "-c", _script(setup), *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=180)


@pytest.mark.slow  # (several seconds of simulation: that is the point)
def test_a_run_of_a_few_seconds_shows_a_bar_on_a_terminal(tmp_path):
    """fig3_cosine: 4000 ticks (far below the 200 000 that used to be needed), several seconds of work."""
    code, out, shown = run_on_terminal(["run", str(EXP / "fig3_cosine.yaml"), "--out", str(tmp_path / "run")],
                                       cwd=tmp_path)
    assert code == 0, (out, shown)
    assert "simulating fig3_cosine" in shown, shown[-2000:]
    assert "fig3_cosine" in out


def test_a_short_run_shows_no_bar_on_a_terminal(tmp_path):
    code, out, shown = run_on_terminal(["run", str(EXP / "fig1c_eq42.yaml"), "--out", str(tmp_path / "run")],
                                       cwd=tmp_path)
    assert code == 0, (out, shown)
    assert "simulating" not in shown


LOWER = "import smctl._progress as p; p.AFTER_S = 0.0; p.LONG_S = 0.0; p.POLL_S = 0.001"


def test_a_long_read_shows_a_bar_on_a_terminal(small_run):
    """(The thresholds lowered, so that a small log counts as a long read.)"""
    code, out, shown = run_on_terminal(["can", "list", str(small_run)], setup=LOWER
                                       + "\nimport smctl.runlog.mcap.reader as r, time\n"
                                         "_g = r.RunLog._load_block\n"
                                         "r.RunLog._load_block = lambda *a: (time.sleep(0.002), _g(*a))[1]")
    assert code == 0, (out, shown)
    assert "reading run.mcap" in shown, shown[-2000:]
    assert "Axis0_Feedback" in out


def test_nothing_is_drawn_when_stderr_is_not_a_terminal(small_run):
    p = run_piped(["can", "list", str(small_run)], setup=LOWER)
    assert p.returncode == 0 and p.stderr == "", p.stderr


def test_a_run_draws_nothing_when_stderr_is_not_a_terminal(tmp_path, monkeypatch, capsys):
    """The console script's entry point in this process (the thresholds lowered, so that any run is
    long), stderr a pipe's stand-in: no sink is set and nothing but the run's own output appears."""
    from smctl.cli import main

    for name, value in (("AFTER_S", 0.0), ("LONG_S", 0.0), ("POLL_S", 0.001)):
        monkeypatch.setattr(_progress, name, value)
    _progress.set_sink(None)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["smctl", "run", str(EXP / "fig1c_eq42.yaml"), "--out", str(tmp_path / "run")])
    assert not sys.stderr.isatty()
    with pytest.raises(SystemExit) as done:
        main()
    out, err = capsys.readouterr()
    assert done.value.code in (0, None) and err == "", err
    assert _progress._sink is None and "fig1c_eq42" in out and (tmp_path / "run" / "run.mcap").is_file()
