"""Colour unit: the static preload balances the nip against the bearings, and the law holds in the assembly."""

import numpy as np
import pytest

from flexmbs.app.colour_unit import prepare
from flexmbs.models.colour_unit import build_colour_unit, load_colour_unit_params, nip_forces_now_n


@pytest.fixture(scope="module")
def preloaded():
    p = load_colour_unit_params()
    model = build_colour_unit(p.press, p.anilox, p.unit)
    prepare(model, np.ones(int(p.unit["nip_spring_count"])))
    return p, model


def _q(model):
    return np.asarray(model.mbs.systemData.GetODE2Coordinates())


def test_nip_forces_follow_the_law_at_the_static_overlap(preloaded):
    p, model = preloaded
    q = _q(model)
    chains = model.handles["rollers"]
    infeed = float(p.unit["nip_infeed_m"])
    a1 = float(p.unit["nip_a1_n_per_m2"])
    forces = nip_forces_now_n(model)
    for i, (y, share) in enumerate(zip(model.handles["nip_y_m"], model.handles["nip_width_share_m"])):
        sep = chains["anilox"].point_vector(model.mbs, y, "x") @ q - chains["press"].point_vector(model.mbs, y, "x") @ q
        overlap = infeed - sep
        assert 0.0 < overlap < infeed  # the bearings give way: less than the infeed, still in contact
        assert forces[i] == pytest.approx(a1 * share * overlap, rel=1e-6)


def test_static_nip_force_is_carried_by_the_press_bearings(preloaded):
    p, model = preloaded
    q = _q(model)
    press = model.handles["rollers"]["press"]
    k_x = float(p.unit["press_bearing_stiffness_x_n_per_m"]) * float(p.unit["bearing_stiffening_factor"])
    bearing_force = sum(-k_x * (press.point_vector(model.mbs, y, "x") @ q) for y in press.bearing_y_m)
    total_nip = float(np.sum(nip_forces_now_n(model)))
    assert total_nip > 100.0  # a real preload: the check is not vacuous
    assert bearing_force == pytest.approx(total_nip, rel=1e-6)


def test_without_contact_the_static_state_is_the_reference():
    p = load_colour_unit_params()
    model = build_colour_unit(p.press, p.anilox, p.unit, contact=False)
    prepare(model)
    assert np.max(np.abs(_q(model))) == 0.0
