"""Throughput of the impact module: particle-steps per second, 1 and 2 numba threads.

Cases: the 450 m/s uniaxial plate impact of section 3.3 (Al 2024-T4 onto Cu OFHC, 5x5 particles
across, 3D with symmetry planes) and a 2D plane-strain elastic-plastic impact of about 1e5
particles (Cu onto Cu at 200 m/s), the latter with the plane-strain passes (``impact_2d``) and,
for comparison, with the generic 3x3 passes (``impact_2d_generic``). Run::

    ./setup.sh -- python comparisons/impact/benchmark.py [--n2d 100000] [--steps 20] [--repeat 5]

The machine is shared, so everything is measured within one run: each case is set up once and
then stepped alternately on 1 and on 2 threads, ``--repeat`` times, and each figure is the best
of those timings (wall clock, and per CPU-second of the process, i.e. per core actually
obtained). The speed-up is the ratio of the best wall-clock times; the load average is printed
next to it.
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


def run(bodies, dim, planes, steps, threads, repeat, **opts):
    """Best wall and CPU time of ``steps`` steps per thread count, interleaved."""
    sc = TLSPHScheme(**opts)
    st = sc.setup(bodies, dim, planes)
    it = LeapfrogIntegrator(sc)
    wall = {t: np.inf for t in threads}
    cpu = {t: np.inf for t in threads}
    for t in threads:  # warm-up (compilation, first-touch of the buffers)
        numba.set_num_threads(t)
        for _ in range(3):
            it.step()
    for _ in range(repeat):
        for t in threads:
            numba.set_num_threads(t)
            t0, c0 = time.perf_counter(), time.process_time()
            for _ in range(steps):
                it.step()
            wall[t] = min(wall[t], time.perf_counter() - t0)
            cpu[t] = min(cpu[t], time.process_time() - c0)
    return st.n, {t: st.n * steps / wall[t] for t in threads}, \
        {t: st.n * steps / cpu[t] for t in threads}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n2d", type=int, default=100_000)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cases", nargs="+", default=["plate_impact_450_3d", "impact_2d",
                                                   "impact_2d_generic"])
    ap.add_argument("--json", default="comparisons/out/impact/benchmark.json")
    a = ap.parse_args(argv)
    threads = [1, 2] if numba.config.NUMBA_NUM_THREADS >= 2 else [1]
    cases = {"plate_impact_450_3d": (plate_case, {}),
             "impact_2d": (lambda: case_2d(a.n2d), {}),
             "impact_2d_generic": (lambda: case_2d(a.n2d), {"specialised": False})}
    out = {}
    for name in a.cases:
        make, opts = cases[name]
        load0 = os.getloadavg()[0]
        n, wall, cpu = run(*make(), a.steps, threads, a.repeat, **opts)
        load1 = os.getloadavg()[0]
        r1, c1 = wall[1], cpu[1]
        r2, c2 = wall.get(2, np.nan), cpu.get(2, np.nan)
        out[name] = {"particles": n, "steps": a.steps, "repeat": a.repeat,
                     "psps_1thread": r1, "psps_2threads": r2, "speedup_2": r2 / r1,
                     "psps_per_cpu_s_1thread": c1, "psps_per_cpu_s_2threads": c2,
                     "loadavg_1min": [load0, load1]}
        print(f"{name:20s} n={n:7d}  wall: 1 thread {r1:9.3e} particle-steps/s, 2 threads "
              f"{r2:9.3e}, speed-up {r2 / r1:.2f} | per CPU-second: 1 thread {c1:9.3e}, "
              f"2 threads {c2:9.3e} (load average {load0:.1f}-{load1:.1f} on "
              f"{os.cpu_count()} cores)", flush=True)
    if "impact_2d" in out and "impact_2d_generic" in out:
        g, s = out["impact_2d_generic"], out["impact_2d"]
        out["specialised_over_generic_per_cpu_s"] = (s["psps_per_cpu_s_1thread"]
                                                     / g["psps_per_cpu_s_1thread"])
        print(f"plane-strain passes over generic passes, 1 thread per CPU-second: "
              f"{out['specialised_over_generic_per_cpu_s']:.2f}")
    if a.json:
        os.makedirs(os.path.dirname(a.json) or ".", exist_ok=True)
        with open(a.json, "w") as f:
            json.dump(out, f, indent=2)
    return out


if __name__ == "__main__":
    main()
