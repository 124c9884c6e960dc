"""Seed sensitivity of the coefficient-weighted METIS partition, islands 100x100, 64 parts.

    ./setup.sh -- python comparisons/pc/partition_islands_seeds.py
Same solvers as partition_islands.py, Z = subdomain_vectors(partition_graph(A, 64, seed=s, weights="coefficient")).
"""
import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin.pc import DeflationPC, partition_graph, subdomain_vectors
from meshless_plugin.problems.benchmarks import create_islands_problem

comm = MPI.COMM_WORLD
pr = create_islands_problem(100, 1e6, comm)


def solve(Z, ksp_type, variant, inner):
    o = PETSc.Options()
    o["s_deflation_pc_type"] = inner
    if ksp_type == "gmres":
        o["s_ksp_gmres_cgs_refinement_type"] = "refine_always"
    ksp = PETSc.KSP().create(comm=comm)
    ksp.setOptionsPrefix("s_")
    ksp.setOperators(pr.A)
    ksp.setType(ksp_type)
    ksp.setTolerances(rtol=1e-7, max_it=1000)
    if ksp_type == "gmres":
        ksp.setGMRESRestart(500)
        ksp.setPCSide(PETSc.PC.Side.RIGHT)
    else:
        ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
    pc = ksp.getPC()
    pc.setType("python")
    pc.setPythonContext(DeflationPC(Z=Z, variant=variant))
    ksp.setFromOptions()
    x = pr.b.duplicate()
    ksp.solve(pr.b, x)
    its = ksp.getIterationNumber() if ksp.getConvergedReason() > 0 else -ksp.getIterationNumber()
    o.delValue("s_deflation_pc_type")
    o.delValue("s_ksp_gmres_cgs_refinement_type")
    ksp.destroy()
    x.destroy()
    return its


for seed in (0, 1, 2, 3, 4):
    lab = partition_graph(pr.A, 64, seed=seed, weights="coefficient")
    il = pr.labels
    owner = np.array([np.bincount(lab[il == k]).argmax() for k in range(il.max() + 1)])
    per_part = np.bincount(np.bincount(owner, minlength=lab.max() + 1), minlength=4)[:4]
    Z = subdomain_vectors(lab, comm)
    res = [solve(Z, "gmres", "adef2", "jacobi"), solve(Z, "gmres", "adef2", "ilu"), solve(Z, "cg", "bnn", "jacobi")]
    PETSc.Sys.Print(f"seed {seed}: parts with 0/1/2/3 islands {per_part.tolist()}  GMRES+jacobi {res[0]}  "
                    f"GMRES+ilu {res[1]}  CG+jacobi {res[2]}")
    Z.destroy()
pr.destroy()
