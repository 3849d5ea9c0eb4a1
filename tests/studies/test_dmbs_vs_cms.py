"""The DMBS-vs-CMS study in quick mode: both kinds against the 3D FE, costs, Pareto front and verdict."""

import json

import pytest

from flexmbs.studies import dmbs_vs_cms as study


# ~55 s with the test run's private (cold) cache; ~19 s warm.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("dvc_quick")
    return out, study.run(out, quick=True)


def test_files_and_rows(quick):
    out, res = quick
    assert (out / "dmbs_vs_cms.csv").exists() and (out / "error_vs_cost.png").exists()
    s = json.loads((out / "dmbs_vs_cms.json").read_text())
    kinds = {(r["kind"], r["size"]) for r in s["rows"]}
    assert {("dmbs", n) for n in study.CHAIN_N} <= kinds
    assert {("cms", m) for m in study.CMS_MODES} <= kinds
    assert any(r["pareto"] for r in s["rows"])
    assert all(r["transient_s"] > 0 and r["linear_s"] > 0 for r in s["rows"])
    assert [i.path for i in res.report_items() if i.path] == ["dmbs_vs_cms.csv", "error_vs_cost.png"]


def test_both_kinds_converge_to_the_3d_fe(quick):
    _, res = quick
    press = {(r["kind"], r["size"]): r for r in res.rows if r["roller"] == "press"}
    # Converged settings of both kinds: the first two installed x bending modes within 2 % of the 3D FE.
    assert press[("dmbs", 32)]["max_err_pct"] < study.ACCURACY_PCT
    assert press[("cms", 16)]["max_err_pct"] < study.ACCURACY_PCT
    v = res.verdicts[0]
    assert v["ratio_transient"] is not None and v["ratio_transient"] > 0
    assert ("holds" in v["text"]) and (v["claim_holds"] == (v["ratio_transient"] >= study.TARGET_RATIO))
