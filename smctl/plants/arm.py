"""The n-link arm driven by joint currents, with contact walls (eq. 45) and mass changes (Fig. 4).

The arm model itself (mass matrix, bias torques, the two-link closed form) is :mod:`smctl.plants.arm_model`.
"""

from __future__ import annotations

import math

from smctl.plants.arm_model import Arm2, ArmModel, solve


class Wall:
    """A contact wall of eq. (45) in one work-space direction, moving as the spec says."""

    def __init__(self, axis, side, position, rate=0.0, steps=(), stiffness=10000.0, damping=0.1):
        self.axis = axis  # 0 = x, 1 = y
        self.side = side
        self.position0 = position
        self.rate = rate
        self.steps = sorted(steps)
        self.H = stiffness
        self.k = damping

    def position(self, t):
        z = self.position0 + self.rate * t
        for ts, zs in self.steps:
            if t >= ts:
                z = zs + self.rate * t
        return z

    def force(self, t, z, zd):
        """Force on the tip along the wall's direction (N): ``-side * F`` with F of eq. (45)."""
        side = self.side
        dz = side * (z - self.position(t))  # penetration
        if dz <= 0.0:
            return 0.0
        ddz = side * (zd - self.rate)
        f = 1.0 + self.k * ddz
        if f <= 0.0:
            return 0.0
        return -side * self.H * f * dz**1.5


