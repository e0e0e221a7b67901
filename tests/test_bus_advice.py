"""The bus-timing errors advise changes that fit (issue 11): the shortest host period, the lowest
standard bitrate, the telemetry divider where it helps, each checked here by validating the spec
with it applied. Bit counts are computed here from the frame-length formula (ISO 11898 base frame,
worst-case stuffing as in Davis et al.), not with smctl.bus.bits."""

from __future__ import annotations

import math
import re

import pytest
import yaml
from typer.testing import CliRunner

from firmware_model import protocol as P
from smctl.cli import app

from pathlib import Path

EXP = Path(__file__).resolve().parents[1] / "experiments"
runner = CliRunner()
CIA_BITRATES = (10_000, 20_000, 50_000, 125_000, 250_000, 500_000, 800_000, 1_000_000)  # CiA 301


def frame_bits(n_bytes: int) -> int:
    """A base-format data frame of ``n_bytes``: 47 bits of framing, the data, and the stuff bits of the
    34 + 8n bits that are stuffed, at most one per 4 after the first."""
    return 47 + 8 * n_bytes + (34 + 8 * n_bytes - 1) // 4


def heaviest_joint_cycle(n_axes, divider):
    """SYNC, one Setpoint per drive, Feedback + CtrlState of the drives answering this SYNC, one heartbeat."""
    answering = math.ceil(n_axes / divider)
    return (frame_bits(0) + n_axes * frame_bits(P.FMT_SETPOINT.size)
            + answering * 2 * frame_bits(P.FMT_FEEDBACK.size) + frame_bits(P.FMT_HEARTBEAT.size))


def validate(tmp_path, data):
    spec = tmp_path / "bus.yaml"
    spec.write_text(yaml.safe_dump(data, sort_keys=False))
    return runner.invoke(app, ["validate", str(spec)], terminal_width=200)


def spec(name, **can):
    data = yaml.safe_load((EXP / name).read_text())
    data.setdefault("can", {}).update(can)
    return data


def test_the_frame_formula_gives_the_595_bits_of_issue_11():
    assert heaviest_joint_cycle(1, 1) == 595


@pytest.mark.parametrize("divider", range(1, 11))
def test_single_axis_at_500_kbits_advises_what_fits_not_the_divider(tmp_path, monkeypatch, divider):
    monkeypatch.chdir(tmp_path)
    bits = heaviest_joint_cycle(1, divider)
    assert bits == 595  # one drive: every cycle it answers carries its whole telemetry
    r = validate(tmp_path, spec("fig1c_eq42.yaml", bitrate=500_000, telemetry_divider=divider))
    assert r.exit_code == 2, r.output
    out = " ".join(r.output.split())
    assert out.startswith("error: "), out
    assert re.match(r"error: \S+bus\.yaml: can\.host_period: expected ", out), out
    assert f"{bits} bits" in out
    # the shortest host period: 595 bits of 2 us, in whole microseconds
    host_us = math.ceil(bits * 2000 / 1000)
    assert f"can.host_period: {host_us / 1e6:g}" in out, out
    # the lowest CiA bitrate at which 595 bits take at most 1 ms
    lowest = min(b for b in CIA_BITRATES if bits * (10**9 // b) <= 1_000_000)
    assert lowest == 800_000 and f"can.bitrate: {lowest}" in out, out
    assert "can.telemetry_divider:" not in out  # not offered as a fix ...
    assert "can.telemetry_divider does not help" in out  # ... and said why

    # each change fits; a microsecond less, or the next lower bitrate, does not
    assert validate(tmp_path, spec("fig1c_eq42.yaml", bitrate=500_000, telemetry_divider=divider,
                                   host_period=host_us / 1e6)).exit_code == 0
    assert validate(tmp_path, spec("fig1c_eq42.yaml", bitrate=500_000, telemetry_divider=divider,
                                   host_period=(host_us - 1) / 1e6)).exit_code == 2
    assert validate(tmp_path, spec("fig1c_eq42.yaml", bitrate=lowest, telemetry_divider=divider)).exit_code == 0


def test_three_drives_get_the_divider_that_fits(tmp_path, monkeypatch):
    """fig3_step with every drive answering every SYNC: 1405 bits do not fit in 1 ms at 1 Mbit/s."""
    monkeypatch.chdir(tmp_path)
    assert heaviest_joint_cycle(3, 1) == 1405
    div = next(k for k in range(1, 10) if heaviest_joint_cycle(3, k) * 1000 <= 1_000_000)
    assert div == 3
    r = validate(tmp_path, spec("fig3_step.yaml", telemetry_divider=1))
    assert r.exit_code == 2, r.output
    out = " ".join(r.output.split())
    assert "1405 bits" in out and f"can.telemetry_divider: {div}" in out, out
    assert "can.host_period: 0.001405" in out, out
    assert "can.bitrate" in out and "no standard bitrate" in out, out  # 1 Mbit/s is the highest
    assert validate(tmp_path, spec("fig3_step.yaml", telemetry_divider=div)).exit_code == 0
    assert validate(tmp_path, spec("fig3_step.yaml", telemetry_divider=div - 1)).exit_code == 2
    assert validate(tmp_path, spec("fig3_step.yaml", telemetry_divider=1, host_period=0.001405)).exit_code == 0


def test_an_overloaded_bus_gets_what_fits_too(tmp_path, monkeypatch):
    """Heartbeats every millisecond at 125 kbit/s: the heaviest cycle fits a 50 ms host period, the
    average load does not; a longer host period cannot help (the heartbeats alone need 135 kbit/s)."""
    monkeypatch.chdir(tmp_path)
    hb = frame_bits(P.FMT_HEARTBEAT.size)
    cycle = frame_bits(0) + frame_bits(P.FMT_SETPOINT.size) + frame_bits(P.FMT_FEEDBACK.size) + \
        frame_bits(P.FMT_CTRL_STATE.size)
    host, hb_period = 0.05, 0.001
    need = cycle / host + hb / hb_period
    assert hb / hb_period > 125_000 and need > 125_000
    r = validate(tmp_path, spec("fig1c_eq42.yaml", bitrate=125_000, host_period=host, heartbeat_period=hb_period))
    assert r.exit_code == 2, r.output
    out = " ".join(r.output.split())
    assert re.match(r"error: \S+bus\.yaml: can\.bitrate: expected ", out), out
    lowest = min(b for b in CIA_BITRATES if b >= need)
    assert f"can.bitrate: {lowest}" in out, out
    # the shortest heartbeat period that leaves room, a whole number of control periods (the drive
    # counts it in ticks): hb bits / (bitrate - cycle bits per s), rounded up to T = 1 ms
    T = 0.001
    hb_s = math.ceil(hb / (125_000 - cycle / host) / T) * T
    assert f"can.heartbeat_period: {hb_s:g}" in out, out
    assert "a longer can.host_period does not help" in out, out
    assert validate(tmp_path, spec("fig1c_eq42.yaml", bitrate=lowest, host_period=host,
                                   heartbeat_period=hb_period)).exit_code == 0
    assert validate(tmp_path, spec("fig1c_eq42.yaml", bitrate=125_000, host_period=host,
                                   heartbeat_period=hb_s)).exit_code == 0
    assert validate(tmp_path, spec("fig1c_eq42.yaml", bitrate=125_000, host_period=host,
                                   heartbeat_period=hb_s - T)).exit_code == 2
