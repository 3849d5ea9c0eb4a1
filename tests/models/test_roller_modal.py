"""The modal (FFRF / Craig-Bampton) roller: mesh, cache, markers, point vectors, frequencies.

Fast tests use a very coarse second-order mesh (``very_coarse``, maxh 0.1 m: about 5 700
nodes, 1-2 s to mesh, about 1 s per mode basis): the modal-vs-3D-FE checks compare a
reduced model with the full FE model *of the same mesh*, so a coarse mesh tests them
fully. The mesh-converged numbers (``coarse`` / ``moderate`` presets) are in the slow tests.

Measured (press cylinder, very_coarse mesh; Hz):

* 3D FE free-free bending 172.37 / 424.73 (moderate mesh: 171.95 / 421.53; extrapolated
  171.8 / 420.4); Timoshenko beam 173.02 / 433.11.
* installed on 3e7 N/m, 1e5 N m/rad bearings, 3D FE (springs on the weighted seat mean):
  101.97, 129.23, 187.46, 429.39; Craig-Bampton 8 modes: 102.00, 129.34, 187.86, 432.18;
  Timoshenko 101.96, 129.31, 188.32, 437.18; chain N = 16: 101.97, 129.34, 188.51, 437.86.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexmbs.models import roller_modal as rm
from flexmbs.models import timoshenko_fe as tf
from flexmbs.models.base import ModelError
from flexmbs.models.bearings import add_bearing, bearing_stiffness_matrices
from flexmbs.models.parameters import load_parameter_set
from flexmbs.models.roller_geometry import RollerGeometry

PRESS = "roller_press_cylinder"
FAST = {"mesh_size_m": 0.1, "mesh_preset": "very_coarse"}
K_RADIAL, K_TILT = 3.0e7, 1.0e5  # the colour unit's press bearings (per end)


@pytest.fixture(scope="module")
def press():
    return load_parameter_set(PRESS)


@pytest.fixture(scope="module")
def mesh(press):
    return rm.build_roller_mesh(press, (), **FAST)


@pytest.fixture(scope="module")
def bearing_k():
    return bearing_stiffness_matrices(K_RADIAL, K_RADIAL, K_TILT, 0.0, 0.0, 0.0)[0]


@pytest.fixture(scope="module")
def fe_installed(mesh, bearing_k):
    """3D FE bending pairs on the bearings: springs on the weighted seat mean, and on rigid seats."""
    out = {}
    for seat in ("average", "rigid"):
        modes = rm.fe_reference_modes(mesh, 14, [bearing_k, bearing_k], seat=seat)
        out[seat] = rm.bending_frequencies_hz(modes.frequencies_hz, modes.axis_displacement, min_hz=50.0)[:4]
    return out


def _system(press, installed: bool, **kw):
    import exudyn as exu

    mbs = exu.SystemContainer().AddSystem()
    roller = rm.add_roller_modal(mbs, press, **{**FAST, **kw})
    if installed:
        for y in roller.bearing_y_m:
            add_bearing(mbs, roller, y, K_RADIAL, K_RADIAL, K_TILT, 0.0, 0.0, 0.0)
    mbs.Assemble()
    return mbs, roller


def _bending(mbs, roller, min_hz: float) -> np.ndarray:
    f, axis = rm.modal_roller_modes(mbs, roller)
    return rm.bending_frequencies_hz(f, axis, min_hz=min_hz)


# ----------------------------------------------------------------------------
# mesh, sections, cache
# ----------------------------------------------------------------------------


def test_mesh_is_the_connected_stepped_roller_with_named_sections(press, mesh):
    g = RollerGeometry.from_params(press)
    assert mesh.mass_kg == pytest.approx(g.mass_kg, rel=3e-3)  # one solid: journals, plugs, tube
    for y in (*g.stations_m, *g.bearing_y_m, 0.0):
        assert mesh.section_index(y) is not None
    assert mesh.nodes[:, 1].min() == pytest.approx(g.y_min_m) and mesh.nodes[:, 1].max() == pytest.approx(g.y_max_m)
    for i, y in enumerate(mesh.section_y_m):
        nodes, w = mesh.section_nodes[i], mesh.section_weights[i]
        assert nodes.size >= 12 and np.all(w > 0) and w.sum() == pytest.approx(1.0)
        assert np.allclose(mesh.nodes[nodes, 1], y, atol=1e-9)  # a planar section
        centre = mesh.section_centre(i)
        assert abs(centre[1] - y) < 1e-9
        assert math.hypot(centre[0], centre[2]) < 2e-4  # area centroid on the axis to mesh accuracy
    # the journal seat sections are full discs of the journal, the tube sections annuli
    seat = mesh.section_nodes[mesh.section_index(g.bearing_y_m[0])]
    r_seat = np.hypot(mesh.nodes[seat, 0], mesh.nodes[seat, 2])
    assert r_seat.max() == pytest.approx(0.5 * g.sections[0].outer_diameter_m, rel=1e-6)
    assert r_seat.min() < 0.25 * r_seat.max()  # interior nodes: a disc, not a ring
    tube = mesh.section_nodes[mesh.section_index(0.0)]
    r_tube = np.hypot(mesh.nodes[tube, 0], mesh.nodes[tube, 2])
    assert r_tube.min() == pytest.approx(0.5 * g.sections[2].inner_diameter_m, rel=1e-6)


def test_cache_is_hit_and_rebuilt_when_an_input_changes_or_the_file_is_corrupt(press, mesh):
    # the module fixture built the FAST mesh in this session's cache: a second build is a hit
    again = rm.build_roller_mesh(press, (), **FAST)
    assert again.cache_info["hit"] and again.key == mesh.key == rm.mesh_cache_key(press, (), **FAST)
    np.testing.assert_array_equal(again.nodes, mesh.nodes)
    assert (again.stiffness != mesh.stiffness).nnz == 0
    # every input is in the key: a station, the mesh size and preset, the order, a material or geometry value
    keys = {rm.mesh_cache_key(press, (0.3,), **FAST), rm.mesh_cache_key(press, (), 0.09, "very_coarse"),
            rm.mesh_cache_key(press, (), 0.1, "coarse"), rm.mesh_cache_key(press, (), **FAST, mesh_order=1),
            rm.mesh_cache_key(press.with_values(youngs_modulus_pa=200e9), (), **FAST),
            rm.mesh_cache_key(press.with_values(journal_diameter_m=0.09), (), **FAST)}
    assert len(keys) == 6 and mesh.key not in keys
    changed = press.with_values(youngs_modulus_pa=200e9)
    other = rm.build_roller_mesh(changed, (), **FAST)
    assert not other.cache_info["hit"] and other.key != mesh.key
    if other.nodes.shape == mesh.nodes.shape and np.array_equal(other.nodes, mesh.nodes):  # netgen is deterministic
        np.testing.assert_allclose(other.stiffness.data, mesh.stiffness.data * 200 / 210, rtol=1e-9,
                                   atol=1e-12 * np.abs(mesh.stiffness.data).max())
    # modes: hit with the identical basis, rebuilt for another count
    modes = rm.build_roller_modes(other, "free", 4)
    hit = rm.build_roller_modes(other, "free", 4)
    assert not modes.cache_info["hit"] and hit.cache_info["hit"]
    np.testing.assert_array_equal(hit.basis, modes.basis)
    assert not rm.build_roller_modes(other, "free", 5).cache_info["hit"]
    # a corrupt file is rebuilt, never trusted
    with open(other.cache_info["path"], "r+b") as f:
        f.seek(2000)
        f.write(b"\0" * 64)
    rebuilt = rm.build_roller_mesh(changed, (), **FAST)
    reason = rebuilt.cache_info["rebuilt_reason"]
    assert not rebuilt.cache_info["hit"] and (reason == "checksum mismatch" or reason.startswith("unreadable")), reason
    assert rm.build_roller_mesh(changed, (), **FAST).cache_info["hit"]
    with open(modes.cache_info["path"], "wb") as f:
        f.write(b"not a zip file")
    broken = rm.build_roller_modes(rebuilt, "free", 4)
    assert not broken.cache_info["hit"] and broken.cache_info["rebuilt_reason"].startswith("unreadable")
    assert rm.build_roller_modes(rebuilt, "free", 4).cache_info["hit"]


def test_ffrf_invariants_are_cached_and_restore_the_same_interface(mesh):
    """Exudyn's FFRF interface (mass invariants of the mode basis) is cached with the modes and restored exactly."""
    modes = rm.build_roller_modes(mesh, "craig_bampton", 3)
    fem = mesh.fem(modes.basis)
    fresh, info_fresh = rm.ffrf_interface(mesh, modes, fem, use_cache=False)
    rm.ffrf_interface(mesh, modes, fem)  # written (or already there)
    cached, info = rm.ffrf_interface(mesh, modes, fem)
    assert not info_fresh["hit"] and info["hit"]
    a, b = fresh.GetDictionary(), cached.GetDictionary()
    for k in a:
        if k in ("trigList", "postProcessingModes", "rigidBodyNodeType"):
            continue
        np.testing.assert_array_equal(np.asarray(b[k]), np.asarray(a[k]), err_msg=k)
    assert str(b["rigidBodyNodeType"]) == str(a["rigidBodyNodeType"])
    with open(info["path"], "wb") as f:  # corrupt: rebuilt, never trusted
        f.write(b"garbage")
    _, again = rm.ffrf_interface(mesh, modes, fem)
    assert not again["hit"] and again["rebuilt_reason"].startswith("unreadable")


