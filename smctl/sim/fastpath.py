"""The single-axis fast path: :func:`smctl.sim.loop.ticks` specialised for one joint on the Python firmware,
for a plant that changes its state lists in place (``stable_lists``: the loop holds them).

Fig. 1a runs 500 000 ticks of a 1 MHz law with a host cycle every 1 000 of them, so the loop's own
overhead is most of a run. This is the general loop with the joint controller's tick
(:meth:`smctl.sim.controllers.joint.JointController.tick`) inlined for one axis and everything looked
up once: the rare per-tick work (the log, progress, the divergence check) behind one comparison,
the event pump called only when an event is due, the record's ``t`` made after the loop (``k T``,
the same floats) and its ``u`` the same array as the law output that drives the plant
(:meth:`~smctl.sim.controllers.joint.JointController.flush`).

:func:`select` chooses it automatically; ``tests/test_fastpath.py`` checks that it writes exactly
the same log (every message, byte for byte) and the same metrics as the general loop.
"""

from __future__ import annotations

from smctl._signals import sigint_held
from smctl.runlog.contract import IREF_LSB, POS_LSB

#: set False to always use the general loop (tests compare the two)
ENABLED = True


def select(ctl):
    """The fast path's tick loop for this controller, or None where it does not apply."""
    from smctl.sim.controllers.joint import JointController

    if (ENABLED and type(ctl) is JointController and len(ctl.axes) == 1 and ctl.firmware.name == "python"
            and getattr(ctl.plant, "stable_lists", False) and not ctl.plant.scheduled_events()):
        return ticks
    return None


def ticks(ctl, pump, n, T_ns, T, t0, decim, prog, event):
    """The ticks of a one-axis joint run: (status, stop_k, message), as :func:`smctl.sim.loop.ticks`."""
    plant = ctl.plant
    a = ctl.axes[0]
    a.fast_record = True
    runs_fixed = ctl.runs_fixed
    q = plant.q
    qd = plant.qd
    cur = plant.cur
    us = ctl.us
    j = a.j
    drive = a.drive
    hal = a.hal
    tick = drive.tick
    flaw = a.flaw
    exact = a.exact
    step = flaw.step_exact if exact else flaw.step
    acceleration = plant.acceleration if exact else None  # (law 17's exact dsigma/dt only)
    load_current = plant.load_current
    C = a.C
    adc_off = hal.adc_offset
    adc_lsb = a.adc_lsb
    fw_active = a.fw_active
    rec = a.rec
    r_x1, r_u = rec["x1"].append, rec["u"].append
    r_xr, r_sig = rec["xr"].append, rec["sigma"].append
    r_fx, r_fl = rec["iref_fixed"].append, rec["iref_float"].append
    log_tick = a.log_tick
    advance = plant.advance
    pos_lsb = POS_LSB
    iref_lsb = IREF_LSB
    bus = pump.bus
    next_log = 0
    next_prog = 0
    next_rare = 0
    t_ns = t0
    run_until = pump.run_until
    for k in range(n):
        if t_ns >= pump.next_host or t_ns >= bus.next_ns:  # (most ticks of Fig. 1a have no event)
            run_until(t_ns)
        t = k * T
        hal.now_ns = t_ns
        x1 = q[j]
        x2 = qd[j]
        tick()
        xr = drive.ref_pos * pos_lsb
        sigma_true = C * (xr - x1) + (drive.ref_vel * pos_lsb - x2)
        if exact:
            acc = acceleration(t, cur[j])
            u_float = step(sigma_true, -C * x2 - acc)
        else:
            u_float = step(drive.err * pos_lsb, (drive.adc - adc_off) * adc_lsb)
        iref_fixed = drive.iref * iref_lsb
        u = iref_fixed if runs_fixed else u_float
        us[j] = u
        r_x1(x1)
        r_xr(xr)
        r_sig(sigma_true)
        if fw_active:
            r_fx(iref_fixed)
            r_fl(u_float)
        else:
            r_u(u)
        if k == next_rare:
            if k == next_log:  # (cur[j] is still the current held over the last interval)
                log_tick(t_ns, t, x1, x2, cur[j], load_current(t), xr, sigma_true, iref_fixed, u_float)
                next_log += decim
            if k == next_prog:
                next_prog += 0x4000
                prog.update(k)
                if k and not k & 0xFFFF:  # (65536 ticks: the record goes to the metrics, as in the general loop)
                    with sigint_held():
                        ctl.flush(T)
                if ctl.diverged():
                    return "failed", k, f"diverged at t = {t:.6f} s (q = {q!r})"
            next_rare = next_log if next_log < next_prog else next_prog
        advance(t, T, us)
        t_ns += T_ns
    pump.drain(t0 + n * T_ns)
    return "ok", n, ""
