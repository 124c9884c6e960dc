"""MeshlessMGPC (PCMG with the MsRSB-smoothed meshless interpolation) against hypre on the islands.

Islands (discs) at contrast ``--contrast`` (k inside = contrast x k outside), TPFA, ``--sizes`` n x n;
CG with the true residual to rtol 1e-8. For each size and solver, in one run: iterations to rtol,
iterations to a relative error of 1e-6 against the refined MUMPS solution (untimed second run),
set-up and solve seconds (best of ``--repeat``, the solvers interleaved) and the ratios to hypre.
The load average is printed before and after.

    ./setup.sh -- python comparisons/pc/meshless_mg_probe.py --sizes 64 128
    ./setup.sh -- mpirun -n 2 python comparisons/pc/meshless_mg_probe.py --sizes 64 128
"""

from __future__ import annotations

import argparse
import time

from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin.pc import set_appctx
from meshless_plugin.problems.benchmarks import (
    create_islands_problem,
    direct_solution,
    solve_judged,
)

comm = MPI.COMM_WORLD
MMG = {"pc_type": "python", "pc_python_type": "meshless_plugin.pc.MeshlessMGPC",
       "mmg_mg_levels_ksp_type": "chebyshev", "mmg_mg_levels_pc_type": "jacobi"}
SOLVERS = {"hypre": {"pc_type": "hypre"}, "meshless-mg": MMG,
           "meshless-mg-unsmoothed": {**MMG, "mmg_smooth_basis": 0}}


def load() -> str:
    with open("/proc/loadavg") as fh:
        return " ".join(fh.read().split()[:3])


def make_ksp(pr, opts, prefix):
    o = PETSc.Options()
    for k, v in opts.items():
        o[prefix + k] = v
    ksp = PETSc.KSP().create(comm=comm)
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(pr.A)
    ksp.setType("cg")
    ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
    ksp.setTolerances(rtol=1e-8, max_it=500)
    set_appctx(ksp.getPC(), coordinates=pr.coordinates)
    ksp.setFromOptions()
    return ksp


def timed(pr, name, rep):
    ksp = make_ksp(pr, SOLVERS[name], f"p{rep}_{name.replace('-', '_')}_")
    x = pr.b.duplicate()
    comm.Barrier()
    t0 = time.perf_counter()
    ksp.setUp()
    t1 = time.perf_counter()
    ksp.solve(pr.b, x)
    t2 = time.perf_counter()
    out = dict(its=ksp.getIterationNumber(), reason=ksp.getConvergedReason(),
               setup=comm.allreduce(t1 - t0, op=MPI.MAX), solve=comm.allreduce(t2 - t1, op=MPI.MAX))
    ksp.destroy()
    x.destroy()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[64, 128])
    ap.add_argument("--contrast", type=float, default=1e6)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    PETSc.Sys.Print(f"ranks {comm.size}, contrast {args.contrast:g}, load average {load()}")
    PETSc.Sys.Print(f"{'n':>5s} {'solver':24s} {'its':>4s} {'its(e)':>6s} {'setup':>7s} {'solve':>7s} "
                    f"{'total':>7s} {'its/hy':>6s} {'time/hy':>7s}")
    for n in args.sizes:
        pr = create_islands_problem(n, args.contrast, comm)
        best = {}
        for rep in range(args.repeat):
            for name in SOLVERS:
                r = timed(pr, name, rep)
                if name not in best or r["setup"] + r["solve"] < best[name]["setup"] + best[name]["solve"]:
                    best[name] = r
        x_ref = direct_solution(pr.A, pr.b)
        for name in SOLVERS:
            ksp = make_ksp(pr, SOLVERS[name], f"pj_{name.replace('-', '_')}_")
            best[name]["its_err"] = solve_judged(ksp, pr.b, x_ref, rtol=1e-8, max_it=500).its_err
            ksp.destroy()
        x_ref.destroy()
        hy = best["hypre"]
        for name, r in best.items():
            tot = r["setup"] + r["solve"]
            PETSc.Sys.Print(f"{n:5d} {name:24s} {r['its']:4d} {r['its_err']:6d} {r['setup']:7.3f} {r['solve']:7.3f} "
                            f"{tot:7.3f} {r['its'] / hy['its']:6.2f} {tot / (hy['setup'] + hy['solve']):7.1f}")
        pr.destroy()
    PETSc.Sys.Print(f"load average {load()}")


if __name__ == "__main__":
    main()