def test_bad_input_fails_in_one_line(press, mesh):
    with pytest.raises(ModelError, match="too large"):
        rm.build_roller_modes(mesh, "free", 10**6)
    with pytest.raises(ModelError, match="mode_kind"):
        rm.build_roller_modes(mesh, "static", 4)
    with pytest.raises(ModelError, match="n_modes"):
        rm.build_roller_modes(mesh, "free", 0)
    with pytest.raises(ModelError, match="outside the roller"):
        rm.build_roller_mesh(press, (2.0,), **FAST)
    with pytest.raises(ModelError, match="mesh_preset"):
        rm.build_roller_mesh(press, (), 0.1, "tiny")
    with pytest.raises(ModelError, match="mesh_size_m"):
        rm.build_roller_mesh(press, (), -1.0, "coarse")


# ----------------------------------------------------------------------------
# the RollerChain contract: markers, point vectors, sensors
# ----------------------------------------------------------------------------


def test_marker_sits_on_the_axis_and_bearings_attach_there(press):
    import exudyn as exu

    mbs = exu.SystemContainer().AddSystem()
    roller = rm.add_roller_modal(mbs, press, 4, origin_m=(0.3, 0.1, -0.2), **FAST)
    y_seat = roller.bearing_y_m[1]
    m_seat = roller.marker_at(mbs, y_seat)
    assert roller.marker_at(mbs, y_seat) == m_seat  # cached
    bearing = add_bearing(mbs, roller, y_seat, K_RADIAL, K_RADIAL, K_TILT, 0.0, 0.0, 0.0)
    m_between = roller.marker_at(mbs, 0.1 + 0.33)  # between two stations: two sections interpolated
    mbs.Assemble()
    for y, mk in ((y_seat, m_seat), (0.43, m_between)):
        nodes, weights, offset = roller.interface_at(y)
        mean = weights @ roller.mesh.nodes[nodes]
        assert np.linalg.norm(offset) < 2e-4  # the weighted node mean is on the axis; offset only corrects
        assert np.allclose(mean + offset, [0.0, y - 0.1, 0.0], atol=1e-12)
        p = np.asarray(mbs.GetMarkerOutput(mk, exu.OutputVariableType.Position))
        np.testing.assert_allclose(p, [0.3, y, -0.2], atol=1e-12)
    ground_marker = mbs.GetObject(bearing)["markerNumbers"][0]
    np.testing.assert_allclose(mbs.GetMarker(ground_marker)["localPosition"], [0.3, y_seat, -0.2], atol=1e-12)
    assert roller.info["seat_interface_nodes"][0] == roller.mesh.section_nodes[roller.mesh.seat_indices()[0]].size
    with pytest.raises(ModelError):
        roller.marker_at(mbs, 1.5)


