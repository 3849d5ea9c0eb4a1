"""The two-link arm above the models: paired runs, metrics with premises, eigen-analysis.

``simulate_arm_pair`` runs the rigid and the flexible arm on the same grid;
``arm_metrics`` computes seed 001's metrics (sec. 2.6) from the pair and,
beside each, whether its premise holds; ``arm_eigen`` gives the flexible
arm's eigenfrequencies (joints free and locked) and the cantilever values of
each link by Euler-Bernoulli and Timoshenko for both bending directions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from flexmbs.app import metrics as mt
from flexmbs.app.simulate import Result, arm_scenario, simulate
from flexmbs.models import beam_theory as bt
from flexmbs.models.arm import build_arm
from flexmbs.models.arm_common import ArmOptions, DEFAULT_MESH_SIZE_M, link_geometry, rigid_arm_linear_modes
from flexmbs.models.parameters import ParameterSet
from flexmbs.models.solver import SolverSettings, solver_settings

__all__ = [
    "ArmPair",
    "simulate_arm_pair",
    "arm_metrics",
    "arm_eigen",
    "elastic_vibration_m",
    "HIGHPASS_CUTOFF_HZ",
]

HIGHPASS_CUTOFF_HZ = 50.0
"""Cut-off separating the elastic vibration from the quasi-static deflection that follows
the rigid-body motion (forcing 1.91 Hz and its harmonics, pendulum 0.9 Hz). The arm's
free-joint elastic modes lie at 447 Hz and above (Craig-Bampton, 2 modes), so 50 Hz keeps
every mode; the filter's own response time, about 1/(2 pi 50 Hz) = 3 ms, bounds how
finely a settling time can be resolved."""

FREE_DECAY_WINDOW_S = 0.2
"""Window after t_off in which the elastic ringing is transformed (df = 5 Hz)."""


@dataclass
class ArmPair:
    """A rigid and a flexible run of the same arm and scenario."""

    rigid: Result
    flexible: Result
    params: ParameterSet
    options: ArmOptions


def simulate_arm_pair(
    params: ParameterSet,
    n_modes: int = 1,
    interface: str = "clamped_free",
    options: ArmOptions | None = None,
    settings: SolverSettings | None = None,
    end_time_s: float | None = None,
    mesh_size_m: float = DEFAULT_MESH_SIZE_M,
    family: str = "ffrf",
    rigid: Result | None = None,
) -> ArmPair:
    """Simulate the rigid 2D arm and the flexible arm with the same settings.

    Parameters
    ----------
    params
        Arm parameter set.
    n_modes, interface, mesh_size_m
        Flexible basis (see :func:`flexmbs.models.arm.build_arm`).
    family
        ``"ffrf"`` (default) or ``"beam"`` for the flexible side.
    rigid
        A rigid result to reuse (same params, settings and end time).
    """
    opts = options or ArmOptions()
    settings = settings or solver_settings()
    scen = arm_scenario(params, end_time_s)
    if rigid is None:
        rigid = simulate(build_arm(params, flexible=False, options=opts), scen, settings)
    flex_model = build_arm(params, family=family, n_modes=n_modes, interface=interface, options=opts, mesh_size_m=mesh_size_m)
    flexible = simulate(flex_model, scen, settings, reference=rigid)
    return ArmPair(rigid, flexible, params, opts)


def forward_kinematics_m(params: ParameterSet, joint_angles_rad: np.ndarray) -> np.ndarray:
    """Tip position of the rigid kinematic chain for given joint angles, (n, 2)."""
    l1, l2 = float(params["link1_length_m"]), float(params["link2_length_m"])
    th1 = joint_angles_rad[:, 0]
    ph2 = th1 + joint_angles_rad[:, 1]
    return np.column_stack([l1 * np.cos(th1) + l2 * np.cos(ph2), l1 * np.sin(th1) + l2 * np.sin(ph2)])


def elastic_vibration_m(time_s: np.ndarray, signal: np.ndarray, cutoff_hz: float = HIGHPASS_CUTOFF_HZ) -> np.ndarray:
    """Vibration part of a deflection signal: the signal minus its zero-phase low-pass.

    The low-pass is a 2nd-order Bessel filter run forwards and backwards: its step
    response does not ring (a Butterworth high-pass rings near its cut-off after the
    torque step at t_off and shows a spurious peak there). A step in the quasi-static
    deflection leaves a short non-oscillating blip of about 1/cutoff in the result.
    """
    import scipy.signal

    dt = float(np.mean(np.diff(time_s)))
    sos = scipy.signal.bessel(2, cutoff_hz, btype="lowpass", fs=1.0 / dt, output="sos", norm="phase")
    return signal - scipy.signal.sosfiltfilt(sos, signal, axis=0)


def ringing_after_cutoff_m(time_s: np.ndarray, deflection: np.ndarray, t_off_s: float,
                           window_s: float = 0.2, degree: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Free elastic ringing after the torque cut-off: deflection minus a smooth trend.

    Only samples with t >= t_off are used, so the load step at t_off cannot leak in;
    the trend (gravity sag following the slow pendulum swing) is a least-squares
    polynomial of ``degree`` over the window, which cannot follow the link modes
    (hundreds of Hz) but follows the 0.9 Hz swing to well below the ringing.

    Returns
    -------
    (times, ringing) over [t_off, t_off + window_s].
    """
    mask = (time_s >= t_off_s - 1e-12) & (time_s <= t_off_s + window_s + 1e-12)
    tw = time_s[mask]
    x = tw - t_off_s
    d = deflection[mask]
    d2 = d.reshape(len(tw), -1)
    trend = np.column_stack([np.polyval(np.polyfit(x, d2[:, j], degree), x) for j in range(d2.shape[1])])
    return tw, (d2 - trend).reshape(d.shape)


