"""Study: two-link Ti6Al4V arm, rigid vs flexible (seed 001, section 3).

Reproduces the seed's set-up faithfully (torques, damping, window, solver
tolerances as far as a fixed-step integrator allows) and puts each of its
numbers beside ours and an analytic check, with a verdict:

* joint angles rigid vs flexible (seed Figure 3), tip displacement u(t);
* the spectrum of u with its dominant peaks (Table 2);
* the metrics table (Table 3) with the premise of each metric;
* fundamental frequency vs E scaled 0.7...1.3 and RMS tip vibration vs mass
  ratio (Figure 4);
* convergence in step size, Newton tolerance, modes per link and mesh, as
  percent changes;
* FFRF vs an independent geometrically exact beam model (elastic deflection);
* the claims table.

Run ``python studies/arm_rigid_vs_flexible.py --out DIR [--quick]`` or
``flexmbs arm --out DIR``. ``run(out_dir, quick=False, ...)`` is the API.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Callable

import numpy as np

from flexmbs.app import plots
from flexmbs.app.arm import HIGHPASS_CUTOFF_HZ, ArmPair, arm_eigen, arm_metrics, simulate_arm_pair
from flexmbs.app.progress import silent
from flexmbs.app.report import ReportItem, csv_text
from flexmbs.app.simulate import atomic_write_text, provenance_base
from flexmbs.app.sweep import SweepDefinition, run_sweep, sweep_executor
from flexmbs.models.arm_common import ArmOptions, link_geometry
from flexmbs.models.parameters import ParameterSet, load_parameter_set
from flexmbs.models.solver import solver_settings

TITLE = "Two-link Ti6Al4V arm: rigid vs flexible (seed 001)"

__all__ = ["run", "ArmStudyResult", "TITLE", "load_claims", "claims_table"]

FREQ_RTOL = 0.05
"""Relative band within which a frequency claim is called consistent (a 1 Hz FFT bin at 17.6 Hz is 5.7 %)."""
VALUE_RTOL = 0.25
"""Relative band for amplitude/time claims: the seed's set-up leaves the plane of gravity and start pose open."""


def _csv(rows: list[dict[str, Any]]) -> str:
    return csv_text(rows, digits=4)


def load_claims() -> dict[str, dict[str, Any]]:
    """Seed 001's reported numbers (package data ``studies/data/seed001_claims.toml``)."""
    text = (resources.files("flexmbs.studies") / "data" / "seed001_claims.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)["claims"]


@dataclass
class ArmStudyResult:
    """Everything the study computed, plus the files it wrote."""

    out_dir: Path
    metrics: dict[str, Any]
    claims: list[dict[str, Any]]
    convergence: list[dict[str, Any]]
    files: dict[str, str] = field(default_factory=dict)

    def report_items(self) -> list[ReportItem]:
        """Figures and tables for the HTML report (paths relative to ``out_dir``)."""
        items = [
            ReportItem("table", "Claims: seed 001 vs flexmbs vs analytic", "claims.csv",
                       "Verdict bands: frequencies 5 %, amplitudes and times 25 %; see README."),
            ReportItem("table", "Metrics (seed Table 3) with premises", "metrics_table.csv"),
            ReportItem("figure", "Joint angles, rigid vs flexible (seed Figure 3)", "joint_angles.png"),
            ReportItem("figure", "Elastic tip displacement u = x_f - x_r", "tip_displacement.png"),
            ReportItem("figure", "Spectrum of the tip displacement, window [t1, t1 + 1 s], Hann (seed Table 2)", "spectrum.png"),
            ReportItem("figure", "Elastic ringing after the torque cut-off (free decay spectrum)", "spectrum_free_decay.png",
                       "Where the link modes really are: compare with the free-joint eigenfrequencies below."),
            ReportItem("table", "Eigenfrequencies: flexible arm and beam theory", "eigenfrequencies.csv"),
            ReportItem("figure", "Fundamental frequency vs Young's modulus (seed Figure 4a)", "freq_vs_e.png"),
            ReportItem("figure", "RMS tip vibration vs mass ratio (seed Figure 4b)", "rms_vs_mass.png"),
            ReportItem("table", "Convergence (percent change against the finer setting)", "convergence.csv"),
            ReportItem("table", "FFRF vs geometrically exact beam reference", "reference_check.csv"),
            ReportItem("table", "The seed's open choices: section side in plane, gravity, start pose (1 mode/link)",
                       "option_variants.csv", str(self.metrics.get("option_variants_note", ""))),
        ]
        return [i for i in items if (self.out_dir / i.path).exists()]


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items() if not str(k).startswith("_")}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _pct(new: float | None, ref: float | None) -> float | None:
    if new is None or ref is None or not ref:
        return None
    return 100.0 * (new - ref) / abs(ref)


