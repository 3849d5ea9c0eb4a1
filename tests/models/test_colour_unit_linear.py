"""The linearised colour unit against the full rigid-body chain: statics, modes, print transients, bouncing.

Measured on the reference unit (N = 4, 8 nip springs, default image at 700 m/min, h = 1e-4 s):
static nip forces agree to 1.5e-11, the in-contact x-plane eigenfrequencies to 5e-10, the nip-force
histories over 0.1 s to 5.2e-7 of their peak, and the bouncing case (a1 = 4e7 N/m^2, one revolution)
loses contact in exactly the same samples (2.09 % of the time). The tolerances below leave room for
solver round-off, not for a different model.
"""

import numpy as np
import pytest

from flexmbs.app import linear as lin_
from flexmbs.app.colour_unit import prepare, print_run, unit_linear, unit_modes
from flexmbs.app.simulate import Scenario, simulate
from flexmbs.models.base import ModelError
from flexmbs.models.colour_unit import ColourUnitParams, Excitation, build_colour_unit, load_colour_unit_params, nip_forces_now_n
from flexmbs.models.colour_unit_linear import build_colour_unit_linear, coverage_variable_prestep
from flexmbs.models.contact import nip_spring_positions_m
from flexmbs.models.print_image import coverage_function, default_plate_image
from flexmbs.models.solver import solver_settings

SPEED = 700.0 / 60.0


@pytest.fixture(scope="module")
def params():
    return load_colour_unit_params()


@pytest.fixture(scope="module")
def image(params):
    return default_plate_image(float(params.unit["plate_repeat_m"]), float(params.unit["print_width_m"]))


@pytest.fixture(scope="module")
def coverage(params, image):
    y_c, dy = nip_spring_positions_m(float(params.unit["print_width_m"]), int(params.unit["nip_spring_count"]))
    return coverage_function(image, SPEED, y_c, dy)


def _transient(builder, params, coverage, end_time_s=0.1, **kw):
    model = builder(params.press, params.anilox, params.unit, excitation=Excitation(kind="image", coverage=coverage), **kw)
    prepare(model, np.asarray(coverage(0.0)))
    res = simulate(model, Scenario("print", end_time_s), solver_settings(step_s=1e-4, newton_absolute_tolerance=1e-4))
    return res.signals


@pytest.fixture(scope="module")
def transients(params, coverage):
    return {"chain": _transient(build_colour_unit, params, coverage),
            "variable": _transient(build_colour_unit_linear, params, coverage),
            "stiffness": _transient(build_colour_unit_linear, params, coverage, coverage_channel="stiffness")}


def test_sign_convention_overlap_at_rest_is_the_infeed(params):
    import exudyn as exu

    model = build_colour_unit_linear(params.press, params.anilox, params.unit)
    model.mbs.Assemble()
    model.handles["set_coverage"](np.ones(8))
    infeed, a1 = float(params.unit["nip_infeed_m"]), float(params.unit["nip_a1_n_per_m2"])
    for obj, share in zip(model.handles["nip_springs"], model.handles["nip_width_share_m"]):
        # at q = 0 the law sees d = infeed and pushes the rollers apart: connector force (tension) = -F
        assert float(model.mbs.GetObjectOutput(obj, exu.OutputVariableType.Force)) == pytest.approx(-a1 * share * infeed, rel=1e-12)
    assert model.info["n_coordinates"] == 24 and model.info["n_chain_coordinates"] == 72


@pytest.mark.parametrize("coverage0", [None, "image"])
def test_static_nip_forces_equal_the_chain(params, coverage, coverage0):
    c0 = None if coverage0 is None else np.asarray(coverage(0.0))
    forces = {}
    for name, builder in (("chain", build_colour_unit), ("linear", build_colour_unit_linear)):
        model = builder(params.press, params.anilox, params.unit)
        prepare(model, c0)
        forces[name] = nip_forces_now_n(model)
    assert forces["chain"].min() > 10.0
    np.testing.assert_allclose(forces["linear"], forces["chain"], rtol=1e-6)


def test_in_contact_eigenfrequencies_equal_the_chain(params):
    chain_modes = unit_modes(params, "contact", n_modes=60, exclude_below_hz=0.0)
    f_x = np.array([f for f, d in zip(chain_modes.freq_hz, chain_modes.direction) if d == "x"])
    z_x = np.array([z for z, d in zip(chain_modes.damping_ratio, chain_modes.direction) if d == "x"])
    lin = unit_linear(build_colour_unit_linear(params.press, params.anilox, params.unit))
    modes = lin_.eigenmodes(lin, n_modes=None, exclude_below_hz=0.0)
    k = min(12, f_x.size)
    assert k >= 10
    np.testing.assert_allclose(modes.freq_hz[:k], f_x[:k], rtol=1e-7)  # the nip-plane modes, one for one
    np.testing.assert_allclose(modes.damping_ratio[:k], z_x[:k], rtol=1e-6)
    # and every mode of the linearised unit is one of the chain's
    full = lin_.eigenmodes(unit_linear(build_colour_unit(params.press, params.anilox, params.unit)), n_modes=None,
                           exclude_below_hz=0.0)
    nearest = np.array([np.min(np.abs(full.freq_hz - f)) / f for f in modes.freq_hz])
    assert nearest.max() < 1e-7