def ringing_settling_time_s(time_s: np.ndarray, vibration: np.ndarray, t_off_s: float, band: float,
                            reference_window_s: float = 0.02) -> tuple[float | None, float]:
    """Settling of the free elastic ringing after t_off, relative to its own peak.

    The reference amplitude is the peak ||v|| within ``reference_window_s`` after
    t_off; the settling time is the first t >= t_off after which the peak-hold
    envelope max_{tau >= t} ||v(tau)|| stays below ``band`` times it.

    Returns
    -------
    (settling time after t_off or None if never, reference amplitude)
    """
    v = np.linalg.norm(np.atleast_2d(vibration.T).T, axis=1) if vibration.ndim > 1 else np.abs(vibration)
    after = time_s >= t_off_s - 1e-12
    ref = float(np.max(v[after & (time_s <= t_off_s + reference_window_s)]))
    if not ref > 0:
        return None, ref
    env = np.maximum.accumulate(v[::-1])[::-1]  # peak hold from the future
    ok = after & (env <= band * ref)
    if not np.any(ok):
        return None, ref
    return float(time_s[np.argmax(ok)] - t_off_s), ref


def _vector_spectrum(t: np.ndarray, x: np.ndarray, t1: float, t2: float) -> mt.Spectrum:
    sp = mt.fft_amplitude_spectrum(t, x, t1, t2, remove_mean=True)
    return mt.Spectrum(sp.freq_hz, np.sqrt(np.sum(np.asarray(sp.amplitude) ** 2, axis=1)))


def _premise(ok: bool, text: str) -> dict[str, Any]:
    return {"holds": bool(ok), "note": text}


