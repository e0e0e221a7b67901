"""Float64 reference laws, written from the paper independently of the firmware's integer code.

The firmware computes law (42) as a three-tap filter on the error; here it is computed the way
the paper prints it, from sigma samples:

    sigma(k) = C e(k) + de/dt(k)
    u(k) = sat[ base + ((1 + T d) sigma(k) - sigma(k-1)) / (G Bi T) ]      (42) with T^-1, = (20)

with de/dt(k) estimated from the samples (``derivative``): ``difference`` is (e(k) - e(k-1))/T;
``zoh`` is the velocity at the sample instant of a double integrator under a held current,
(3 e(k) - 4 e(k-1) + e(k-2)) / (2T) - (T G Bi / 4) (x(k) - x(k-1)), x the current of the last
interval (firmware_model/params.py explains both).

Law (17) needs the exact dsigma/dt, which only a simulation has (it is float-only):

    u(k) = sat[ u(k-1) + (d sigma(k) + dsigma(k)/dt) / (G Bi) ]

and the sign law (5) is ``u = F sign(sigma)``.
"""

from __future__ import annotations


def _clip(u, limit):
    if u > limit:
        return limit, True
    if u < -limit:
        return -limit, True
    return u, False


class SampledSigma:
    """sigma = C e + de/dt from error samples (rad) and the current of the last interval (A)."""

    def __init__(self, T, C, gain, derivative="difference"):
        self.T = T
        self.C = C
        self.zoh = derivative == "zoh"
        self.k_i = T * gain / 4.0
        self.e1 = None
        self.e2 = None
        self.x1 = None

    def __call__(self, e, x):
        if self.e1 is None:  # bumpless start, as the firmware: no derivative from before the start
            self.e1 = self.e2 = e
            self.x1 = x
        if self.zoh:
            de = (3.0 * e - 4.0 * self.e1 + self.e2) / (2.0 * self.T) - self.k_i * (x - self.x1)
        else:
            de = (e - self.e1) / self.T
        self.e2 = self.e1
        self.e1 = e
        self.x1 = x
        return self.C * e + de


class FloatEq42:
    """Law (42)/(20) in float, on the firmware's samples (error in rad, measured current in A)."""

    needs_exact = False

    def __init__(self, T, C, d, gain, limit, base="measured", derivative="difference"):
        self.T = T
        self.d = d
        self.gain = gain
        self.limit = limit
        self.base_measured = base == "measured"
        self.sig = SampledSigma(T, C, gain, derivative)
        self.sigma_prev = None
        self.u = 0.0
        self.sigma = 0.0
        self.saturated = False

    def step(self, e, i_meas):
        x = i_meas if self.base_measured else self.u
        if self.sigma_prev is None:
            self.sigma_prev = self.sig.C * e  # sigma(k-1) with the bumpless history
        sigma = self.sig(e, x)
        u = x + ((1.0 + self.T * self.d) * sigma - self.sigma_prev) / (self.gain * self.T)
        u, self.saturated = _clip(u, self.limit)
        self.sigma_prev = sigma
        self.sigma = sigma
        self.u = u
        return u


class FloatSign:
    """Law (5): ``u = F sign(sigma)`` with sigma from the error samples."""

    needs_exact = False

    def __init__(self, T, C, F, limit, gain=1.0, derivative="difference"):
        self.F = F
        self.limit = limit
        self.sig = SampledSigma(T, C, gain, derivative)
        self.u = 0.0
        self.sigma = 0.0
        self.saturated = False

    def step(self, e, i_meas):
        sigma = self.sig(e, i_meas)
        u = self.F if sigma > 0 else (-self.F if sigma < 0 else 0.0)
        u, self.saturated = _clip(u, self.limit)
        self.sigma = sigma
        self.u = u
        return u


class FloatEq17:
    """Law (17) with the exact sigma and dsigma/dt of the plant (float only)."""

    needs_exact = True

    def __init__(self, T, C, d, gain, limit):
        self.T = T
        self.C = C
        self.d = d
        self.gain = gain
        self.limit = limit
        self.u = 0.0
        self.sigma = 0.0
        self.saturated = False

    def step_exact(self, sigma, dsigma):
        u = self.u + (self.d * sigma + dsigma) / self.gain
        u, self.saturated = _clip(u, self.limit)
        self.sigma = sigma
        self.u = u
        return u
