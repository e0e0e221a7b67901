"""Metrics of a work-space run (Fig. 4) and its assertions. Definitions, per direction i:

* ``force``: F_s, the contact force magnitude pushing the tip out of direction i's wall (N).
* ``force_overshoot``: for each contact onset (F_s becomes > 0), the largest ``F_s - F_ref`` within
  ``workspace.force_settle`` seconds after it, in % of F_ref; the worst onset (0 if none).
* ``force_error_settled``: max |F_s - F_ref| over samples where the force branch has been active
  for at least ``force_settle`` and no scheduled event (a wall step, a mass change) happened in
  the last ``force_settle`` (N); None if never. The events' own effect is measured separately
  (``mass_change_force_dev``; ``force_max`` shows the largest force of the run).
* ``mass_change_force_dev``: max |F_s - F_ref| within 0.5 s after each scheduled mass change,
  over samples on the force branch (N).
* ``wall_step_force_dev``: the same after each scheduled wall step of the *other* direction (Fig. 4:
  the floor's drop at 2 s lets the tip go in y while x stays pressed on its wall) (N).
* ``position_overshoot``: max over tracking-branch samples of how far the tip is *ahead* of its
  reference in the reference's direction of travel (m).
* ``branch_switches``: number of switches between the tracking and force branches;
  ``branch_episodes``: the same with switches less than 50 ms apart counted once (a transition
  where both increments are nearly equal may flip for a few ticks: no hysteresis in eq. 48).
* ``control_tv_settled``: total variation per second of joint i's current over the samples where
  direction i's force branch is settled (see force_error_settled): chattering in force control.
* ``control_tv_per_s``: total variation of joint i's current per second (A/s).
* ``fixed_float_max_diff``: max |iref_fixed - iref_float| of joint i (A, and in iref LSB).
* impedance directions: ``impedance_force`` and ``impedance_displacement`` (x - x_ref), means over
  the last 10 % of the run, and ``impedance_residual`` = |F - D (x - x_ref)| (N): the target spring.
The scalar metrics used by assertions are the worst over both directions / joints.
"""

from __future__ import annotations

import numpy as np

from smctl.runlog.contract import IREF_LSB


def _direction_sign(ref):
    if ref.kind in ("step", "ramp"):
        return 1.0 if ref.position >= 0 else -1.0
    return 0.0


def compute_ws(rec, spec):
    ws = spec.workspace
    t = np.asarray(rec["t"])
    T = ws.controller.T
    out = {"ticks": int(len(t)), "directions": []}
    lsb = IREF_LSB
    events = [mc.time for mc in spec.plant.mass_changes] + [ts for w in spec.plant.walls for ts, _ in w.steps]
    for i, (pk, rk, fk, bk) in enumerate((("x", "xr", "fx", "bx"), ("y", "yr", "fy", "by"))):
        d = ws.directions[i]
        pos = np.asarray(rec[pk])
        ref = np.asarray(rec[rk])
        fs = -d.wall * np.asarray(rec[fk]) if d.wall else np.zeros_like(t)
        br = np.asarray(rec[bk])
        u = np.asarray(rec[f"u{i}"])
        m = {}
        fref = d.force
        onsets = np.nonzero((fs[1:] > 0) & (fs[:-1] <= 0))[0] + 1
        over = 0.0
        n_settle = int(round(ws.force_settle / T))
        if fref > 0:
            for k in onsets:
                win = fs[k:k + n_settle]
                over = max(over, float(np.max(win) - fref) / fref * 100.0)
        m["contacts"] = int(len(onsets))
        m["force_max"] = float(np.max(fs)) if len(fs) else 0.0
        m["force_overshoot"] = max(0.0, over)
        # force branch active for >= force_settle
        run = np.zeros(len(br), dtype=int)
        c = 0
        for k, b in enumerate(br):
            c = c + 1 if b else 0
            run[k] = c
        settled = run >= n_settle
        for te in events:
            settled &= ~((t >= te) & (t < te + ws.force_settle))
        m["force_error_settled"] = float(np.max(np.abs(fs[settled] - fref))) if settled.any() and fref > 0 else None
        dev = None
        for mc in spec.plant.mass_changes:
            win = (t >= mc.time) & (t < mc.time + 0.5) & (br == 1)
            if win.any():
                v = float(np.max(np.abs(fs[win] - fref)))
                dev = v if dev is None else max(dev, v)
        m["mass_change_force_dev"] = dev
        dev = None
        other = 1 - i
        for w in spec.plant.walls:
            if w.direction != "xy"[other]:
                continue
            for ts, _z in w.steps:
                win = (t >= ts) & (t < ts + 0.5) & (br == 1)
                if win.any():
                    v = float(np.max(np.abs(fs[win] - fref)))
                    dev = v if dev is None else max(dev, v)
        m["wall_step_force_dev"] = dev
        s = _direction_sign(d.reference)
        track = br == 0
        ahead = (pos - ref) * s
        m["position_overshoot"] = float(max(0.0, np.max(ahead[track]))) if (s and track.any()) else 0.0
        sw = np.nonzero(np.diff(br))[0]
        m["branch_switches"] = int(len(sw))
        m["branch_episodes"] = int(len(sw) and 1 + np.count_nonzero(np.diff(sw) * T >= 0.05))
        du = np.abs(np.diff(u))
        ok = settled[1:] & settled[:-1]
        m["control_tv_settled"] = float(du[ok].sum() / (ok.sum() * T)) if ok.any() else None
        m["control_tv_per_s"] = float(np.sum(np.abs(np.diff(u))) / (len(u) * T)) if len(u) > 1 else 0.0
        diff = np.abs(np.asarray(rec[f"fix{i}"]) - np.asarray(rec[f"flt{i}"]))
        kmax = int(np.argmax(diff)) if len(diff) else 0
        m["fixed_float_max_diff"] = float(diff[kmax]) if len(diff) else None
        m["fixed_float_max_lsb"] = float(diff[kmax] / lsb) if len(diff) else None
        m["fixed_float_max_at"] = float(t[kmax]) if len(diff) else None
        if d.mode == "impedance":
            # the target impedance at rest: F = D (x - x_ref), over the last 10 % of the run
            last = t >= t[-1] * 0.9
            f_world = np.asarray(rec[fk])[last].mean()
            disp = (pos[last] - ref[last]).mean()
            m["impedance_force"] = float(f_world)
            m["impedance_displacement"] = float(disp)
            m["impedance_residual"] = float(abs(f_world - d.stiffness * disp))
        out["directions"].append(m)

    def worst(key):
        vals = [m[key] for m in out["directions"] if m[key] is not None]
        return max(vals) if vals else None

    imp = [m["impedance_residual"] for m in out["directions"] if "impedance_residual" in m]
    out["impedance_residual"] = max(imp) if imp else None
    for key in ("force_overshoot", "force_error_settled", "mass_change_force_dev", "wall_step_force_dev", "position_overshoot",
                "branch_switches", "branch_episodes", "control_tv_settled", "control_tv_per_s", "fixed_float_max_diff", "fixed_float_max_lsb"):
        out[key] = worst(key)
    return out
