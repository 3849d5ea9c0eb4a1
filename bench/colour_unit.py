"""Colour-unit benchmark: real-time factor, objective-evaluation cost, cost vs N, where the time goes.

All cases run in one process, one after the other, on the same machine; each is
the minimum of ``--repeat`` runs (the machine is shared and noisy).

* real-time factor: simulated time / wall time of the transient (N = 4 per
  roller, 8 nip springs, h = 1e-4 s, default plate image at 700 m/min, same
  Newton settings for every case), for the rigid-body chain (with pieces
  switched off one at a time, and with Exudyn's sparse linear solver) and for
  the linearised formulation (:mod:`flexmbs.models.colour_unit_linear`, validated
  against the chain in ``tests/models/test_colour_unit_linear.py``), with both of
  its coverage channels;
* one identification objective evaluation: build, static preload, linearise,
  FRF at 500 frequencies (N = 4), for the chain (exact, and with
  ``coupling_rtol = 1e-4``) and for the linearised formulation;
* cost vs N (4, 8, 16, 32): wall time of the same transient, and the log-log
  slope, for the chain and for the linearised formulation, each with the dense
  and the sparse linear solver (``SolverSettings.linear_solver``).

Usage: ``python bench/colour_unit.py [--repeat N] [--sim-time 0.2] [--no-scaling]``
"""

from __future__ import annotations

import argparse
import os
import time

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

from flexmbs.app import linear as lin_  # noqa: E402
from flexmbs.app.colour_unit import prepare, unit_linear  # noqa: E402
from flexmbs.app.simulate import Scenario, simulate  # noqa: E402
from flexmbs.models.colour_unit import Excitation, build_colour_unit, load_colour_unit_params  # noqa: E402
from flexmbs.models.colour_unit_linear import build_colour_unit_linear  # noqa: E402
from flexmbs.models.contact import nip_spring_positions_m  # noqa: E402
from flexmbs.models.print_image import coverage_function, default_plate_image  # noqa: E402
from flexmbs.models.solver import solver_settings  # noqa: E402

BUILDERS = {"chain": build_colour_unit, "linearised": build_colour_unit_linear}


def _transient(params, n_segments: int, sim_time_s: float, image: bool = True, sensors: bool = True,
               user_functions: str = "symbolic", formulation: str = "chain", linear_solver: str = "dense",
               **build_kw) -> float:
    v = 700.0 / 60.0
    y_c, dy = nip_spring_positions_m(float(params.unit["print_width_m"]), int(params.unit["nip_spring_count"]))
    img = default_plate_image(float(params.unit["plate_repeat_m"]), float(params.unit["print_width_m"]))
    cov = coverage_function(img, v, y_c, dy)
    exc = Excitation(kind="image", coverage=cov) if image else Excitation()
    model = BUILDERS[formulation](params.press, params.anilox, params.unit, n_segments=n_segments, excitation=exc,
                                  sensor_y_m=None if sensors else (0.0,), user_functions=user_functions, **build_kw)
    prepare(model, np.asarray(cov(0.0)))
    res = simulate(model, Scenario("bench", sim_time_s),
                   solver_settings(step_s=1e-4, newton_absolute_tolerance=1e-4, linear_solver=linear_solver))
    return float(res.provenance["wall_time_s"])


def _objective(params, n_segments: int = 4, coupling_rtol: float | None = None, formulation: str = "chain") -> float:
    t0 = time.perf_counter()
    model = BUILDERS[formulation](params.press, params.anilox, params.unit, n_segments=n_segments)
    lin = unit_linear(model)
    roller = model.handles["rollers"]["press"]
    b = roller.point_vector(model.mbs, 0.0, "x")
    kw = {} if coupling_rtol is None else {"coupling_rtol": coupling_rtol}
    lin_.frf(lin, b, b[None, :], np.linspace(50.0, 300.0, 500), **kw)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sim-time", type=float, default=0.2, help="simulated time per transient [s]")
    ap.add_argument("--no-scaling", action="store_true", help="skip the cost-vs-N part")
    args = ap.parse_args(argv)
    p = load_colour_unit_params()
    best = lambda f: min(f() for _ in range(args.repeat))  # noqa: E731

    print(f"colour unit benchmark: h = 1e-4 s, {args.sim_time:g} s simulated per transient, min of {args.repeat}")
    print(f"{'case':<60} {'wall [s]':>9} {'real-time factor':>17}")
    cases = [
        ("chain: N = 4, image at 700 m/min, symbolic nip, all sensors", dict()),
        ("  same, centre sensors only", dict(sensors=False)),
        ("  same, no image (no pre-step coverage update)", dict(image=False, sensors=False)),
        ("  same, Python nip law", dict(sensors=False, user_functions="python")),
        ("  chain, all sensors, sparse linear solver (EigenSparse)", dict(linear_solver="sparse")),
        ("linearised: N = 4, image at 700 m/min, all sensors", dict(formulation="linearised")),
        ("  same, coverage via connector stiffness (contact.py pre-step)",
         dict(formulation="linearised", coverage_channel="stiffness")),
        ("  same, no image", dict(formulation="linearised", image=False)),
    ]
    rtf = {}
    for label, kw in cases:
        w = best(lambda: _transient(p, 4, args.sim_time, **kw))
        rtf[label] = args.sim_time / w
        print(f"{label:<60} {w:>9.3f} {args.sim_time / w:>17.2f}")
    print(f"linearised vs chain (image, all sensors): {rtf[cases[5][0]] / rtf[cases[0][0]]:.1f}x faster; "
          "target: real-time factor >= 10")

    print("\nobjective evaluation (build, static preload, linearise, FRF at 500 frequencies, N = 4; target <= 5 ms):")
    for label, kw in (("chain, exact coupling", dict()), ("chain, coupling_rtol = 1e-4", dict(coupling_rtol=1e-4)),
                      ("linearised", dict(formulation="linearised"))):
        print(f"  {label:<40} {1e3 * best(lambda: _objective(p, **kw)):7.2f} ms")

    if not args.no_scaling:
        ns = [4, 8, 16, 32]
        print("\ncost vs N (transient, centre sensors; target slope <= 1.2):")
        for label, kw in (("chain, dense solver", dict()), ("chain, sparse solver", dict(linear_solver="sparse")),
                          ("linearised, dense solver", dict(formulation="linearised")),
                          ("linearised, sparse solver", dict(formulation="linearised", linear_solver="sparse"))):
            walls = [best(lambda n=n: _transient(p, n, args.sim_time, sensors=False, **kw)) for n in ns]
            slope = float(np.polyfit(np.log(ns), np.log(walls), 1)[0])
            print(f"  {label:<26}" + ", ".join(f"N={n}: {w:.3f} s" for n, w in zip(ns, walls)) + f"; log-log slope {slope:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
