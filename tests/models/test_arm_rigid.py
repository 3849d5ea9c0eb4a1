"""Rigid two-link arm (2D and 3D) and the geometrically exact beam reference.

Checks against first principles: energy balance, an independent Lagrange
integration with scipy, 2D = 3D, cantilever closed forms and the torque sign.
All runs use generalized-alpha (spectral radius 0.9, modified Newton, relative
tolerance 1e-6) at the project's arm step h = 2e-4 s unless stated.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid, solve_ivp

from flexmbs.models.arm_beam import (
    build_arm_beam2d,
    build_link_cantilever_beam2d,
    clamped_free_frequency_eb_hz,
    shear_coefficient_rectangle,
)
from flexmbs.models.arm_common import ArmOptions, gravity_vector, initial_angles_rad, link_geometry, torque_n_m
from flexmbs.models.arm_rigid import build_arm_rigid, joint_torque_user_function
from flexmbs.models.base import ModelError
from flexmbs.models.parameters import load_parameter_set
from flexmbs.models.solver import solve_dynamic, solver_settings

STEP_S = 2.0e-4


@pytest.fixture(scope="module")
def params():
    return load_parameter_set("arm_ti6al4v")


def _solve(model, end_time_s: float, step_s: float = STEP_S) -> dict[str, np.ndarray]:
    # The beam arm's residual has a round-off floor of about 1e-7 N (axial stiffness
    # EA = 1.6e7 N): the default absolute Newton tolerance 1e-8 stalls a run that starts
    # force-free (gravity off). 1e-6 N is far below the joint forces (about 1 N).
    settings = solver_settings(step_s=step_s, newton_absolute_tolerance=1e-6 if model.kind == "arm_beam2d" else 1e-8)
    solve_dynamic(model, settings, end_time_s)
    return model.read_outputs(model)


def _torque_law(params, t_s: np.ndarray) -> np.ndarray:
    """tau_i(t) written out here (independent of arm_common.torque_n_m): (n, 2)."""
    t_s = np.atleast_1d(t_s)
    on = (t_s >= 0.0) & (t_s <= params["torque_off_time_s"] + 1e-9)  # the documented 1e-9 s slack at t_off
    s = np.sin(params["torque_omega_rad_s"] * t_s) * on
    return np.column_stack([params["torque1_amplitude_n_m"] * s, params["torque2_amplitude_n_m"] * s])


# ---------------------------------------------------------------------------
# contract


@pytest.mark.parametrize("dim", [2, 3])
def test_rigid_outputs_contract(params, dim):
    model = build_arm_rigid(params, dim=dim)
    assert model.kind == f"arm_rigid_{dim}d"
    out = _solve(model, 0.01)
    n = out["time_s"].size
    assert n == 51
    for key in ("joint_angles_rad", "joint_rates_rad_s", "tip_position_m", "link_deflection_m"):
        assert out[key].shape == (n, 2), key
    # hanging start: theta = (-pi/2, 0), tip at (0, -(L1 + L2))
    np.testing.assert_allclose(out["joint_angles_rad"][0], [-0.5 * math.pi, 0.0], atol=1e-15)
    np.testing.assert_allclose(out["tip_position_m"][0], [0.0, -0.45], atol=1e-15)
    assert not out["link_deflection_m"].any()
    # masses rho*A*L, planar centroidal inertia m (L^2 + h^2)/12
    for i in (1, 2):
        g = link_geometry(params, i)
        assert model.info["link_mass_kg"][i - 1] == pytest.approx(g.mass_kg, rel=1e-14)
        assert model.info["link_inertia_com_kg_m2"][i - 1] == pytest.approx(
            g.mass_kg * (g.length_m**2 + g.thickness_in_plane_m**2) / 12.0, rel=1e-14
        )


def test_invalid_structure_fails_loudly(params):
    with pytest.raises(ModelError, match="dim"):
        build_arm_rigid(params, dim=1)
    with pytest.raises(ModelError, match="structural_damping"):
        build_arm_beam2d(params, structural_damping="rayleigh")
    with pytest.raises(ModelError, match="elements"):
        build_arm_beam2d(params, n_elements_per_link=0)
    with pytest.raises(ModelError, match="user_functions"):
        build_arm_rigid(params, user_functions="numba")


@pytest.mark.parametrize("item_type", ["ObjectConnectorCoordinateSpringDamper", "ObjectConnectorTorsionalSpringDamper"])
def test_symbolic_joint_law_is_torque_n_m(params, item_type):
    """The C++ (symbolic) joint law reproduces c * rate - torque_n_m exactly,
    including t = t_off (torque still on) and just after it."""
    import exudyn as exu

    mbs = exu.SystemContainer().AddSystem()
    t_off = params["torque_off_time_s"]
    times = [-0.1, 0.0, 0.05, 1.234, t_off - 1e-9, t_off, t_off + 1e-9, 4.0]
    for joint in (1, 2):
        law = joint_torque_user_function(params, joint, "symbolic", mbs, item_type)
        python_law = joint_torque_user_function(params, joint, "python")
        for t in times:
            expected = 0.02 * 0.7 - torque_n_m(params, joint, t)
            assert law.Evaluate(mbs, t, 0, 0.1, 0.7, 0.0, 0.02, 0.0) == pytest.approx(expected, abs=1e-15)
            assert python_law(mbs, t, 0, 0.1, 0.7, 0.0, 0.02, 0.0) == expected


@pytest.mark.parametrize("kind", ["rigid2d", "rigid3d", "beam"])
def test_python_and_symbolic_user_functions_agree(params, kind):
    builders = {
        "rigid2d": lambda uf: build_arm_rigid(params, dim=2, user_functions=uf),
        "rigid3d": lambda uf: build_arm_rigid(params, dim=3, user_functions=uf),
        "beam": lambda uf: build_arm_beam2d(params, user_functions=uf),
    }
    outs = [_solve(builders[kind](uf), 0.2) for uf in ("python", "symbolic")]
    for key in ("joint_angles_rad", "tip_position_m", "link_deflection_m"):
        np.testing.assert_allclose(outs[0][key], outs[1][key], rtol=0, atol=1e-13)


# ---------------------------------------------------------------------------
# (e) torque sign


@pytest.mark.parametrize("dim", [2, 3])
def test_positive_torque_turns_counter_clockwise(params, dim):
    """tau1 > 0 from rest, no gravity: theta1 rises; link 2 lags (theta2 falls).
    tau2 > 0 alone: theta2 rises and its reaction turns link 1 clockwise."""
    no_g = ArmOptions(gravity="none")
    out1 = _solve(build_arm_rigid(params.with_values(torque2_amplitude_n_m=0.0), no_g, dim=dim), 0.05)
    d1 = out1["joint_angles_rad"][-1] - out1["joint_angles_rad"][0]
    assert d1[0] > 1e-3 and d1[1] < 0.0
    assert np.all(np.diff(out1["joint_angles_rad"][:, 0]) >= 0.0)
    out2 = _solve(build_arm_rigid(params.with_values(torque1_amplitude_n_m=0.0), no_g, dim=dim), 0.05)
    d2 = out2["joint_angles_rad"][-1] - out2["joint_angles_rad"][0]
    assert d2[1] > 1e-3 and d2[0] < 0.0


def test_beam_positive_torque_turns_counter_clockwise_and_link_lags(params):
    no_g = ArmOptions(gravity="none")
    out = _solve(build_arm_beam2d(params.with_values(torque2_amplitude_n_m=0.0), no_g), 0.02)
    assert out["joint_angles_rad"][-1, 0] - out["joint_angles_rad"][0, 0] > 1e-4
    # link 1 is dragged counter-clockwise by its root: its tip lags, towards the joint frame's -y
    assert out["link_deflection_m"][-1, 0] < 0.0


# ---------------------------------------------------------------------------
# (a) energy balance without joint damping


def _energy_residual(model, out, params, options) -> tuple[np.ndarray, np.ndarray]:
    """(E_kin + E_pot - E(0)) - integral(tau . theta_dot), from the body sensors."""
    g = np.asarray(gravity_vector(params, options))
    energy = np.zeros_like(out["time_s"])
    for i in (1, 2):
        m = model.info["link_mass_kg"][i - 1]
        j = model.info["link_inertia_com_kg_m2"][i - 1]
        v = model.sensor_data(f"link{i}_com_velocity")[:, 1:]
        w = model.sensor_data(f"link{i}_angular_velocity")[:, 1:]
        r = model.sensor_data(f"link{i}_com_position")[:, 1:]
        energy += 0.5 * m * np.sum(v**2, axis=1) + 0.5 * j * w[:, 2] ** 2 - m * (r @ g)
    power = np.sum(_torque_law(params, out["time_s"]) * out["joint_rates_rad_s"], axis=1)
    work = cumulative_trapezoid(power, out["time_s"], initial=0.0)
    return energy - energy[0] - work, work


@pytest.mark.parametrize("dim", [2, 3])
def test_energy_balance_without_damping(params, dim):
    """E_kin + E_pot - E(0) = work of the joint torques, 5 s including the cut-off.

    Tolerance from the step: the residual must converge with h. Measured at
    h = 2e-4 / 1e-4 s: 1.33e-5 / 4.6e-6 J (2.4e-5 / 8e-6 of the 0.55 J of torque
    work). The ratio 2.9 lies between first and second order: generalized-alpha on
    an index-3 constrained system carries an O(h) velocity error (order reduction)
    beside its O(h^2) error; the trapezoidal work quadrature is O(h^2). So we
    require |res| <= 1e-4 * max|W| at h = 2e-4 (4x margin) and a residual that at
    least shrinks like h (factor < 0.6 on halving; measured 0.34).
    """
    p = params.with_values(joint_damping_n_m_s_per_rad=0.0)
    opts = ArmOptions()
    residual_max = []
    for step in (STEP_S, 0.5 * STEP_S):
        model = build_arm_rigid(p, opts, dim=dim)
        out = _solve(model, 5.0, step)
        residual, work = _energy_residual(model, out, p, opts)
        residual_max.append(np.abs(residual).max())
        if step == STEP_S:
            work_scale = np.abs(work).max()
            assert work_scale > 0.1  # the torques do real work: the check is not vacuous
            assert residual_max[0] <= 1e-4 * work_scale
    assert residual_max[1] < 0.6 * residual_max[0]


# ---------------------------------------------------------------------------
# (b) independent Lagrange equations, scipy solve_ivp


def _lagrange_reference(params, options: ArmOptions, t_eval: np.ndarray) -> np.ndarray:
    """Joint angles (theta1, theta2) of the two-link pendulum of uniform bars.

    Absolute link angles phi1 = theta1, phi2 = theta1 + theta2; centroidal
    inertias m (L^2 + h^2)/12; gravity -g y; joint torques and joint damping
    do virtual work (tau_i - c dtheta_i) dtheta_i. Integrated with DOP853,
    rtol 1e-10, in two pieces split at the torque cut-off.
    """
    g1, g2 = link_geometry(params, 1, options), link_geometry(params, 2, options)
    m1, m2, l1, l2 = g1.mass_kg, g2.mass_kg, g1.length_m, g2.length_m
    j1 = m1 * (l1**2 + g1.thickness_in_plane_m**2) / 12.0
    j2 = m2 * (l2**2 + g2.thickness_in_plane_m**2) / 12.0
    grav = -gravity_vector(params, options)[1]
    c = params["joint_damping_n_m_s_per_rad"]
    a = m2 * l1 * 0.5 * l2
    m11 = j1 + m1 * l1**2 / 4.0 + m2 * l1**2
    m22 = j2 + m2 * l2**2 / 4.0

    def rhs(t, y):
        p1, p2, w1, w2 = y
        tau1, tau2 = _torque_law(params, t)[0]
        d = p1 - p2
        mass = np.array([[m11, a * math.cos(d)], [a * math.cos(d), m22]])
        q1 = tau1 - tau2 - c * w1 + c * (w2 - w1) - a * math.sin(d) * w2**2 - (0.5 * m1 + m2) * l1 * grav * math.cos(p1)
        q2 = tau2 - c * (w2 - w1) + a * math.sin(d) * w1**2 - 0.5 * m2 * l2 * grav * math.cos(p2)
        acc = np.linalg.solve(mass, [q1, q2])
        return [w1, w2, acc[0], acc[1]]

    th1, th2 = initial_angles_rad(options)
    t_off = params["torque_off_time_s"]
    kw = dict(method="DOP853", rtol=1e-10, atol=1e-12)
    first = t_eval <= t_off
    s1 = solve_ivp(rhs, (0.0, t_off), [th1, th1 + th2, 0.0, 0.0], t_eval=t_eval[first], dense_output=True, **kw)
    s2 = solve_ivp(rhs, (t_off, t_eval[-1]), s1.sol(t_off), t_eval=t_eval[~first], **kw)
    assert s1.success and s2.success
    y = np.hstack([s1.y, s2.y])
    return np.column_stack([y[0], y[1] - y[0]])


@pytest.mark.parametrize(
    "options",
    [ArmOptions(), ArmOptions(start="horizontal", in_plane_side="long")],
    ids=["hanging", "horizontal_long_side"],
)
def test_rigid_matches_lagrange_equations(params, options):
    """Joint angles against scipy over 5 s (damped, forced: not chaotic).

    Before the cut-off (smooth forcing) the integrator is second order:
    (omega h)^2 |theta| = (12 * 2e-4)^2 * 0.5 = 3e-6 rad, plus the Newton
    tolerance; measured 1.1e-6 (hanging) / 2.1e-6 rad (horizontal) -> atol 1e-5.
    The cut-off of tau(t_off) != 0 at t_off = 3 s is a jump that generalized-alpha
    smears into an O(h) impulse error (its alpha-blend of accelerations; also with
    a restart at t_off): measured max 1.7e-4 / 3.5e-4 rad (theta1 / theta2) at
    h = 2e-4 after t_off, halving with h. We require atol 1e-3 rad after t_off and
    first-order convergence of that error (ratio 0.4..0.6 on halving).
    """
    t_off = params["torque_off_time_s"]
    end = 5.0
    err_after = []
    for step in (STEP_S, 0.5 * STEP_S):
        out = _solve(build_arm_rigid(params, options, dim=2), end, step)
        ref = _lagrange_reference(params, options, out["time_s"])
        err = np.abs(out["joint_angles_rad"] - ref)
        before = out["time_s"] <= t_off
        assert err[before].max() <= 1e-5
        err_after.append(err[~before].max())
    assert err_after[0] <= 1e-3
    assert 0.4 <= err_after[1] / err_after[0] <= 0.6


# ---------------------------------------------------------------------------
# (c) 2D and 3D rigid arms agree


def test_rigid_2d_and_3d_agree(params):
    """Same equations, different items (planar body vs Tait-Bryan 3D body with
    the full box inertia, RevoluteJoint2D vs RevoluteZ): only Newton round-off
    (relative tolerance 1e-6 on small corrections) separates them; measured 1e-12 rad.
    atol 1e-7 rad / 1e-8 m."""
    outs = [_solve(build_arm_rigid(params, dim=d), 5.0) for d in (2, 3)]
    np.testing.assert_array_equal(outs[0]["time_s"], outs[1]["time_s"])
    np.testing.assert_allclose(outs[0]["joint_angles_rad"], outs[1]["joint_angles_rad"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(outs[0]["joint_rates_rad_s"], outs[1]["joint_rates_rad_s"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(outs[0]["tip_position_m"], outs[1]["tip_position_m"], rtol=0, atol=1e-8)


# ---------------------------------------------------------------------------
# (d) the beam reference


def _static_tip_deflection_m(params, link: int, n_elements: int, force_n: float) -> float:
    import exudyn as exu

    model = build_link_cantilever_beam2d(params, link, ArmOptions(gravity="none"), n_elements=n_elements, tip_force_n=force_n)
    ss = exu.SimulationSettings()
    ss.solution.file.write = False
    ss.staticSolver.verboseMode = 0
    ss.staticSolver.numberOfLoadSteps = 1
    ss.staticSolver.newton.relativeTolerance = 1e-6  # 1e-8 is below the round-off floor (EA = 1.6e7 N)
    assert model.mbs.SolveStatic(ss)
    return float(model.mbs.GetNodeOutput(model.handles["nodes"][-1], exu.OutputVariableType.Displacement)[1])


@pytest.mark.parametrize("link", [1, 2])
def test_beam_static_tip_deflection(params, link):
    """Clamped link, 1 N tip force (38 um: linear range): Timoshenko closed form
    P L^3/(3 EI) + P L/(kappa G A). Linear reduced-integration elements miss
    1/(4 n^2) of the bending part (-0.39 % at n = 8): within 1 %, and the error
    falls like n^-2."""
    g = link_geometry(params, link)
    ei = g.youngs_modulus_pa * g.second_moment_in_plane_m4
    kga = shear_coefficient_rectangle(g.poisson_ratio) * g.shear_modulus_pa * g.area_m2
    force = 1.0
    exact = force * g.length_m**3 / (3.0 * ei) + force * g.length_m / kga
    err = {n: _static_tip_deflection_m(params, link, n, force) / exact - 1.0 for n in (4, 8)}
    assert abs(err[8]) < 0.01
    assert err[4] / err[8] == pytest.approx(4.0, rel=0.05)


@pytest.mark.parametrize("link", [1, 2])
def test_beam_first_clamped_free_frequency(params, link):
    """First clamped-free bending frequency at n = 8 within 1 % of Euler-Bernoulli
    (129 Hz link 1, 201 Hz link 2; the converged Timoshenko value sits 0.13 % below
    EB at L/h = 25; measured +0.06 % at n = 8). Clamp by CoordinateConstraints:
    Exudyn's null-space projection and erasing the clamped coordinates agree."""
    model = build_link_cantilever_beam2d(params, link, ArmOptions(gravity="none"), n_elements=8)
    f_proj, _ = model.mbs.ComputeODE2Eigenvalues(convert2Frequencies=True)
    f_erased, _ = model.mbs.ComputeODE2Eigenvalues(
        convert2Frequencies=True, constrainedCoordinates=model.handles["clamped_coordinates"], ignoreAlgebraicEquations=True
    )
    f_eb = clamped_free_frequency_eb_hz(link_geometry(params, link))
    assert f_proj[0] == pytest.approx(f_eb, rel=0.01)
    assert f_erased[0] == pytest.approx(f_proj[0], rel=1e-9)