def arm_metrics(pair: ArmPair) -> dict[str, Any]:
    """Seed 001's metrics of a rigid/flexible pair, each with its premise.

    Returns
    -------
    dict
        JSON-serialisable; lengths in m, angles in rad and deg, times in s.
        Keys are documented in the README ("metrics.json").
    """
    p = pair.params
    t1, t2 = float(p["metric_window_start_s"]), float(p["metric_window_end_s"])
    t_off = float(p["torque_off_time_s"])
    band = float(p["settling_band"])
    rise_frac = float(p["rise_fraction"])
    omega = float(p["torque_omega_rad_s"])
    f_force = omega / (2 * math.pi)
    period = 2 * math.pi / omega if omega > 0 else None
    r, f = pair.rigid.signals, pair.flexible.signals
    t = f["time_s"]
    u = f["elastic_tip_displacement_m"]
    dx = mt.trajectory_deviation_m(f["tip_position_m"], r["tip_position_m"])
    forced = t <= t_off + 1e-12

    # Elastic deflection of the flexible arm itself: tip minus its own kinematic tip, and its vibration part.
    e_tip = f["tip_position_m"] - forward_kinematics_m(p, f["joint_angles_rad"])
    e_vib = elastic_vibration_m(t, e_tip)

    out: dict[str, Any] = {}
    out["tip_deviation_peak_m"] = float(np.max(dx))
    out["tip_deviation_peak_forced_m"] = float(np.max(dx[forced]))
    out["elastic_tip_deflection_peak_m"] = float(np.max(np.linalg.norm(e_tip, axis=1)))
    out["link_deflection_peak_m"] = [float(v) for v in np.max(np.abs(f["link_deflection_m"]), axis=0)]
    out["rms_u_m"] = mt.rms_in_window(t, u, t1, t2)
    # The zero-phase filter smears the t_off step about 2/cutoff backwards: keep it out of the window.
    t2_vib = min(t2, t_off - 2.0 / HIGHPASS_CUTOFF_HZ)
    out["rms_elastic_vibration_m"] = mt.rms_in_window(t, e_vib, t1, t2_vib)
    err = mt.peak_angular_error_rad(f["joint_angles_rad"], r["joint_angles_rad"])
    out["peak_angular_error_rad"] = [float(v) for v in err]
    out["peak_angular_error_deg"] = [float(math.degrees(v)) for v in err]

    steady_u = mt.window_steadiness(t, u, t1, t2, period_s=period)
    out["premise_rms_u"] = _premise(
        steady_u.steady,
        f"u over [{t1:g}, {t2:g}] s: peak drift {100 * steady_u.peak_drift:+.1f} %, RMS drift over whole forcing periods "
        f"{100 * steady_u.rms_drift:+.1f} % (steady if both within {100 * steady_u.threshold:.0f} %)",
    )

    # Settling after t_off: the seed's u = x_f - x_r, and the elastic vibration alone.
    s_u = mt.settling_time_s(t, u, t_off, t1, t2, band=band)
    s_e = mt.settling_time_s(t, e_tip, t_off, t1, t2, band=band)
    out["settling_time_u_s"] = s_u.settling_time_s if s_u.settled else None
    out["settling_time_elastic_s"] = s_e.settling_time_s if s_e.settled else None
    t_dec2 = min(t_off + FREE_DECAY_WINDOW_S, float(t[-1]))
    has_decay = t_dec2 - t_off >= 0.05
    if has_decay:
        t_rv, ring_v = ringing_after_cutoff_m(t, f["link_deflection_m"], t_off, t_dec2 - t_off)
        t_ring, ring_ref = ringing_settling_time_s(t_rv, ring_v, t_off, band)
    else:
        t_ring, ring_ref = None, float("nan")
    out["settling_time_ringing_s"] = t_ring
    out["ringing_peak_after_t_off_m"] = ring_ref
    vib_forced = mt.peak_in_window(t, e_vib, t1, t2_vib)
    out["elastic_vibration_peak_in_window_m"] = vib_forced
    out["premise_settling_ringing"] = _premise(
        t_ring is not None,
        f"reference: the ringing's own peak within 20 ms of t_off ({1e6 * ring_ref:.3f} um; link deflections minus a cubic trend over {FREE_DECAY_WINDOW_S:g} s); the seed's reference, the elastic "
        f"oscillation in [t1, t2], is only {1e6 * vib_forced:.3f} um (the links follow the 1.9 Hz forcing quasi-statically)",
    )
    out["premise_settling_u"] = _premise(
        s_u.settled,
        "u = x_f - x_r " + ("decays below 5 % of its [t1, t2] peak" if s_u.settled else
                            "never stays below 5 % of its [t1, t2] peak before the end: rigid and flexible pendulum motions drift apart"),
    )
    out["premise_settling_elastic"] = _premise(
        s_e.settled, "elastic tip deflection (tip minus the kinematic tip of the arm's own joint angles) "
        + ("settles" if s_e.settled else "keeps following the free pendulum swing (tau about 2 s) and never settles before the end"),
    )

    # Rise time: time for each joint's response to reach 95 % of its steady forced amplitude (rigid and flexible).
    lin = rigid_arm_linear_modes(p, pair.options)
    taus = lin["decay_time_constant_s"] + lin["overdamped_time_constant_s"]
    tau_slow = float(np.max(taus)) if taus else float("nan")
    rise: dict[str, list] = {}
    for name, res in (("rigid", r), ("flexible", f)):
        vals = []
        for j in range(2):
            y = res["joint_angles_rad"][:, j] - res["joint_angles_rad"][0, j]
            fa = mt.forced_amplitude(t, y, t1, t2)
            rr = mt.rise_time_s(t, y, fa.amplitude, rise_frac, 0.0, center=fa.center)
            vals.append(rr.rise_time_s if rr.reached else None)
        rise[name] = vals
    out["rise_time_s"] = rise
    out["premise_rise_time"] = _premise(
        tau_slow < (t1 / 3.0),
        f"the 'steady forced amplitude' needs the free pendulum transient decayed by t1 = {t1:g} s: slowest rigid "
        f"decay time constant {tau_slow:.2f} s (pendulum modes {', '.join(f'{v:.2f}' for v in lin['freq_hz'])} Hz, "
        f"zeta {', '.join(f'{v:.3f}' for v in lin['zeta'])})",
    )
    out["rigid_linear_modes"] = lin

    # Spectra over the window (Hann, df = 1/T).
    t_fft2 = t1 + float(p["fft_window_s"])
    # Vector signals: per-bin amplitude of the 2D vector, sqrt(A_x^2 + A_y^2) (the norm of u would rectify it).
    spec_u = _vector_spectrum(t, u, t1, t_fft2)
    spec_r = _vector_spectrum(t, r["tip_position_m"], t1, t_fft2)
    spec_e = mt.fft_amplitude_spectrum(t, f["link_deflection_m"][:, 1], t1, t_fft2, remove_mean=True)
    pk_u = mt.find_peaks_hz(spec_u.freq_hz, spec_u.amplitude, n=3)
    pk_r = mt.find_peaks_hz(spec_r.freq_hz, spec_r.amplitude, n=1)
    pk_e = mt.find_peaks_hz(spec_e.freq_hz, spec_e.amplitude, n=3, min_rel_height=1e-3)
    out["spectrum_peaks_u_hz"] = [float(v) for v in pk_u.freq_hz]
    out["spectrum_peaks_elastic_hz"] = [float(v) for v in pk_e.freq_hz]
    out["spectrum_peak_rigid_hz"] = float(pk_r.freq_hz[0]) if len(pk_r.freq_hz) else None
    # The rigid tip over the whole forced phase (longer window, finer df): separates pendulum and forcing.
    spec_rl = _vector_spectrum(t, r["tip_position_m"], 0.0, t_off)
    pk_rl = mt.find_peaks_hz(spec_rl.freq_hz, spec_rl.amplitude, n=2, min_rel_height=0.05)
    out["spectrum_peaks_rigid_forced_phase_hz"] = [float(v) for v in pk_rl.freq_hz]
    # The elastic ringing after the torque cut-off (free decay): where the link modes really are.
    if has_decay:
        spec_d = _vector_spectrum(t_rv, ring_v, float(t_rv[0]), float(t_rv[-1]))
        keep = spec_d.freq_hz >= HIGHPASS_CUTOFF_HZ  # below: what the cubic trend leaves of the pendulum swing
        spec_d = mt.Spectrum(spec_d.freq_hz[keep], spec_d.amplitude[keep])
        pk_d = mt.find_peaks_hz(spec_d.freq_hz, spec_d.amplitude, n=3, min_rel_height=0.01)
        out["spectrum_peaks_free_decay_hz"] = [float(v) for v in pk_d.freq_hz]
        out["_spectra_free_decay"] = spec_d
    else:
        out["spectrum_peaks_free_decay_hz"] = []
    out["forcing_frequency_hz"] = f_force
    pend = [float(v) for v in lin["freq_hz"]]
    resolvable = all(mt.frequencies_resolvable(fp, f_force, float(p["fft_window_s"])) for fp in pend) if pend else True
    out["premise_spectrum"] = _premise(
        bool(resolvable and steady_u.steady),
        f"a {p['fft_window_s']:g} s Hann window resolves frequencies {2 / float(p['fft_window_s']):.0f} Hz apart; "
        f"pendulum modes {', '.join(f'{v:.2f}' for v in pend)} Hz vs forcing {f_force:.2f} Hz: "
        + ("resolvable" if resolvable else "not resolvable") + ("; window steady" if steady_u.steady else "; window not steady"),
    )
    out["_spectra"] = {"u": spec_u, "elastic": spec_e, "rigid": spec_r}
    return out


