"""The bounce map in quick mode (3 x 3 grid on the default process pool): files, bounce-free region, resume."""

import csv
import json

import numpy as np
import pytest

from flexmbs.studies import bounce_map as study


@pytest.fixture(scope="module")
def quick_map(tmp_path_factory):
    out = tmp_path_factory.mktemp("bounce_map")
    return out, study.run(out, quick=True)


def test_quick_map_writes_grid_lines_and_figure(quick_map):
    out, res = quick_map
    assert res.parameter == "nip_a1_n_per_m2" and res.loss_share.shape == res.margin_min.shape == (3, 3)
    assert np.isfinite(res.loss_share).all() and np.isfinite(res.margin_min).all()
    with open(out / "bounce_map.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 9 and all(r["error"] == "" for r in rows)
    assert (out / "bounce_map.png").stat().st_size > 5000 and (out / "bounce_map.pdf").is_file()
    for item in res.report_items():
        assert (out / item.path).is_file()
    assert len(list((out / "sweep_bounce" / "cases").glob("*.json"))) == 9
    s = json.loads((out / "bounce_map.json").read_text())
    assert "bounce-free" in s["note"] and s["provenance"]["exudyn_version"]


def test_soft_contact_is_bounce_free_and_stiff_contact_bounces(quick_map):
    _, res = quick_map
    free = res.bounce_free
    assert free[0].all()  # a1 = 2e6 N/m^2: no loss at 100...700 m/min
    assert not free[-1].all()  # a1 = 4e7 N/m^2: contact lost (the bouncing study's onset)
    assert ((res.loss_share == 0) == free).all()
    assert (res.margin_min[free] > 0).all() and (res.margin_min[~free] == pytest.approx(0.0, abs=1e-12))


def test_resonance_lines_follow_the_in_contact_modes_per_value(quick_map):
    _, res = quick_map
    per_value = res.summary["per_value"]
    f_sym = [pv["symmetric_x_modes_hz"][0] for pv in per_value]
    assert f_sym[0] < f_sym[1] < f_sym[2]  # stiffer contact, higher in-contact mode
    for r in res.resonances:
        assert r["speed_m_per_min"] == pytest.approx(60.0 * r["mode_hz"] * 0.5 / r["k"])
        assert 100.0 - 150.0 <= r["speed_m_per_min"] <= 700.0 + 150.0  # within the map's cells
    assert {r["value"] for r in res.resonances} == set(res.values)


def test_rerun_resumes_from_the_case_files(quick_map):
    out, res = quick_map
    again = study.run(out, quick=True, executor="serial")
    assert again.summary["cases_computed_now"] == 0 and res.summary["cases_computed_now"] == 9 + 3
    np.testing.assert_array_equal(again.loss_share, res.loss_share)


def test_unknown_parameter_is_refused(tmp_path):
    from flexmbs.models.parameters import ParameterError

    with pytest.raises(ParameterError, match="not allowed"):
        study.run(tmp_path, quick=True, parameter="bearing")
