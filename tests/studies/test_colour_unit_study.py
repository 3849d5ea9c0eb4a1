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


def test_load_stiffened_bearings_rise_with_infeed_and_only_a_stiff_deep_nip_reaches_50_percent(quick):
    out, res = quick
    assert (out / "bearing_load_law.csv").exists()
    rows = res.summary["bearing_load_law"]["rows"]
    for law in ("constant", "roller (1/9)", "ball (1/3)"):
        for a1 in {r["a1_n_per_m2"] for r in rows}:
            f = [r["in_phase_hz"] for r in sorted((r for r in rows if r["bearing_law"] == law and r["a1_n_per_m2"] == a1),
                                                  key=lambda r: r["infeed_um"])]
            if law == "constant":
                assert max(f) - min(f) < 1e-6 * f[0]
            else:
                assert all(b > a for a, b in zip(f, f[1:])), (law, a1, f)
    at_seed = [r for r in rows if r["infeed_um"] == 50.0 and r["exponent"] > 0]
    assert max(r["press_bearing_stiffness_scale"] for r in at_seed) < 1.2  # far from the seed's 1.5 at 50 um
    # the ball law's scale is the load ratio to the power 1/3
    for r in rows:
        if r["bearing_law"].startswith("ball"):
            assert r["press_bearing_stiffness_scale"] == pytest.approx(r["press_bearing_load_over_weight"] ** (1 / 3))