class ArmPlant:
    """An arm (smctl.plants.arm_model) driven by joint currents: ``tau_j = KT_j i_j``; contact walls; mass changes.

    Mass changes take effect at the first control tick at or after their time. ``advance`` replaces
    ``q``, ``qd``, ``cur``, ``force``, ``tip`` and ``tip_velocity`` with new objects rather than
    changing them (the work-space run hands them to its log writer, which encodes them later).
    """

    stable_lists = False  # advance replaces q, qd, cur, force, tip and tip_velocity

    def __init__(self, model, torque_constant, q0, qd0=None, integration_step=2.5e-4, walls=(), mass_changes=()):
        self.model = model
        self.n = model.n
        self.kt = list(torque_constant)
        self.q = list(q0)
        self.qd = list(qd0) if qd0 else [0.0] * self.n
        self.cur = [0.0] * self.n
        self.h_max = integration_step
        self.walls = list(walls)
        self.mass_changes = sorted(mass_changes)  # (time, link, mass)
        self.force = [0.0, 0.0]
        self._wall_terms = None  # _advance2's view of the walls (they do not change during a run)
        # the tip's position and velocity (m, m/s) at the current state, kept by advance()
        self.tip = tuple(model.tip(self.q)) if hasattr(model, "tip") else None
        self.tip_velocity = tuple(model.tip_velocity(self.q, self.qd)) if hasattr(model, "tip_velocity") else None

    def load_current(self, t):
        return 0.0

    def scheduled_events(self):
        """The mass changes still to come, as ``(time, text)`` for the run's event log."""
        return [(time, f"link {link} mass -> {mass} kg") for time, link, mass in self.mass_changes]

    def contact_force(self, t, q, qd):
        if not self.walls:
            return (0.0, 0.0)
        x, y = self.model.tip(q)
        vx, vy = self.model.tip_velocity(q, qd)
        f = [0.0, 0.0]
        for w in self.walls:
            f[w.axis] += w.force(t, (x, y)[w.axis], (vx, vy)[w.axis])
        return f

    def _f(self, t, q, qd, tau):
        return self.model.accel(q, qd, tau, self.contact_force(t, q, qd))

    def advance(self, t, dt, us):
        while self.mass_changes and self.mass_changes[0][0] <= t + 1e-12:
            _, link, mass = self.mass_changes.pop(0)
            self.model.m[link] = mass
        self.cur = list(us)
        tau = [kt * i for kt, i in zip(self.kt, us)]
        n = max(1, math.ceil(dt / self.h_max - 1e-9))
        h = dt / n
        if self.n == 2 and hasattr(self.model, "accel_scalars"):
            self._advance2(t, h, n, tau[0], tau[1])
            return
        q, qd = self.q, self.qd
        N = self.n
        for i in range(n):
            ti = t + i * h
            a1 = self._f(ti, q, qd, tau)
            q2 = [q[j] + 0.5 * h * qd[j] for j in range(N)]
            v2 = [qd[j] + 0.5 * h * a1[j] for j in range(N)]
            a2 = self._f(ti + 0.5 * h, q2, v2, tau)
            q3 = [q[j] + 0.5 * h * v2[j] for j in range(N)]
            v3 = [qd[j] + 0.5 * h * a2[j] for j in range(N)]
            a3 = self._f(ti + 0.5 * h, q3, v3, tau)
            q4 = [q[j] + h * v3[j] for j in range(N)]
            v4 = [qd[j] + h * a3[j] for j in range(N)]
            a4 = self._f(ti + h, q4, v4, tau)
            q = [q[j] + h / 6.0 * (qd[j] + 2 * v2[j] + 2 * v3[j] + v4[j]) for j in range(N)]
            qd = [qd[j] + h / 6.0 * (a1[j] + 2 * a2[j] + 2 * a3[j] + a4[j]) for j in range(N)]
        self.q, self.qd = q, qd
        self.force = list(self.contact_force(t + dt, q, qd))
        if self.tip is not None:
            self.tip = tuple(self.model.tip(q))
            self.tip_velocity = tuple(self.model.tip_velocity(q, qd))

    def _advance2(self, t, h, n, tau1, tau2):
        """RK4 of the two-link closed form with the walls, fused into one function of scalars.

        The same maths as ``Arm2.accel_scalars`` and ``Wall.force`` (tests/test_arm.py checks this
        path against the generic integration); the mass-matrix constants are computed once per call.
        """
        model = self.model
        l1, l2 = model.l
        m1, m2 = model.m
        g0 = model.g0
        jr1, jr2 = model.jr
        A = (m1 + m2) * l1 * l1 + m2 * l2 * l2 + jr1  # M11 = A + 2 B cos q2
        B = m2 * l1 * l2  # M12 = D + B cos q2, Coriolis h = B sin q2
        D = m2 * l2 * l2
        M22 = D + jr2
        G1 = (m1 + m2) * g0 * l1
        G2 = m2 * g0 * l2
        walls = self._wall_terms
        if walls is None or len(walls) != len(self.walls):
            walls = self._wall_terms = tuple((w.axis, w.side, w.H, w.k, w.rate, w.position0,
                                              tuple(w.steps) if w.steps else None) for w in self.walls)
        cos, sin = math.cos, math.sin

        def wall_forces(ts, x, y, vx, vy):
            """Wall.force of every wall at the tip (x, y) moving at (vx, vy), summed per direction."""
            fx = fy = 0.0
            for axis, side, H, kd, rate, z0, steps in walls:
                if axis:
                    z, zd = y, vy
                else:
                    z, zd = x, vx
                if steps is not None:  # Wall.position: the last step reached, moving at the rate
                    for t_step, z_step in steps:
                        if ts >= t_step:
                            z0 = z_step
                dz = side * (z - (z0 + rate * ts))  # penetration
                if dz > 0.0:
                    f = 1.0 + kd * (side * (zd - rate))
                    if f > 0.0:
                        if axis:
                            fy += -side * H * f * dz**1.5
                        else:
                            fx += -side * H * f * dz**1.5
            return fx, fy

        def accel(ts, q1, q2, v1, v2):
            c1, s1 = cos(q1), sin(q1)
            c12, s12 = cos(q1 + q2), sin(q1 + q2)
            c2, s2 = cos(q2), sin(q2)
            if walls:  # the tip (Arm2.tip, Arm2.tip_velocity) and the walls' forces on it
                w12 = v1 + v2
                fx, fy = wall_forces(ts, l1 * c1 + l2 * c12, l1 * s1 + l2 * s12,
                                     -l1 * s1 * v1 - l2 * s12 * w12, l1 * c1 * v1 + l2 * c12 * w12)
            else:
                fx = fy = 0.0
            M12 = D + B * c2
            M11 = A + 2.0 * B * c2
            hc = B * s2
            r1 = tau1 - (-hc * (2.0 * v1 * v2 + v2 * v2) + G1 * c1 + G2 * c12) + (-l1 * s1 - l2 * s12) * fx \
                + (l1 * c1 + l2 * c12) * fy
            r2 = tau2 - (hc * v1 * v1 + G2 * c12) + (-l2 * s12) * fx + (l2 * c12) * fy
            det = M11 * M22 - M12 * M12
            return (M22 * r1 - M12 * r2) / det, (M11 * r2 - M12 * r1) / det

        q1, q2 = self.q
        v1, v2 = self.qd
        hh = 0.5 * h
        h6 = h / 6.0
        for i in range(n):
            ti = t + i * h
            a11, a12 = accel(ti, q1, q2, v1, v2)
            b1, b2 = v1 + hh * a11, v2 + hh * a12
            a21, a22 = accel(ti + hh, q1 + hh * v1, q2 + hh * v2, b1, b2)
            c1, c2 = v1 + hh * a21, v2 + hh * a22
            a31, a32 = accel(ti + hh, q1 + hh * b1, q2 + hh * b2, c1, c2)
            d1, d2 = v1 + h * a31, v2 + h * a32
            a41, a42 = accel(ti + h, q1 + h * c1, q2 + h * c2, d1, d2)
            q1 += h6 * (v1 + 2 * b1 + 2 * c1 + d1)
            q2 += h6 * (v2 + 2 * b2 + 2 * c2 + d2)
            v1 += h6 * (a11 + 2 * a21 + 2 * a31 + a41)
            v2 += h6 * (a12 + 2 * a22 + 2 * a32 + a42)
        self.q = [q1, q2]
        self.qd = [v1, v2]
        # the tip and the contact force at the new state (as contact_force computes them)
        c1, s1 = cos(q1), sin(q1)
        c12, s12 = cos(q1 + q2), sin(q1 + q2)
        w12 = v1 + v2
        self.tip = x, y = (l1 * c1 + l2 * c12, l1 * s1 + l2 * s12)
        self.tip_velocity = vx, vy = (-l1 * s1 * v1 - l2 * s12 * w12, l1 * c1 * v1 + l2 * c12 * w12)
        self.force = list(wall_forces(t + n * h, x, y, vx, vy)) if walls else [0.0, 0.0]


