"""FRF of the installed press cylinder: linear (M, K, D) against a simulated hammer test.

The reference press cylinder (roller_press_cylinder, N = 4 body segments plus a
journal body at each end) on its two bearings (colour_unit: 3e7 N/m per end in
x and z, tilt 1e5 N*m/rad, light damping; chain damping D = beta K). Acceptance
(acceptance): peak frequencies within 0.5 %, peak magnitudes within 5 %, at
the drive point and one transfer point.

Why the hammer test agrees: the response has decayed by the end of the 1 s
record (slowest excited mode, 101 Hz: 1/(zeta w) = 0.074 s), so no window is needed; the
time step 5e-5 s keeps the generalized-alpha period error (w h)^2/12 below
0.2 % up to the 441 Hz mode (at 1e-4 s it is 0.64 % there: the step, not the
FFT, limits the frequency agreement; see test_step_size_sets_the_frequency_error).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("exudyn")

from flexmbs.app import linear as L  # noqa: E402
from flexmbs.app.hammer import HammerExcitation, MeasurementPoint, simulate_hammer_test  # noqa: E402
from flexmbs.models.base import Model  # noqa: E402
from flexmbs.models.bearings import add_bearing  # noqa: E402
from flexmbs.models.linearize import (  # noqa: E402
    add_accelerometers,
    half_sine_force_n,
    hammer_load,
    linearized_matrices,
    solve_static,
)
from flexmbs.models.parameters import load_parameter_set  # noqa: E402
from flexmbs.models.solver import solver_settings  # noqa: E402

PRESS = load_parameter_set("roller_press_cylinder")
UNIT = load_parameter_set("colour_unit")
N_SEGMENTS = 4
DRIVE_Y_M, TRANSFER_Y_M = 0.30, -0.65  # off-centre, so symmetric and antisymmetric modes both show
DIRECTION = (1.0, 0.0, 0.0)
BAND_HZ = (40.0, 500.0)
FREQ_HZ = np.arange(BAND_HZ[0], BAND_HZ[1], 0.05)  # >= 80 points per half-power bandwidth of every peak


def build_installed_press(excitation: HammerExcitation | None = None, points=()) -> Model:
    """Press cylinder chain on its two bearings, with an optional hammer and accelerometers (assembled)."""
    import exudyn as exu

    from flexmbs.models.roller_chain import add_roller_chain

    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    chain = add_roller_chain(mbs, PRESS, n_segments=N_SEGMENTS, name="press", show_graphics=False)
    bearings = [
        add_bearing(
            mbs, chain, y,
            stiffness_x_n_per_m=UNIT["press_bearing_stiffness_x_n_per_m"],
            stiffness_z_n_per_m=UNIT["press_bearing_stiffness_z_n_per_m"],
            tilt_stiffness_n_m_per_rad=UNIT["press_bearing_tilt_stiffness_n_m_per_rad"],
            damping_x_n_s_per_m=UNIT["press_bearing_damping_x_n_s_per_m"],
            damping_z_n_s_per_m=UNIT["press_bearing_damping_z_n_s_per_m"],
            tilt_damping_n_m_s_per_rad=UNIT["press_bearing_tilt_damping_n_m_s_per_rad"],
        )
        for y in chain.bearing_y_m
    ]
    handles = {"roller": chain, "bearings": bearings}
    sensors = {}
    if excitation is not None:
        handles["hammer"] = hammer_load(mbs, chain.marker_at(mbs, excitation.y_m), excitation.direction_xyz,
                                        excitation.peak_force_n, excitation.duration_s, excitation.t0_s)
    acc = add_accelerometers(mbs, chain, [p.y_m for p in points], prefix="acc")
    sensors.update({p.name: acc[f"acc_{i}"] for i, p in enumerate(points)})
    mbs.Assemble()
    return Model("press_installed", PRESS, {"n_segments": N_SEGMENTS}, sc, mbs, sensors, handles)


def _axis(direction) -> str:
    return "xyz"[int(np.argmax(np.abs(direction)))]


def linear_frf(points, freq_hz=FREQ_HZ, method="modal") -> tuple[L.FRF, L.LinearSystem]:
    model = build_installed_press()
    solve_static(model)
    lin = L.LinearSystem(*linearized_matrices(model))
    chain = model.handles["roller"]
    b = chain.point_vector(model.mbs, DRIVE_Y_M, _axis(DIRECTION))
    c = np.array([chain.point_vector(model.mbs, p.y_m, _axis(p.direction_xyz)) for p in points])
    return L.frf(lin, b, c, freq_hz, kind="accelerance", method=method), lin


POINTS = [MeasurementPoint("drive", DRIVE_Y_M, DIRECTION), MeasurementPoint("transfer", TRANSFER_Y_M, DIRECTION)]
HAMMER = HammerExcitation(y_m=DRIVE_Y_M, peak_force_n=UNIT["hammer_peak_force_n"], duration_s=UNIT["hammer_duration_s"],
                          direction_xyz=DIRECTION, t0_s=1.0e-3)


def hammer_settings(step_s: float):
    # absolute Newton tolerance 1e-4 N: at the default 1e-6 the residual noise floor of the stiff joints
    # (EA/l ~ 1e10 N/m) makes the integrator cut its step (non-uniform record, 6-13x slower; EXUDYN_NOTES)
    return solver_settings(step_s=step_s, newton_absolute_tolerance=1.0e-4)


def hammer_law(t_s):
    return half_sine_force_n(t_s, HAMMER.peak_force_n, HAMMER.duration_s, HAMMER.t0_s)


@pytest.fixture(scope="module")
def hammer_frf():
    return simulate_hammer_test(build_installed_press, HAMMER, POINTS, end_time_s=1.0,
                                settings=hammer_settings(5.0e-5), freq_hz=FREQ_HZ,
                                keep_records=True)


def test_modal_frf_equals_direct_on_the_chain():
    f = np.linspace(*BAND_HZ, 1001)
    modal, lin = linear_frf(POINTS, f)
    direct, _ = linear_frf(POINTS, f, method="direct")
    scale = np.abs(direct.values).max()
    assert np.max(np.abs(modal.values - direct.values)) / scale < 1e-9
    assert lin.n_dof == 6 * 6  # 4 body segments + 2 journal bodies, 6 coordinates each


def test_installed_first_bending_frequency_near_seed():
    # seed 000: installed press cylinder 103 Hz (measured); k = 3e7 N/m per end is an assumed order of magnitude,
    # not tuned: the model's value is reported, and must lie within 5 % of the seed's
    _, lin = linear_frf(POINTS)
    modes = L.eigenmodes(lin, exclude_below_hz=50.0)  # axial (6 Hz) and torsion (36 Hz) restraint modes out
    f1 = modes.natural_freq_hz[0]
    assert f1 == pytest.approx(103.0, rel=0.05)
    assert np.isclose(modes.natural_freq_hz[1], f1, rtol=1e-6)  # x and z pair (same bearing stiffness)


def test_hammer_h1_matches_linear_frf(hammer_frf):
    lin_frf, _ = linear_frf(POINTS)
    assert max(hammer_frf.info["end_to_peak_ratio"]) < 1e-4  # decayed: no leakage, no window needed
    for out in range(len(POINTS)):
        p_lin = L.frf_peaks(lin_frf, n=4, output=out, min_rel_height=0.02)
        p_ham = L.frf_peaks(hammer_frf, n=4, output=out, min_rel_height=0.02)
        assert p_lin.freq_hz.size >= 3, p_lin
        assert p_ham.freq_hz.size == p_lin.freq_hz.size, (p_lin, p_ham)
        np.testing.assert_allclose(p_ham.freq_hz, p_lin.freq_hz, rtol=5e-3)
        np.testing.assert_allclose(p_ham.magnitude, p_lin.magnitude, rtol=0.05)
    # the whole curve below 300 Hz, where |H| > 10 % of its peak: within 5 % (on the flanks of a peak the
    # integrator's frequency shift, 0.03 % at 188 Hz, moves |H| by up to 2 %)
    sel = (np.abs(lin_frf.values) > 0.1 * np.abs(lin_frf.values).max(axis=1, keepdims=True)) & (FREQ_HZ < 300.0)
    rel = np.abs(hammer_frf.values - lin_frf.values)[sel] / np.abs(lin_frf.values)[sel]
    assert rel.max() < 0.05
    # the force record is the symbolic (C++) half-sine, sample by sample
    rec = hammer_frf.info["records"]
    assert np.allclose(rec["force_n"], hammer_law(rec["time_s"]), rtol=0, atol=1e-9 * HAMMER.peak_force_n)
    assert rec["force_n"].max() == pytest.approx(HAMMER.peak_force_n, rel=1e-2)


def test_accelerometers_are_triaxial_and_planes_decouple(hammer_frf):
    # an x impact on the straight roller excites no z motion (the bending planes decouple)
    acc = hammer_frf.info["records"]["triaxial_m_per_s2"]
    assert acc.shape[1:] == (len(POINTS), 3)
    assert np.abs(acc[:, :, 2]).max() < 1e-9 * np.abs(acc[:, :, 0]).max()


def test_short_record_with_exponential_window_matches_windowed_linear_frf():
    # 0.12 s record: the 101 Hz mode (tau = 1/(zeta w) = 0.074 s) has not decayed; an exponential window with
    # tau_w = 0.02 s makes it decay (e^-6 at the end) and the H1 estimate is H(i w + 1/tau_w) (app.linear docstring)
    tau_w = 0.02
    ham = simulate_hammer_test(build_installed_press, HAMMER, POINTS, end_time_s=0.12, settings=hammer_settings(5.0e-5),
                               freq_hz=FREQ_HZ, exponential_window_tau_s=tau_w)
    raw = simulate_hammer_test(build_installed_press, HAMMER, POINTS, end_time_s=0.12, settings=hammer_settings(5.0e-5),
                               freq_hz=FREQ_HZ)
    lin_frf, _ = linear_frf(POINTS)
    model = build_installed_press()
    solve_static(model)
    lin = L.LinearSystem(*linearized_matrices(model))
    chain = model.handles["roller"]
    b = chain.point_vector(model.mbs, DRIVE_Y_M, "x")
    c = np.array([chain.point_vector(model.mbs, p.y_m, "x") for p in POINTS])
    # the window is referred to the impact time t0: H1_w = H(s') with the same factor on force and response
    win_frf = L.frf(lin, b, c, FREQ_HZ, kind="accelerance", window_decay_s=tau_w)
    p_lin = L.frf_peaks(lin_frf, n=1)
    leak = np.abs(raw.values - lin_frf.values) / np.abs(lin_frf.values).max(axis=1, keepdims=True)
    assert leak.max() > 0.05  # truncation leaks: ripple of more than 5 % of the peak
    # below 300 Hz (above it the integrator's period error, 0.16 % at 441 Hz, dominates the curve difference)
    rel = np.abs(ham.values - win_frf.values) / np.abs(win_frf.values).max(axis=1, keepdims=True)
    assert rel[:, FREQ_HZ < 300.0].max() < 0.005
    # what the window costs: every pole moves left by 1/tau_w (here zeta_app = zeta + 1/(w tau_w) = 0.02 + 0.08 at
    # 101 Hz), the peaks drop and merge; the 1-DOF test in tests/unit/test_linear.py checks zeta/zeta_app
    assert L.frf_peaks(ham, n=1).magnitude[0] < 0.7 * p_lin.magnitude[0]


def test_step_size_sets_the_frequency_error():
    # halving the step cuts the peak-frequency error about four-fold (generalized-alpha, second order)
    lin_frf, _ = linear_frf(POINTS[:1])
    p_lin = L.frf_peaks(lin_frf, n=4, min_rel_height=0.02)
    errors = []
    for h in (1.0e-4, 5.0e-5):
        ham = simulate_hammer_test(build_installed_press, HAMMER, POINTS[:1], end_time_s=1.0,
                                   settings=hammer_settings(h), freq_hz=FREQ_HZ)
        p = L.frf_peaks(ham, n=4, min_rel_height=0.02)
        errors.append(np.abs(p.freq_hz / p_lin.freq_hz - 1).max())
    assert 3.0 < errors[0] / errors[1] < 5.0


# ----------------------------------------------------------------------------
# bearings, static preload, linearisation
# ----------------------------------------------------------------------------


def _skew(r):
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def test_bearing_adds_its_6x6_stiffness_at_the_bearing_point():
    import exudyn as exu

    from flexmbs.models.bearings import bearing_stiffness_matrices
    from flexmbs.models.roller_chain import add_roller_chain

    kx, kz, kt, s = 3.0e7, 5.0e7, 1.0e5, 1.5
    mats = []
    for with_bearings in (False, True):
        sc = exu.SystemContainer()
        mbs = sc.AddSystem()
        chain = add_roller_chain(mbs, PRESS, n_segments=N_SEGMENTS, show_graphics=False)
        if with_bearings:
            for y in chain.bearing_y_m:
                add_bearing(mbs, chain, y, kx, kz, kt, 1.0e3, 2.0e3, 5.0, stiffening_factor=s)
        mbs.Assemble()
        mats.append(linearized_matrices(mbs))
    k_b, d_b = bearing_stiffness_matrices(kx, kz, kt, 1.0e3, 2.0e3, 5.0, stiffening_factor=s)
    assert np.allclose(np.diag(k_b), [s * kx, 1.0e5, s * kz, s * kt, 1.0e4, s * kt])
    expected_k = mats[0][1].copy()
    expected_d = mats[0][2].copy()
    for y in chain.bearing_y_m:
        i, local = chain.local_position(y)
        start = int(mbs.GetNodeODE2Index(chain.nodes[i]))
        jac = np.block([[np.eye(3), -_skew(np.asarray(local))], [np.zeros((3, 3)), np.eye(3)]])
        sl = slice(start, start + 6)
        expected_k[sl, sl] += jac.T @ k_b @ jac
        expected_d[sl, sl] += jac.T @ d_b @ jac
    assert np.allclose(mats[1][1], expected_k, rtol=0, atol=1e-9 * np.abs(expected_k).max())
    assert np.allclose(mats[1][2], expected_d, rtol=0, atol=1e-9 * np.abs(expected_d).max())
    assert np.array_equal(mats[1][0], mats[0][0])  # bearings add no mass


def test_static_preload_equals_static_receptance():
    import exudyn.itemInterface as eii

    force_n = 2.0e3
    model = build_installed_press()
    lin = L.LinearSystem(*linearized_matrices(model))
    chain = model.handles["roller"]
    b = chain.point_vector(model.mbs, DRIVE_Y_M, "x")
    h0 = L.frf(lin, b, b, [0.0], kind="receptance", method="direct").values[0, 0].real
    # same model with a constant force at the drive point
    import exudyn as exu

    from flexmbs.models.roller_chain import add_roller_chain

    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    chain2 = add_roller_chain(mbs, PRESS, n_segments=N_SEGMENTS, show_graphics=False)
    for y in chain2.bearing_y_m:
        add_bearing(mbs, chain2, y, UNIT["press_bearing_stiffness_x_n_per_m"], UNIT["press_bearing_stiffness_z_n_per_m"],
                    UNIT["press_bearing_tilt_stiffness_n_m_per_rad"], 0.0, 0.0, 0.0)
    mbs.AddLoad(eii.LoadForceVector(markerNumber=chain2.marker_at(mbs, DRIVE_Y_M), loadVector=[force_n, 0.0, 0.0]))
    mbs.Assemble()
    out = solve_static(mbs)
    q = np.asarray(mbs.systemData.GetODE2Coordinates())
    u = chain2.point_vector(mbs, DRIVE_Y_M, "x") @ q
    assert u == pytest.approx(h0 * force_n, rel=1e-6)
    assert out["max_displacement"] > 0
    # the initial state is the preloaded one now: a dynamic start from it stays at rest
    assert np.allclose(np.asarray(mbs.systemData.GetODE2Coordinates(configuration=exu.ConfigurationType.Initial)), q)


def test_static_solve_of_an_unsupported_roller_fails_in_one_line():
    import exudyn as exu

    from flexmbs.models.roller_chain import add_roller_chain
    from flexmbs.models.solver import SolveError

    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    add_roller_chain(mbs, PRESS, n_segments=N_SEGMENTS, show_graphics=False)
    mbs.Assemble()
    with pytest.raises(SolveError, match="static solve failed") as err:
        solve_static(mbs)
    assert "\n" not in str(err.value)


def test_bearing_input_errors():
    from flexmbs.models.base import ModelError
    from flexmbs.models.bearings import bearing_stiffness_matrices

    with pytest.raises(ModelError, match="stiffness_x_n_per_m"):
        bearing_stiffness_matrices(-1.0, 1.0, 1.0, 0.0, 0.0, 0.0)
    with pytest.raises(ModelError, match="stiffening_factor"):
        bearing_stiffness_matrices(1.0, 1.0, 1.0, 0.0, 0.0, 0.0, stiffening_factor=0.0)
    with pytest.raises(ModelError, match="singular"):
        bearing_stiffness_matrices(1.0, 1.0, 1.0, 0.0, 0.0, 0.0, axial_stiffness_n_per_m=0.0)