def arm_eigen(
    params: ParameterSet,
    options: ArmOptions | None = None,
    n_modes: int = 1,
    interface: str = "clamped_free",
    mesh_size_m: float = DEFAULT_MESH_SIZE_M,
    n_values: int = 4,
) -> dict[str, Any]:
    """Eigenfrequencies of the flexible arm and the beam-theory values of each link.

    Returns
    -------
    dict
        ``arm_joints_free_hz``, ``arm_joints_locked_hz`` (flexible arm in its start
        configuration) and per link ``link{i}``: cantilever EB and Timoshenko,
        in-plane and out-of-plane, 3 modes each (Hz).
    """
    from flexmbs.models.arm_flexible import arm_eigenfrequencies_hz

    opts = options or ArmOptions()
    out: dict[str, Any] = {"configuration": opts.start, "n_modes": n_modes, "interface": interface}
    for joints in ("free", "locked"):
        f = arm_eigenfrequencies_hz(params, opts, n_modes=n_modes, interface=interface, joints=joints,
                                    n_values=n_values, mesh_size_m=mesh_size_m)
        out[f"arm_joints_{joints}_hz"] = [float(v) for v in f]
    for i in (1, 2):
        g = link_geometry(params, i, opts)
        kappa = bt.rectangle_shear_coefficient(g.poisson_ratio)
        link: dict[str, Any] = {}
        for direction, inertia in (("in_plane", g.second_moment_in_plane_m4), ("out_of_plane", g.second_moment_out_of_plane_m4)):
            link[f"cantilever_eb_{direction}_hz"] = [float(v) for v in bt.cantilever_frequencies_eb_hz(
                g.youngs_modulus_pa, g.density_kg_per_m3, g.area_m2, inertia, g.length_m, 3)]
            link[f"cantilever_timoshenko_{direction}_hz"] = [float(v) for v in bt.cantilever_frequencies_timoshenko_hz(
                g.youngs_modulus_pa, g.shear_modulus_pa, g.density_kg_per_m3, g.area_m2, inertia, kappa, g.length_m, 3)]
        out[f"link{i}"] = link
    return out