def _verdict(ours: float | None, claim: float, rtol: float) -> str:
    if ours is None or not math.isfinite(ours):
        return "not comparable"
    return "consistent" if abs(ours - claim) <= rtol * abs(claim) else "inconsistent"


def claims_table(claims: dict[str, dict[str, Any]], ours: dict[str, float | None],
                 analytic: dict[str, tuple[float | None, str]], reasons: dict[str, str]) -> list[dict[str, Any]]:
    """Rows: claim, seed value, flexmbs value, analytic check, verdict, reason.

    Parameters
    ----------
    claims
        From :func:`load_claims`.
    ours
        flexmbs's value per claim key (in the claim's unit), None when not computed.
    analytic
        ``{key: (value, how)}`` closed-form checks.
    reasons
        Explanations per key.
    """
    rows = []
    for key, c in claims.items():
        val = float(c["value"])
        unit = c["unit"]
        mine = ours.get(key)
        an, how = analytic.get(key, (None, ""))
        rtol = FREQ_RTOL if unit == "Hz" else VALUE_RTOL
        if key == "tolerance_check_change_pct":
            verdict = "not comparable" if mine is None else ("consistent" if abs(mine) < val else "inconsistent")
        else:
            verdict = _verdict(mine, val, rtol)
        if an is not None and verdict != "not comparable":
            if "estimate" in how or "bound" in how:
                verdict += f"; seed / analytic = {val / an:.2g}"
            else:
                verdict += f"; seed vs analytic: {_verdict(val, an, rtol)}"
        rows.append({
            "claim": key, "what": c["what"], "source": c["source"], "unit": unit, "seed": val, "flexmbs": mine,
            "analytic": an, "analytic_how": how, "verdict": verdict, "reason": reasons.get(key, ""),
        })
    return rows


def _first_elastic_hz(eig: dict[str, Any]) -> float | None:
    vals = [v for v in eig["arm_joints_free_hz"] if v > 1.0]
    return vals[0] if vals else None


