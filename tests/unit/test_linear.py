"""Known-answer tests for flexmbs.app.linear (numpy/scipy only, no Exudyn).

Reference values are closed forms: the receptance of a 3-DOF spring-mass
chain by Cramer's rule, the natural frequencies of a fixed-free chain of equal
masses, the damped frequency and damping ratio of a 1-DOF oscillator. The
H1 tests drive a 1-DOF oscillator with a half-sine pulse (scipy.signal.lsim,
exact for piecewise-linear input): sampling errors are O((w dt)^2) ~ 1e-3,
so 1 % tolerances.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

from flexmbs.app import linear as L
from flexmbs.app.linear import LinearError, LinearSystem

# ----------------------------------------------------------------------------
# hand-written systems
# ----------------------------------------------------------------------------

M3 = (1.0, 2.0, 1.5)  # kg
K3 = (1.0e4, 2.0e4, 1.5e4)  # N/m: ground-m1, m1-m2, m2-m3
C3 = (2.0, 1.0, 3.0)  # N*s/m, parallel to the springs


def chain3(m=M3, k=K3, c=C3) -> LinearSystem:
    """Fixed-free chain ground -k1- m1 -k2- m2 -k3- m3 (dampers in parallel)."""

    def tri(a):
        return np.array([[a[0] + a[1], -a[1], 0.0], [-a[1], a[1] + a[2], -a[2]], [0.0, -a[2], a[2]]])

    return LinearSystem(np.diag(m), tri(k), tri(c))


def receptance3_closed_form(freq_hz: np.ndarray, m=M3, k=K3, c=C3) -> np.ndarray:
    """Column 1 of Z^-1 (force on m1) by Cramer's rule; Z = K - w^2 M + i w C (tridiagonal)."""
    w = 2 * np.pi * freq_hz
    z = [ki + 1j * w * ci for ki, ci in zip(k, c)]
    a11 = z[0] + z[1] - w**2 * m[0]
    a22 = z[1] + z[2] - w**2 * m[1]
    a33 = z[2] - w**2 * m[2]
    a12, a23 = -z[1], -z[2]
    det = a11 * (a22 * a33 - a23**2) - a12 * (a12 * a33)
    h11 = (a22 * a33 - a23**2) / det
    h21 = -(a12 * a33) / det
    h31 = (a12 * a23) / det
    return np.vstack([h11, h21, h31])


def test_frf_modal_equals_direct_and_closed_form_3dof():
    lin = chain3()
    f = np.linspace(0.0, 40.0, 4001)  # through all three resonances (about 9, 20, 30 Hz)
    ref = receptance3_closed_form(f)
    modal = L.frf(lin, [1, 0, 0], np.eye(3), f, kind="receptance", method="modal")
    direct = L.frf(lin, [1, 0, 0], np.eye(3), f, kind="receptance", method="direct")
    scale = np.max(np.abs(ref))
    assert modal.values.shape == (3, f.size)
    assert np.max(np.abs(direct.values - ref)) / scale < 1e-12
    assert np.max(np.abs(modal.values - direct.values)) / scale < 1e-9
    # pointwise, not only relative to the largest value
    assert np.allclose(modal.values, direct.values, rtol=1e-8, atol=1e-9 * scale)
    assert modal.unit == "m/N" and modal.kind == "receptance"
    assert modal.info["eigenvector_condition"] < 1e6


def test_frf_kinds_are_powers_of_i_omega():
    lin = chain3()
    f = np.linspace(1.0, 40.0, 200)
    w = 2 * np.pi * f
    rec = L.frf(lin, [0, 0, 1], [[1, 0, 0], [0, 0, 1]], f, kind="receptance")
    mob = L.frf(lin, [0, 0, 1], [[1, 0, 0], [0, 0, 1]], f, kind="mobility")
    acc = L.frf(lin, [0, 0, 1], [[1, 0, 0], [0, 0, 1]], f, kind="accelerance")
    assert np.allclose(mob.values, 1j * w * rec.values, rtol=1e-12, atol=0)
    assert np.allclose(acc.values, -(w**2) * rec.values, rtol=1e-12, atol=0)
    assert acc.unit == "m/(s^2*N)" and mob.unit == "m/(s*N)"
    # reciprocity (symmetric M, K, D): H13 = H31
    h13 = L.frf(lin, [1, 0, 0], [0, 0, 1], f, kind="receptance", method="direct").values
    assert np.allclose(rec.values[0], h13[0], rtol=1e-10)


