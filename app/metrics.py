"""Response metrics of seed 001 (sec. 2.6) as pure functions on numpy arrays.

No Exudyn, no plotting. Every function takes raw arrays and explicit
thresholds, checks its preconditions and raises :class:`MetricError` (a
``ValueError``) with a one-line message when they fail: NaN or infinite
values, mismatched shapes, time not strictly increasing, too few samples,
a window outside the signal, or non-uniform sampling where a uniform grid is
needed.

Conventions
-----------
* Time arrays are 1-D, in seconds, strictly increasing (``t_s``).
* A signal ``u`` is ``(n,)`` or ``(n, d)``; where a scalar amplitude is
  needed the Euclidean norm over the ``d`` components is used (seed 001,
  sec. 2.6: "vector norms are computed using the Euclidean norm"). The
  results carry the unit of ``u`` (metres for the tip displacement).
* Uniform sampling (FFT, Hilbert envelope) means
  ``max |dt_i - mean(dt)| <= dt_rtol * mean(dt)``; the default
  ``dt_rtol = 1e-3`` (:data:`DEFAULT_DT_RTOL`) accepts times rounded when
  written to file and rejects the output of a variable-step solver. A timing
  jitter of ``dt_rtol * dt`` perturbs a sample of a tone of frequency ``f``
  by at most ``2 pi f dt * dt_rtol`` of its amplitude, far below the 1e-3
  amplitude accuracy claimed for the spectrum.
* A window ``[t1_s, t2_s]`` must lie inside ``[t_s[0], t_s[-1]]`` up to
  ``1e-6`` of the median time step (floating-point slack only).

Settling time, as resolved in ``REFERENCE.md`` (seed 001): the printed
formula ``|u_env - u_ss| <= eps * u_ss`` can never hold in a free decay
(``u_env -> 0``); the prose means "decays below 5 % of ``u_ss``", so
``t_settle = min{t >= t_off : u_env(tau) <= eps * u_ss for all tau >= t}``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.signal

__all__ = [
    "DEFAULT_DT_RTOL",
    "MetricError",
    "SettlingResult",
    "RiseResult",
    "ForcedAmplitude",
    "Spectrum",
    "SpectralPeaks",
    "SteadinessResult",
    "trajectory_deviation_m",
    "rms_in_window",
    "peak_in_window",
    "envelope",
    "settling_time_s",
    "forced_amplitude",
    "rise_time_s",
    "peak_angular_error_rad",
    "fft_amplitude_spectrum",
    "find_peaks_hz",
    "window_steadiness",
    "decay_time_constants_s",
    "slowest_decay_time_constant_s",
    "main_lobe_half_width_hz",
    "frequencies_resolvable",
]

DEFAULT_DT_RTOL = 1e-3
"""Default relative tolerance on the time step for "uniform sampling"."""

_EDGE_FRACTION_OF_DT = 1e-6
"""Slack (as a fraction of the median time step) when matching window edges to samples."""

_MAIN_LOBE_HALF_WIDTH_BINS = {"hann": 2.0, "hanning": 2.0, "boxcar": 1.0, "rectangular": 1.0,
                              "hamming": 2.0, "blackman": 3.0}


class MetricError(ValueError):
    """A metric's precondition does not hold; the message is one line."""


# ----------------------------------------------------------------------------
# precondition helpers
# ----------------------------------------------------------------------------


def _as_time(t_s: np.ndarray, min_samples: int = 2) -> np.ndarray:
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1:
        raise MetricError(f"t_s must be 1-D, got shape {t.shape}")
    if t.size < min_samples:
        raise MetricError(f"t_s has {t.size} samples, at least {min_samples} needed")
    bad = ~np.isfinite(t)
    if bad.any():
        raise MetricError(f"t_s has {int(bad.sum())} non-finite value(s), first at index {int(np.argmax(bad))}")
    dt = np.diff(t)
    if (dt <= 0.0).any():
        i = int(np.argmax(dt <= 0.0))
        raise MetricError(f"t_s must be strictly increasing: t[{i + 1}] = {t[i + 1]!r} <= t[{i}] = {t[i]!r}")
    return t


def _as_signal(u: np.ndarray, n: int, name: str = "u") -> np.ndarray:
    """Return ``u`` as a float array of shape (n,) or (n, d)."""
    a = np.asarray(u, dtype=float)
    if a.ndim not in (1, 2) or a.shape[0] != n:
        raise MetricError(f"{name} must have shape ({n},) or ({n}, d) to match t_s, got {a.shape}")
    if a.ndim == 2 and a.shape[1] < 1:
        raise MetricError(f"{name} has no components (shape {a.shape})")
    bad = ~np.isfinite(a)
    if bad.any():
        raise MetricError(f"{name} has {int(bad.sum())} non-finite value(s)")
    return a


def _as_scalar_signal(y: np.ndarray, n: int, name: str = "y") -> np.ndarray:
    a = _as_signal(y, n, name)
    if a.ndim == 2:
        if a.shape[1] != 1:
            raise MetricError(f"{name} must be a scalar signal (n,) or (n, 1), got {a.shape}")
        a = a[:, 0]
    return a