def run(
    out_dir: str | Path,
    quick: bool = False,
    params: str | Path | ParameterSet = "arm_ti6al4v",
    overrides: dict[str, Any] | None = None,
    progress: Callable[[str], None] | None = None,
    options: ArmOptions | None = None,
    executor: Any = None,
    workers: int | None = None,
) -> ArmStudyResult:
    """Run the study and write its files into ``out_dir``.

    Parameters
    ----------
    out_dir
        Output folder (created).
    quick
        Reduced sweeps and convergence checks (CI, ``flexmbs arm --quick``).
    params
        Parameter set name, file or object; ``overrides`` as for ``--set``.
    progress
        Callback taking one message per step.
    options
        :class:`ArmOptions` (defaults: 10 mm side in plane, gravity in plane, hanging).
    executor, workers
        Where the E and density sweeps run (:func:`flexmbs.app.sweep.run_sweep`). Default: a local process
        pool; in quick mode this process (``"serial"``), as its few cheap cases cost less than starting
        workers that import Exudyn and netgen.

    Returns
    -------
    ArmStudyResult
    """
    say = progress or silent
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pset = params if isinstance(params, ParameterSet) else load_parameter_set(params, overrides)
    opts = options or ArmOptions()
    settings = solver_settings()
    claims = load_claims()
    t1, t2 = float(pset["metric_window_start_s"]), float(pset["metric_window_end_s"])
    t_off = float(pset["torque_off_time_s"])

    # 1. The seed's set-up: 1 clamped-free bending mode per link.
    say("rigid and flexible arm (1 mode per link), seed set-up")
    base = simulate_arm_pair(pset, n_modes=1, interface="clamped_free", options=opts, settings=settings)
    m = arm_metrics(base)
    spectra = m.pop("_spectra")
    spec_decay = m.pop("_spectra_free_decay", None)
    say("eigenfrequencies (joints free / locked) and beam theory")
    eig = arm_eigen(pset, opts, n_modes=1)
    eig_cb = arm_eigen(pset, opts, n_modes=2, interface="craig_bampton")

    # 2. Figure 4a: fundamental frequency vs E scale (eigen-analysis, joints free, converged Craig-Bampton basis).
    # Both sweeps run through flexmbs.app.sweep (each case builds its own model in a worker); case files
    # are kept in OUT/sweeps/.
    e_scales = [0.7, 1.0, 1.3] if quick else [0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3]
    mass_scales = [0.7, 1.0] if quick else [0.5, 0.7, 0.85, 1.0, 1.15, 1.3]
    e_def = SweepDefinition.grid("flexmbs.app.sweep_cases:arm_f1_case", {"e_scale": e_scales},
                                 {"params": pset, "options": opts, "n_modes": 2, "interface": "craig_bampton"},
                                 name="arm: first elastic frequency vs E")
    # 3. Figure 4b: RMS of u over [t1, t2] vs mass ratio (density scaled, geometry fixed); x 1 is the base run.
    m_run = [s for s in mass_scales if s != 1.0]
    m_def = SweepDefinition.grid("flexmbs.app.sweep_cases:arm_rms_case", {"density_scale": m_run},
                                 {"params": pset, "options": opts, "settings": settings, "n_modes": 1,
                                  "end_time_s": max(t2, t1 + float(pset["fft_window_s"])) + 0.5},
                                 name="arm: RMS tip vibration vs density")
    say(f"eigenfrequency at E x {', '.join(f'{s:g}' for s in e_scales)}; rigid and flexible arm to t2 at density x "
        f"{', '.join(f'{s:g}' for s in m_run)}")
    if executor is None and quick:
        executor = "serial"
    with sweep_executor(executor, workers) as ex:
        e_res = run_sweep(e_def, out / "sweeps" / "e_scale", executor=ex, progress=say, progress_interval_s=30.0)
        m_res = run_sweep(m_def, out / "sweeps" / "density_scale", executor=ex, progress=say, progress_interval_s=30.0)
    for res in (e_res, m_res):
        if res.n_failed:
            raise RuntimeError(f"{res.definition.name}: {res.n_failed} case(s) failed: {next(iter(res.errors().values()))}")
    f_vs_e = e_res.value("f1_hz", None)
    f_ref = f_vs_e[e_scales.index(1.0)]
    f1_change_pct = _pct(f_vs_e[0], f_ref)
    rms_by_scale = dict(zip(m_run, m_res.value("rms_u_m")))
    rms_vs_mass = [m["rms_u_m"] if s == 1.0 else rms_by_scale[s] for s in mass_scales]
    rms_change_pct = _pct(rms_vs_mass[0], rms_vs_mass[mass_scales.index(1.0)])

    # 4. Convergence, reported as percent change of key metrics.
    conv_rows: list[dict[str, Any]] = []
    keys = ("rms_u_m", "tip_deviation_peak_m", "elastic_tip_deflection_peak_m", "rms_elastic_vibration_m",
            "settling_time_ringing_s")

    def _conv(label: str, ref_m: dict[str, Any], new_m: dict[str, Any]) -> None:
        row: dict[str, Any] = {"change": label}
        for k in keys:
            row[f"{k} [%]"] = _pct(new_m.get(k), ref_m.get(k))
        conv_rows.append(row)

    t_conv = None if not quick else t2 + 0.5
    say("convergence: Newton tolerance 1e-7 vs 1e-6")
    ref_pair = base if t_conv is None else simulate_arm_pair(pset, options=opts, settings=settings, end_time_s=t_conv)
    ref_m = arm_metrics_partial(ref_pair)
    tol_settings = solver_settings(newton_relative_tolerance=float(pset["solver_check_relative_tolerance"]))
    tol_pair = simulate_arm_pair(pset, options=opts, settings=tol_settings, end_time_s=t_conv)
    tol_m = arm_metrics_partial(tol_pair)
    _conv("Newton rel. tolerance 1e-6 -> 1e-7", ref_m, tol_m)
    tol_change = max((abs(v) for k, v in conv_rows[-1].items() if k != "change" and v is not None), default=None)
    say("convergence: step h/2")
    h2 = solver_settings(step_s=settings.step_s / 2)
    h_pair = simulate_arm_pair(pset, options=opts, settings=h2, end_time_s=t_conv)
    _conv(f"step {settings.step_s:g} -> {settings.step_s / 2:g} s", ref_m, arm_metrics_partial(h_pair))
    for n in ([2] if quick else [2, 4]):
        for iface in ("clamped_free", "craig_bampton"):
            say(f"convergence: {n} modes per link, {iface}")
            pm = simulate_arm_pair(pset, n_modes=n, interface=iface, options=opts, settings=settings, end_time_s=t_conv,
                                   rigid=ref_pair.rigid)
            _conv(f"modes 1 clamped-free -> {n} {iface.replace('_', '-')}", ref_m, arm_metrics_partial(pm))
    if not quick:
        say("convergence: mesh 7.5 mm -> 5 mm")
        pm = simulate_arm_pair(pset, n_modes=1, options=opts, settings=settings, mesh_size_m=0.005, rigid=base.rigid)
        _conv("mesh 7.5 mm -> 5 mm (1 mode)", ref_m, arm_metrics_partial(pm))

    # 5. Independent element family: geometrically exact 2D beams vs FFRF (Craig-Bampton, converged basis).
    say("reference check: FFRF vs geometrically exact beam")
    t_chk = t1 + 0.5 if quick else None
    beam = simulate_arm_pair(pset, family="beam", options=opts, settings=settings, end_time_s=t_chk, rigid=None if quick else base.rigid)
    cb = simulate_arm_pair(pset, n_modes=2, interface="craig_bampton", options=opts, settings=settings, end_time_s=t_chk,
                           rigid=beam.rigid)
    ref_rows = []
    for label, pair in (("FFRF Craig-Bampton 2 modes", cb), ("FFRF clamped-free 1 mode", base), ("beam 2D (8 el/link)", beam)):
        d = pair.flexible.signals["link_deflection_m"]
        tt = pair.flexible.signals["time_s"]
        mask = tt <= (t_chk if t_chk else tt[-1]) + 1e-12
        ref_rows.append({"model": label, "link1_peak_deflection_m": float(np.max(np.abs(d[mask, 0]))),
                         "link2_peak_deflection_m": float(np.max(np.abs(d[mask, 1]))),
                         "wall_time_s": pair.flexible.provenance["wall_time_s"]})
    beam_row = ref_rows[-1]
    for r in ref_rows:
        r["vs_beam_link1_pct"] = _pct(r["link1_peak_deflection_m"], beam_row["link1_peak_deflection_m"])
        r["vs_beam_link2_pct"] = _pct(r["link2_peak_deflection_m"], beam_row["link2_peak_deflection_m"])

    # 6. The seed's ambiguities: the same metrics under the other documented options.
    variants = [("default: short side in plane, gravity in plane, hanging", opts),
                ("long side in plane", ArmOptions(in_plane_side="long", gravity=opts.gravity, start=opts.start)),
                ("no gravity", ArmOptions(in_plane_side=opts.in_plane_side, gravity="none", start=opts.start)),
                ("horizontal start", ArmOptions(in_plane_side=opts.in_plane_side, gravity=opts.gravity, start="horizontal"))]
    var_rows = []
    for label, vo in variants:
        say(f"option variant: {label}")
        pair = base if vo == opts else simulate_arm_pair(pset, n_modes=1, options=vo, settings=settings, end_time_s=t_conv)
        pm = arm_metrics_partial(pair)
        ev = eig if vo == opts else arm_eigen(pset, vo, n_modes=1)
        var_rows.append({"options": label, "rms_u_mm": 1e3 * pm["rms_u_m"], "tip_deviation_peak_mm": 1e3 * pm["tip_deviation_peak_m"],
                         "elastic_tip_deflection_peak_mm": 1e3 * pm["elastic_tip_deflection_peak_m"],
                         "first_elastic_mode_joints_free_hz": _first_elastic_hz(ev),
                         "first_mode_joints_locked_hz": ev["arm_joints_locked_hz"][0]})

    # 7. Claims.
    g1, g2 = link_geometry(pset, 1, opts), link_geometry(pset, 2, opts)
    eb1 = eig["link1"]["cantilever_eb_in_plane_hz"][0]
    eb2 = eig["link2"]["cantilever_eb_in_plane_hz"][0]
    pk = m["spectrum_peaks_elastic_hz"]
    zeta1 = float(pset["modal_damping_ratios"][0])
    f_el = _first_elastic_hz(eig)
    f_ring = m["spectrum_peaks_free_decay_hz"][0] if m["spectrum_peaks_free_decay_hz"] else f_el
    # zeta1 belongs to link 1's clamped-free mode (eb1); the free-joint arm mode at f_ring has the same modal
    # damping coefficient and stiffness but less effective mass, so its damping ratio is zeta1 * f_ring / eb1.
    zeta_eff = zeta1 * f_ring / eb1 if f_ring else None
    t_settle_analytic = math.log(1 / float(pset["settling_band"])) / (zeta_eff * 2 * math.pi * f_ring) if f_ring else None
    ei1 = g1.youngs_modulus_pa * g1.second_moment_in_plane_m4
    ei2 = g2.youngs_modulus_pa * g2.second_moment_in_plane_m4
    tau1, tau2 = float(pset["torque1_amplitude_n_m"]), float(pset["torque2_amplitude_n_m"])
    # Static tip deflection under the peak torques as end moments (upper-order estimate of the elastic tip deflection).
    defl_est = tau1 * g1.length_m**2 / (2 * ei1) + tau1 * g1.length_m / ei1 * g2.length_m + tau2 * g2.length_m**2 / (2 * ei2)
    cb_free = [v for v in eig_cb["arm_joints_free_hz"] if v > 1.0]
    ours = {
        "peak1_hz": cb_free[0] if len(cb_free) > 0 else None,
        "peak2_hz": cb_free[1] if len(cb_free) > 1 else None,
        "peak3_hz": cb_free[2] if len(cb_free) > 2 else None,
        "rigid_peak_hz": m["spectrum_peak_rigid_hz"],
        "tip_deflection_mm": 1e3 * m["elastic_tip_deflection_peak_m"],
        "peak_angular_error_deg": m["peak_angular_error_deg"][1],
        "peak_angular_error_joint1_deg": m["peak_angular_error_deg"][0],
        "rms_vibration_mm": 1e3 * m["rms_u_m"],
        "rise_time_rigid_s": m["rise_time_s"]["rigid"][0],
        "settling_time_flexible_s": m["settling_time_ringing_s"],
        "f1_change_at_minus30pct_e_pct": f1_change_pct,
        "rms_change_lower_mass_pct": rms_change_pct,
        "tolerance_check_change_pct": tol_change,
    }
    analytic = {
        "peak1_hz": (eb1, f"Euler-Bernoulli cantilever, link 1 in plane (link 2: {eb2:.1f} Hz); a lower bound for the free-joint arm"),
        "rigid_peak_hz": (float(pset["torque_omega_rad_s"]) / (2 * math.pi), "forcing omega / 2 pi"),
        "tip_deflection_mm": (1e3 * defl_est, "estimate: static cantilever deflection under the peak torques as end moments (EB)"),
        "settling_time_flexible_s": (t_settle_analytic, (f"ln(1/band)/(zeta_eff omega) at the ringing frequency {f_ring:.0f} Hz, zeta_eff = zeta1 f_ring / f_link1 = "
                                      f"{zeta_eff:.3f}" if f_ring else "")),
        "f1_change_at_minus30pct_e_pct": (100 * (math.sqrt(0.7) - 1), "f ~ sqrt(E)"),
    }
    ring = ", ".join(f"{v:.0f}" for v in m["spectrum_peaks_free_decay_hz"]) or "none found"
    spec_peaks = ", ".join(f"{v:.2f}" for v in m["spectrum_peaks_u_hz"]) or "none"
    reasons = {
        "peak1_hz": (f"flexmbs: first elastic mode of the free-joint arm (Craig-Bampton, 2 modes/link). A 15 x 10 mm Ti6Al4V "
                     f"link of 0.25 m cannot bend at 17.6 Hz: clamped-free it is {eb1:.0f} Hz, and joints locked the whole arm "
                     f"is {eig_cb['arm_joints_locked_hz'][0]:.1f} Hz. The spectrum of u over [t1, t1 + 1 s] has peaks at "
                     f"{spec_peaks} Hz only (forcing and pendulum); the links ring at {ring} Hz after t_off (free decay FFT)"),
        "peak2_hz": "flexmbs: second free-joint elastic mode; nothing in the arm lies near 46.3 Hz (see eigenfrequencies table)",
        "peak3_hz": "flexmbs: third free-joint elastic mode; nothing in the arm lies near 82.5 Hz",
        "rigid_peak_hz": (f"the 1 s window [t1, t1 + 1 s] mixes the 0.90 Hz pendulum transient with the 1.91 Hz forcing, which a "
                          f"Hann window cannot resolve; over the forced phase [0, t_off] the rigid tip spectrum peaks at "
                          f"{', '.join(f'{v:.2f}' for v in m['spectrum_peaks_rigid_forced_phase_hz'])} Hz"),
        "tip_deflection_mm": (f"flexmbs: peak elastic tip deflection (tip minus the kinematic tip of the flexible arm's own joint "
                              f"angles); peak |x_f - x_r| is {1e3 * m['tip_deviation_peak_m']:.3f} mm. The analytic value is an "
                              f"upper-order estimate; the seed's 2.6 mm is {2.6 / (1e3 * defl_est):.0f}x it"),
        "peak_angular_error_deg": "rigid and flexible arms differ by the link compliance only: angular errors of this size need a much softer arm",
        "peak_angular_error_joint1_deg": "as joint 2",
        "rms_vibration_mm": "premise: " + m["premise_rms_u"]["note"],
        "rise_time_rigid_s": "premise: " + m["premise_rise_time"]["note"],
        "settling_time_flexible_s": "flexmbs: the elastic ringing after t_off relative to its own peak; the seed's zeta1 = 0.02 "
        "is a link-mode ratio, so the stiffer free-joint arm mode is damped more (zeta_eff); step-size sensitive, see convergence (premise: "
        + m["premise_settling_ringing"]["note"] + "); u = x_f - x_r itself "
        + (f"settles in {m['settling_time_u_s']:.2f} s" if m["settling_time_u_s"] is not None else "does not settle before the end"),
        "f1_change_at_minus30pct_e_pct": "frequencies scale with sqrt(E): -30 % E gives -16.3 %, not -22 %",
        "rms_change_lower_mass_pct": f"density x {mass_scales[0]:g} vs x 1 (the seed does not state its mass-ratio range)",
        "tolerance_check_change_pct": "largest metric change, Newton tolerance 1e-6 -> 1e-7 (fixed step)",
    }
    claim_rows = claims_table(claims, ours, analytic, reasons)

    # 8. Files.
    say("writing tables and figures")
    metrics_json = {
        "parameters": {"name": pset.name, "origin": pset.origin, "overrides": pset.overrides},
        "options": opts.to_dict(),
        "quick": quick,
        "solver": settings.to_dict(),
        "rigid": {
            "rise_time_s": m["rise_time_s"]["rigid"],
            "spectrum_peak_hz": m["spectrum_peak_rigid_hz"],
            "linear_modes": m["rigid_linear_modes"],
            "wall_time_s": base.rigid.provenance["wall_time_s"],
        },
        "flexible": {k: v for k, v in m.items() if k not in ("spectrum_peak_rigid_hz", "rigid_linear_modes")},
        "eigenfrequencies": {"clamped_free_1_mode": eig, "craig_bampton_2_modes": eig_cb},
        "sweeps": {"e_scale": e_scales, "f1_hz": f_vs_e, "f1_change_at_lowest_e_pct": f1_change_pct,
                   "mass_scale": mass_scales, "rms_u_m": rms_vs_mass, "rms_change_at_lowest_mass_pct": rms_change_pct},
        "convergence": conv_rows,
        "reference_check": ref_rows,
        "option_variants": var_rows,
        "option_variants_note": _variants_note(var_rows, claims),
        "provenance": provenance_base(),
    }
    metrics_json["flexible"]["wall_time_s"] = base.flexible.provenance["wall_time_s"]
    atomic_write_text(out / "metrics.json", json.dumps(_jsonable(metrics_json), indent=2))
    atomic_write_text(out / "claims.csv", _csv(claim_rows))
    atomic_write_text(out / "convergence.csv", _csv(conv_rows))
    atomic_write_text(out / "reference_check.csv", _csv(ref_rows))
    atomic_write_text(out / "option_variants.csv", _csv(var_rows))
    table3 = [
        {"metric": "tip deviation peak |x_f - x_r| [mm]", "rigid": 0.0, "flexible": 1e3 * m["tip_deviation_peak_m"], "premise": "-"},
        {"metric": "elastic tip deflection peak [mm]", "rigid": 0.0, "flexible": 1e3 * m["elastic_tip_deflection_peak_m"], "premise": "tip minus kinematic tip of the flexible arm's own joint angles"},
        {"metric": "rise time theta1 to 95 % [s]", "rigid": m["rise_time_s"]["rigid"][0], "flexible": m["rise_time_s"]["flexible"][0],
         "premise": ("holds: " if m["premise_rise_time"]["holds"] else "does not hold: ") + m["premise_rise_time"]["note"]},
        {"metric": "settling time after t_off, elastic ringing [s]", "rigid": None, "flexible": m["settling_time_ringing_s"],
         "premise": ("holds: " if m["premise_settling_ringing"]["holds"] else "does not hold: ") + m["premise_settling_ringing"]["note"]},
        {"metric": "settling time after t_off, elastic tip deflection [s]", "rigid": None, "flexible": m["settling_time_elastic_s"],
         "premise": ("holds: " if m["premise_settling_elastic"]["holds"] else "does not hold: ") + m["premise_settling_elastic"]["note"]},
        {"metric": "settling time after t_off, u = x_f - x_r [s]", "rigid": None, "flexible": m["settling_time_u_s"],
         "premise": ("holds: " if m["premise_settling_u"]["holds"] else "does not hold: ") + m["premise_settling_u"]["note"]},
        {"metric": "peak angular error joint 1 / joint 2 [deg]", "rigid": 0.0, "flexible": m["peak_angular_error_deg"], "premise": "-"},
        {"metric": "RMS of u over [t1, t2] [mm]", "rigid": 0.0, "flexible": 1e3 * m["rms_u_m"],
         "premise": ("holds: " if m["premise_rms_u"]["holds"] else "does not hold: ") + m["premise_rms_u"]["note"]},
        {"metric": "RMS elastic vibration over [t1, t2] [mm]", "rigid": 0.0, "flexible": 1e3 * m["rms_elastic_vibration_m"], "premise": f"elastic tip deflection minus its {HIGHPASS_CUTOFF_HZ:g} Hz zero-phase low-pass"},
        {"metric": "spectrum peaks of u [Hz]", "rigid": m["spectrum_peak_rigid_hz"], "flexible": m["spectrum_peaks_u_hz"],
         "premise": ("holds: " if m["premise_spectrum"]["holds"] else "does not hold: ") + m["premise_spectrum"]["note"]},
        {"metric": "spectrum peaks of link 2 deflection [Hz]", "rigid": None, "flexible": m["spectrum_peaks_elastic_hz"], "premise": "1 Hz bins, parabolic interpolation, window mean removed"},
        {"metric": "rigid tip spectrum peaks over [0, t_off] [Hz]", "rigid": m["spectrum_peaks_rigid_forced_phase_hz"], "flexible": None, "premise": "3 s window resolves pendulum and forcing"},
        {"metric": "elastic ringing after t_off [Hz]", "rigid": None, "flexible": m["spectrum_peaks_free_decay_hz"], "premise": f"high-pass link deflections over 0.2 s after t_off (df = 5 Hz)"},
    ]
    atomic_write_text(out / "metrics_table.csv", _csv(table3))
    eig_rows = []
    for label, e in (("FFRF arm, 1 clamped-free mode/link", eig), ("FFRF arm, 2 Craig-Bampton modes/link", eig_cb)):
        eig_rows.append({"what": f"{label}, joints free, {opts.start}", "frequencies_hz": e["arm_joints_free_hz"]})
        eig_rows.append({"what": f"{label}, joints locked, {opts.start}", "frequencies_hz": e["arm_joints_locked_hz"]})
    for i in (1, 2):
        for k, v in eig[f"link{i}"].items():
            eig_rows.append({"what": f"link {i} {k.replace('_hz', '').replace('_', ' ')}", "frequencies_hz": v})
    eig_rows.append({"what": "rigid arm pendulum modes (linearised, damped)", "frequencies_hz": m["rigid_linear_modes"]["freq_hz"]})
    atomic_write_text(out / "eigenfrequencies.csv", _csv(eig_rows))
    sweep_rows = [{"e_scale": s, "f1_hz": f} for s, f in zip(e_scales, f_vs_e)]
    atomic_write_text(out / "sweep_e.csv", _csv(sweep_rows))
    atomic_write_text(out / "sweep_mass.csv", _csv([{"mass_ratio": s, "rms_u_m": r} for s, r in zip(mass_scales, rms_vs_mass)]))
    base.rigid.save(out / "results", "rigid")
    base.flexible.save(out / "results", "flexible")

    fig = plots.plot_joint_angles({"rigid": base.rigid, "flexible (1 mode/link)": base.flexible}, t_off_s=t_off)
    plots.save_figure(fig, out, "joint_angles")
    fig = plots.plot_tip_displacement(base.flexible.signals["time_s"], base.flexible.signals["elastic_tip_displacement_m"],
                                      window_s=(t1, t2), t_off_s=t_off)
    plots.save_figure(fig, out, "tip_displacement")
    fig = plots.plot_spectrum({"u = x_f - x_r": (spectra["u"].freq_hz, spectra["u"].amplitude),
                               "link 2 deflection": (spectra["elastic"].freq_hz, np.abs(spectra["elastic"].amplitude)),
                               "rigid tip position": (spectra["rigid"].freq_hz, spectra["rigid"].amplitude)},
                              {"u = x_f - x_r": m["spectrum_peaks_u_hz"], "link 2 deflection": m["spectrum_peaks_elastic_hz"],
                               "rigid tip position": [m["spectrum_peak_rigid_hz"]] if m["spectrum_peak_rigid_hz"] else []},
                              f_max_hz=min(150.0, float(spectra["u"].freq_hz[-1])))
    plots.save_figure(fig, out, "spectrum")
    if spec_decay is not None:
        label = "link deflections minus cubic trend, 0.2 s after t_off"
        fig = plots.plot_spectrum({label: (spec_decay.freq_hz, spec_decay.amplitude)},
                                  {label: m["spectrum_peaks_free_decay_hz"]}, f_max_hz=float(spec_decay.freq_hz[-1]))
        plots.save_figure(fig, out, "spectrum_free_decay")
    fig = plots.plot_parameter_sweep(np.array(e_scales), {"first elastic mode, joints free (Craig-Bampton 2)": np.array(f_vs_e, dtype=float),
                                                          "f_ref sqrt(E/E0)": f_ref * np.sqrt(e_scales)},
                                     "E / E0", "frequency [Hz]", title="Fundamental frequency vs stiffness", mark_x=1.0)
    plots.save_figure(fig, out, "freq_vs_e")
    fig = plots.plot_parameter_sweep(np.array(mass_scales), {"RMS of u over [t1, t2]": 1e3 * np.array(rms_vs_mass)},
                                     "mass ratio rho / rho0", "RMS [mm]", title="RMS tip vibration vs mass ratio", mark_x=1.0)
    plots.save_figure(fig, out, "rms_vs_mass")
    say("done")
    return ArmStudyResult(out, _jsonable(metrics_json), claim_rows, conv_rows)


