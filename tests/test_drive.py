"""DriveNode (firmware_model/drive.py) behaviour against a fake HAL.

The expected values are computed in this file from the documents (protocol.py's wire formats,
registers.py's register map, the arithmetic described in laws.py's docstring), with integer code
written here, not by calling the firmware's helpers.
"""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given, settings, strategies as st

from firmware_model import protocol as P
from firmware_model.drive import DriveNode
from firmware_model.params import Design, compile_design
from firmware_model.registers import INDEX, REGISTERS

NODE = 6  # axis 1
OTHER = 3

EQ42 = Design(law="eq42", T=1e-3, C=100, d=800, gain=4.0, derivative="zoh")


def _regs(design):
    return dict(compile_design(design).values)


REGS_EQ42 = _regs(EQ42)
REGS_EQ42_B = _regs(Design(law="eq42", T=1e-3, C=50, d=400, gain=2.0, derivative="zoh"))
REGS_SIGN = _regs(Design(law="sign", T=1e-3, C=100, F=5.0))
REGS_SIGN_BIG = _regs(Design(law="sign", T=1e-3, C=100, F=30.0))  # F above the 20 A limit
REGS_PREV = _regs(Design(law="eq42", T=1e-3, C=100, d=800, gain=4.0, derivative="zoh", base="previous"))

ADC_ZERO = REGS_EQ42[INDEX["ADC_OFFSET"]]


class FakeHal:
    def __init__(self, enc=0, adc=ADC_ZERO):
        self.enc = enc
        self.adc = adc
        self.irefs = []
        self.sent = []

    def read_encoder(self):
        return self.enc

    def read_current_adc(self):
        return self.adc

    def write_current_ref(self, iref_raw):
        self.irefs.append(iref_raw)

    def can_send(self, can_id, data):
        self.sent.append((can_id, bytes(data)))

    def frames(self, cmd, node=NODE):
        cid = (node << 5) | cmd
        return [d for i, d in self.sent if i == cid]


# ----------------------------------------------------------------- independent helpers
def my_checksum(values):
    return sum(i * 65599 + v for i, v in values.items()) % (1 << 32)


def rhu(x, s):
    """Round half up of x / 2**s (floor(x / 2**s + 1/2)), written with floor division."""
    if s <= 0:
        return x
    return (2 * x + (1 << s)) // (1 << (s + 1))


def clip(x, lim):
    return max(-lim, min(lim, x))


def pw(index, value):
    return struct.pack("<Hxxi", index, value)


def commit_frame(count, checksum):
    return struct.pack("<HxxI", count, checksum)


def fid(cmd, node=NODE):
    return (node << 5) | cmd


def send_params(node, values, count=None, checksum=None, only=None):
    keys = sorted(values) if only is None else only
    for k in keys:
        node.on_can_frame(fid(P.CMD_PARAM_WRITE), pw(k, values[k]))
    node.on_can_frame(
        fid(P.CMD_PARAM_COMMIT),
        commit_frame(len(values) if count is None else count,
                     P.param_checksum(values) if checksum is None else checksum),
    )


def set_state(node, state):
    node.on_can_frame(fid(P.CMD_SET_STATE), bytes([state]))


def setpoint(node, pos, vel=0):
    node.on_can_frame(fid(P.CMD_SETPOINT), struct.pack("<ii", pos, vel))


def sync(node):
    node.on_can_frame(0x080, b"")


def make(values=None, enc=0, adc=ADC_ZERO, run=False, ref=None):
    hal = FakeHal(enc, adc)
    node = DriveNode(NODE, hal)
    if values is not None:
        send_params(node, values)
        assert node.status & P.ST_PARAMS_VALID
    if ref is not None:
        setpoint(node, ref)
        sync(node)
    if run:
        set_state(node, P.STATE_RUN)
        assert node.state == P.STATE_RUN
    hal.sent.clear()
    return node, hal


