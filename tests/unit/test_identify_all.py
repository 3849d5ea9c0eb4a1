"""The three steps as one procedure: chaining (each step's output set is the next step's input), the
contact law from several infeeds, the coupled-mode hypotheses, parallel = serial, bad input."""

import json

import numpy as np
import pytest

from flexmbs.app.cli import main
from flexmbs.app.identify import (HYPOTHESES, IdentifyError, identify_all, identify_step, params_digest, with_values)
from flexmbs.app.virtual_experiment import (DEFAULT_INFEEDS_M, DEFAULT_TRUTH, INFEED_TRUTH, NoiseModel, infeed_name,
                                            synthesize, synthesize_all)
from flexmbs.models.colour_unit import load_colour_unit_params
from flexmbs.models.parameters import load_parameter_set

CONTACT_F = np.arange(60.0, 300.1, 2.0)


@pytest.fixture(scope="module")
def params():
    return load_colour_unit_params()


def test_step_all_chains_the_steps(tmp_path, capsys):
    ve, out = tmp_path / "ve", tmp_path / "id"
    assert main(["synth", "--step", "all", "--n-segments", "4", "--noise", "0", "--noise-floor", "0",
                 "--infeeds-um", "none", "--out", str(ve)]) == 0
    assert main(["identify", "--step", "all", "--measured", str(ve), "--seed", "2", "--population", "8",
                 "--generations", "3", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "free -> installed -> installed_z -> contact" in text and "better hypothesis: A" in text
    res = json.loads((out / "identification.json").read_text())
    chain = res["chain"]
    assert [c["step"] for c in chain] == ["free", "installed", "installed_z", "contact"]
    assert chain[0]["input_params_sha256"] == params_digest(load_colour_unit_params())
    for prev, nxt in zip(chain, chain[1:]):
        assert nxt["input_from"] == prev["step"]
        assert nxt["input_params_sha256"] == prev["output_params_sha256"]  # each step starts from the previous result
        run = json.loads((out / nxt["step"] / "run.json").read_text())
        assert run["input_params_sha256"] == prev["output_params_sha256"]
    assert "a2, a3 not identified" in res["skipped"]["contact_infeeds"]
    # the final sets carry every step's values with the source of the step that fitted them
    press = load_parameter_set(out / "identified_all_press.toml")
    unit = load_parameter_set(out / "identified_all_unit.toml")
    by_step = {c["step"]: c["run_id"] for c in chain}
    assert press.param("youngs_modulus_pa").source == f"identified: {by_step['free']}"
    assert unit.param("press_bearing_stiffness_x_n_per_m").source == f"identified: {by_step['installed']}"
    assert unit.param("press_bearing_damping_z_n_s_per_m").source == f"identified: {by_step['installed_z']}"
    assert unit.param("nip_a1_n_per_m2").source == f"identified: {by_step['contact']}"
    for row in res["final_vs_true"]:
        assert abs(row["error_pct"]) < 1.0, row  # noise-free, same family
    assert {r["hypothesis"] for r in res["hypotheses"]} == {"free fit", "A", "B"}
    assert (out / ".flexmbs-output").exists() and (out / "frf_overlay_installed_z.png").exists()
    # the same folder again: every step resumes from its finished checkpoint, same result
    assert main(["identify", "--step", "all", "--measured", str(ve), "--seed", "2", "--population", "8",
                 "--generations", "3", "--out", str(out)]) == 0
    again = json.loads((out / "identification.json").read_text())
    assert again["final_vs_true"] == res["final_vs_true"]
    capsys.readouterr()
    assert main(["identify", "--step", "all", "--measured", str(ve), "--seed", "3", "--out", str(out)]) == 2
    assert "holds another identification" in capsys.readouterr().err


def test_contact_law_from_several_infeeds(params, tmp_path):
    truth = DEFAULT_TRUTH["contact"] | INFEED_TRUTH
    start = with_values(params, DEFAULT_TRUTH["installed"] | DEFAULT_TRUTH["free"], "earlier steps")
    ve = {infeed_name(d): synthesize(params, "contact", DEFAULT_TRUTH["free"] | DEFAULT_TRUTH["installed"] | truth, n_segments=4,
                                     freq_hz=CONTACT_F, noise=NoiseModel(0.0, 0.0), infeed_m=d) for d in DEFAULT_INFEEDS_M}
    meas = {"contact": ve[infeed_name(50e-6)], "contact_infeeds": list(ve.values())}
    res = identify_all(meas, start, tmp_path, seed=1, population=10, generations=4, hypotheses=False,
                       steps=("contact", "contact_infeeds"), polish_maxfev=150)
    one = {r["parameter"]: r for r in res.steps["contact"].recovered_vs_true()}
    assert abs(one["bearing_stiffening_factor"]["error_pct"]) < 1.0
    assert one["nip_a1_n_per_m2"]["error_pct"] > 20.0  # one preload: a1 is the tangent stiffness, not a1
    for row in res.steps["contact_infeeds"].recovered_vs_true():
        assert abs(row["error_pct"]) < 1.0, row
    assert res.steps["contact_infeeds"].info["infeeds_m"] == list(DEFAULT_INFEEDS_M)
    assert len(res.steps["contact_infeeds"].drive_frfs) == 3


def test_hypotheses_tell_soft_contact_from_stiffened_bearings(params, tmp_path):
    truth = {"nip_a1_n_per_m2": 2.2e7, "bearing_stiffening_factor": 1.0}  # hypothesis B is the truth
    ms = synthesize(params, "contact", truth, n_segments=4, freq_hz=CONTACT_F, noise=NoiseModel(0.0, 0.0))
    res = identify_all({"contact": ms}, params, tmp_path, seed=0, population=8, generations=3, steps=("contact",))
    assert res.better_hypothesis == "B"
    rows = {r["hypothesis"]: r for r in res.hypothesis_table()}
    assert rows["B"]["objective"] < 1e-8 < rows["A"]["objective"]
    assert rows["B"]["nip_a1_n_per_m2"] == pytest.approx(2.2e7, rel=0.01)
    assert res.hypotheses["A"].params.unit["bearing_stiffening_factor"] == HYPOTHESES["A"]


def test_parallel_evaluations_equal_serial(params, tmp_path):
    ms = synthesize(params, "installed", n_segments=4, freq_hz=np.arange(40.0, 300.1, 2.0), noise=NoiseModel(0.02, 0.005, 1))
    kw = dict(seed=4, population=10, generations=3, polish_maxfev=20)
    a = identify_step(ms, "installed", params, tmp_path / "serial", **kw)
    b = identify_step(ms, "installed", params, tmp_path / "pool", workers=2, **kw)
    assert a.values == b.values and a.run_id == b.run_id
    assert (tmp_path / "serial" / "evaluations.csv").read_text() == (tmp_path / "pool" / "evaluations.csv").read_text()


def test_procedure_bad_input(params, tmp_path):
    ve = synthesize_all(params, n_segments=4, noise=NoiseModel(0.0, 0.0), infeeds_m=(25e-6, 50e-6))
    with pytest.raises(IdentifyError, match="not part of the procedure"):
        identify_all({"free": ve["free"]}, params, tmp_path / "a", steps=("bogus",))
    with pytest.raises(IdentifyError, match="no measurement"):
        identify_all({"free": ve["free"]}, params, tmp_path / "b", steps=("contact",))
    with pytest.raises(IdentifyError, match="same infeed"):
        identify_step([ve[infeed_name(25e-6)]] * 2, "contact_infeeds", params, tmp_path / "c")
    with pytest.raises(IdentifyError, match=">= 3 infeeds"):
        identify_step([ve[infeed_name(25e-6)], ve[infeed_name(50e-6)]], "contact_infeeds", params, tmp_path / "d")
    with pytest.raises(IdentifyError, match="one measurement per infeed"):
        identify_step(ve["contact"], "contact_infeeds", params, tmp_path / "e")
    assert not any((tmp_path / x).exists() for x in "abcde")