def test_point_vector_matches_finite_differences_of_the_assembled_system(press):
    import exudyn as exu

    mbs = exu.SystemContainer().AddSystem()
    roller = rm.add_roller_modal(mbs, press, 6, origin_m=(0.3, 0.1, -0.2), **FAST)
    other = rm.add_roller_modal(mbs, press, 3, mode_kind="free", origin_m=(0.5, 0.0, 0.0), name="second", **FAST)
    points = ((roller, roller.bearing_y_m[0]), (roller, 0.55), (other, -0.2), (other, 0.0))
    markers = {(id(r), y): r.marker_at(mbs, y) for r, y in points}
    mbs.Assemble()
    n = int(mbs.systemData.ODE2Size())
    rng = np.random.default_rng(1)
    for q0 in (np.zeros(n), 0.05 * rng.standard_normal(n)):
        mbs.systemData.SetODE2Coordinates(q0, configuration=exu.ConfigurationType.Initial)
        for r, y in points:
            mk = markers[(id(r), y)]

            def pos(q):
                mbs.systemData.SetODE2Coordinates(q, configuration=exu.ConfigurationType.Current)
                return np.asarray(mbs.GetMarkerOutput(mk, exu.OutputVariableType.Position,
                                                      configuration=exu.ConfigurationType.Current))

            eps = 1e-6
            jac = np.array([(pos(q0 + eps * e) - pos(q0 - eps * e)) / (2 * eps) for e in np.eye(n)]).T
            for k, d in enumerate("xyz"):
                v = r.point_vector(mbs, y, d)
                assert v.shape == (n,)
                assert np.allclose(v, jac[k], atol=1e-8), (r.name, y, d)
    with pytest.raises(ModelError):
        roller.point_vector(mbs, 0.0, "w")


