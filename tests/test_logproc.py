"""The log written by a second process (smctl.runlog.writer_process): same file, errors raised in the run, and a
writer that outlives a killed run."""

import hashlib
import multiprocessing
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
import yaml

from conftest import EXPERIMENTS, ROOT
from smctl.sim import loop as runner
from smctl.runlog.writer_process import ProcessLog, can_fork_writer, open_log
from smctl.runlog.logger import McapLogger
from smctl.runlog.mcap.reader import open_run
from smctl.experiment import prepare

SCHEMA = {"type": "object", "properties": {"v": {"type": "number"}}}


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _finished_by_the_writer(path, timeout=30):
    """The log at ``path`` once its writer (outliving the process that wrote) has finished it."""
    deadline = time.time() + timeout
    while True:
        read = open_run(path)
        if not read.truncated or time.time() > deadline:
            break
        time.sleep(0.05)
    assert not read.truncated, read.truncation_reason
    return read


@pytest.mark.parametrize("name,controller", [pytest.param("fig4_compliance", None, marks=pytest.mark.slow),
                                             ("force", "float"),
                                             pytest.param("fig3_step_coupled", None, marks=pytest.mark.slow),
                                             ("fig1c_eq42", None)])
def test_a_run_logged_by_the_writer_process_is_the_inline_file(tmp_path, name, controller):
    """Work-space (its float shadow runs in the writer; with the float law driving, in the run),
    multi-axis and single-axis runs: byte for byte the same log, metrics included, either way."""
    spec, text, res = prepare(EXPERIMENTS / f"{name}.yaml", controller)
    files = {}
    for writer in ("inline", "process"):
        files[writer] = tmp_path / f"{writer}.mcap"
        # (the run's wall-clock start is an input of the log, as the spec is: the same for both)
        result = runner.run(res, files[writer], text, progress=False, writer=writer, start_time="2026-01-02T03:04:05Z")
        assert result.status == "ok"
    assert files["inline"].stat().st_size > 100_000
    assert _sha(files["inline"]) == _sha(files["process"])
    assert not multiprocessing.active_children()  # the writer is reaped


def test_open_log_picks_the_writer(tmp_path):
    assert isinstance(open_log(tmp_path / "a.mcap", writer="inline"), McapLogger)
    log = open_log(tmp_path / "b.mcap", writer="process")
    assert isinstance(log, ProcessLog)
    log.close()
    with pytest.raises(ValueError, match="log writer"):
        open_log(tmp_path / "c.mcap", writer="thread")


def test_auto_keeps_the_log_inline_on_one_cpu(tmp_path, monkeypatch):
    from smctl.runlog import writer_process as logproc

    monkeypatch.setattr(logproc.os, "sched_getaffinity", lambda pid: {0})
    assert not can_fork_writer()
    log = open_log(tmp_path / "a.mcap")
    assert isinstance(log, McapLogger)
    log.close()


def test_logger_interface_and_order_are_kept(tmp_path):
    """Every call of McapLogger's interface, interleaved, gives the file McapLogger gives."""
    def write(log):
        ch = log.channel("/a", "s.A", SCHEMA)
        assert log.channel("/a", "s.A", SCHEMA) == ch  # the same id again
        chb = log.channel("/b", "s.A", SCHEMA)
        w = log.writer_for(ch)
        r = log.records_writer([(chb, ("v", "ok")), (ch, ("v",))])
        p = log.pair_writer(ch, chb)
        log.attachment("a.txt", "text/plain", b"attached", 5)
        for k in range(5000):
            w(10 * k, b'{"v":%d}' % k)
            r(10 * k + 1, (k * 0.5, k % 2 == 0, -k))
            if k % 1000 == 0:
                log.log(chb, 10 * k + 2, {"v": float("nan")})  # the standard encoder's NaN
                log.log_bytes(ch, 10 * k + 3, bytearray(b'{"v":-1}'))
                log.metadata(f"m{k}", {"k": str(k)})
                p(10 * k + 4, b'{"v":1}', b'{"v":2}')
        log.close()
        log.close()  # idempotent

    write(McapLogger(tmp_path / "inline.mcap"))
    write(ProcessLog(tmp_path / "process.mcap"))
    assert _sha(tmp_path / "inline.mcap") == _sha(tmp_path / "process.mcap")