def _norm(u: np.ndarray) -> np.ndarray:
    return np.abs(u) if u.ndim == 1 else np.sqrt(np.sum(u * u, axis=1))


def _edge_tol(t: np.ndarray) -> float:
    return _EDGE_FRACTION_OF_DT * float(np.median(np.diff(t)))


def _check_window(t: np.ndarray, t1_s: float, t2_s: float) -> tuple[float, float]:
    t1, t2 = float(t1_s), float(t2_s)
    if not (math.isfinite(t1) and math.isfinite(t2)):
        raise MetricError(f"window [{t1_s}, {t2_s}] s is not finite")
    if not t2 > t1:
        raise MetricError(f"window [{t1}, {t2}] s is empty: t2_s must exceed t1_s")
    tol = _edge_tol(t)
    if t1 < t[0] - tol or t2 > t[-1] + tol:
        raise MetricError(f"window [{t1}, {t2}] s lies outside the signal [{t[0]}, {t[-1]}] s")
    return max(t1, t[0]), min(t2, t[-1])


def _window_mask(t: np.ndarray, t1: float, t2: float, half_open: bool = False) -> np.ndarray:
    tol = _edge_tol(t)
    if half_open:
        return (t >= t1 - tol) & (t < t2 - tol)
    return (t >= t1 - tol) & (t <= t2 + tol)


def _check_uniform(t: np.ndarray, dt_rtol: float) -> float:
    """Return the mean time step; raise unless sampling is uniform to ``dt_rtol``."""
    if not dt_rtol > 0.0:
        raise MetricError(f"dt_rtol must be positive, got {dt_rtol}")
    dt = np.diff(t)
    mean_dt = float(np.mean(dt))
    dev = float(np.max(np.abs(dt - mean_dt))) / mean_dt
    if dev > dt_rtol:
        raise MetricError(
            f"sampling is not uniform: max |dt - mean dt| / mean dt = {dev:.3g} > dt_rtol = {dt_rtol:g}"
            " (resample onto a uniform grid first)"
        )
    return mean_dt


def _check_fraction(value: float, name: str, *, closed_right: bool = False) -> float:
    v = float(value)
    ok = 0.0 < v <= 1.0 if closed_right else 0.0 < v < 1.0
    if not ok:
        interval = "(0, 1]" if closed_right else "(0, 1)"
        raise MetricError(f"{name} must lie in {interval}, got {value}")
    return v


def _require_samples(count: int, need: int, what: str) -> None:
    if count < need:
        raise MetricError(f"{what} holds {count} sample(s), at least {need} needed")


# ----------------------------------------------------------------------------
# deviation, RMS, peaks
# ----------------------------------------------------------------------------


def trajectory_deviation_m(x_f_m: np.ndarray, x_r_m: np.ndarray) -> np.ndarray:
    """End-effector trajectory deviation ``dx(t) = ||x_f(t) - x_r(t)||_2``.

    Parameters
    ----------
    x_f_m, x_r_m
        Flexible and rigid end-effector positions, shape ``(n, 2)`` (or
        ``(n, d)``), m, sampled at the same times.

    Returns
    -------
    numpy.ndarray
        Deviation per sample, shape ``(n,)``, m.
    """
    xf = np.asarray(x_f_m, dtype=float)
    xr = np.asarray(x_r_m, dtype=float)
    if xf.shape != xr.shape:
        raise MetricError(f"x_f_m and x_r_m differ in shape: {xf.shape} vs {xr.shape}")
    if xf.ndim != 2 or xf.shape[0] < 1 or xf.shape[1] < 1:
        raise MetricError(f"positions must have shape (n, d), got {xf.shape}")
    if not (np.isfinite(xf).all() and np.isfinite(xr).all()):
        raise MetricError("positions contain non-finite values")
    return np.sqrt(np.sum((xf - xr) ** 2, axis=1))


def rms_in_window(t_s: np.ndarray, u: np.ndarray, t1_s: float, t2_s: float, *, min_samples: int = 4) -> float:
    """Time-weighted RMS of ``||u||_2`` over ``[t1_s, t2_s]`` (seed 001, sec. 2.6).

    ``u_rms = sqrt(1/(t2 - t1) * int_{t1}^{t2} ||u(t)||^2 dt)``, integrated
    with the trapezoidal rule on ``||u||^2`` (linearly interpolated at window
    edges that fall between samples), so it is correct for any sampling.
    The quadrature error of the mean square is at most
    ``max|d^2/dt^2 ||u||^2| * dt_max^2 / 12``; over whole periods of a
    uniformly sampled tone it is exact to rounding.

    Parameters
    ----------
    t_s
        Sample times, s, shape ``(n,)``, strictly increasing.
    u
        Signal, shape ``(n,)`` or ``(n, d)`` (e.g. tip displacement, m).
    t1_s, t2_s
        Window, s, inside the signal.
    min_samples
        Minimum number of samples inside the window.

    Returns
    -------
    float
        RMS in the unit of ``u``.
    """
    t = _as_time(t_s)
    a = _as_signal(u, t.size)
    t1, t2 = _check_window(t, t1_s, t2_s)
    mask = _window_mask(t, t1, t2)
    _require_samples(int(mask.sum()), min_samples, f"window [{t1}, {t2}] s")
    sq = _norm(a) ** 2
    inner = (t > t1) & (t < t2)
    tt = np.concatenate(([t1], t[inner], [t2]))
    ss = np.concatenate(([np.interp(t1, t, sq)], sq[inner], [np.interp(t2, t, sq)]))
    mean_sq = float(np.trapezoid(ss, tt)) / (t2 - t1)
    return math.sqrt(max(mean_sq, 0.0))


