"""Throughput of the impact module: particle-steps per second, 1 and 2 numba threads.

Cases: the 450 m/s uniaxial plate impact of section 3.3 (Al 2024-T4 onto Cu OFHC, 5x5 particles
across, 3D with symmetry planes) and a 2D plane-strain elastic-plastic impact of about 1e5
particles (Cu onto Cu at 200 m/s). Run::

    ./setup.sh -- python comparisons/impact/benchmark.py [--n2d 100000] [--steps 40]

The machine is shared, so the 2-thread figure is printed as a ratio against the 1-thread run
measured in the same process, and each figure is the best of ``--repeat`` timings.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numba
import numpy as np

from meshless_plugin.impact import LeapfrogIntegrator, TLSPHScheme, create_box_body, get_material


def plate_case():
    al, cu = get_material("Al2024-T4"), get_material("Cu-OFHC")
    W = 0.2e-3
    dx = W / 5
    bodies = [create_box_body("flyer", al, [-2e-3, 0, 0], [0, W, W], dx, [450.0, 0, 0]),
              create_box_body("target", cu, [0, 0, 0], [10e-3, W, W], dx)]
    planes = [(1, 0.0), (1, W), (2, 0.0), (2, W)]
    return bodies, 3, planes


def case_2d(n: int):
    cu = get_material("Cu-OFHC")
    # target 2:1 box of 0.8 n particles, flyer of 0.2 n particles
    Lt = 10e-3
    dx = np.sqrt(Lt * Lt / 2 / (0.8 * n))
    bodies = [create_box_body("flyer", cu, [-Lt / 4, Lt / 4], [0, 3 * Lt / 4], dx, [200.0, 0]),
              create_box_body("target", cu, [0, 0], [Lt / 2, Lt], dx)]
    return bodies, 2, []


def run(bodies, dim, planes, steps, threads, repeat):
    numba.set_num_threads(threads)
    best = np.inf
    best_cpu = np.inf
    for _ in range(repeat):
        sc = TLSPHScheme()
        st = sc.setup(bodies, dim, planes)
        it = LeapfrogIntegrator(sc)
        for _ in range(3):  # warm-up (compilation, caches)
            it.step()
        t0 = time.perf_counter()
        c0 = time.process_time()
        for _ in range(steps):
            it.step()
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    # wall-clock rate, and rate per CPU-second (per core actually obtained on a shared machine)
    return st.n, st.n * steps / best, st.n * steps / best_cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n2d", type=int, default=100_000)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--json", default="comparisons/out/impact/benchmark.json")
    a = ap.parse_args()
    out = {}
    for name, case in (("plate_impact_450_3d", plate_case()), ("impact_2d", case_2d(a.n2d))):
        n, r1, c1 = run(*case, a.steps, 1, a.repeat)
        _, r2, c2 = run(*case, a.steps, 2, a.repeat)
        load = os.getloadavg()[0]
        out[name] = {"particles": n, "steps": a.steps, "psps_1thread": r1, "psps_2threads": r2,
                     "speedup_2": r2 / r1, "psps_per_cpu_s_1thread": c1,
                     "psps_per_cpu_s_2threads": c2, "loadavg_1min": load}
        print(f"{name:22s} n={n:7d}  wall: 1 thread {r1:10.3e} particle-steps/s, 2 threads "
              f"{r2:10.3e}, speed-up {r2 / r1:.2f} | per CPU-second: 1 thread {c1:10.3e}, "
              f"2 threads {c2:10.3e} (load average {load:.1f} on {os.cpu_count()} cores)",
              flush=True)
    os.makedirs(os.path.dirname(a.json), exist_ok=True)
    with open(a.json, "w") as f:
        json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
