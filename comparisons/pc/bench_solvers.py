"""Solver benchmark: our meshless PCs against hypre BoomerAMG, GAMG, ILU(0) and PCDEFLATION.

One run per problem (islands, fractures at ``--n`` x ``--n`` with contrast ``--contrast``, SPE10
layer 85, optionally the full SPE10 field): TPFA matrix, CG with the unpreconditioned residual norm
to ``rtol`` 1e-8 (same stopping test for every PC), set-up, solve and total seconds, and the same
over a 20-solve IMPES-like sequence (mobility changes between solves, pattern fixed). Ratios are
against hypre measured in the same run. Writes CSV/JSON to ``comparisons/out/pc/``.

    ./setup.sh -- python comparisons/pc/bench_solvers.py --problems islands fractures spe10
    ./setup.sh -- mpirun -n 2 python comparisons/pc/bench_solvers.py --problems spe10
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin.pc import set_appctx
from meshless_plugin.pc.testproblems import (
    create_fractured_problem,
    create_islands_problem,
    create_spe10_problem,
    impes_mobility_sequence,
    load_spe10_permeability,
)

comm = MPI.COMM_WORLD
OUT = os.path.join(os.path.dirname(__file__), "..", "out", "pc")

PY = {"pc_type": "python"}
SOLVERS = {
    "hypre": {"pc_type": "hypre"},
    "gamg": {"pc_type": "gamg"},
    "ilu0": {"pc_type": "bjacobi"} if comm.size > 1 else {"pc_type": "ilu"},
    "pcdeflation": {"pc_type": "deflation"},
    # ours
    "defl-physics+hypre": {**PY, "pc_python_type": "meshless_plugin.pc.DeflationPC",
                           "deflation_space": "physics", "deflation_pc_type": "hypre",
                           "deflation_variant": "bnn"},
    "defl-physics+hypre-lagged": {**PY, "pc_python_type": "meshless_plugin.pc.DeflationPC",
                                  "deflation_space": "physics", "deflation_pc_type": "hypre",
                                  "deflation_variant": "bnn", "deflation_reuse_inner": 1},
    "defl-physics+gamg": {**PY, "pc_python_type": "meshless_plugin.pc.DeflationPC",
                          "deflation_space": "physics", "deflation_pc_type": "gamg",
                          "deflation_variant": "bnn"},
    "msmbm-ilu": {**PY, "pc_python_type": "meshless_plugin.pc.MultiscalePC", "ms_pc_type": "bjacobi"},
    # compact variant for 3D: zeroth order, support 1.2 coarse spacings (first order fills P badly in 3D)
    "msmbm-ilu-compact": {**PY, "pc_python_type": "meshless_plugin.pc.MultiscalePC", "ms_pc_type": "bjacobi",
                          "ms_order": 0, "ms_h_factor": 0.6, "ms_coarse_ratio": 128},
    "admms-mixed": {**PY, "pc_python_type": "meshless_plugin.pc.ADMMSPC", "admms_variant": "mixed",
                    "admms_pc_type": "bjacobi"},
}
REFERENCE_LAGGED = {"hypre-lagged": {"pc_type": "hypre"}}


def make(problem: str, n: int, contrast: float, mobility=None):
    if problem == "islands":
        return create_islands_problem(n, contrast, comm, mobility=mobility)
    if problem == "fractures":
        return create_fractured_problem(n, contrast, comm, mobility=mobility)
    if problem == "spe10":
        return create_spe10_problem(85, comm, mobility=mobility)
    if problem == "spe10full":
        return create_spe10_problem(list(range(1, 86)), comm, mobility=mobility, kx=_KX_FULL())
    raise ValueError(problem)


_cache: dict = {}


def _KX_FULL():
    if "kx" not in _cache:
        _cache["kx"] = load_spe10_permeability(list(range(1, 86)))
    return _cache["kx"]


def make_ksp(pr, opts: dict, prefix: str, rtol: float, max_it: int, lag: bool = False) -> PETSc.KSP:
    o = PETSc.Options()
    for k, v in opts.items():
        o[prefix + k] = v
    ksp = PETSc.KSP().create(comm=pr.A.getComm())
    ksp.setOptionsPrefix(prefix)
    ksp.setType("cg")
    ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
    ksp.setTolerances(rtol=rtol, max_it=max_it)
    pc = ksp.getPC()
    set_appctx(pc, coordinates=pr.coordinates, labels=pr.labels, coefficient=pr.K)
    ksp.setFromOptions()
    # the Python PCs read their options at set-up, so the (uniquely prefixed) options stay in the database
    return ksp


def run_one(pr, name, opts, rtol, max_it, repeat=3):
    """Best of ``repeat`` fresh set-ups and solves (the machine is shared; timings are noisy)."""
    best = None
    for _ in range(repeat):
        r = _run_once(pr, name, opts, rtol, max_it)
        if best is None or r["total"] < best["total"]:
            best = r
    return best


def _run_once(pr, name, opts, rtol, max_it):
    ksp = make_ksp(pr, opts, f"b_{name.replace('-', '_').replace('+', '_')}_", rtol, max_it)
    ksp.setOperators(pr.A)
    x = pr.b.duplicate()
    comm.Barrier()
    t0 = time.perf_counter()
    ksp.setUp()
    t1 = time.perf_counter()
    ksp.solve(pr.b, x)
    t2 = time.perf_counter()
    res = dict(its=ksp.getIterationNumber(), reason=int(ksp.getConvergedReason()),
               setup=comm.allreduce(t1 - t0, op=MPI.MAX), solve=comm.allreduce(t2 - t1, op=MPI.MAX))
    res["total"] = res["setup"] + res["solve"]
    ksp.destroy()
    x.destroy()
    return res


def run_sequence(problem, n, contrast, base, mats, name, opts, rtol, max_it, lag=False):
    ksp = make_ksp(base, opts, f"s_{name.replace('-', '_').replace('+', '_')}_", rtol, max_it, lag=lag)
    x = base.b.duplicate()
    its, total, fails = [], 0.0, 0
    for k, (A, b) in enumerate(mats):
        comm.Barrier()
        t0 = time.perf_counter()
        ksp.setOperators(A)
        ksp.getPC().setReusePreconditioner(lag and k > 0)  # hypre-lagged: set up on the first matrix only
        ksp.solve(b, x)
        total += comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
        its.append(ksp.getIterationNumber())
        fails += ksp.getConvergedReason() <= 0
    ksp.destroy()
    x.destroy()
    return dict(its_mean=float(np.mean(its)), its_max=int(np.max(its)), total=total, fails=int(fails))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--problems", nargs="+", default=["islands", "fractures", "spe10"])
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--contrast", type=float, default=1e6)
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--max-it", type=int, default=500)
    ap.add_argument("--solvers", nargs="+", default=list(SOLVERS))
    ap.add_argument("--skip", nargs="*", default=[], help="solvers to leave out")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--no-sequence", action="store_true")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seq-solvers", nargs="+",
                    default=["hypre", "hypre-lagged", "defl-physics+hypre", "defl-physics+hypre-lagged",
                             "msmbm-ilu"])
    args, _ = ap.parse_known_args()
    args.solvers = [s for s in args.solvers if s in SOLVERS]
    os.makedirs(OUT, exist_ok=True)
    results = []
    for problem in args.problems:
        pr = make(problem, args.n, args.contrast)
        N = pr.A.getSize()[0]
        PETSc.Sys.Print(f"\n== {problem}: N = {N}, ranks = {comm.size}, rtol = {args.rtol} (CG, true residual)")
        PETSc.Sys.Print(f"{'solver':28s} {'its':>5s} {'reason':>6s} {'setup':>8s} {'solve':>8s} {'total':>8s} {'ratio':>6s}")
        _run_once(pr, "hypre", SOLVERS["hypre"], args.rtol, args.max_it)  # warm-up (library loading)
        ref = None
        for name in [s for s in args.solvers if s not in args.skip]:
            try:
                r = run_one(pr, name, SOLVERS[name], args.rtol, args.max_it, args.repeat)
            except PETSc.Error as e:  # report and continue
                r = dict(its=-1, reason=-99, setup=np.nan, solve=np.nan, total=np.nan, error=str(e).split("\n")[0])
            if name == "hypre":
                ref = r["total"]
            ratio = r["total"] / ref if ref else np.nan
            PETSc.Sys.Print(f"{name:28s} {r['its']:5d} {r['reason']:6d} {r['setup']:8.3f} {r['solve']:8.3f} "
                            f"{r['total']:8.3f} {ratio:6.2f}")
            results.append(dict(problem=problem, N=N, ranks=comm.size, solver=name, mode="single", ratio=ratio, **r))
        if not args.no_sequence:
            x = pr.coordinates
            L = comm.allreduce(float(x[:, 0].max()) if x.size else 0.0, op=MPI.MAX)
            # mobility per owned row; generators take a global array: gather
            allx = np.concatenate(comm.allgather(x[:, 0]))
            mobs = impes_mobility_sequence(allx[:, None], args.steps, length=L)
            mats = []
            for m in mobs:
                q = make(problem, args.n, args.contrast, mobility=m if problem != "fractures" else m)
                mats.append((q.A, q.b))
            PETSc.Sys.Print(f"-- sequence of {args.steps} solves (mobility ratio 5, moving front)")
            PETSc.Sys.Print(f"{'solver':28s} {'its(mean)':>9s} {'its(max)':>8s} {'fails':>5s} {'total':>8s} {'ratio':>6s}")
            ref = None
            for name in args.seq_solvers:
                lag = name == "hypre-lagged"
                opts = REFERENCE_LAGGED[name] if lag else SOLVERS[name]
                r = run_sequence(problem, args.n, args.contrast, pr, mats, name, opts, args.rtol, args.max_it, lag=lag)
                if name == "hypre":
                    ref = r["total"]
                ratio = r["total"] / ref if ref else np.nan
                PETSc.Sys.Print(f"{name:28s} {r['its_mean']:9.1f} {r['its_max']:8d} {r['fails']:5d} "
                                f"{r['total']:8.3f} {ratio:6.2f}")
                results.append(dict(problem=problem, N=N, ranks=comm.size, solver=name, mode="sequence",
                                    ratio=ratio, **r))
            for A, b in mats:
                A.destroy()
                b.destroy()
        pr.destroy()
    if comm.rank == 0:
        tag = "_".join(args.problems) + f"_np{comm.size}"
        with open(os.path.join(OUT, f"bench_{tag}.json"), "w") as fh:
            json.dump(results, fh, indent=1, default=float)


if __name__ == "__main__":
    main()
