"""Writes smctl/bus/data/smctl.dbc from the protocol's frame layout: ``python -m smctl.bus.dbcgen``.

The DBC is the contract users' CAN tools read; this generator keeps its comments and scaling in
one place. tests/test_protocol.py checks the shipped file against the firmware's struct packing.
"""

import pathlib

from firmware_model import protocol as P

from smctl.runlog.contract import CAN_CURRENT_LSB, F_LSB, POS_LSB, WS_LSB

POS = repr(POS_LSB)  # the scales of the contract (the firmware's formats), as the DBC's factors
CUR = repr(CAN_CURRENT_LSB)


def messages():
    out = [(P.SYNC_ID, "Sync", 0, "HOST", [], "Opens each host cycle; drives latch setpoints received since the last SYNC and answer with Feedback and CtrlState.")]
    for ax in range(P.MAX_AXES):
        node = P.FIRST_NODE_ID + ax
        drv = f"DRIVE{ax}"
        b = node << 5
        out += [
            (b | P.CMD_HEARTBEAT, f"Axis{ax}_Heartbeat", 8, drv, [
                ("State", 0, 8, False, 1, "", "0 idle, 1 run, 2 fault"),
                ("Status", 8, 16, False, 1, "", "status bits: 0 params valid, 1 enabled, 2 saturated, 3 setpoint timeout, 4 rx error, 5 param rejected, 6 error clipped"),
                ("RxBad", 24, 8, False, 1, "", "malformed or unexpected frames received (saturates at 255)"),
                ("Tick", 32, 32, False, 1, "", "control ticks since power-up (wraps)"),
            ], "Drive state, status word and counters, every heartbeat period."),
            (b | P.CMD_PARAM_WRITE, f"Axis{ax}_ParamWrite", 8, "HOST", [
                ("Index", 0, 16, False, 1, "", "register index (firmware_model/registers.py)"),
                ("Value", 32, 32, True, 1, "", "int32 register value, compiled on the host"),
            ], "Write one integer register into the drive's shadow parameter set."),
            (b | P.CMD_PARAM_COMMIT, f"Axis{ax}_ParamCommit", 8, "HOST", [
                ("Count", 0, 16, False, 1, "", "number of registers written since the last commit"),
                ("Checksum", 32, 32, False, 1, "", "sum of index*65599 + value mod 2**32"),
            ], "Swap the shadow parameter set in atomically if count and checksum match."),
            (b | P.CMD_SET_STATE, f"Axis{ax}_SetState", 1, "HOST", [
                ("State", 0, 8, False, 1, "", "requested state: 0 idle, 1 run"),
            ], "Request a drive state."),
            (b | P.CMD_FEEDBACK, f"Axis{ax}_Feedback", 8, drv, [
                ("Position", 0, 32, True, POS, "rad", "measured position (encoder counts scaled to 2**-24 rev)"),
                ("Iq", 32, 16, True, CUR, "A", "measured current (ADC)"),
                ("Iref", 48, 16, True, CUR, "A", "current reference of the last tick"),
            ], "Sampled position and currents, sent on SYNC."),
            (b | P.CMD_CTRL_STATE, f"Axis{ax}_CtrlState", 8, drv, [
                ("Sigma", 0, 32, True, POS, "rad/s", "sliding-mode function sigma of the last tick"),
                ("Flags", 32, 8, False, 1, "", "bit 0 current reference saturated, bit 1 error clipped"),
                ("Law", 40, 8, False, 1, "", "0 off, 1 sign (5), 2 eq. (42)"),
                ("SatCount", 48, 16, False, 1, "", "ticks with a saturated current reference (wraps)"),
            ], "Controller state, sent on SYNC."),
            (b | P.CMD_SETPOINT, f"Axis{ax}_Setpoint", 8, "HOST", [
                ("Position", 0, 32, True, POS, "rad", "position setpoint, latched at the next SYNC"),
                ("Velocity", 32, 32, True, POS, "rad/s", "velocity feed-forward, latched at the next SYNC"),
            ], "Position and velocity setpoint."),
        ]
    node = P.FIRST_NODE_ID
    b = node << 5
    wpos, wf = repr(WS_LSB), repr(F_LSB)
    out += [
        (b | P.CMD_WS_SETPOINT, "Axis0_WsSetpoint", 8, "HOST", [
            ("X", 0, 32, True, wpos, "m", "tip position reference x, latched at the next SYNC"),
            ("Y", 32, 32, True, wpos, "m", "tip position reference y, latched at the next SYNC"),
        ], "Work-space controller: tip position reference."),
        (b | P.CMD_WS_COMMAND, "Axis0_WsCommand", 6, "HOST", [
            ("ForceX", 0, 16, True, wf, "N", "force reference x (magnitude pushing into the wall)"),
            ("ForceY", 16, 16, True, wf, "N", "force reference y"),
            ("ModeX", 32, 8, False, 1, "", "0 tracking, 1 force, 2 compliance"),
            ("ModeY", 40, 8, False, 1, "", "0 tracking, 1 force, 2 compliance"),
        ], "Work-space controller: force references and task modes, latched at the next SYNC."),
        (b | P.CMD_WS_FEEDBACK, "Axis0_WsFeedback", 8, "DRIVE0", [
            ("X", 0, 32, True, wpos, "m", "tip position from the encoders (fixed-point kinematics)"),
            ("Y", 32, 32, True, wpos, "m", "tip position y"),
        ], "Work-space controller: measured tip position, sent on SYNC."),
        (b | P.CMD_WS_FORCE, "Axis0_WsForce", 6, "DRIVE0", [
            ("ForceX", 0, 16, True, wf, "N", "measured contact force on the tip, x"),
            ("ForceY", 16, 16, True, wf, "N", "measured contact force on the tip, y"),
            ("Branch", 32, 8, False, 1, "", "bit i: direction i follows its force increment"),
            ("Saturated", 40, 8, False, 1, "", "bit j: joint j's current reference is clipped"),
        ], "Work-space controller: contact force and selection state, sent on SYNC."),
    ]
    return out


