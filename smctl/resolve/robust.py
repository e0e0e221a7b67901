"""The robust range of the gain ratio from the full sampled closed loop (docs/paper.md, section 8).

The sigma-only recursion of section 8, ``sigma(k+1) = (2 - r(1 + T d)) sigma(k) - (1 - r) sigma(k-1)``,
gives ``0 < r < 4/(2 + T d)``; it leaves out the manifold's own motion, the derivative estimate and
the plant's zero-order hold, and has no lower bound. This module builds the linear state-space model
of the *sampled* loop instead, one matrix ``A(r)`` per controller kind and law, ``z(k+1) = A(r) z(k)``
at the sampling instants, and finds the interval of the ratio ``r`` (true over nominal gain) that
contains ``r = 1`` and on which the spectral radius of ``A(r)`` is below 1.

The loops (reference constant, load constant: deviations only; no saturation, no quantisation):

* :func:`joint_eq42`: law (42) with ``T^-1`` in the firmware's FIR form (``firmware_model.params.taps``:
  both ``derivative`` estimates) on ``x1'' = r G u``, exact ZOH over ``T``; state
  ``[x1, x2, e(k-1), e(k-2), e(k-3), u(k-1), u(k-2), u(k-3)]``. ``base: measured`` and ``previous``
  give the same matrix: with smctl's ideal current loop the current measured at ``kT`` is the one held
  since ``kT - T``, i.e. the previous output (they differ by the ADC's rounding only, not a linear term).
* :func:`joint_eq17`: law (17) with the plant's exact ``dsigma/dt`` (the true acceleration of the held
  current, as the float law is given it); state ``[x1, x2, u(k-1)]``.
* :func:`ws_tracking`: the work-space tracking law (difference estimate, sigma form as the node computes
  it) on one direction's double integrator whose acceleration per commanded acceleration is ``r``;
  state ``[x, v, e(k-1), sigma(k-1), a(k-1)]``; optionally with a contact's force term (an impedance
  direction pressed into a wall: ``sigma += F/K``).
* :func:`ws_force`: law (47) with ``T^-1`` against the contact (45) linearised at the force ``F0``,
  ``dF = Ks dz + c d(dz)/dt`` (``Ks = 1.5 H^(2/3) F0^(1/3)``, ``c = k F0``), nominal ``H1``; state
  ``[dz, d(dz)/dt, a(k-1), sigma_F(k-1)]``; ``r`` scales the acceleration (the arm's work-space gain
  ratio), ``rho`` the contact's damping gain ``c`` against ``H1`` (the contact-gain ratio).

The tip's own reaction to the contact force (``Jaco M^-1 Jaco^T dF`` in the acceleration) is left out of
the force and impedance loops, as law (47) and ``H1`` leave it out: ``lam`` adds it (used by the tests
and docs: at ``Lambda^-1 <= 1`` 1/kg, Fig. 4's contact pose, it moves the bounds by less than 0.01).

The law (5), ``u = F sign(sigma)``, is not linear: it has no such range.

The spectral radius is numpy's (``numpy.linalg.eigvals``, LAPACK's balanced ``geev``); the matrices
are built here, one column per unit state, from the loop's own step (:func:`_columns`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

from firmware_model.params import taps

#: the scan of the ratio: log-spaced from R_MIN to R_MAX, PER_DECADE points a decade, then bisection
R_MIN = 1e-4
R_MAX = 100.0
PER_DECADE = 40
BISECT = 40  # halvings of a bracket 10**(1/40) wide: far below any digit reported


# --------------------------------------------------------------------------- the loops: A(r)


def _columns(n, step):
    """The matrix whose column i is ``step(unit vector i)`` (the loop is linear)."""
    cols = [step([1.0 if k == i else 0.0 for k in range(n)]) for i in range(n)]
    return [[cols[j][i] for j in range(n)] for i in range(n)]


def joint_eq42(T, C, d, G, derivative="difference", base="measured", r=1.0):
    """A(r) of law (42) (FIR taps of ``firmware_model.params.taps``) on ``x1'' = r G u`` under ZOH.

    State ``[x1, x2, e1, e2, e3, u1, u2, u3]`` at ``kT``: the plant's position and velocity, the errors
    of the last three samples and the outputs of the last three (held over the interval after each).
    The law at ``kT``: ``e = -x1``, ``x(k) = u1`` for either base (module doc), ``x(k-1) = u2``,
    ``x(k-2) = u3``; ``u = sum a_j e(k-j) + c0 x(k) + c1 x(k-1) + c2 x(k-2)``."""
    if base not in ("measured", "previous"):
        raise ValueError(f"base {base!r}")
    a, c = taps(T, C, d, G, derivative)
    g = r * G

    def step(z):
        x1, x2, e1, e2, e3, u1, u2, u3 = z
        e = -x1
        # base measured: the current measured at kT, held since kT - T (ideal current loop) = u1;
        # base previous: the law's own previous output = u1
        x0 = u1
        u = a[0] * e + a[1] * e1 + a[2] * e2 + a[3] * e3 + c[0] * x0 + c[1] * u2 + c[2] * u3
        return [x1 + T * x2 + 0.5 * T * T * g * u, x2 + T * g * u, e, e1, e2, u, u1, u2]

    return _columns(8, step)


def joint_eq17(T, C, d, G, r=1.0):
    """A(r) of law (17) with the exact dsigma/dt on ``x1'' = r G u`` under ZOH; state ``[x1, x2, u1]``.

    ``sigma = -C x1 - x2``, ``dsigma/dt = -C x2 - r G u1`` (the true acceleration of the held current),
    ``u = u1 + (d sigma + dsigma/dt) / G``."""
    g = r * G

    def step(z):
        x1, x2, u1 = z
        sigma = -C * x1 - x2
        dsigma = -C * x2 - g * u1
        u = u1 + (d * sigma + dsigma) / G
        return [x1 + T * x2 + 0.5 * T * T * g * u, x2 + T * g * u, u]

    return _columns(3, step)


def _zoh_contact(T, ks, c, lam):
    """Exact ZOH over T of ``p'' = a - lam (ks p + c p')`` with ``a`` held: ``(Phi, Gamma)`` for
    ``[p, v](k+1) = Phi [p, v](k) + Gamma a`` (``lam = 0``: the double integrator)."""
    if lam == 0.0:
        return [[1.0, T], [0.0, 1.0]], [0.5 * T * T, T]
    # matrix exponential of [[0, 1, 0], [-lam ks, -lam c, 1], [0, 0, 0]] T by scaling and squaring
    M = [[0.0, T, 0.0], [-lam * ks * T, -lam * c * T, T], [0.0, 0.0, 0.0]]
    s = max(0, int(math.ceil(math.log2(max(1e-300, max(abs(x) for row in M for x in row))))) + 4)
    M = [[x / 2**s for x in row] for row in M]
    E = [[1.0 if i == j else 0.0 for j in range(3)] for i in range(3)]
    term = [row[:] for row in E]
    for k in range(1, 16):
        term = [[sum(term[i][m] * M[m][j] for m in range(3)) / k for j in range(3)] for i in range(3)]
        E = [[E[i][j] + term[i][j] for j in range(3)] for i in range(3)]
    for _ in range(s):
        E = [[sum(E[i][m] * E[m][j] for m in range(3)) for j in range(3)] for i in range(3)]
    return [[E[0][0], E[0][1]], [E[1][0], E[1][1]]], [E[0][2], E[1][2]]


def ws_tracking(T, C, d, r=1.0, contact=None, lam=0.0):
    """A(r) of the work-space tracking law of one direction; state ``[x, v, e1, s1, a1]``.

    ``sigma = C e + (e - e1)/T`` (``e = -x``), ``da = ((1 + T d) sigma - s1)/T``, ``a = a1 + r da``
    held over T. ``contact = (ks, c, K)``: an impedance direction against a wall, whose force
    deviation ``dF = -(ks x + c v)`` (world, on the tip) adds ``dF / K`` to sigma."""
    ks, c, K = contact if contact else (0.0, 0.0, 1.0)
    Phi, Gam = _zoh_contact(T, ks, c, lam if contact else 0.0)

    def step(z):
        x, v, e1, s1, a1 = z
        e = -x
        sigma = C * e + (e - e1) / T
        if contact:
            sigma += -(ks * x + c * v) / K
        a = a1 + r * ((1.0 + T * d) * sigma - s1) / T
        return [Phi[0][0] * x + Phi[0][1] * v + Gam[0] * a, Phi[1][0] * x + Phi[1][1] * v + Gam[1] * a,
                e, sigma, a]

    return _columns(5, step)


def contact_linear(H, k, F0):
    """``(Ks, c)`` of (45) linearised at the static force ``F0``: ``dF = Ks d(dz) + c d(dz)/dt``."""
    return 1.5 * H ** (2.0 / 3.0) * F0 ** (1.0 / 3.0), k * F0


def ws_force(T, d_force, H1, ks, c, r=1.0, rho=1.0, lam=0.0):
    """A of law (47) with ``T^-1`` against the linearised contact; state ``[p, v, a1, s1]``, inward.

    ``sigma_F = -(ks p + rho c v)`` (``F_ref - F``), ``da = ((1 + T d_F) sigma_F - s1) / (T H1)``,
    ``a = a1 + r da`` held over T. At ``rho = 1`` the contact's damping gain is ``c``."""
    cc = rho * c
    Phi, Gam = _zoh_contact(T, ks, cc, lam)

    def step(z):
        p, v, a1, s1 = z
        sigma = -(ks * p + cc * v)
        a = a1 + r * ((1.0 + T * d_force) * sigma - s1) / (T * H1)
        return [Phi[0][0] * p + Phi[0][1] * v + Gam[0] * a, Phi[1][0] * p + Phi[1][1] * v + Gam[1] * a, a, sigma]

    return _columns(4, step)


# --------------------------------------------------------------------------- the scan


class Loop:
    """A loop as a function of its ratio: ``A(r)`` (a list of rows) and its spectral radius."""

    def __init__(self, make):
        self.make = make
        self._intervals = None

    def intervals(self) -> tuple:
        """Every stable interval of the scan (:func:`scan`), computed once per loop: the loops are cached
        by their numbers (below), so axes, directions and resolves that share a loop share its scan."""
        if self._intervals is None:
            self._intervals = tuple(scan(self))
        return self._intervals

    def radius(self, r) -> float:
        import numpy as np

        return float(np.max(np.abs(np.linalg.eigvals(np.array(self.make(r), dtype=float)))))

    def stable(self, r) -> bool:
        return self.radius(r) < 1.0


@dataclass(frozen=True)
class RobustRange:
    """The stable interval of a ratio from the eigenvalues of the full sampled loop."""

    loop: str  # which loop: "axis 1", "x tracking", "y force", ...
    ratio: str  # what r is
    model: str  # which model
    lower: float | None  # None: stable down to the scan's smallest ratio (unbounded below)
    upper: float | None  # None: stable up to the scan's largest ratio (unbounded above)
    radius_at_one: float  # spectral radius at r = 1
    intervals: tuple = field(default=())  # every stable interval of the scan ((lo|None, hi|None), ...)
    symbol: str = "r"  # the ratio's name in the text

    @property
    def contains_one(self) -> bool:
        return self.radius_at_one < 1.0

    def text(self, digits=4) -> str:
        """``0.1102 < r < 1.545`` (or the stable intervals when r = 1 is unstable)."""
        if not self.contains_one:
            if not self.intervals:
                return f"none: unstable for every {self.symbol} in {R_MIN:g}..{R_MAX:g}"
            spans = ", ".join(_span(lo, hi, digits, self.symbol) for lo, hi in self.intervals)
            return f"{self.symbol} = 1 unstable (spectral radius {self.radius_at_one:.4g}); stable only for {spans}"
        return _span(self.lower, self.upper, digits, self.symbol)

    def as_dict(self) -> dict:
        return {"loop": self.loop, "ratio": self.ratio, "symbol": self.symbol, "model": self.model, "lower": self.lower,
                "upper": self.upper, "unbounded_below": self.lower is None and self.contains_one,
                "unbounded_above": self.upper is None and self.contains_one,
                "spectral_radius_at_1": self.radius_at_one,
                "stable_intervals": [list(iv) for iv in self.intervals], "scan": [R_MIN, R_MAX]}


def _span(lo, hi, digits, symbol="r"):
    a = f"(unbounded below: stable down to {R_MIN:g}) " if lo is None else f"{lo:.{digits}g} < "
    b = f" (unbounded above: stable up to {R_MAX:g})" if hi is None else f" < {hi:.{digits}g}"
    return f"{a}{symbol}{b}"


def _grid():
    n = int(round(math.log10(R_MAX / R_MIN) * PER_DECADE))
    rs = [R_MIN * 10 ** (i / PER_DECADE) for i in range(n + 1)]
    return sorted(set(rs + [1.0]))


def _edge(loop, a, b):
    """Bisect between ``a`` (stable) and ``b`` (unstable), in log r."""
    for _ in range(BISECT):
        m = math.sqrt(a * b)
        if loop.stable(m):
            a = m
        else:
            b = m
    return math.sqrt(a * b)


def scan(loop: Loop):
    """Every interval of the scan on which the loop is stable: ``[(lo|None, hi|None), ...]``."""
    rs = _grid()
    ok = [loop.stable(r) for r in rs]
    out = []
    i = 0
    while i < len(rs):
        if not ok[i]:
            i += 1
            continue
        j = i
        while j + 1 < len(rs) and ok[j + 1]:
            j += 1
        lo = None if i == 0 else _edge(loop, rs[i], rs[i - 1])
        hi = None if j == len(rs) - 1 else _edge(loop, rs[j], rs[j + 1])
        out.append((lo, hi))
        i = j + 1
    return out


def robust_range(loop: Loop, name, ratio, model, symbol="r") -> RobustRange:
    """The interval of the scan that contains r = 1, with its ends (bisected), or none."""
    intervals = loop.intervals()
    radius = loop.radius(1.0)
    lower = upper = None
    if radius < 1.0:
        for lo, hi in intervals:
            if (lo is None or lo < 1.0) and (hi is None or hi > 1.0):
                lower, upper = lo, hi
    return RobustRange(loop=name, ratio=ratio, model=model, lower=lower, upper=upper, radius_at_one=radius,
                       intervals=intervals, symbol=symbol)


# --------------------------------------------------------------------------- the loops of a spec (cached)


@functools.lru_cache(maxsize=256)
def joint_loop(law, T, C, d, G, derivative, base):
    """(Loop, model text) of one joint-law axis, or None for a law without a linear loop (sign)."""
    if law == "eq42":
        loop = Loop(lambda r: joint_eq42(T, C, d, G, derivative, base, r))
        model = (f"law (42) FIR taps, derivative {derivative}, base {base} (in the linear loop the same as the other base: ideal current loop), "
                 "on x1'' = r G u under ZOH")
        return loop, model
    if law == "eq17":
        return Loop(lambda r: joint_eq17(T, C, d, G, r)), "law (17), exact dsigma/dt, on x1'' = r G u under ZOH"
    return None


@functools.lru_cache(maxsize=256)
def joint_range(law, T, C, d, G, derivative, base, name="axis 0"):
    """RobustRange of a joint axis's law on the true/nominal plant gain, or None (the sign law)."""
    found = joint_loop(law, T, C, d, G, derivative, base)
    if found is None:
        return None
    loop, model = found
    return robust_range(loop, name, "true/nominal plant gain G", model)


@functools.lru_cache(maxsize=256)
def tracking_loop(T, C, d, contact=None):
    return Loop(lambda r: ws_tracking(T, C, d, r, contact))


@functools.lru_cache(maxsize=256)
def force_loop(T, d_force, H1, ks, c, which="gain", other=1.0):
    """The force loop as a function of ``r`` (``which = "gain"``, at ``rho = other``) or of ``rho``
    (``which = "contact"``, at ``r = other``)."""
    if which == "gain":
        return Loop(lambda r: ws_force(T, d_force, H1, ks, c, r=r, rho=other))
    return Loop(lambda rho: ws_force(T, d_force, H1, ks, c, r=other, rho=rho))


def sigma_only_range(T, d):
    """The sigma-only model's ``(0, 4/(2 + T d))`` of section 8."""
    return (0.0, 4.0 / (2.0 + T * d))
