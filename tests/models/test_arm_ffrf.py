"""Flexible (FFRF reduced-order) two-link arm and its FE links.

Checks against first principles: clamped-free link frequencies against
Euler-Bernoulli / Timoshenko beam theory, the static tip-moment deflection of a
Craig-Bampton link against M L^2 / (2 E I), the approach to the rigid arm as E
grows, gravity sag of the welded arm against the cantilever formula, per-mode
damping, the equivalence of the two joint formulations, and the disk cache.

Tolerance sources: the order-2 tetrahedral mesh at maxh 10 mm is within 0.4 %
(link 1) / 0.7 % (link 2) of a 3.3 mm mesh in its first frequency, and the 3D
solid sits 0.3-1.5 % above Timoshenko (root Poisson restraint, 3D section);
hence 2 % against beam theory. All dynamic runs use generalized-alpha
(spectral radius 0.9, modified Newton) at the arm step h = 2e-4 s.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from flexmbs.models import beam_theory as bt
from flexmbs.models.arm_common import ArmOptions, link_geometry
from flexmbs.models.arm_flexible import arm_eigenfrequencies_hz, build_arm_flexible, link_modes, modal_damping_matrix
from flexmbs.models.base import ModelError
from flexmbs.models.fe import BarSpec, bar_spec_from_geometry, build_link_fe
from flexmbs.models.parameters import load_parameter_set
from flexmbs.models.solver import solve_dynamic, solver_settings

STEP_S = 2.0e-4


@pytest.fixture(scope="module", autouse=True)
def _cache_dir(tmp_path_factory):
    """One private FE cache for this module (hermetic, still reused across its tests)."""
    old = os.environ.get("FLEXMBS_CACHE_DIR")
    os.environ["FLEXMBS_CACHE_DIR"] = str(tmp_path_factory.mktemp("fe_cache"))
    yield
    if old is None:
        os.environ.pop("FLEXMBS_CACHE_DIR", None)
    else:
        os.environ["FLEXMBS_CACHE_DIR"] = old


@pytest.fixture(scope="module")
def params():
    return load_parameter_set("arm_ti6al4v")


def _solve(model, end_time_s: float, step_s: float = STEP_S) -> dict[str, np.ndarray]:
    solve_dynamic(model, solver_settings(step_s=step_s, max_modified_newton_iterations=2), end_time_s)
    return model.read_outputs(model)


def _beam(geom, second_moment_m4):
    kappa = bt.rectangle_shear_coefficient(geom.poisson_ratio)
    eb = bt.cantilever_frequencies_eb_hz(
        youngs_modulus_pa=geom.youngs_modulus_pa,
        density_kg_per_m3=geom.density_kg_per_m3,
        area_m2=geom.area_m2,
        second_moment_m4=second_moment_m4,
        length_m=geom.length_m,
        n_modes=3,
    )
    timo = bt.cantilever_frequencies_timoshenko_hz(
        youngs_modulus_pa=geom.youngs_modulus_pa,
        shear_modulus_pa=geom.shear_modulus_pa,
        density_kg_per_m3=geom.density_kg_per_m3,
        area_m2=geom.area_m2,
        second_moment_m4=second_moment_m4,
        shear_coefficient=kappa,
        length_m=geom.length_m,
        n_modes=3,
    )
    return eb, timo


# ----------------------------------------------------------------------------- FE links


@pytest.mark.parametrize("link", [1, 2])
def test_clamped_free_link_frequencies_match_beam_theory(params, link):
    geom = link_geometry(params, link)
    lfe = build_link_fe(bar_spec_from_geometry(geom), "clamped_free", n_modes=6, keep="bending")
    kinds = np.array(lfe.mode_kinds)
    f_y = lfe.column_frequencies_hz[kinds == "bending_y"]  # in plane (across the 10 mm side)
    f_z = lfe.column_frequencies_hz[kinds == "bending_z"]  # out of plane
    assert f_y.size >= 3 and f_z.size >= 1
    eb_y, timo_y = _beam(geom, geom.second_moment_in_plane_m4)
    eb_z, _ = _beam(geom, geom.second_moment_out_of_plane_m4)
    # EB sanity (REFERENCE.md: link 1 in plane about 129 Hz)
    beta = 1.8751
    f1 = beta**2 / (2 * math.pi * geom.length_m**2) * math.sqrt(
        geom.youngs_modulus_pa * geom.second_moment_in_plane_m4 / (geom.density_kg_per_m3 * geom.area_m2)
    )
    assert eb_y[0] == pytest.approx(f1, rel=1e-4)
    assert f_y[0] == pytest.approx(eb_y[0], rel=0.02)
    assert f_z[0] == pytest.approx(eb_z[0], rel=0.02)
    assert f_y[1] == pytest.approx(timo_y[1], rel=0.02)
    assert f_y[2] == pytest.approx(timo_y[2], rel=0.02)
    # the 3D solid is never softer than the beam it converges to (Rayleigh quotient, stiff root)
    assert np.all(f_y[:3] > 0.995 * timo_y)


def test_in_plane_selection_keeps_only_in_plane_bending(params):
    spec = bar_spec_from_geometry(link_geometry(params, 1))
    every = build_link_fe(spec, "clamped_free", n_modes=10, keep="all")
    assert {"bending_y", "bending_z", "axial", "other"} <= set(every.mode_kinds)  # torsion is "other"
    f_all_y = every.column_frequencies_hz[np.array(every.mode_kinds) == "bending_y"]
    for n in (1, 2, 4):
        lfe = build_link_fe(spec, "clamped_free", n_modes=n)
        assert lfe.mode_kinds == ("bending_y",) * n
        np.testing.assert_allclose(lfe.frequencies_hz, f_all_y[:n], rtol=1e-6)
        assert np.all(lfe.face_displacement_matrix("proximal") == 0.0)  # clamped proximal face
    cb = build_link_fe(spec, "craig_bampton", n_modes=2)
    assert cb.mode_kinds == ("static_ty", "static_rz", "bending_y", "bending_y")
    # the rigid (RBE2) distal face: static modes are a unit translation / rotation, eigenmodes vanish there
    np.testing.assert_allclose(cb.face_displacement_matrix("distal")[1], [1.0, 0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(np.abs(cb.face_rotation_matrix("distal")[2]), [0.0, 1.0, 0.0, 0.0], atol=1e-12)
    with pytest.raises(ModelError, match="interface"):
        build_link_fe(spec, "rbe3", n_modes=1)


@pytest.mark.parametrize("link", [1])
def test_craig_bampton_static_tip_moment_matches_closed_form(params, link):
    """Tip moment M on a clamped link: CB within 1 % of M L^2/(2EI), 1 clamped-free mode only ~88 %."""
    geom = link_geometry(params, link)
    moment = 1.0
    closed = bt.cantilever_tip_deflection_m(
        geom.length_m, geom.youngs_modulus_pa, geom.second_moment_in_plane_m4, moment_n_m=moment
    )
    assert closed == pytest.approx(moment * geom.length_m**2 / (2 * geom.youngs_modulus_pa * geom.second_moment_in_plane_m4))

    def static_deflection(lfe):
        m, k = lfe.reduced_matrices()
        # virtual work of a face moment = M * (face rotation per coordinate), the linear-traction load
        q = np.linalg.solve(k, moment * lfe.face_rotation_matrix("distal")[2])
        return float(lfe.face_displacement_matrix("distal")[1] @ q)

    spec = bar_spec_from_geometry(geom)
    ratio_cb = static_deflection(build_link_fe(spec, "craig_bampton", n_modes=1)) / closed
    ratio_cb0 = static_deflection(build_link_fe(spec, "craig_bampton", n_modes=0)) / closed
    ratio_cf1 = static_deflection(build_link_fe(spec, "clamped_free", n_modes=1)) / closed
    ratio_cf4 = static_deflection(build_link_fe(spec, "clamped_free", n_modes=4)) / closed
    assert ratio_cb == pytest.approx(1.0, abs=0.01)
    assert ratio_cb0 == pytest.approx(ratio_cb, rel=1e-9)  # the static modes carry all of it
    assert 0.86 < ratio_cf1 < 0.91  # a single bending mode misses the tip-moment flexibility
    assert ratio_cf1 < ratio_cf4 < ratio_cb


def test_fe_cache_hit_rebuild_and_corruption(tmp_path, monkeypatch):
    monkeypatch.setenv("FLEXMBS_CACHE_DIR", str(tmp_path))
    spec = BarSpec(0.20, 0.010, 0.015, 4430.0, 110e9, 0.33, mesh_size_m=0.010)
    first = build_link_fe(spec, "clamped_free", n_modes=1)
    assert first.cache_info["hit"] is False
    path = first.cache_info["path"]
    assert os.path.isfile(path) and os.path.dirname(path).startswith(str(tmp_path))
    assert not [p for p in os.listdir(os.path.dirname(path)) if p.endswith(".tmp")]  # atomic write left nothing
    second = build_link_fe(spec, "clamped_free", n_modes=1)
    assert second.cache_info["hit"] is True
    np.testing.assert_array_equal(second.mode_basis, first.mode_basis)
    assert second.build_time_s < first.build_time_s
    # any changed input is a new key
    for changed in (
        build_link_fe(BarSpec(0.20, 0.010, 0.015, 4430.0, 111e9, 0.33, mesh_size_m=0.010), "clamped_free", 1),
        build_link_fe(spec, "clamped_free", n_modes=2),
        build_link_fe(spec, "craig_bampton", n_modes=1),
    ):
        assert changed.cache_info["hit"] is False and changed.cache_info["path"] != path
    # a truncated file is rebuilt, not trusted
    with open(path, "r+b") as f:
        f.truncate(200)
    rebuilt = build_link_fe(spec, "clamped_free", n_modes=1)
    assert rebuilt.cache_info["hit"] is False and "unreadable" in rebuilt.cache_info["rebuilt_reason"]
    np.testing.assert_allclose(np.abs(rebuilt.mode_basis), np.abs(first.mode_basis), atol=1e-9 * np.abs(first.mode_basis).max())
    assert build_link_fe(spec, "clamped_free", n_modes=1).cache_info["hit"] is True
    # a readable file with tampered content fails its checksum
    with np.load(path) as data:
        arrays = {k: np.array(data[k]) for k in data.files}
    arrays["mode_basis"] = 2.0 * arrays["mode_basis"]
    np.savez(path, **arrays)
    tampered = build_link_fe(spec, "clamped_free", n_modes=1)
    assert tampered.cache_info["rebuilt_reason"] == "checksum mismatch"
    np.testing.assert_allclose(np.abs(tampered.mode_basis), np.abs(first.mode_basis), atol=1e-9 * np.abs(first.mode_basis).max())
    # the model reports its links' cache state
    model = build_arm_flexible(load_parameter_set("arm_ti6al4v"), n_modes=1)
    model_again = build_arm_flexible(load_parameter_set("arm_ti6al4v"), n_modes=1)
    assert model_again.info["link1"]["cache"]["hit"] and model_again.info["link2"]["cache"]["hit"]
    assert model.info["link1"]["cache"]["key"] == model_again.info["link1"]["cache"]["key"]


# ----------------------------------------------------------------------------- damping


def test_modal_damping_matrix_is_per_mode():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(4, 4))
    m = a @ a.T + 4 * np.eye(4)
    b = rng.normal(size=(4, 4))
    k = 1e4 * (b @ b.T + 4 * np.eye(4))
    d, f_hz, zeta = modal_damping_matrix(m, k, (0.02, 0.015, 0.012))
    np.testing.assert_allclose(zeta, [0.02, 0.015, 0.012, 0.012])  # last ratio repeated
    from scipy.linalg import eigh

    w2, phi = eigh(k, m)
    modal = phi.T @ d @ phi
    np.testing.assert_allclose(modal, np.diag(2 * zeta * np.sqrt(w2)), atol=1e-9 * np.abs(modal).max())
    np.testing.assert_allclose(f_hz, np.sqrt(w2) / (2 * math.pi))


def test_model_damping_follows_mode_order(params):
    model = build_arm_flexible(params, n_modes=4, interface="craig_bampton")
    for link in ("link1", "link2"):
        info = model.info[link]
        assert info["modal_damping_ratios"] == [0.02, 0.015, 0.012, 0.012, 0.012, 0.012]
        assert np.all(np.diff(info["mode_frequencies_hz"]) > 0)
    assert model.info["link1"]["mode_frequencies_hz"][0] == pytest.approx(129.6, rel=0.01)
    assert model.info["link1"]["interface_nodes"]["distal"] > 3


# ----------------------------------------------------------------------------- the arm


def test_outputs_and_conventions(params):
    model = build_arm_flexible(params, n_modes=1)
    assert model.kind == "arm_ffrf"
    assert model.info["n_ode2_coordinates"] == 2 * (6 + 1)
    out = _solve(model, 0.05)
    n = out["time_s"].size
    assert n == 251
    assert out["joint_angles_rad"].shape == (n, 2) and out["tip_position_m"].shape == (n, 2)
    assert out["link_deflection_m"].shape == (n, 2)
    np.testing.assert_allclose(out["joint_angles_rad"][0], [-math.pi / 2, 0.0], atol=1e-12)
    length = params["link1_length_m"] + params["link2_length_m"]
    np.testing.assert_allclose(out["tip_position_m"][0], [0.0, -length], atol=1e-12)
    # positive torques: joint 2 opens counter-clockwise and the tip swings to +x (joint 1 first
    # dips clockwise by 4 mrad through the coupling, as the rigid arm does: checked below)
    assert out["joint_angles_rad"][-1, 1] > 0.02 and out["tip_position_m"][-1, 0] > 0.003
    # tip = joint kinematics + elastic deflection (small): rigid-body formula within 0.1 mm
    th1, th2 = out["joint_angles_rad"][:, 0], out["joint_angles_rad"][:, 1]
    l1, l2 = params["link1_length_m"], params["link2_length_m"]
    tip_rigid = np.column_stack(
        [l1 * np.cos(th1) + l2 * np.cos(th1 + th2), l1 * np.sin(th1) + l2 * np.sin(th1 + th2)]
    )
    assert np.abs(out["tip_position_m"] - tip_rigid).max() < 1e-4
    try:
        from flexmbs.models.arm_rigid import build_arm_rigid
    except ImportError:  # pragma: no cover - the rigid arm is another module
        return
    rigid = _solve(build_arm_rigid(params, ArmOptions(), dim=2), 0.05)
    np.testing.assert_allclose(out["joint_angles_rad"], rigid["joint_angles_rad"], atol=5e-4)


@pytest.mark.parametrize(("interface", "n_modes"), [("clamped_free", 2), ("craig_bampton", 1)])
def test_fast_formulation_equals_reference(params, interface, n_modes):
    """Planar constraints + linear joint damper == revolute joints + torsional connectors on face markers."""
    fast = _solve(build_arm_flexible(params, n_modes=n_modes, interface=interface, formulation="fast"), 0.3)
    ref = _solve(build_arm_flexible(params, n_modes=n_modes, interface=interface, formulation="reference"), 0.3)
    # clamped-free in-plane modes carry 1e-4 (relative) out-of-plane face rotation from the
    # unsymmetric mesh, which the reference joint sees and the planar one ignores: 4e-7 here
    for key in ("joint_angles_rad", "tip_position_m", "link_deflection_m"):
        scale = np.abs(ref[key]).max(axis=0)
        assert np.all(np.abs(fast[key] - ref[key]).max(axis=0) <= 2e-6 * scale), key


def test_flexible_arm_tends_to_rigid_as_youngs_modulus_grows(params):
    """Elastic deflection scales as 1/E (quasi-static links); the motion converges."""
    e0 = params["youngs_modulus_pa"]
    runs = {}
    for factor in (1.0, 10.0, 100.0):
        p = params.with_values(youngs_modulus_pa=factor * e0, source="test: stiffness scaling")
        runs[factor] = _solve(build_arm_flexible(p, n_modes=1, interface="craig_bampton"), 0.5)
    peak = {f: np.abs(r["link_deflection_m"]).max(axis=0) for f, r in runs.items()}
    assert np.all(peak[1.0] > 5e-6)  # micrometres, not round-off
    np.testing.assert_allclose(peak[10.0] / peak[1.0], 0.1, rtol=0.01)  # measured 0.09998
    np.testing.assert_allclose(peak[100.0] / peak[1.0], 0.01, rtol=0.01)  # measured 0.009998
    # Cauchy-type convergence of the motion: the E -> 10E change is ~10x the 10E -> 100E change
    d1 = np.abs(runs[1.0]["tip_position_m"] - runs[100.0]["tip_position_m"]).max()
    d10 = np.abs(runs[10.0]["tip_position_m"] - runs[100.0]["tip_position_m"]).max()
    assert d10 < 0.2 * d1
    try:
        from flexmbs.models.arm_rigid import build_arm_rigid
    except ImportError:  # pragma: no cover - the rigid arm is another module
        return
    rigid = _solve(build_arm_rigid(params, ArmOptions(), dim=2), 0.5)
    gap = {f: np.abs(r["tip_position_m"] - rigid["tip_position_m"]).max() for f, r in runs.items()}
    assert gap[100.0] < gap[1.0] and gap[100.0] < 2e-6


def test_welded_arm_gravity_sag_matches_cantilever(params):
    """Joints locked, arm horizontal: static sag under own weight = uniform-load cantilever."""
    opts = ArmOptions(start="horizontal")
    model = build_arm_flexible(params, opts, n_modes=4, interface="craig_bampton", lock_joints=True)
    import exudyn as exu

    ss = exu.SimulationSettings()
    ss.solution.file.write = False
    ss.staticSolver.verboseMode = 0
    assert model.mbs.SolveStatic(ss)
    q1 = np.asarray(model.mbs.GetNodeOutput(model.handles["modal_nodes"][0], exu.OutputVariableType.Coordinates))
    q2 = np.asarray(model.mbs.GetNodeOutput(model.handles["modal_nodes"][1], exu.OutputVariableType.Coordinates))
    links = model.handles["link_fe"]
    d1 = float(links[0].face_displacement_matrix("distal")[1] @ q1)
    d2 = float(links[1].face_displacement_matrix("distal")[1] @ q2)
    g1 = link_geometry(params, 1)
    w = g1.density_kg_per_m3 * g1.area_m2 * params["gravity_m_per_s2"]  # N/m, same section on both links
    ei = g1.youngs_modulus_pa * g1.second_moment_in_plane_m4
    total, x = params["link1_length_m"] + params["link2_length_m"], params["link1_length_m"]
    sag1 = w * x**2 * (6 * total**2 - 4 * total * x + x**2) / (24 * ei)  # deflection at x of a uniform-load cantilever
    sag2 = w * params["link2_length_m"] ** 4 / (8 * ei)  # link 2 in its own (rotated) joint frame
    assert d1 == pytest.approx(-sag1, rel=0.03)  # negative: towards -y of the joint frame
    assert d2 == pytest.approx(-sag2, rel=0.03)


def test_eigenfrequencies_locked_and_free(params):
    locked_cb = arm_eigenfrequencies_hz(params, n_modes=1, interface="craig_bampton", joints="locked", n_values=3)
    locked_cb4 = arm_eigenfrequencies_hz(params, n_modes=4, interface="craig_bampton", joints="locked", n_values=3)
    locked_cf1 = arm_eigenfrequencies_hz(params, n_modes=1, joints="locked", n_values=2)
    g = link_geometry(params, 1)
    total = params["link1_length_m"] + params["link2_length_m"]
    eb_welded = bt.cantilever_frequencies_eb_hz(
        youngs_modulus_pa=g.youngs_modulus_pa,
        density_kg_per_m3=g.density_kg_per_m3,
        area_m2=g.area_m2,
        second_moment_m4=g.second_moment_in_plane_m4,
        length_m=total,
        n_modes=1,
    )[0]
    assert locked_cb4[0] == pytest.approx(eb_welded, rel=0.02)  # welded arm = 0.45 m cantilever (~39.8 Hz)
    assert locked_cb[0] == pytest.approx(locked_cb4[0], rel=1e-3)
    assert locked_cf1[0] > locked_cb4[0]  # fewer/poorer modes are stiffer (Rayleigh-Ritz)
    free = arm_eigenfrequencies_hz(params, n_modes=1, interface="craig_bampton", joints="free", n_values=2)
    free_ref = arm_eigenfrequencies_hz(params, n_modes=1, interface="craig_bampton", joints="free", n_values=2, formulation="reference")
    np.testing.assert_allclose(free, free_ref, rtol=1e-4)
    assert free[0] > 5 * locked_cb4[0]  # pinned joints: the pendulum modes are gone (zero), elastic ones are high
    with pytest.raises(ModelError, match="joints"):
        arm_eigenfrequencies_hz(params, joints="pinned")


def test_symbolic_drive_laws_reproduce_torque_n_m(params):
    """The C++ drive laws equal arm_common.torque_n_m, including the deterministic cut-off at t_off."""
    from flexmbs.models.arm_common import torque_n_m

    t_off = params["torque_off_time_s"]
    times = [0.0, 0.1, 1.234, t_off - STEP_S, t_off, t_off + 1e-12, t_off + STEP_S, 4.0, -0.1]
    fast = build_arm_flexible(params, n_modes=1, interface="craig_bampton")
    loads = fast.handles["drive_loads"]
    psi2 = [d for d in loads if d["node"] == fast.handles["rigid_nodes"][1] and d["coordinate"] == 5]
    assert len(psi2) == 1 and psi2[0]["scale"] == pytest.approx(params["torque2_amplitude_n_m"])
    amp1 = params["torque1_amplitude_n_m"]
    for d in loads:
        for t in times:
            want = d["scale"] * torque_n_m(params, 1, t) / amp1
            assert d["function"].Evaluate(fast.mbs, t, 0.0) == pytest.approx(want, abs=1e-15)
    ref = build_arm_flexible(params, n_modes=1, formulation="reference")
    for j, sf in enumerate(ref.handles["symbolic_functions"], start=1):
        for t in times:  # connector law: c * rate - tau(t); Exudyn applies minus it to the outboard link
            assert sf.Evaluate(ref.mbs, t, 0, 0.0, 2.0, 0.0, 0.02, 0.0) == pytest.approx(0.04 - torque_n_m(params, j, t), abs=1e-15)


def test_invalid_structure_fails_loudly(params):
    with pytest.raises(ModelError, match="interface"):
        build_arm_flexible(params, interface="free_free")
    with pytest.raises(ModelError, match="n_modes"):
        build_arm_flexible(params, n_modes=0)
    with pytest.raises(ModelError, match="formulation"):
        build_arm_flexible(params, formulation="slow")


@pytest.mark.slow
@pytest.mark.parametrize("link", [1, 2])
def test_link_frequencies_mesh_convergence(params, link):
    """10 mm -> 5 mm changes the first in-plane frequency by < 0.8 % (and 5 mm is within 0.2 % of 3.3 mm)."""
    geom = link_geometry(params, link)
    f = [
        link_modes(params, link, n_modes=1, mesh_size_m=h).frequencies_hz[0]
        for h in (0.010, 0.005, 0.0033)
    ]
    assert abs(f[0] / f[2] - 1) < 0.008
    assert abs(f[1] / f[2] - 1) < 0.002
    eb, _ = _beam(geom, geom.second_moment_in_plane_m4)
    assert f[2] == pytest.approx(eb[0], rel=0.01)
