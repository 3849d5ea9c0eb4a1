"""Study: free-free bending modes of the reference rollers (seed 000), chain vs Timoshenko.

* Free-free 1st / 2nd bending frequency of the press cylinder (and the anilox
  roll): the seed's measured 173 / 433 Hz (press only), the stepped
  Timoshenko beam FE of the assumed reference geometry and the rigid-body
  chain at the default N = 4 and at the finest N.
* The chain's error against the Timoshenko FE as N grows (N counts body
  segments), for the default joint model and three alternatives, with the
  observed rate where the error falls monotonically.
* Figures: error vs N (log-log) and the first two mode shapes along the roller.
* The cost of building and eigen-solving the chain at N = 4.

Run ``python studies/roller_modes.py --out DIR [--quick]`` or
``flexmbs study roller_modes --out DIR``. ``run(out_dir, quick=False, ...)`` is the API.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from flexmbs.app import plots
from flexmbs.app.progress import silent
from flexmbs.app.report import ReportItem, csv_text
from flexmbs.app.simulate import atomic_write_text, provenance_base
from flexmbs.models import roller_chain as rc
from flexmbs.models import timoshenko_fe as tf
from flexmbs.models.base import ModelError
from flexmbs.models.parameters import ParameterSet, load_parameter_set
from flexmbs.models.roller_geometry import RollerGeometry

TITLE = "Roller modes: rigid-body chain vs Timoshenko beam (seed 000, free-free)"

__all__ = ["run", "RollerModesResult", "TITLE", "SEED_PRESS_FREE_FREE_HZ", "observed_rates", "monotonic_tail"]

SEED_PRESS_FREE_FREE_HZ = (173.0, 433.0)
"""Seed 000: press cylinder, free-free (soft suspension), 1st / 2nd bending, measured by impact hammer."""
SEED_TOLERANCE = 0.02
"""The acceptance band for the default chain against the seed's free-free frequencies."""

N_FULL = (1, 2, 4, 8, 16, 32, 64)
N_QUICK = (2, 4, 8, 16, 32)
DEFAULT_N = 4
SHAPE_N = 16
"""The finer chain drawn beside the default one in the mode-shape figure."""
VARIANTS = (
    ("series", "auto", "default", "default: series compliance at the elastic centre, journals refined with N"),
    ("series", 1, "1 journal body", "one rigid body per journal at every N"),
    ("exact", "auto", "exact span", "exact span compliance at the slice boundary"),
    ("series_boundary", "auto", "series at boundary", "series compliance at the slice boundary (coupling ignored)"),
)
"""(compliance, journal_segments, short label, description) of the chain variants compared."""
COST_REPEATS = 7
FE_ELEMENTS = 4 * tf.DEFAULT_N_ELEMENTS
"""Elements of the FE reference here: its own error (about 3e-7) stays below 1 % of the chain's at N = 64."""


def _csv(rows: list[dict[str, Any]]) -> str:
    return csv_text(rows, digits=6)


