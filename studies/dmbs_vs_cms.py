"""Study: DMBS rigid-body chain vs CMS (Craig-Bampton FFRF) roller - accuracy against cost.

For each roller installed on its bearings (no contact), the first two x bending
frequencies of the DMBS chain at N = 2 ... 32 and of the CMS roller at several
mode counts are compared with the 3D FE of the same tetrahedral mesh on the same
bearing springs (the reference both kinds are judged by). The cost of each is the
wall time of a short transient of that installed roller (a centre hammer blow,
h = 1e-4 s; 0.02 s quick, 0.1 s full) and of its linear analysis (static + M, K,
D + eigen). The verdict compares the cheapest variant of each kind with both
bending modes within :data:`ACCURACY_PCT` of the 3D FE.

This is a single-roller proxy for the colour-unit transient of issue 4 (1 s,
700 m/min, two rollers in contact); the measured ratio is for that proxy.

Run ``python studies/dmbs_vs_cms.py --out DIR [--quick]`` or
``flexmbs study dmbs_vs_cms --out DIR``.
"""

from __future__ import annotations

import contextlib
import functools
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from flexmbs.app import plots
from flexmbs.app.colour_unit import EXCLUDE_BELOW_HZ, prepare, unit_model, unit_modes
from flexmbs.app.progress import silent
from flexmbs.app.report import ReportItem, csv_text
from flexmbs.app.simulate import Scenario, atomic_write_text, simulate
from flexmbs.models.colour_unit import ColourUnitParams, Excitation, load_colour_unit_params

TITLE = "DMBS chain vs CMS roller: bending-frequency error against the 3D FE vs cost"

__all__ = ["run", "TITLE", "DmbsVsCmsStudy", "ACCURACY_PCT", "TARGET_RATIO", "CHAIN_N", "CMS_MODES"]

ACCURACY_PCT = 2.0
"""Equal accuracy: both first bending modes (x) within 2 % of the 3D FE reference (issue 4, item 7)."""
TARGET_RATIO = 20.0
"""The seed's claim: DMBS at least 20x faster than CMS at equal accuracy."""
CHAIN_N = (2, 4, 8, 16, 32)
CMS_MODES = (6, 8, 16)
STEP_S = 1.0e-4


@contextlib.contextmanager
def _cms_modes(n_modes: int) -> Iterator[None]:
    """Build modal rollers with ``n_modes`` retained modes.

    :func:`~flexmbs.app.colour_unit.unit_modes` / ``build_colour_unit`` do not expose the mode count;
    ``build_colour_unit`` imports ``add_roller_modal`` from its module at call time, so it is wrapped there
    for the duration of the block (restored on exit).
    """
    from flexmbs.models import roller_modal

    original = roller_modal.add_roller_modal
    roller_modal.add_roller_modal = functools.partial(original, n_modes=n_modes)
    try:
        yield
    finally:
        roller_modal.add_roller_modal = original


def _fe_x_bending_hz(params: ColourUnitParams, roller: str) -> tuple[np.ndarray, dict[str, Any]]:
    """x bending frequencies of the 3D FE of the modal roller's mesh on the same bearing springs."""
    from flexmbs.models.bearings import bearing_stiffness_matrices
    from flexmbs.models.roller_modal import fe_reference_modes

    u = params.unit
    model = unit_model(params, "installed", roller, roller_kind="modal")
    mesh = model.handles["rollers"][roller].mesh
    k6, _ = bearing_stiffness_matrices(
        float(u[f"{roller}_bearing_stiffness_x_n_per_m"]), float(u[f"{roller}_bearing_stiffness_z_n_per_m"]),
        float(u[f"{roller}_bearing_tilt_stiffness_n_m_per_rad"]), float(u[f"{roller}_bearing_damping_x_n_s_per_m"]),
        float(u[f"{roller}_bearing_damping_z_n_s_per_m"]), float(u[f"{roller}_bearing_tilt_damping_n_m_s_per_rad"]),
        stiffening_factor=float(u["bearing_stiffening_factor"]))
    t0 = time.perf_counter()
    fe = fe_reference_modes(mesh, 14, [k6, k6], seat="average")
    wall = time.perf_counter() - t0
    a = np.asarray(fe.axis_displacement, dtype=float)
    ux, uy, uz = ((a[:, i, :] ** 2).sum(axis=0) for i in range(3))
    big = float((ux + uz).max())
    f = np.asarray(fe.frequencies_hz, dtype=float)
    keep = (ux > uz) & (ux + uz > uy) & (ux + uz > 1e-3 * big) & (f >= EXCLUDE_BELOW_HZ)
    return f[keep], {"fe3d_dof": int(fe.info.get("n_dof", 0)), "fe3d_wall_s": wall, "mesh_nodes": int(mesh.n_nodes)}


