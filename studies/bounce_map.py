"""Study: bounce stability map, contact loss over print speed x one design parameter.

For every print speed (100...700 m/min) and every value of one design parameter
(``nip_a1_n_per_m2`` contact stiffness (default), ``press_bearing_stiffness_x_n_per_m``
or ``nip_infeed_m``), the colour unit prints the default plate image for two plate
revolutions (:func:`flexmbs.app.sweep_cases.bounce_case`); the contact-loss share
and the margin (minimum nip force per unit coverage relative to the static one)
are drawn as colour maps. The resonance speeds v_k = 60 f U / k of the first two
symmetric in-contact x modes, computed for each parameter value, are overlaid as
lines, and the bounce-free region (no contact loss under image) is hatched.

All cases run through :func:`flexmbs.app.sweep.run_sweep` (process pool by
default; ``executor="dask-local"`` or a scheduler address for a cluster). The
case files stay in ``OUT/sweep_bounce`` and ``OUT/sweep_modes``.

Run ``python studies/bounce_map.py --out DIR [--quick] [--parameter KEY]`` or
``flexmbs study bounce_map --out DIR``.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from flexmbs.app import plots
from flexmbs.app.progress import silent
from flexmbs.app.report import ReportItem, csv_text
from flexmbs.app.simulate import atomic_write_text, provenance_base
from flexmbs.app.sweep import SweepDefinition, run_sweep, sweep_executor
from flexmbs.models.colour_unit import load_colour_unit_params

TITLE = "Bounce stability map: contact loss over print speed and a design parameter"

__all__ = ["run", "TITLE", "BounceMap", "PARAMETERS"]

PARAMETERS: dict[str, dict[str, Any]] = {
    "nip_a1_n_per_m2": {"label": "contact stiffness a1 [N/m$^2$]", "log": True, "scale": 1.0,
                        "full": list(np.geomspace(2e6, 4e7, 9)), "quick": [2e6, 1e7, 4e7]},
    "press_bearing_stiffness_x_n_per_m": {"label": "press bearing stiffness x [N/m]", "log": True, "scale": 1.0,
                                          "full": list(np.geomspace(1e7, 1e8, 7)), "quick": [1e7, 3e7, 1e8]},
    "nip_infeed_m": {"label": "nip infeed [um]", "log": False, "scale": 1e6,
                     "full": list(np.linspace(10e-6, 90e-6, 9)), "quick": [10e-6, 50e-6, 90e-6]},
}
"""The design parameters of the map, with their axis label and default values (full and quick)."""

SPEEDS_FULL = [float(v) for v in range(100, 701, 50)]
SPEEDS_QUICK = [100.0, 400.0, 700.0]


@dataclass
class BounceMap:
    """The map: grid, loss share, margin, resonance lines and files."""

    out_dir: Path
    parameter: str
    values: list[float]
    speeds_m_per_min: list[float]
    loss_share: np.ndarray
    margin_min: np.ndarray
    resonances: list[dict[str, Any]]
    summary: dict[str, Any] = field(default_factory=dict)

    @property
    def bounce_free(self) -> np.ndarray:
        """(n_values, n_speeds) True where no contact was lost under image."""
        return np.isfinite(self.loss_share) & (self.loss_share == 0.0)

    def report_items(self) -> list[ReportItem]:
        items = [
            ReportItem("figure", f"Contact-loss share and margin over print speed and {self.parameter} "
                       "(hatched: bounce-free; lines: v_k = 60 f U / k)", "bounce_map.png", str(self.summary.get("note", ""))),
            ReportItem("table", "Map: loss share, margin, stripes per case", "bounce_map.csv"),
            ReportItem("table", "Resonance speeds per parameter value", "resonance_speeds.csv"),
        ]
        return [i for i in items if (self.out_dir / i.path).exists()]


def _csv(rows: list[dict[str, Any]]) -> str:
    return csv_text(rows, digits=6, none="")


def _edges(v: np.ndarray, log: bool) -> np.ndarray:
    """Cell edges around the centres ``v`` (midpoints; in log space if ``log``)."""
    x = np.log(v) if log else np.asarray(v, dtype=float)
    if x.size == 1:
        d = 0.1 * abs(x[0]) if not log else 0.1
        e = np.array([x[0] - d, x[0] + d])
    else:
        mid = 0.5 * (x[1:] + x[:-1])
        e = np.concatenate([[x[0] - (mid[0] - x[0])], mid, [x[-1] + (x[-1] - mid[-1])]])
    return np.exp(e) if log else e


def resonance_speeds(values: Sequence[float], modes_hz: Sequence[Sequence[float]], repeat_m: float,
                     speed_range: tuple[float, float], max_harmonic: int) -> list[dict[str, Any]]:
    """v_k = 60 f U / k for each parameter value, mode and k <= ``max_harmonic`` inside ``speed_range``."""
    lo, hi = speed_range
    rows = []
    for v, fs in zip(values, modes_hz):
        for m, f in enumerate(fs):
            for k in range(1, max_harmonic + 1):
                s = 60.0 * f * repeat_m / k
                if lo <= s <= hi:
                    rows.append({"value": float(v), "mode": m + 1, "mode_hz": float(f), "k": k, "speed_m_per_min": s})
    return rows


def plot_bounce_map(result: "BounceMap", info: dict[str, Any], ax=None):
    """Loss share and margin maps with resonance lines and the bounce-free region (returns the figure)."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    spec = info
    scale = float(spec["scale"])
    speeds = np.asarray(result.speeds_m_per_min, dtype=float)
    vals = np.asarray(result.values, dtype=float)
    xe = _edges(speeds, False)
    ye = _edges(vals, bool(spec["log"])) * scale
    fig = Figure(figsize=(11, 4.8), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    free = result.bounce_free.astype(float)
    panels = ((axes[0], 100.0 * result.loss_share, "contact lost [% of time]", "magma_r", (0.0, None)),
              (axes[1], result.margin_min, "margin: min force / static", "viridis", (0.0, 1.0)))
    for a, data, label, cmap, (vmin, vmax) in panels:
        mesh = a.pcolormesh(xe, ye, np.ma.masked_invalid(data), cmap=cmap, vmin=vmin,
                            vmax=vmax if vmax is not None else max(float(np.nanmax(data)) if np.isfinite(data).any() else 1.0, 1e-3),
                            shading="flat")
        fig.colorbar(mesh, ax=a, label=label)
        _mark_free(a, xe, ye, free > 0.5)
        by_line: dict[tuple[int, int], list[tuple[float, float]]] = {}
        for r in result.resonances:
            by_line.setdefault((r["mode"], r["k"]), []).append((r["speed_m_per_min"], r["value"] * scale))
        for (m, k), pts in sorted(by_line.items()):
            pts.sort(key=lambda p: p[1])
            xs, ys = zip(*pts)
            a.plot(xs, ys, color="tab:cyan" if m == 1 else "tab:red", lw=0.8, ls="-" if m == 1 else "--")
            if a is axes[0] and m == 1:
                a.annotate(f"{k}", (xs[-1], ys[-1]), fontsize=6, color="k", ha="center", va="bottom")
        a.set_xlim(xe[0], xe[-1])
        a.set_ylim(ye[0], ye[-1])
        if spec["log"]:
            a.set_yscale("log")
        a.set_xlabel("print speed [m/min]")
    axes[0].set_ylabel(spec["label"])
    handles = [Patch(facecolor="none", hatch="//", edgecolor="0.25", label="bounce-free (outlined white)"),
               plots_line("tab:cyan", "-", "mode 1 (sym. x): v_k, k labelled"),
               plots_line("tab:red", "--", "mode 2 (sym. x): v_k")]
    axes[1].legend(handles=handles, loc="lower right", fontsize=7, framealpha=0.8)
    fig.suptitle(f"Bounce map, default plate image, {info.get('revolutions', 2):g} revolutions per case")
    return fig


def _mark_free(ax, xe: np.ndarray, ye: np.ndarray, free: np.ndarray) -> None:
    """Hatch the bounce-free cells and outline the region (cell edges between free and not free)."""
    from matplotlib.patches import Rectangle

    ny, nx = free.shape
    for j in range(ny):
        for i in range(nx):
            if free[j, i]:
                ax.add_patch(Rectangle((xe[i], ye[j]), xe[i + 1] - xe[i], ye[j + 1] - ye[j], fill=False, hatch="//",
                                       edgecolor="0.25", linewidth=0.0))
    seg_kw = {"color": "white", "lw": 2.0}
    for j in range(ny):
        for i in range(nx):
            if not free[j, i]:
                continue
            if i == 0 or not free[j, i - 1]:
                ax.plot([xe[i], xe[i]], [ye[j], ye[j + 1]], **seg_kw)
            if i == nx - 1 or not free[j, i + 1]:
                ax.plot([xe[i + 1], xe[i + 1]], [ye[j], ye[j + 1]], **seg_kw)
            if j == 0 or not free[j - 1, i]:
                ax.plot([xe[i], xe[i + 1]], [ye[j], ye[j]], **seg_kw)
            if j == ny - 1 or not free[j + 1, i]:
                ax.plot([xe[i], xe[i + 1]], [ye[j + 1], ye[j + 1]], **seg_kw)


def plots_line(color: str, ls: str, label: str):
    from matplotlib.lines import Line2D

    return Line2D([], [], color=color, ls=ls, label=label)


def run(out_dir: str | Path, quick: bool = False, progress: Callable[[str], None] | None = None,
        parameter: str = "nip_a1_n_per_m2", values: Sequence[float] | None = None,
        speeds_m_per_min: Sequence[float] | None = None, revolutions: float = 2.0, n_segments: int = 4,
        max_harmonic: int = 12, executor: Any = None, workers: int | None = None) -> BounceMap:
    """Run the map into ``out_dir`` (see module docstring).

    Parameters
    ----------
    parameter
        One of :data:`PARAMETERS`.
    values, speeds_m_per_min
        The grid (default: that of ``parameter``, 13 speeds; quick: 3 x 3).
    max_harmonic
        Highest k of the resonance lines drawn.
    executor, workers
        As for :func:`flexmbs.app.sweep.run_sweep`.
    """
    from flexmbs.models.parameters import ParameterError

    if parameter not in PARAMETERS:
        import difflib

        close = difflib.get_close_matches(parameter, list(PARAMETERS), n=3, cutoff=0.3)
        raise ParameterError(f"bounce map parameter '{parameter}' is not allowed; allowed: {', '.join(close or PARAMETERS)}")
    say = progress or silent
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    spec = PARAMETERS[parameter]
    vals = [float(v) for v in (values if values is not None else spec["quick" if quick else "full"])]
    speeds = [float(v) for v in (speeds_m_per_min if speeds_m_per_min is not None else (SPEEDS_QUICK if quick else SPEEDS_FULL))]
    p0 = load_colour_unit_params(overrides={parameter: vals[0]})  # fail early on a bad value
    repeat_m = float(p0.unit["plate_repeat_m"])

    modes_def = SweepDefinition.from_list("flexmbs.app.sweep_cases:contact_modes_case", [{parameter: v} for v in vals],
                                          {"n_segments": n_segments}, name=f"in-contact modes over {parameter}")
    bounce_def = SweepDefinition.grid("flexmbs.app.sweep_cases:bounce_case", {parameter: vals, "speed_m_per_min": speeds},
                                      {"revolutions": revolutions, "n_segments": n_segments},
                                      name=f"bounce over speed x {parameter}")
    with sweep_executor(executor, workers) as ex:
        say(f"in-contact modes for {len(vals)} values of {parameter}")
        modes = run_sweep(modes_def, out / "sweep_modes", executor=ex, progress=say)
        say(f"{len(bounce_def)} print runs ({len(vals)} values x {len(speeds)} speeds, {revolutions:g} revolutions)")
        bounce = run_sweep(bounce_def, out / "sweep_bounce", executor=ex, progress=say, progress_interval_s=10.0)

    sym = [list(r["result"].get("symmetric_x_hz", []))[:2] if r.get("status") == "ok" else [] for r in modes.records]
    lo, hi = min(speeds), max(speeds)
    pad = 0.5 * (hi - lo) / max(len(speeds) - 1, 1)
    res_rows = resonance_speeds(vals, sym, repeat_m, (lo - pad, hi + pad), max_harmonic)
    loss = np.array(bounce.value("loss_share"), dtype=float).reshape(len(vals), len(speeds))
    margin = np.array(bounce.value("margin_min"), dtype=float).reshape(len(vals), len(speeds))
    result = BounceMap(out, parameter, vals, speeds, loss, margin, res_rows)

    rows = []
    for r in bounce.rows():
        rows.append({parameter: r[parameter], "speed_m_per_min": r["speed_m_per_min"], "loss_share": r.get("loss_share"),
                     "margin_min": r.get("margin_min"), "stripe_count": r.get("stripe_count"),
                     "image_area_lost_share": r.get("image_area_lost_share"), "error": r.get("error", "")})
    atomic_write_text(out / "bounce_map.csv", _csv(rows))
    atomic_write_text(out / "resonance_speeds.csv", _csv([{parameter: r["value"], **{k: v for k, v in r.items() if k != "value"}}
                                                          for r in res_rows]))

    free = result.bounce_free
    per_value = []
    for j, v in enumerate(vals):
        lost = [s for s, l in zip(speeds, loss[j]) if np.isfinite(l) and l > 0]
        per_value.append({"value": v, "first_loss_speed_m_per_min": min(lost) if lost else None,
                          "max_loss_share": float(np.nanmax(loss[j])) if np.isfinite(loss[j]).any() else None,
                          "min_margin": float(np.nanmin(margin[j])) if np.isfinite(margin[j]).any() else None,
                          "symmetric_x_modes_hz": sym[j]})
    shown = lambda v: f"{v * spec['scale']:.3g}"  # noqa: E731
    bouncing_vals = [pv for pv in per_value if pv["first_loss_speed_m_per_min"] is not None]
    n_failed = bounce.n_failed + modes.n_failed
    note = (f"{int(free.sum())} of {free.size} cases bounce-free ({parameter} {shown(vals[0])}...{shown(vals[-1])}, "
            f"{lo:g}...{hi:g} m/min). "
            + ("No contact loss anywhere on the map. " if not bouncing_vals else
               "Contact is lost at " + "; ".join(f"{parameter} = {shown(pv['value'])} from {pv['first_loss_speed_m_per_min']:g} m/min"
                                                  for pv in bouncing_vals) + ". ")
            + f"Smallest margin {np.nanmin(margin):.2f}. "
            + f"Lines: v_k = 60 f U / k for the first two symmetric in-contact x modes, k <= {max_harmonic}."
            + (f" {n_failed} case(s) failed: see the case files." if n_failed else ""))
    summary = {"parameter": parameter, "values": vals, "speeds_m_per_min": speeds, "revolutions": revolutions,
               "n_segments": n_segments, "per_value": per_value, "bounce_free_share": float(free.mean()),
               "resonance_speeds": res_rows, "note": note, "sweep_hashes": {"bounce": bounce_def.hash, "modes": modes_def.hash},
               "backend": bounce.backend, "cases_computed_now": bounce.n_evaluated + modes.n_evaluated,
               "wall_time_s": bounce.wall_time_s + modes.wall_time_s,
               "provenance": provenance_base()}
    result.summary = summary
    atomic_write_text(out / "bounce_map.json", json.dumps(summary, indent=2, default=float))
    fig = plot_bounce_map(result, {**spec, "revolutions": revolutions})
    plots.save_figure(fig, out, "bounce_map")
    say("done")
    return result


def main(argv: list[str] | None = None) -> int:
    """``python studies/bounce_map.py --out DIR [--quick] [--parameter KEY] [--workers N | --local-cluster]``."""
    import argparse

    from flexmbs.app.progress import Progress

    ap = argparse.ArgumentParser(description=TITLE)
    ap.add_argument("--out", required=True)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--parameter", default="nip_a1_n_per_m2", choices=list(PARAMETERS))
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--local-cluster", action="store_true", help="run the cases on a Dask LocalCluster")
    ap.add_argument("--scheduler", help="Dask scheduler address tcp://HOST:PORT")
    args = ap.parse_args(argv)
    ex = args.scheduler or ("dask-local" if args.local_cluster else None)
    run(args.out, quick=args.quick, progress=Progress(), parameter=args.parameter, executor=ex, workers=args.workers)
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
