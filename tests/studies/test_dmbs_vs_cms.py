"""The DMBS-vs-CMS study: the equal-accuracy rule and the quick run (coarse mesh, as in CI)."""

import json

import pytest

from flexmbs.studies import dmbs_vs_cms as study


def _row(kind: str, size: int, err: float | None) -> dict:
    return {"kind": kind, "size": size, "variant": f"{kind} {size}", "max_err_operating_pct": err}


def test_converged_variant_skips_a_coarse_variant_that_is_within_tolerance_by_cancellation():
    rows = [_row("dmbs", 2, 1.3), _row("dmbs", 4, 2.3), _row("dmbs", 8, 0.2), _row("dmbs", 16, 0.3),
            _row("cms", 6, 0.4), _row("cms", 8, 0.05)]
    assert study.converged_variant(rows, "dmbs")["size"] == 8
    assert study.converged_variant(rows, "cms")["size"] == 6
    rows.append(_row("dmbs", 32, None))  # a variant whose modes could not be classified is not "within"
    assert study.converged_variant(rows, "dmbs") is None
    assert study.converged_variant([_row("cms", 6, 3.0), _row("cms", 8, 2.5)], "cms") is None


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("dvc_quick")
    return out, study.run(out, quick=True)


def test_files_rows_and_verdict(quick):
    """Quick mode (every study runs in CI): coarse-mesh CMS and 3D FE, 6 variants, 0.1 s transients."""
    out, res = quick
    for name in ("dmbs_vs_cms.csv", "reference.csv", "error_vs_cost.png", "prints_side_by_side.png", "prints_bouncing.png"):
        assert (out / name).exists(), name
    s = json.loads((out / "dmbs_vs_cms.json").read_text())
    kinds = {(r["kind"], r["size"]) for r in s["rows"]}
    assert {("dmbs", n) for n in study.QUICK_CHAIN_N} | {("cms", m) for m in study.QUICK_CMS_MODES} == kinds
    assert any(r["pareto"] for r in s["rows"])
    assert all(r["transient_integration_s"] > 0 and r["transient_total_s"] >= r["transient_integration_s"]
               for r in s["rows"])
    v = res.verdict
    assert v["dmbs"] and v["cms"] and v["ratio_total"] > 0
    assert v["claim_holds"] == (v["ratio_total"] >= study.TARGET_RATIO)
    assert ("does NOT hold" in v["text"]) != v["claim_holds"]
    assert [i.path for i in res.report_items() if i.path] == ["dmbs_vs_cms.csv", "reference.csv", "error_vs_cost.png",
                                                             "prints_side_by_side.png", "prints_bouncing.png"]


def test_both_kinds_converge_to_the_3d_fe_installed_and_in_contact(quick):
    _, res = quick
    rows = {(r["kind"], r["size"]): r for r in res.rows}
    # Converged settings of both kinds: every operating mode within 2 % of the 3D FE.
    assert rows[("dmbs", 16)]["max_err_operating_pct"] < study.ACCURACY_PCT
    assert rows[("cms", 8)]["max_err_operating_pct"] < study.ACCURACY_PCT
    # In contact, the CMS unit reproduces the coupled 3D FE closely (measured 0.03 %).
    for key in ("contact_in_phase_err_pct", "contact_anti_phase_err_pct"):
        assert abs(rows[("cms", 8)][key]) < 0.5, key
    # Same print at the operating point: both kinds agree on whether contact is lost.
    assert {r["contact_loss_share"] > 0 for r in res.rows if r["size"] >= 8 or r["kind"] == "cms"} in ({True}, {False})
    # The stiff contact bounces with both compared variants (the colour-unit study's bouncing case).
    bounce = res.verdict["bouncing"]
    assert len(bounce) == 2 and all(b["loss_share"] > 0 and b["stripes"] >= 1 for b in bounce.values())