def test_acceleration_sensor_is_the_second_derivative_of_the_axis_position(press):
    import exudyn as exu
    import exudyn.itemInterface as eii

    from flexmbs.models.linearize import hammer_load

    mbs = exu.SystemContainer().AddSystem()
    roller = rm.add_roller_modal(mbs, press, 4, **FAST)
    for y in roller.bearing_y_m:
        add_bearing(mbs, roller, y, K_RADIAL, K_RADIAL, K_TILT, 0.0, 0.0, 0.0)
    y = 0.3
    s_acc = roller.sensor_at(mbs, y, "Acceleration")
    s_pos = roller.sensor_at(mbs, y, "Position")
    hammer_load(mbs, roller.marker_at(mbs, 0.2), (1.0, 0.0, 0.5), 500.0, 5e-4, t0_s=1e-4, add_sensor=False)
    mbs.AddLoad(eii.LoadTorqueVector(markerNumber=roller.marker_at(mbs, -0.4), loadVector=[0.0, 50.0, 0.0]))
    mbs.Assemble()
    h = 2e-5
    sim = exu.SimulationSettings()
    sim.timeIntegration.numberOfSteps = 150
    sim.timeIntegration.endTime = 150 * h
    sim.timeIntegration.generalizedAlpha.spectralRadius = 1.0
    sim.solution.file.write = False
    sim.solution.sensors.writePeriod = h
    sim.timeIntegration.verboseMode = 0
    mbs.SolveDynamic(sim)
    acc = np.asarray(mbs.GetSensorStoredData(s_acc))[:, 1:]
    pos = np.asarray(mbs.GetSensorStoredData(s_pos))[:, 1:]
    fd = (pos[2:] - 2 * pos[1:-1] + pos[:-2]) / h**2
    scale = np.abs(acc).max()
    assert scale > 1.0
    assert np.abs(fd[20:] - acc[1:-1][20:]).max() < 0.05 * scale
    with pytest.raises(ModelError):
        roller.sensor_at(mbs, y, "Force")


