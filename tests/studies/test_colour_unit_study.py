"""The colour-unit study in quick mode: modes beside the seed, the 138 Hz map, and the verdict."""

import json

import pytest

from flexmbs.studies import colour_unit as study


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("cu_quick")
    return out, study.run(out, quick=True)


def test_installed_modes_near_the_seed_without_tuning(quick):
    out, res = quick
    s = json.loads((out / "colour_unit.json").read_text())
    # Assumed bearing stiffness (orders of magnitude), not tuned: within 5 % of the seed's 103 / 133 Hz.
    assert s["installed"]["press"]["chain_x_hz"][0] == pytest.approx(103.0, rel=0.05)
    assert s["installed"]["anilox"]["chain_x_hz"][0] == pytest.approx(133.0, rel=0.05)
    # The chain (N = 4) against the Timoshenko FE on the same springs: within 2 %.
    for r in ("press", "anilox"):
        e = s["installed"][r]
        assert e["chain_x_hz"][0] == pytest.approx(e["timoshenko_x_hz"][0], rel=0.02)


def test_coupled_modes_bracket_and_rise_with_contact_stiffness(quick):
    _, res = quick
    s = res.summary
    f_p, f_a = s["installed"]["press"]["chain_x_hz"][0], s["installed"]["anilox"]["chain_x_hz"][0]
    for fac in (1.0,):
        rows = [r for r in res.sweep if r["bearing_stiffening"] == fac]
        for r in rows:
            assert f_p <= r["in_phase_hz"] <= f_a  # in-phase between the single-roller modes
            assert r["anti_phase_hz"] > r["in_phase_hz"]
        anti = [r["anti_phase_hz"] for r in rows]
        assert all(b >= a for a, b in zip(anti, anti[1:]))  # rises with a1


def test_linear_coupled_modes_do_not_move_with_infeed(quick):
    _, res = quick
    assert res.summary["infeed_check"]["max_relative_change"] < 1e-4
    assert "measurement would have to show" in res.summary["verdict"]
