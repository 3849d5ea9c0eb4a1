"""The roller-modes study in quick mode: frequencies vs seed and Timoshenko FE, error table with rates, figures."""

import csv
import json

import pytest

from flexmbs.studies import roller_modes as study


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("roller_modes_quick")
    return out, study.run(out, quick=True)


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_quick_study_writes_tables_figures_and_metrics(quick_run):
    out, res = quick_run
    for name in ("convergence", "mode_shapes"):
        assert (out / f"{name}.png").stat().st_size > 1000
        assert (out / f"{name}.pdf").is_file()
    for item in res.report_items():
        assert item.kind == "text" or (out / item.path).is_file()
    m = json.loads((out / "metrics.json").read_text())
    assert m["n_values"] == list(study.N_QUICK)
    assert m["cost_n4"]["n_ode2_coordinates"] == 36
    assert m["provenance"]["exudyn_version"]


def test_press_frequencies_against_seed_and_timoshenko(quick_run):
    out, res = quick_run
    rows = {(r["roller"], r["source"].split(" (")[0].split(",")[0]): r for r in _rows(out / "frequencies.csv")}
    fe = rows[("press", "Timoshenko FE")]
    assert float(fe["f1_hz"]) == pytest.approx(173.0, rel=5e-3) and float(fe["f2_hz"]) == pytest.approx(433.1, rel=5e-3)
    chain = next(r for r in _rows(out / "frequencies.csv") if r["roller"] == "press" and "(default)" in r["source"])
    assert abs(float(chain["f1_vs_seed_pct"])) < 2.0 and abs(float(chain["f2_vs_seed_pct"])) < 2.0
    assert res.metrics["rollers"]["press"]["chain_default_within_seed_band"] is True
    anilox_fe = rows[("anilox", "Timoshenko FE")]
    assert float(anilox_fe["f1_hz"]) == pytest.approx(242.1, rel=5e-3)
    assert float(anilox_fe["f2_hz"]) == pytest.approx(553.6, rel=5e-3)


def test_error_table_and_rates(quick_run):
    out, _ = quick_run
    conv = _rows(out / "convergence.csv")
    default = [r for r in conv if r["roller"] == "press" and r["compliance"] == "series" and r["journal_segments"] == "auto"]
    assert [int(r["N"]) for r in default] == list(study.N_QUICK)
    rates = {(r["roller"], r["compliance"], r["journal_segments"], r["mode"]): r for r in _rows(out / "rates.csv")}
    for roller in ("press", "anilox"):
        for mode in ("1", "2"):
            r = rates[(roller, "series", "auto", mode)]
            assert 1.7 < float(r["last_pair_rate"]) < 2.3
            plateau = rates[(roller, "series", "1", mode)]
            assert plateau["fitted_rate"] == "n/a" and "levels off" in plateau["note"]


def test_helpers():
    import numpy as np

    assert study.monotonic_tail(np.array([0.5, -0.2, 0.1, 0.05, 0.02])) == 2
    assert study.observed_rates(np.array([4, 8]), np.array([0.4, 0.1]))[0] == pytest.approx(2.0)
