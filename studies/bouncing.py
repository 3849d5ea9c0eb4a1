"""Study: does the anilox roll bounce on the plate cylinder, and where do white stripes appear?

The default plate image (with a full-width non-image band) passes the nip at
100...700 m/min. For each speed: the share of time contact is lost while image
area is in the nip, the margin (minimum nip force per unit coverage relative to
the static one), and the predicted print. The resonance speeds v_k = 60 f U / k
of the in-contact symmetric modes are marked. Because whether the reference unit
bounces depends on infeed and damping, the study also finds where loss begins:
the infeed is lowered at the highest speed until contact is lost, and the loss
share there is checked against a halved step.

Run ``python studies/bouncing.py --out DIR [--quick]`` or ``flexmbs study bouncing --out DIR``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from flexmbs.app import plots
from flexmbs.app.colour_unit import print_run, unit_modes
from flexmbs.app.progress import silent
from flexmbs.app.report import ReportItem, csv_text
from flexmbs.app.simulate import atomic_write_text, provenance_base
from flexmbs.models.colour_unit import ColourUnitParams, load_colour_unit_params
from flexmbs.models.print_image import default_plate_image

TITLE = "Bouncing: contact loss and predicted print vs print speed (default plate image)"

__all__ = ["run", "TITLE", "BouncingStudy"]


@dataclass
class BouncingStudy:
    """Speeds, loss shares, margins, onset search and files."""

    out_dir: Path
    rows: list[dict[str, Any]]
    onset: list[dict[str, Any]]
    summary: dict[str, Any] = field(default_factory=dict)

    def report_items(self) -> list[ReportItem]:
        items = [
            ReportItem("figure", "Contact-loss share and margin vs print speed, resonance speeds marked", "loss_vs_speed.png",
                       str(self.summary.get("note", ""))),
            ReportItem("table", "Per speed: loss share, margin, stripes", "loss_vs_speed.csv"),
            ReportItem("figure", "Plate image and predicted print at the highest speed", "print_max_speed.png"),
            ReportItem("table", "Where loss begins: contact stiffness and damping at the highest speed", "onset.csv"),
            ReportItem("figure", "Plate image and predicted print at the first infeed that bounces", "print_onset.png"),
        ]
        return [i for i in items if (self.out_dir / i.path).exists()]


def _csv(rows: list[dict[str, Any]]) -> str:
    return csv_text(rows, digits=4)


def _print_figure(run_, image, title: str):
    pred = run_.predicted
    return plots.plot_plate_and_print(pred.plate_coverage, pred.print_coverage, pred.repeat_m, pred.width_m, pred.ds_m,
                                      pred.s_start_m, lost_mask=pred.lost_mask, stripes_s_m=run_.stripes.stripes_s_m,
                                      title=title)


def _row(label: str, speed_m_min: float, r) -> dict[str, Any]:
    return {"case": label, "speed_m_per_min": speed_m_min, "loss_share": float(r.loss.loss_share_any),
            "margin_min": float(r.loss.margin_min), "stripe_count": int(r.stripes.stripe_count),
            "image_area_lost_share": float(r.stripes.image_area_lost_share),
            "widest_stripe_m": float(r.stripes.widest_stripe_m), "wall_time_s": float(r.result.provenance["wall_time_s"])}


def _scaled(p: ColourUnitParams, a1: float, damping_scale: float) -> ColourUnitParams:
    """The unit with contact stiffness a1 and every damping value scaled."""
    unit = p.unit
    keys = [k for k in unit.keys() if "damping" in k]
    unit = unit.with_values(source="study: onset search", nip_a1_n_per_m2=a1,
                            **{k: float(unit[k]) * damping_scale for k in keys})
    rollers = [r.with_values(source="study: onset search", chain_damping_beta_s=float(r["chain_damping_beta_s"]) * damping_scale)
               for r in (p.press, p.anilox)]
    return ColourUnitParams(rollers[0], rollers[1], unit)


def run(out_dir: str | Path, quick: bool = False, progress: Callable[[str], None] | None = None,
        params: ColourUnitParams | None = None, n_segments: int = 4) -> BouncingStudy:
    """Run the study into ``out_dir`` (see module docstring)."""
    say = progress or silent
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    p = params or load_colour_unit_params()
    rep, width = float(p.unit["plate_repeat_m"]), float(p.unit["print_width_m"])
    image = default_plate_image(rep, width)
    speeds = [100.0, 400.0, 700.0] if quick else [float(v) for v in range(100, 701, 50)]
    revs = 1.0 if quick else 2.0

    say("in-contact modes (resonance speeds)")
    modes = unit_modes(p, "contact", "press", n_segments, n_modes=16)
    f_sym = [r["freq_hz"] for r in modes.rows("x") if r["symmetry"] == "symmetric"][:2]
    v_max = max(speeds)
    resonances = []
    for f in f_sym:
        for k in range(1, 200):
            v_k = 60.0 * f * rep / k
            if v_k < min(speeds) * 0.9:
                break
            if v_k <= v_max * 1.05:
                resonances.append({"mode_hz": f, "k": k, "speed_m_per_min": v_k})

    rows, runs = [], {}
    for v in speeds:
        say(f"printing at {v:g} m/min, {revs:g} revolutions")
        v_ms = v / 60.0
        r = print_run(p, image, v_ms, revs * rep / v_ms, n_segments)
        runs[v] = r
        rows.append(_row("default", v, r))
    atomic_write_text(out / "loss_vs_speed.csv", _csv(rows))
    first_loss = next((r["speed_m_per_min"] for r in rows if r["loss_share"] > 0), None)

    # Where does loss begin? With a linear contact law the margin does not depend on the infeed (force and
    # its modulation both scale with the overlap), so the search runs over what does matter: the contact
    # stiffness a1 (over its plausible range) and a common scale on all damping (bearings, nip, rollers).
    a1_grid = [2e6, 4e7] if quick else [2e6, 5e6, 1e7, 2e7, 4e7]
    damping_scales = [1.0, 0.0] if quick else [1.0, 0.5, 0.2, 0.05]
    onset_rows, onset_run = [], None
    for scale in damping_scales:
        for a1 in a1_grid:
            say(f"onset search at {v_max:g} m/min: a1 = {a1:.2g} N/m^2, damping x {scale:g}")
            q = _scaled(p, a1, scale)
            r = print_run(q, image, v_max / 60.0, revs * rep / (v_max / 60.0), n_segments)
            row = _row(f"a1 {a1:.2g}, damping x {scale:g}", v_max, r)
            row.update({"a1_n_per_m2": a1, "damping_scale": scale})
            onset_rows.append(row)
            if r.loss.loss_share_any > 0 and onset_run is None:
                onset_run = ((a1, scale), r)
    step_check = None
    if onset_run is not None and not quick:
        (a1, scale), r1 = onset_run
        say(f"step check at the onset (a1 {a1:.2g}, damping x {scale:g}): h = 5e-5 s")
        r2 = print_run(_scaled(p, a1, scale), image, v_max / 60.0, revs * rep / (v_max / 60.0), n_segments, step_s=5e-5)
        step_check = {"a1_n_per_m2": a1, "damping_scale": scale, "loss_share_h1e-4": float(r1.loss.loss_share_any),
                      "loss_share_h5e-5": float(r2.loss.loss_share_any),
                      "margin_h1e-4": float(r1.loss.margin_min), "margin_h5e-5": float(r2.loss.margin_min)}
    say("infeed check: the margin with a linear law does not depend on the infeed")
    r_inf = print_run(ColourUnitParams(p.press, p.anilox, p.unit.with_values(source="study: infeed check", nip_infeed_m=10e-6)),
                      image, v_max / 60.0, revs * rep / (v_max / 60.0), n_segments)
    infeed_check = {"infeed_um": 10.0, "margin": float(r_inf.loss.margin_min),
                    "margin_default_infeed": float(rows[-1]["margin_min"])}
    atomic_write_text(out / "onset.csv", _csv(onset_rows))

    # Figures.
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 5.5), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.plot(speeds, [100 * r["loss_share"] for r in rows], "o-", ms=4)
    ax1.set_ylabel("contact lost [% of time]")
    ax2.plot(speeds, [r["margin_min"] for r in rows], "s-", ms=4, color="tab:green")
    ax2.set_ylabel("margin: min force / static")
    ax2.set_xlabel("print speed [m/min]")
    for a in (ax1, ax2):
        a.grid(alpha=0.3)
        for res in resonances:
            a.axvline(res["speed_m_per_min"], color="tab:red", lw=0.7, ls=":")
    for res in resonances:
        ax1.annotate(f"{res['mode_hz']:.0f} Hz / {res['k']}", (res["speed_m_per_min"], ax1.get_ylim()[1]), fontsize=6,
                     rotation=90, va="top", ha="right")
    ax1.set_title("Default plate image: contact loss vs speed (dotted: v_k = 60 f U / k)")
    plots.save_figure(fig, out, "loss_vs_speed")
    plots.save_figure(_print_figure(runs[v_max], image, f"{v_max:g} m/min, infeed {p.unit['nip_infeed_m'] * 1e6:g} um"),
                      out, "print_max_speed")
    if onset_run is not None:
        (a1, scale), r = onset_run
        plots.save_figure(_print_figure(r, image, f"{v_max:g} m/min, a1 {a1:.2g} N/m^2, damping x {scale:g}: bouncing"),
                          out, "print_onset")

    note = (f"Default unit (infeed {p.unit['nip_infeed_m'] * 1e6:g} um): "
            + (f"contact is first lost at {first_loss:g} m/min. " if first_loss else
               f"no contact loss from {min(speeds):g} to {v_max:g} m/min; smallest margin "
               f"{min(r['margin_min'] for r in rows):.2f} (at {rows[int(np.argmin([r['margin_min'] for r in rows]))]['speed_m_per_min']:g} m/min). ")
            + (f"At {v_max:g} m/min loss begins at a1 = {onset_run[0][0]:.2g} N/m^2 with damping x {onset_run[0][1]:g} "
               f"(first bouncing case of the search, ordered by damping)." if onset_run else
               f"No loss at {v_max:g} m/min over a1 {a1_grid[0]:.2g}-{a1_grid[-1]:.2g} N/m^2 and damping x "
               f"{damping_scales[-1]:g}-{damping_scales[0]:g}.")
            + f" Margin at infeed 10 um: {infeed_check['margin']:.3f} vs {infeed_check['margin_default_infeed']:.3f} at the default "
              "(linear law: independent of the infeed).")
    summary = {"speeds_m_per_min": speeds, "rows": rows, "first_loss_speed_m_per_min": first_loss,
               "resonance_speeds": resonances, "in_contact_symmetric_x_modes_hz": f_sym, "onset": onset_rows,
               "onset_step_check": step_check, "infeed_check": infeed_check, "note": note, "provenance": provenance_base()}
    atomic_write_text(out / "bouncing.json", json.dumps(summary, indent=2, default=float))
    say("done")
    return BouncingStudy(out, rows, onset_rows, summary)


def main(argv: list[str] | None = None) -> int:
    """``python studies/bouncing.py --out DIR [--quick]``."""
    from flexmbs.app.report import study_main

    return study_main(run, TITLE, argv)


if __name__ == "__main__":
    raise SystemExit(main())
