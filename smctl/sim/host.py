"""The host node: configures the firmware node(s) over CAN, then runs the host cycle (SYNC + setpoints).

:class:`Host` serves one drive per joint (Setpoint frames); :class:`WsHost` the work-space controller
node (WsSetpoint, and WsCommand when the task changes).

Start-up sequence (all before the experiment's t = 0): one ParamWrite per register, a
ParamCommit with count and checksum, the first Setpoint, SetState(run). The first SYNC then
latches the setpoint, and the drive's control grid starts at that SYNC's completion.

The host packs with cantools from the DBC (the drive packs with ``struct``): the two sides of
the protocol are written independently, and a test checks they agree.
"""

from __future__ import annotations


from firmware_model import protocol as P

from smctl.bus.dbc import load_dbc
from smctl.runlog.contract import F_LSB, MODES, POS_LSB, WS_LSB



def send_parameters(send, registers):
    """A node's parameter block of the start-up sequence: one ParamWrite per register (index
    order), then ParamCommit with their count and checksum. ``send(message name, **signals)``."""
    for index, value in sorted(registers.items()):
        send("ParamWrite", Index=index, Value=value)
    send("ParamCommit", Count=len(registers), Checksum=P.param_checksum(registers))


class HostAxis:
    def __init__(self, node_id, axis, registers, reference):
        self.node_id = node_id
        self.axis = axis
        self.registers = registers  # index -> int
        self.reference = reference  # callable t (s) -> (position, velocity)
        self.heartbeats = 0
        self.last_heartbeat = None
        self.last_feedback = None


class Host:
    """The host: configures every drive, then sends SYNC and one Setpoint per drive each cycle.

    ``axes`` is a list of (node_id, registers, reference); reference(t) -> (position rad, velocity rad/s).
    """

    def __init__(self, bus, axes):
        self.bus = bus
        db = load_dbc()
        self.axes = [HostAxis(node_id, i, regs, ref) for i, (node_id, regs, ref) in enumerate(axes)]
        self._msg = {(a.axis, name): db.get_message_by_name(f"Axis{a.node_id - P.FIRST_NODE_ID}_{name}")
                     for a in self.axes for name in P.MESSAGES}
        self._by_node = {a.node_id: a for a in self.axes}

    @property
    def heartbeats(self):
        return sum(a.heartbeats for a in self.axes)

    def _send(self, t_ns, axis, name, **signals):
        m = self._msg[(axis, name)]
        self.bus.send(t_ns, "host", m.frame_id, m.encode(signals, scaling=False, strict=True))

    def configure(self, t_ns, t0_s=0.0):
        """Queue the start-up frames of every drive at ``t_ns``."""
        for a in self.axes:
            send_parameters(lambda name, _axis=a.axis, **sig: self._send(t_ns, _axis, name, **sig), a.registers)
        self.send_setpoints(t_ns, t0_s)
        for a in self.axes:
            self._send(t_ns, a.axis, "SetState", State=P.STATE_RUN)

    def send_setpoints(self, t_ns, t_ref_s):
        for a in self.axes:
            pos, vel = a.reference(t_ref_s)
            self._send(t_ns, a.axis, "Setpoint", Position=round(pos / POS_LSB), Velocity=round(vel / POS_LSB))

    def sync(self, t_ns):
        self.bus.send(t_ns, "host", P.SYNC_ID, b"")

    def on_frame(self, can_id, data, t_ns):
        node, cmd = P.split_id(can_id)
        a = self._by_node.get(node)
        if a is None:
            return
        if cmd == P.CMD_HEARTBEAT:
            a.heartbeats += 1
            a.last_heartbeat = P.FMT_HEARTBEAT.unpack(data)
        elif cmd == P.CMD_FEEDBACK:
            a.last_feedback = P.FMT_FEEDBACK.unpack(data)


class WsHost:
    """Configures the controller node and streams its references each host cycle."""

    def __init__(self, bus, node_id, registers, refs, forces, modes):
        db = load_dbc()
        self.bus = bus
        self.node_id = node_id
        self.registers = registers
        self.refs = refs
        self.forces = forces
        self.modes = modes
        self.schedules = []
        self._last_cmd = None
        ax = node_id - P.FIRST_NODE_ID
        self.m = {n: db.get_message_by_name(f"Axis{ax}_{n}") for n in
                  ("ParamWrite", "ParamCommit", "SetState", "WsSetpoint", "WsCommand")}
        self.heartbeats = 0
        self._id_setpoint = P.can_id(node_id, P.CMD_WS_SETPOINT)

    def _send(self, t_ns, name, strict=True, **sig):
        m = self.m[name]
        self.bus.send(t_ns, "host", m.frame_id, m.encode(sig, scaling=False, strict=strict))

    def configure(self, t_ns):
        send_parameters(lambda name, **sig: self._send(t_ns, name, **sig), self.registers)
        self.send_setpoints(t_ns, 0.0)
        self._send(t_ns, "SetState", State=P.STATE_RUN)

    def command(self, t_ref):
        """(forces, modes) at time t_ref: the initial ones, then the schedules' changes."""
        forces, modes = list(self.forces), list(self.modes)
        for i, sched in enumerate(self.schedules):
            for ch in sched:
                if ch.time <= t_ref:
                    modes[i] = MODES[ch.mode]
                    if ch.force is not None:
                        forces[i] = ch.force
        return forces, modes

    def send_setpoints(self, t_ns, t_ref):
        """Each cycle: the tip reference; the command (force references, modes) when it changes."""
        x = self.refs[0](t_ref)[0]
        y = self.refs[1](t_ref)[0]
        # cyclic frame: saturated to its int32 signals and packed with the protocol's struct layout
        # (the DBC's WsSetpoint is generated from it; tests/test_protocol.py checks they agree)
        X = min(max(round(x / WS_LSB), -(1 << 31)), (1 << 31) - 1)
        Y = min(max(round(y / WS_LSB), -(1 << 31)), (1 << 31) - 1)
        self.bus.send(t_ns, "host", self._id_setpoint, P.FMT_WS_SETPOINT.pack(X, Y))
        forces, modes = self.command(t_ref) if self.schedules else (self.forces, self.modes)
        cmd = (round(forces[0] / F_LSB), round(forces[1] / F_LSB), modes[0], modes[1])
        if cmd != self._last_cmd:
            self._send(t_ns, "WsCommand", ForceX=cmd[0], ForceY=cmd[1], ModeX=cmd[2], ModeY=cmd[3])
            self._last_cmd = cmd

    def sync(self, t_ns):
        self.bus.send(t_ns, "host", P.SYNC_ID, b"")

    def on_frame(self, can_id, data, t_ns):
        if can_id == (self.node_id << 5 | P.CMD_HEARTBEAT):
            self.heartbeats += 1