@dataclass
class RollerModesResult:
    """Everything the study computed, plus the files it wrote."""

    out_dir: Path
    metrics: dict[str, Any]
    frequencies: list[dict[str, Any]]
    convergence: list[dict[str, Any]]
    rates: list[dict[str, Any]]
    files: dict[str, str] = field(default_factory=dict)

    def report_items(self) -> list[ReportItem]:
        """Figures and tables for the HTML report (paths relative to ``out_dir``)."""
        m = self.metrics
        press = m["rollers"].get("press", {})
        note = ""
        if press:
            f_def = press["chain_default_hz"]
            note = (f"Default chain (N = {DEFAULT_N}): {f_def[0]:.1f} / {f_def[1]:.1f} Hz against the seed's "
                    f"{SEED_PRESS_FREE_FREE_HZ[0]:.0f} / {SEED_PRESS_FREE_FREE_HZ[1]:.0f} Hz "
                    f"({'within' if press['chain_default_within_seed_band'] else 'outside'} the "
                    f"{100 * SEED_TOLERANCE:.0f} % band); Timoshenko FE {press['fe_hz'][0]:.1f} / {press['fe_hz'][1]:.1f} Hz. "
                    "The geometry is assumed (the seed's Table 1 is lost) and was chosen to reproduce the seed's "
                    "free-free frequencies, so agreement with the seed checks the chain, not the seed.")
        items = [
            ReportItem("table", "Free-free bending frequencies: seed 000, Timoshenko FE, chain", "frequencies.csv", note),
            ReportItem("figure", "Chain error against the Timoshenko FE vs N (log-log)", "convergence.png",
                       "N counts body segments. Solid: default joints; the one-journal-body variant levels off at "
                       "the error of a rigid journal."),
            ReportItem("table", "Observed convergence rates (monotonic tail)", "rates.csv"),
            ReportItem("table", "Error table vs N (percent against the Timoshenko FE)", "convergence.csv"),
            ReportItem("figure", "First two free-free mode shapes along the roller (x-plane)", "mode_shapes.png",
                       "Lines: Timoshenko FE; straight pieces: the rigid bodies of the chain."),
            ReportItem("table", "Cost of building and eigen-solving the chain", "cost.csv"),
            ReportItem("text", "How the modes are picked", "",
                       "x- and z-bending are degenerate (axisymmetric roller): the chain is solved with every "
                       "coordinate but the x-plane translation and rotation constrained (ComputeODE2Eigenvalues, "
                       "constrainedCoordinates), and the plane's two rigid-body modes are dropped."),
        ]
        return [i for i in items if i.kind == "text" or (self.out_dir / i.path).exists()]


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def observed_rates(n_values: np.ndarray, errors: np.ndarray) -> np.ndarray:
    """Pairwise observed rates ``log(|e_i| / |e_{i+1}|) / log(N_{i+1} / N_i)``."""
    e = np.abs(np.asarray(errors, dtype=float))
    n = np.asarray(n_values, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.log(e[:-1] / e[1:]) / np.log(n[1:] / n[:-1])


def monotonic_tail(errors: np.ndarray) -> int:
    """Index where the longest tail of strictly falling ``|e|`` with one sign starts."""
    e = np.asarray(errors, dtype=float)
    start = len(e) - 1
    while start > 0 and abs(e[start - 1]) > abs(e[start]) and np.sign(e[start - 1]) == np.sign(e[start]):
        start -= 1
    return start


def _fit_rate(n_values: np.ndarray, errors: np.ndarray, start: int) -> float | None:
    if len(errors) - start < 3:
        return None
    n = np.asarray(n_values[start:], dtype=float)
    e = np.abs(np.asarray(errors[start:], dtype=float))
    return float(-np.polyfit(np.log(n), np.log(e), 1)[0])


def _load(p: str | Path | ParameterSet) -> ParameterSet:
    return p if isinstance(p, ParameterSet) else load_parameter_set(p)


def _cost(params: ParameterSet) -> dict[str, float]:
    """Median wall times (s) at N = 4: build+assemble, full eigen-solve, the plane-restricted frequencies."""
    build, eig, freq = [], [], []
    for _ in range(COST_REPEATS):
        t0 = time.perf_counter()
        model = rc.build_roller_free(params, DEFAULT_N)
        t1 = time.perf_counter()
        model.mbs.ComputeODE2Eigenvalues(convert2Frequencies=True)
        t2 = time.perf_counter()
        rc.roller_frequencies_hz(params, DEFAULT_N)
        t3 = time.perf_counter()
        build.append(t1 - t0)
        eig.append(t2 - t1)
        freq.append(t3 - t2)
    return {"build_assemble_s": float(np.median(build)), "eigen_all_s": float(np.median(eig)),
            "roller_frequencies_hz_call_s": float(np.median(freq)),
            "n_ode2_coordinates": int(model.info["n_ode2_coordinates"])}


def run(
    out_dir: str | Path,
    quick: bool = False,
    progress: Callable[[str], None] | None = None,
    *,
    press: str | Path | ParameterSet = "roller_press_cylinder",
    anilox: str | Path | ParameterSet | None = "roller_anilox",
    n_values: tuple[int, ...] | None = None,
    fe_elements: int = FE_ELEMENTS,
) -> RollerModesResult:
    """Run the study and write its files into ``out_dir``.

    Parameters
    ----------
    out_dir
        Output folder (created).
    quick
        N up to 32 instead of 64 (CI).
    progress
        Callback taking one message per step.
    press, anilox
        Parameter set names, files or objects (``anilox=None`` skips the anilox roll).
    n_values
        Body segment counts of the convergence table (ascending, >= 2 values).
    fe_elements
        Elements of the Timoshenko FE reference.

    Returns
    -------
    RollerModesResult
    """
    say = progress or silent
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ns = tuple(n_values) if n_values is not None else (N_QUICK if quick else N_FULL)
    if len(ns) < 2 or any(b <= a for a, b in zip(ns[:-1], ns[1:])) or ns[0] < 1:
        raise ModelError(f"n_values = {ns!r}; must be >= 2 ascending integers >= 1")
    rollers = {"press": _load(press)}
    if anilox is not None:
        rollers["anilox"] = _load(anilox)
    t_start = time.perf_counter()

    freq_rows: list[dict[str, Any]] = []
    conv_rows: list[dict[str, Any]] = []
    rate_rows: list[dict[str, Any]] = []
    errors_for_plot: dict[str, np.ndarray] = {}
    roller_metrics: dict[str, Any] = {}
    shapes: dict[str, Any] = {}
    for rname, params in rollers.items():
        geometry = RollerGeometry.from_params(params)
        say(f"{rname}: Timoshenko FE ({fe_elements} elements)")
        fe = tf.roller_beam_modes(geometry, 2, n_elements=fe_elements)
        fe_hz = fe.frequencies_hz
        seed = SEED_PRESS_FREE_FREE_HZ if rname == "press" else (None, None)

        def vs(f: np.ndarray, ref: Any) -> list[float | None]:
            return [None if r is None else 100.0 * (float(a) / r - 1.0) for a, r in zip(f, ref)]

        def freq_row(source: str, f: Any) -> dict[str, Any]:
            f = [None if v is None else float(v) for v in f]
            s = vs(f, seed) if f[0] is not None else [None, None]
            d = vs(f, fe_hz) if f[0] is not None else [None, None]
            return {"roller": rname, "source": source, "f1_hz": f[0], "f2_hz": f[1], "f1_vs_seed_pct": s[0],
                    "f2_vs_seed_pct": s[1], "f1_vs_fe_pct": d[0], "f2_vs_fe_pct": d[1]}

        if rname == "press":
            freq_rows.append(freq_row("seed 000, measured (impact hammer, soft suspension)", seed))
        freq_rows.append(freq_row(f"Timoshenko FE, stepped beam ({fe.info['n_elements']} elements)", fe_hz))
        freq_rows.append(freq_row("parameter set check value (reference_free_free_frequencies_hz)",
                                  params["reference_free_free_frequencies_hz"]))

        for compliance, journal, short, label in VARIANTS:
            say(f"{rname}: chain, {label}, N = {', '.join(map(str, ns))}")
            f_n, bodies = [], []
            for n in ns:
                modes = rc.roller_chain_modes(params, n, 2, "x", compliance=compliance, journal_segments=journal)
                f_n.append(modes.frequencies_hz)
                bodies.append(modes.model_info["n_bodies"])
                if compliance == "series" and journal == "auto" and n in (DEFAULT_N, SHAPE_N):
                    shapes[(rname, n)] = modes
            f_n = np.array(f_n)
            err = f_n / fe_hz - 1.0
            rates = [observed_rates(ns, err[:, j]) for j in range(2)]
            for i, n in enumerate(ns):
                conv_rows.append({"roller": rname, "compliance": compliance, "journal_segments": journal, "N": n,
                                  "bodies": bodies[i], "f1_hz": f_n[i, 0], "f2_hz": f_n[i, 1],
                                  "f1_error_pct": 100 * err[i, 0], "f2_error_pct": 100 * err[i, 1],
                                  "f1_rate": rates[0][i - 1] if i else None, "f2_rate": rates[1][i - 1] if i else None})
            for j in range(2):
                start = monotonic_tail(err[:, j])
                fitted = _fit_rate(np.array(ns), err[:, j], start)
                # a tail that flattens (|e| falls by < 25 % per halving of h) is a plateau, not convergence
                plateau = bool(len(ns) - start >= 2 and abs(err[-1, j]) > 0.75 * abs(err[-2, j]))
                rate_rows.append({"roller": rname, "compliance": compliance, "journal_segments": journal,
                                  "mode": j + 1, "monotonic_from_N": ns[start] if len(ns) - start >= 2 else None,
                                  "fitted_rate": None if plateau else fitted,
                                  "last_pair_rate": None if plateau else float(rates[j][-1]),
                                  "error_at_finest_N_pct": 100 * err[-1, j],
                                  "note": f"levels off at {100 * err[-1, j]:+.2f} %" if plateau else label})
                if rname == "press" or compliance == "series" and journal == "auto":
                    errors_for_plot[f"{rname} f{j + 1}, {short}"] = 100 * err[:, j]
            if compliance == "series" and journal == "auto":
                i_def = ns.index(DEFAULT_N) if DEFAULT_N in ns else None
                f_def = f_n[i_def] if i_def is not None else rc.roller_frequencies_hz(params, DEFAULT_N)
                freq_rows.append(freq_row(f"chain, N = {DEFAULT_N} (default)", f_def))
                freq_rows.append(freq_row(f"chain, N = {ns[-1]}", f_n[-1]))
                within = None
                if seed[0] is not None:
                    within = bool(np.all(np.abs(np.asarray(f_def) / np.asarray(seed) - 1.0) <= SEED_TOLERANCE))
                roller_metrics[rname] = {
                    "fe_hz": fe_hz, "chain_default_hz": f_def, "chain_finest_hz": f_n[-1], "finest_n": ns[-1],
                    "seed_hz": list(seed) if seed[0] is not None else None,
                    "chain_default_within_seed_band": within,
                    "chain_default_vs_fe_pct": 100 * (np.asarray(f_def) / fe_hz - 1.0),
                    "mass_kg": geometry.mass_kg, "length_m": geometry.length_m,
                    "fe_mode_shapes": {"y_m": fe.y_m, "deflection": fe.deflection},
                }

    say("cost of building and eigen-solving the chain at N = 4")
    cost = _cost(rollers["press"])
    cost_rows = [{"what": "build + assemble (build_roller_free, N = 4)", "wall_time_ms": 1e3 * cost["build_assemble_s"]},
                 {"what": "ComputeODE2Eigenvalues, all modes", "wall_time_ms": 1e3 * cost["eigen_all_s"]},
                 {"what": "roller_frequencies_hz (build, plane-restricted eigen, shape check)",
                  "wall_time_ms": 1e3 * cost["roller_frequencies_hz_call_s"]}]

    say("figures")
    fig = plots.plot_convergence_loglog(np.array(ns), errors_for_plot, reference_slope=2.0,
                                        title="chain vs Timoshenko FE, free-free bending")
    plots.save_figure(fig, out, "convergence")
    press_fe = roller_metrics["press"]["fe_mode_shapes"]
    chains = {f"chain N = {n}": (np.array(shapes[("press", n)].y_bounds_m), shapes[("press", n)].deflection_bounds)
              for n in sorted({DEFAULT_N, SHAPE_N} & set(ns))}
    geom = RollerGeometry.from_params(rollers["press"])
    marks = {"shoulders": list(geom.shoulder_y_m), "bearings": list(geom.bearing_y_m)}
    labels = [f"mode {j + 1}: FE {roller_metrics['press']['fe_hz'][j]:.1f} Hz" for j in range(2)]
    fig = plots.plot_roller_mode_shapes(np.asarray(press_fe["y_m"]), np.asarray(press_fe["deflection"]), chains,
                                        marks=marks, mode_labels=labels, title="press cylinder, free-free, x-plane")
    plots.save_figure(fig, out, "mode_shapes")

    metrics = {
        "rollers": {k: {kk: vv for kk, vv in v.items() if kk != "fe_mode_shapes"} for k, v in roller_metrics.items()},
        "n_values": list(ns),
        "rates": rate_rows,
        "cost_n4": cost,
        "seed_press_free_free_hz": list(SEED_PRESS_FREE_FREE_HZ),
        "quick": quick,
        "wall_time_s": time.perf_counter() - t_start,
        "provenance": provenance_base(),
        "parameters": {k: p.to_dict() for k, p in rollers.items()},
    }
    atomic_write_text(out / "frequencies.csv", _csv(freq_rows))
    atomic_write_text(out / "convergence.csv", _csv(conv_rows))
    atomic_write_text(out / "rates.csv", _csv(rate_rows))
    atomic_write_text(out / "cost.csv", _csv(cost_rows))
    atomic_write_text(out / "metrics.json", json.dumps(_jsonable(metrics), indent=2))
    files = {n: n for n in ("frequencies.csv", "convergence.csv", "rates.csv", "cost.csv", "metrics.json",
                            "convergence.png", "convergence.pdf", "mode_shapes.png", "mode_shapes.pdf")}
    return RollerModesResult(out, _jsonable(metrics), freq_rows, conv_rows, rate_rows, files)


def main(argv: list[str] | None = None) -> int:
    """``python studies/roller_modes.py --out DIR [--quick]``."""
    from flexmbs.app.report import study_main

    return study_main(run, TITLE, argv)


if __name__ == "__main__":
    raise SystemExit(main())