# ----------------------------------------------------------------------------
# frequencies: Timoshenko, 3D FE, convergence, the chain
# ----------------------------------------------------------------------------


def test_free_free_modal_and_3d_fe_against_the_stepped_timoshenko_beam(press, mesh):
    """3D solid vs beam: within 1.5 % (f1) and 4 % (f2), the solid softer.

    Why not closer: the beam takes each section as plane and rigid in its plane;
    the 3D solid also deforms locally where the journal enters the plug and the
    plug the tube (stress diffusion at the steps, shear lag in the tube wall),
    which adds compliance that grows with the mode number (measured: -0.4 % /
    -1.9 % on this mesh, about -0.7 % / -2.9 % extrapolated to a converged mesh).
    """
    beam = tf.roller_beam_modes(RollerGeometry.from_params(press), 2).frequencies_hz
    fe = rm.fe_reference_modes(mesh, 12)
    fe_bending = rm.bending_frequencies_hz(fe.frequencies_hz, fe.axis_displacement)[:2]
    mbs, roller = _system(press, False, n_modes=8)
    modal = _bending(mbs, roller, 1.0)[:2]
    for f in (fe_bending, modal):
        assert f[0] == pytest.approx(beam[0], rel=0.015)
        assert f[1] == pytest.approx(beam[1], rel=0.04)
        assert np.all(f < beam)
    # a free-free basis reproduces the free-free 3D FE by construction (so this alone proves nothing)
    mbs, roller = _system(press, False, n_modes=4, mode_kind="free")
    np.testing.assert_allclose(_bending(mbs, roller, 1.0)[:2], fe_bending, rtol=1e-6)


def test_installed_modal_roller_matches_the_3d_fe_on_the_same_bearing_springs(press, fe_installed):
    """Within 1 % for the first four bending pairs, both bases, against springs on the weighted seat mean."""
    for kind, n in (("craig_bampton", 8), ("free", 12)):
        mbs, roller = _system(press, True, n_modes=n, mode_kind=kind)
        f = _bending(mbs, roller, 50.0)[:4]
        np.testing.assert_allclose(f, fe_installed["average"], rtol=0.01)
        assert abs(f[0] / fe_installed["average"][0] - 1.0) < 1e-3  # the first mode to 0.1 %


def test_mode_count_convergence(press, fe_installed):
    """Craig-Bampton converges to the rigid-seat 3D FE, the free-free basis to the averaged seat.

    Measured max error over the first four installed bending pairs: Craig-Bampton
    n = 2 / 6 / 8 / 16: 21 % / 8 % / 0.09 % / 0.02 %; free-free basis n = 4 / 8 / 16:
    1.6 % / 0.6 % / 0.12 %.
    """
    errors = {}
    for kind, counts, ref in (("craig_bampton", (2, 6, 8, 16), "rigid"), ("free", (4, 8, 16), "average")):
        errs = []
        for n in counts:
            mbs, roller = _system(press, True, n_modes=n, mode_kind=kind)
            f = _bending(mbs, roller, 50.0)[:4]
            errs.append(float(np.max(np.abs(f / fe_installed[ref] - 1.0))) if f.size == 4 else np.inf)
            assert np.all(f >= fe_installed[ref] * (1 - 1e-4)) or kind == "free"  # Rayleigh-Ritz: from above
        errors[kind] = errs
        assert all(a > b for a, b in zip(errs[:-1], errs[1:])), (kind, errs)
    assert errors["craig_bampton"][-1] < 5e-4
    assert errors["free"][-1] < 3e-3


