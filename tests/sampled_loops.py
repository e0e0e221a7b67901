"""Linear models of sampled loops, written here from the paper's formulas (not from smctl's code), for
the tests that check eigenvalues and robust ranges against them (tests/test_theory.py,
tests/test_robust_range.py)."""

import numpy as np


def eq42_sigma_form(T, C, d, G, derivative, r=1.0):
    """Law (20)/(42) with T^-1 in sigma form, designed for the gain ``G``, on a double integrator of
    gain ``r G`` under ZOH (the noise-free loop, reference 0); state [x1, x2, u(k-1), u(k-2), e(k-1),
    e(k-2), sigma(k-1)]."""
    n = 7
    A = np.zeros((n, n))
    for i in range(n):
        x1, x2, u1, u2, e1, e2, s1 = np.eye(n)[i]
        e = -x1
        if derivative == "zoh":
            de = (1.5 * e - 2 * e1 + 0.5 * e2) / T - (T * G / 4) * (u1 - u2)
        else:
            de = (e - e1) / T
        s = C * e + de
        u = u1 + ((1 + T * d) * s - s1) / (G * T)
        A[:, i] = [x1 + T * x2 + T * T / 2 * r * G * u, x2 + T * r * G * u, u, u1, e, e1, s]
    return A
