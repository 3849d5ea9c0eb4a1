"""CLI: --help everywhere; user errors are one line, exit 2, and leave no output folder."""

import subprocess
import sys
from pathlib import Path

import pytest

from flexmbs.app.cli import build_parser, discover_studies, main


def _run(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "flexmbs.app.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.parametrize("cmd", [[], ["params"], ["arm"], ["study"], ["report"]])
def test_help_on_every_command(cmd, capsys):
    with pytest.raises(SystemExit) as ex:
        build_parser().parse_args([*cmd, "--help"])
    assert ex.value.code == 0
    assert "usage:" in capsys.readouterr().out


def test_params_lists_every_key_with_unit_and_source(capsys):
    assert main(["params"]) == 0
    out = capsys.readouterr().out
    for key in ("density_kg_per_m3", "youngs_modulus_pa", "modal_damping_ratios", "torque_off_time_s"):
        line = next(l for l in out.splitlines() if l.startswith(key))
        assert "seed 001" in line
    assert "kg/m^3" in out and "N*m*s/rad" in out


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["arm", "--quick", "--set", "youngs_modulus=1", "--out", "{out}"], "closest valid names: youngs_modulus_pa"),
        (["arm", "--quick", "--set", "youngs_modulus_pa=-1", "--out", "{out}"], "must be > 0"),
        (["arm", "--quick", "--set", "youngs_modulus_pa", "--out", "{out}"], "expected KEY=VALUE"),
        (["arm", "--quick", "--params", "/no/such.toml", "--out", "{out}"], "not found"),
        (["study", "no_such_study", "--out", "{out}"], "unknown study"),
        (["arm", "--bogus", "--out", "{out}"], "unrecognized arguments"),
        (["arm"], "required: --out"),
    ],
)
def test_bad_input_is_one_line_exit_2_no_output(tmp_path, args, fragment):
    out = tmp_path / "out"
    proc = _run(*[a.replace("{out}", str(out)) for a in args])
    assert proc.returncode == 2
    lines = [l for l in proc.stderr.splitlines() if l.strip()]
    assert len(lines) == 1, proc.stderr
    assert fragment in lines[0]
    assert "Traceback" not in proc.stderr
    assert not out.exists()
    assert not any(p.name.startswith(".out.partial") for p in tmp_path.iterdir())