def test_both_roller_kinds_give_the_same_installed_first_mode(press):
    """Chain N = 16 vs the modal roller (Craig-Bampton, 8 modes): within 2 % (measured 0.03 %).

    The first installed mode is bearing-dominated and mesh-converged already on
    this mesh (very_coarse 102.00 Hz, coarse 102.00 Hz, moderate 101.99 Hz).
    """
    import exudyn as exu

    from flexmbs.models.linearize import linearized_matrices
    from flexmbs.models.roller_chain import add_roller_chain

    mbs = exu.SystemContainer().AddSystem()
    chain = add_roller_chain(mbs, press, 16)
    for y in chain.bearing_y_m:
        add_bearing(mbs, chain, y, K_RADIAL, K_RADIAL, K_TILT, 0.0, 0.0, 0.0)
    mbs.Assemble()
    import scipy.linalg

    m, k, _ = linearized_matrices(mbs)
    f_chain = np.sqrt(np.abs(scipy.linalg.eigh(k, m, eigvals_only=True))) / (2 * math.pi)
    f_chain = np.sort(f_chain[f_chain > 50.0])[0]
    mbs, roller = _system(press, True, n_modes=8)
    f_modal = _bending(mbs, roller, 50.0)[0]
    assert f_modal == pytest.approx(f_chain, rel=0.02)
    assert f_modal == pytest.approx(f_chain, rel=2e-3)


def test_per_mode_damping_is_set_on_the_reduced_body(press):
    import exudyn as exu

    mbs = exu.SystemContainer().AddSystem()
    roller = rm.add_roller_modal(mbs, press, 4, damping_ratio=[0.01, 0.02], **FAST)
    assert roller.damping["zeta"][:3] == [0.01, 0.02, 0.02]
    d = np.asarray(mbs.GetObject(roller.body)["dampingMatrixReduced"].GetPythonObject(), dtype=float)
    m, k = roller.cms.massMatrixReduced, roller.cms.stiffnessMatrixReduced
    import scipy.linalg

    w2, phi = scipy.linalg.eigh(k, m)
    np.testing.assert_allclose(phi.T @ d @ phi, np.diag(2 * np.asarray(roller.damping["zeta"]) * np.sqrt(w2)),
                               atol=1e-9 * np.abs(d).max())
    # Default: the chain's law D = beta K on the reduced body, so zeta_k = beta omega_k / 2 grows with frequency.
    default = rm.add_roller_modal(mbs, press, 4, name="second", **FAST)
    beta = float(press["chain_damping_beta_s"])
    d = np.asarray(mbs.GetObject(default.body)["dampingMatrixReduced"].GetPythonObject(), dtype=float)
    np.testing.assert_allclose(d, beta * default.cms.stiffnessMatrixReduced, rtol=1e-12,
                               atol=1e-12 * beta * np.abs(default.cms.stiffnessMatrixReduced).max())
    w = 2 * math.pi * np.asarray(default.damping["frequencies_hz"])
    np.testing.assert_allclose(default.damping["zeta"], 0.5 * beta * w, rtol=1e-12)
    assert default.damping["zeta"][-1] > 2 * default.damping["zeta"][0]


# ----------------------------------------------------------------------------
# the colour unit
# ----------------------------------------------------------------------------


def test_colour_unit_modes_with_modal_rollers_match_the_chain():
    from flexmbs.app.colour_unit import unit_modes
    from flexmbs.models.colour_unit import load_colour_unit_params

    params = load_colour_unit_params()
    chain = unit_modes(params, "installed", "press", n_segments=16, n_modes=4)
    modal = unit_modes(params, "installed", "press", n_modes=4, roller_kind="modal", roller_options=FAST)
    assert modal.info["roller_kind"] == "modal" and modal.info["roller_options"] == FAST
    np.testing.assert_allclose(modal.bending("x")[:2], chain.bending("x")[:2], rtol=0.01)


@pytest.fixture(scope="module")
def unit_params():
    from flexmbs.models.colour_unit import load_colour_unit_params

    return load_colour_unit_params()


