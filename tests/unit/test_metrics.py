"""Known-answer and precondition tests for flexmbs.app.metrics (seed 001, sec. 2.6).

Tolerances follow the quantity (DESIGN.md, convention 10): quadrature and
interpolation errors are bounded from the sampling step; times are checked
to a fraction of dt or of a period, as stated at each assertion.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexmbs.app import metrics as m
from flexmbs.app.metrics import MetricError

DT_S = 1e-3
T_S = np.arange(0, 5001) * DT_S  # 0 .. 5 s, the seed's record
AMP_M = 2.0e-3


# ----------------------------------------------------------------------------
# deviation, RMS, peaks
# ----------------------------------------------------------------------------


def test_trajectory_deviation_is_euclidean_norm():
    xf = np.array([[3.0, 4.0], [1.0, 1.0], [0.0, -2.0]])
    xr = np.zeros((3, 2))
    assert np.allclose(m.trajectory_deviation_m(xf, xr), [5.0, math.sqrt(2.0), 2.0], rtol=0, atol=1e-15)


def test_trajectory_deviation_rejects_mismatched_shapes():
    with pytest.raises(MetricError, match="differ in shape"):
        m.trajectory_deviation_m(np.zeros((4, 2)), np.zeros((5, 2)))


def test_rms_of_sine_whole_periods_is_exact():
    f_hz = 5.0  # [2, 3] s holds 5 whole periods: trapezoid on a trig polynomial is exact
    u = AMP_M * np.sin(2 * np.pi * f_hz * T_S + 0.4)
    assert m.rms_in_window(T_S, u, 2.0, 3.0) == pytest.approx(AMP_M / math.sqrt(2), rel=1e-12)


def test_rms_of_sine_partial_window_within_sampling_bound():
    f_hz, t1, t2 = 7.3, 2.0, 2.8537  # edges not on samples, not whole periods
    w = 2 * np.pi * f_hz
    u = AMP_M * np.sin(w * T_S)
    mean_sq = AMP_M**2 * (0.5 - (np.sin(2 * w * t2) - np.sin(2 * w * t1)) / (4 * w * (t2 - t1)))
    exact = math.sqrt(mean_sq)
    # trapezoid error on the mean square <= max|f''| dt^2 / 12 with f'' = 2 A^2 w^2 cos(2wt)
    bound_mean_sq = 2 * AMP_M**2 * w**2 * DT_S**2 / 12
    got = m.rms_in_window(T_S, u, t1, t2)
    assert abs(got**2 - mean_sq) <= bound_mean_sq
    assert got == pytest.approx(exact, rel=bound_mean_sq / mean_sq)


def test_rms_is_time_weighted_for_nonuniform_sampling():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.2e-3, 1.8e-3, 4000))
    f_hz = 5.0
    u = AMP_M * np.sin(2 * np.pi * f_hz * t)
    dt_max = float(np.max(np.diff(t)))
    bound = 2 * (2 * np.pi * f_hz) ** 2 * dt_max**2 / 12 / 0.5  # relative on the mean square
    assert m.rms_in_window(t, u, 1.0, 3.0) == pytest.approx(AMP_M / math.sqrt(2), rel=bound)


def test_rms_of_vector_signal_uses_euclidean_norm():
    w = 2 * np.pi * 3.3
    u = AMP_M * np.column_stack([np.cos(w * T_S), np.sin(w * T_S)])  # ||u|| = A exactly
    assert m.rms_in_window(T_S, u, 2.0, 3.0) == pytest.approx(AMP_M, rel=1e-12)


def test_peak_angular_error_per_joint():
    th_r = np.zeros((100, 2))
    th_f = np.column_stack([0.03 * np.sin(np.linspace(0, 6, 100)), -0.05 * np.linspace(0, 1, 100)])
    got = m.peak_angular_error_rad(th_f, th_r)
    assert got.shape == (2,)
    assert np.allclose(got, [np.max(np.abs(th_f[:, 0])), 0.05], rtol=0, atol=1e-15)


def test_peak_angular_error_wrap():
    th_f = np.array([[np.pi - 0.01, 0.0]])
    th_r = np.array([[-np.pi + 0.01, 0.0]])
    assert m.peak_angular_error_rad(th_f, th_r, wrap=True)[0] == pytest.approx(0.02, abs=1e-12)
    assert m.peak_angular_error_rad(th_f, th_r)[0] == pytest.approx(2 * np.pi - 0.02, abs=1e-12)


# ----------------------------------------------------------------------------
# envelopes
# ----------------------------------------------------------------------------


def test_hilbert_envelope_of_band_limited_modulation():
    # Gaussian modulation (bandwidth ~0.5 Hz) of a 20 Hz carrier, ~0 at both ends: Hilbert is exact
    env_exact = AMP_M * np.exp(-(((T_S - 2.5) / 0.6) ** 2))
    u = env_exact * np.sin(2 * np.pi * 20.0 * T_S)
    env = m.envelope(T_S, u, method="hilbert")
    big = env_exact > 1e-3 * AMP_M
    assert np.max(np.abs(env[big] / env_exact[big] - 1)) < 1e-6


def test_hilbert_envelope_of_decay_away_from_ends():
    tau_s, f_hz = 1.5, 20.0
    env_exact = AMP_M * np.exp(-T_S / tau_s)
    u = env_exact * np.sin(2 * np.pi * f_hz * T_S)
    env = m.envelope(T_S, u, method="hilbert")
    inner = (T_S > 0.5) & (T_S < 4.5)
    # the record is not periodic: the wrap-around kink at t = 0 leaks an error of ~0.5 % of the
    # initial amplitude into the interior (absolute, so large relative to the late, small envelope)
    assert np.max(np.abs(env[inner] - env_exact[inner])) < 1e-2 * AMP_M


def test_peak_hold_envelope_is_running_max_from_future():
    u = np.array([0.0, 3.0, -1.0, 2.0, -0.5, 0.1])
    t = np.arange(u.size) * 0.1
    assert np.array_equal(m.envelope(t, u, method="peak_hold"), [3.0, 3.0, 2.0, 2.0, 0.5, 0.1])


def test_envelope_remove_mean():
    u = 1.0 + AMP_M * np.sin(2 * np.pi * 10 * T_S)
    env = m.envelope(T_S, u, method="peak_hold", remove_mean=True)
    assert env[0] == pytest.approx(AMP_M, rel=1e-6)


# ----------------------------------------------------------------------------
# settling
# ----------------------------------------------------------------------------


def _forced_then_decay(t, amp, f_hz, tau_s, t_off):
    w = 2 * np.pi * f_hz
    tt = t - t_off
    return np.where(t < t_off, amp * np.sin(w * tt), amp * np.exp(-np.maximum(tt, 0) / tau_s) * np.sin(w * tt))


def _exact_settling(amp, f_hz, tau_s, band):
    """Independent answer: the last time |u| = band*amp, found on the analytic signal."""
    from scipy.optimize import brentq

    w = 2 * np.pi * f_hz
    thr = band * amp

    def g(s):
        return amp * math.exp(-s / tau_s) * abs(math.sin(w * s)) - thr

    t_bound = tau_s * math.log(1 / band)  # |u| <= A exp(-s/tau) <= thr after this
    s = np.linspace(t_bound - 1.0 / f_hz, t_bound, 20001)
    vals = np.array([g(x) for x in s])
    i = np.nonzero(vals > 0)[0][-1]
    return brentq(g, s[i], s[i + 1], xtol=1e-12)


@pytest.mark.parametrize("tau_s", [0.15, 0.3])
def test_settling_of_exponential_decay(tau_s):
    f_hz, band, t_off = 20.0, 0.05, 3.0
    dt = 1e-4
    t = np.arange(0, 50001) * dt
    u = _forced_then_decay(t, AMP_M, f_hz, tau_s, t_off)
    res = m.settling_time_s(t, u, t_off, 2.0, 3.0, band=band)
    assert res.settled
    assert res.u_ss == pytest.approx(AMP_M, rel=1 - math.cos(math.pi * f_hz * dt))
    t_analytic = tau_s * math.log(1 / band)
    # the envelope bound A exp(-t/tau) is met at a |sin| peak within half a period before it
    assert t_analytic - 0.5 / f_hz <= res.settling_time_s <= t_analytic
    # against the exact last band crossing: linear interpolation error << dt
    assert res.settling_time_s == pytest.approx(_exact_settling(AMP_M, f_hz, tau_s, band), abs=0.1 * dt)
    assert res.hold_s == pytest.approx(t[-1] - t_off - res.settling_time_s, abs=1e-12)
    assert res.last_exit_s == res.settling_time_s and res.min_hold_s == pytest.approx(1.0)


def test_settling_vector_signal_and_nonuniform_time():
    rng = np.random.default_rng(3)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5e-4, 1.5e-4, 50000))])
    t = t[t <= 5.0]
    s = _forced_then_decay(t, AMP_M, 20.0, 0.3, 3.0)
    u = np.column_stack([s, 0.5 * s])
    res = m.settling_time_s(t, u, 3.0, 2.0, 3.0)
    dt_max = float(np.max(np.diff(t)))
    assert res.u_ss == pytest.approx(AMP_M * math.sqrt(1.25), rel=1 - math.cos(math.pi * 20.0 * dt_max))
    assert res.settling_time_s == pytest.approx(_exact_settling(AMP_M, 20.0, 0.3, 0.05), abs=dt_max)


def test_settling_never_settles_gives_nan():
    u = AMP_M * np.sin(2 * np.pi * 5.37 * T_S)  # keeps oscillating after t_off
    res = m.settling_time_s(T_S, u, 3.0, 2.0, 3.0)
    assert not res.settled
    assert math.isnan(res.settling_time_s)
    slow = _forced_then_decay(T_S, AMP_M, 5.0, 2.0, 3.0)  # needs 6 s, only 2 s recorded
    res = m.settling_time_s(T_S, slow, 3.0, 2.0, 3.0)
    assert not res.settled and math.isnan(res.settling_time_s)


def test_settling_end_of_record_zero_crossing_is_not_settling():
    # 5 Hz: the last sample (t = 5 s) is a zero crossing, inside the band by chance
    u = AMP_M * np.sin(2 * np.pi * 5 * T_S)
    res = m.settling_time_s(T_S, u, 3.0, 2.0, 3.0)
    assert abs(u[-1]) < res.threshold  # the trap
    assert not res.settled and math.isnan(res.settling_time_s)
    assert res.hold_s < 0.01 and res.last_exit_s > 1.99


def test_settling_short_hold_needs_explicit_min_hold():
    tau_s = 0.5  # settles 1.50 s after t_off, seen in the band for only 0.5 s of the record
    u = _forced_then_decay(T_S, AMP_M, 20.0, tau_s, 3.0)
    res = m.settling_time_s(T_S, u, 3.0, 2.0, 3.0)
    assert not res.settled and math.isnan(res.settling_time_s)
    assert res.last_exit_s == pytest.approx(_exact_settling(AMP_M, 20.0, tau_s, 0.05), abs=0.1 * DT_S)
    ok = m.settling_time_s(T_S, u, 3.0, 2.0, 3.0, min_hold_s=0.25)  # 0.25 s = 5 periods of 20 Hz
    assert ok.settled and ok.settling_time_s == pytest.approx(res.last_exit_s)


def test_settling_already_in_band_is_zero():
    u = np.where(T_S < 3.0, AMP_M * np.sin(2 * np.pi * 5 * T_S), 0.0)
    res = m.settling_time_s(T_S, u, 3.0, 2.0, 3.0)
    assert res.settled and res.settling_time_s == pytest.approx(0.0, abs=DT_S)


def test_settling_preconditions():
    u = AMP_M * np.sin(2 * np.pi * 5 * T_S)
    with pytest.raises(MetricError, match="outside the signal"):
        m.settling_time_s(T_S, u, 3.0, 2.0, 6.0)
    with pytest.raises(MetricError, match="after t_off"):
        m.settling_time_s(T_S, u, 2.5, 2.0, 3.0)
    with pytest.raises(MetricError, match="t_off_s"):
        m.settling_time_s(T_S, u, 5.0, 2.0, 3.0)
    with pytest.raises(MetricError, match="band"):
        m.settling_time_s(T_S, u, 3.0, 2.0, 3.0, band=1.5)
    with pytest.raises(MetricError, match="min_hold_s"):
        m.settling_time_s(T_S, u, 3.0, 2.0, 3.0, min_hold_s=-1.0)
    with pytest.raises(MetricError, match="u_ss is zero"):
        m.settling_time_s(T_S, np.zeros_like(T_S), 3.0, 2.0, 3.0)


# ----------------------------------------------------------------------------
# forced amplitude and rise time
# ----------------------------------------------------------------------------


def test_forced_amplitude_half_peak_to_peak_and_center():
    f_hz, offset = 1.91, 0.2
    y = offset + AMP_M * np.sin(2 * np.pi * f_hz * T_S)
    fa = m.forced_amplitude(T_S, y, 2.0, 3.0)
    sampling = 1 - math.cos(math.pi * f_hz * DT_S)
    assert fa.amplitude == pytest.approx(AMP_M, rel=2 * sampling + 1e-12)
    assert fa.center == pytest.approx(offset, abs=AMP_M * sampling + 1e-15)
    fb = m.forced_amplitude(T_S, y, 2.0, 3.0, method="peak_about_mean")
    # mean over 1.91 periods is off the centre by up to A/(pi*1.91*2); the peak about it is larger by as much
    assert fb.amplitude == pytest.approx(AMP_M, rel=1 / (2 * math.pi * 1.91) + 1e-3)


@pytest.mark.parametrize("f_hz, tau_s", [(1.91, 0.16), (10.0, 0.5)])
def test_rise_time_peak_of_growing_oscillation(f_hz, tau_s):
    w = 2 * np.pi * f_hz
    y = AMP_M * (1 - np.exp(-T_S / tau_s)) * np.sin(w * T_S)
    fa = m.forced_amplitude(T_S, y, 4.0, 5.0)
    res = m.rise_time_s(T_S, y, fa.amplitude, 0.95, 0.0, center=0.0, method="peak")
    assert res.reached
    t_env = tau_s * math.log(1 / 0.05)  # the envelope A (1 - exp(-t/tau)) reaches 0.95 A here
    # |y| reaches it at the first |sin| peak after t_env: within half a period (plus sampling)
    assert t_env - DT_S <= res.rise_time_s <= t_env + 0.5 / f_hz


def test_rise_time_hilbert_of_slow_growth():
    f_hz, tau_s = 10.0, 0.5  # 1/(w tau) = 0.03: an envelope is well defined
    y = AMP_M * (1 - np.exp(-T_S / tau_s)) * np.sin(2 * np.pi * f_hz * T_S)
    res = m.rise_time_s(T_S, y, AMP_M, 0.95, method="hilbert")
    # the Hilbert envelope tracks A (1 - exp(-t/tau)); error within half a period
    assert res.rise_time_s == pytest.approx(tau_s * math.log(20), abs=0.5 / f_hz)


def test_rise_time_never_reached():
    y = AMP_M * np.sin(2 * np.pi * 2 * T_S)
    res = m.rise_time_s(T_S, y, 2 * AMP_M, 0.95)
    assert not res.reached and math.isnan(res.rise_time_s)
    with pytest.raises(MetricError, match="forced_amplitude"):
        m.rise_time_s(T_S, y, 0.0)
    with pytest.raises(MetricError, match="scalar"):
        m.rise_time_s(T_S, np.column_stack([y, y]), AMP_M)


# ----------------------------------------------------------------------------
# spectrum
# ----------------------------------------------------------------------------


def test_fft_tone_at_bin_centre_hann():
    f_hz = 17.0
    u = AMP_M * np.sin(2 * np.pi * f_hz * T_S + 0.7)
    freq, amp = m.fft_amplitude_spectrum(T_S, u, 2.0, 3.0, window="hann")
    assert freq[1] - freq[0] == pytest.approx(1.0, rel=1e-9)  # seed: T = 1 s, df = 1 Hz
    k = int(np.argmax(amp))
    assert freq[k] == pytest.approx(f_hz, abs=1e-9)
    assert amp[k] == pytest.approx(AMP_M, rel=1e-3)
    peaks = m.find_peaks_hz(freq, amp, n=1)
    assert peaks.freq_hz[0] == pytest.approx(f_hz, abs=1e-6)
    assert peaks.amplitude[0] == pytest.approx(AMP_M, rel=1e-3)


@pytest.mark.parametrize("f_hz", [17.3, 46.5, 82.77])
def test_fft_off_bin_tone_interpolated(f_hz):
    u = AMP_M * np.sin(2 * np.pi * f_hz * T_S + 0.2)
    freq, amp = m.fft_amplitude_spectrum(T_S, u, 2.0, 3.0)
    df = freq[1] - freq[0]
    p = m.find_peaks_hz(freq, amp, n=1)
    assert abs(p.freq_hz[0] - f_hz) <= 0.1 * df
    assert p.amplitude[0] == pytest.approx(AMP_M, rel=0.04)  # residual scalloping of Gaussian interpolation
    raw = m.find_peaks_hz(freq, amp, n=1, interpolate=False)
    assert abs(raw.freq_hz[0] - f_hz) <= 0.5 * df


def test_find_peaks_three_tones_sorted_by_frequency():
    tones = [(17.6, 1.0), (46.3, 0.3), (82.5, 0.1)]
    u = sum(a * AMP_M * np.sin(2 * np.pi * f * T_S) for f, a in tones)
    freq, amp = m.fft_amplitude_spectrum(T_S, u, 2.0, 3.0)
    p = m.find_peaks_hz(freq, amp, n=3)
    assert np.allclose(p.freq_hz, [f for f, _ in tones], atol=0.1)


def test_fft_vector_signal_and_mean_removal():
    u = np.column_stack([0.01 + AMP_M * np.sin(2 * np.pi * 10 * T_S), AMP_M * np.cos(2 * np.pi * 20 * T_S)])
    freq, amp = m.fft_amplitude_spectrum(T_S, u, 2.0, 3.0, remove_mean=True)
    assert amp.shape == (freq.size, 2)
    assert amp[0, 0] < 1e-15 and amp[10, 0] == pytest.approx(AMP_M, rel=1e-3)
    assert amp[20, 1] == pytest.approx(AMP_M, rel=1e-3)


def test_fft_rejects_nonuniform_sampling():
    t = T_S.copy()
    t[2500] += 0.3 * DT_S
    with pytest.raises(MetricError, match="not uniform"):
        m.fft_amplitude_spectrum(t, np.sin(t), 2.0, 3.0)
    with pytest.raises(MetricError, match="not uniform"):
        m.envelope(t, np.sin(t), method="hilbert")
    # rounding of written times (1e-9 s) is accepted
    m.fft_amplitude_spectrum(np.round(T_S + 1e-10, 9), np.sin(T_S), 2.0, 3.0)


def test_generic_preconditions():
    u = np.sin(T_S)
    with pytest.raises(MetricError, match="outside the signal"):
        m.rms_in_window(T_S, u, -1.0, 1.0)
    with pytest.raises(MetricError, match="empty"):
        m.rms_in_window(T_S, u, 2.0, 2.0)
    with pytest.raises(MetricError, match="at least"):
        m.rms_in_window(T_S, u, 2.0, 2.0015)
    bad = u.copy()
    bad[10] = np.nan
    with pytest.raises(MetricError, match="non-finite"):
        m.rms_in_window(T_S, bad, 2.0, 3.0)
    with pytest.raises(MetricError, match="shape"):
        m.rms_in_window(T_S, u[:-1], 2.0, 3.0)
    with pytest.raises(MetricError, match="strictly increasing"):
        m.rms_in_window(np.r_[T_S[:10], T_S[9:]], np.r_[u[:10], u[9:]], 0.0, 3.0)
    with pytest.raises(MetricError, match="unknown window"):
        m.fft_amplitude_spectrum(T_S, u, 2.0, 3.0, window="no-such-window")
    with pytest.raises(MetricError, match="unknown envelope method"):
        m.envelope(T_S, u, method="magic")
    assert issubclass(MetricError, ValueError)


# ----------------------------------------------------------------------------
# premise checks
# ----------------------------------------------------------------------------


def test_window_steadiness_steady_tone():
    f_hz = 1.91  # the seed's forcing: 12 rad/s
    u = AMP_M * np.sin(2 * np.pi * f_hz * T_S)
    res = m.window_steadiness(T_S, u, 2.0, 3.0, period_s=1 / f_hz)
    assert res.steady
    assert abs(res.peak_drift) < 1e-4 and abs(res.rms_drift) < 1e-4


def test_window_steadiness_flags_decaying_transient():
    # forced 1.91 Hz plus an undecayed 0.9 Hz pendulum transient with tau = 2 s (REFERENCE.md)
    u = AMP_M * np.sin(2 * np.pi * 1.91 * T_S) + 2 * AMP_M * np.exp(-T_S / 2.0) * np.sin(2 * np.pi * 0.9 * T_S)
    res = m.window_steadiness(T_S, u, 2.0, 3.0, threshold=0.05, period_s=1 / 1.91)
    assert not res.steady
    pure = AMP_M * np.exp(-T_S / 2.0) * np.sin(2 * np.pi * 20 * T_S)
    r = m.window_steadiness(T_S, pure, 2.0, 3.0)
    # the two half-window peaks lie half a window (0.5 s) apart: drift exp(-0.5/tau) - 1
    assert r.peak_drift == pytest.approx(math.exp(-0.5 / 2.0) - 1, abs=0.01)
    assert not r.steady and math.isnan(r.rms_drift)


def test_decay_time_constants():
    assert m.slowest_decay_time_constant_s([0.9, 17.6], [0.08, 0.02]) == pytest.approx(
        1 / (0.08 * 2 * math.pi * 0.9), rel=1e-12)
    # overdamped: slow real root
    tau = m.decay_time_constants_s(1.0, 2.0)
    assert float(tau) == pytest.approx(1 / (2 * math.pi * (2 - math.sqrt(3))), rel=1e-12)
    with pytest.raises(MetricError):
        m.decay_time_constants_s([1.0, -1.0], 0.02)


def test_frequencies_resolvable_hann():
    assert m.main_lobe_half_width_hz(1.0, "hann") == 2.0
    assert not m.frequencies_resolvable(0.9, 1.91, 1.0)  # seed 001's pendulum vs forcing in 1 s
    assert m.frequencies_resolvable(17.6, 46.3, 1.0)
    assert m.frequencies_resolvable(0.9, 1.91, 2.0, "boxcar")