def peak_in_window(t_s: np.ndarray, u: np.ndarray, t1_s: float, t2_s: float, *, min_samples: int = 2) -> float:
    """Largest sampled ``||u||_2`` in ``[t1_s, t2_s]`` (unit of ``u``).

    A sampled peak underestimates the true peak of a tone of frequency ``f``
    by at most a fraction ``1 - cos(pi f dt)``.
    """
    t = _as_time(t_s)
    a = _as_signal(u, t.size)
    t1, t2 = _check_window(t, t1_s, t2_s)
    mask = _window_mask(t, t1, t2)
    _require_samples(int(mask.sum()), min_samples, f"window [{t1}, {t2}] s")
    return float(np.max(_norm(a)[mask]))


def peak_angular_error_rad(theta_f_rad: np.ndarray, theta_r_rad: np.ndarray, *, wrap: bool = False) -> np.ndarray:
    """Peak joint-angle error per joint, ``max_t |theta_f - theta_r|``.

    Parameters
    ----------
    theta_f_rad, theta_r_rad
        Flexible and rigid joint angles, shape ``(n, k)`` (``k = 2`` joints),
        rad, at the same times.
    wrap
        Wrap each difference into ``(-pi, pi]`` before taking ``|.|`` (use for
        angles stored modulo ``2 pi``; joint angles from a simulation are
        continuous and need no wrapping).

    Returns
    -------
    numpy.ndarray
        Shape ``(k,)``, rad.
    """
    tf = np.asarray(theta_f_rad, dtype=float)
    tr = np.asarray(theta_r_rad, dtype=float)
    if tf.shape != tr.shape:
        raise MetricError(f"theta_f_rad and theta_r_rad differ in shape: {tf.shape} vs {tr.shape}")
    if tf.ndim != 2 or tf.shape[0] < 1:
        raise MetricError(f"joint angles must have shape (n, k), got {tf.shape}")
    if not (np.isfinite(tf).all() and np.isfinite(tr).all()):
        raise MetricError("joint angles contain non-finite values")
    d = tf - tr
    if wrap:
        d = -((-d + np.pi) % (2.0 * np.pi) - np.pi)
    return np.max(np.abs(d), axis=0)


# ----------------------------------------------------------------------------
# envelopes, settling, rise
# ----------------------------------------------------------------------------


def envelope(
    t_s: np.ndarray,
    u: np.ndarray,
    *,
    method: str = "hilbert",
    remove_mean: bool = False,
    dt_rtol: float = DEFAULT_DT_RTOL,
) -> np.ndarray:
    """Amplitude envelope of an oscillation.

    Parameters
    ----------
    t_s
        Sample times, s.
    u
        Signal ``(n,)`` or ``(n, d)``.
    method
        ``"hilbert"``: modulus of the analytic signal
        (:func:`scipy.signal.hilbert`); needs uniform sampling. For ``(n, d)``
        signals it is the root-sum-square of the component envelopes, an upper
        bound of ``||u(t)||`` that is tight when the components are in phase.
        The FFT behind it treats the record as periodic, so the envelope is
        distorted within about one period of each end.
        ``"peak_hold"``: ``u_env(t_i) = max_{j >= i} ||u(t_j)||``, the running
        maximum from the future. It is exactly the quantity in the settling
        definition, works for any sampling and is non-increasing.
    remove_mean
        Subtract the record mean (per component) first. An elastic
        displacement oscillates about roughly zero: leave it ``False`` unless
        the signal has an offset that is not part of the oscillation.
    dt_rtol
        Relative tolerance on the time step (``"hilbert"`` only).

    Returns
    -------
    numpy.ndarray
        Envelope, shape ``(n,)``, unit of ``u``.
    """
    t = _as_time(t_s, min_samples=2)
    a = _as_signal(u, t.size)
    if remove_mean:
        a = a - np.mean(a, axis=0)
    if method == "peak_hold":
        return np.maximum.accumulate(_norm(a)[::-1])[::-1]
    if method == "hilbert":
        _check_uniform(t, dt_rtol)
        _require_samples(t.size, 8, "signal")
        env = np.abs(scipy.signal.hilbert(a, axis=0))
        return env if env.ndim == 1 else np.sqrt(np.sum(env * env, axis=1))
    raise MetricError(f"unknown envelope method '{method}'; valid: 'hilbert', 'peak_hold'")


