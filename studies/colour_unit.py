"""Study: installed and in-contact modes of the colour unit against seed 000 (103 / 133 / 138 Hz).

Two rollers in contact have two coupled bending modes per plane: one in phase
(between the single-roller modes) and one in anti-phase (above both, rising with
the contact stiffness). The seed saw one peak at 138 Hz, above both installed
modes, and explained it by bearings stiffened 50 % under the nip preload. This
study maps both coupled modes over the contact stiffness a1 and the bearing
stiffening factor, finds which combinations put a coupled mode at 138 Hz, and
states what a measurement would have to show to tell the hypotheses apart.

Run ``python studies/colour_unit.py --out DIR [--quick]`` or
``flexmbs study colour_unit --out DIR``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from flexmbs.app import plots
from flexmbs.app.colour_unit import modes_summary, seed_measured, unit_frf, unit_modes
from flexmbs.app.progress import silent
from flexmbs.app.report import ReportItem, csv_text
from flexmbs.app.simulate import atomic_write_text, provenance_base
from flexmbs.models.colour_unit import ColourUnitParams, load_colour_unit_params

TITLE = "Colour unit: installed and in-contact modes vs seed 000 (103 / 133 / 138 Hz)"

__all__ = ["run", "TITLE", "ColourUnitStudy", "MATCH_RTOL"]

MATCH_RTOL = 0.02
"""A coupled mode 'explains' 138 Hz when it lies within 2 % of it (the chain's N = 4 error vs Timoshenko
is 0.7-1.6 % installed, and the seed's peak is read from a plot)."""


@dataclass
class ColourUnitStudy:
    """What the study computed, plus its folder."""

    out_dir: Path
    summary: dict[str, Any]
    sweep: list[dict[str, Any]]
    explains: list[dict[str, Any]]
    files: dict[str, str] = field(default_factory=dict)

    def report_items(self) -> list[ReportItem]:
        items = [
            ReportItem("table", "Modes: chain (N = 4) vs Timoshenko FE vs seed 000", "modes_table.csv"),
            ReportItem("figure", "Coupled x modes in contact over contact stiffness and bearing stiffening", "coupled_modes.png",
                       "Solid: in-phase, dashed: anti-phase; the band marks 138 Hz +- 2 %."),
            ReportItem("table", "Combinations with a coupled mode at 138 Hz (+- 2 %)", "explains_138hz.csv"),
            ReportItem("figure", "Drive-point accelerance of the press cylinder: the two hypotheses", "frf_hypotheses.png"),
            ReportItem("table", "Coupled modes vs infeed (linear contact law, linear bearings)", "infeed_check.csv"),
            ReportItem("table", "Bearings stiffened by their static load (Hertz law k ~ F^p) vs infeed and contact "
                       "stiffness", "bearing_load_law.csv", str(self.summary.get("bearing_load_law", {}).get("text", ""))),
            ReportItem("text", "What a measurement would have to show", text=str(self.summary.get("verdict", ""))),
        ]
        return [i for i in items if not i.path or (self.out_dir / i.path).exists()]


def _csv(rows: list[dict[str, Any]]) -> str:
    return csv_text(rows, digits=4)


def _coupled(params: ColourUnitParams, n_segments: int) -> dict[str, float | None]:
    """Lowest in-phase and anti-phase symmetric x modes in contact (the ones a centre hammer excites)."""
    table = unit_modes(params, "contact", "press", n_segments, n_modes=16)
    sym = [r for r in table.rows("x") if r["symmetry"] == "symmetric"]
    inphase = [r["freq_hz"] for r in sym if r["phase"] == "in-phase"]
    anti = [r["freq_hz"] for r in sym if r["phase"] == "anti-phase"]
    return {"in_phase_hz": inphase[0] if inphase else None, "anti_phase_hz": anti[0] if anti else None,
            "x_modes_hz": [r["freq_hz"] for r in table.rows("x")][:4]}


def run(out_dir: str | Path, quick: bool = False, progress: Callable[[str], None] | None = None,
        params: ColourUnitParams | None = None, n_segments: int = 4) -> ColourUnitStudy:
    """Run the study into ``out_dir`` (see module docstring)."""
    say = progress or silent
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    p = params or load_colour_unit_params()
    seed = seed_measured()
    f_contact = float(seed["contact_hz"]["value"][0])

    say("modes: free-free, installed, in contact")
    summary = modes_summary(p, n_segments)
    rows = []
    for r in ("press", "anilox"):
        e = summary["free"][r]
        rows.append({"configuration": f"free-free {r}", "chain_hz": "; ".join(f"{v:.1f}" for v in e["chain_hz"]),
                     "timoshenko_hz": "; ".join(f"{v:.1f}" for v in e["timoshenko_hz"]),
                     "seed_hz": "; ".join(f"{v:g}" for v in e.get("seed_hz", [])) or "n/a"})
    for r in ("press", "anilox"):
        e = summary["installed"][r]
        rows.append({"configuration": f"installed {r} (x)", "chain_hz": "; ".join(f"{v:.1f}" for v in e["chain_x_hz"][:2]),
                     "timoshenko_hz": "; ".join(f"{v:.1f}" for v in e["timoshenko_x_hz"][:2]),
                     "seed_hz": f"{e['seed_hz'][0]:g}"})
    rows.append({"configuration": "in contact (x)", "chain_hz": "; ".join(f"{m['freq_hz']:.1f} {m['phase']}" for m in summary["contact"]["modes_x"]),
                 "timoshenko_hz": "n/a", "seed_hz": f"{f_contact:g}"})
    atomic_write_text(out / "modes_table.csv", _csv(rows))

    a1_values = np.geomspace(2e6, 4e7, 4 if quick else 11)
    factors = [1.0, 1.5] if quick else [1.0, 1.25, 1.5]
    sweep = []
    for fac in factors:
        for a1 in a1_values:
            say(f"contact modes: a1 = {a1:.3g} N/m^2, bearing stiffening x {fac:g}")
            q = ColourUnitParams(p.press, p.anilox, p.unit.with_values(source="study: sweep", nip_a1_n_per_m2=float(a1),
                                                                    bearing_stiffening_factor=float(fac)))
            c = _coupled(q, n_segments)
            sweep.append({"a1_n_per_m2": float(a1), "bearing_stiffening": float(fac), "in_phase_hz": c["in_phase_hz"],
                          "anti_phase_hz": c["anti_phase_hz"]})
    atomic_write_text(out / "coupled_modes.csv", _csv(sweep))
    explains = []
    for r in sweep:
        for kind in ("in_phase_hz", "anti_phase_hz"):
            f = r[kind]
            if f is not None and abs(f - f_contact) <= MATCH_RTOL * f_contact:
                explains.append({"a1_n_per_m2": r["a1_n_per_m2"], "bearing_stiffening": r["bearing_stiffening"],
                                 "mode": kind.replace("_hz", "").replace("_", "-"), "freq_hz": f,
                                 "other_coupled_mode_hz": r["anti_phase_hz" if kind == "in_phase_hz" else "in_phase_hz"]})
    atomic_write_text(out / "explains_138hz.csv", _csv(explains or [{"a1_n_per_m2": "none", "bearing_stiffening": "",
                                                                     "mode": "", "freq_hz": "", "other_coupled_mode_hz": ""}]))

    # The two hypotheses side by side: drive-point FRF at the press centre.
    inphase_ok = [e for e in explains if e["mode"] == "in-phase"]
    anti_ok = [e for e in explains if e["mode"] == "anti-phase" and e["bearing_stiffening"] == 1.0]
    hyp: dict[str, ColourUnitParams] = {}
    if inphase_ok:
        e = inphase_ok[0]
        hyp[f"A: in-phase at 138 Hz (a1 = {e['a1_n_per_m2']:.2g}, bearings x {e['bearing_stiffening']:g})"] = ColourUnitParams(
            p.press, p.anilox, p.unit.with_values(nip_a1_n_per_m2=e["a1_n_per_m2"], bearing_stiffening_factor=e["bearing_stiffening"]))
    if anti_ok:
        e = anti_ok[0]
        hyp[f"B: anti-phase at 138 Hz (a1 = {e['a1_n_per_m2']:.2g}, no stiffening)"] = ColourUnitParams(
            p.press, p.anilox, p.unit.with_values(nip_a1_n_per_m2=e["a1_n_per_m2"], bearing_stiffening_factor=1.0))
    spectra = {}
    dominant: dict[str, dict[str, float]] = {}
    for label, q in hyp.items():
        say(f"FRF: {label}")
        res, names = unit_frf(q, "contact", "press", n_segments, np.linspace(60.0, 260.0, 2001), "x")
        i_press = names.index(f"press_{len(names) // 4}_x")
        i_anilox = names.index(f"anilox_{len(names) // 4}_x")
        spectra[label + " - press"] = (res.freq_hz, res.magnitude[i_press])
        spectra[label + " - anilox (transfer)"] = (res.freq_hz, res.magnitude[i_anilox])
        # Which peak dominates the press drive point below 160 Hz (where the seed saw one peak)?
        band = res.freq_hz <= 160.0
        mag = res.magnitude[i_press][band]
        k = int(np.argmax(mag))
        near = np.abs(res.freq_hz[band] - f_contact) <= MATCH_RTOL * f_contact
        dominant[label[:1]] = {"dominant_peak_hz": float(res.freq_hz[band][k]),
                               "peak_near_138_over_dominant": float(np.max(mag[near]) / mag[k])}
    if spectra:
        fig = plots.plot_spectrum(spectra, None, f_max_hz=260.0)
        ax = fig.axes[0]
        ax.set_ylabel("accelerance [m/(s^2 N)] (x 1e3 scale)")
        ax.axvline(f_contact, color="0.4", ls=":", lw=1)
        plots.save_figure(fig, out, "frf_hypotheses")

    # Figure: coupled modes over a1.
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 4.5), layout="constrained")
    ax = fig.subplots()
    for fac in factors:
        sel = [r for r in sweep if r["bearing_stiffening"] == fac]
        a1s = [r["a1_n_per_m2"] for r in sel]
        l1 = ax.semilogx(a1s, [r["in_phase_hz"] or np.nan for r in sel], "o-", ms=3, label=f"in-phase, bearings x {fac:g}")[0]
        ax.semilogx(a1s, [r["anti_phase_hz"] or np.nan for r in sel], "s--", ms=3, color=l1.get_color(), label=f"anti-phase, bearings x {fac:g}")
    ax.axhspan(f_contact * (1 - MATCH_RTOL), f_contact * (1 + MATCH_RTOL), color="tab:red", alpha=0.15, label="seed 138 Hz +- 2 %")
    for r, key in (("press", "press_installed_hz"), ("anilox", "anilox_installed_hz")):
        ax.axhline(seed[key]["value"][0], color="0.5", lw=0.8, ls=":")
    ax.set_xlabel("contact stiffness a1 [N/m^2]")
    ax.set_ylabel("frequency [Hz]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    plots.save_figure(fig, out, "coupled_modes")

    # Does the overlap move the coupled modes? (linear law and bearings: it should not)
    infeed_rows = []
    for infeed in (25e-6, 50e-6, 100e-6):
        say(f"contact modes at infeed {infeed * 1e6:g} um")
        q = ColourUnitParams(p.press, p.anilox, p.unit.with_values(source="study: infeed", nip_infeed_m=infeed))
        c = _coupled(q, n_segments)
        infeed_rows.append({"infeed_um": infeed * 1e6, "in_phase_hz": c["in_phase_hz"], "anti_phase_hz": c["anti_phase_hz"]})
    atomic_write_text(out / "infeed_check.csv", _csv(infeed_rows))
    spread = max(abs(r["in_phase_hz"] - infeed_rows[1]["in_phase_hz"]) / infeed_rows[1]["in_phase_hz"] for r in infeed_rows)
    summary["infeed_check"] = {"rows": infeed_rows, "max_relative_change": spread}

    # Is the seed's +50 % bearing stiffening under the nip preload physical? Bearings whose stiffness follows
    # their static radial load (k = k0 (F/W)^p, W the roller's weight share; models/bearings.py).
    from flexmbs.app.colour_unit import prepare, unit_model

    law_rows = []
    for a1 in (float(p.unit["nip_a1_n_per_m2"]), 4.0e7):
        for infeed in (50e-6, 100e-6, 200e-6):
            for law, exponent in (("constant", 0.0), ("roller (1/9)", 1.0 / 9.0), ("ball (1/3)", 1.0 / 3.0)):
                say(f"bearing load law {law}: a1 {a1:g}, infeed {infeed * 1e6:g} um")
                q = ColourUnitParams(p.press, p.anilox, p.unit.with_values(
                    source="study: bearing load law", nip_a1_n_per_m2=a1, nip_infeed_m=infeed,
                    bearing_load_exponent=exponent))
                model = unit_model(q, "contact", n_segments=n_segments)
                prepare(model)
                pre = model.info.get("bearing_preload")
                recs = model.handles["bearing_records"]
                press_scale = (max(s_ for s_, r in zip(pre["stiffness_scale"], recs) if r["roller"] == "press")
                               if pre else 1.0)
                c = _coupled(q, n_segments)
                law_rows.append({"a1_n_per_m2": a1, "infeed_um": infeed * 1e6, "bearing_law": law, "exponent": exponent,
                                 "press_bearing_stiffness_scale": press_scale,
                                 "press_bearing_load_over_weight": (max(x for x, r in zip(pre["load_ratio"], recs)
                                                                        if r["roller"] == "press") if pre else None),
                                 "in_phase_hz": c["in_phase_hz"], "anti_phase_hz": c["anti_phase_hz"]})
    atomic_write_text(out / "bearing_load_law.csv", _csv(law_rows))
    default_ball = next(r for r in law_rows if r["bearing_law"].startswith("ball") and r["infeed_um"] == 50.0
                        and r["a1_n_per_m2"] == float(p.unit["nip_a1_n_per_m2"]))
    stiff_ball = [r for r in law_rows if r["bearing_law"].startswith("ball") and r["a1_n_per_m2"] == 4.0e7]
    reach = [r for r in stiff_ball if r["press_bearing_stiffness_scale"] >= 1.5]
    law_text = (
        f"At the seed's 50 um infeed and a1 = {default_ball['a1_n_per_m2']:g} N/m^2, ball bearings whose stiffness "
        f"follows their load stiffen by {100 * (default_ball['press_bearing_stiffness_scale'] - 1):.1f} % "
        f"(press; its radial load is {default_ball['press_bearing_load_over_weight']:.3f}x its weight share); roller bearings "
        "less. The seed's +50 % needs the radial load at 3.4x the weight share (ball law) or about 38x (roller law): "
        + (f"with a1 = 4e7 N/m^2 it is reached only at {reach[0]['infeed_um']:g} um infeed "
           f"({reach[0]['press_bearing_stiffness_scale']:.2f}x, in-phase mode {reach[0]['in_phase_hz']:.1f} Hz)."
           if reach else "not reached with a1 <= 4e7 N/m^2 and infeed <= 200 um.")
        + " A load-stiffened bearing makes the coupled modes rise with the infeed, which is the test that decides.")
    summary["bearing_load_law"] = {"rows": law_rows, "text": law_text}

    needs_stiffening = not any(e["bearing_stiffening"] == 1.0 for e in explains)
    summary["press_drive_point_dominant_peak"] = dominant
    fr_note = ""
    if "A" in dominant and "B" in dominant:
        fr_note = (f" At the press drive point (60-160 Hz) hypothesis A's dominant peak is at {dominant['A']['dominant_peak_hz']:.0f} Hz; "
                   f"B's is at {dominant['B']['dominant_peak_hz']:.0f} Hz, its 138 Hz peak only "
                   f"{100 * dominant['B']['peak_near_138_over_dominant']:.0f} % of it. If the measured press drive point "
                   "showed one dominant peak at 138 Hz, that favours A (the seed's explanation); a soft contact would "
                   "show its in-phase peak near 110 Hz.")
    verdict = (
        f"{len(explains)} of {len(sweep)} combinations put a coupled x mode within 2 % of {f_contact:g} Hz. "
        + ("Without bearing stiffening none does: the seed's explanation is needed in this model. "
           if needs_stiffening else
           "Some do so without any bearing stiffening (the anti-phase mode of a soft contact): the seed's "
           "explanation is not needed to match the frequency. ")
        + fr_note + " "
        + "To decide, a measurement would have to show (1) the phase between press and anilox at the nip: "
          "in phase (hypothesis A: stiff contact, stiffer bearings) or opposed (B: soft contact); (2) a second "
          "coupled peak: A puts the anti-phase mode far above, B puts the in-phase mode between 103 and 133 Hz; "
          f"(3) the dependence on infeed: with a linear contact law and linear bearings the coupled modes do not "
          f"move with the overlap (computed: {100 * spread:.3f} % from 25 to 100 um), while preload-stiffened bearings (A) "
          f"rise with it. " + law_text
    )
    summary["verdict"] = verdict
    summary["needs_bearing_stiffening"] = needs_stiffening
    summary["explains_138hz"] = explains
    summary["provenance"] = provenance_base()
    atomic_write_text(out / "colour_unit.json", json.dumps(summary, indent=2, default=float))
    say("done")
    return ColourUnitStudy(out, summary, sweep, explains)


def main(argv: list[str] | None = None) -> int:
    """``python studies/colour_unit.py --out DIR [--quick]``."""
    from flexmbs.app.report import study_main

    return study_main(run, TITLE, argv)


if __name__ == "__main__":
    raise SystemExit(main())
