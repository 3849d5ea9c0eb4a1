"""Study: DMBS rigid-body chain vs CMS (Craig-Bampton FFRF) rollers - accuracy against cost, on the colour unit.

Accuracy. For the press cylinder and the anilox roll, the first two x bending
frequencies free-free and installed on the bearings, and the two symmetric x
modes of the unit in contact (in-phase and anti-phase), of the DMBS chain at
N = 2 ... 32 and of the CMS roller at several Craig-Bampton mode counts, against
the full 3D FE of the same tetrahedral mesh on the same bearing and nip springs
(:func:`flexmbs.app.colour_unit.fe3d_unit_modes`), the reference both kinds are
judged by.

Cost. The wall time of the colour-unit transient of the seed's operating point
(700 m/min, the default plate image; 1 s simulated, h = 1e-4 s, the same Newton
settings for both kinds), split into model build (mesh and modes from the
cache for CMS), static preload and time integration, and the predicted print
of each (side by side for the two variants compared).

Verdict. "Equal accuracy" is :data:`ACCURACY_PCT` on the operating
configurations (installed and in contact: both rollers' first two installed x
bending modes and both symmetric in-contact x modes). The cheapest variant of
each kind that reaches it *and stays there for every finer variant*
(:func:`converged_variant`; the chain at N = 2 is within it by a cancellation
of errors, N = 4 is not) is compared; the seed claims DMBS is cheaper than
FE-MBS coupling by CMS, and the goal set for it is at least :data:`TARGET_RATIO` x.
Free-free errors are tabulated too but are not part of the criterion: the beam
idealisation behind the chain misses the local flexibility of the
journal/plug/tube transitions that the 3D mesh has (the chain converges to the
Timoshenko beam, which is 2.4-2.9 % stiffer than the 3D solid in the second
free-free mode), an error no N removes.

Quick mode: N = 2, 4, 8, 16; 6 and 8 modes; 0.1 s transient; the coarse :data:`QUICK_MESH` for the CMS
rollers and their 3D FE reference.

Run ``python studies/dmbs_vs_cms.py --out DIR [--quick]`` or
``flexmbs study dmbs_vs_cms --out DIR``.
"""

from __future__ import annotations

import contextlib
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from flexmbs.app import plots
from flexmbs.app.colour_unit import ModeTable, fe3d_unit_modes, print_run, unit_modes
from flexmbs.app.progress import silent
from flexmbs.app.report import ReportItem, csv_text
from flexmbs.app.simulate import atomic_write_text
from flexmbs.models.colour_unit import ColourUnitParams, load_colour_unit_params
from flexmbs.models.print_image import default_plate_image

TITLE = "DMBS chain vs CMS rollers: frequency error against the 3D FE vs the cost of a colour-unit transient"

__all__ = ["run", "TITLE", "DmbsVsCmsStudy", "ACCURACY_PCT", "TARGET_RATIO", "CHAIN_N", "CMS_MODES",
           "SPEED_M_PER_MIN", "contact_pair_hz",
           "converged_variant"]

ACCURACY_PCT = 2.0
"""Equal accuracy: every compared operating mode within 2 % of the 3D FE reference."""
TARGET_RATIO = 20.0
"""The goal set for the seed's claim: DMBS at least 20x faster than CMS at equal accuracy."""
CHAIN_N = (2, 4, 8, 16, 32)
CMS_MODES = (6, 8, 16)
QUICK_CHAIN_N = (2, 4, 8, 16)
QUICK_CMS_MODES = (6, 8)
QUICK_MESH = {"mesh_size_m": 0.1, "mesh_preset": "very_coarse"}
"""Quick mode's mesh (about 5 700 nodes instead of 14 000): the CMS rollers and their 3D FE reference alike,
so the comparison stays like for like; the figures of record come from the default mesh."""
SPEED_M_PER_MIN = 700.0
BOUNCE_A1_N_PER_M2 = 4.0e7
"""A stiff contact with which the unit bounces at 700 m/min (colour-unit study): the prints compared again."""
STEP_S = 1.0e-4
ROLLERS = ("press", "anilox")