@dataclass(frozen=True)
class SettlingResult:
    """Settling time after the excitation stops (seed 001, sec. 2.6, item 3).

    Attributes
    ----------
    settling_time_s
        ``t_settle - t_off``, s; NaN when ``settled`` is False.
    settled
        True when ``||u||`` was seen to stay inside the band for at least
        ``min_hold_s`` up to the end of the record.
    u_ss
        Reference amplitude: peak ``||u||`` in ``[t1, t2]`` (unit of ``u``).
    threshold
        ``band * u_ss``.
    band
        Relative band (seed: 0.05).
    t_off_s
        Excitation end time, s.
    last_exit_s
        Time after ``t_off`` at which ``||u||`` last left the band (the
        candidate settling time), s, reported even when unconfirmed; NaN when
        ``||u||`` is outside the band at the last sample.
    hold_s
        How long ``||u||`` was seen inside the band after ``last_exit_s``,
        up to the end of the record, s (0 when outside at the last sample).
    min_hold_s
        The hold required to call the signal settled, s.
    """

    settling_time_s: float
    settled: bool
    u_ss: float
    threshold: float
    band: float
    t_off_s: float
    last_exit_s: float
    hold_s: float
    min_hold_s: float


def settling_time_s(
    t_s: np.ndarray,
    u: np.ndarray,
    t_off_s: float,
    t1_s: float,
    t2_s: float,
    band: float = 0.05,
    *,
    min_hold_s: float | None = None,
) -> SettlingResult:
    """Settling time of an oscillation after ``t_off`` (REFERENCE.md resolution).

    ``u_ss = max ||u||`` over ``[t1, t2]`` (the forced regime just before
    ``t_off``); ``t_settle = min{t >= t_off : u_env(tau) <= band * u_ss for
    all tau >= t}`` with the peak-hold envelope, i.e. the last time ``||u||``
    leaves the band, located by linear interpolation between the two samples
    around it. Works for any sampling; the crossing is resolved to
    ``O(dt^2)``, and sampled peaks are low by at most ``1 - cos(pi f dt)``.

    "For all tau >= t" can only be checked up to the end of the record: an
    oscillation still at full amplitude passes through zero, so its last
    samples may lie in the band by chance. The signal therefore counts as
    settled only if it was seen inside the band for at least ``min_hold_s``
    before the record ends; otherwise ``settled=False`` and the value is NaN
    (the end time is never returned in its place; the unconfirmed candidate
    is in ``last_exit_s``).

    Parameters
    ----------
    t_s
        Sample times, s.
    u
        Signal ``(n,)`` or ``(n, d)``, oscillating about zero (e.g. the
        elastic tip displacement ``x_f - x_r``, m).
    t_off_s
        Time the excitation stops, s; inside the record, before its end.
    t1_s, t2_s
        Reference window, s, with ``t2_s <= t_off_s``.
    band
        Relative band in (0, 1) (seed: ``eps = 0.05``).
    min_hold_s
        Required time inside the band before the end of the record, s.
        Default: the reference window length ``t2 - t1`` (1 s in seed 001).
        That window was taken as long enough to show the oscillation's peak,
        so an equally long stretch without a peak above the band shows it has
        gone. Pass a shorter hold (at least half the slowest period) to
        evaluate later settling in a short record.

    Returns
    -------
    SettlingResult
    """
    t = _as_time(t_s)
    a = _as_signal(u, t.size)
    eps = _check_fraction(band, "band")
    t1, t2 = _check_window(t, t1_s, t2_s)
    t_off = float(t_off_s)
    tol = _edge_tol(t)
    if not (math.isfinite(t_off) and t[0] - tol <= t_off < t[-1] - tol):
        raise MetricError(f"t_off_s = {t_off_s} s must lie in the record [{t[0]}, {t[-1]}) s")
    if t2 > t_off + tol:
        raise MetricError(f"reference window end t2_s = {t2} s is after t_off_s = {t_off} s")
    hold_needed = (t2 - t1) if min_hold_s is None else float(min_hold_s)
    if not (math.isfinite(hold_needed) and hold_needed >= 0.0):
        raise MetricError(f"min_hold_s must be finite and non-negative, got {min_hold_s}")
    mask = _window_mask(t, t1, t2)
    _require_samples(int(mask.sum()), 2, f"reference window [{t1}, {t2}] s")
    mag = _norm(a)
    u_ss = float(np.max(mag[mask]))
    if not u_ss > 0.0:
        raise MetricError(f"reference amplitude u_ss is zero in [{t1}, {t2}] s; a relative band is undefined")
    thr = eps * u_ss
    after = np.nonzero(t >= t_off - tol)[0]
    _require_samples(after.size, 2, f"record after t_off = {t_off} s")
    i0 = int(after[0])
    above = np.nonzero(mag[i0:] > thr)[0]
    if above.size == 0:
        t_exit = t_off
    else:
        j = i0 + int(above[-1])
        if j == t.size - 1:
            return SettlingResult(math.nan, False, u_ss, thr, eps, t_off, math.nan, 0.0, hold_needed)
        frac = (mag[j] - thr) / (mag[j] - mag[j + 1])
        t_exit = max(float(t[j] + frac * (t[j + 1] - t[j])), t_off)
    hold = float(t[-1] - t_exit)
    settled = hold >= hold_needed
    value = t_exit - t_off if settled else math.nan
    return SettlingResult(value, settled, u_ss, thr, eps, t_off, t_exit - t_off, hold, hold_needed)