def test_in_contact_modal_unit_matches_the_coupled_3d_fe(unit_params):
    """Both rollers on their bearings, coupled by the 8 nip springs: CMS (8 modes) vs the full 3D FE of the same
    meshes with the same springs. Measured on this mesh: in-phase 113.84 / 113.81 Hz, anti-phase 141.60 / 141.60 Hz."""
    from flexmbs.app.colour_unit import fe3d_unit_modes, unit_modes
    from flexmbs.studies.dmbs_vs_cms import contact_pair_hz

    fe = fe3d_unit_modes(unit_params, "contact", n_modes=12, roller_options=FAST)
    modal = unit_modes(unit_params, "contact", n_modes=12, roller_kind="modal", roller_options=FAST)
    f_fe, f_modal = contact_pair_hz(fe), contact_pair_hz(modal)
    assert None not in f_fe and None not in f_modal
    np.testing.assert_allclose(f_modal, f_fe, rtol=0.005)
    # The nip springs matter: the in-contact pair is neither installed roller's first x mode.
    inst = [fe3d_unit_modes(unit_params, "installed", r, n_modes=4, roller_options=FAST).bending("x")[0]
            for r in ("press", "anilox")]
    assert min(abs(f - g) / g for f in f_fe for g in inst) > 0.05


def test_coupled_3d_fe_without_nip_stiffness_is_the_two_installed_rollers(unit_params):
    from flexmbs.app.colour_unit import bearing_matrices, unit_model

    model = unit_model(unit_params, "contact", roller_kind="modal", roller_options=FAST)
    rollers = model.handles["rollers"]
    meshes = [rollers[r].mesh for r in ("press", "anilox")]
    bearings = [[bearing_matrices(unit_params, r)] * 2 for r in ("press", "anilox")]
    y = float(model.handles["nip_y_m"][0])
    coupled = rm.fe_reference_unit_modes(meshes, bearings, [(y, y, 0.0)], n=10)
    single = np.sort(np.concatenate([rm.fe_reference_modes(m, 10, b).frequencies_hz for m, b in zip(meshes, bearings)]))
    np.testing.assert_allclose(coupled.frequencies_hz, single[:10], rtol=1e-6)
    with pytest.raises(ModelError, match="not a mesh station"):
        rm.fe_reference_unit_modes(meshes, bearings, [(y + 0.0123, y, 1e6)], n=4)


def test_axis_node_markers_give_the_same_linearised_unit_as_section_node_markers(unit_params):
    """Markers on virtual axis nodes vs on the weighted section nodes: the same M, K, D to first order.

    The nip springs' position markers are the same linear map either way (x modes agree to 1e-7; the rocking ones feel the bearing tilt). The bearings'
    rigid markers differ slightly in the rotation: the axis nodes carry the weighted least-squares rotation of the
    section (as the 3D FE reference), Exudyn's rigid marker on the section nodes its own weighted estimate; the
    z modes (tilt-sensitive) differ by 2e-5.
    """
    from flexmbs.app.colour_unit import unit_modes

    axis = unit_modes(unit_params, "contact", n_modes=10, roller_kind="modal", roller_options=FAST)
    mesh = unit_modes(unit_params, "contact", n_modes=10, roller_kind="modal",
                      roller_options={**FAST, "marker_nodes": "mesh"})
    assert axis.direction == mesh.direction  # (the phase label of a z mode near the 5 % "only" threshold may flip)
    np.testing.assert_allclose(axis.bending("x"), mesh.bending("x"), rtol=1e-6)
    np.testing.assert_allclose(axis.freq_hz, mesh.freq_hz, rtol=1e-4)