def _transient_s(params: ColourUnitParams, roller: str, n_segments: int, roller_kind: str, end_time_s: float) -> float:
    """Wall time of a centre-hammer transient of the installed roller (build + static + integration)."""
    from flexmbs.models.solver import solver_settings

    t0 = time.perf_counter()
    model = unit_model(params, "installed", roller, n_segments, excitation=Excitation(kind="hammer", roller=roller),
                       roller_kind=roller_kind)
    prepare(model)
    settings = solver_settings(step_s=STEP_S, newton_absolute_tolerance=1e-4, spectral_radius=0.9, linear_solver="sparse")
    simulate(model, Scenario("hammer", end_time_s, f"centre hammer on the installed {roller}"), settings)
    return time.perf_counter() - t0


def _variant(params: ColourUnitParams, roller: str, kind: str, size: int, ref: np.ndarray,
             end_time_s: float) -> dict[str, Any]:
    ctx = _cms_modes(size) if kind == "cms" else contextlib.nullcontext()
    with ctx:
        t0 = time.perf_counter()
        tab = unit_modes(params, "installed", roller, size if kind == "dmbs" else 4, n_modes=12,
                         roller_kind="chain" if kind == "dmbs" else "modal")
        lin_s = time.perf_counter() - t0
        tr_s = _transient_s(params, roller, size if kind == "dmbs" else 4, "chain" if kind == "dmbs" else "modal",
                            end_time_s)
    f = tab.bending("x")[:2]
    err = [100.0 * (float(a) - float(b)) / float(b) for a, b in zip(f, ref[:2])]
    return {"roller": roller, "kind": kind, "size": int(size), "size_label": f"N = {size}" if kind == "dmbs" else f"{size} modes",
            "n_dof": int(tab.info["n_dof"]), "f1_hz": float(f[0]) if len(f) > 0 else None,
            "f2_hz": float(f[1]) if len(f) > 1 else None, "fe3d_f1_hz": float(ref[0]), "fe3d_f2_hz": float(ref[1]),
            "err1_pct": err[0] if len(err) > 0 else None, "err2_pct": err[1] if len(err) > 1 else None,
            "max_err_pct": max(abs(e) for e in err) if len(err) == 2 else None,
            "linear_s": lin_s, "transient_s": tr_s, "transient_end_s": end_time_s}