@dataclass(frozen=True)
class ForcedAmplitude:
    """Steady forced amplitude of a scalar oscillation in a window.

    Attributes
    ----------
    amplitude
        Half the peak-to-peak (``method="half_peak_to_peak"``) or the peak
        ``|y - mean|`` (``method="peak_about_mean"``), unit of ``y``.
    center
        The value the oscillation is taken about: the mid-range
        ``(max + min) / 2`` or the time-weighted mean respectively.
    method
        The method used.
    """

    amplitude: float
    center: float
    method: str


def forced_amplitude(
    t_s: np.ndarray,
    y: np.ndarray,
    t1_s: float,
    t2_s: float,
    *,
    method: str = "half_peak_to_peak",
    min_samples: int = 4,
) -> ForcedAmplitude:
    """Steady forced amplitude of a scalar signal in ``[t1_s, t2_s]``.

    ``"half_peak_to_peak"`` (default) is ``(max - min) / 2`` about the
    mid-range; it is insensitive to a constant offset and, for a pure tone
    spanning at least one period, equals its amplitude to the sampling
    error ``1 - cos(pi f dt)``. ``"peak_about_mean"`` is ``max |y - ybar|``
    with the time-weighted mean ``ybar``; it weights the larger lobe of an
    asymmetric oscillation. The window should span at least one period.
    """
    t = _as_time(t_s)
    v = _as_scalar_signal(y, t.size)
    t1, t2 = _check_window(t, t1_s, t2_s)
    mask = _window_mask(t, t1, t2)
    _require_samples(int(mask.sum()), min_samples, f"window [{t1}, {t2}] s")
    w = v[mask]
    if method == "half_peak_to_peak":
        hi, lo = float(np.max(w)), float(np.min(w))
        return ForcedAmplitude(0.5 * (hi - lo), 0.5 * (hi + lo), method)
    if method == "peak_about_mean":
        tw = t[mask]
        mean = float(np.trapezoid(w, tw) / (tw[-1] - tw[0]))
        return ForcedAmplitude(float(np.max(np.abs(w - mean))), mean, method)
    raise MetricError(f"unknown forced-amplitude method '{method}'; valid: 'half_peak_to_peak', 'peak_about_mean'")


@dataclass(frozen=True)
class RiseResult:
    """Rise time of a forced oscillation.

    Attributes
    ----------
    rise_time_s
        ``t_reach - t_start``, s; NaN when ``reached`` is False.
    reached
        False when the envelope never reaches the threshold in the record.
    threshold
        ``fraction * forced_amplitude`` (unit of ``y``).
    t_start_s
        Start of the count, s.
    """

    rise_time_s: float
    reached: bool
    threshold: float
    t_start_s: float


def rise_time_s(
    t_s: np.ndarray,
    y: np.ndarray,
    forced_amplitude: float,
    fraction: float = 0.95,
    t_start_s: float = 0.0,
    *,
    center: float = 0.0,
    method: str = "peak",
    dt_rtol: float = DEFAULT_DT_RTOL,
) -> RiseResult:
    """Time for an oscillation's envelope to first reach ``fraction`` of its forced amplitude.

    Seed 001, sec. 3.1 / Table 3: "time to reach 95 % of steady forced
    response".

    Parameters
    ----------
    t_s
        Sample times, s.
    y
        Scalar signal (e.g. a joint angle, rad).
    forced_amplitude
        Steady forced amplitude (see :func:`forced_amplitude`), > 0.
    fraction
        Fraction in (0, 1] of the forced amplitude to reach (seed: 0.95).
    t_start_s
        Start of the excitation, s; the count starts here.
    center
        Value the oscillation is about (``ForcedAmplitude.center``, or 0 for
        a response about the rest position).
    method
        ``"peak"``: first time ``|y - center|`` reaches the threshold
        (equivalently the running maximum from the past), any sampling, the
        crossing interpolated linearly. ``"hilbert"``: first time the Hilbert
        envelope of ``y - center`` reaches it (uniform sampling; it reaches
        the threshold up to a quarter period earlier than ``"peak"``).
    dt_rtol
        Relative time-step tolerance for ``"hilbert"``.

    Returns
    -------
    RiseResult
        ``reached=False`` and NaN when the threshold is never reached.
    """
    t = _as_time(t_s)
    v = _as_scalar_signal(y, t.size)
    frac = _check_fraction(fraction, "fraction", closed_right=True)
    amp = float(forced_amplitude)
    if not (math.isfinite(amp) and amp > 0.0):
        raise MetricError(f"forced_amplitude must be positive and finite, got {forced_amplitude}")
    t0 = float(t_start_s)
    tol = _edge_tol(t)
    if not (math.isfinite(t0) and t[0] - tol <= t0 < t[-1] - tol):
        raise MetricError(f"t_start_s = {t_start_s} s must lie in the record [{t[0]}, {t[-1]}) s")
    if not math.isfinite(center):
        raise MetricError(f"center must be finite, got {center}")
    if method == "peak":
        mag = np.abs(v - center)
    elif method == "hilbert":
        mag = envelope(t, v - center, method="hilbert", dt_rtol=dt_rtol)
    else:
        raise MetricError(f"unknown rise-time method '{method}'; valid: 'peak', 'hilbert'")
    thr = frac * amp
    i0 = int(np.nonzero(t >= t0 - tol)[0][0])
    hit = np.nonzero(mag[i0:] >= thr)[0]
    if hit.size == 0:
        return RiseResult(math.nan, False, thr, t0)
    j = i0 + int(hit[0])
    if j == i0:
        t_reach = max(float(t[j]), t0)
    else:
        f = (thr - mag[j - 1]) / (mag[j] - mag[j - 1])
        t_reach = max(float(t[j - 1] + f * (t[j] - t[j - 1])), t0)
    return RiseResult(t_reach - t0, True, thr, t0)


