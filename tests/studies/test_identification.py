"""The identification study in quick mode: files, recovered vs true, identifiability, hypotheses, model-form error."""

import csv
import json

import pytest

from flexmbs.app.cli import DEFAULT_REPORT_STUDIES, discover_studies
from flexmbs.studies import identification as study


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("identification")
    return out, study.run(out, quick=True)


def test_quick_study_files_and_registration(quick):
    out, res = quick
    assert "identification" in discover_studies() and "identification" in DEFAULT_REPORT_STUDIES
    for item in res.report_items():
        assert item.kind == "text" or (out / item.path).is_file(), item
    paths = {i.path for i in res.report_items()}
    assert {"recovered_vs_true.csv", "frf_overlays.png", "identifiability.png", "model_form.csv", "hypotheses.csv"} <= paths
    assert (out / "virtual_experiment" / "installed.uff").is_file()
    assert "SYNTHETIC" in (out / "virtual_experiment" / "installed.uff").read_text()[:400]
    s = json.loads((out / "identification_study.json").read_text())
    assert s["quick"] and s["provenance"]["exudyn_version"]


def test_recovered_vs_true_within_5_pct_for_the_identifiable(quick):
    _, res = quick
    weak = {(r["step"], r["parameter"]) for r in res.identifiability if r["weak"]}
    finals = res.main.final_vs_true()
    assert {r["parameter"] for r in finals} >= {"press.youngs_modulus_pa", "press_bearing_stiffness_z_n_per_m",
                                                "bearing_stiffening_factor", "nip_a3_n_per_m4"}
    for r in finals:
        if (r["step"], r["parameter"]) not in weak:
            assert abs(r["error_pct"]) < 5.0, r
    # shown plainly: the higher-order contact terms are the weak ones from the drive point
    assert ("contact_infeeds", "nip_a3_n_per_m4") in weak and ("installed", "press_bearing_stiffness_x_n_per_m") not in weak
    with open(res.out_dir / "recovered_vs_true.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert any("tangent" in r["note"] for r in rows)


def test_hypotheses_and_model_form(quick):
    _, res = quick
    assert res.summary["better_hypothesis"] == "A"  # truth: stiffening 1.3, closer to A's 1.5 than to B's 1.0
    mf = {(r["step"], r["parameter"]): r for r in res.model_form if r["truth"] == "chain N = 16"}
    for key in [("installed", "press_bearing_stiffness_x_n_per_m"), ("installed_z", "press_bearing_stiffness_z_n_per_m"),
                ("contact", "nip_a1_n_per_m2")]:
        assert abs(mf[key]["error_pct"]) < 5.0, mf[key]  # shared physical stiffnesses survive the model-form error
        assert mf[key]["drive_peak_freq_error_pct"] is not None
    assert abs(mf[("free", "press.chain_damping_beta_s")]["error_pct"]) > 20.0  # the damping does not
    assert "model-form" in res.summary["model_form_note"]