# ----------------------------------------------------------------- parameters
def test_param_checksum_matches_documented_formula():
    assert P.param_checksum(REGS_EQ42) == my_checksum(REGS_EQ42)
    assert P.param_checksum({0: -1}) == 0xFFFFFFFF
    assert P.param_checksum({65535: 2**31 - 1}) == (65535 * 65599 + 2**31 - 1) % 2**32


def test_commit_activates_the_set():
    hal = FakeHal()
    node = DriveNode(NODE, hal)
    assert set(REGS_EQ42) == set(REGISTERS)
    for k in sorted(REGS_EQ42):
        node.on_can_frame(fid(P.CMD_PARAM_WRITE), pw(k, REGS_EQ42[k]))
        assert not node.status & P.ST_PARAMS_VALID
        assert node.active == {}
    node.on_can_frame(fid(P.CMD_PARAM_COMMIT), commit_frame(len(REGS_EQ42), my_checksum(REGS_EQ42)))
    assert node.status & P.ST_PARAMS_VALID
    assert not node.status & (P.ST_PARAM_REJECTED | P.ST_RX_ERROR)
    assert node.active == REGS_EQ42
    assert node.rx_bad == 0
    law = node.law
    assert (law.a0, law.a1, law.a2, law.a3) == tuple(REGS_EQ42[INDEX[n]] for n in ("A0", "A1", "A2", "A3"))
    assert law.i_max == REGS_EQ42[INDEX["I_MAX"]]