# ----------------------------------------------------------------------------
# spectrum
# ----------------------------------------------------------------------------


class Spectrum(NamedTuple):
    """One-sided amplitude spectrum (unpacks as ``freq_hz, amplitude``)."""

    freq_hz: np.ndarray
    amplitude: np.ndarray


class SpectralPeaks(NamedTuple):
    """Picked spectral peaks, ascending in frequency (unpacks as ``freq_hz, amplitude``)."""

    freq_hz: np.ndarray
    amplitude: np.ndarray


def fft_amplitude_spectrum(
    t_s: np.ndarray,
    u: np.ndarray,
    t1_s: float,
    t2_s: float,
    window: str = "hann",
    *,
    remove_mean: bool = False,
    dt_rtol: float = DEFAULT_DT_RTOL,
    min_samples: int = 8,
) -> Spectrum:
    """Amplitude-corrected one-sided spectrum of ``u`` on ``[t1_s, t2_s)``.

    The ``N`` samples with ``t1 <= t < t2`` (half-open, so a record of
    duration ``T = N dt`` gives ``df = 1/T`` exactly when ``T`` is a multiple
    of ``dt``; seed 001: T = 1 s, df = 1 Hz) are multiplied by the periodic
    (DFT-even) window and transformed; amplitudes are ``2 |X_k| / sum(w)``
    (``|X_k| / sum(w)`` at DC and Nyquist), so a tone of amplitude ``A`` at a
    bin centre gives a peak of ``A``. Off-centre, Hann's scalloping loss is
    up to 15 % (1.42 dB); :func:`find_peaks_hz` interpolates.

    Parameters
    ----------
    t_s
        Sample times, s, uniform to ``dt_rtol``.
    u
        Signal ``(n,)`` or ``(n, d)`` (each component transformed).
    t1_s, t2_s
        Window, s, inside the signal.
    window
        Any name :func:`scipy.signal.get_window` accepts (seed: Hann).
    remove_mean
        Subtract the window mean before windowing (a DC offset otherwise
        leaks into the first bins under Hann).
    dt_rtol
        Relative time-step tolerance (see module docstring).
    min_samples
        Minimum number of samples in the window.

    Returns
    -------
    Spectrum
        ``freq_hz`` (``k / (N dt)``, k = 0..N//2) and ``amplitude``
        (``(N//2 + 1,)`` or ``(N//2 + 1, d)``, unit of ``u``).
    """
    t = _as_time(t_s)
    a = _as_signal(u, t.size)
    t1, t2 = _check_window(t, t1_s, t2_s)
    mask = _window_mask(t, t1, t2, half_open=True)
    n = int(mask.sum())
    _require_samples(n, min_samples, f"FFT window [{t1}, {t2}) s")
    tw = t[mask]
    dt = _check_uniform(tw, dt_rtol)
    x = a[mask]
    if remove_mean:
        x = x - np.mean(x, axis=0)
    try:
        w = scipy.signal.get_window(window, n, fftbins=True)
    except ValueError as exc:
        raise MetricError(f"unknown window '{window}': {exc}") from None
    wx = x * (w if x.ndim == 1 else w[:, None])
    spec = np.abs(np.fft.rfft(wx, axis=0)) / np.sum(w)
    spec[1:] *= 2.0
    if n % 2 == 0:
        spec[-1] *= 0.5
    freq = np.fft.rfftfreq(n, d=dt)
    return Spectrum(freq, spec)