def test_errors_in_the_writer_are_raised_in_the_run(tmp_path):
    log = ProcessLog(tmp_path / "x.mcap")
    ch = log.channel("/a", "s.A", SCHEMA)
    with pytest.raises(ValueError, match="already registered"):  # answered at once
        log.channel("/a", "s.B", SCHEMA)
    w = log.writer_for(ch)
    w(1, b'{"v":1}')
    log.log(99, 2, {"v": 2})  # an unknown channel: found by the writer, raised here at close
    with pytest.raises(ValueError, match="unknown channel id 99"):
        log.close()
    assert log.closed
    assert not multiprocessing.active_children()
    read = open_run(tmp_path / "x.mcap")
    assert not read.truncated  # the writer still finished the file
    assert [m for _, _, m in read.messages()] == [{"v": 1}]


def test_an_error_is_raised_at_the_next_hand_over(tmp_path):
    log = ProcessLog(tmp_path / "x.mcap")
    log.BATCH = 4
    log.log(99, 1, {"v": 1})
    with pytest.raises(ValueError, match="unknown channel id 99"):
        for k in range(10_000):  # raised once the writer has answered, well before the end
            log.metadata("m", {"k": str(k)})
            time.sleep(0.0005)
    assert k < 10_000 - 1
    with pytest.raises(ValueError, match="unknown channel id 99"):  # and at every later hand-over
        for k in range(log.BATCH):
            log.metadata("m", {"k": "after"})
    log.close()  # raised already: not again
    assert not multiprocessing.active_children()


def test_a_file_that_cannot_be_opened_fails_at_once(tmp_path):
    with pytest.raises(FileNotFoundError):
        ProcessLog(tmp_path / "missing" / "x.mcap")
    assert not multiprocessing.active_children()


def test_a_dead_writer_is_reported(tmp_path):
    log = ProcessLog(tmp_path / "x.mcap")
    log.BATCH = 1
    ch = log.channel("/a", "s.A", SCHEMA)
    w = log.writer_for(ch)
    os.kill(log._proc.pid, signal.SIGKILL)
    log._proc.join(10)
    with pytest.raises(RuntimeError, match="log writer .* stopped"):
        for k in range(1000):
            w(k, b'{"v":1}')
    log.close()
    assert not multiprocessing.active_children()


def test_an_exception_in_the_run_still_finishes_the_log(tmp_path, monkeypatch):
    spec, text, res = prepare(EXPERIMENTS / "fig1c_eq42.yaml")
    from smctl import plants

    calls = {"n": 0}
    cls = type(plants.make_plant(spec))
    orig = cls.advance

    def advance(self, *a):
        calls["n"] += 1
        if calls["n"] == 500:
            raise RuntimeError("plant model broke")
        return orig(self, *a)

    monkeypatch.setattr(cls, "advance", advance)
    with pytest.raises(RuntimeError, match="plant model broke"):
        runner.run(res, tmp_path / "run.mcap", text, progress=False, writer="process")
    assert not multiprocessing.active_children()
    read = open_run(tmp_path / "run.mcap")
    assert not read.truncated
    assert sum(1 for _ in read.messages(["/axis0/plant"])) > 0


