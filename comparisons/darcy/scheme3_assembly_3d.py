r"""Scheme III against MPFA-O: 3D assembly time on the same full-tensor problem, in one process.

Scheme III (``mmpfa``, Eqs. (4.62), (4.66)-(4.72)) on a lattice cloud of ``n^3`` particles and MPFA-O
(section 4.1.1) on a Cartesian grid of ``n^3`` cells, both on the unit cube with the heterogeneous full
tensor (4.87) and Dirichlet data on the whole boundary (the ``hetero_4_87`` scene's problem). The cloud
and the grid are built outside the timers and the numba code is compiled by a small first call; each
method's timer holds its assembly only:

* Scheme III: :func:`~meshless_plugin.operators.assemble_mmpfa` with everything it does (neighbour
  search, correction tensors, row coefficients, the off-diagonal product (4.71)-(4.72), PETSc matrix);
  its own split (neighbours / rows / product / PETSc) is printed beside it.
* MPFA-O: :func:`~meshless_plugin.reference.mpfa.assemble_mpfa` (local systems, elimination, PETSc matrix
  and right-hand side).

``--repeat`` runs of each (alternating), minimum and median of the wall time; the ratio is Scheme III /
MPFA-O (also of the CPU time of the process, which a loaded machine disturbs less). The machine load
(``uptime``) is printed at the start and the end and stored in the JSON::

    ./setup.sh -- python comparisons/darcy/scheme3_assembly_3d.py [--n 30] [--repeat 3] [--out comparisons/out/darcy]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from mpi4py import MPI

from meshless_plugin.cloud import create_box_cloud
from meshless_plugin.kernels import get_kernel
from meshless_plugin.operators import assemble_mmpfa
from meshless_plugin.problems.permeability import tensor_4_87
from meshless_plugin.reference.grids import SIDE_NAMES, create_cartesian_grid
from meshless_plugin.reference.mpfa import assemble_mpfa

KERNEL = "cubic"
SMOOTHING = 1.3  # the hetero_4_87 scene's smoothing factor


def load() -> str:
    """``uptime``'s output (the load average from /proc if the command is missing)."""
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "load average: " + ", ".join(f"{v:.2f}" for v in os.getloadavg())


class Scheme3:
    def __init__(self, n: int, comm):
        self.cloud = create_box_cloud([[0.0, 1.0]] * 3, [n] * 3, smoothing_factor=SMOOTHING,
                                      kernel_support=get_kernel(KERNEL).support, comm=comm)
        self.K = tensor_4_87(self.cloud.x)
        self.dirichlet = self.cloud.boundary_mask("all")[: self.cloud.n_owned]
        self.comm = comm

    def __call__(self) -> tuple[float, dict]:
        self.comm.barrier()
        t0, c0 = time.perf_counter(), time.process_time()
        op = assemble_mmpfa(self.cloud, self.K, scheme="mmpfa", kernel=KERNEL, dirichlet=self.dirichlet,
                            dirichlet_diagonal="auto")
        c = time.process_time() - c0
        self.comm.barrier()
        t = time.perf_counter() - t0
        info = {"nnz": op.nnz, "stages": dict(op.time_stages), "cpu": c}
        op.destroy()
        return t, info


class MpfaO:
    def __init__(self, n: int, comm):
        self.grid = create_cartesian_grid([[0.0, 1.0]] * 3, [n] * 3)
        self.K = tensor_4_87(self.grid.cell_centres)
        self.dirichlet = {s: 0.0 for s in SIDE_NAMES[:6]}
        self.comm = comm

    def __call__(self) -> tuple[float, dict]:
        self.comm.barrier()
        t0, c0 = time.perf_counter(), time.process_time()
        A, b = assemble_mpfa(self.grid, self.K, dirichlet=self.dirichlet, comm=self.comm)
        c = time.process_time() - c0
        self.comm.barrier()
        t = time.perf_counter() - t0
        info = {"nnz": int(A.getInfo()["nz_used"]), "cpu": c}
        A.destroy()
        b.destroy()
        return t, info