def find_peaks_hz(
    freq_hz: np.ndarray,
    amp: np.ndarray,
    n: int = 3,
    min_rel_height: float = 0.01,
    *,
    interpolate: bool = True,
) -> SpectralPeaks:
    """Pick the ``n`` largest local maxima of an amplitude spectrum.

    Uses :func:`scipy.signal.find_peaks` with ``height = min_rel_height *
    max(amp)``; the first and last bins are never peaks (remove the mean
    before the FFT if the DC bin dominates). With ``interpolate`` the peak
    frequency and amplitude come from a parabola through the logarithms of
    the three bins around each peak (Gaussian interpolation; for a Hann
    window the frequency bias is below about 0.02 bins and the amplitude
    scalloping loss drops from 15 % to below 4 %); bins of zero amplitude fall
    back to the bin centre.

    Parameters
    ----------
    freq_hz
        Uniform frequency grid, Hz, shape ``(m,)``.
    amp
        Amplitudes, shape ``(m,)``, >= 0.
    n
        Number of peaks to return (at most).
    min_rel_height
        Minimum peak height relative to the largest amplitude, in (0, 1).
    interpolate
        Refine frequency and amplitude between bins.

    Returns
    -------
    SpectralPeaks
        The chosen (largest) peaks, sorted by ascending frequency.
    """
    f = np.asarray(freq_hz, dtype=float)
    a = np.asarray(amp, dtype=float)
    if f.ndim != 1 or a.shape != f.shape:
        raise MetricError(f"freq_hz and amp must be 1-D of equal length, got {f.shape} and {a.shape}")
    _require_samples(f.size, 3, "spectrum")
    if not (np.isfinite(f).all() and np.isfinite(a).all()):
        raise MetricError("spectrum contains non-finite values")
    if (a < 0.0).any():
        raise MetricError("amplitudes must be non-negative")
    df = np.diff(f)
    if (df <= 0).any() or np.max(np.abs(df - df.mean())) > DEFAULT_DT_RTOL * df.mean():
        raise MetricError("freq_hz must be a uniform, increasing grid")
    if int(n) < 1:
        raise MetricError(f"n must be at least 1, got {n}")
    rel = _check_fraction(min_rel_height, "min_rel_height")
    top = float(np.max(a))
    if top == 0.0:
        return SpectralPeaks(np.empty(0), np.empty(0))
    idx, _ = scipy.signal.find_peaks(a, height=rel * top)
    if idx.size == 0:
        return SpectralPeaks(np.empty(0), np.empty(0))
    idx = idx[np.argsort(a[idx])[::-1][: int(n)]]
    idx = np.sort(idx)
    pf = f[idx].copy()
    pa = a[idx].copy()
    if interpolate:
        step = float(df.mean())
        for m, k in enumerate(idx):
            y0, y1, y2 = a[k - 1], a[k], a[k + 1]
            if min(y0, y1, y2) <= 0.0:
                continue
            l0, l1, l2 = np.log(y0), np.log(y1), np.log(y2)
            den = l0 - 2.0 * l1 + l2
            if den >= 0.0:
                continue
            delta = 0.5 * (l0 - l2) / den
            pf[m] = f[k] + delta * step
            pa[m] = math.exp(l1 - 0.25 * (l0 - l2) * delta)
    return SpectralPeaks(pf, pa)


# ----------------------------------------------------------------------------
# premise checks
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class SteadinessResult:
    """Is the oscillation in a window steady? (premise of seed 001's metrics)

    Attributes
    ----------
    peak_first, peak_second
        Peak ``||u||`` in the first and second half of the window.
    peak_drift
        ``(peak_second - peak_first) / peak_first`` (signed: < 0 decaying).
    rms_first, rms_second
        RMS over the first and the last ``k`` whole periods (only when a
        period is given, else NaN).
    rms_drift
        ``(rms_second - rms_first) / rms_first`` or NaN.
    steady
        ``|peak_drift| <= threshold`` and, when available,
        ``|rms_drift| <= threshold``.
    threshold
        Relative drift allowed.
    """

    peak_first: float
    peak_second: float
    peak_drift: float
    rms_first: float
    rms_second: float
    rms_drift: float
    steady: bool
    threshold: float


