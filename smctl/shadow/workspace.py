"""Float64 reference of the two-axis work-space controller (Table 3 row 4, (43)-(48)).

One law for every task (eq. 48): ``iref = sat[i + Omega f(sigma)]``; the tasks differ only in the
sliding-mode function, and each gives a work-space acceleration increment per direction:

* tracking (Table 3 row 4): ``sigma_p = C (x_ref - x) + d(x_ref - x)/dt`` (difference of samples),
  ``da_p = ((1 + T d) sigma_p(k) - sigma_p(k-1)) / T``;
* force (46)-(47): ``sigma_F = F_ref - F_s`` (F_s the contact force magnitude, pushing the tip out
  of the wall), ``da_F = s ((1 + T d_F) sigma_F(k) - sigma_F(k-1)) / (T H1)`` along the wall's
  inward direction ``s``; H1 is the nominal gain of the contact force on the acceleration, which
  for (45) is ``H k dz^1.5 ~ k F_ref`` at the operating point (docs/paper.md, section 10.3);
* impedance (Table 2, first order, M_d = 0): ``sigma_I = (D_d e + K_d de/dt + F) / K_d`` with
  e = x_ref - x and F the force on the tip, through the tracking increment ("the same as for the
  trajectory tracking", section 4.4): on sigma_I = 0 the tip is a spring D_d and damper K_d about
  its reference;
* compliance (48): per direction with a wall, the increment is the ``max`` of the position and force
  increments in the coordinate pointing out of the wall (``min`` in world coordinates when the wall
  stops motion in +direction): track until the force reaches its reference, then hold the force.

The work-space increments are mapped to joint currents with the *nominal* model, as the paper
does: ``di = KT^-1 M_n Jaco(q)^-1 da`` with M_n the nominal inertia matrix (constant).
"""

from __future__ import annotations

import math


def fk(l1, l2, q1, q2):
    return l1 * math.cos(q1) + l2 * math.cos(q1 + q2), l1 * math.sin(q1) + l2 * math.sin(q1 + q2)


def jacobian(l1, l2, q1, q2):
    s1, c1 = math.sin(q1), math.cos(q1)
    s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
    return ((-l1 * s1 - l2 * s12, -l2 * s12), (l1 * c1 + l2 * c12, l2 * c12))


class FloatWorkspace2:
    """Work-space law for a two-link arm: tracking, force, impedance and compliance per direction.

    ``modes[i]`` in {"tracking", "force", "compliance", "impedance"}; ``walls[i]`` is the inward
    sign s (+1: the wall stops motion in +direction) or 0 when there is none.
    """

    def __init__(self, T, l1, l2, C, d, d_force, h1, f_ref, walls, modes, m_nom, kt, limit,
                 base="measured", damping=(0.0, 0.0)):
        self.T = T
        self.l1, self.l2 = l1, l2
        self.C = list(C)
        self.d = list(d)
        self.d_force = list(d_force)
        self.h1 = list(h1)
        self.f_ref = list(f_ref)
        self.walls = list(walls)
        self.modes = list(modes)
        # B = KT^-1 M_n: joint currents per joint acceleration
        self.B = [[m_nom[r][c] / kt[r] for c in range(2)] for r in range(2)]
        self.limit = limit
        self.base_measured = base == "measured"
        self.damping = list(damping)  # K_d of impedance directions (their C is D_d / K_d)
        self.e1 = None
        self.sp1 = [0.0, 0.0]
        self.sf1 = [0.0, 0.0]
        self.u = [0.0, 0.0]
        self.sigma = [0.0, 0.0]
        self.branch = ["position", "position"]
        self.saturated = [False, False]
        self.x = (0.0, 0.0)  # the tip position of the last step

    def step(self, q, i_meas, f_meas, x_ref, v_ref=(0.0, 0.0)):
        """q (rad), measured currents (A), contact force on the tip (N, world x/y), reference (m).

        Also keeps the tip position it computed from ``q`` in ``self.x``.
        """
        T = self.T
        l1, l2 = self.l1, self.l2
        q1, q2 = q[0], q[1]
        s1, c1 = math.sin(q1), math.cos(q1)
        s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
        self.x = x = (l1 * c1 + l2 * c12, l1 * s1 + l2 * s12)  # fk(l1, l2, q1, q2)
        e = [x_ref[0] - x[0], x_ref[1] - x[1]]
        if self.e1 is None:
            self.e1 = e[:]
            self.sp1 = [self.C[i] * e[i] for i in range(2)]
            self.sf1 = [self._sigma_f(i, f_meas) for i in range(2)]
        e1, sp1, sf1 = self.e1, self.sp1, self.sf1
        C, d, d_force, h1 = self.C, self.d, self.d_force, self.h1
        walls, modes, f_ref = self.walls, self.modes, self.f_ref
        branch, sigma = self.branch, self.sigma
        da = [0.0, 0.0]
        for i in (0, 1):
            ei = e[i]
            sp = C[i] * ei + (ei - e1[i]) / T
            mode = modes[i]
            if mode == "impedance":
                sp += f_meas[i] / self.damping[i]
            dap = ((1.0 + T * d[i]) * sp - sp1[i]) / T
            sp1[i] = sp
            s = walls[i]
            if s:
                sf = f_ref[i] - (-s * f_meas[i])  # _sigma_f: the force pushing the tip out of the wall
                daf = s * ((1.0 + T * d_force[i]) * sf - sf1[i]) / (T * h1[i])
            else:
                sf = daf = 0.0
            sf1[i] = sf
            if mode == "force" and s:
                da[i], branch[i], sigma[i] = daf, "force", sf
            elif mode == "compliance" and s:
                # max in the coordinate pointing out of the wall (-s): world min for s = +1
                if -s * dap >= -s * daf:
                    da[i], branch[i], sigma[i] = dap, "position", sp
                else:
                    da[i], branch[i], sigma[i] = daf, "force", sf
            else:
                da[i], branch[i], sigma[i] = dap, "position", sp
        self.e1 = e
        # jacobian(l1, l2, q1, q2)
        j00, j01 = -l1 * s1 - l2 * s12, -l2 * s12
        j10, j11 = l1 * c1 + l2 * c12, l2 * c12
        det = j00 * j11 - j01 * j10
        dq0 = (j11 * da[0] - j01 * da[1]) / det
        dq1 = (-j10 * da[0] + j00 * da[1]) / det
        base = i_meas if self.base_measured else self.u
        B = self.B
        limit = self.limit
        saturated = self.saturated
        out = []
        for r in (0, 1):
            u = base[r] + B[r][0] * dq0 + B[r][1] * dq1
            saturated[r] = u > limit or u < -limit
            out.append(max(-limit, min(limit, u)))
        self.u = out
        return out

    def _sigma_f(self, i, f_meas):
        s = self.walls[i]
        if not s:
            return 0.0
        fs = -s * f_meas[i]  # magnitude of the force pushing the tip out of the wall
        return self.f_ref[i] - fs