def test_the_writer_outlives_a_killed_process_and_keeps_what_it_was_handed(tmp_path):
    """SIGKILL of the process that writes: every batch handed over is in the finished file."""
    path = tmp_path / "k.mcap"
    script = textwrap.dedent(f"""
        import os, signal, sys
        sys.path.insert(0, {str(ROOT)!r})
        from smctl.runlog.writer_process import ProcessLog
        log = ProcessLog({str(path)!r})
        log.BATCH = 1  # each call handed over at once
        w = log.writer_for(log.channel("/a", "s.A", {SCHEMA!r}))
        for k in range(1000):
            w(k, b'{{"v":%d}}' % k)
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    p = subprocess.run([sys.executable, "-c", script], timeout=60)
    assert p.returncode == -signal.SIGKILL
    read = _finished_by_the_writer(path)
    assert [m["v"] for _, _, m in read.messages()] == list(range(1000))


@pytest.mark.slow
def test_ctrl_c_to_the_process_group_finishes_the_log(tmp_path):
    """A terminal's Ctrl-C reaches the run and its writer; the writer ignores it, the run finishes."""
    data = yaml.safe_load((EXPERIMENTS / "fig1a_sign_1us.yaml").read_text())
    data["duration"] = 20.0
    data.pop("assertions")
    spec = tmp_path / "long.yaml"
    spec.write_text(yaml.safe_dump(data))
    out = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=str(ROOT), SMCTL_LOG_WRITER="process")
    p = subprocess.Popen([sys.executable, "-m", "smctl.cli", "run", str(spec), "--out", str(out)], cwd=tmp_path,
                         env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    deadline = time.time() + 30
    while not (out / "run.mcap").exists() and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    os.killpg(p.pid, signal.SIGINT)
    output, _ = p.communicate(timeout=60)
    assert p.returncode == 130, output
    read = open_run(out)
    assert not read.truncated
    assert any("interrupted" in m["message"] for _, _, m in read.messages(["/events"]))


def _in_pool_worker(_):
    return can_fork_writer()


def test_no_writer_process_where_a_child_is_not_allowed():
    """A daemonic pool worker may not fork a child: the run's log stays inline there."""
    with multiprocessing.get_context("fork").Pool(1) as pool:
        assert pool.map(_in_pool_worker, [0]) == [False]


def test_a_sweep_point_logs_inline(tmp_path, monkeypatch):
    """Sweep points already fill the CPUs: they do not fork writers."""
    from smctl.runlog import writer_process as logproc
    from smctl.sweep import run as sweep

    def refuse(*a, **k):
        raise AssertionError("a sweep point forked a log writer")

    monkeypatch.setattr(logproc, "ProcessLog", refuse)
    data = yaml.safe_load((EXPERIMENTS / "fig1c_eq42.yaml").read_text())
    data["duration"] = 0.5
    out = sweep.run_point({"index": 0, "data": data, "label": "p0", "controller": None,
                           "run_dir": str(tmp_path / "p0"), "lyapunov": None, "trace": None})
    assert out["status"] == "ok", out
    assert (tmp_path / "p0" / "run.mcap").exists()


def test_an_exit_without_close_does_not_hang_and_the_writer_finishes_the_file(tmp_path):
    path = tmp_path / "e.mcap"
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(ROOT)!r})
        from smctl.runlog.writer_process import ProcessLog
        log = ProcessLog({str(path)!r})
        log.BATCH = 1
        w = log.writer_for(log.channel("/a", "s.A", {SCHEMA!r}))
        for k in range(100):
            w(k, b'{{"v":%d}}' % k)
        # no close(): the interpreter exits
    """)
    subprocess.run([sys.executable, "-c", script], timeout=60, check=True)
    read = _finished_by_the_writer(path)
    assert [m["v"] for _, _, m in read.messages()] == list(range(100))


def test_ctrl_c_during_a_hand_over_comes_after_it(tmp_path):
    """The batch is handed over whole, then KeyboardInterrupt; nothing is lost, the handler is back."""
    log = ProcessLog(tmp_path / "x.mcap")
    w = log.writer_for(log.channel("/a", "s.A", SCHEMA))
    real = log._conn.send_bytes

    def send_bytes(data):
        os.kill(os.getpid(), signal.SIGINT)  # arrives in the middle of the hand-over
        real(data)

    log._conn.send_bytes = send_bytes
    written = []
    with pytest.raises(KeyboardInterrupt):
        for k in range(log.BATCH):
            written.append(k)
            w(k, b'{"v":%d}' % k)  # the call that fills the batch hands it over
    log._conn.send_bytes = real
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert 0 < len(written) < log.BATCH
    log.close()
    assert [m["v"] for _, _, m in open_run(tmp_path / "x.mcap").messages()] == written


def test_ctrl_c_while_waiting_for_an_answer_leaves_no_answer_behind(tmp_path):
    log = ProcessLog(tmp_path / "x.mcap")
    a = log.channel("/a", "s.A", SCHEMA)
    real = log._conn.recv

    def recv():
        os.kill(os.getpid(), signal.SIGINT)
        return real()

    log._conn.recv = recv
    with pytest.raises(KeyboardInterrupt):
        log.channel("/b", "s.A", SCHEMA)
    log._conn.recv = real
    assert log.channel("/c", "s.A", SCHEMA) == a + 2  # its own answer, not /b's
    log.log(99, 1, {"v": 1})
    with pytest.raises(ValueError, match="unknown channel id 99"):
        log.close()


def test_values_marshal_would_change_go_as_pickle(tmp_path):
    """marshal writes a numpy float (a buffer) as bytes: generic calls are pickled."""
    np = pytest.importorskip("numpy")

    def write(log):
        ch = log.channel("/a", "s.A", SCHEMA)
        log.log(ch, 1, {"v": np.float64(1.5)})
        log.metadata("m", {"k": "v"})
        log.close()

    write(McapLogger(tmp_path / "inline.mcap"))
    write(ProcessLog(tmp_path / "process.mcap"))
    assert _sha(tmp_path / "inline.mcap") == _sha(tmp_path / "process.mcap")


def test_writing_after_close_is_an_error(tmp_path):
    log = ProcessLog(tmp_path / "x.mcap")
    w = log.writer_for(log.channel("/a", "s.A", SCHEMA))
    log.close()
    with pytest.raises(ValueError, match="closed"):
        for k in range(log.BATCH):
            w(k, b'{"v":1}')
    with pytest.raises(ValueError, match="closed"):
        log.metadata("m", {})


@pytest.mark.parametrize("writer", ["process", "inline"])
def test_an_interrupted_work_space_run_has_its_metrics_and_log(tmp_path, monkeypatch, writer):
    """Ctrl-C in the middle of a Fig. 4 run: the shadow's record comes back from the writer and is
    cut to the ticks the run completed."""
    from smctl.plants import arm as arm_plant

    calls = {"n": 0}
    orig = arm_plant.ArmPlant.advance

    def advance(self, *a):
        calls["n"] += 1
        if calls["n"] == 1500:
            raise KeyboardInterrupt
        return orig(self, *a)

    monkeypatch.setattr(arm_plant.ArmPlant, "advance", advance)
    spec, text, res = prepare(EXPERIMENTS / "fig4_compliance.yaml")
    result = runner.run(res, tmp_path / "run.mcap", text, progress=False, writer=writer)
    assert result.status == "interrupted"
    assert 1.4 < result.stopped_at < 1.6
    assert result.metrics["fixed_float_max_lsb"] > 0
    read = open_run(tmp_path / "run.mcap")
    assert not read.truncated
    assert sum(1 for _ in read.messages(["/axis0/float"])) == 1500
    assert not multiprocessing.active_children()


def test_ctrl_c_while_the_writer_starts_leaves_nothing_behind(tmp_path, monkeypatch):
    real_start = multiprocessing.context.ForkProcess.start

    def start(self):
        real_start(self)
        os.kill(os.getpid(), signal.SIGINT)  # held until the log is set up, then raised

    monkeypatch.setattr(multiprocessing.context.ForkProcess, "start", start)
    with pytest.raises(KeyboardInterrupt):
        ProcessLog(tmp_path / "x.mcap")
    assert not multiprocessing.active_children()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_ctrl_c_while_a_finished_run_writes_its_end_is_ignored(tmp_path, monkeypatch):
    """The run is complete: its metrics, result and the finished log are kept."""
    from smctl.metrics.workspace import WsMetrics

    real = WsMetrics.result

    def result(self):
        os.kill(os.getpid(), signal.SIGINT)
        return real(self)

    monkeypatch.setattr(WsMetrics, "result", result)
    spec, text, res = prepare(EXPERIMENTS / "force.yaml")
    result = runner.run(res, tmp_path / "run.mcap", text, progress=False, writer="process")
    assert result.status == "ok" and result.metrics["fixed_float_max_lsb"] >= 0
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    read = open_run(tmp_path / "run.mcap")
    assert not read.truncated and read.metadata()["smctl.result"]["status"] == "ok"