def window_steadiness(
    t_s: np.ndarray,
    u: np.ndarray,
    t1_s: float,
    t2_s: float,
    threshold: float = 0.05,
    *,
    period_s: float | None = None,
) -> SteadinessResult:
    """Relative drift of the oscillation amplitude across a window.

    The peak of ``||u||`` in the first half of ``[t1, t2]`` is compared with
    the peak in the second half; each half must hold at least half a period
    of the oscillation for its peak to be a true amplitude. With
    ``period_s`` the RMS over the first and the last ``k`` whole periods
    (``k = max(1, floor(T / (2 P)))``; the two stretches overlap when
    ``P > T/2``) is compared as well; an RMS over a non-integer number of
    periods would drift by up to ``1/(omega T)`` for a perfectly steady tone,
    so no RMS drift is computed without a period.

    Parameters
    ----------
    t_s, u
        Times (s) and signal ``(n,)`` or ``(n, d)``.
    t1_s, t2_s
        Window, s.
    threshold
        Largest relative drift still called steady, in (0, 1) (default 5 %).
    period_s
        Period of the oscillation, s (e.g. of the forcing), at most ``T``.

    Returns
    -------
    SteadinessResult
    """
    t = _as_time(t_s)
    a = _as_signal(u, t.size)
    thr = _check_fraction(threshold, "threshold")
    t1, t2 = _check_window(t, t1_s, t2_s)
    tm = 0.5 * (t1 + t2)
    p1 = peak_in_window(t, a, t1, tm)
    p2 = peak_in_window(t, a, tm, t2)
    if not p1 > 0.0:
        raise MetricError(f"signal is zero in the first half of [{t1}, {t2}] s; a relative drift is undefined")
    peak_drift = (p2 - p1) / p1
    r1 = r2 = rms_drift = math.nan
    if period_s is not None:
        period = float(period_s)
        span = t2 - t1
        if not (math.isfinite(period) and 0.0 < period <= span):
            raise MetricError(f"period_s = {period_s} s must be positive and at most the window length {span} s")
        k = max(1, math.floor(span / (2.0 * period)))
        r1 = rms_in_window(t, a, t1, t1 + k * period)
        r2 = rms_in_window(t, a, t2 - k * period, t2)
        if not r1 > 0.0:
            raise MetricError("RMS of the first period(s) is zero; a relative drift is undefined")
        rms_drift = (r2 - r1) / r1
    steady = abs(peak_drift) <= thr and (math.isnan(rms_drift) or abs(rms_drift) <= thr)
    return SteadinessResult(p1, p2, peak_drift, r1, r2, rms_drift, bool(steady), thr)


def decay_time_constants_s(freq_hz: np.ndarray | float, zeta: np.ndarray | float) -> np.ndarray:
    """Envelope decay time constant of each mode, s.

    For an underdamped mode, ``tau = 1 / (zeta * 2 pi f_n)`` with the undamped
    natural frequency ``f_n``; for ``zeta >= 1`` the slower real root,
    ``tau = 1 / (2 pi f_n (zeta - sqrt(zeta^2 - 1)))``.

    Parameters
    ----------
    freq_hz
        Undamped natural frequencies, Hz (> 0).
    zeta
        Damping ratios (> 0), broadcast against ``freq_hz``.
    """
    f = np.asarray(freq_hz, dtype=float)
    z = np.asarray(zeta, dtype=float)
    try:
        f, z = np.broadcast_arrays(f, z)
    except ValueError:
        raise MetricError(f"freq_hz {f.shape} and zeta {z.shape} do not broadcast") from None
    if not (np.isfinite(f).all() and np.isfinite(z).all()):
        raise MetricError("freq_hz and zeta must be finite")
    if (f <= 0.0).any() or (z <= 0.0).any():
        raise MetricError("freq_hz and zeta must be positive")
    omega = 2.0 * np.pi * f
    rate = np.where(z < 1.0, z * omega, omega * (z - np.sqrt(np.maximum(z * z - 1.0, 0.0))))
    return 1.0 / rate


def slowest_decay_time_constant_s(freq_hz: np.ndarray | float, zeta: np.ndarray | float) -> float:
    """Largest modal decay time constant, s (see :func:`decay_time_constants_s`).

    A transient decays to ``exp(-t / tau)`` of its size after ``t``: a window
    starting ``t1`` after the transient began is steady to a fraction ``eps``
    only if ``t1 >= tau * ln(1 / eps)``.
    """
    return float(np.max(decay_time_constants_s(freq_hz, zeta)))


def main_lobe_half_width_hz(window_length_s: float, window: str = "hann") -> float:
    """Half-width of a window's main lobe, Hz: ``c / T`` (Hann ``c = 2``, boxcar 1, Blackman 3)."""
    length = float(window_length_s)
    if not (math.isfinite(length) and length > 0.0):
        raise MetricError(f"window_length_s must be positive, got {window_length_s}")
    key = window.lower()
    if key not in _MAIN_LOBE_HALF_WIDTH_BINS:
        valid = ", ".join(_MAIN_LOBE_HALF_WIDTH_BINS)
        raise MetricError(f"main-lobe width of window '{window}' unknown; valid: {valid}")
    return _MAIN_LOBE_HALF_WIDTH_BINS[key] / length


def frequencies_resolvable(f1_hz: float, f2_hz: float, window_length_s: float, window: str = "hann") -> bool:
    """Whether two tones are separable in a window of length ``T``.

    Criterion: ``|f1 - f2| >= main-lobe half-width`` (``2/T`` for Hann).
    Closer tones merge into one lobe. The criterion is necessary, not
    sufficient: at exactly ``2/T`` two equal Hann tones may still show no dip,
    depending on their phases. Seed 001: 0.9 Hz and 1.91 Hz in ``T = 1 s``
    (half-width 2 Hz) are not resolvable.
    """
    for name, value in (("f1_hz", f1_hz), ("f2_hz", f2_hz)):
        if not (math.isfinite(float(value)) and float(value) >= 0.0):
            raise MetricError(f"{name} must be finite and non-negative, got {value}")
    return abs(float(f1_hz) - float(f2_hz)) >= main_lobe_half_width_hz(window_length_s, window)
