"""Strict loading of parameter sets: every error is one line naming file and key."""

import math
from pathlib import Path

import pytest

from flexmbs.models.parameters import ParameterError, load_parameter_set, parse_overrides

SEED001 = {
    # REFERENCE.md table of seed 001: the packaged set must hold every number.
    "density_kg_per_m3": 4430.0,
    "youngs_modulus_pa": 110e9,
    "poisson_ratio": 0.33,
    "link1_length_m": 0.25,
    "link2_length_m": 0.20,
    "section_long_side_m": 0.015,
    "section_short_side_m": 0.010,
    "section_area_stated_m2": 1.5e-4,
    "link1_mass_stated_kg": 0.166,
    "link2_mass_stated_kg": 0.133,
    "joint_damping_n_m_s_per_rad": 0.02,
    "torque1_amplitude_n_m": 0.25,
    "torque2_amplitude_n_m": 0.15,
    "torque_omega_rad_s": 12.0,
    "torque_off_time_s": 3.0,
    "end_time_s": 5.0,
    "gravity_m_per_s2": 9.81,
    "solver_relative_tolerance": 1e-6,
    "solver_absolute_tolerance": 1e-8,
    "solver_check_relative_tolerance": 1e-7,
    "metric_window_start_s": 2.0,
    "metric_window_end_s": 3.0,
    "settling_band": 0.05,
    "rise_fraction": 0.95,
    "fft_window_s": 1.0,
}


def test_packaged_arm_set_holds_every_seed_number():
    p = load_parameter_set("arm_ti6al4v")
    for key, value in SEED001.items():
        assert p[key] == pytest.approx(value, rel=1e-12), key
        assert p.param(key).unit and p.param(key).source.startswith("seed 001")
    assert p["modal_damping_ratios"] == (0.020, 0.015, 0.012)


def test_stated_masses_and_area_agree_with_rho_a_l():
    """The seed's masses are rho*A*L to the 3 digits it prints (0.166125, 0.1329 kg)."""
    p = load_parameter_set("arm_ti6al4v")
    area = p["section_long_side_m"] * p["section_short_side_m"]
    assert area == pytest.approx(p["section_area_stated_m2"], rel=1e-12)
    for i in (1, 2):
        m = p["density_kg_per_m3"] * area * p[f"link{i}_length_m"]
        assert m == pytest.approx(p[f"link{i}_mass_stated_kg"], abs=5e-4)


def _write(tmp_path: Path, body: str, base: str | None = "arm_ti6al4v") -> Path:
    meta = f'[meta]\nname = "user"\n' + (f'base = "{base}"\n' if base else "")
    f = tmp_path / "user.toml"
    f.write_text(meta + "[params]\n" + body)
    return f


@pytest.mark.parametrize(
    "body, fragment",
    [
        ('densty_kg_per_m3 = { value = 1.0, unit = "kg/m^3", source = "x" }\n', "closest valid names: density_kg_per_m3"),
        ('density_kg_per_m3 = { value = 1.0, source = "x" }\n', "has no unit"),
        ('density_kg_per_m3 = { value = 1.0, unit = "g/cm^3", source = "x" }\n', "expected 'kg/m^3'"),
        ('density_kg_per_m3 = { value = -1.0, unit = "kg/m^3", source = "x" }\n', "must be > 0"),
        ('youngs_modulus_pa = { value = 0.0, unit = "Pa", source = "x" }\n', "must be > 0"),
        ('youngs_modulus_pa = { value = nan, unit = "Pa", source = "x" }\n', "finite number"),
        ('poisson_ratio = { value = 0.7, unit = "1", source = "x" }\n', "in (-1, 0.5)"),
        ('density_kg_per_m3 = { value = 1.0, unit = "kg/m^3" }\n', "has no source"),
        ('density_kg_per_m3 = 4430\n', "must be a table"),
        ('density_kg_per_m3 = { value = "a", unit = "kg/m^3", source = "x" }\n', "must be a number"),
    ],
)
def test_bad_user_file_fails_with_one_line_naming_file_and_key(tmp_path, body, fragment):
    f = _write(tmp_path, body)
    with pytest.raises(ParameterError) as err:
        load_parameter_set(f)
    msg = str(err.value)
    assert fragment in msg
    assert str(f) in msg
    assert "\n" not in msg


def test_user_file_without_base_must_be_complete(tmp_path):
    f = _write(tmp_path, 'density_kg_per_m3 = { value = 4000.0, unit = "kg/m^3", source = "lab" }\n', base=None)
    p = load_parameter_set(f)  # no schema named: a self-contained file
    assert p["density_kg_per_m3"] == 4000.0
    with pytest.raises(ParameterError, match="missing parameter"):
        load_parameter_set(f, schema="arm_ti6al4v")


def test_user_file_with_base_takes_the_rest_and_keeps_sources(tmp_path):
    f = _write(tmp_path, 'density_kg_per_m3 = { value = 4000.0, unit = "kg/m^3", source = "lab, 2026" }\n')
    p = load_parameter_set(f)
    assert p["density_kg_per_m3"] == 4000.0
    assert p.param("density_kg_per_m3").source == "lab, 2026"
    assert p["youngs_modulus_pa"] == 110e9


def test_overrides_are_parsed_checked_and_recorded():
    p = load_parameter_set("arm_ti6al4v", parse_overrides(["youngs_modulus_pa=77e9", "modal_damping_ratios=0.01,0.02"]))
    assert p["youngs_modulus_pa"] == 77e9
    assert p["modal_damping_ratios"] == (0.01, 0.02)
    assert p.overrides["youngs_modulus_pa"] == 77e9
    assert "override" in p.param("youngs_modulus_pa").source
    with pytest.raises(ParameterError, match="closest valid names: youngs_modulus_pa"):
        load_parameter_set("arm_ti6al4v", {"youngs_modulus": "1"})
    with pytest.raises(ParameterError, match="not a number"):
        load_parameter_set("arm_ti6al4v", {"youngs_modulus_pa": "stiff"})
    with pytest.raises(ParameterError, match="expected KEY=VALUE"):
        parse_overrides(["youngs_modulus_pa"])
    with pytest.raises(ParameterError, match="finite"):
        load_parameter_set("arm_ti6al4v", {"end_time_s": "inf"})


def test_unknown_set_and_missing_file():
    with pytest.raises(ParameterError, match="unknown parameter set 'arm_ti6al4'"):
        load_parameter_set("arm_ti6al4")
    with pytest.raises(ParameterError, match="not found"):
        load_parameter_set("/nonexistent/file.toml")


def test_invalid_toml_is_one_line(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[params\nx=")
    with pytest.raises(ParameterError) as err:
        load_parameter_set(f)
    assert "not valid TOML" in str(err.value) and "\n" not in str(err.value)
    assert not math.isnan(1.0)
