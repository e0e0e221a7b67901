"""n-link arm in the vertical plane with point masses at the link ends, driven joint by joint.

Joint j has a direct-drive motor: ``tau_j = KT_j * i_j`` with the rotor inertia ``Jr_j`` on the
joint's relative angle. Angles: ``q_1`` from the horizontal, ``q_j`` (j > 1) relative to link
j-1; gravity along -y. With ``phi_j = q_1 + ... + q_j`` the absolute angle of link j, mass i sits
at ``p_i = sum_{j<=i} l_j (cos phi_j, sin phi_j)``, so

    dp_i/dt   = J_i qd,   J_i[:, k] = sum_{k<=j<=i} l_j (-sin phi_j, cos phi_j)
    d2p_i/dt2 = J_i qdd - sum_{j<=i} l_j phid_j^2 (cos phi_j, sin phi_j)

and Newton-Euler for the point masses gives (M + diag Jr) qdd = tau - sum_i m_i J_i^T (a_c,i + g)
+ Jaco^T F_env, with ``a_c,i`` the centripetal part above and Jaco the tip's J_n. For two links
:class:`Arm2` uses the closed form of docs/paper.md, section 9 (checked against this general form in the
tests), which is several times faster.
"""

from __future__ import annotations

import math


def solve(A, b):
    """Solve a small dense system by Gaussian elimination with partial pivoting (lists)."""
    n = len(b)
    M = [row[:] + [b[i]] for i, row in enumerate(A)]
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(M[r][c]))
        M[c], M[p] = M[p], M[c]
        piv = M[c][c]
        for r in range(c + 1, n):
            f = M[r][c] / piv
            if f:
                for k in range(c, n + 1):
                    M[r][k] -= f * M[c][k]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        s = M[r][n] - sum(M[r][k] * x[k] for k in range(r + 1, n))
        x[r] = s / M[r][r]
    return x


class ArmModel:
    """General n-link point-mass arm (any n >= 1)."""

    def __init__(self, lengths, masses, rotor_inertia, g0=9.81):
        self.l = list(lengths)
        self.m = list(masses)
        self.jr = list(rotor_inertia)
        self.g0 = g0
        self.n = len(self.l)

    def _phis(self, q):
        phis, acc = [], 0.0
        for qj in q:
            acc += qj
            phis.append(acc)
        return phis

    def tip(self, q):
        phis = self._phis(q)
        return (sum(l * math.cos(p) for l, p in zip(self.l, phis)), sum(l * math.sin(p) for l, p in zip(self.l, phis)))

    def jacobian(self, q, upto=None):
        """2 x n Jacobian of mass ``upto`` (default the tip)."""
        n = self.n
        i = n - 1 if upto is None else upto
        phis = self._phis(q)
        J = [[0.0] * n, [0.0] * n]
        for k in range(i + 1):
            for j in range(k, i + 1):
                J[0][k] -= self.l[j] * math.sin(phis[j])
                J[1][k] += self.l[j] * math.cos(phis[j])
        return J

    def tip_velocity(self, q, qd):
        J = self.jacobian(q)
        return (sum(J[0][k] * qd[k] for k in range(self.n)), sum(J[1][k] * qd[k] for k in range(self.n)))

    def mass_matrix(self, q):
        n = self.n
        M = [[0.0] * n for _ in range(n)]
        for i in range(n):
            J = self.jacobian(q, i)
            for a in range(n):
                for b in range(n):
                    M[a][b] += self.m[i] * (J[0][a] * J[0][b] + J[1][a] * J[1][b])
        for a in range(n):
            M[a][a] += self.jr[a]
        return M

    def bias(self, q, qd):
        """sum_i m_i J_i^T (a_c,i + g): Coriolis/centripetal and gravity torques."""
        n = self.n
        phis = self._phis(q)
        phid, acc = [], 0.0
        for v in qd:
            acc += v
            phid.append(acc)
        h = [0.0] * n
        for i in range(n):
            J = self.jacobian(q, i)
            ax = -sum(self.l[j] * phid[j] ** 2 * math.cos(phis[j]) for j in range(i + 1))
            ay = -sum(self.l[j] * phid[j] ** 2 * math.sin(phis[j]) for j in range(i + 1)) + self.g0
            for k in range(n):
                h[k] += self.m[i] * (J[0][k] * ax + J[1][k] * ay)
        return h

    def accel(self, q, qd, tau, f_env=(0.0, 0.0)):
        J = self.jacobian(q)
        h = self.bias(q, qd)
        rhs = [tau[k] - h[k] + J[0][k] * f_env[0] + J[1][k] * f_env[1] for k in range(self.n)]
        return solve(self.mass_matrix(q), rhs)

    def energy(self, q, qd):
        """Kinetic + potential energy (J), for tests."""
        M = self.mass_matrix(q)
        n = self.n
        ke = 0.5 * sum(qd[a] * M[a][b] * qd[b] for a in range(n) for b in range(n))
        pe = 0.0
        phis = self._phis(q)
        y = 0.0
        for i in range(n):
            y += self.l[i] * math.sin(phis[i])
            pe += self.m[i] * self.g0 * y
        return ke + pe