def test_eigenmodes_fixed_free_chain_closed_form():
    # n equal masses m, springs k, fixed-free: w_j = 2 sqrt(k/m) sin((2j-1) pi / (2 (2n+1)))
    n, m, k = 3, 2.0, 5.0e4
    lin = chain3((m,) * n, (k,) * n, (0.0,) * n)
    modes = L.eigenmodes(lin)
    j = np.arange(1, n + 1)
    f_ref = 2 * np.sqrt(k / m) * np.sin((2 * j - 1) * np.pi / (2 * (2 * n + 1))) / (2 * np.pi)
    assert np.allclose(modes.freq_hz, f_ref, rtol=1e-12)
    assert np.allclose(modes.natural_freq_hz, f_ref, rtol=1e-12)
    assert np.allclose(modes.damping_ratio, 0.0, atol=1e-12)
    # mass-normalised and M-orthogonal real shapes; K-diagonal with w^2
    g = modes.shapes.T @ lin.mass @ modes.shapes
    assert np.allclose(g, np.eye(n), atol=1e-12)
    kk = modes.shapes.T @ lin.stiffness @ modes.shapes
    assert np.allclose(kk, np.diag((2 * np.pi * f_ref) ** 2), rtol=1e-10, atol=1e-6)
    # projection onto point vectors
    along = L.mode_shape_along(modes, np.eye(n))
    assert np.allclose(along, modes.shapes)


def test_eigen_frequency_and_damping_ratio_1dof():
    m, k, zeta = 3.0, 2.0e5, 0.035
    c = 2 * zeta * math.sqrt(k * m)
    modes = L.eigenmodes(LinearSystem([[m]], [[k]], [[c]]))
    f_n = math.sqrt(k / m) / (2 * math.pi)
    assert modes.n_modes == 1
    assert modes.natural_freq_hz[0] == pytest.approx(f_n, rel=1e-12)
    assert modes.freq_hz[0] == pytest.approx(f_n * math.sqrt(1 - zeta**2), rel=1e-12)
    assert modes.damping_ratio[0] == pytest.approx(zeta, rel=1e-10)
    assert modes.shapes[0, 0] == pytest.approx(1 / math.sqrt(m), rel=1e-12)


def test_eigenmodes_exclude_rigid_and_overdamped():
    # free mass (rigid-body mode, two zero eigenvalues) + an overdamped 1-DOF + a light one
    m = np.diag([1.0, 1.0, 1.0])
    k = np.diag([0.0, 1.0e4, 1.0e4])
    d = np.diag([0.0, 1.0e3, 2.0])  # zeta = 5 (overdamped), 0.01
    modes = L.eigenmodes(LinearSystem(m, k, d), exclude_below_hz=1.0)
    assert modes.n_modes == 1
    assert modes.damping_ratio[0] == pytest.approx(0.01, rel=1e-9)
    # zeta = 5: two real roots, -10.1 and -989.9 rad/s (1.6 and 158 Hz), both above 1 Hz: overdamped, not modes;
    # the rigid-body pair (lambda = 0) is below 1 Hz and not oscillatory: neither counted
    assert modes.info["n_overdamped"] == 2
    assert modes.info["n_excluded_low"] == 0
    soft = LinearSystem(m, np.diag([1.0, 1.0e4, 1.0e4]), d)  # soft suspension: 0.16 Hz mode, excluded as low
    assert L.eigenmodes(soft, exclude_below_hz=1.0).info["n_excluded_low"] == 1
    assert L.eigenmodes(soft, exclude_below_hz=0.0).n_modes == 2


def test_frf_peaks_interpolate_on_a_coarse_grid():
    m, k, zeta = 1.0, (2 * np.pi * 100.0) ** 2, 0.01
    lin = LinearSystem([[m]], [[k]], [[2 * zeta * math.sqrt(k * m)]])
    fine = L.frf(lin, [1], [1], np.linspace(90, 110, 200001), kind="accelerance")
    coarse = L.frf(lin, [1], [1], np.arange(90.0, 110.0, 0.5), kind="accelerance")  # 4 points per bandwidth (2 Hz)
    pf, pc = L.frf_peaks(fine, n=1), L.frf_peaks(coarse, n=1)
    # accelerance peak of a 1-DOF: w_n / sqrt(1 - 2 zeta^2), height 1/(2 zeta sqrt(1 - zeta^2) m)
    f_peak = 100.0 / math.sqrt(1 - 2 * zeta**2)
    a_peak = 1 / (2 * zeta * math.sqrt(1 - zeta**2) * m)
    assert pf.freq_hz[0] == pytest.approx(f_peak, abs=1e-4)
    assert pf.magnitude[0] == pytest.approx(a_peak, rel=1e-6)
    assert pc.freq_hz[0] == pytest.approx(f_peak, abs=0.02)  # < 1 % of the 2 Hz bandwidth
    assert pc.magnitude[0] == pytest.approx(a_peak, rel=0.01)


