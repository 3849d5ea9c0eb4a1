"""Colour-unit benchmark: real-time factor, objective-evaluation cost, cost vs N, where the time goes.

All cases run in one process, one after the other, on the same machine; each is
the minimum of ``--repeat`` runs (the machine is shared and noisy).

* real-time factor: simulated time / wall time of the transient (N = 4 per
  roller, 8 nip springs, h = 1e-4 s, default plate image at 700 m/min), with the
  pieces switched off one at a time to see where the time goes;
* one identification objective evaluation: build, static preload, linearise,
  FRF at 500 frequencies (N = 4);
* cost vs N (4, 8, 16, 32): wall time of the same transient, and the log-log slope.

Usage: ``python bench/colour_unit.py [--repeat N] [--sim-time 0.2]``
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
from flexmbs.models.contact import nip_spring_positions_m  # noqa: E402
from flexmbs.models.print_image import coverage_function, default_plate_image  # noqa: E402
from flexmbs.models.solver import solver_settings  # noqa: E402


def _transient(params, n_segments: int, sim_time_s: float, image: bool = True, sensors: bool = True,
               user_functions: str = "symbolic") -> float:
    v = 700.0 / 60.0
    y_c, dy = nip_spring_positions_m(float(params.unit["print_width_m"]), int(params.unit["nip_spring_count"]))
    img = default_plate_image(float(params.unit["plate_repeat_m"]), float(params.unit["print_width_m"]))
    cov = coverage_function(img, v, y_c, dy)
    exc = Excitation(kind="image", coverage=cov) if image else Excitation()
    model = build_colour_unit(params.press, params.anilox, params.unit, n_segments=n_segments, excitation=exc,
                              sensor_y_m=None if sensors else (0.0,), user_functions=user_functions)
    prepare(model, np.asarray(cov(0.0)))
    res = simulate(model, Scenario("bench", sim_time_s), solver_settings(step_s=1e-4, newton_absolute_tolerance=1e-4))
    return float(res.provenance["wall_time_s"])


def _objective(params, n_segments: int = 4, coupling_rtol: float | None = None) -> float:
    t0 = time.perf_counter()
    model = build_colour_unit(params.press, params.anilox, params.unit, n_segments=n_segments)
    lin = unit_linear(model)
    chain = model.handles["rollers"]["press"]
    b = chain.point_vector(model.mbs, 0.0, "x")
    kw = {} if coupling_rtol is None else {"coupling_rtol": coupling_rtol}
    lin_.frf(lin, b, b[None, :], np.linspace(50.0, 300.0, 500), **kw)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sim-time", type=float, default=0.2, help="simulated time per transient [s]")
    args = ap.parse_args(argv)
    p = load_colour_unit_params()
    best = lambda f: min(f() for _ in range(args.repeat))  # noqa: E731

    print(f"colour unit benchmark: h = 1e-4 s, {args.sim_time:g} s simulated per transient, min of {args.repeat}")
    print(f"{'case':<52} {'wall [s]':>9} {'real-time factor':>17}")
    cases = [
        ("N = 4, image at 700 m/min, symbolic nip, all sensors", dict()),
        ("  same, centre sensors only", dict(sensors=False)),
        ("  same, no image (no pre-step coverage update)", dict(image=False, sensors=False)),
        ("  same, Python nip law", dict(sensors=False, user_functions="python")),
    ]
    for label, kw in cases:
        w = best(lambda: _transient(p, 4, args.sim_time, **kw))
        print(f"{label:<52} {w:>9.3f} {args.sim_time / w:>17.2f}")
    print("target: real-time factor >= 10 (N = 4, 8 nip springs, image at 700 m/min)")

    t_obj = best(lambda: _objective(p))
    t_obj2 = best(lambda: _objective(p, coupling_rtol=1e-4))
    print(f"\nobjective evaluation (build, preload, linearise, FRF at 500 frequencies, N = 4): {1e3 * t_obj:.2f} ms; "
          f"with coupling_rtol = 1e-4: {1e3 * t_obj2:.2f} ms (target <= 5 ms)")

    ns = [4, 8, 16, 32]
    walls = [best(lambda n=n: _transient(p, n, args.sim_time, sensors=False)) for n in ns]
    slope = float(np.polyfit(np.log(ns), np.log(walls), 1)[0])
    print("\ncost vs N (transient, centre sensors): " + ", ".join(f"N={n}: {w:.3f} s" for n, w in zip(ns, walls))
          + f"; log-log slope {slope:.2f} (target <= 1.2)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