def _variants_note(rows: list[dict[str, Any]], claims: dict[str, dict[str, Any]]) -> str:
    """Whether any documented option brings the arm near the seed's frequency and deflection."""
    f_claim = float(claims["peak1_hz"]["value"])
    d_claim = float(claims["tip_deflection_mm"]["value"])
    f_low = min(min(r["first_elastic_mode_joints_free_hz"] or math.inf, r["first_mode_joints_locked_hz"] or math.inf) for r in rows)
    d_high = max(r["elastic_tip_deflection_peak_mm"] for r in rows)
    near = f_low <= 2 * f_claim or d_high >= 0.5 * d_claim
    return (f"Lowest elastic frequency over all variants (joints free or locked): {f_low:.1f} Hz (seed: {f_claim:g} Hz); "
            f"largest elastic tip deflection: {d_high:.3f} mm (seed: {d_claim:g} mm). "
            + ("A variant comes within a factor of 2 of the seed." if near else "No variant comes within a factor of 2 of either."))


def arm_metrics_window_rms(pair: ArmPair) -> float:
    """RMS of u over [t1, t2] of a pair (a run that ends after t2)."""
    from flexmbs.app import metrics as mt

    p = pair.params
    f = pair.flexible.signals
    return mt.rms_in_window(f["time_s"], f["elastic_tip_displacement_m"], float(p["metric_window_start_s"]), float(p["metric_window_end_s"]))


