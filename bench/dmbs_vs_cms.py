"""DMBS vs CMS colour-unit transient: wall time at equal accuracy, measured side by side in one run.

The transient is the seed's operating point: 700 m/min, the default plate
image, both rollers in contact on their bearings, h = 1e-4 s, the same Newton
settings for every case (:func:`flexmbs.app.colour_unit.print_run`). Cases:

* DMBS N = 8: the cheapest chain that is within 2 % of the 3D FE on every
  operating mode, and stays there for every finer chain
  (``studies/dmbs_vs_cms.py``); N = 4 for reference (2.3 %);
* CMS 6 Craig-Bampton modes (the cheapest CMS within 2 %, markers and sensors
  on virtual axis nodes, the default);
* CMS 6 modes with the markers on the meshed section nodes (about 130-170
  nodes per nip station): what FE-MBS coupling through the mesh interface costs.
  It is simulated for ``--mesh-sim-time`` only (default 0.05 s) and quoted
  per simulated second, labelled so.

Each case: total wall time (model build from the FE cache, static preload,
integration), integration alone, and the real-time factor. The mesh and
modes are built once before timing (cache warm); each case is the minimum of
``--repeat`` runs.

Usage: ``python bench/dmbs_vs_cms.py [--sim-time 1.0] [--mesh-sim-time 0.05] [--repeat 1]``
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

from flexmbs.app.colour_unit import print_run  # noqa: E402
from flexmbs.models.colour_unit import load_colour_unit_params  # noqa: E402
from flexmbs.models.print_image import default_plate_image  # noqa: E402

CASES = (
    ("DMBS N = 8", {"n_segments": 8}),
    ("DMBS N = 4", {"n_segments": 4}),
    ("CMS 6 modes, axis nodes", {"roller_kind": "modal", "roller_options": {"n_modes": 6}}),
    ("CMS 6 modes, section nodes", {"roller_kind": "modal", "roller_options": {"n_modes": 6, "marker_nodes": "mesh"}}),
)


def _case(params, kw: dict, sim_time_s: float) -> dict:
    image = default_plate_image(float(params.unit["plate_repeat_m"]), float(params.unit["print_width_m"]))
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(sys.stderr):
        run = print_run(params, image, 700.0 / 60.0, sim_time_s, step_s=1e-4, **kw)
    total = time.perf_counter() - t0
    integ = float(run.result.provenance["wall_time_s"])
    return {"total_s": total, "integration_s": integ, "setup_s": total - integ, "sim_s": sim_time_s,
            "loss": float(run.loss.loss_share_any), "margin": float(run.loss.margin_min)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim-time", type=float, default=1.0, help="simulated time of the DMBS and axis-node CMS cases [s]")
    ap.add_argument("--mesh-sim-time", type=float, default=0.05, help="simulated time of the section-node CMS case [s]")
    ap.add_argument("--repeat", type=int, default=1)
    a = ap.parse_args()
    params = load_colour_unit_params()
    _case(params, CASES[2][1], 0.001)  # warm the FE cache (mesh, modes) outside the timing
    rows = {}
    for label, kw in CASES:
        sim = a.mesh_sim_time if kw.get("roller_options", {}).get("marker_nodes") == "mesh" else a.sim_time
        runs = [_case(params, kw, sim) for _ in range(max(1, a.repeat))]
        rows[label] = min(runs, key=lambda r: r["total_s"])
        r = rows[label]
        print(f"{label:<28} sim {r['sim_s']:5.3f} s  total {r['total_s']:7.2f} s  (setup {r['setup_s']:5.2f} s, "
              f"integration {r['integration_s']:7.2f} s, {r['integration_s'] / r['sim_s']:7.2f} s per simulated s)  "
              f"RTF {r['sim_s'] / r['integration_s']:6.3f}  loss {100 * r['loss']:.2f} %  margin {r['margin']:.3f}",
              flush=True)
    d, c, m = rows["DMBS N = 8"], rows["CMS 6 modes, axis nodes"], rows["CMS 6 modes, section nodes"]
    print(f"\nequal accuracy (2 %), {a.sim_time:g} s transient: CMS / DMBS = {c['total_s'] / d['total_s']:.1f}x total, "
          f"{c['integration_s'] / d['integration_s']:.1f}x integration (goal: >= 20x)")
    per_s = lambda r: r["integration_s"] / r["sim_s"]  # noqa: E731
    print(f"section-node interface: {per_s(m) / per_s(c):.0f}x the axis-node CMS and {per_s(m) / per_s(d):.0f}x DMBS "
          f"per simulated second (integration); a {a.sim_time:g} s transient would take about "
          f"{per_s(m) * a.sim_time + m['setup_s']:.0f} s")
    print(f"CMS (axis nodes) {a.sim_time:g} s colour-unit transient: {c['total_s']:.2f} s wall (target: <= 10 s)")


if __name__ == "__main__":
    main()
