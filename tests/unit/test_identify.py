"""FRF identification: recovery on same-family synthetic data, determinism, resume, bad input."""

import json

import numpy as np
import pytest

from flexmbs.app.identify import FitParameter, IdentifyError, identify_step, parse_fit, write_identification
from flexmbs.app.measurements import MeasurementError, read_uff
from flexmbs.app.virtual_experiment import DEFAULT_TRUTH, NoiseModel, synthesize, write_virtual_experiment
from flexmbs.models.colour_unit import load_colour_unit_params
from flexmbs.models.parameters import ParameterError, load_parameter_set

FREQ = {"free": np.arange(100.0, 500.1, 2.0), "installed": np.arange(40.0, 300.1, 1.0), "contact": np.arange(60.0, 300.1, 1.0)}


@pytest.fixture(scope="module")
def params():
    return load_colour_unit_params()


def _measured(params, step, noise=NoiseModel(0.0, 0.0)):
    return synthesize(params, step, n_segments=4, freq_hz=FREQ[step], noise=noise)


@pytest.mark.parametrize("step", ["installed", "free", "contact"])
def test_recovers_hidden_parameters_noise_free(params, step, tmp_path):
    res = identify_step(_measured(params, step), step, params, tmp_path / "run", seed=2, population=12, generations=6)
    for row in res.recovered_vs_true():
        assert row["true"] == DEFAULT_TRUTH[step][row["parameter"]]
        assert abs(row["error_pct"]) < 1.0, row
    assert res.objective < 1e-8
    # the verification points (not fitted) agree too
    pts = [p for p in res.verification["points"] if not p["drive_point"]]
    assert pts and min(p["frac"] for p in pts) > 0.999


def test_noisy_same_family_within_5_pct(params, tmp_path):
    ms = _measured(params, "installed", NoiseModel(0.02, 0.005, seed=4))
    res = identify_step(ms, "installed", params, tmp_path / "run", seed=1, population=12, generations=6)
    assert all(abs(r["error_pct"]) < 5.0 for r in res.recovered_vs_true())


def test_same_seed_same_result(params, tmp_path):
    ms = _measured(params, "installed")
    a = identify_step(ms, "installed", params, tmp_path / "a", seed=5, population=8, generations=3)
    b = identify_step(ms, "installed", params, tmp_path / "b", seed=5, population=8, generations=3)
    assert a.values == b.values and a.run_id == b.run_id
    assert (tmp_path / "a" / "evaluations.csv").read_text() == (tmp_path / "b" / "evaluations.csv").read_text()


def test_resume_does_not_repeat_finished_generations(params, tmp_path):
    ms = _measured(params, "installed")
    kw = dict(seed=3, population=8, generations=4, n_elite=2)
    full = identify_step(ms, "installed", params, tmp_path / "full", **kw)

    class Killed(Exception):
        pass

    def kill_after_1(gen, best):
        if gen == 1:
            raise Killed

    with pytest.raises(Killed):
        identify_step(ms, "installed", params, tmp_path / "run", callback=kill_after_1, **kw)
    assert json.loads((tmp_path / "run" / "checkpoint.json").read_text())["generation"] == 1
    assert not (tmp_path / "run" / ".flexmbs-output").exists()
    seen = []
    res = identify_step(ms, "installed", params, tmp_path / "run", callback=lambda g, f: seen.append(g), **kw)
    assert seen == [2, 3] and res.info["resumed_from_generation"] == 2
    n_polish = res.n_evaluated_this_run - 2 * (8 - 2)
    assert n_polish == full.n_evaluations - (8 + 3 * 6)  # only generations 2, 3 (+ the polish) evaluated again
    assert res.values == full.values
    rows = (tmp_path / "run" / "evaluations.csv").read_text().splitlines()[1:]
    ga = [(r.split(",")[1], r.split(",")[2]) for r in rows if r.startswith("ga,")]
    assert len(ga) == len(set(ga)) == 8 + 3 * 6


def test_identified_parameter_set_loads(params, tmp_path):
    res = identify_step(_measured(params, "installed"), "installed", params, tmp_path / "run", seed=1, population=8,
                        generations=2)
    files = write_identification(res, tmp_path / "run")
    pset = load_parameter_set(tmp_path / "run" / files["parameters"]["unit"])
    p = pset.param("press_bearing_stiffness_x_n_per_m")
    assert p.source == f"identified: {res.run_id}" and p.value == res.values["press_bearing_stiffness_x_n_per_m"]
    assert pset.param("nip_a1_n_per_m2").source.startswith("assumed")