@pytest.mark.parametrize("link", [1, 2])
def test_beam_modal_equivalent_damping(params, link):
    """Stiffness-proportional damping gives each link's first clamped-free mode
    zeta_1 = modal_damping_ratios[0] (0.020; 1 % tolerance: the EB frequency used
    for beta differs from the element's by < 0.1 %). Complex eigenvalues from
    ComputeLinearizedSystem (ComputeODE2Eigenvalues with computeComplexEigenvalues
    and constrainedCoordinates fails in Exudyn 1.13.6: it builds the state matrix
    with the unreduced size)."""
    import scipy.linalg

    model = build_link_cantilever_beam2d(params, link, ArmOptions(gravity="none"), n_elements=8, structural_damping="modal_equivalent")
    mass, stiff, damp = model.mbs.ComputeLinearizedSystem()
    keep = np.setdiff1d(np.arange(mass.shape[0]), model.handles["clamped_coordinates"])
    mass, stiff, damp = (x[np.ix_(keep, keep)] for x in (mass, stiff, damp))
    n = keep.size
    state = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(mass, stiff), -np.linalg.solve(mass, damp)]])
    lam = scipy.linalg.eigvals(state)
    lam = lam[lam.imag > 0]
    lam1 = lam[np.argmin(np.abs(lam))]
    zeta1 = -lam1.real / abs(lam1)
    assert zeta1 == pytest.approx(float(params["modal_damping_ratios"][0]), rel=0.01)


