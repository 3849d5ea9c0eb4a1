"""The arm study in quick mode: every artefact the study promises, with real numbers."""

import csv
import json
import math

import pytest

from flexmbs.studies import arm_rigid_vs_flexible as study


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("arm_quick")
    return out, study.run(out, quick=True)


def test_quick_study_writes_metrics_claims_and_figures(quick_run):
    out, res = quick_run
    m = json.loads((out / "metrics.json").read_text())
    for key in ("rise_time_s", "spectrum_peak_hz", "linear_modes"):
        assert key in m["rigid"]
    for key in ("tip_deviation_peak_m", "rms_u_m", "settling_time_ringing_s", "peak_angular_error_deg",
                "spectrum_peaks_u_hz", "premise_rms_u", "premise_spectrum", "premise_rise_time"):
        assert key in m["flexible"]
    eig = m["eigenfrequencies"]["clamped_free_1_mode"]
    assert eig["arm_joints_free_hz"][0] > eig["arm_joints_locked_hz"][0] > 0
    assert eig["link1"]["cantilever_eb_in_plane_hz"][0] == pytest.approx(128.8, rel=2e-3)
    for name in ("joint_angles", "spectrum", "freq_vs_e", "rms_vs_mass", "tip_displacement"):
        assert (out / f"{name}.png").stat().st_size > 1000
        assert (out / f"{name}.pdf").is_file()
    for item in res.report_items():
        assert (out / item.path).is_file()


def test_claims_table_lists_every_seed_number_with_ours(quick_run):
    out, _ = quick_run
    with open(out / "claims.csv", newline="") as fh:
        rows = {r["claim"]: r for r in csv.DictReader(fh)}
    assert set(rows) == set(study.load_claims())
    for key, r in rows.items():
        assert r["flexmbs"] != "n/a", key  # every claim has our number beside it
        assert r["verdict"].split(";")[0] in ("consistent", "inconsistent"), key
    # Facts that follow from first principles (REFERENCE.md), whatever the settings:
    assert float(rows["peak1_hz"]["flexmbs"]) > 100.0  # no 17.6 Hz link mode
    assert rows["peak1_hz"]["verdict"].startswith("inconsistent")
    assert float(rows["f1_change_at_minus30pct_e_pct"]["flexmbs"]) == pytest.approx(100 * (math.sqrt(0.7) - 1), abs=0.3)
    assert float(rows["rise_time_rigid_s"]["flexmbs"]) > 0


def test_convergence_reports_percent_changes(quick_run):
    out, res = quick_run
    labels = [r["change"] for r in res.convergence]
    assert any("tolerance" in l for l in labels) and any("step" in l for l in labels) and any("modes" in l for l in labels)
    tol_row = next(r for r in res.convergence if "tolerance" in r["change"])
    assert abs(tol_row["rms_u_m [%]"]) < 5.0  # Newton tolerance is not what limits accuracy


@pytest.mark.slow
def test_full_study_runs(tmp_path):
    res = study.run(tmp_path, quick=False)
    assert any("mesh" in r["change"] for r in res.convergence)
    assert len(res.metrics["sweeps"]["e_scale"]) == 7