def test_bad_input_one_line(params, tmp_path):
    ms = _measured(params, "installed")
    with pytest.raises(IdentifyError, match="lower < upper"):
        identify_step(ms, "installed", params, tmp_path / "r1", fit=[FitParameter("press_bearing_stiffness_x_n_per_m", 2e8, 1e7)])
    with pytest.raises(ParameterError, match="closest valid names: press_bearing_stiffness_x_n_per_m"):
        parse_fit(["press_bearing_stifness_x_n_per_m=1e7:1e8"], params)
    with pytest.raises(MeasurementError, match="points in the band"):
        identify_step(ms, "installed", params, tmp_path / "r2", band_hz=(500.0, 900.0))
    assert not (tmp_path / "r1").exists() and not (tmp_path / "r2").exists()
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "x.txt").write_text("mine")
    with pytest.raises(IdentifyError, match="not an identification run folder"):
        identify_step(ms, "installed", params, tmp_path / "other", population=4, generations=1)


def test_virtual_experiment_file_is_labelled_synthetic(params, tmp_path):
    ms = synthesize(params, "installed", n_segments=4, freq_hz=FREQ["installed"])
    write_virtual_experiment(tmp_path, {"installed": ms})
    back = read_uff(tmp_path / "installed.uff")
    assert back.synthetic and back.metadata["truth"] == DEFAULT_TRUTH["installed"]
    assert all(h.label.startswith("SYNTHETIC") for h in back.frfs)
    assert "SYNTHETIC" in (tmp_path / "installed.uff").read_text()[:400]
    # installed: one drive point per direction (x and z bearings are identified apart), both at node 5
    assert sorted(h.response_direction for h in back.drive_points()) == ["+x", "+z"]
    assert all(h.response_node == 5 for h in back.drive_points())


def test_timoshenko_frf_peak_matches_its_modes(params):
    from flexmbs.models.roller_geometry import RollerGeometry
    from flexmbs.models.timoshenko_fe import roller_beam_modes
    from flexmbs.models.timoshenko_frf import roller_beam_frf

    geo = RollerGeometry.from_params(params.press)
    springs = (3.0e7, 1.0e5)
    f1 = roller_beam_modes(geo, 1, bearing_springs=springs).frequencies_hz[0]
    f = np.linspace(0.98 * f1, 1.02 * f1, 161)
    h = roller_beam_frf(geo, f, 0.0, [0.0], bearing_springs=springs, bearing_damping=(50.0, 0.0), kind="receptance")[0]
    assert f[np.argmax(np.abs(h))] == pytest.approx(f1, rel=1e-3)


def test_outer_body_inertia_is_recovered_by_the_optional_free_inertia_step(params, tmp_path):
    """Seed 000 changed the outer bodies' inertia by about 15 % in its free-free step: a truth with +15 %
    (same model family, 2 % noise) is recovered with beta and E by the ``free_inertia`` step.
    Measured over noise seeds 0, 1, 2: inertia +1.0 / -0.4 / +0.5 %, beta within 0.7 %, E within 0.05 %."""
    truth = {**DEFAULT_TRUTH["free"], "press.outer_body_inertia_scale": 1.15}
    ms = synthesize(params, "free", truth=truth, n_segments=4, freq_hz=FREQ["free"], noise=NoiseModel(0.02, 0.005, seed=1))
    res = identify_step(ms, "free_inertia", params, tmp_path / "run", seed=2, population=24, generations=12)
    rows = {r["parameter"]: r for r in res.recovered_vs_true()}
    assert rows["press.outer_body_inertia_scale"]["true"] == 1.15
    for row in rows.values():
        assert abs(row["error_pct"]) < 3.0, row
    # A weak parameter: +15 % on the outer bodies' rotary inertia lowers the free-free modes by only 0.44 % (1st)
    # and 0.11 % (2nd), and E moves both alike, so only their difference tells the two apart.
    from flexmbs.app.colour_unit import unit_modes
    from flexmbs.app.identify import with_values

    f = [unit_modes(with_values(params, {"press.outer_body_inertia_scale": s}, "test"), "free", n_modes=4).bending("x")[:2]
         for s in (1.0, 1.15)]
    shift = [1.0 - f[1][i] / f[0][i] for i in range(2)]
    assert 0.0 < shift[1] < shift[0] < 0.01, shift