def test_linear_errors_are_one_line():
    lin = chain3()
    with pytest.raises(LinearError, match="did you mean 'accelerance'"):
        L.frf(lin, [1, 0, 0], np.eye(3), [1.0], kind="acceleration")
    with pytest.raises(LinearError, match="method"):
        L.frf(lin, [1, 0, 0], np.eye(3), [1.0], method="fast")
    with pytest.raises(LinearError, match="input_vector"):
        L.frf(lin, [1, 0], np.eye(3), [1.0])
    with pytest.raises(LinearError, match="square"):
        LinearSystem(np.ones((2, 3)), np.ones((2, 3)), np.ones((2, 3)))
    with pytest.raises(LinearError, match="positive definite"):
        L.eigenmodes(LinearSystem(np.diag([1.0, 0.0]), np.eye(2), np.zeros((2, 2))))


# ----------------------------------------------------------------------------
# H1 from a simulated impact on a 1-DOF oscillator
# ----------------------------------------------------------------------------

M1, F1_HZ, ZETA1 = 2.0, 80.0, 0.005
K1 = M1 * (2 * np.pi * F1_HZ) ** 2
C1 = 2 * ZETA1 * math.sqrt(K1 * M1)
DT = 1.0e-4
T_PULSE, T0_PULSE, F_PEAK = 1.0e-3, 2.0e-3, 100.0


def impact_response(duration_s: float):
    """Time, half-sine force and (displacement, acceleration) of the 1-DOF oscillator."""
    t = np.arange(int(round(duration_s / DT))) * DT
    tau = (t - T0_PULSE) / T_PULSE
    force = np.where((tau >= 0) & (tau <= 1), F_PEAK * np.sin(np.pi * np.clip(tau, 0, 1)), 0.0)
    sys = scipy.signal.StateSpace([[0, 1], [-K1 / M1, -C1 / M1]], [[0], [1 / M1]], np.eye(2), [[0], [0]])
    _, y, _ = scipy.signal.lsim(sys, force, t)
    x, v = y[:, 0], y[:, 1]
    a = (force - C1 * v - K1 * x) / M1
    return t, force, x, a


LIN1 = LinearSystem([[M1]], [[K1]], [[C1]])


def test_h1_of_decayed_record_matches_frf():
    # decay time constant 1/(zeta w) = 0.4 s: 8 s record decays to e^-20
    t, force, x, a = impact_response(8.0)
    f = np.linspace(5.0, 300.0, 2951)  # force spectrum flat to within 25 % up to 300 Hz (T = 1 ms)
    h_rec = L.h1_estimate(t, force, x, kind="receptance", freq_hz=f)
    h_acc = L.h1_estimate(t, force, np.column_stack([a, x]), kind="accelerance", freq_hz=f)
    ref_rec = L.frf(LIN1, [1], [1], f, kind="receptance").values[0]
    ref_acc = L.frf(LIN1, [1], [1], f, kind="accelerance").values[0]
    assert h_acc.values.shape == (2, f.size)
    assert np.max(np.abs(h_rec.values[0] - ref_rec) / np.abs(ref_rec)) < 0.01
    assert np.max(np.abs(h_acc.values[0] - ref_acc) / np.abs(ref_acc)) < 0.01
    # peaks: frequency within 0.05 %, magnitude within 1 %
    p_ref = L.frf_peaks(L.frf(LIN1, [1], [1], f, kind="accelerance"), n=1)
    p_h1 = L.frf_peaks(h_acc, n=1)
    assert p_h1.freq_hz[0] == pytest.approx(p_ref.freq_hz[0], rel=5e-4)
    assert p_h1.magnitude[0] == pytest.approx(p_ref.magnitude[0], rel=0.01)
    # on the FFT grid (zero padding) the same
    grid = L.h1_estimate(t, force, a, kind="accelerance", n_fft=2 * t.size, max_freq_hz=300.0)
    sel = grid.freq_hz >= 5.0
    ref = L.frf(LIN1, [1], [1], grid.freq_hz[sel], kind="accelerance").values[0]
    assert np.max(np.abs(grid.values[0, sel] - ref) / np.abs(ref)) < 0.01