class Arm2(ArmModel):
    """Two links, closed form (docs/paper.md, section 9)."""

    def accel(self, q, qd, tau, f_env=(0.0, 0.0)):
        q1, q2 = q
        return list(self.accel_scalars(q1, q2, qd[0], qd[1], tau[0], tau[1], f_env[0], f_env[1],
                                       math.cos(q1), math.sin(q1), math.cos(q1 + q2), math.sin(q1 + q2)))

    def accel_scalars(self, q1, q2, v1, v2, tau1, tau2, fx, fy, c1, s1, c12, s12):
        """Joint accelerations (tuple) from scalars, with the trigonometry of q1 and q1 + q2 given."""
        l1, l2 = self.l
        m1, m2 = self.m
        g0 = self.g0
        c2, s2 = math.cos(q2), math.sin(q2)
        a12 = m2 * l2 * l2 + m2 * l1 * l2 * c2
        M11 = (m1 + m2) * l1 * l1 + m2 * l2 * l2 + 2.0 * m2 * l1 * l2 * c2 + self.jr[0]
        M12 = a12
        M22 = m2 * l2 * l2 + self.jr[1]
        h = m2 * l1 * l2 * s2
        b1 = -h * (2.0 * v1 * v2 + v2 * v2) + (m1 + m2) * g0 * l1 * c1 + m2 * g0 * l2 * c12
        b2 = h * v1 * v1 + m2 * g0 * l2 * c12
        j11 = -l1 * s1 - l2 * s12
        j12 = -l2 * s12
        j21 = l1 * c1 + l2 * c12
        j22 = l2 * c12
        r1 = tau1 - b1 + j11 * fx + j21 * fy
        r2 = tau2 - b2 + j12 * fx + j22 * fy
        det = M11 * M22 - M12 * M12
        return (M22 * r1 - M12 * r2) / det, (M11 * r2 - M12 * r1) / det


def _arm2_tip(self, q):
    l1, l2 = self.l
    a, b = q[0], q[0] + q[1]
    return (l1 * math.cos(a) + l2 * math.cos(b), l1 * math.sin(a) + l2 * math.sin(b))


def _arm2_tip_velocity(self, q, qd):
    l1, l2 = self.l
    a, b = q[0], q[0] + q[1]
    w1, w12 = qd[0], qd[0] + qd[1]
    return (-l1 * math.sin(a) * w1 - l2 * math.sin(b) * w12, l1 * math.cos(a) * w1 + l2 * math.cos(b) * w12)


Arm2.tip = _arm2_tip
Arm2.tip_velocity = _arm2_tip_velocity
