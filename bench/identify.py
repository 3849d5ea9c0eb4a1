"""Identification benchmark: objective evaluations per second, and one identification step of >= 2000 evaluations.

* objective evaluations per second of each step's objective (build the colour unit, static preload in
  contact, linearise, FRF at the measured frequencies, error against the drive point), serial in this
  process, the minimum time of ``--repeat`` batches of ``--batch`` evaluations at random trial vectors;
  the same batch on the sweep executor's local process pool (``--workers``, default 2), pool start-up
  excluded, and the pool's start-up time;
* one identification step (the ``installed`` step by default: GA population 80, 25 generations, then a
  300-evaluation Nelder-Mead polish: 80 + 24 x 78 + <= 300 >= 2000 evaluations), serial and on the pool,
  pool start-up included; the results are identical (checked).

The machine is shared and noisy: read the numbers as orders of magnitude.

Usage: ``python bench/identify.py [--step installed] [--workers 2] [--repeat 3] [--batch 64] [--quick]``
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

from flexmbs.app.identify import _evaluate, evaluation_executor, identify_step, step_problem  # noqa: E402
from flexmbs.app.virtual_experiment import (DEFAULT_INFEEDS_M, NoiseModel, infeed_name, synthesize,  # noqa: E402
                                            synthesize_all)
from flexmbs.models.colour_unit import load_colour_unit_params  # noqa: E402

STEP_NAMES = ("free", "installed", "installed_z", "contact", "contact_infeeds")


def _measured(params, step: str):
    if step == "contact_infeeds":
        ve = synthesize_all(params, n_segments=4, infeeds_m=DEFAULT_INFEEDS_M)
        return [ve[infeed_name(d)] for d in DEFAULT_INFEEDS_M]
    cfg = {"installed_z": "installed"}.get(step, step)
    return synthesize(params, cfg, n_segments=4, noise=NoiseModel(0.02, 0.005, 0))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--step", default="installed", choices=STEP_NAMES, help="step of the full identification run")
    ap.add_argument("--workers", type=int, default=2, help="pool processes (default 2)")
    ap.add_argument("--repeat", type=int, default=3, help="batches per case; the minimum is reported")
    ap.add_argument("--batch", type=int, default=64, help="evaluations per batch")
    ap.add_argument("--population", type=int, default=80)
    ap.add_argument("--generations", type=int, default=25)
    ap.add_argument("--quick", action="store_true", help="1 repeat, 32 per batch, population 40 x 10 (not >= 2000)")
    args = ap.parse_args(argv)
    if args.quick:
        args.repeat, args.batch, args.population, args.generations = 1, 32, 40, 10
    params = load_colour_unit_params()
    rng = np.random.default_rng(0)
    print(f"objective evaluations per second (N = 4, {args.batch} per batch, min of {args.repeat}; pool: {args.workers} processes)")
    print(f"{'step':<16} {'n_freq':>6} {'serial ms/eval':>15} {'serial eval/s':>14} {'pool eval/s':>12} {'speed-up':>9}")
    measured = {s: _measured(params, s) for s in STEP_NAMES}
    t = time.perf_counter()
    with evaluation_executor(args.workers) as ex:
        _evaluate(step_problem(measured["installed"], "installed", params), rng.random((args.workers, 2)), ex)  # warm
        t_start = time.perf_counter() - t
        for s in STEP_NAMES:
            prob = step_problem(measured[s], s, params)
            units = rng.random((args.batch, len(prob.fit)))
            _evaluate(prob, units[:2], None)
            ts, tp = np.inf, np.inf
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                a = _evaluate(prob, units, None)
                ts = min(ts, time.perf_counter() - t0)
                t0 = time.perf_counter()
                b = _evaluate(prob, units, ex)
                tp = min(tp, time.perf_counter() - t0)
                assert np.array_equal(a, b), "pool and serial objectives differ"
            print(f"{s:<16} {prob.freq_hz.size:>6} {1e3 * ts / args.batch:>15.2f} {args.batch / ts:>14.0f} "
                  f"{args.batch / tp:>12.0f} {ts / tp:>8.2f}x")
    print(f"pool start-up (spawn, import, first evaluation): {t_start:.2f} s")
    print()
    n_ga = args.population + (args.generations - 1) * (args.population - 2)
    print(f"one identification step: {args.step}, GA {args.population} x {args.generations} ({n_ga} evaluations) + polish (<= 300)")
    print(f"{'where':<22} {'evaluations':>11} {'GA s':>7} {'polish s':>9} {'total s':>8} {'eval/s':>7}")
    results = {}
    for label, workers in (("serial", 1), (f"pool ({args.workers} processes)", args.workers)):
        with tempfile.TemporaryDirectory() as d:
            r = identify_step(measured[args.step], args.step, params, Path(d) / "run", seed=0, population=args.population,
                              generations=args.generations, workers=workers)
        results[label] = r
        w = r.wall_time_s
        print(f"{label:<22} {r.n_evaluations:>11} {w['ga']:>7.2f} {w['polish']:>9.2f} {w['total']:>8.2f} "
              f"{r.n_evaluations / w['total']:>7.0f}")
    a, b = results.values()
    print(f"same result serial and pool: {a.values == b.values} ({', '.join(f'{k} = {v:.6g}' for k, v in a.values.items())})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
