"""Load-dependent bearing stiffness in the static preload (``bearing_load_exponent``)."""

import math

import numpy as np
import pytest

from flexmbs.app.colour_unit import prepare, unit_model, unit_modes
from flexmbs.models.base import ModelError
from flexmbs.models.bearings import GRAVITY_M_PER_S2, load_scaled_stiffness
from flexmbs.models.colour_unit import load_colour_unit_params, nip_forces_now_n

BALL = 1.0 / 3.0


def _params(**unit):
    p = load_colour_unit_params()
    return type(p)(p.press, p.anilox, p.unit.with_values(source="test", **unit))


def test_load_scaling_touches_radial_and_tilt_terms_only():
    k6 = np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    k = load_scaled_stiffness(k6, 8.0, BALL)
    np.testing.assert_allclose(np.diag(k), [2.0, 2.0, 6.0, 8.0, 5.0, 12.0])
    np.testing.assert_array_equal(load_scaled_stiffness(k6, 8.0, 0.0), k6)


def test_preload_is_a_fixed_point_of_load_and_stiffness_and_bearings_carry_the_nip():
    import exudyn as exu

    p = _params(bearing_load_exponent=BALL, nip_a1_n_per_m2=4.0e7, nip_infeed_m=2.0e-4)
    model = unit_model(p, "contact")
    prepare(model)
    pre = model.info["bearing_preload"]
    mbs = model.mbs
    nip = float(np.sum(nip_forces_now_n(model)))
    fx_press = 0.0
    for rec, ratio, scale in zip(model.handles["bearing_records"], pre["load_ratio"], pre["stiffness_scale"]):
        f = np.asarray(mbs.GetObjectOutput(rec["object"], exu.OutputVariableType.ForceLocal))
        load = math.hypot(f[0], f[2] + rec["weight_n"])
        assert load / rec["weight_n"] == pytest.approx(ratio, rel=1e-8)  # the load the stiffness was set for
        assert scale == pytest.approx(ratio ** BALL, rel=1e-12)
        k_now = np.asarray(mbs.GetObject(rec["object"])["stiffness"])
        np.testing.assert_allclose(np.diag(k_now), np.diag(load_scaled_stiffness(rec["k6"], ratio, BALL)))
        if rec["roller"] == "press":
            fx_press += f[0]
        assert rec["weight_n"] == pytest.approx(model.handles["rollers"][rec["roller"]].mass_kg * GRAVITY_M_PER_S2 / 2)
    # static equilibrium of the press cylinder: its two bearings carry the whole nip force (x)
    assert abs(fx_press) == pytest.approx(nip, rel=1e-6)
    assert min(pre["load_ratio"]) > 1.0  # the nip adds to the weight load: the bearings stiffen


def test_stiffened_bearings_make_the_coupled_modes_depend_on_the_infeed():
    """Linear contact law: with constant bearings the modes do not move with the infeed; with a ball-bearing law
    they rise (the nip load stiffens the bearings), the seed's proposed mechanism, measured here."""
    def in_phase(p_exp, infeed):
        tab = unit_modes(_params(bearing_load_exponent=p_exp, nip_a1_n_per_m2=4.0e7, nip_infeed_m=infeed), "contact",
                         n_modes=8)
        return next(r["freq_hz"] for r in tab.rows("x") if r["phase"] == "in-phase" and r["symmetry"] == "symmetric")

    f_const = [in_phase(0.0, d) for d in (5e-5, 2e-4)]
    f_ball = [in_phase(BALL, d) for d in (5e-5, 2e-4)]
    assert f_const[1] == pytest.approx(f_const[0], rel=1e-9)
    assert f_ball[1] > f_ball[0] * (1 + 1e-3)
    assert f_ball[0] > f_const[0]


def test_linearised_formulation_refuses_the_load_law():
    from flexmbs.models.colour_unit_linear import build_colour_unit_linear

    p = _params(bearing_load_exponent=BALL)
    model = build_colour_unit_linear(p.press, p.anilox, p.unit)
    with pytest.raises(ModelError, match="formulation 'chain'"):
        prepare(model)