@pytest.mark.parametrize("how", ["checksum", "count", "half_written", "extra_register", "stale_from_previous"])
def test_bad_commit_is_rejected_and_previous_set_kept(how):
    node, hal = make(REGS_EQ42)
    new = REGS_EQ42_B
    assert new != REGS_EQ42
    if how == "checksum":
        send_params(node, new, checksum=(P.param_checksum(new) + 1) & 0xFFFFFFFF)
    elif how == "count":
        send_params(node, new, count=len(new) + 1)
    elif how == "half_written":  # half the frames lost, commit announces the full set
        send_params(node, new, only=sorted(new)[: len(new) // 2])
    elif how == "extra_register":  # a stale register beyond the announced set
        node.on_can_frame(fid(P.CMD_PARAM_WRITE), pw(3, 12345))
        node.on_can_frame(fid(P.CMD_PARAM_COMMIT), commit_frame(0, 0))
    else:
        # one register (equal in both sets) is lost: the one from the previous commit must not
        # fill the gap, "Count: number of registers written since the last commit" (DBC)
        same = [k for k in new if new[k] == REGS_EQ42[k]]
        assert INDEX["LAW"] in same
        send_params(node, new, only=[k for k in sorted(new) if k != INDEX["LAW"]])
    assert node.status & P.ST_PARAM_REJECTED
    assert node.status & P.ST_PARAMS_VALID  # the old set is still valid
    assert node.active == REGS_EQ42
    assert node.law.a0 == REGS_EQ42[INDEX["A0"]]
    # a following correct commit is accepted and clears the rejection flag
    send_params(node, new)
    assert node.active == new
    assert not node.status & P.ST_PARAM_REJECTED


def test_rejected_first_commit_leaves_node_unconfigured():
    node = DriveNode(NODE, FakeHal())
    send_params(node, REGS_EQ42, only=sorted(REGS_EQ42)[:-1])  # last frame lost
    assert node.status & P.ST_PARAM_REJECTED
    assert not node.status & P.ST_PARAMS_VALID
    assert node.active == {}
    set_state(node, P.STATE_RUN)
    assert node.state == P.STATE_IDLE


@pytest.mark.parametrize("index", [len(REGISTERS), len(REGISTERS) + 1, 100, 0xFFFF])
def test_unknown_register_index(index):
    assert index not in REGISTERS
    node, hal = make()
    node.on_can_frame(fid(P.CMD_PARAM_WRITE), pw(index, 7))
    assert node.rx_bad == 1
    assert node.status & P.ST_RX_ERROR
    assert node.shadow == {}
    # the bad write is not part of the set: the correct set still commits
    send_params(node, REGS_EQ42)
    assert node.active == REGS_EQ42
    assert node.rx_bad == 1


# ----------------------------------------------------------------- malformed frames
HOST_CMDS = {
    P.CMD_PARAM_WRITE: 8,
    P.CMD_PARAM_COMMIT: 8,
    P.CMD_SET_STATE: 1,
    P.CMD_SETPOINT: 8,
}
KNOWN_CMDS = {cmd for cmd, _, _ in P.MESSAGES.values()}
UNKNOWN_CMDS = [c for c in range(32) if c not in KNOWN_CMDS]


def _snapshot(node):
    return (node.state, dict(node.active), dict(node.shadow), node.pending_pos, node.ref_pos)


@pytest.mark.parametrize("cmd", sorted(HOST_CMDS))
def test_wrong_length_is_counted_and_ignored(cmd):
    assert HOST_CMDS[cmd] == [f for c, f, s in P.MESSAGES.values() if c == cmd][0].size
    node, hal = make(REGS_EQ42)
    before = _snapshot(node)
    bad = 0
    for n in range(0, 9):
        if n == HOST_CMDS[cmd]:
            continue
        node.on_can_frame(fid(cmd), bytes(range(1, n + 1)))
        bad += 1
        assert node.rx_bad == bad
    assert node.status & P.ST_RX_ERROR
    assert _snapshot(node) == before
    assert hal.sent == []


@pytest.mark.parametrize("cmd", UNKNOWN_CMDS)
def test_unknown_command_is_counted(cmd):
    node, hal = make()
    for n in (0, 1, 8):
        node.on_can_frame(fid(cmd), bytes(n))
    assert node.rx_bad == 3
    assert node.status & P.ST_RX_ERROR
    assert node.state == P.STATE_IDLE
    assert hal.sent == []


@pytest.mark.parametrize("state", [P.STATE_FAULT, 3, 255])
def test_unexpected_set_state_value_is_counted(state):
    node, hal = make(REGS_EQ42, run=True)
    set_state(node, state)
    assert node.rx_bad == 1 and node.status & P.ST_RX_ERROR
    assert node.state == P.STATE_RUN


def test_rx_bad_saturates_at_255():
    node, hal = make(REGS_EQ42)
    hal.sent.clear()
    for k in range(300):
        node.on_can_frame(fid(UNKNOWN_CMDS[k % len(UNKNOWN_CMDS)]), bytes(k % 9))
        assert node.rx_bad == min(k + 1, 255)
    assert node.rx_bad == 255
    node.heartbeat()  # still packs into the u8 field
    (data,) = hal.frames(P.CMD_HEARTBEAT)
    assert struct.unpack("<BHBI", data)[2] == 255


def test_other_nodes_frames_are_ignored():
    node, hal = make()
    other = DriveNode(OTHER, FakeHal())
    frames = []
    for k, v in REGS_EQ42.items():
        frames.append((fid(P.CMD_PARAM_WRITE, OTHER), pw(k, v)))
    frames.append((fid(P.CMD_PARAM_COMMIT, OTHER), commit_frame(len(REGS_EQ42), my_checksum(REGS_EQ42))))
    frames.append((fid(P.CMD_SETPOINT, OTHER), struct.pack("<ii", 123, 4)))
    frames.append((fid(P.CMD_SET_STATE, OTHER), b"\x01"))
    frames += [(fid(c, OTHER), bytes(3)) for c in range(32)]  # garbage for the other node
    frames += [(fid(P.CMD_SETPOINT, 1), b"\x00")]  # node 1, wrong length
    for cid, data in frames:
        node.on_can_frame(cid, data)
        other.on_can_frame(cid, data)
    assert node.rx_bad == 0
    assert node.status == 0
    assert node.shadow == {} and node.active == {}
    assert node.pending_pos is None
    assert node.state == P.STATE_IDLE
    # (the frames were real for the other node)
    assert other.active == REGS_EQ42


@settings(max_examples=300, deadline=None)
@given(cmd=st.integers(0, 31), data=st.binary(max_size=12))
def test_random_frames_never_raise(cmd, data):
    node, hal = make(REGS_EQ42, run=True)
    node.on_can_frame(fid(cmd), data)
    node.tick()
    sync(node)
    assert 0 <= node.rx_bad <= 255


# ----------------------------------------------------------------- state machine
def test_run_refused_before_valid_parameters():
    node, hal = make()
    set_state(node, P.STATE_RUN)
    assert node.state == P.STATE_IDLE
    assert not node.status & P.ST_ENABLED
    hal.enc = 1000
    setpoint(node, 0)
    sync(node)
    assert node.tick() == 0
    assert hal.irefs == [0]
    send_params(node, REGS_EQ42)
    set_state(node, P.STATE_RUN)
    assert node.state == P.STATE_RUN
    assert node.status & P.ST_ENABLED
    assert node.tick() != 0
    set_state(node, P.STATE_IDLE)
    assert node.state == P.STATE_IDLE
    assert not node.status & P.ST_ENABLED
    assert node.tick() == 0


# ----------------------------------------------------------------- SYNC latching
def test_setpoint_latched_only_on_sync():
    node, hal = make(REGS_EQ42, run=True)
    enc_shift = REGS_EQ42[INDEX["ENC_SHIFT"]]
    hal.enc = 100
    pos = 100 << enc_shift
    setpoint(node, 5000, -77)
    node.tick()
    assert node.err == 0 - pos  # the initial reference, not the pending setpoint
    assert node.ref_pos == 0
    node.tick()
    assert node.err == -pos
    sync(node)
    assert (node.ref_pos, node.ref_vel) == (5000, -77)
    node.tick()
    assert node.err == 5000 - pos
    # a SYNC without a new setpoint keeps the latched one
    sync(node)
    node.tick()
    assert node.err == 5000 - pos


def test_sync_sends_feedback_and_ctrl_state():
    regs = REGS_EQ42
    # iref (538725) does not sit on a 2**-10 A boundary: checks the rounding
    node, hal = make(regs, enc=-1234567, adc=ADC_ZERO + 37, run=True, ref=-1234567 * 2 + 1001)
    node.tick()
    hal.sent.clear()
    sync(node)
    ids = [i for i, _ in hal.sent]
    assert ids == [P.can_id(NODE, P.CMD_FEEDBACK), P.can_id(NODE, P.CMD_CTRL_STATE)]
    assert ids == [fid(0x09), fid(0x0A)]

    pos = -1234567 << regs[INDEX["ENC_SHIFT"]]
    i_meas = 37 * regs[INDEX["ADC_GAIN"]]  # Q16 A
    assert node.pos == pos and node.i_meas == i_meas
    fb_pos, fb_iq, fb_iref = struct.unpack("<ihh", hal.sent[0][1])
    assert fb_pos == pos
    assert fb_iq == rhu(i_meas, 6)  # Q16 -> 2**-10 A
    assert fb_iref == rhu(node.iref, 6)
    assert node.iref == hal.irefs[-1]
    assert abs(fb_iq * 2.0**-10 - i_meas * 2.0**-16) <= 2.0**-11

    sigma_raw, flags, law, sat_count = struct.unpack("<iBBH", hal.sent[1][1])
    e = 1001
    s_sum = sum(regs[INDEX[n]] for n in ("S0", "S1", "S2"))  # bumpless: all errors equal
    assert sigma_raw == rhu(s_sum * e, regs[INDEX["SIG_Q"]])
    assert law == regs[INDEX["LAW"]] == 2
    assert flags == 0 and sat_count == 0

    # and the host decodes them with the DBC to the node's values in SI units
    from smctl.bus.dbc import load_dbc

    db = load_dbc()
    fb = db.decode_message(hal.sent[0][0], hal.sent[0][1])
    assert math.isclose(fb["Position"], pos * 2 * math.pi / 2**24, rel_tol=1e-12)
    assert fb["Iq"] == fb_iq / 1024


# ----------------------------------------------------------------- heartbeat
@pytest.mark.parametrize("n", [1, 3, 7])
def test_heartbeat_period(n):
    """One heartbeat every HB_TICKS ticks; the first is staggered by the node id (so that the drives on
    one bus do not all send in the same tick)."""
    regs = dict(REGS_EQ42)
    regs[INDEX["HB_TICKS"]] = n
    node, hal = make(regs)
    first = n + NODE
    counts = []
    for k in range(1, first + 4 * n + 1):
        node.tick()
        counts.append(len(hal.frames(P.CMD_HEARTBEAT)))
    assert counts == [0 if k < first else 1 + (k - first) // n for k in range(1, first + 4 * n + 1)]
    assert len(hal.sent) == 5  # nothing but heartbeats
    for j, data in enumerate(hal.frames(P.CMD_HEARTBEAT)):
        state, status, rx_bad, tick = struct.unpack("<BHBI", data)
        assert tick == first + j * n
        assert state == P.STATE_IDLE
        assert status == P.ST_PARAMS_VALID
        assert rx_bad == 0


def test_heartbeat_tick_wraps():
    regs = dict(REGS_EQ42)
    regs[INDEX["HB_TICKS"]] = 1
    node, hal = make(regs, run=True)
    node.hb_left = 1  # past the staggered first heartbeat: one per tick from here
    node.tick_count = 2**32 - 3
    for _ in range(5):
        node.tick()
    ticks = [struct.unpack("<BHBI", d)[3] for d in hal.frames(P.CMD_HEARTBEAT)]
    assert ticks == [2**32 - 2, 2**32 - 1, 0, 1, 2]
    states = {struct.unpack("<BHBI", d)[0] for d in hal.frames(P.CMD_HEARTBEAT)}
    assert states == {P.STATE_RUN}


# ----------------------------------------------------------------- current limit
@pytest.mark.parametrize("sign", [1, -1])
def test_eq42_saturates_exactly_at_i_max(sign):
    regs = REGS_EQ42
    i_max = regs[INDEX["I_MAX"]]
    node, hal = make(regs, run=True, ref=sign * (1 << 30))  # far beyond ERR_MAX
    for _ in range(3):
        assert node.tick() == sign * i_max
    assert hal.irefs == [sign * i_max] * 3
    assert node.status & P.ST_SATURATED
    assert node.status & P.ST_ERR_CLIPPED
    assert node.err == sign * regs[INDEX["ERR_MAX"]]
    assert node.sat_count == 3
    sync(node)
    _, flags, _, sat_count = struct.unpack("<iBBH", hal.frames(P.CMD_CTRL_STATE)[-1])
    assert flags == P.FL_SATURATED | P.FL_ERR_CLIPPED
    assert sat_count == 3
    _, _, fb_iref = struct.unpack("<ihh", hal.frames(P.CMD_FEEDBACK)[-1])
    assert fb_iref == sign * rhu(i_max, 6)


@pytest.mark.parametrize("sign", [1, -1])
@pytest.mark.parametrize("e", [1, 1000, 1 << 30])
def test_sign_law_output_is_exactly_f_sign(sign, e):
    regs = REGS_SIGN
    f = regs[INDEX["F_SIGN"]]
    assert 0 < f < regs[INDEX["I_MAX"]]
    node, hal = make(regs, run=True, ref=sign * e)
    for _ in range(3):
        assert node.tick() == sign * f
    assert not node.status & P.ST_SATURATED


def test_sign_law_zero_error_gives_zero():
    node, hal = make(REGS_SIGN, run=True, ref=0)
    assert node.tick() == 0


@pytest.mark.parametrize("sign", [1, -1])
def test_sign_law_above_limit_is_clipped(sign):
    regs = REGS_SIGN_BIG
    assert regs[INDEX["F_SIGN"]] > regs[INDEX["I_MAX"]]
    node, hal = make(regs, run=True, ref=sign * 10)
    assert node.tick() == sign * regs[INDEX["I_MAX"]]
    assert node.status & P.ST_SATURATED


# ----------------------------------------------------------------- law arithmetic
def expected_eq42(regs, es, xs):
    """Documented law (laws.py): histories es = [e(k), e(k-1), e(k-2), e(k-3)], xs = [x(k), x(k-1), x(k-2)].

    acc = sum A_j e(k-j) + shr_round(sum C_j x(k-j), C_SHIFT - A_SHIFT); u = clip(round_half_up(acc, A_SHIFT)).
    """
    g = lambda name: regs[INDEX[name]]  # noqa: E731
    a_shift, c_shift = g("A_SHIFT"), g("C_SHIFT")
    acc_i = g("C0") * xs[0] + g("C1") * xs[1] + g("C2") * xs[2]
    acc = (g("A0") * es[0] + g("A1") * es[1] + g("A2") * es[2] + g("A3") * es[3]
           + rhu(acc_i, c_shift - a_shift))
    assert -(1 << 63) <= acc < (1 << 63)  # the compiler's headroom claim
    return clip(rhu(acc, a_shift), g("I_MAX"))


def _frac_rhu(num, den):
    """floor(num / den + 1/2) with exact rationals."""
    from fractions import Fraction

    return math.floor(Fraction(num, den) + Fraction(1, 2))


@pytest.mark.parametrize("e", range(-9, 10))
def test_eq42_rounding_is_half_up_at_both_stages(e):
    """Tiny hand-made taps make both rounding stages visible: the current accumulator is rounded
    (half up) by C_SHIFT - A_SHIFT, the sum (half up) by A_SHIFT; half up means -0.5 -> 0."""
    regs = dict(REGS_EQ42)
    regs.update({INDEX["A0"]: 1, INDEX["A1"]: 0, INDEX["A2"]: 0, INDEX["A3"]: 0, INDEX["A_SHIFT"]: 2,
                 INDEX["C0"]: 1, INDEX["C1"]: 0, INDEX["C2"]: 0, INDEX["C_SHIFT"]: 3,
                 INDEX["ADC_GAIN"]: 1, INDEX["ENC_SHIFT"]: 0})
    for x in range(-9, 10):
        node, hal, out = run_first_tick(regs, 0, ADC_ZERO + x, e)
        cur = _frac_rhu(x, 2)  # x / 2**(3-2), half up
        assert out == _frac_rhu(e + cur, 4), (e, x)
        assert out == expected_eq42(regs, [e] * 4, [x] * 3)


def run_first_tick(regs, enc, adc, ref):
    node, hal = make(regs, enc=enc, adc=adc, ref=ref, run=True)
    return node, hal, node.tick()


@settings(max_examples=200, deadline=None)
@given(enc=st.integers(-(1 << 22), 1 << 22), de=st.integers(-3_000_000, 3_000_000),
       adc=st.integers(0, 4095))
def test_eq42_first_tick_exact(enc, de, adc):
    regs = REGS_EQ42
    g = lambda name: regs[INDEX[name]]  # noqa: E731
    pos = enc << g("ENC_SHIFT")
    ref = pos + de
    node, hal, out = run_first_tick(regs, enc, adc, ref)
    e = clip(ref - pos, g("ERR_MAX"))
    i = (adc - g("ADC_OFFSET")) * g("ADC_GAIN")
    # bumpless start: all histories equal the first sample
    a_sum = g("A0") + g("A1") + g("A2") + g("A3")
    c_sum = g("C0") + g("C1") + g("C2")
    cur = rhu(c_sum * i, g("C_SHIFT") - g("A_SHIFT"))
    want = clip(rhu(a_sum * e + cur, g("A_SHIFT")), g("I_MAX"))
    assert out == want
    assert hal.irefs == [want]
    assert want == expected_eq42(regs, [e] * 4, [i] * 3)
    # the current taps sum to exactly one: a constant current passes through unchanged
    assert c_sum == 1 << g("C_SHIFT") and cur == i << g("A_SHIFT")
    assert bool(node.status & P.ST_SATURATED) == (abs(rhu(a_sum * e + cur, g("A_SHIFT"))) > g("I_MAX"))
    assert bool(node.status & P.ST_ERR_CLIPPED) == (abs(ref - pos) > g("ERR_MAX"))


def test_eq42_first_tick_matches_float_design():
    """The integer result agrees with the float taps of params.taps() within the compiler's bound."""
    comp = compile_design(EQ42)
    regs = comp.values
    e, adc = 1000, ADC_ZERO + 100
    node, hal, out = run_first_tick(regs, 0, adc, e)
    a_si = sum(comp.taps_si[k] for k in ("a0", "a1", "a2", "a3"))  # A per rad
    i_a = 100 * regs[INDEX["ADC_GAIN"]] * 2.0**-16
    want_a = a_si * e * 2 * math.pi / 2**24 + i_a
    assert abs(out * 2.0**-16 - want_a) <= comp.coef_error_lsb * 2.0**-16
    # sum a_j = (K1 - K0) C = d C / gain in A/rad
    assert math.isclose(a_si, 800 * 100 / 4.0, rel_tol=1e-9)


def test_eq42_first_tick_base_previous_ignores_measured_current():
    regs = REGS_PREV
    g = lambda name: regs[INDEX[name]]  # noqa: E731
    e = 2345
    node, hal, out = run_first_tick(regs, 0, ADC_ZERO + 500, e)
    a_sum = g("A0") + g("A1") + g("A2") + g("A3")
    assert out == clip(rhu(a_sum * e, g("A_SHIFT")), g("I_MAX"))  # x(k) = previous output = 0


@settings(max_examples=100, deadline=None)
@given(steps=st.lists(st.tuples(st.integers(-200_000, 200_000), st.integers(0, 4095)), min_size=2, max_size=6))
def test_eq42_sequence_follows_documented_formula(steps):
    regs = REGS_EQ42
    g = lambda name: regs[INDEX[name]]  # noqa: E731
    node, hal = make(regs, run=True, ref=0)
    es = xs = None
    for de, adc in steps:
        hal.enc = -de  # position units = enc << 1; e = 0 - pos
        hal.adc = adc
        e = clip(2 * de, g("ERR_MAX"))
        x = (adc - g("ADC_OFFSET")) * g("ADC_GAIN")
        if es is None:
            es, xs = [e] * 4, [x] * 3
        else:
            es = [e] + es[:3]
            xs = [x] + xs[:2]
        out = node.tick()
        assert out == expected_eq42(regs, es, xs)
        s = g("S0") * es[0] + g("S1") * es[1] + g("S2") * es[2] + g("SI") * (xs[0] - xs[1])
        assert node.law.sigma == s


def test_reenable_restarts_bumplessly():
    regs = REGS_EQ42
    g = lambda name: regs[INDEX[name]]  # noqa: E731
    node, hal = make(regs, run=True, ref=0)
    for enc in (10, -300, 77):
        hal.enc = enc
        node.tick()
    set_state(node, P.STATE_IDLE)
    node.tick()
    hal.enc = -500
    hal.adc = ADC_ZERO - 3
    set_state(node, P.STATE_RUN)
    out = node.tick()
    e, i = 1000, -3 * g("ADC_GAIN")
    assert out == expected_eq42(regs, [e] * 4, [i] * 3)