def nominal_gains(spec, masses=None):
    """Default nominal G*Bi per joint: ``KT_j (M^-1)_jj`` at the initial pose, the joint's own
    acceleration per ampere of its own current with the other joints' currents held (their effect is
    the coupling disturbance). ``KT_j / M_jj`` would leave out the coupling through the other joints'
    inertia; docs/choices.md compares the two on the shipped arm. ``masses``: the links' masses
    instead of the spec's (:func:`mass_states`)."""
    p = spec.plant
    model = ArmModel([l.length for l in p.links], masses or [l.mass for l in p.links], p.rotor_inertia, p.gravity)
    M = model.mass_matrix(p.initial_position)
    n = len(M)
    gains = []
    for j, kt in enumerate(p.torque_constant):
        e = [1.0 if k == j else 0.0 for k in range(n)]
        gains.append(kt * solve(M, e)[j])
    return gains


def mass_states(plant):
    """The links' masses after each scheduled mass change, in time order, with what the change is:
    ``[(j, label, masses)]`` (``j`` the change's index in ``plant.mass_changes``; at the initial pose)."""
    masses = [l.mass for l in plant.links]
    out = []
    for j, ch in sorted(enumerate(plant.mass_changes), key=lambda jc: jc[1].time):
        if 0 <= ch.link < len(masses):
            masses[ch.link] = ch.mass
            out.append((j, f"after the mass change at {ch.time:g} s (link {ch.link}: {ch.mass:g} kg, at the "
                           "initial pose)", list(masses)))
    return out


def build(spec):
    """The plant of a spec with ``plant.kind: arm``."""
    p = spec.plant
    cls = Arm2 if len(p.links) == 2 else ArmModel
    model = cls([l.length for l in p.links], [l.mass for l in p.links], p.rotor_inertia, p.gravity)
    walls = [Wall(0 if w.direction == "x" else 1, w.side, w.position, w.rate, w.steps, w.stiffness, w.damping)
             for w in p.walls]
    changes = [(m.time, m.link, m.mass) for m in p.mass_changes]
    return ArmPlant(model, p.torque_constant, p.initial_position, p.initial_velocity, p.integration_step, walls, changes)
