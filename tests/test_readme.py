"""The README's Python API example runs as written (so it cannot rot)."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_api_example_runs(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)
    assert blocks, "README has no python example"
    monkeypatch.chdir(tmp_path)
    exec(compile(blocks[0], "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "peak |x_f - x_r| =" in out
    for ext in ("npz", "csv", "json"):
        assert (tmp_path / "out" / "api" / f"flexible.{ext}").is_file()


def test_readme_colour_unit_example_runs(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)
    assert len(blocks) >= 2, "README has no colour-unit example"
    monkeypatch.chdir(tmp_path)
    exec(compile(blocks[1], "README.md", "exec"), {})
    out = capsys.readouterr().out.splitlines()
    rows = [line for line in out if "(chain)" in line and "(CMS)" in line]
    assert len(rows) == 3
    chain_hz, cms_hz = (float(rows[0].split()[i]) for i in (0, 3))
    assert abs(chain_hz - cms_hz) < 0.02 * cms_hz  # the in-phase coupled mode of both kinds
    assert any(line.startswith("contact lost 0.00 % of the time") for line in out)
