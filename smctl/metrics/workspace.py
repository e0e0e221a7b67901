"""Metrics of a work-space run (Fig. 4). Definitions, per direction i:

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
* ``settled``: joint i's current is at the current limit on at most metrics.settle_saturation (20 %)
  of the ticks after metrics.late_start (``late_saturated_share``); ``settle_problem`` says which joint is not. A run
  that does not settle fails unless its spec asserts ``settled: false``.
The scalar metrics used by assertions are the worst over both directions / joints.

Computed online (:class:`WsMetrics`), chunk by chunk of the per-tick record, with bounded memory:
windows that cross a chunk's end (a contact onset's settling window, a run of the force branch,
pairs of ticks) carry over; only an impedance direction's last tenth of the run needs samples at
the end, and those go to anonymous temporary files. :func:`compute_ws` is the same on a whole
record. The names are registered in :mod:`smctl.metrics`.
"""

from __future__ import annotations

import tempfile

import numpy as np

from smctl.metrics.joint import nanmax
from smctl.runlog.contract import IREF_LSB

#: the record's columns (smctl.sim.controllers.workspace): time, tip, reference, true contact forces,
#: the currents that drive the plant, the branches, the fixed and the float currents
REC_KEYS = ("t", "x", "y", "xr", "yr", "fx", "fy", "u0", "u1", "bx", "by", "fix0", "fix1", "flt0", "flt1")
_DIRS = (("x", "xr", "fx", "bx"), ("y", "yr", "fy", "by"))


def _direction_sign(ref):
    if ref.kind in ("step", "ramp"):
        return 1.0 if ref.position >= 0 else -1.0
    return 0.0