def _pareto(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    ok = sorted((r for r in rows if r["max_err_pct"] is not None), key=lambda r: (r["transient_s"], r["max_err_pct"]))
    front, best = [], float("inf")
    for r in ok:
        if r["max_err_pct"] < best:
            front.append(r)
            best = r["max_err_pct"]
    return front


def _verdict(rows: list[dict[str, Any]], roller: str) -> dict[str, Any]:
    def cheapest(kind: str) -> dict[str, Any] | None:
        c = [r for r in rows if r["roller"] == roller and r["kind"] == kind and r["max_err_pct"] is not None
             and r["max_err_pct"] <= ACCURACY_PCT]
        return min(c, key=lambda r: r["transient_s"]) if c else None

    d, c = cheapest("dmbs"), cheapest("cms")
    out: dict[str, Any] = {"roller": roller, "dmbs": d and d["size_label"], "cms": c and c["size_label"],
                           "ratio_transient": None, "ratio_linear": None, "claim_holds": None}
    if d and c:
        out["ratio_transient"] = c["transient_s"] / d["transient_s"]
        out["ratio_linear"] = c["linear_s"] / d["linear_s"]
        out["claim_holds"] = bool(out["ratio_transient"] >= TARGET_RATIO)
        out["text"] = (f"{roller}: at equal accuracy (both first x bending modes within {ACCURACY_PCT:g} % of the 3D FE), "
                       f"the cheapest DMBS ({d['size_label']}, max error {d['max_err_pct']:.2f} %) runs the "
                       f"{d['transient_end_s']:g} s transient in {d['transient_s']:.3f} s, the cheapest CMS "
                       f"({c['size_label']}, max error {c['max_err_pct']:.2f} %) in {c['transient_s']:.3f} s: "
                       f"DMBS is {out['ratio_transient']:.1f}x faster (linear analysis {out['ratio_linear']:.1f}x). "
                       f"The >= {TARGET_RATIO:g}x claim {'holds' if out['claim_holds'] else 'does NOT hold'} for this proxy.")
    else:
        missing = " and ".join(k for k, v in (("DMBS", d), ("CMS", c)) if v is None)
        out["text"] = (f"{roller}: no {missing} variant reaches {ACCURACY_PCT:g} % on both modes; "
                       "no cost ratio at equal accuracy can be stated.")
    return out


@dataclass
class DmbsVsCmsStudy:
    out_dir: Path
    rows: list[dict[str, Any]]
    reference: dict[str, Any]
    verdicts: list[dict[str, Any]]
    files: dict[str, str] = field(default_factory=dict)

    def report_items(self) -> list[ReportItem]:
        items = [
            ReportItem("table", "DMBS vs CMS: installed x bending frequencies vs 3D FE, and cost", "dmbs_vs_cms.csv"),
            ReportItem("figure", "Error vs cost (transient wall time); Pareto front marked", "error_vs_cost.png",
                       "Max |error| of the first two x bending modes against the 3D FE of the same mesh and springs."),
            ReportItem("text", "Cost ratio at equal accuracy", text=" ".join(v["text"] for v in self.verdicts)),
        ]
        return [i for i in items if not i.path or (self.out_dir / i.path).exists()]


def _plot(rows: list[dict[str, Any]], out: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 4.6))
    ax = fig.add_subplot(1, 1, 1)
    marks = {"dmbs": "o", "cms": "s"}
    for roller in dict.fromkeys(r["roller"] for r in rows):
        sel = [r for r in rows if r["roller"] == roller and r["max_err_pct"] is not None]
        for kind in ("dmbs", "cms"):
            k = [r for r in sel if r["kind"] == kind]
            ax.plot([r["transient_s"] for r in k], [max(r["max_err_pct"], 1e-3) for r in k], marks[kind] + "-",
                    alpha=0.8, label=f"{roller} {kind.upper()}")
            for r in k:
                ax.annotate(r["size_label"], (r["transient_s"], max(r["max_err_pct"], 1e-3)), fontsize=7,
                            xytext=(3, 3), textcoords="offset points")
        front = _pareto(sel)
        ax.step([r["transient_s"] for r in front], [max(r["max_err_pct"], 1e-3) for r in front], "k--", where="post",
                lw=1.0, label=f"{roller} Pareto front" if front else None)
    ax.axhline(ACCURACY_PCT, color="grey", lw=0.8, ls=":")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("transient wall time [s]")
    ax.set_ylabel("max |error| of f1, f2 vs 3D FE [%]")
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    plots.save_figure(fig, out, "error_vs_cost")


def run(out_dir: str | Path, quick: bool = False, progress: Callable[[str], None] | None = None,
        params: ColourUnitParams | None = None) -> DmbsVsCmsStudy:
    """Run the study into ``out_dir`` (see module docstring)."""
    say = progress or silent
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    p = params or load_colour_unit_params()
    rollers = ("press",) if quick else ("press", "anilox")
    end_time_s = 0.02 if quick else 0.1
    rows: list[dict[str, Any]] = []
    reference: dict[str, Any] = {}
    for roller in rollers:
        say(f"3D FE reference: installed {roller}")
        ref, info = _fe_x_bending_hz(p, roller)
        reference[roller] = {"x_bending_hz": [float(v) for v in ref[:4]], **info}
        for n in CHAIN_N:
            say(f"{roller}: DMBS N = {n}")
            rows.append(_variant(p, roller, "dmbs", n, ref, end_time_s))
        for m in CMS_MODES:
            say(f"{roller}: CMS {m} modes")
            rows.append(_variant(p, roller, "cms", m, ref, end_time_s))
    front = {r: {id(x) for x in _pareto([y for y in rows if y["roller"] == r])} for r in rollers}
    for r in rows:
        r["pareto"] = id(r) in front[r["roller"]]
    verdicts = [_verdict(rows, r) for r in rollers]
    atomic_write_text(out / "dmbs_vs_cms.csv", csv_text(rows, digits=4))
    _plot(rows, out)
    atomic_write_text(out / "dmbs_vs_cms.json", json.dumps(
        {"quick": quick, "step_s": STEP_S, "accuracy_pct": ACCURACY_PCT, "target_ratio": TARGET_RATIO,
         "reference": reference, "rows": rows, "verdicts": verdicts}, indent=2, default=float))
    return DmbsVsCmsStudy(out, rows, reference, verdicts,
                          {"table": "dmbs_vs_cms.csv", "figure": "error_vs_cost.png", "json": "dmbs_vs_cms.json"})


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=TITLE)
    ap.add_argument("--out", required=True)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    res = run(a.out, quick=a.quick, progress=print)
    print(csv_text(res.rows, digits=4))
    for v in res.verdicts:
        print(v["text"])