def test_hammer_test_on_the_modal_roller_matches_its_linear_frf(unit_params):
    """Drop-in check of excitation, sensors and linear analysis with the modal roller: a simulated impact on the
    installed press (C++ acceleration sensors on axis nodes, H1) against the FRF from the linearised M, K, D."""
    from flexmbs.app import linear as L
    from flexmbs.app.colour_unit import unit_linear
    from flexmbs.app.hammer import HammerExcitation, MeasurementPoint, simulate_hammer_test
    from flexmbs.models.colour_unit import Excitation, build_colour_unit
    from flexmbs.models.solver import solver_settings

    u = unit_params.unit
    y_drive, y_transfer = 0.30, -0.65
    hammer = HammerExcitation(y_m=y_drive, peak_force_n=float(u["hammer_peak_force_n"]),
                              duration_s=float(u["hammer_duration_s"]), direction_xyz=(1.0, 0.0, 0.0), t0_s=1e-3)
    points = [MeasurementPoint("acc_press_0", y_drive, (1.0, 0.0, 0.0)),
              MeasurementPoint("acc_press_1", y_transfer, (1.0, 0.0, 0.0))]

    def build(excitation=None, sensors=points):
        exc = Excitation(kind="hammer", roller="press", y_m=y_drive, t0_s=1e-3) if excitation else Excitation()
        return build_colour_unit(unit_params.press, unit_params.anilox, u, rollers=("press",), contact=False,
                                 excitation=exc, sensor_y_m=tuple(p.y_m for p in sensors), roller_kind="modal",
                                 roller_options=FAST)

    f = np.arange(60.0, 300.0, 0.05)
    ham = simulate_hammer_test(build, hammer, points, end_time_s=0.8, freq_hz=f,
                               settings=solver_settings(step_s=1e-4, newton_absolute_tolerance=1e-4))
    assert max(ham.info["end_to_peak_ratio"]) < 1e-3
    model = build()
    lin = unit_linear(model)
    roller = model.handles["rollers"]["press"]
    b = roller.point_vector(model.mbs, y_drive, "x")
    c = np.array([roller.point_vector(model.mbs, p.y_m, "x") for p in points])
    ref = L.frf(lin, b, c, f, kind="accelerance")
    for out in range(len(points)):
        p_lin = L.frf_peaks(ref, n=3, output=out, min_rel_height=0.02)
        p_ham = L.frf_peaks(ham, n=3, output=out, min_rel_height=0.02)
        assert p_lin.freq_hz.size >= 2 and p_ham.freq_hz.size == p_lin.freq_hz.size, (p_lin, p_ham)
        np.testing.assert_allclose(p_ham.freq_hz, p_lin.freq_hz, rtol=2e-3)  # step error (omega h)^2/12 ~ 3e-4
        np.testing.assert_allclose(p_ham.magnitude, p_lin.magnitude, rtol=0.05)


def test_roller_options_are_checked(unit_params):
    from flexmbs.app.colour_unit import unit_model

    with pytest.raises(ModelError, match="modal roller only"):
        unit_model(unit_params, "installed", roller_options={"n_modes": 4})
    with pytest.raises(ModelError, match="unknown modal roller option"):
        unit_model(unit_params, "installed", roller_kind="modal", roller_options={"n_mode": 4})
    with pytest.raises(ModelError, match="marker_nodes"):
        unit_model(unit_params, "installed", roller_kind="modal", roller_options={**FAST, "marker_nodes": "ring"})


# ----------------------------------------------------------------------------
# converged meshes (slow)
# ----------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("name, k_radial", [(PRESS, 3.0e7), ("roller_anilox", 1.0e8)])
def test_default_mesh_installed_modal_vs_3d_fe_and_chain(name, k_radial):
    """Default mesh (coarse, about 14 000 nodes): modal vs 3D FE within 1 %, first mode vs Timoshenko within 2 %."""
    import exudyn as exu

    params = load_parameter_set(name)
    mbs = exu.SystemContainer().AddSystem()
    roller = rm.add_roller_modal(mbs, params, 8)
    for y in roller.bearing_y_m:
        add_bearing(mbs, roller, y, k_radial, k_radial, K_TILT, 0.0, 0.0, 0.0)
    mbs.Assemble()
    f_modal = _bending(mbs, roller, 50.0)[:4]
    kb = bearing_stiffness_matrices(k_radial, k_radial, K_TILT, 0.0, 0.0, 0.0)[0]
    fe = rm.fe_reference_modes(roller.mesh, 14, [kb, kb])
    f_fe = rm.bending_frequencies_hz(fe.frequencies_hz, fe.axis_displacement, min_hz=50.0)[:4]
    np.testing.assert_allclose(f_modal, f_fe, rtol=0.01)
    beam = tf.roller_beam_modes(RollerGeometry.from_params(params), 2, bearing_springs=(k_radial, K_TILT)).frequencies_hz
    assert f_modal[0] == pytest.approx(beam[0], rel=0.02)
