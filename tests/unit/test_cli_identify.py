"""CLI: flexmbs synth and flexmbs identify (quick), bad input one line, exit 2."""

import json

from flexmbs.app.cli import main


def test_synth_then_identify(tmp_path, capsys):
    assert main(["synth", "--out", str(tmp_path / "ve"), "--n-segments", "4", "--noise", "0", "--noise-floor", "0"]) == 0
    assert (tmp_path / "ve" / "installed.uff").exists() and (tmp_path / "ve" / "layout.toml").exists()
    out = tmp_path / "id"
    assert main(["identify", "--measured", str(tmp_path / "ve" / "installed.uff"), "--step", "installed", "--seed", "1",
                 "--population", "10", "--generations", "5", "--layout", str(tmp_path / "ve" / "layout.toml"),
                 "--out", str(out)]) == 0
    res = json.loads((out / "identified_installed.json").read_text())
    assert all(abs(r["error_pct"]) < 1.0 for r in res["recovered_vs_true"])
    assert (out / "frf_overlay_installed.png").exists() and (out / ".flexmbs-output").exists()
    assert (out / "identified_installed_unit.toml").exists()


def test_identify_bad_file_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.uff"
    bad.write_text("    -1\n    58\nNONE\n")
    capsys.readouterr()
    assert main(["identify", "--measured", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "truncated" in err
    assert not (tmp_path / "o").exists()
    assert main(["identify", "--measured", str(bad), "--fit", "x=1:2", "--out", str(tmp_path / "o")]) == 2