def test_foreign_non_empty_out_dir_is_refused(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    proc = _run("arm", "--quick", "--out", str(out))
    assert proc.returncode == 2
    assert "not written by flexmbs" in proc.stderr
    assert (out / "thesis.tex").read_text() == "precious"


def test_failed_run_leaves_no_output(tmp_path, monkeypatch):
    """An error in the middle of a study removes the staging folder."""
    from flexmbs.app import outputs

    target = tmp_path / "out"
    with pytest.raises(RuntimeError):
        with outputs.staged_output_dir(target, "test") as stage:
            (stage / "metrics.json").write_text("{}")
            raise RuntimeError("boom")
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


def test_studies_are_discovered_through_entry_points():
    assert "arm_rigid_vs_flexible" in discover_studies()


def test_impossible_geometry_is_one_line_exit_2(tmp_path):
    out = tmp_path / "out"
    proc = _run("arm", "--quick", "--set", "section_long_side_m=0.2", "--out", str(out))
    assert proc.returncode == 2
    lines = [l for l in proc.stderr.splitlines() if l.strip() and not l.startswith("[")]
    assert len(lines) == 1 and "not slender" in lines[0], proc.stderr
    assert not out.exists()


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["print", "--speed-m-min", "0", "--out", "{out}"], "speed"),
        (["print", "--image", "/no/such.png", "--out", "{out}"], "/no/such.png"),
        (["modes", "--set", "press.body_inner_diameter_m=0.2", "--out", "{out}"], "inner"),
        (["modes", "--set", "press_bearing_stiffness_x_n_per_m=-1", "--out", "{out}"], "must be > 0"),
        (["modes", "--set", "roller.youngs_modulus_pa=1", "--out", "{out}"], "prefix"),
        (["frf", "--f-min-hz", "500", "--f-max-hz", "100", "--out", "{out}"], "f_min"),
    ],
)
def test_colour_unit_bad_input_is_one_line_exit_2(tmp_path, args, fragment):
    out = tmp_path / "out"
    proc = _run(*[a.replace("{out}", str(out)) for a in args])
    assert proc.returncode == 2, proc.stderr
    lines = [l for l in proc.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and fragment in lines[0], proc.stderr
    assert not out.exists()


def test_modes_json_and_print_outputs(tmp_path):
    import json

    proc = _run("modes", "--json")
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    f = s["free"]["press"]
    # Acceptance: default N within 2 % of the seed's 173 / 433 Hz, Timoshenko beside.
    assert f["chain_hz"][0] == pytest.approx(173.0, rel=0.02) and f["chain_hz"][1] == pytest.approx(433.0, rel=0.02)
    assert f["timoshenko_hz"][0] == pytest.approx(173.0, rel=0.005)
    out = tmp_path / "p"
    proc = _run("print", "--speed-m-min", "700", "--revolutions", "1", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    p = json.loads((out / "print.json").read_text())
    assert {"image_area_lost_share", "stripe_count", "widest_stripe_m"} <= set(p["stripes"])
    assert (out / "predicted_print.png").stat().st_size > 1000


@pytest.mark.slow
def test_modes_modal_installed_within_1pct_of_3d_fe():
    """Acceptance: installed frequencies of the modal rollers within 1 % of the 3D FE."""
    import json

    proc = _run("modes", "--roller", "modal", "--json", timeout=600)
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    for r in ("press", "anilox"):
        for pct in s["installed"][r]["modal_vs_fe3d_pct"][:3]:
            assert abs(pct) < 1.0
    # In contact, against the coupled 3D FE of both meshes on the same bearing and nip springs (measured 0.03 %).
    modal = {(m["phase"], m["symmetry"]): m["freq_hz"] for m in reversed(s["contact"]["modes_x"])}
    fe = {(m["phase"], m["symmetry"]): m["freq_hz"] for m in reversed(s["contact"]["fe3d_modes_x"])}
    for key in (("in-phase", "symmetric"), ("anti-phase", "symmetric")):
        assert modal[key] == pytest.approx(fe[key], rel=0.01), key


@pytest.mark.slow
def test_frf_and_print_with_modal_rollers(tmp_path):
    """``--roller modal`` on frf and print: same drive-point peak and the same print as the converged chain."""
    import json

    proc = _run("frf", "--roller", "modal", "--modes", "6", "--n-freq", "381", "--json", timeout=600)
    assert proc.returncode == 0, proc.stderr
    modal = json.loads(proc.stdout)
    chain = json.loads(_run("frf", "--n-segments", "16", "--n-freq", "381", "--json").stdout)
    assert modal["roller"] == "modal" and modal["roller_options"] == {"n_modes": 6}
    assert modal["drive_point_peaks_hz"][0] == pytest.approx(chain["drive_point_peaks_hz"][0], rel=0.01)
    out = tmp_path / "pm"
    proc = _run("print", "--roller", "modal", "--revolutions", "1", "--out", str(out), timeout=600)
    assert proc.returncode == 0, proc.stderr
    p = json.loads((out / "print.json").read_text())
    assert p["roller"] == "modal" and p["contact_loss_share"] == 0.0 and p["margin_min"] > 0.3
    assert (out / "predicted_print.png").stat().st_size > 1000


@pytest.mark.parametrize("args, message", [
    (("frf", "--modes", "4"), "--modes / --mode-kind: only with --roller modal"),
    (("print", "--roller", "modal", "--formulation", "linearised"), "use --formulation chain with --roller modal"),
    (("modes", "--roller", "modal", "--modes", "0"), "--modes 0: must be >= 1"),
])
def test_modal_roller_options_bad_input_is_one_line(args, message, tmp_path):
    proc = _run(*args, "--out", str(tmp_path / "x"))
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and message in proc.stderr
    assert not (tmp_path / "x").exists()