def arm_metrics_partial(pair: ArmPair) -> dict[str, Any]:
    """Metrics that need no free decay (runs that stop shortly after t2)."""
    from flexmbs.app import metrics as mt
    from flexmbs.app.arm import elastic_vibration_m, forward_kinematics_m, ringing_after_cutoff_m, ringing_settling_time_s

    p = pair.params
    f, r = pair.flexible.signals, pair.rigid.signals
    t = f["time_s"]
    t1, t2 = float(p["metric_window_start_s"]), float(p["metric_window_end_s"])
    e_tip = f["tip_position_m"] - forward_kinematics_m(p, f["joint_angles_rad"])
    dx = mt.trajectory_deviation_m(f["tip_position_m"], r["tip_position_m"])
    t_off = float(p["torque_off_time_s"])
    t_ring = None
    if t[-1] >= t_off + 0.05:
        tw, ring = ringing_after_cutoff_m(t, f["link_deflection_m"], t_off, min(0.2, float(t[-1]) - t_off))
        t_ring, _ = ringing_settling_time_s(tw, ring, t_off, float(p["settling_band"]))
    return {
        "settling_time_ringing_s": t_ring,
        "rms_u_m": mt.rms_in_window(t, f["elastic_tip_displacement_m"], t1, t2),
        "tip_deviation_peak_m": float(np.max(dx[t <= t2 + 1e-12])),
        "elastic_tip_deflection_peak_m": float(np.max(np.linalg.norm(e_tip[t <= t2 + 1e-12], axis=1))),
        "rms_elastic_vibration_m": mt.rms_in_window(t, elastic_vibration_m(t, e_tip), t1,
                                                    min(t2, float(p["torque_off_time_s"]) - 2.0 / HIGHPASS_CUTOFF_HZ)),
    }


def main(argv: list[str] | None = None) -> int:
    """``python studies/arm_rigid_vs_flexible.py --out DIR [--quick]``."""
    from flexmbs.app.report import study_main

    return study_main(run, TITLE, argv)


if __name__ == "__main__":
    raise SystemExit(main())