def test_print_transient_nip_forces_equal_the_chain(transients):
    ref = transients["chain"]
    for name in ("variable", "stiffness"):
        out = transients[name]
        assert set(out) == set(ref)
        for key in ref:
            assert out[key].shape == ref[key].shape, key
        np.testing.assert_array_equal(out["time_s"], ref["time_s"])
        f, f_ref = out["nip_force_n"], ref["nip_force_n"]
        peak_rel = np.abs(f - f_ref).max() / np.abs(f_ref).max()
        assert peak_rel < 1e-5  # measured 5.2e-7; the brief asked for < 1 %
        ov = out["nip_overlap_m"] - ref["nip_overlap_m"]
        assert np.abs(ov).max() / np.abs(ref["nip_overlap_m"]).max() < 1e-5
        for r in ("press", "anilox"):
            a, a_ref = out[f"acc_{r}_m_s2"], ref[f"acc_{r}_m_s2"]
            assert np.abs(a - a_ref).max() / np.abs(a_ref).max() < 1e-3  # measured 1.6e-5 (x); y, z are 0 here
    # the two coverage channels take the same values at the same times
    np.testing.assert_array_equal(transients["variable"]["nip_force_n"], transients["stiffness"]["nip_force_n"])


def test_inline_row_index_matches_the_coverage_function(coverage):
    class Var:
        def __init__(self):
            self.v = None

        def SetValue(self, v):  # noqa: N802 - esym.Real's interface
            self.v = v

    variables = [Var() for _ in range(coverage.n_springs)]
    pre = coverage_variable_prestep(variables, coverage)
    t = 0.0
    for _ in range(3000):  # Exudyn's time: accumulated steps
        t += 1e-4
        pre(None, t)
        np.testing.assert_array_equal([v.v for v in variables], coverage(t))


def test_bouncing_case_loses_contact_in_the_same_samples(params, image):
    stiff = ColourUnitParams(params.press, params.anilox,
                             params.unit.with_values(source="test: bouncing", nip_a1_n_per_m2=4.0e7))
    one_rev = float(params.unit["plate_repeat_m"]) / SPEED
    runs = {f: print_run(stiff, image, SPEED, one_rev, formulation=f) for f in ("chain", "linearised")}
    chain, lin = runs["chain"].loss, runs["linearised"].loss
    assert chain.loss_share_any == pytest.approx(0.0209, abs=0.002)  # the chain bounces about 2 % of the time
    assert lin.loss_share_any == chain.loss_share_any
    np.testing.assert_array_equal(lin.lost, chain.lost)
    f, f_ref = (r.result.signals["nip_force_n"] for r in (runs["linearised"], runs["chain"]))
    assert np.abs(f - f_ref).max() / f_ref.max() < 1e-5
    assert runs["linearised"].stripes.stripe_count == runs["chain"].stripes.stripe_count


@pytest.mark.parametrize("exc", [Excitation(kind="pair"), Excitation(kind="hammer", roller="anilox", y_m=0.2, direction=(1.0, 0.0, 0.3))],
                         ids=["pair", "hammer"])
def test_impulse_excitations_as_generalised_forces(params, exc):
    out = {}
    for name, builder in (("chain", build_colour_unit), ("linear", build_colour_unit_linear)):
        model = builder(params.press, params.anilox, params.unit, excitation=exc)
        prepare(model)
        out[name] = simulate(model, Scenario("impulse", 0.01), solver_settings(step_s=1e-4, newton_absolute_tolerance=1e-4)).signals
    f, f_ref = out["linear"]["nip_force_n"], out["chain"]["nip_force_n"]
    assert np.ptp(f_ref) > 1.0  # the impulse moves the nip
    assert np.abs(f - f_ref).max() / f_ref.max() < 1e-6
    a, a_ref = out["linear"]["acc_anilox_m_s2"][..., 0], out["chain"]["acc_anilox_m_s2"][..., 0]
    assert np.abs(a - a_ref).max() / np.abs(a_ref).max() < 1e-5


def test_too_few_segments_for_the_nip_springs_is_one_line_error(params):
    with pytest.raises(ModelError, match="not independent"):
        build_colour_unit_linear(params.press, params.anilox, params.unit, n_segments=2)


def test_print_run_rejects_unknown_formulation(params, image):
    with pytest.raises(ModelError, match="formulation"):
        print_run(params, image, SPEED, 0.01, formulation="modal")


def test_point_vectors_fast_path_equals_the_chain(params):
    from flexmbs.models.colour_unit_linear import _chain_point_vectors

    model = build_colour_unit_linear(params.press, params.anilox, params.unit, coupled_only=False)
    for roller in model.handles["rollers"].values():
        ys = [roller.body_y_range_m[0], -0.3, 0.0, 0.123, roller.bearing_y_m[1]]
        fast_q = _chain_point_vectors(roller.chain, roller.chain_mbs, ys)
        fast_p = roller.point_vectors(ys)
        for j, y in enumerate(ys):
            for k, e in enumerate("xyz"):
                np.testing.assert_array_equal(fast_q[j, k], roller.chain_point_vector(y, e))  # exact, in q
                np.testing.assert_allclose(fast_p[j, k], roller.point_vector(model.mbs, y, e), rtol=0, atol=1e-14)


def test_chain_with_the_sparse_linear_solver_gives_the_same_print(params, coverage):
    out = {}
    for ls in ("dense", "sparse"):
        model = build_colour_unit(params.press, params.anilox, params.unit, excitation=Excitation(kind="image", coverage=coverage))
        prepare(model, np.asarray(coverage(0.0)))
        out[ls] = simulate(model, Scenario("print", 0.02),
                           solver_settings(step_s=1e-4, newton_absolute_tolerance=1e-4, linear_solver=ls)).signals["nip_force_n"]
    np.testing.assert_allclose(out["sparse"], out["dense"], rtol=1e-8, atol=1e-8 * out["dense"].max())
    with pytest.raises(ModelError, match="linear_solver"):
        solver_settings(linear_solver="superlu")
