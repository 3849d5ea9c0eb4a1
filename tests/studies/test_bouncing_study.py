"""The bouncing study in quick mode: loss vs speed, resonance speeds, and a found onset."""

import json

import pytest

from flexmbs.studies import bouncing as study


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("bounce_quick")
    return out, study.run(out, quick=True)


def test_speed_sweep_reports_loss_and_margin(quick):
    out, res = quick
    s = json.loads((out / "bouncing.json").read_text())
    assert [r["speed_m_per_min"] for r in res.rows] == [100.0, 400.0, 700.0]
    for r in res.rows:
        assert 0.0 <= r["loss_share"] <= 1.0
        assert r["loss_share"] > 0 or r["margin_min"] > 0  # no loss means a positive margin
    for v in s["resonance_speeds"]:  # v_k = 60 f U / k
        assert v["speed_m_per_min"] == pytest.approx(60 * v["mode_hz"] * 0.5 / v["k"], rel=1e-9)
    assert (out / "loss_vs_speed.png").is_file() and (out / "print_max_speed.png").is_file()


def test_linear_law_margin_independent_of_infeed(quick):
    _, res = quick
    chk = res.summary["infeed_check"]
    assert chk["margin"] == pytest.approx(chk["margin_default_infeed"], rel=1e-3)


def test_onset_search_finds_bouncing_and_draws_the_print(quick):
    out, res = quick
    lost = [r for r in res.onset if r["loss_share"] > 0]
    assert lost, "the stiff-contact corner of the plausible range bounces at 700 m/min"
    for r in lost:
        assert r["margin_min"] == 0.0 and r["stripe_count"] >= 1 and r["image_area_lost_share"] > 0
    assert (out / "print_onset.png").is_file()
