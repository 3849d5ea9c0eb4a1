"""Arm benchmark: wall time of 5 s simulated, rigid and flexible, in one run.

Prints a table: model, modes per link, interface, wall time of the build and
of the 5 s solve, flexible-to-rigid ratio, and the error of the peak elastic
link deflection over the forced phase [0, t_off] against the converged beam
reference (geometrically exact 2D beams, 32 elements per link: static error
1/(4 n^2) = 0.02 %). After t_off the ringing is step-size sensitive, so the
forced phase is the accuracy measure. Timings are measured side by side on the same
machine in one process; they are noisy on a shared machine, so each case is
run ``--repeat`` times and the minimum is reported.

Usage: ``python bench/run.py [--repeat N] [--end-time 5] [--quick]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

from flexmbs.app.simulate import arm_scenario, simulate  # noqa: E402
from flexmbs.models.arm import build_arm  # noqa: E402
from flexmbs.models.parameters import load_parameter_set  # noqa: E402
from flexmbs.models.solver import solver_settings  # noqa: E402


def _case(params, end_time_s: float, repeat: int, **kw):
    best_solve, best_build, res = np.inf, np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        model = build_arm(params, **kw)
        t1 = time.perf_counter()
        res = simulate(model, arm_scenario(params, end_time_s), solver_settings())
        best_build = min(best_build, t1 - t0)
        best_solve = min(best_solve, res.provenance["wall_time_s"])
    return best_build, best_solve, res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2, help="runs per case; the minimum is reported (default 2)")
    ap.add_argument("--end-time", type=float, default=5.0, help="simulated time [s] (default 5)")
    ap.add_argument("--quick", action="store_true", help="1 repeat, fewer cases")
    args = ap.parse_args(argv)
    repeat = 1 if args.quick else args.repeat
    params = load_parameter_set("arm_ti6al4v")
    cases = [("rigid 2D", dict(flexible=False, dim=2)), ("rigid 3D", dict(flexible=False, dim=3))]
    mode_sets = [1, 2] if args.quick else [1, 2, 4]
    for iface in ("clamped_free", "craig_bampton"):
        for n in mode_sets:
            cases.append((f"FFRF {iface} {n}", dict(flexible=True, n_modes=n, interface=iface)))
    for h_mm in ([4.0] if args.quick else [5.0, 4.0, 3.0]):
        cases.append((f"FFRF craig_bampton 1, {h_mm:g} mm",
                      dict(flexible=True, n_modes=1, interface="craig_bampton", mesh_size_m=h_mm * 1e-3)))
    cases.append(("beam2D 8 el/link", dict(family="beam", n_elements_per_link=8)))
    cases.append(("beam2D 32 el/link (ref)", dict(family="beam", n_elements_per_link=32)))
    rows = []
    results = {}
    for label, kw in cases:
        if label in results:
            continue
        print(f"... {label}", file=sys.stderr, flush=True)
        b, s, res = _case(params, args.end_time, 1 if "(ref)" in label else repeat, **kw)
        results[label] = res
        rows.append((label, b, s))
    ref_res = results["beam2D 32 el/link (ref)"]
    t_ref = ref_res.signals["time_s"]
    forced = t_ref <= float(params["torque_off_time_s"]) + 1e-9
    ref = ref_res.signals["link_deflection_m"]
    peak_ref = np.max(np.abs(ref[forced]), axis=0)
    t_rigid = dict((r[0], r[2]) for r in rows)["rigid 2D"]
    print(f"\narm benchmark: {args.end_time:g} s simulated, h = {solver_settings().step_s:g} s, min of {repeat} run(s)")
    print(f"{'model':<30} {'build [s]':>10} {'solve [s]':>10} {'vs rigid 2D':>12} {'defl. err [%]':>14}")
    best = None
    for label, b, s in rows:
        d = results[label].signals["link_deflection_m"]
        if label.startswith("rigid") or len(d) != len(ref):
            err_txt = "-" if label.startswith("rigid") else "grid differs"
        else:
            err = 100 * np.max(np.abs(np.max(np.abs(d[forced]), axis=0) - peak_ref) / peak_ref)
            err_txt = f"{err:.2f}"
            if label.startswith("FFRF") and err <= 1.0 and (best is None or s < best[1]):
                best = (label, s, err)
        print(f"{label:<30} {b:>10.2f} {s:>10.2f} {s / t_rigid:>12.1f} {err_txt:>14}")
    print("defl. err: max over links of the peak |link deflection| error on [0, t_off] vs the beam reference")
    if best:
        print(f"fastest FFRF within 1 %: {best[0]}: {best[1]:.2f} s wall for {args.end_time:g} s "
              f"(target <= 5 s: {'met' if best[1] <= 5.0 else 'not met'}), error {best[2]:.2f} %")
    else:
        print("no FFRF case within 1 % of the reference")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
