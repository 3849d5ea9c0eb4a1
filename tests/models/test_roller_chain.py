"""Roller geometry, the stepped Timoshenko FE reference and the rigid-body chain (seed 000).

Reference values: REFERENCE.md (assumed reference geometry: press cylinder about
122 kg, Timoshenko free-free 173.0 / 433.1 Hz; anilox roll about 231 kg,
242.1 / 553.6 Hz; seed 000 measured 173 / 433 Hz free-free); closed forms from
:mod:`flexmbs.models.beam_theory`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexmbs.models import beam_theory as bt
from flexmbs.models import roller_chain as rc
from flexmbs.models import timoshenko_fe as tf
from flexmbs.models.base import ModelError
from flexmbs.models.parameters import Param, ParameterError, ParameterSet, load_parameter_set
from flexmbs.models.roller_geometry import RollerGeometry, hollow_circle_shear_coefficient

PRESS, ANILOX = "roller_press_cylinder", "roller_anilox"
N_SERIES = (2, 4, 8, 16, 32)


@pytest.fixture(scope="module")
def press():
    return load_parameter_set(PRESS)


@pytest.fixture(scope="module")
def anilox():
    return load_parameter_set(ANILOX)


@pytest.fixture(scope="module")
def fe_ref():
    """Timoshenko FE free-free f1, f2 of both rollers (default mesh)."""
    return {name: tf.roller_beam_modes(RollerGeometry.from_params(load_parameter_set(name)), 2).frequencies_hz
            for name in (PRESS, ANILOX)}


def _rates(n_values, errors):
    """Observed rates log(e_i / e_{i+1}) / log(N_{i+1} / N_i)."""
    e = np.abs(np.asarray(errors))
    n = np.asarray(n_values, dtype=float)
    return np.log(e[:-1] / e[1:]) / np.log(n[1:] / n[:-1])


# ----------------------------------------------------------------------------
# parameter sets and geometry
# ----------------------------------------------------------------------------


def test_parameter_sets_have_the_same_keys_units_and_sources(press, anilox):
    assert list(press.keys()) == list(anilox.keys())
    for key in press.keys():
        assert press.param(key).unit == anilox.param(key).unit
        assert press.param(key).source and anilox.param(key).source
        assert ".md" not in press.param(key).source and ".md" not in anilox.param(key).source
    assert "173/433 Hz (Timoshenko)" in press.param("body_outer_diameter_m").source


@pytest.mark.parametrize("name, mass_kg", [(PRESS, 122.0), (ANILOX, 231.0)])
def test_reference_masses_and_lengths(name, mass_kg):
    g = RollerGeometry.from_params(load_parameter_set(name))
    assert g.mass_kg == pytest.approx(mass_kg, rel=5e-3)
    assert g.length_m == pytest.approx(2.169, abs=1e-9)
    assert [s.name for s in g.sections] == ["journal", "end_plug", "tube", "end_plug", "journal"]
    assert np.allclose(np.diff(g.stations_m) > 0, True)
    assert g.bearing_y_m == pytest.approx((-0.7615, 0.7615), abs=1e-12)  # 40 mm outboard of the shoulders
    assert g.shoulder_y_m == pytest.approx((-0.7215, 0.7215), abs=1e-12)
    whole = g.slice_mass(g.y_min_m, g.y_max_m)
    assert whole.mass_kg == pytest.approx(g.mass_kg, rel=1e-12)
    assert whole.com_y_m == pytest.approx(0.0, abs=1e-12)
    # the sum of slices is the whole (parallel axes)
    cuts = np.linspace(g.y_min_m, g.y_max_m, 8)
    parts = [g.slice_mass(a, b) for a, b in zip(cuts[:-1], cuts[1:])]
    assert sum(p.mass_kg for p in parts) == pytest.approx(g.mass_kg, rel=1e-12)
    i_sum = sum(p.inertia_transverse_kg_m2 + p.mass_kg * p.com_y_m**2 for p in parts)
    assert i_sum == pytest.approx(whole.inertia_transverse_kg_m2, rel=1e-12)


def test_section_properties_of_the_press_tube(press):
    tube = RollerGeometry.from_params(press).sections[2]
    area = math.pi / 4 * (0.150**2 - 0.120**2)
    assert tube.area_m2 == pytest.approx(area, rel=1e-12)
    assert tube.ei_n_m2 == pytest.approx(210e9 * math.pi / 64 * (0.150**4 - 0.120**4), rel=1e-12)
    assert tube.gj_n_m2 == pytest.approx(210e9 / 2.6 * math.pi / 32 * (0.150**4 - 0.120**4), rel=1e-12)
    assert tube.mass_per_length_kg_per_m == pytest.approx(7850 * area, rel=1e-12)
    assert tube.rotary_inertia_per_length_kg_m == pytest.approx(7850 * tube.second_moment_m4, rel=1e-12)


def test_hollow_circle_shear_coefficient_limits():
    nu = 0.3
    assert hollow_circle_shear_coefficient(nu, 0.0) == pytest.approx(6 * (1 + nu) / (7 + 6 * nu), rel=1e-12)
    assert hollow_circle_shear_coefficient(nu, 1 - 1e-9) == pytest.approx(2 * (1 + nu) / (4 + 3 * nu), rel=1e-6)
    ks = [hollow_circle_shear_coefficient(nu, m) for m in np.linspace(0, 0.99, 20)]
    assert np.all(np.diff(ks) < 0)
    with pytest.raises(ModelError):
        hollow_circle_shear_coefficient(nu, 1.0)


def test_span_compliance_is_the_timoshenko_cantilever(press):
    g = RollerGeometry.from_params(press)
    tube = g.sections[2]
    a, b = -0.5, 0.2  # inside the tube
    length = b - a
    c = g.span_compliance(a, b, b)  # loaded at the free end
    delta_f = bt.cantilever_tip_deflection_m(length, tube.youngs_modulus_pa, tube.second_moment_m4, force_n=1.0,
                                             shear_modulus_pa=tube.shear_modulus_pa, area_m2=tube.area_m2,
                                             shear_coefficient=tube.shear_coefficient)
    assert c[0, 0] == pytest.approx(delta_f, rel=1e-12)
    assert c[2, 2] == pytest.approx(delta_f, rel=1e-12)
    assert c[5, 5] == pytest.approx(length / tube.ei_n_m2, rel=1e-12)
    assert abs(c[0, 5]) == pytest.approx(length**2 / (2 * tube.ei_n_m2), rel=1e-12)
    assert c[1, 1] == pytest.approx(length / tube.ea_n, rel=1e-12)
    assert c[4, 4] == pytest.approx(length / tube.gj_n_m2, rel=1e-12)
    assert np.allclose(c, c.T, rtol=0, atol=1e-12 * np.abs(c).max())
    # at the elastic centre (the middle of a uniform span) the coupling vanishes
    assert abs(g.span_compliance(a, b, 0.5 * (a + b))[0, 5]) < 1e-12 * c[5, 5]


def _with(params: ParameterSet, **values) -> ParameterSet:
    """A copy with raw values, bypassing the file checks (as an in-memory set could)."""
    new = dict(params.params)
    for k, v in values.items():
        old = params.param(k)
        new[k] = Param(float(v), old.unit, "test", old.check)
    return ParameterSet(params.name, new, params.origin)


@pytest.mark.parametrize("values, words", [
    ({"body_inner_diameter_m": 0.150}, "must be smaller than body_outer_diameter_m"),
    ({"body_inner_diameter_m": 0.200}, "must be smaller than body_outer_diameter_m"),
    ({"end_plug_length_m": 0.75}, "end plugs"),
    ({"journal_diameter_m": 0.2}, "must not exceed body_outer_diameter_m"),
    ({"bearing_distance_from_journal_end_m": 0.4}, "outside its journal"),
    ({"bearing_distance_from_journal_end_m": 0.363}, "outside its journal"),
    ({"print_width_m": 1.5}, "wider than body_length_m"),
    ({"journal_length_m": -0.1}, "must be positive"),
    ({"body_length_m": 0.0}, "must be positive"),
    ({"poisson_ratio": 0.5}, "poisson_ratio"),
])
def test_impossible_geometry_fails_in_one_line(press, values, words):
    with pytest.raises(ModelError) as err:
        RollerGeometry.from_params(_with(press, **values))
    assert words in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(ModelError):
        rc.build_roller_free(_with(press, **values))


def test_non_positive_override_fails_in_the_parameter_layer(press):
    with pytest.raises(ParameterError) as err:
        press.with_values(body_outer_diameter_m=-0.15)
    assert "\n" not in str(err.value)


# ----------------------------------------------------------------------------
# Timoshenko FE
# ----------------------------------------------------------------------------


def _press_tube_as_uniform_beam():
    e, nu, rho, d_o, d_i, length = 210e9, 0.3, 7850.0, 0.15, 0.12, 1.443
    g = e / (2 * (1 + nu))
    area = math.pi / 4 * (d_o**2 - d_i**2)
    inertia = math.pi / 64 * (d_o**4 - d_i**4)
    return e, g, rho, area, inertia, hollow_circle_shear_coefficient(nu, d_i / d_o), length


def test_fe_converges_at_rate_two_to_the_exact_uniform_timoshenko_beam():
    args = _press_tube_as_uniform_beam()
    exact = bt.free_free_frequencies_timoshenko_hz(*args, n_modes=2)
    sections = tf.uniform_beam_sections(*args)
    ns = (8, 16, 32, 64)
    errs = np.array([tf.beam_modes(sections, 2, n_elements=n).frequencies_hz / exact - 1 for n in ns])
    assert np.all(errs > 0)  # consistent mass, exact static stiffness: from above
    rates = _rates(ns, errs[:, 0]), _rates(ns, errs[:, 1])
    assert np.allclose(rates[0], 2.0, atol=0.05) and np.allclose(rates[1][1:], 2.0, atol=0.05), rates
    default = tf.beam_modes(sections, 2).frequencies_hz
    assert np.allclose(default, exact, rtol=5e-5)


def test_fe_springs_give_the_pinned_pinned_closed_form():
    e, g, rho, area, inertia, kappa, length = _press_tube_as_uniform_beam()
    kga, ei = kappa * g * area, e * inertia

    def pinned(n: int) -> float:  # det of the sin/cos ansatz, quadratic in omega^2
        k = n * math.pi / length
        c2 = rho * area * rho * inertia
        c1 = -(rho * area * (ei * k**2 + kga) + rho * inertia * kga * k**2)
        c0 = kga * k**2 * (ei * k**2 + kga) - (kga * k) ** 2
        return math.sqrt(min(np.roots([c2, c1, c0]).real)) / (2 * math.pi)

    stiff = 1e15
    modes = tf.beam_modes(tf.uniform_beam_sections(e, g, rho, area, inertia, kappa, length), 3,
                          springs=[tf.BeamSpring(0.0, stiff), tf.BeamSpring(length, stiff)])
    assert modes.n_rigid_modes == 0
    assert np.allclose(modes.frequencies_hz, [pinned(n) for n in (1, 2, 3)], rtol=1e-4)  # mesh error 3e-5 (mode 3)


def test_fe_default_mesh_is_converged_to_0p1_percent_and_reproduces_reference(press, anilox, fe_ref):
    for params, claimed in ((press, (173.0, 433.1)), (anilox, (242.1, 553.6))):
        g = RollerGeometry.from_params(params)
        fine = tf.roller_beam_modes(g, 2, n_elements=4 * tf.DEFAULT_N_ELEMENTS).frequencies_hz
        default = fe_ref[params.name]
        assert np.all(np.abs(default / fine - 1) < 1e-3)
        assert np.allclose(default, claimed, rtol=5e-3)
        assert np.allclose(default, params["reference_free_free_frequencies_hz"], rtol=5e-4)


def test_fe_mode_shapes_are_symmetric_then_antisymmetric(press):
    modes = tf.roller_beam_modes(RollerGeometry.from_params(press), 2)
    w = modes.deflection
    assert np.max(np.abs(w)) == pytest.approx(1.0)
    assert np.allclose(w[:, 0], w[::-1, 0], atol=1e-8)  # first bending: symmetric
    assert np.allclose(w[:, 1], -w[::-1, 1], atol=1e-8)  # second: antisymmetric


# ----------------------------------------------------------------------------
# the chain
# ----------------------------------------------------------------------------


def test_chain_bodies_tile_the_roller_with_exact_mass(press):
    model = rc.build_roller_free(press, 4)
    chain = model.handles["roller"]
    assert model.kind == "roller_chain"
    assert len(chain.bodies) == 6 and chain.journal_segments == 1  # 4 segments + one journal body per end
    assert chain.y_bounds_m[0][0] == pytest.approx(-1.0845) and chain.y_bounds_m[-1][1] == pytest.approx(1.0845)
    assert chain.y_bounds_m[1][0] == pytest.approx(-0.7215) and chain.y_bounds_m[-1][0] == pytest.approx(0.7215)
    assert chain.mass_kg == pytest.approx(RollerGeometry.from_params(press).mass_kg, rel=1e-12)
    assert chain.radius_m == pytest.approx(0.075)
    assert model.info["n_ode2_coordinates"] == 36
    # the bearing lies on the journal body
    assert chain.body_index_at(chain.bearing_y_m[0]) == 0 and chain.body_index_at(chain.bearing_y_m[1]) == 5
    no_journal = rc.build_roller_free(press, 4, journal_bodies=False).handles["roller"]
    assert len(no_journal.bodies) == 4 and no_journal.mass_kg == pytest.approx(chain.mass_kg, rel=1e-12)
    assert no_journal.body_index_at(no_journal.bearing_y_m[0]) == 0
    one = rc.build_roller_free(press, 1).handles["roller"]
    assert len(one.bodies) == 3


def test_exudyn_linearisation_is_the_chain_of_connector_stiffnesses(press):
    """K of the assembled system = sum T^T K_c T with u = u_node + theta x r; D = beta K."""
    model = rc.build_roller_free(press, 4)
    mbs, chain = model.mbs, model.handles["roller"]
    m_ex, k_ex, d_ex = (np.asarray(a) for a in mbs.ComputeLinearizedSystem()[:3])
    n = m_ex.shape[0]
    k_ref = np.zeros((n, n))
    for j, (kc, y) in enumerate(zip(chain.connector_stiffness, chain.connector_y_m)):
        t = np.zeros((6, n))
        for sign, b in ((-1.0, j), (1.0, j + 1)):
            r = np.array([0.0, y - chain.body_mass[b].com_y_m, 0.0])
            s = int(mbs.GetNodeODE2Index(chain.nodes[b]))
            t[:3, s:s + 3] += sign * np.eye(3)
            t[:3, s + 3:s + 6] += sign * -rc.skew(r)
            t[3:, s + 3:s + 6] += sign * np.eye(3)
        k_ref += t.T @ kc @ t
    assert np.allclose(k_ex, k_ref, rtol=0, atol=1e-9 * np.abs(k_ref).max())
    assert np.allclose(d_ex, press["chain_damping_beta_s"] * k_ex, rtol=0, atol=1e-9 * np.abs(d_ex).max())
    masses = np.diag(m_ex)[0::6]
    assert np.allclose(masses, [b.mass_kg for b in chain.body_mass], rtol=1e-12)


def test_damping_options(press):
    import exudyn as exu

    def build(**kw):
        mbs = exu.SystemContainer().AddSystem()
        return rc.add_roller_chain(mbs, press, 4, **kw)

    per = build(damping_beta_s=[1e-6, 2e-6, 3e-6, 4e-6, 5e-6])
    assert np.allclose(per.connector_damping[2], 3e-6 * per.connector_stiffness[2])
    explicit = build(connector_damping=[np.eye(6) * (j + 1.0) for j in range(5)])
    assert np.allclose(explicit.connector_damping[4], 5 * np.eye(6))
    for bad in ({"damping_beta_s": [1e-6, 2e-6]}, {"damping_beta_s": -1e-6},
                {"connector_damping": [np.eye(6)] * 3}, {"connector_damping": [-np.eye(6)] * 5}):
        with pytest.raises(ModelError) as err:
            build(**bad)
        assert "\n" not in str(err.value)


def test_invalid_structure_fails(press):
    for kw in ({"n_segments": 0}, {"n_segments": 2.5}, {"journal_segments": 0}, {"compliance": "magic"}):
        with pytest.raises(ModelError):
            rc.build_roller_free(press, **kw)
    with pytest.raises(ModelError):
        rc.build_roller_free(press, suspension_stiffness_n_per_m=-1.0)
    with pytest.raises(ModelError):
        rc.roller_frequencies_hz(press, 4, plane="y")


def test_planes_are_degenerate_and_suspension_is_soft(press):
    fx = rc.roller_frequencies_hz(press, 4, 3, plane="x")
    fz = rc.roller_frequencies_hz(press, 4, 3, plane="z")
    assert np.allclose(fx, fz, rtol=1e-10)
    fs = rc.roller_frequencies_hz(press, 4, 3, suspension_stiffness_n_per_m=1e4)
    assert np.allclose(fs, fx, rtol=1e-4)
    # ComputeODE2Eigenvalues on the whole system: every bending frequency appears twice
    mbs = rc.build_roller_free(press, 4).mbs
    all_hz = np.sort(np.asarray(mbs.ComputeODE2Eigenvalues(convert2Frequencies=True)[0]))
    assert np.sum(np.isclose(all_hz, fx[0], rtol=1e-8)) == 2
    assert np.sum(all_hz < 1.0) == 6  # six rigid-body modes free-free


def test_default_chain_is_within_2_percent_of_the_seed_and_of_timoshenko(press, anilox, fe_ref):
    f_press = rc.roller_frequencies_hz(press)
    assert np.allclose(f_press, [173.0, 433.0], rtol=0.02)
    assert np.allclose(f_press, fe_ref[PRESS], rtol=0.02)
    f_anilox = rc.roller_frequencies_hz(anilox)
    assert np.allclose(f_anilox, fe_ref[ANILOX], rtol=0.02)


@pytest.mark.parametrize("name", [PRESS, ANILOX])
def test_chain_converges_to_the_timoshenko_fe_at_rate_two(name, fe_ref):
    params = load_parameter_set(name)
    ref = fe_ref[name]
    errors = np.array([rc.roller_frequencies_hz(params, n) / ref - 1 for n in N_SERIES])
    table = "\n".join(f"N={n:3d}  f1 {100 * e[0]:+.3f} %  f2 {100 * e[1]:+.3f} %" for n, e in zip(N_SERIES, errors))
    assert np.all(np.abs(errors[-1]) < 1e-3), table
    for mode in (0, 1):
        e = np.abs(errors[:, mode])
        # the tail from N = 8 on is monotonic with a constant sign; fit the rate there
        tail = slice(2, None)
        assert np.all(np.diff(e[tail]) < 0) and len(set(np.sign(errors[tail, mode]))) == 1, table
        slope = -np.polyfit(np.log(N_SERIES[tail]), np.log(e[tail]), 1)[0]
        assert 1.5 < slope < 2.5, (slope, table)
        assert _rates(N_SERIES, e)[-1] == pytest.approx(2.0, abs=0.15), table


def test_one_rigid_journal_body_leaves_a_plateau(press, fe_ref):
    """journal_segments=1 at every N converges, but to a roller with a rigid outer journal half."""
    f16 = rc.roller_frequencies_hz(press, 16, journal_segments=1) / fe_ref[PRESS] - 1
    f32 = rc.roller_frequencies_hz(press, 32, journal_segments=1) / fe_ref[PRESS] - 1
    assert np.all(f32 > 0.003) and np.all(np.abs(f32 - f16) < 5e-4)


def test_exact_span_compliance_also_converges(press, fe_ref):
    f = np.array([rc.roller_frequencies_hz(press, n, compliance="exact") for n in (8, 16, 32)]) / fe_ref[PRESS] - 1
    assert np.all(f < 0) and np.all(np.diff(np.abs(f), axis=0) < 0)
    assert _rates((8, 16, 32), f[:, 0])[-1] == pytest.approx(2.0, abs=0.15)


def test_chain_mode_shapes_match_the_fe(press):
    modes = rc.roller_chain_modes(press, 16)
    fe = tf.roller_beam_modes(RollerGeometry.from_params(press), 2)
    for j in range(2):
        for b, (y0, y1) in enumerate(modes.y_bounds_m):
            w_fe = np.interp([y0, y1], fe.y_m, fe.deflection[:, j])
            assert np.allclose(modes.deflection_bounds[b, :, j], w_fe, atol=0.05)


# ----------------------------------------------------------------------------
# the contracts: markers, sensors, point vectors
# ----------------------------------------------------------------------------


def test_point_vector_matches_finite_differences_of_the_assembled_system(press):
    import exudyn as exu

    mbs = exu.SystemContainer().AddSystem()
    chain = rc.add_roller_chain(mbs, press, 4, origin_m=(0.3, 0.1, -0.2), name="press")
    other = rc.add_roller_chain(mbs, press, 2, origin_m=(0.5, 0.0, 0.0), name="second")  # offsets the indices
    mbs.Assemble()
    n = int(mbs.systemData.ODE2Size())
    rng = np.random.default_rng(1)
    for q0 in (np.zeros(n), 0.05 * rng.standard_normal(n)):
        mbs.systemData.SetODE2Coordinates(q0, configuration=exu.ConfigurationType.Initial)
        for ch, y in ((chain, chain.bearing_y_m[0]), (chain, 0.55), (other, -0.2), (other, other.bearing_y_m[1])):
            i, local = ch.local_position(y)

            def pos(q):
                mbs.systemData.SetODE2Coordinates(q, configuration=exu.ConfigurationType.Current)
                return np.asarray(mbs.GetObjectOutputBody(ch.bodies[i], exu.OutputVariableType.Position,
                                                          localPosition=local,
                                                          configuration=exu.ConfigurationType.Current))

            eps = 1e-6
            jac = np.array([(pos(q0 + eps * e) - pos(q0 - eps * e)) / (2 * eps) for e in np.eye(n)]).T
            for k, d in enumerate("xyz"):
                v = ch.point_vector(mbs, y, d)
                assert v.shape == (n,)
                assert np.allclose(v, jac[k], atol=1e-8), (ch.name, y, d)
    with pytest.raises(ModelError):
        chain.point_vector(mbs, 0.0, "w")


def test_point_vector_needs_an_assembled_system(press):
    import exudyn as exu

    mbs = exu.SystemContainer().AddSystem()
    chain = rc.add_roller_chain(mbs, press)
    with pytest.raises(ModelError):
        chain.point_vector(mbs, 0.0, "x")


def test_marker_at_is_on_the_right_body_and_cached(press):
    import exudyn as exu

    mbs = exu.SystemContainer().AddSystem()
    chain = rc.add_roller_chain(mbs, press, 4, origin_m=(0.0, 0.0, 0.0))
    y_bearing = chain.bearing_y_m[1]
    m = chain.marker_at(mbs, y_bearing)
    assert chain.marker_at(mbs, y_bearing) == m
    assert int(mbs.GetMarker(m)["bodyNumber"]) == int(chain.bodies[-1])  # journal body
    m0 = chain.marker_at(mbs, 0.1)
    assert int(mbs.GetMarker(m0)["bodyNumber"]) == int(chain.bodies[3])  # segment 3 of 4 spans [0, 0.36]
    # an inner boundary belongs to the -y body
    assert chain.body_index_at(0.0) == 2 and chain.body_index_at(chain.y_bounds_m[1][0]) == 0
    with pytest.raises(ModelError):
        chain.body_index_at(1.2)
    mbs.Assemble()
    p = np.asarray(mbs.GetMarkerOutput(m, exu.OutputVariableType.Position))
    assert np.allclose(p, [0.0, y_bearing, 0.0], atol=1e-12)


def test_sensor_at_stores_internally(press):
    import exudyn as exu

    mbs = exu.SystemContainer().AddSystem()
    chain = rc.add_roller_chain(mbs, press, 4, origin_m=(0.2, 0.0, 0.0))
    sensors = {out: chain.sensor_at(mbs, 0.3, out) for out in ("Acceleration", "Displacement", "Position")}
    mbs.Assemble()
    for out, s in sensors.items():
        sensor = mbs.GetSensor(s)
        assert sensor["storeInternal"] and not sensor["writeToFile"]
        assert int(sensor["bodyNumber"]) == int(chain.bodies[chain.body_index_at(0.3)])
    assert np.allclose(mbs.GetSensorValues(sensors["Position"]), [0.2, 0.3, 0.0])
    with pytest.raises(ModelError):
        chain.sensor_at(mbs, 0.3, "Force")


def test_ranges_are_global(press):
    import exudyn as exu

    mbs = exu.SystemContainer().AddSystem()
    chain = rc.add_roller_chain(mbs, press, 4, origin_m=(0.0, 0.5, 0.0))
    assert chain.body_y_range_m == pytest.approx((0.5 - 0.7215, 0.5 + 0.7215))
    assert chain.print_y_range_m == pytest.approx((0.5 - 0.65, 0.5 + 0.65))
    assert chain.bearing_y_m == pytest.approx((0.5 - 0.7615, 0.5 + 0.7615))
    assert chain.y_bounds_m[0][0] == pytest.approx(0.5 - 1.0845)