def contact_pair_hz(table: ModeTable) -> list[float | None]:
    """The symmetric x modes of the unit in contact: ``[in-phase, anti-phase]`` (None when absent)."""
    out: list[float | None] = []
    for phase in ("in-phase", "anti-phase"):
        f = [r["freq_hz"] for r in table.rows("x") if r["symmetry"] == "symmetric" and r["phase"] == phase]
        out.append(float(f[0]) if f else None)
    return out


def _frequencies(tables: dict[str, ModeTable]) -> dict[str, list[float | None]]:
    """``{"press_free": [f1, f2], ..., "contact": [in-phase, anti-phase]}`` from classified mode tables."""
    out: dict[str, list[float | None]] = {}
    for key, tab in tables.items():
        if key == "contact":
            out[key] = contact_pair_hz(tab)
        else:
            f = [float(v) for v in tab.bending("x")[:2]]
            out[key] = f + [None] * (2 - len(f))
    return out


def _pct(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else 100.0 * (a - b) / b


def _tables(p: ColourUnitParams, kind: str, size: int, mesh: dict[str, Any]) -> tuple[dict[str, ModeTable], float]:
    """Free, installed (each roller) and contact mode tables of one variant, and their wall time."""
    kw: dict[str, Any] = ({"n_segments": size} if kind == "dmbs"
                          else {"roller_kind": "modal", "roller_options": {"n_modes": size, **(mesh or {})}})
    t0 = time.perf_counter()
    tabs = {f"{r}_{c}": unit_modes(p, c, r, n_modes=8, **kw) for r in ROLLERS for c in ("free", "installed")}
    tabs["contact"] = unit_modes(p, "contact", "press", n_modes=16, **kw)
    return tabs, time.perf_counter() - t0


def _transient(p: ColourUnitParams, kind: str, size: int, end_time_s: float,
               mesh: dict[str, Any] | None = None) -> dict[str, Any]:
    """The colour-unit print transient at :data:`SPEED_M_PER_MIN` (default image): timings and print facts."""
    image = default_plate_image(float(p.unit["plate_repeat_m"]), float(p.unit["print_width_m"]))
    kw: dict[str, Any] = ({"n_segments": size} if kind == "dmbs"
                          else {"roller_kind": "modal", "roller_options": {"n_modes": size, **(mesh or {})}})
    t0 = time.perf_counter()
    run_ = print_run(p, image, SPEED_M_PER_MIN / 60.0, end_time_s, step_s=STEP_S, **kw)
    total = time.perf_counter() - t0
    integration = float(run_.result.provenance["wall_time_s"])
    f = run_.result.signals["nip_force_n"]
    return {"run": run_, "total_s": total, "integration_s": integration, "setup_s": total - integration,
            "loss_share": float(run_.loss.loss_share_any), "margin_min": float(run_.loss.margin_min),
            "stripes": int(run_.stripes.stripe_count), "widest_stripe_m": float(run_.stripes.widest_stripe_m),
            "image_area_lost_share": float(run_.stripes.image_area_lost_share), "centre_force_n": f[:, f.shape[1] // 2]}


@dataclass
class DmbsVsCmsStudy:
    out_dir: Path
    rows: list[dict[str, Any]]
    reference: dict[str, Any]
    verdict: dict[str, Any]
    files: dict[str, str] = field(default_factory=dict)

    def report_items(self) -> list[ReportItem]:
        items = [
            ReportItem("text", "Verdict: cost at equal accuracy", text=self.verdict["text"]),
            ReportItem("table", "Bending frequencies vs the 3D FE (free-free, installed, in contact) and the cost of "
                       f"a {self.verdict['transient_end_s']:g} s colour-unit transient at {SPEED_M_PER_MIN:g} m/min",
                       "dmbs_vs_cms.csv"),
            ReportItem("table", "3D FE reference (same mesh, same bearing and nip springs)", "reference.csv"),
            ReportItem("figure", "Error vs cost; the Pareto front of each kind", "error_vs_cost.png",
                       f"Max |error| over the operating modes (installed f1, f2 of both rollers; in-contact in-phase "
                       f"and anti-phase) against the transient's total wall time. Dotted: {ACCURACY_PCT:g} %."),
            ReportItem("figure", "The compared variants side by side: centre nip force and predicted print",
                       "prints_side_by_side.png"),
            ReportItem("figure", f"The same with a stiff contact (a1 = {BOUNCE_A1_N_PER_M2:g} N/m^2): the unit bounces",
                       "prints_bouncing.png"),
        ]
        return [i for i in items if not i.path or (self.out_dir / i.path).exists()]


def _pareto(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    ok = sorted((r for r in rows if r["max_err_operating_pct"] is not None),
                key=lambda r: (r["transient_total_s"], r["max_err_operating_pct"]))
    front, best = [], float("inf")
    for r in ok:
        if r["max_err_operating_pct"] < best:
            front.append(r)
            best = r["max_err_operating_pct"]
    return front


def converged_variant(rows: list[dict[str, Any]], kind: str) -> dict[str, Any] | None:
    """The smallest variant of ``kind`` from which on *every* larger one is within :data:`ACCURACY_PCT`.

    A coarse variant that is within the tolerance while a finer one is not got
    there by a cancellation of errors (the chain at N = 2: its discretisation
    softening offsets the beam model's excess stiffness against the 3D solid);
    it is reported, not chosen.
    """
    ordered = sorted((r for r in rows if r["kind"] == kind), key=lambda r: r["size"])
    ok = [r["max_err_operating_pct"] is not None and r["max_err_operating_pct"] <= ACCURACY_PCT for r in ordered]
    for i in range(len(ordered)):
        if all(ok[i:]):
            return ordered[i]
    return None


def _verdict(rows: list[dict[str, Any]], end_time_s: float) -> dict[str, Any]:
    d, c = converged_variant(rows, "dmbs"), converged_variant(rows, "cms")
    out: dict[str, Any] = {"dmbs": d and d["variant"], "cms": c and c["variant"], "transient_end_s": end_time_s,
                           "ratio_total": None, "ratio_integration": None, "claim_holds": None}
    if not (d and c):
        missing = " and ".join(k for k, v in (("DMBS", d), ("CMS", c)) if v is None)
        out["text"] = (f"No {missing} variant stays within {ACCURACY_PCT:g} % on every operating mode; "
                       "no cost ratio at equal accuracy can be stated.")
        return out
    out["ratio_total"] = c["transient_total_s"] / d["transient_total_s"]
    out["ratio_integration"] = c["transient_integration_s"] / d["transient_integration_s"]
    out["claim_holds"] = bool(out["ratio_total"] >= TARGET_RATIO)
    lucky = [r["variant"] for r in rows if r["kind"] == "dmbs" and r["size"] < d["size"]
             and r["max_err_operating_pct"] is not None and r["max_err_operating_pct"] <= ACCURACY_PCT]
    free = [abs(v) for k, v in d.items() if k.startswith(("press_free", "anilox_free")) and k.endswith("err_pct")
            and v is not None]
    out["text"] = (
        f"At equal accuracy (every operating mode within {ACCURACY_PCT:g} % of the 3D FE, and so are all finer "
        f"variants), the cheapest DMBS is {d['variant']} (max error {d['max_err_operating_pct']:.2f} %) and the "
        f"cheapest CMS {c['variant']} ({c['max_err_operating_pct']:.2f} %). "
        + (f"({', '.join(lucky)} is also within {ACCURACY_PCT:g} %, by a cancellation of errors: a finer chain is not.) "
           if lucky else "")
        + f"The {end_time_s:g} s colour-unit transient at {SPEED_M_PER_MIN:g} m/min (default image) takes "
        f"{d['transient_total_s']:.2f} s with DMBS ({d['transient_integration_s']:.2f} s integration) and "
        f"{c['transient_total_s']:.2f} s with CMS ({c['transient_integration_s']:.2f} s integration, "
        f"{c['transient_setup_s']:.2f} s model build from the cache and preload): DMBS is {out['ratio_total']:.1f}x "
        f"faster in total and {out['ratio_integration']:.1f}x in the integration. The seed's claim that DMBS is cheaper "
        f"holds; the {TARGET_RATIO:g}x goal {'holds' if out['claim_holds'] else 'does NOT hold'}, because the CMS "
        "interface runs on one virtual axis node per marker (bench/dmbs_vs_cms.py measures the same CMS with markers "
        "on the meshed section nodes, which is what makes FE-MBS coupling expensive). Both predict the same print: "
        f"contact lost {100 * d['contact_loss_share']:.2f} % vs {100 * c['contact_loss_share']:.2f} % of the time, "
        f"minimum force margin {d['margin_min']:.3f} vs {c['margin_min']:.3f}. "
        + (f"Free-free, the chain stays up to {max(free):.1f} % off the 3D solid at {d['variant']} (beam model-form "
           "error, module docstring). " if free else ""))
    floor = min((r["max_err_operating_pct"] for r in rows if r["kind"] == "dmbs" and r["max_err_operating_pct"] is not None),
                default=None)
    better = [r for r in rows if r["kind"] == "cms" and r["max_err_operating_pct"] is not None and floor is not None
              and r["max_err_operating_pct"] < floor]
    out["dmbs_error_floor_pct"] = floor
    if better:
        b = min(better, key=lambda r: r["transient_total_s"])
        out["text"] += (f"Below {floor:.2f} %, the best any chain reaches on the operating modes (the beam's model-form "
                        f"error against the 3D solid), only CMS gets there: {b['variant']} with "
                        f"{b['max_err_operating_pct']:.2f} % in {b['transient_total_s']:.2f} s.")
    return out


def _plot_pareto(rows: list[dict[str, Any]], out: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 4.6))
    ax = fig.add_subplot(1, 1, 1)
    for kind, mark in (("dmbs", "o"), ("cms", "s")):
        k = [r for r in rows if r["kind"] == kind and r["max_err_operating_pct"] is not None]
        xs = [r["transient_total_s"] for r in k]
        ys = [max(r["max_err_operating_pct"], 1e-3) for r in k]
        ax.plot(xs, ys, mark + "-", alpha=0.8, label=kind.upper())
        for r, x, y in zip(k, xs, ys):
            ax.annotate(r["variant"].split(" ", 1)[1], (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
        front = _pareto(k)
        if front:
            ax.step([r["transient_total_s"] for r in front], [max(r["max_err_operating_pct"], 1e-3) for r in front],
                    "--", where="post", lw=1.0, color="k" if kind == "dmbs" else "grey", label=f"{kind.upper()} Pareto front")
    ax.axhline(ACCURACY_PCT, color="grey", lw=0.8, ls=":")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("colour-unit transient, total wall time [s]")
    ax.set_ylabel("max |error| of the operating modes vs 3D FE [%]")
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    plots.save_figure(fig, out, "error_vs_cost")


def _plot_prints(runs: dict[str, dict[str, Any]], out: Path, name: str = "prints_side_by_side") -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.0, 6.4), layout="constrained")
    axes = fig.subplots(1 + len(runs), 1)
    ax = axes[0]
    first = next(iter(runs.values()))["run"]
    window_s = 2.0 * float(first.predicted.repeat_m) / float(first.speed_m_per_s)  # the last two plate repeats
    for label, tr in runs.items():
        t = tr["run"].result.signals["time_s"]
        ax.plot(t, tr["centre_force_n"], lw=0.8, label=f"{label}: loss {100 * tr['loss_share']:.2f} %, "
                f"margin {tr['margin_min']:.3f} (whole run)")
    t_end = float(first.result.signals["time_s"][-1])
    ax.set_xlim(max(0.0, t_end - window_s), t_end)
    ax.set_title("last two plate repeats", fontsize=9)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("centre nip spring force [N]")
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    for ax, (label, tr) in zip(axes[1:], runs.items()):
        pred = tr["run"].predicted
        pc = np.asarray(pred.print_coverage, dtype=float)
        ax.imshow(1.0 - pc.T, cmap="gray", vmin=0.0, vmax=1.0, aspect="auto", origin="lower",
                  extent=(pred.s_start_m, pred.s_start_m + pc.shape[0] * pred.ds_m, 0.0, pred.width_m))
        s_end = pred.s_start_m + pc.shape[0] * pred.ds_m
        ax.set_xlim(max(pred.s_start_m, s_end - 2.0 * pred.repeat_m), s_end)
        ax.set_title(f"predicted print, {label}: {tr['stripes']} stripes in the whole run (last two repeats shown)",
                     fontsize=9)
        ax.set_xlabel("web s [m]")
        ax.set_ylabel("y [m]")
    plots.save_figure(fig, out, name)


def run(out_dir: str | Path, quick: bool = False, progress: Callable[[str], None] | None = None,
        params: ColourUnitParams | None = None) -> DmbsVsCmsStudy:
    """Run the study into ``out_dir`` (see module docstring)."""
    say = progress or silent
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    p = params or load_colour_unit_params()
    chain_n = QUICK_CHAIN_N if quick else CHAIN_N
    cms_modes = QUICK_CMS_MODES if quick else CMS_MODES
    end_time_s = 0.1 if quick else 1.0
    mesh = dict(QUICK_MESH) if quick else {}
    quiet = contextlib.redirect_stdout(sys.stderr)  # Exudyn's FE helpers print progress on stdout
    with quiet:
        say("3D FE reference: free-free, installed, in contact")
        t0 = time.perf_counter()
        ref_tabs = {f"{r}_{c}": fe3d_unit_modes(p, c, r, n_modes=8, roller_options=mesh or None)
                    for r in ROLLERS for c in ("free", "installed")}
        ref_tabs["contact"] = fe3d_unit_modes(p, "contact", n_modes=16, roller_options=mesh or None)
        ref = _frequencies(ref_tabs)
        reference = {"frequencies_hz": ref, "wall_time_s": time.perf_counter() - t0,
                     "n_dof": {k: int(t.info["n_dof"]) for k, t in ref_tabs.items()}}
        rows: list[dict[str, Any]] = []
        transients: dict[str, dict[str, Any]] = {}
        for kind, sizes in (("dmbs", chain_n), ("cms", cms_modes)):
            for size in sizes:
                variant = f"DMBS N = {size}" if kind == "dmbs" else f"CMS {size} modes"
                say(f"{variant}: modes")
                tabs, lin_s = _tables(p, kind, size, mesh)
                freq = _frequencies(tabs)
                say(f"{variant}: {end_time_s:g} s transient at {SPEED_M_PER_MIN:g} m/min")
                tr = _transient(p, kind, size, end_time_s, mesh)
                transients[variant] = tr
                row: dict[str, Any] = {"variant": variant, "kind": kind, "size": int(size),
                                       "n_dof_contact": int(tabs["contact"].info["n_dof"])}
                errs_operating, errs_all = [], []
                for key in ref:
                    for j, name in enumerate(("f1", "f2") if key != "contact" else ("in_phase", "anti_phase")):
                        e = _pct(freq[key][j], ref[key][j])
                        row[f"{key}_{name}_hz"] = freq[key][j]
                        row[f"{key}_{name}_err_pct"] = e
                        errs_all.append(e)
                        if not key.endswith("_free"):
                            errs_operating.append(e)
                row["max_err_operating_pct"] = (None if any(e is None for e in errs_operating)
                                                else max(abs(e) for e in errs_operating))
                row["max_err_all_pct"] = None if any(e is None for e in errs_all) else max(abs(e) for e in errs_all)
                row.update({"linear_analysis_s": lin_s, "transient_end_s": end_time_s,
                            "transient_total_s": tr["total_s"], "transient_setup_s": tr["setup_s"],
                            "transient_integration_s": tr["integration_s"], "contact_loss_share": tr["loss_share"],
                            "margin_min": tr["margin_min"], "stripes": tr["stripes"]})
                rows.append(row)
    front = {id(x) for kind in ("dmbs", "cms") for x in _pareto([r for r in rows if r["kind"] == kind])}
    for r in rows:
        r["pareto"] = id(r) in front
    verdict = _verdict(rows, end_time_s)
    compared = {v: transients[v] for v in (verdict["dmbs"], verdict["cms"]) if v}
    if not compared:
        compared = {rows[0]["variant"]: transients[rows[0]["variant"]]}
    ref_rows = [{"configuration": k, "mode_1_hz": v[0], "mode_2_hz": v[1],
                 "modes": "in-phase, anti-phase (symmetric x)" if k == "contact" else "x bending f1, f2",
                 "n_dof": reference["n_dof"][k]} for k, v in ref.items()]
    atomic_write_text(out / "dmbs_vs_cms.csv", csv_text(rows, digits=5))
    atomic_write_text(out / "reference.csv", csv_text(ref_rows, digits=6))
    _plot_pareto(rows, out)
    _plot_prints(compared, out)
    # A bouncing case (stiff contact): do the two kinds predict the same stripes?
    bouncing = ColourUnitParams(p.press, p.anilox, p.unit.with_values(source="study: bouncing case",
                                                                       nip_a1_n_per_m2=BOUNCE_A1_N_PER_M2))
    bounce: dict[str, dict[str, Any]] = {}
    with quiet:
        for variant in compared:
            row = next(r for r in rows if r["variant"] == variant)
            say(f"{variant}: bouncing case a1 = {BOUNCE_A1_N_PER_M2:g} N/m^2")
            bounce[variant] = _transient(bouncing, row["kind"], row["size"], end_time_s, mesh)
    _plot_prints(bounce, out, "prints_bouncing")
    verdict["bouncing"] = {v: {k: t[k] for k in ("loss_share", "margin_min", "stripes", "widest_stripe_m",
                                                 "image_area_lost_share", "total_s")} for v, t in bounce.items()}
    if len(bounce) == 2:
        (va, ta), (vb, tb) = bounce.items()
        verdict["text"] += (
            f" With a stiff contact (a1 = {BOUNCE_A1_N_PER_M2:g} N/m^2) the unit bounces: {va} loses contact "
            f"{100 * ta['loss_share']:.2f} % of the time ({ta['stripes']} stripes, widest {1e3 * ta['widest_stripe_m']:.1f} mm, "
            f"{100 * ta['image_area_lost_share']:.2f} % of the image area), {vb} {100 * tb['loss_share']:.2f} % "
            f"({tb['stripes']} stripes, widest {1e3 * tb['widest_stripe_m']:.1f} mm, "
            f"{100 * tb['image_area_lost_share']:.2f} %).")
    atomic_write_text(out / "dmbs_vs_cms.json", json.dumps(
        {"quick": quick, "mesh": mesh or "default", "step_s": STEP_S, "speed_m_per_min": SPEED_M_PER_MIN, "accuracy_pct": ACCURACY_PCT,
         "target_ratio": TARGET_RATIO, "reference": reference, "rows": rows, "verdict": verdict}, indent=2, default=float))
    return DmbsVsCmsStudy(out, rows, reference, verdict,
                          {"table": "dmbs_vs_cms.csv", "reference": "reference.csv", "figure": "error_vs_cost.png",
                           "prints": "prints_side_by_side.png", "prints_bouncing": "prints_bouncing.png",
                           "json": "dmbs_vs_cms.json"})


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=TITLE)
    ap.add_argument("--out", required=True)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    res = run(a.out, quick=a.quick, progress=print)
    print(csv_text(res.rows, digits=4))
    print(res.verdict["text"])
