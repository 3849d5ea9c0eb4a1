"""Sweep benchmark: colour-unit bounce cases per second on 1 and 2 workers, process pool vs Dask.

The same case table (print speeds x contact stiffness, the default image, two
revolutions, :func:`flexmbs.app.sweep_cases.bounce_case`) runs

* in this process (``serial``: no pool, the reference cost of one case),
* on a local process pool with 1 and 2 workers,
* on a Dask LocalCluster (127.0.0.1, no dashboard) with 1 and 2 workers.

The pool or cluster is started and warmed up (short cases on every worker) before the
clock starts; start-up is reported apart. Scaling efficiency = rate(2) / (2
rate(1)); Dask overhead per case = (t_dask - t_pool) / n_cases relative to the
pool's time per case and worker. Each run is repeated ``--repeat`` times and
the fastest is reported (a shared machine is noisy).

Usage: ``python bench/sweep.py [--repeat N] [--quick]``
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

from flexmbs.app.sweep import SweepDefinition, run_sweep, sweep_executor  # noqa: E402

BOUNCE = "flexmbs.app.sweep_cases:bounce_case"


def _definition(quick: bool, tag: str) -> SweepDefinition:
    speeds = [300.0, 450.0, 600.0, 700.0] if quick else [250.0, 300.0, 350.0, 400.0, 450.0, 500.0, 600.0, 700.0]
    a1 = [5e6, 2e7] if quick else [5e6, 1e7, 2e7]
    return SweepDefinition.grid(BOUNCE, {"nip_a1_n_per_m2": a1, "speed_m_per_min": speeds},
                                {"revolutions": 2.0}, name=f"bench {tag}")


def _silent(msg: str) -> None:
    pass


def _timed(executor, workers: int, definition: SweepDefinition, repeat: int, root: Path) -> dict:
    """Start (and time) the backend, warm it up, then the fastest of ``repeat`` full sweeps."""
    t0 = time.perf_counter()
    with sweep_executor(executor, workers) as ex:
        # Several short cases per worker, so that every worker has imported Exudyn before the clock starts.
        warm = SweepDefinition.grid(BOUNCE, {"speed_m_per_min": [700.0 + i for i in range(4 * max(workers, 1))]},
                                    {"revolutions": 0.5}, name="warm-up")
        run_sweep(warm, root / f"warm-{executor}-{workers}", executor=ex, progress=_silent)
        startup = time.perf_counter() - t0
        best, res = float("inf"), None
        for k in range(repeat):
            out = root / f"run-{executor}-{workers}-{k}"
            t = time.perf_counter()
            res = run_sweep(definition, out, executor=ex, progress=_silent)
            best = min(best, time.perf_counter() - t)
            shutil.rmtree(out, ignore_errors=True)
    assert res is not None and res.n_ok == len(definition), res.errors()
    case_time = sum(r["provenance"]["wall_time_s"] for r in res.records) / len(res.records)
    return {"wall_s": best, "startup_s": startup, "cases_per_s": len(definition) / best, "case_s": case_time}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2, help="runs per configuration; the fastest is reported (default 2)")
    ap.add_argument("--quick", action="store_true", help="8 cases instead of 24, 1 repeat")
    args = ap.parse_args(argv)
    repeat = 1 if args.quick else args.repeat
    d = _definition(args.quick, "bounce")
    n = len(d)
    root = Path(tempfile.mkdtemp(prefix="flexmbs-bench-sweep-"))
    try:
        rows = {}
        for label, ex, w in (("serial (this process)", "serial", 1), ("process pool", "process", 1),
                             ("process pool", "process", 2), ("Dask LocalCluster", "dask-local", 1),
                             ("Dask LocalCluster", "dask-local", 2)):
            print(f"... {label}, {w} worker(s)", file=sys.stderr, flush=True)
            rows[(ex, w)] = (label, _timed(ex, w, d, repeat, root))
    finally:
        shutil.rmtree(root, ignore_errors=True)
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    print(f"# {n} bounce cases (default image, 2 revolutions, N = 4; speeds x a1), fastest of {repeat}; "
          f"{os.cpu_count()} CPUs, load average before the last run {load:.2f}")
    print(f"{'executor':<22} {'workers':>7} {'wall [s]':>9} {'cases/s':>8} {'s/case in worker':>17} "
          f"{'efficiency':>10} {'start-up [s]':>12}")
    for (ex, w), (label, r) in rows.items():
        base = rows.get((ex, 1), (None, None))[1]
        eff = r["cases_per_s"] / (w * base["cases_per_s"]) if base and w > 1 else None
        print(f"{label:<22} {w:>7} {r['wall_s']:>9.2f} {r['cases_per_s']:>8.2f} {r['case_s']:>17.3f} "
              f"{(f'{eff:.2f}' if eff is not None else '-'):>10} {r['startup_s']:>12.2f}")
    print("# Dask vs process pool, same workers: overhead per case relative to the pool's time per case and worker")
    for w in (1, 2):
        tp, td = rows[("process", w)][1]["wall_s"], rows[("dask-local", w)][1]["wall_s"]
        per_case_pool = tp * w / n
        print(f"  {w} worker(s): pool {tp:.2f} s, Dask {td:.2f} s, overhead {1e3 * (td - tp) / n:+.1f} ms per case "
              f"({100 * (td - tp) / tp:+.1f} % of {1e3 * per_case_pool:.0f} ms per case and worker)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