def test_beam_outputs_contract(params):
    model = build_arm_beam2d(params)
    assert model.kind == "arm_beam2d"
    out = _solve(model, 0.01)
    n = out["time_s"].size
    for key in ("joint_angles_rad", "joint_rates_rad_s", "tip_position_m", "link_deflection_m"):
        assert out[key].shape == (n, 2), key
    np.testing.assert_allclose(out["joint_angles_rad"][0], [-0.5 * math.pi, 0.0], atol=1e-15)
    np.testing.assert_allclose(out["tip_position_m"][0], [0.0, -0.45], atol=1e-15)
    np.testing.assert_allclose(out["link_deflection_m"][0], [0.0, 0.0], atol=1e-15)


def test_beam_arm_tends_to_rigid_as_stiffness_grows(params):
    """Beam arm minus rigid arm over 1 s: deflections and joint-angle differences
    scale like 1/E (quasi-static bending under inertial load). Measured at E and
    10 E: max |dtheta1| 2.25e-4 -> 2.29e-5 rad, max link-1 deflection 4.9e-5 -> 4.9e-6 m."""
    end = 1.0
    rigid = _solve(build_arm_rigid(params, dim=2), end)
    diffs, defl = [], []
    for factor in (1.0, 10.0):
        p = params.with_values(youngs_modulus_pa=factor * params["youngs_modulus_pa"])
        out = _solve(build_arm_beam2d(p), end)
        diffs.append(np.abs(out["joint_angles_rad"] - rigid["joint_angles_rad"]).max())
        defl.append(np.abs(out["link_deflection_m"][:, 0]).max())
    assert diffs[0] < 1e-3  # the beam arm is nearly rigid at the seed's loads
    assert diffs[1] / diffs[0] == pytest.approx(0.1, rel=0.2)
    assert defl[1] / defl[0] == pytest.approx(0.1, rel=0.05)