def test_h1_truncated_record_leaks_and_exponential_window_is_a_pole_shift():
    # 0.5 s record: the response has decayed only to e^-1.25 = 29 %: leakage
    t, force, x, a = impact_response(0.5)
    f = np.linspace(60.0, 100.0, 801)
    ref = L.frf(LIN1, [1], [1], f, kind="accelerance")
    raw = L.h1_estimate(t, force, a, kind="accelerance", freq_hz=f)
    p_ref, p_raw = L.frf_peaks(ref, n=1), L.frf_peaks(raw, n=1)
    assert abs(p_raw.magnitude[0] / p_ref.magnitude[0] - 1) > 0.2  # leakage: peak height off by > 20 %
    # window exp(-(t - t0)/tau) with tau = T/5: the record ends at e^-5 of the window
    tau = 0.1
    win = L.h1_estimate(t, force, a, kind="accelerance", freq_hz=f, exponential_window_tau_s=tau, window_start_s=0.0)
    ref_w = L.frf(LIN1, [1], [1], f, kind="accelerance", window_decay_s=tau)  # H(i w + 1/tau)
    assert np.max(np.abs(win.values[0] - ref_w.values[0]) / np.abs(ref_w.values[0])) < 0.01
    # the window adds 1/(w_n tau) to the damping ratio: the peak drops by zeta/zeta_app
    zeta_app = ZETA1 + 1 / (2 * np.pi * F1_HZ * tau)
    p_win = L.frf_peaks(win, n=1)
    assert p_win.magnitude[0] / p_ref.magnitude[0] == pytest.approx(ZETA1 / zeta_app, rel=0.02)
    assert p_win.freq_hz[0] == pytest.approx(F1_HZ, rel=2e-3)


def test_h1_preconditions():
    t, force, x, a = impact_response(0.05)
    with pytest.raises(LinearError, match="zero"):
        L.h1_estimate(t, np.zeros_like(force), a, kind="accelerance")
    with pytest.raises(LinearError, match="shape"):
        L.h1_estimate(t, force[:-1], a, kind="accelerance")
    with pytest.raises(LinearError, match="not uniform"):
        t2 = t.copy()
        t2[5] += 0.3 * DT
        L.h1_estimate(t2, force, a, kind="accelerance")
    with pytest.raises(LinearError, match="kind"):
        L.h1_estimate(t, force, a, kind="velocity")


# ----------------------------------------------------------------------------
# load-dependent bearing stiffness (flexmbs.models.bearings, pure function)
# ----------------------------------------------------------------------------


def test_bearing_stiffness_under_load_hertz_laws():
    from flexmbs.models.base import ModelError
    from flexmbs.models.bearings import bearing_stiffness_under_load

    k0, f0 = 3.0e7, 1.0e3
    assert bearing_stiffness_under_load(k0, f0, f0) == pytest.approx(k0)
    # ball bearing (Hertz point contact, k ~ F^(1/3)): +50 % at 1.5^3 = 3.375 times the reference load
    assert bearing_stiffness_under_load(k0, 3.375 * f0, f0, law="hertz_point") == pytest.approx(1.5 * k0, rel=1e-12)
    # roller bearing (line contact, k ~ F^(1/9)); constant law
    assert bearing_stiffness_under_load(1.0, 2.0**9, 1.0, law="hertz_line") == pytest.approx(2.0, rel=1e-12)
    assert bearing_stiffness_under_load(k0, 10 * f0, f0, law="constant") == k0
    # tangent stiffness of delta = c F^(2/3) by finite differences
    loads = np.array([500.0, 1000.0, 4000.0])
    k = bearing_stiffness_under_load(1.0, loads, f0)
    c, eps = 1.0e-6, 1e-4
    dk = [2 * eps * f / (c * ((f * (1 + eps)) ** (2 / 3) - (f * (1 - eps)) ** (2 / 3))) for f in loads]
    assert np.allclose(k / k[1], np.array(dk) / dk[1], rtol=1e-6)
    with pytest.raises(ModelError, match="law"):
        bearing_stiffness_under_load(k0, f0, f0, law="hertz")
    with pytest.raises(ModelError, match="> 0"):
        bearing_stiffness_under_load(k0, 0.0, f0)
