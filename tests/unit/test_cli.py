"""CLI: --help everywhere; user errors are one line, exit 2, and leave no output folder."""

import subprocess
import sys
from pathlib import Path

import pytest

from flexmbs.app.cli import build_parser, discover_studies, main


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "flexmbs.app.cli", *args], capture_output=True, text=True, timeout=120)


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