def _summary(times: list[float], infos: list[dict]) -> dict:
    cpu = [i["cpu"] for i in infos]
    return {"times": times, "min": min(times), "median": statistics.median(times), "cpu_times": cpu,
            "cpu_min": min(cpu), "nnz": infos[0]["nnz"],
            **({"stages": infos[int(np.argmin(times))]["stages"]} if "stages" in infos[0] else {})}


def run(n: int, repeat: int, comm=MPI.COMM_WORLD) -> dict:
    # numba compilation (or loading its cache) and PETSc's first calls, outside the timers
    for warm in (Scheme3(4, comm), MpfaO(4, comm)):
        warm()
    s3, mo = Scheme3(n, comm), MpfaO(n, comm)
    t3, i3, tm, im = [], [], [], []
    for _ in range(repeat):
        t, i = s3()
        t3.append(comm.allreduce(t, op=MPI.MAX))
        i3.append(i)
        t, i = mo()
        tm.append(comm.allreduce(t, op=MPI.MAX))
        im.append(i)
    rec = {"n": n, "unknowns": n**3, "ranks": comm.size, "repeat": repeat, "tensor": "(4.87)",
           "boundary": "Dirichlet, whole boundary", "kernel": KERNEL, "smoothing_factor": SMOOTHING,
           "scheme_iii": _summary(t3, i3), "mpfa_o": _summary(tm, im)}
    rec["ratio_min"] = rec["scheme_iii"]["min"] / rec["mpfa_o"]["min"]
    rec["ratio_median"] = rec["scheme_iii"]["median"] / rec["mpfa_o"]["median"]
    rec["ratio_cpu_min"] = rec["scheme_iii"]["cpu_min"] / rec["mpfa_o"]["cpu_min"]
    return rec


def _write_json(path: Path, rec: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(rec, indent=1))
    os.replace(tmp, path)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--n", type=int, default=30, help="particles (cells) per side (default 30)")
    p.add_argument("--repeat", type=int, default=3, help="timed runs of each method (default 3)")
    p.add_argument("--out", type=Path, default=Path("comparisons/out/darcy"))
    args = p.parse_args(argv)
    if args.n < 4 or args.repeat < 1:
        p.error("--n must be at least 4 and --repeat at least 1")
    comm = MPI.COMM_WORLD
    start = load()
    if comm.rank == 0:
        print(f"uptime at start: {start}", flush=True)
    rec = run(args.n, args.repeat, comm)
    rec["uptime_start"] = start
    rec["uptime_end"] = load()
    rec["command"] = " ".join([Path(sys.executable).name] + sys.argv)
    if comm.rank == 0:
        s3, mo = rec["scheme_iii"], rec["mpfa_o"]
        print(f"{args.n}^3 = {args.n**3} unknowns, tensor (4.87), {comm.size} rank(s), {args.repeat} run(s) each")
        for label, r in (("Scheme III", s3), ("MPFA-O", mo)):
            ts = ", ".join(f"{t:.3g}" for t in r["times"])
            print(f"  {label:10s} assembly: min {r['min']:.3g} s, median {r['median']:.3g} s  "
                  f"(runs {ts}; CPU min {r['cpu_min']:.3g} s on rank 0; nnz {r['nnz']})")
        print("  Scheme III stages (fastest run): "
              + ", ".join(f"{k} {v:.3g} s" for k, v in s3["stages"].items()))
        print(f"  Scheme III / MPFA-O: {rec['ratio_min']:.2f} (min), {rec['ratio_median']:.2f} (median), "
              f"{rec['ratio_cpu_min']:.2f} (CPU time, min)")
        print(f"uptime at end: {rec['uptime_end']}")
        out = args.out / f"scheme3_assembly_3d_n{args.n}_np{comm.size}.json"
        _write_json(out, rec)
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
