r"""Scheme III on the ``cells`` layout with and without its row repair (issue 13), beside ``grid`` and the
monotone scheme.

2D: ``nx x ny`` cells, f = 1.3, the tensor of (4.87), ``sin(x) exp(y) + 2``, LU. 3D: ``n^3`` cells and the
``grid`` lattice of ``n^3`` particles, the tensor of the ``hetero_4_87`` scene, ``sin(x) exp(y) + z + 2``,
GMRES + BoomerAMG. Prints, per case: relative L2 error at the cells, the max and median local error,
the rows repaired and the largest ``|a_IJ| / a_II`` of the scheme rows::

    ./setup.sh -- python comparisons/stiff/scheme3_cells.py [--2d 40x30 80x60 160x120] [--3d 10 30]
"""

from __future__ import annotations

import argparse
import subprocess

import numpy as np
from mpi4py import MPI

from meshless_plugin.operators import LinearProblem, matrix_diagnostics
from meshless_plugin.problems import parse_scene
from meshless_plugin.problems.build import build_cloud, exact_solution_of
from meshless_plugin.problems.permeability import permeability_at_particles

K2 = [["10 + (x+2)**2 + y**2", "2 + 2*np.sin(x*y)"], ["2 + 2*np.sin(x*y)", "2"]]
K3 = [["10 + (x+2)**2 + y**2", "2 + 2*np.sin(x*y)", "1 + np.cos(x*z)"],
      ["2 + 2*np.sin(x*y)", "2", "1 + np.sin(y*z)"],
      ["1 + np.cos(x*z)", "1 + np.sin(y*z)", "20 + (z+2)**2 + y**2"]]
LU = {"ksp_type": "preonly", "pc_type": "lu"}
AMG = {"ksp_type": "gmres", "pc_type": "hypre", "ksp_rtol": 1e-11, "ksp_max_it": 3000}


def scene(n, layout):
    dim = len(n)
    return parse_scene({
        "name": "scheme3_cells", "task": "solve", "domain": {"box": [[0.0, 1.0]] * dim},
        "particles": {"layout": layout, "n": list(n), "smoothing_factor": 1.3},
        "physics": {"permeability": K2 if dim == 2 else K3},
        "exact": {"solution": "np.sin(x) * np.exp(y) + 2" if dim == 2 else "np.sin(x) * np.exp(y) + z + 2"},
        "boundary": {"dirichlet": "all"}, "method": {"scheme": "mmpfa"}})


def solve(sc, scheme="mmpfa", **opts):
    comm = MPI.COMM_WORLD
    cloud = build_cloud(sc, comm)
    ex = exact_solution_of(sc)
    n = cloud.n_owned
    cell = np.asarray(cloud.fields["is_cell"][:n], bool) if "is_cell" in cloud.fields else \
        ~cloud.boundary_mask("all")[:n]
    p = LinearProblem(cloud, permeability_at_particles(sc, cloud), scheme=scheme, dirichlet=~cell,
                      dirichlet_values=ex.u, source=ex.source, petsc_options=LU if sc.dim == 2 else AMG, **opts)
    u = p.solve(as_function=False)
    op = p.operator
    d = matrix_diagnostics(op.A, ~cell)
    ue = ex.u(cloud.x[:n])
    e = np.abs(u - ue)[cell]
    V = cloud.volume[:n][cell]
    errs = np.concatenate(comm.allgather(e))
    l2 = np.sqrt(comm.allreduce(float(np.sum(e ** 2 * V))) / comm.allreduce(float(np.sum(ue[cell] ** 2 * V))))
    out = {"l2_rel": l2, "max": float(errs.max()), "median": float(np.median(errs)),
           "repaired": getattr(op, "n_repaired", getattr(op, "n_widened", 0)),
           "max_offdiag_ratio": d["max_offdiag_ratio"]}
    p.destroy()
    return out


def line(label, r):
    print(f"| {label} | {r['l2_rel']:.3e} | {r['max']:.3e} | {r['median']:.3e} | {r['max'] / r['median']:.1f} | "
          f"{r['repaired']} | {r['max_offdiag_ratio']:.3g} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--2d", dest="two", nargs="*", default=["40x30", "80x60", "160x120"])
    ap.add_argument("--3d", dest="three", nargs="*", type=int, default=[10, 30])
    args = ap.parse_args()
    print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    print("\n| case | l2_rel | max error | median error | max / median | rows repaired (monotone: widened) | "
          "max abs(a_IJ)/a_II |")
    print("|---|---|---|---|---|---|---|")
    for s in args.two:
        n = [int(v) for v in s.split("x")]
        sc = scene(n, "cells")
        line(f"2D cells {s} mmpfa, repair off", solve(sc, repair=False))
        line(f"2D cells {s} mmpfa", solve(sc))
        line(f"2D cells {s} mmpfa-monotone", solve(sc, scheme="mmpfa-monotone"))
    for n in args.three:
        line(f"3D grid {n}^3 mmpfa", solve(scene([n] * 3, "grid")))
        sc = scene([n] * 3, "cells")
        line(f"3D cells {n}^3 mmpfa, repair off", solve(sc, repair=False))
        line(f"3D cells {n}^3 mmpfa", solve(sc))
    print("\nuptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())


if __name__ == "__main__":
    main()
