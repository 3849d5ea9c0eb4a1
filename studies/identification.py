"""Study: seed 000's three-step FRF identification on a virtual experiment with hidden true parameters.

1. **Virtual experiment** (:func:`flexmbs.app.virtual_experiment.synthesize_all`): one hidden truth
   for the whole colour unit (:data:`~flexmbs.app.virtual_experiment.ALL_TRUTH` plus the nonlinear
   contact terms a2, a3), hammer tests free-free, installed (x and z) and in contact at three
   infeeds (25 / 50 / 100 um), 2 % multiplicative noise and a 0.5 % floor, saved as UFF 58
   (labelled SYNTHETIC). The main truth is the identification model's own family (chain N = 4),
   so every difference is the noise's and the optimiser's.
2. **Three-step identification** (:func:`flexmbs.app.identify.identify_all`): free (chain damping
   beta, Young's modulus as the bending stiffness scale; the model exposes no inertia of the outer
   bodies), installed (bearing stiffness and damping, x and z apart), contact (a1 and the bearing
   stiffening at the nominal infeed; then a1, a2, a3 from the three infeeds), each step starting
   from the previous one's identified set; the coupled-mode hypotheses of the colour-unit study
   (A: bearings stiffened x 1.5, B: none; a1 fitted under each) tested against the contact data.
3. **Recovered vs true**, measured vs fitted FRFs at the drive point (fitted) and a verification
   point (not fitted), deflection shapes at the drive-point peak with their MAC.
4. **Identifiability**: relative objective increase for +-5 % on each parameter at the optimum,
   with the others held (one at a time) and re-fitted (profile); full mode adds the spread of the
   recovered values over three seeds (noise realisation and GA seed).
5. **Model-form error**: the same procedure (N = 4) on data from the higher-fidelity chain (N = 16)
   and, free and installed, from the stepped Timoshenko FE; full mode also fits the installed step
   with an N = 16 identification model.

Run ``flexmbs study identification --out DIR [--quick]``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from flexmbs.app import plots
from flexmbs.app.identify import (HYPOTHESES, STEPS, ProcedureResult, identify_all, identify_step, sensitivity,
                                  step_problem, with_values, write_procedure)
from flexmbs.app.measurements import Layout, MeasurementSet, band
from flexmbs.app.progress import silent
from flexmbs.app.report import ReportItem, csv_text
from flexmbs.app.simulate import atomic_write_text, provenance_base
from flexmbs.app.virtual_experiment import (ALL_TRUTH, DEFAULT_INFEEDS_M, DEFAULT_TRUTH, INFEED_TRUTH, NoiseModel,
                                            infeed_name, synthesize, synthesize_all, write_virtual_experiment)
from flexmbs.models.colour_unit import ColourUnitParams, load_colour_unit_params

TITLE = "FRF identification: seed 000's three steps on a virtual experiment (recovered vs true, identifiability, model-form error)"

__all__ = ["run", "TITLE", "IdentificationStudy", "VERIFY_SENSOR", "WEAK_BELOW"]

VERIFY_SENSOR = {"free": "press_1_x", "installed": "press_2_x", "installed_z": "press_2_z", "contact": "anilox_4_x",
                 "contact_infeeds": "anilox_4_x"}
"""The verification point of each step (measured, never fitted): off-centre press points, the anilox centre in contact."""

WEAK_BELOW = 0.1
"""A parameter is *weakly identifiable* when a 5 % error of it, the others re-fitted, raises the drive-point
objective by less than 10 % of the misfit the noise (and model-form error) already leave."""

_MEAS_KEY = {"free": "free", "installed": "installed", "installed_z": "installed", "contact": "contact"}


@dataclass
class IdentificationStudy:
    """Result of :func:`run`."""

    out_dir: Path
    quick: bool
    main: ProcedureResult
    recovered: list[dict[str, Any]]
    hypotheses: list[dict[str, Any]]
    identifiability: list[dict[str, Any]]
    model_form: list[dict[str, Any]]
    spread: list[dict[str, Any]]
    summary: dict[str, Any] = field(default_factory=dict)

    def report_items(self) -> list[ReportItem]:
        items = [
            ReportItem("text", "Summary", text=str(self.summary.get("note", ""))),
            ReportItem("table", "Recovered vs true (virtual experiment, same model family, 2 % noise)", "recovered_vs_true.csv",
                       "Each step starts from the previous step's identified set; contact a1 at one infeed is the tangent "
                       "stiffness, the contact_infeeds step separates a1, a2, a3."),
            ReportItem("figure", "Measured (SYNTHETIC) vs fitted FRFs: drive point (fitted) and verification point (not fitted)",
                       "frf_overlays.png"),
            ReportItem("figure", "Contact at three infeeds: drive point, measured vs fitted (a1, a2, a3)", "frf_infeeds.png"),
            ReportItem("figure", "Deflection shapes at the drive-point peak, measured vs fitted (MAC in the legend)", "mode_shapes.png"),
            ReportItem("table", "Coupled-mode hypotheses against the contact data (a1 fitted, bearing stiffening held)",
                       "hypotheses.csv", str(self.summary.get("hypothesis_note", ""))),
            ReportItem("figure", "Identifiability from the drive point: relative objective increase for +-5 % on each parameter",
                       "identifiability.png", f"weak (profile < {WEAK_BELOW:g}): " + (", ".join(self.summary.get("weak", [])) or "none")),
            ReportItem("table", "Identifiability: one at a time, profile (others re-fitted), spread over seeds", "identifiability.csv"),
            ReportItem("table", "Model-form error: the N = 4 identification on higher-fidelity data", "model_form.csv",
                       str(self.summary.get("model_form_note", ""))),
            ReportItem("table", "Time per step", "timings.csv"),
        ]
        return [i for i in items if i.kind == "text" or (self.out_dir / i.path).exists()]


def _csv(rows: list[dict[str, Any]]) -> str:
    return csv_text(rows, digits=6, none="")


def _measurements(ve: dict[str, MeasurementSet], infeeds: Sequence[float]) -> dict[str, Any]:
    m: dict[str, Any] = {k: ve[k] for k in ("free", "installed", "contact") if k in ve}
    if infeeds:
        m["contact_infeeds"] = [ve[infeed_name(d)] for d in infeeds]
    return m


def _inputs(res: ProcedureResult, start: ColourUnitParams) -> dict[str, ColourUnitParams]:
    out, prev = {}, start
    for s, r in res.steps.items():
        out[s] = prev
        prev = r.params
    return out


def _point(layout: Layout, sensor: str):
    return next(p for p in layout.points if p.sensor == sensor)


def _pct(a: float, b: float | None) -> float | None:
    return None if b in (None, 0) else 100.0 * (a - b) / b


def _model_form_rows(label: str, res: ProcedureResult, n_id: int) -> list[dict[str, Any]]:
    rows = []
    for s, r in res.steps.items():
        pts = (r.verification.get("points") or [p for v in r.verification.get("infeeds", []) for p in v["points"]])
        peak = next((p["peak_error_pct"] for p in pts if p["drive_point"]), None)
        frac = min((p["frac"] for p in pts if not p["drive_point"]), default=None)
        for row in r.recovered_vs_true():
            rows.append({"truth": label, "identification_model": f"chain N = {n_id}", "step": s, "parameter": row["parameter"],
                         "true": row["true"], "identified": row["identified"], "error_pct": row["error_pct"],
                         "objective": r.objective, "drive_peak_freq_error_pct": peak, "min_frac_verification": frac})
    return rows


def run(out_dir: str | Path, quick: bool = False, progress: Callable[[str], None] | None = None,
        seeds: Sequence[int] | None = None, workers: int = 1) -> IdentificationStudy:
    """Run the study into ``out_dir`` (module docstring).

    Parameters
    ----------
    quick
        Small GA (population 8, 3 generations, 60 polish evaluations), one seed, model-form check
        with the N = 16 chain only (no infeeds): well under 30 s.
    seeds
        Seeds for the spread (default: 0, 1, 2 in full mode, none in quick mode); each seeds the noise
        of its own virtual experiment and the GA.
    workers
        Processes for the GA evaluations (the results do not depend on it).
    """
    t0 = time.perf_counter()
    say = progress or silent
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    p = load_colour_unit_params()
    ga = dict(population=8, generations=3, polish_maxfev=60) if quick else dict(population=24, generations=12, polish_maxfev=300)
    prof_fev = 12 if quick else 40
    seeds = list(seeds) if seeds is not None else ([] if quick else [0, 1, 2])
    noise = NoiseModel(0.02, 0.005, 0)
    infeeds = DEFAULT_INFEEDS_M
    truth = dict(ALL_TRUTH) | dict(INFEED_TRUTH)
    timings: list[dict[str, Any]] = []

    # 1. the virtual experiment (same family as the identification model)
    say("virtual experiment: chain N = 4, 2 % noise, free / installed (x, z) / contact at 25, 50, 100 um")
    ve = synthesize_all(p, truth, "chain", 4, noise, infeeds)
    write_virtual_experiment(out / "virtual_experiment", ve)
    layout = ve["installed"].metadata["layout"]
    meas = _measurements(ve, infeeds)

    # 2. the three steps
    say(f"identification: population {ga['population']}, {ga['generations']} generations")
    main = identify_all(meas, p, out / "runs" / "main", seed=0, layout=layout, workers=workers, **ga)
    write_procedure(main, out / "runs" / "main")
    inputs = _inputs(main, p)
    for s, r in main.steps.items():
        timings.append({"run": "main (N = 4 truth)", "step": s, "evaluations": r.n_evaluations, "wall_time_s": r.wall_time_s["total"],
                        "ms_per_evaluation": 1e3 * r.wall_time_s["per_evaluation"]})
    for h, r in main.hypotheses.items():
        timings.append({"run": "main (N = 4 truth)", "step": f"hypothesis_{h}", "evaluations": r.n_evaluations,
                        "wall_time_s": r.wall_time_s["total"], "ms_per_evaluation": 1e3 * r.wall_time_s["per_evaluation"]})
    recovered = []
    for row in main.recovered_vs_true():
        note = ""
        if row["step"] == "contact" and row["parameter"] == "nip_a1_n_per_m2":
            note = "tangent stiffness at one infeed (a2, a3 != 0 in the truth)"
        recovered.append(row | {"final": row in main.final_vs_true(), "note": note})
    atomic_write_text(out / "recovered_vs_true.csv", _csv(recovered))
    hyp_rows = main.hypothesis_table()
    atomic_write_text(out / "hypotheses.csv", _csv(hyp_rows))

    # 3. overlays: drive point and verification point per step; deflection shapes
    say("figures: FRF overlays, deflection shapes")
    shape_rows = _overlays(out, main, meas, inputs, layout)

    # 4. identifiability
    say("identifiability: +-5 % sensitivity, profile")
    ident: list[dict[str, Any]] = []
    for s, r in main.steps.items():
        prob = step_problem(meas[s] if s == "contact_infeeds" else meas[_MEAS_KEY[s]], s, inputs[s], layout=layout)
        for row in sensitivity(prob, r.values, 0.05, profile_maxfev=prof_fev, weak_below=WEAK_BELOW):
            ident.append({"step": s} | row)
    spread: list[dict[str, Any]] = []
    if seeds:
        finals: dict[tuple[str, str], list[float]] = {}
        for sd in seeds:
            say(f"spread: seed {sd}")
            if sd == 0:
                res_s = main
            else:
                ve_s = synthesize_all(p, truth, "chain", 4, NoiseModel(0.02, 0.005, 100 * sd), infeeds)
                res_s = identify_all(_measurements(ve_s, infeeds), p, out / "runs" / f"seed{sd}", seed=sd, layout=layout,
                                     workers=workers, hypotheses=False, **ga)
            for row in res_s.recovered_vs_true():
                finals.setdefault((row["step"], row["parameter"]), []).append(row["identified"])
        for (s, k), v in finals.items():
            a = np.array(v)
            t = truth.get(k)
            spread.append({"step": s, "parameter": k, "n_seeds": len(v), "mean": float(a.mean()),
                           "spread_pct": float(100.0 * a.std(ddof=1) / abs(a.mean())) if len(v) > 1 and a.mean() else None,
                           "max_abs_error_pct": float(max(abs(_pct(x, t)) for x in v)) if t else None})
        lookup = {(r["step"], r["parameter"]): r for r in spread}
        for row in ident:
            sp = lookup.get((row["step"], row["parameter"]))
            row["spread_over_seeds_pct"] = sp["spread_pct"] if sp else None
            row["max_abs_error_over_seeds_pct"] = sp["max_abs_error_pct"] if sp else None
    atomic_write_text(out / "identifiability.csv", _csv(ident))
    _plot_identifiability(out, ident)

    # 5. model-form error
    say("model-form error: N = 4 identification on N = 16 chain data")
    model_form: list[dict[str, Any]] = []
    ve16 = synthesize_all(p, truth if not quick else dict(ALL_TRUTH), "chain", 16, noise, None if quick else infeeds)
    res16 = identify_all(_measurements(ve16, [] if quick else infeeds), p, out / "runs" / "truth_chain16", seed=0,
                         layout=layout, workers=workers, hypotheses=not quick, **ga)
    model_form += _model_form_rows("chain N = 16", res16, 4)
    for s, r in res16.steps.items():
        timings.append({"run": "truth chain N = 16", "step": s, "evaluations": r.n_evaluations,
                        "wall_time_s": r.wall_time_s["total"], "ms_per_evaluation": 1e3 * r.wall_time_s["per_evaluation"]})
    res_timo = None
    if not quick:
        say("model-form error: N = 4 identification on Timoshenko FE data (free, installed)")
        vet = {c: synthesize(p, c, truth, "timoshenko", noise=NoiseModel(0.02, 0.005, i)) for i, c in enumerate(("free", "installed"))}
        res_timo = identify_all(vet, p, out / "runs" / "truth_timoshenko", seed=0, layout=layout, workers=workers,
                                hypotheses=False, **ga)
        model_form += _model_form_rows("Timoshenko FE", res_timo, 4)
        say("model-form error: installed step with an N = 16 identification model (free-step values at the truth)")
        start = with_values(p, DEFAULT_TRUTH["free"], "truth (to isolate the installed step)")
        for s in ("installed", "installed_z"):
            r = identify_step(ve16["installed"], s, start, out / "runs" / f"truth_chain16_id16_{s}", seed=0, n_segments=16,
                              layout=layout, workers=workers, **ga)
            fake = ProcedureResult(r.run_id, {s: r}, {}, r.params, [], {}, {})
            model_form += _model_form_rows("chain N = 16", fake, 16)
            start = r.params
            timings.append({"run": "truth chain N = 16, id N = 16", "step": s, "evaluations": r.n_evaluations,
                            "wall_time_s": r.wall_time_s["total"], "ms_per_evaluation": 1e3 * r.wall_time_s["per_evaluation"]})
    atomic_write_text(out / "model_form.csv", _csv(model_form))
    atomic_write_text(out / "timings.csv", _csv(timings))

    # summary
    weak = [f"{r['step']}: {r['parameter']}" for r in ident if r["weak"]]
    finals_rows = main.final_vs_true()
    worst = max((abs(r["error_pct"]) for r in finals_rows if r["error_pct"] is not None), default=0.0)
    better = main.better_hypothesis
    hyp_obj = {r["hypothesis"]: r["objective"] for r in hyp_rows}
    hyp_note = ""
    if better:
        other = "B" if better == "A" else "A"
        hyp_note = (f"Hypothesis {better} (bearing stiffening x {HYPOTHESES[better]:g}) fits the contact data better: objective "
                    f"{hyp_obj[better]:.3g} against {hyp_obj[other]:.3g} for {other}; the free fit reaches {hyp_obj.get('free fit', float('nan')):.3g} "
                    f"with stiffening {main.steps['contact'].values['bearing_stiffening_factor']:.3g} "
                    f"(truth {truth['bearing_stiffening_factor']:g}).")
    mf = [r for r in model_form if r["truth"] == "chain N = 16" and r["identification_model"] == "chain N = 4" and r["error_pct"] is not None]
    mf_txt = "; ".join(f"{r['step']} {r['parameter']} {r['error_pct']:+.1f} %" for r in mf)
    from flexmbs.models.roller_chain import roller_frequencies_hz

    f4, f16 = roller_frequencies_hz(p.press, 4, 2), roller_frequencies_hz(p.press, 16, 2)
    d12 = 100.0 * (f4 / f16 - 1.0)
    model_form_note = ("Data from a higher-fidelity truth fitted with the N = 4 chain: the errors are model-form errors, not noise "
                       f"(N = 16 truth: {mf_txt}). The N = 4 chain's free-free frequencies are {d12[0]:+.2f} % / {d12[1]:+.2f} % "
                       "off N = 16: one stiffness scale cannot match both peaks, so the free step compromises on E and widens "
                       "the peaks (beta up); the bearing and contact stiffnesses then absorb the rest.")
    if not quick:
        mf16 = [r for r in model_form if r["identification_model"] == "chain N = 16" and r["error_pct"] is not None]
        model_form_note += " With an N = 16 identification model the installed step recovers: " + "; ".join(
            f"{r['parameter']} {r['error_pct']:+.2f} %" for r in mf16) + "."
    note = (f"SYNTHETIC data (virtual experiment, hidden truth, 2 % noise). Three steps chained "
            f"({' -> '.join(main.steps)}), {sum(r.n_evaluations for r in main.steps.values())} objective evaluations, "
            f"{main.wall_time_s['total']:.1f} s. Final values within {worst:.2f} % of the truth (same model family). "
            f"Weakly identifiable from the drive point alone (a 5 % error, the others re-fitted, raises the objective by "
            f"< {100 * WEAK_BELOW:.0f} % of the noise misfit): {', '.join(weak) or 'none'}. {hyp_note} "
            f"Not fitted: the inertia of the outer (journal) bodies - the model derives every body's inertia from the "
            f"geometry and has no such parameter.")
    summary = {"note": note, "weak": weak, "hypothesis_note": hyp_note, "better_hypothesis": better,
               "model_form_note": model_form_note, "final_vs_true": finals_rows, "hypotheses": hyp_rows,
               "deflection_shapes": shape_rows, "quick": quick, "ga": ga, "seeds": seeds,
               "wall_time_s": time.perf_counter() - t0, "provenance": provenance_base()}
    atomic_write_text(out / "identification_study.json", json.dumps(summary, indent=2, default=str))
    return IdentificationStudy(out, quick, main, recovered, hyp_rows, ident, model_form, spread, summary)


def _overlays(out: Path, main: ProcedureResult, meas: dict[str, Any], inputs: dict[str, ColourUnitParams],
              layout: Layout) -> list[dict[str, Any]]:
    from matplotlib.figure import Figure

    steps = [s for s in main.steps if s != "contact_infeeds"]
    fig = Figure(figsize=(11.0, 3.0 * len(steps) + 0.5), layout="constrained")
    axs = fig.subplots(2 * len(steps), 2, squeeze=False, sharex="none")
    shapes_fig = Figure(figsize=(3.2 * len(steps), 3.2), layout="constrained")
    saxs = shapes_fig.subplots(1, len(steps), squeeze=False)[0]
    shape_rows = []
    for i, s in enumerate(steps):
        r = main.steps[s]
        ms = meas[_MEAS_KEY[s]]
        spec = STEPS[s]
        prob = step_problem(ms, s, inputs[s], layout=layout)
        vals, names = prob.simulate(r.values)
        d = r.drive_frf
        plots.plot_frf_overlay(d["freq_hz"], {"measured (SYNTHETIC)": d["measured"], "fitted": d["fitted"]},
                               ax=[axs[2 * i, 0], axs[2 * i + 1, 0]], title=f"{s}: drive point {d.get('label') or r.info['drive_sensor']}")
        vs = VERIFY_SENSOR[s]
        pt = _point(layout, vs)
        hb = band(ms.find(pt.node, pt.direction), *spec.band_hz)
        sel = np.isin(prob.freq_hz, hb.freq_hz)
        plots.plot_frf_overlay(hb.freq_hz, {"measured (SYNTHETIC)": hb.values, "fitted (not fitted here)": vals[names.index(vs)][sel]},
                               ax=[axs[2 * i, 1], axs[2 * i + 1, 1]], title=f"{s}: verification point {vs} (node {pt.node})")
        # deflection shape at the drive-point peak: imag(H) over the sensors of the step's direction
        k = int(np.argmax(np.abs(d["measured"])))
        f_pk = float(d["freq_hz"][k])
        m_shape, f_shape, ys, labels = [], [], [], []
        for name in names:
            pt_n = _point(layout, name)
            try:
                h = ms.find(pt_n.node, pt_n.direction)
            except Exception:  # noqa: BLE001 - a point the test did not measure
                continue
            j = int(np.argmin(np.abs(h.freq_hz - f_pk)))
            m_shape.append(h.values[j].imag)
            f_shape.append(vals[names.index(name)][int(np.argmin(np.abs(prob.freq_hz - f_pk)))].imag)
            ys.append(pt_n.y_m + (0.0 if pt_n.roller == "press" else 2.5))
            labels.append(name)
        a, b = np.array(m_shape), np.array(f_shape)
        mac = float(abs(a @ b) ** 2 / ((a @ a) * (b @ b))) if a.size else float("nan")
        na, nb = a / np.max(np.abs(a)), b / np.max(np.abs(b))
        if nb @ na < 0:
            nb = -nb
        ax = saxs[i]
        ax.plot(ys, na, "o", label="measured")
        rol = np.array([n.split("_")[0] for n in labels])
        for j, rr in enumerate(dict.fromkeys(rol)):
            sel_r = rol == rr
            ax.plot(np.array(ys)[sel_r], nb[sel_r], "-", color="C1", label=f"fitted (MAC {mac:.4f})" if j == 0 else None)
        ax.set_title(f"{s}: {f_pk:.1f} Hz", fontsize=9)
        ax.set_xlabel("y [m] (anilox shifted +2.5 m)" if any(n.startswith("anilox") for n in labels) else "y [m]")
        ax.legend(fontsize=7)
        shape_rows.append({"step": s, "peak_hz": f_pk, "mac": mac})
    plots.save_figure(fig, out, "frf_overlays")
    plots.save_figure(shapes_fig, out, "mode_shapes")
    r = main.steps.get("contact_infeeds")
    if r is not None:
        fig2 = Figure(figsize=(7.0 * len(r.drive_frfs) / 2 + 1, 5.0), layout="constrained")
        ax2 = fig2.subplots(2, len(r.drive_frfs), squeeze=False)
        for j, d in enumerate(r.drive_frfs):
            plots.plot_frf_overlay(d["freq_hz"], {"measured (SYNTHETIC)": d["measured"], "fitted": d["fitted"]},
                                   ax=[ax2[0, j], ax2[1, j]], title=f"{d['label']} (objective {d['objective']:.3g})")
        plots.save_figure(fig2, out, "frf_infeeds")
    return shape_rows


def _plot_identifiability(out: Path, rows: list[dict[str, Any]]) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 0.35 * len(rows) + 1.5), layout="constrained")
    ax = fig.subplots()
    labels = [f"{r['step']}: {r['parameter']}" for r in rows]
    y = np.arange(len(rows))
    oat = np.maximum([r["one_at_a_time"] for r in rows], 1e-6)
    prof = np.maximum([r["profile"] for r in rows], 1e-6)
    ax.barh(y - 0.2, oat, 0.4, label="others held (one at a time)")
    ax.barh(y + 0.2, prof, 0.4, label="others re-fitted (profile)")
    ax.axvline(WEAK_BELOW, color="k", ls=":", lw=1, label=f"weak below {WEAK_BELOW:g}")
    ax.set_xscale("log")
    ax.set_yticks(y, labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("(J(p +- 5 %) - J*) / J*  [drive point objective]")
    ax.legend(fontsize=7, loc="lower right")
    plots.save_figure(fig, out, "identifiability")


if __name__ == "__main__":  # pragma: no cover
    import argparse

    ap = argparse.ArgumentParser(description=TITLE)
    ap.add_argument("--out", required=True)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    res = run(Path(a.out), quick=a.quick, progress=print)
    print(res.summary["note"])
