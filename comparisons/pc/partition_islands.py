"""Subdomain deflation Z_db (Eq. (5.24)) on the islands problem (section 5.4.1): lattice / kmeans /
METIS (unweighted and coefficient-weighted) partitions, 16/32/64 parts.

    ./setup.sh -- python comparisons/pc/partition_islands.py [n]        (n = 100 by default)

GMRES: right preconditioned, restart 500, CGS + refinement, rtol 1e-7, max 1000 (as
comparisons/pc/thesis_tables.py), DeflationPC variant adef2, inner M = jacobi or ilu.
CG: DeflationPC variant bnn (symmetric), inner M = jacobi, unpreconditioned-norm rtol 1e-7.
Negative = not converged within max_it. "cut" = islands split over more than one part.
"""
import sys
import time

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin.pc import partition_graph, partition_points, set_appctx
from meshless_plugin.problems.benchmarks import create_islands_problem

comm = MPI.COMM_WORLD
n = int(sys.argv[1]) if len(sys.argv) > 1 else 100
pr = create_islands_problem(n, 1e6, comm)
rtol, max_it = 1e-7, 1000


def solve(ksp_type, opts):
    o = PETSc.Options()
    full = {"pc_type": "python", "pc_python_type": "meshless_plugin.pc.DeflationPC",
            "deflation_space": "subdomain", **opts}
    if ksp_type == "gmres":
        full["ksp_gmres_cgs_refinement_type"] = "refine_always"
    for k, v in full.items():
        o["m_" + k] = v
    ksp = PETSc.KSP().create(comm=comm)
    ksp.setOptionsPrefix("m_")
    ksp.setOperators(pr.A)
    ksp.setType(ksp_type)
    ksp.setTolerances(rtol=rtol, max_it=max_it)
    if ksp_type == "gmres":
        ksp.setGMRESRestart(500)
        ksp.setPCSide(PETSc.PC.Side.RIGHT)
    else:
        ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
    set_appctx(ksp.getPC(), coordinates=pr.coordinates)
    ksp.setFromOptions()
    x = pr.b.duplicate()
    t = time.perf_counter()
    ksp.solve(pr.b, x)
    t = time.perf_counter() - t
    its = ksp.getIterationNumber() if ksp.getConvergedReason() > 0 else -ksp.getIterationNumber()
    for k in full:
        o.delValue("m_" + k)
    ksp.destroy()
    x.destroy()
    return its, t


def islands_cut(parts):
    lab = np.concatenate(comm.allgather(parts))
    il = np.concatenate(comm.allgather(pr.labels))
    return int(sum(len(np.unique(lab[il == k])) > 1 for k in range(il.max() + 1)))


METHODS = {"lattice": {"deflation_partition": "lattice"},
           "kmeans": {"deflation_partition": "kmeans"},
           "metis": {"deflation_partition": "metis", "deflation_partition_weights": "none"},
           "metis-coef": {"deflation_partition": "metis", "deflation_partition_weights": "coefficient"}}
CONFIGS = {"GMRES+jacobi": ("gmres", {"deflation_variant": "adef2", "deflation_pc_type": "jacobi"}),
           "GMRES+ilu": ("gmres", {"deflation_variant": "adef2",
                                   "deflation_pc_type": "ilu" if comm.size == 1 else "bjacobi"}),
           "CG+jacobi": ("cg", {"deflation_variant": "bnn", "deflation_pc_type": "jacobi"})}
PETSc.Sys.Print(f"islands {n}x{n}, contrast 1e6, {comm.size} rank(s), rtol {rtol}")
PETSc.Sys.Print(f"{'parts':>5s} {'partition':11s} {'n':>3s} {'cut':>4s} " + " ".join(f"{c:>13s}" for c in CONFIGS))
for nd in (16, 32, 64):
    for mname, mopt in METHODS.items():
        if mname.startswith("metis"):
            parts = partition_graph(pr.A, nd, weights=mopt.get("deflation_partition_weights", "none"))
        else:
            parts = partition_points(pr.coordinates, nd, comm, method=mname)
        nparts = comm.allreduce(int(parts.max()) + 1 if parts.size else 0, op=MPI.MAX)
        res = [solve(kt, {"deflation_n_parts": nd, **mopt, **copt}) for kt, copt in CONFIGS.values()]
        PETSc.Sys.Print(f"{nd:5d} {mname:11s} {nparts:3d} {islands_cut(parts):4d} "
                        + " ".join(f"{its:6d} ({t:4.1f}s)" for its, t in res))
pr.destroy()