class _Direction:
    """The running state of one direction's metrics."""

    def __init__(self, i, spec):
        ws = spec.workspace
        d = ws.directions[i]
        self.i = i
        self.d = d
        self.T = ws.controller.T
        self.fref = d.force
        self.n_settle = int(round(ws.force_settle / self.T))
        self.force_settle = ws.force_settle
        self.events = [mc.time for mc in spec.plant.mass_changes] + [ts for w in spec.plant.walls for ts, _ in w.steps]
        self.mass_times = [mc.time for mc in spec.plant.mass_changes]
        other = "xy"[1 - i]
        self.step_times = [ts for w in spec.plant.walls if w.direction == other for ts, _z in w.steps]
        self.sign = _direction_sign(d.reference)
        self.late_start = spec.metrics.late_start
        self.limit = spec.actuator.current_limit
        self.late_n = 0
        self.late_sat = 0
        self.settle_saturation = spec.metrics.settle_saturation
        self.fs_prev = None
        self.contacts = 0
        self.force_max = None
        self.over = 0.0
        self.windows = []  # open settling windows of contact onsets: [end tick (exclusive), max F_s so far]
        self.run = 0  # ticks the force branch has been active, up to the last tick fed
        self.err_settled = None
        self.mass_dev = None
        self.step_dev = None
        self.ahead = None
        self.br_prev = None
        self.switches = 0
        self.last_switch = None
        self.gaps = 0  # switches at least 50 ms after the one before
        self.u_prev = None
        self.settled_prev = False
        self.tv_settled = 0.0
        self.n_settled_pairs = 0
        self.tv = 0.0
        self.ff_max = None
        self.ff_at = None
        self.impedance = d.mode == "impedance"
        self._tail = [tempfile.TemporaryFile() for _ in range(3)] if self.impedance else None  # t, F, x - x_ref

    def feed(self, k0, t, cols):
        i = self.i
        pk, rk, fk, bk = _DIRS[i]
        d = self.d
        n = len(t)
        pos, ref = cols[pk], cols[rk]
        f = cols[fk]
        fs = -d.wall * f if d.wall else np.zeros_like(t)
        br = cols[bk]
        u = cols[f"u{i}"]
        fref = self.fref
        # contact onsets (F_s becomes > 0, from the second tick of the run on) and their settling windows
        prev = np.empty(n)
        prev[0] = self.fs_prev if self.fs_prev is not None else np.inf  # (no onset at the run's first tick)
        prev[1:] = fs[:-1]
        onsets = np.nonzero((fs > 0) & (prev <= 0))[0]
        self.contacts += len(onsets)
        self.force_max = nanmax(self.force_max, float(np.max(fs)))
        if fref > 0:
            k1 = k0 + n
            still = []
            for w in self.windows:
                end = min(w[0], k1)
                w[1] = nanmax(w[1], float(np.max(fs[:end - k0])))
                (still.append(w) if w[0] > k1 else self._close(w))
            for k in onsets:
                end = k0 + int(k) + self.n_settle
                w = [end, float(np.max(fs[k:end - k0]))]
                (still.append(w) if end > k1 else self._close(w))
            self.windows = still
        self.fs_prev = float(fs[-1])
        # the force branch's run length, and the settled samples (no scheduled event in the last force_settle)
        idx = np.arange(n)
        last_zero = np.maximum.accumulate(np.where(br == 0, idx, -1))
        run = np.where(last_zero >= 0, idx - last_zero, self.run + idx + 1)
        self.run = int(run[-1])
        settled = run >= self.n_settle
        for te in self.events:
            settled &= ~((t >= te) & (t < te + self.force_settle))
        if fref > 0 and settled.any():
            self.err_settled = nanmax(self.err_settled, float(np.max(np.abs(fs[settled] - fref))))
        on_force = br == 1
        for times, attr in ((self.mass_times, "mass_dev"), (self.step_times, "step_dev")):
            for te in times:
                win = (t >= te) & (t < te + 0.5) & on_force
                if win.any():
                    setattr(self, attr, nanmax(getattr(self, attr), float(np.max(np.abs(fs[win] - fref)))))
        if self.sign:
            track = br == 0
            if track.any():
                self.ahead = nanmax(self.ahead, float(np.max(((pos - ref) * self.sign)[track])))
        # branch switches (pairs of ticks whose branch differs), also across the chunk's start
        b_all = br if self.br_prev is None else np.concatenate(([self.br_prev], br))
        base = k0 if self.br_prev is None else k0 - 1
        sw = np.nonzero(np.diff(b_all))[0] + base
        if len(sw):
            self.switches += len(sw)
            gaps = np.diff(sw if self.last_switch is None else np.concatenate(([self.last_switch], sw)))
            self.gaps += int(np.count_nonzero(gaps * self.T >= 0.05))
            self.last_switch = int(sw[-1])
        self.br_prev = br[-1]
        # current total variation: every pair, and the pairs of settled ticks
        u_all = u if self.u_prev is None else np.concatenate(([self.u_prev], u))
        s_all = settled if self.u_prev is None else np.concatenate(([self.settled_prev], settled))
        du = np.abs(np.diff(u_all))
        ok = s_all[1:] & s_all[:-1]
        self.tv += float(np.sum(du))
        if ok.any():
            self.tv_settled += float(du[ok].sum())
            self.n_settled_pairs += int(ok.sum())
        self.u_prev = float(u[-1])
        self.settled_prev = bool(settled[-1])
        late = t >= self.late_start
        self.late_n += int(np.count_nonzero(late))
        self.late_sat += int(np.count_nonzero(np.abs(u[late]) >= self.limit * (1.0 - 1e-12)))
        diff = np.abs(cols[f"fix{i}"] - cols[f"flt{i}"])
        k = int(np.argmax(diff))
        if self.ff_max is None or diff[k] > self.ff_max or (diff[k] != diff[k] and self.ff_max == self.ff_max):
            self.ff_max, self.ff_at = float(diff[k]), float(t[k])
        if self.impedance:
            for fh, col in zip(self._tail, (t, f, pos - ref)):
                np.ascontiguousarray(col, dtype=np.float64).tofile(fh)

    def _close(self, w):
        self.over = nanmax(self.over, (w[1] - self.fref) / self.fref * 100.0)

    def result(self, n, t_last):
        T = self.T
        for w in self.windows:
            self._close(w)
        self.windows = []
        m = {}
        m["contacts"] = int(self.contacts)
        m["force_max"] = self.force_max if self.force_max is not None else 0.0
        m["force_overshoot"] = max(0.0, self.over)
        m["force_error_settled"] = self.err_settled
        m["mass_change_force_dev"] = self.mass_dev
        m["wall_step_force_dev"] = self.step_dev
        m["position_overshoot"] = float(max(0.0, self.ahead)) if (self.sign and self.ahead is not None) else 0.0
        m["branch_switches"] = int(self.switches)
        m["branch_episodes"] = int(self.switches and 1 + self.gaps)
        m["control_tv_settled"] = float(self.tv_settled / (self.n_settled_pairs * T)) if self.n_settled_pairs else None
        m["control_tv_per_s"] = float(self.tv / (n * T)) if n > 1 else 0.0
        m["fixed_float_max_diff"] = self.ff_max
        m["fixed_float_max_lsb"] = float(self.ff_max / IREF_LSB) if self.ff_max is not None else None
        m["fixed_float_max_at"] = self.ff_at
        m["late_saturated_share"] = share = self.late_sat / self.late_n if self.late_n else None
        m["settled"] = share <= self.settle_saturation if share is not None else None
        if self.impedance:
            # the target impedance at rest: F = D (x - x_ref), over the last 10 % of the run
            cols = []
            for fh in self._tail:
                fh.flush()
                fh.seek(0)
            tt = np.fromfile(self._tail[0], dtype=np.float64)
            k = int(np.searchsorted(tt, t_last * 0.9, side="left"))  # (t increases: the first t >= 0.9 t_last)
            del tt
            for fh in self._tail[1:]:
                fh.seek(8 * k)
                cols.append(np.fromfile(fh, dtype=np.float64))
            f_world = cols[0].mean()
            disp = cols[1].mean()
            m["impedance_force"] = float(f_world)
            m["impedance_displacement"] = float(disp)
            m["impedance_residual"] = float(abs(f_world - self.d.stiffness * disp))
        return m

    def close(self):
        for fh in self._tail or ():
            fh.close()


