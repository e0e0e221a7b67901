"""The paper's linear-zone theory: law (20)/(42) without saturation gives sigma(k) ~ (1 - T d) sigma(k-1).

Eq. (18) is exact for law (17) (exact dsigma/dt). For the sampled law (42) with the sample-instant
derivative ('zoh') the closed loop keeps the sigma pole near 1 - T d plus fast poles near 0; the
check is done on a noise-free double integrator (no load, no quantisation) with the firmware's
integer law and with the float law, after the fast modes have died out. Parameters are chosen
with T d = 0.3 (pole 0.7) and C T = 0.01, where the approximation of dsigma/dt by the difference
of sigma samples is good to about 1 % (the expected tolerance comes from that, not from a run).
"""

import math

import pytest

from firmware_model.laws import LawState
from firmware_model.params import IREF_LSB, POS_LSB, Design, compile_design
from smctl.shadow.joint import FloatEq17, FloatEq42

T, C, D, G = 1e-3, 10.0, 300.0, 4.0


def _plant_step(x1, x2, u, g=G, h=T):
    return x1 + h * x2 + 0.5 * h * h * g * u, x2 + h * g * u


def _ratios(sigmas, start=5):
    return [sigmas[k] / sigmas[k - 1] for k in range(start, len(sigmas)) if abs(sigmas[k - 1]) > 1e-9]


@pytest.mark.parametrize("derivative", ["zoh"])
def test_float_eq42_linear_zone(derivative):
    law = FloatEq42(T, C, D, G, limit=1e9, base="measured", derivative=derivative)
    x1, x2, u = -1e-3, 0.0, 0.0
    sig = []
    for _ in range(15):
        u = law.step(0.0 - x1, u)
        sig.append(C * (0.0 - x1) - x2)
        x1, x2 = _plant_step(x1, x2, u)
    r = _ratios(sig)
    expected = 1 - T * D
    tol = 0.01
    assert all(abs(x - expected) < tol for x in r[2:]), r


def test_eq17_is_exactly_eq18():
    # (17) with the exact dsigma/dt on a double integrator: sigma(k) = (1 - T d) sigma(k-1) to rounding.
    law = FloatEq17(T, C, D, G, limit=1e9)
    x1, x2 = -1e-3, 0.0
    sig = []
    for _ in range(10):
        s = C * (0.0 - x1) - x2
        acc = G * law.u
        u = law.step_exact(s, -C * x2 - acc)
        sig.append(s)
        # exact integration over T with u held; dsigma/dt(t) is then linear in t, and with the
        # continuous law (12) the decay per period is exactly 1 - T d at the samples
        x1, x2 = _plant_step(x1, x2, u)
    # between samples dsigma/dt drifts by C*G*u*T (x2 changes under the held current): an O(C T * T d)
    # correction to (18), 0.3 % here
    for x in _ratios(sig, start=1):
        assert x == pytest.approx(1 - T * D, abs=0.005)


def test_fixed_eq42_linear_zone():
    # a stiff plant (G = 400) keeps the current far from the limit while sigma is large compared
    # with the position unit's resolution (3.7e-7 rad -> 3.7e-4 rad/s in the difference)
    g = 400.0
    comp = compile_design(Design(law="eq42", T=T, C=C, d=D, gain=g, derivative="zoh", current_limit=20.0))
    law = LawState()
    law.init(comp.values)
    x1, x2, i_raw = -0.1, 0.0, 0
    sig, fw_sig = [], []
    sig_lsb = comp.lsb["sigma_raw"]
    for _ in range(10):
        e = round((0.0 - x1) / POS_LSB)  # the position unit of the firmware, no encoder quantisation
        i_raw = law.step(e, i_raw)
        assert not law.clipped
        sig.append(C * (0.0 - x1) - x2)
        fw_sig.append(law.sigma * sig_lsb)
        x1, x2 = _plant_step(x1, x2, i_raw * IREF_LSB, g=g)
    for r in (_ratios(sig)[1:], _ratios(fw_sig)[2:]):
        assert all(abs(x - (1 - T * D)) < 0.02 for x in r), r


def _closed_loop_matrix(T, C, d, g, derivative):
    """Linear map of the noise-free loop (double integrator, ZOH, law 20 with T^-1), built from the
    paper's formulas (tests/sampled_loops.py): state [x1, x2, u(k-1), u(k-2), e(k-1), e(k-2), sigma(k-1)]."""
    from sampled_loops import eq42_sigma_form

    return eq42_sigma_form(T, C, d, g, derivative)


def test_fig1c_gains_need_the_sample_instant_derivative():
    """Why fig1c_eq42 uses derivative: zoh. With C = 100, d11 = 800, T = 1 ms (Fig. 1c) the plain
    difference (e(k) - e(k-1))/T makes the loop unstable; the sample-instant estimate does not."""
    import numpy as np

    diff = max(abs(np.linalg.eigvals(_closed_loop_matrix(1e-3, 100, 800, 4.0, "difference"))))
    zoh = max(abs(np.linalg.eigvals(_closed_loop_matrix(1e-3, 100, 800, 4.0, "zoh"))))
    assert diff > 1.05
    assert zoh < 0.92  # what remains near 1 is the manifold's own pole, about exp(-C T) = 0.905