def _num(x):
    x = float(x)
    return str(int(x)) if x.is_integer() else repr(x)


def dbc_text():
    drives = " ".join(f"DRIVE{ax}" for ax in range(P.MAX_AXES))
    lines = ['VERSION "smctl 1"', "", "NS_ :", "", "BS_:", "", f"BU_: HOST {drives}", ""]
    msgs = messages()
    for mid, name, dlc, sender, sigs, _ in msgs:
        lines.append(f"BO_ {mid} {name}: {dlc} {sender}")
        if sender != "HOST":
            recv = "HOST"
        elif name == "Sync":
            recv = ",".join(f"DRIVE{ax}" for ax in range(P.MAX_AXES))
        else:
            recv = "DRIVE" + name[4]
        for sname, start, length, signed, scale, unit, _c in sigs:
            sc = float(scale)
            lo, hi = ((-(2 ** (length - 1)) * sc, (2 ** (length - 1) - 1) * sc) if signed else (0, (2**length - 1) * sc))
            sgn = "-" if signed else "+"
            lines.append(f' SG_ {sname} : {start}|{length}@1{sgn} ({scale},0) [{_num(lo)}|{_num(hi)}] "{unit}" {recv}')
        lines.append("")
    lines.append(f'CM_ "smctl drive protocol: 11-bit IDs node_id << 5 | cmd_id, node_id = {P.FIRST_NODE_ID} + axis, little-endian; SYNC 0x080 wins arbitration against every drive frame.";')
    for mid, name, dlc, sender, sigs, comment in msgs:
        lines.append(f'CM_ BO_ {mid} "{comment}";')
        for sname, *_rest, c in sigs:
            lines.append(f'CM_ SG_ {mid} {sname} "{c}";')
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    path = pathlib.Path(__file__).parent / "data" / "smctl.dbc"
    path.write_text(dbc_text())
    print(f"wrote {path}")