class WsMetrics:
    """The metrics of a work-space run, fed the per-tick record chunk by chunk.

    ``feed(cols)`` takes a dict of float64 arrays of equal length keyed by :data:`REC_KEYS` (the next
    ticks); :meth:`result` gives the metrics of everything fed so far (the worst direction at the top
    level, each direction under ``directions``)."""

    def __init__(self, spec):
        self.dirs = [_Direction(i, spec) for i in range(2)]
        self.n = 0
        self.t_last = None

    def feed(self, cols):
        t = cols["t"]
        if not len(t):
            return
        for d in self.dirs:
            d.feed(self.n, t, cols)
        self.n += len(t)
        self.t_last = float(t[-1])

    def result(self):
        out = {"ticks": int(self.n), "directions": [d.result(self.n, self.t_last) for d in self.dirs]}

        def worst(key):
            vals = [m[key] for m in out["directions"] if m[key] is not None]
            return max(vals) if vals else None

        shares = [(i, m["late_saturated_share"]) for i, m in enumerate(out["directions"])
                  if m["late_saturated_share"] is not None]
        out["late_saturated_share"] = max((s for _i, s in shares), default=None)
        bad = [f"joint {j + 1}'s current is at the current limit on {100 * s:.0f} % of the late ticks"
               for j, s in shares if s > self.dirs[j].settle_saturation]
        out["settled"] = not bad if shares else None
        out["settle_problem"] = "; ".join(bad) or None
        imp = [m["impedance_residual"] for m in out["directions"] if "impedance_residual" in m]
        out["impedance_residual"] = max(imp) if imp else None
        for key in ("force_overshoot", "force_error_settled", "mass_change_force_dev", "wall_step_force_dev",
                    "position_overshoot", "branch_switches", "branch_episodes", "control_tv_settled",
                    "control_tv_per_s", "fixed_float_max_diff", "fixed_float_max_lsb"):
            out[key] = worst(key)
        return out

    def close(self):
        for d in self.dirs:
            d.close()


def compute_ws(rec, spec):
    """The metrics of a whole work-space record (a dict of columns keyed by :data:`REC_KEYS`)."""
    acc = WsMetrics(spec)
    try:
        acc.feed({k: np.asarray(rec[k], dtype=np.float64) for k in REC_KEYS})
        return acc.result()
    finally:
        acc.close()
