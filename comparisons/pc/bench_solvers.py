"""Solver benchmark: our meshless PCs against hypre BoomerAMG, GAMG, ILU(0) and PCDEFLATION.

One run per problem (islands, fractures at ``--n`` x ``--n`` with contrast ``--contrast``, SPE10
layer 85, optionally the full SPE10 field): TPFA matrix (``--discretisation fem``: dolfinx Q1;
``sph``: meshless M-SPH, solved with right-preconditioned GMRES(200)), CG with the unpreconditioned
residual norm to ``rtol`` 1e-8 (same KSP and stopping test for every PC), set-up, solve and total seconds, and the
same over a 20-solve IMPES-like sequence (mobility changes between solves, pattern fixed, one
matrix refilled in place per solver). All solvers run in the same process, their repeats
interleaved, and ratios are against hypre (default options) of the same run, in wall seconds and
in process CPU seconds (max over ranks; less sensitive to other jobs on a shared machine). Beside the
iterations to ``rtol`` each single solve reports, from a second untimed run judged against a direct
(MUMPS) solve, the iterations to a relative error of 1e-6 (``its(e)``, -1: not within ``--max-it``)
and the error when the residual test stopped (``err@rtol``). Writes JSON to ``comparisons/out/pc/``.

    ./setup.sh -- python comparisons/pc/bench_solvers.py --problems islands fractures spe10
    ./setup.sh -- mpirun -n 2 python comparisons/pc/bench_solvers.py --problems spe10

See docs/reports/preconditioners.md for the solver names and the measured tables.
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
from meshless_plugin.problems.benchmarks import (
    create_fractured_problem,
    create_islands_problem,
    create_spe10_problem,
    direct_solution,
    impes_mobility_sequence,
    solve_judged,
    spe10_kx,
)

comm = MPI.COMM_WORLD
OUT = os.path.join(os.path.dirname(__file__), "..", "out", "pc")

PY = {"pc_type": "python"}
# smoothed aggregation tuned for high contrast: drop couplings below 5 % (keeps islands and fractures
# out of the background aggregates), Chebyshev(1)/Jacobi smoothing, and over a sequence keep the
# prolongators of the first set-up (only the Galerkin products are redone: the a-priori coarse space
# of the thesis, reused); -pc_gamg_recompute_esteig 0 keeps the Chebyshev bounds too
GAMG_SA = {"pc_type": "gamg", "pc_gamg_agg_nsmooths": 1, "pc_gamg_threshold": 0.05,
           "mg_levels_ksp_max_it": 1, "pc_gamg_reuse_interpolation": 1, "pc_gamg_recompute_esteig": 0}
# the same aggregation with a 1 % threshold and one incomplete-Cholesky (block Jacobi in parallel)
# sweep as smoother, prolongators reused over a sequence (threshold chosen from 0.01-0.05 and the
# smoother from SOR/Chebyshev/ICC on these problems; SOR is unusable over a refilled matrix in
# PETSc 3.22 without the re-assembly below)
GAMG_ICC = {"pc_type": "gamg", "pc_gamg_agg_nsmooths": 1, "pc_gamg_threshold": 0.01,
            "mg_levels_ksp_type": "richardson", "mg_levels_pc_type": "bjacobi", "mg_levels_sub_pc_type": "icc",
            "mg_levels_ksp_max_it": 1, "pc_gamg_reuse_interpolation": 1}
HYPRE_HMIS = {"pc_type": "hypre", "pc_hypre_boomeramg_coarsen_type": "HMIS",
              "pc_hypre_boomeramg_interp_type": "ext+i", "pc_hypre_boomeramg_P_max": 4}
DEFL = {**PY, "pc_python_type": "meshless_plugin.pc.DeflationPC", "deflation_space": "physics",
        "deflation_variant": "bnn"}


def _inner(opts: dict) -> dict:
    return {"deflation_" + k: v for k, v in opts.items()}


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
    "gamg-sa-reuse": GAMG_SA,
    "hypre-hmis": HYPRE_HMIS,
    "defl-physics+gamg-sa-reuse": {**DEFL, **_inner(GAMG_SA)},
    "defl-physics+hypre-hmis": {**DEFL, **_inner(HYPRE_HMIS)},
    "gamg-icc-reuse": GAMG_ICC,
    "defl-physics+gamg-icc-reuse": {**DEFL, **_inner(GAMG_ICC)},
    "msmbm-ilu": {**PY, "pc_python_type": "meshless_plugin.pc.MultiscalePC", "ms_pc_type": "bjacobi"},
    # compact variant for 3D: zeroth order, support 1.2 coarse spacings (first order fills P badly in 3D)
    "msmbm-ilu-compact": {**PY, "pc_python_type": "meshless_plugin.pc.MultiscalePC", "ms_pc_type": "bjacobi",
                          "ms_order": 0, "ms_h_factor": 0.6, "ms_coarse_ratio": 128},
    "admms-mixed": {**PY, "pc_python_type": "meshless_plugin.pc.ADMMSPC", "admms_variant": "mixed",
                    "admms_pc_type": "bjacobi"},
}
# hypre with its set-up reused by the benchmark loop: "hypre-lagged" on the first matrix only,
# "hypre-relag" set up again when a solve needed more than RELAG times the iterations of the
# first solve after the last set-up (the rule of DeflationPC's -deflation_inner_rebuild_ratio,
# applied to hypre alone, to show what the deflation adds to it)
RELAG = 1.5
REFERENCE_LAGGED = {"hypre-lagged": {"pc_type": "hypre"}, "hypre-relag": {"pc_type": "hypre"}}
SOLVERS["defl-physics+hypre-relag"] = {**DEFL, "deflation_pc_type": "hypre", "deflation_inner_rebuild_ratio": RELAG}


def make(problem: str, n: int, contrast: float, mobility=None, discretisation: str = "tpfa"):
    """The test problem; ``discretisation`` tpfa, fem or sph (meshless_plugin.problems.benchmarks.discretisations)."""
    if problem == "islands":
        return create_islands_problem(n, contrast, comm, mobility=mobility, discretisation=discretisation)
    if problem == "fractures":
        if discretisation != "tpfa":
            raise ValueError(f"problem 'fractures' is TPFA only, not discretisation {discretisation!r}")
        return create_fractured_problem(n, contrast, comm, mobility=mobility)
    if problem == "spe10":
        return create_spe10_problem(85, comm, mobility=mobility, discretisation=discretisation)
    if problem == "spe10full":
        return create_spe10_problem(list(range(1, 86)), comm, mobility=mobility, kx=_KX_FULL(),
                                    discretisation=discretisation)
    raise ValueError(problem)


_cache: dict = {}


def _KX_FULL():
    if "kx" not in _cache:
        _cache["kx"] = spe10_kx(list(range(1, 86)))  # needs MESHLESS_SPE10_PATH
    return _cache["kx"]


def _load() -> str:
    try:
        with open("/proc/loadavg") as fh:
            return " ".join(fh.read().split()[:3])
    except OSError:
        return "?"


def make_ksp(pr, opts: dict, prefix: str, rtol: float, max_it: int, lag: bool = False) -> PETSc.KSP:
    o = PETSc.Options()
    for k, v in opts.items():
        o[prefix + k] = v
    ksp = PETSc.KSP().create(comm=pr.A.getComm())
    ksp.setOptionsPrefix(prefix)
    ksp.setType("cg")
    if not pr.extra.get("symmetric", True):  # meshless (SPH) operators: GMRES(200), right-preconditioned
        ksp.setType("gmres")
        ksp.setGMRESRestart(200)
        ksp.setPCSide(PETSc.PC.Side.RIGHT)
        o[prefix + "ksp_gmres_cgs_refinement_type"] = "refine_always"
    ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
    ksp.setTolerances(rtol=rtol, max_it=max_it)
    pc = ksp.getPC()
    set_appctx(pc, coordinates=pr.coordinates, labels=pr.labels, coefficient=pr.K)
    ksp.setFromOptions()
    # the Python PCs read their options at set-up, so the (uniquely prefixed) options stay in the database
    return ksp


def _run_judged(pr, name, opts, rtol, max_it, x_ref):
    """Untimed: iterations to ``rtol`` and to a relative error of 1e-6 against ``x_ref`` in one run."""
    ksp = make_ksp(pr, opts, f"j_{name.replace('-', '_').replace('+', '_')}_", rtol, max_it)
    ksp.setOperators(pr.A)
    try:
        j = solve_judged(ksp, pr.b, x_ref, rtol=rtol, max_it=max_it)
        out = dict(its_rtol=j.its_rtol, its_err=j.its_err, err_at_rtol=j.err_at_rtol)
    except PETSc.Error as e:
        out = dict(its_rtol=-1, its_err=-1, err_at_rtol=np.nan, error=str(e).split("\n")[0])
    ksp.destroy()
    return out


def _run_once(pr, name, opts, rtol, max_it):
    ksp = make_ksp(pr, opts, f"b_{name.replace('-', '_').replace('+', '_')}_", rtol, max_it)
    ksp.setOperators(pr.A)
    x = pr.b.duplicate()
    comm.Barrier()
    t0, c0 = time.perf_counter(), time.process_time()
    ksp.setUp()
    t1 = time.perf_counter()
    ksp.solve(pr.b, x)
    t2, c2 = time.perf_counter(), time.process_time()
    res = dict(its=ksp.getIterationNumber(), reason=int(ksp.getConvergedReason()),
               setup=comm.allreduce(t1 - t0, op=MPI.MAX), solve=comm.allreduce(t2 - t1, op=MPI.MAX),
               cpu=comm.allreduce(c2 - c0, op=MPI.MAX))
    res["total"] = res["setup"] + res["solve"]
    ksp.destroy()
    x.destroy()
    return res


def run_sequences(base, mats, names, rtol, max_it, repeat=2):
    """The sequence as a simulator runs it, for several solvers at once.

    Each solver has its KSP and one matrix, refilled with the values of each step (untimed, as
    assembly is); ``KSPSetOperators`` + ``KSPSolve`` are timed together (set-up included). The
    solvers take turns at every step, and the whole sequence is run ``repeat`` times; the time of a
    step is its minimum over the repeats, so that all solvers sample the same periods of the shared
    machine's load. Wall seconds and process CPU seconds (max over ranks) are both kept.
    """
    out = {n: dict(its=[], wall=np.full((repeat, len(mats)), np.inf), cpu=np.full((repeat, len(mats)), np.inf),
                   fails=0) for n in names}
    for rep in range(repeat):
        runs = {}
        fresh: dict = {}
        for n in names:
            lag = n if n in REFERENCE_LAGGED else None
            opts = REFERENCE_LAGGED[n] if lag else SOLVERS[n]
            ksp = make_ksp(base, opts, f"s{rep}_{n.replace('-', '_').replace('+', '_')}_", rtol, max_it)
            runs[n] = (ksp, mats[0][0].duplicate(copy=True), base.b.duplicate(), lag)
        for k, (Ak, b) in enumerate(mats):
            for n in names:
                ksp, A, x, lag = runs[n]
                Ak.copy(A, PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
                A.assemble()  # PETSc 3.22: without it SOR keeps the inverse diagonal of the old values
                reuse = False
                if lag == "hypre-lagged":  # set up on the first matrix only
                    reuse = k > 0
                elif lag == "hypre-relag" and k > 0:
                    last = ksp.getIterationNumber()
                    fresh.setdefault(n, last)
                    reuse = last <= RELAG * fresh[n]
                    if not reuse:
                        fresh.pop(n)
                comm.Barrier()
                t0, c0 = time.perf_counter(), time.process_time()
                ksp.setOperators(A)
                ksp.getPC().setReusePreconditioner(reuse)
                ksp.solve(b, x)
                wall, cpu = time.perf_counter() - t0, time.process_time() - c0
                out[n]["wall"][rep, k] = comm.allreduce(wall, op=MPI.MAX)
                out[n]["cpu"][rep, k] = comm.allreduce(cpu, op=MPI.MAX)
                if rep == 0:
                    out[n]["its"].append(ksp.getIterationNumber())
                    out[n]["fails"] += int(ksp.getConvergedReason() <= 0)
        for ksp, A, x, _ in runs.values():
            ksp.destroy()
            A.destroy()
            x.destroy()
    res = {}
    for n, r in out.items():
        res[n] = dict(its_mean=float(np.mean(r["its"])), its_max=int(np.max(r["its"])), fails=r["fails"],
                      total=float(r["wall"].min(axis=0).sum()), cpu=float(r["cpu"].min(axis=0).sum()),
                      total_first_repeat=float(r["wall"][0].sum()))
    return res


def run_sequence(problem, n, contrast, base, mats, name, opts, rtol, max_it, lag=False):
    """One solver over the sequence (kept for the smoke test): see :func:`run_sequences`."""
    SOLVERS.setdefault(name, opts)
    return run_sequences(base, mats, [name], rtol, max_it, repeat=1)[name]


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
    ap.add_argument("--seq-repeat", type=int, default=2, help="best of this many runs of each sequence")
    ap.add_argument("--seq-solvers", nargs="+",
                    default=["hypre", "hypre-lagged", "hypre-hmis", "gamg-sa-reuse", "defl-physics+hypre",
                             "defl-physics+hypre-hmis", "defl-physics+gamg-sa-reuse", "msmbm-ilu"])
    ap.add_argument("--discretisation", choices=["tpfa", "fem", "sph"], default="tpfa",
                    help="TPFA, dolfinx Q1 (nodes) or meshless M-SPH (cells, GMRES); fractures: TPFA only")
    args, _ = ap.parse_known_args()
    if args.discretisation == "fem" and not args.no_sequence:
        # the IMPES mobility is given per row of the base problem, FEM rows are nodes, not cells
        PETSc.Sys.Print("--discretisation fem: no sequence (the mobility sequence is cell-wise)")
        args.no_sequence = True
    args.solvers = [s for s in args.solvers if s in SOLVERS]
    os.makedirs(OUT, exist_ok=True)
    results = []
    for problem in args.problems:
        pr = make(problem, args.n, args.contrast, discretisation=args.discretisation)
        N = pr.A.getSize()[0]
        PETSc.Sys.Print(f"\n== {problem}: N = {N}, ranks = {comm.size}, rtol = {args.rtol} "
                        f"({'CG' if pr.extra.get('symmetric', True) else 'GMRES(200)'}, true residual, "
                        f"{args.discretisation}), "
                        f"load average {_load()}")
        PETSc.Sys.Print(f"{'solver':28s} {'its':>5s} {'reason':>6s} {'its(e)':>6s} {'err@rtol':>9s} "
                        f"{'setup':>8s} {'solve':>8s} {'total':>8s} {'ratio':>6s} {'cpu':>8s} {'ratio':>6s}")
        _run_once(pr, "hypre", SOLVERS["hypre"], args.rtol, args.max_it)  # warm-up (library loading)
        # repeats interleaved over the solvers (repeat-major), best total per solver: every solver
        # samples the same periods of the machine's (shared) load; a solver that did not converge
        # is not repeated
        names = [s for s in args.solvers if s not in args.skip]
        best: dict = {}
        for rep in range(args.repeat):
            for name in names:
                if rep and best[name].get("reason", 0) <= 0:
                    continue
                try:
                    r = _run_once(pr, name, SOLVERS[name], args.rtol, args.max_it)
                except PETSc.Error as e:  # report and continue
                    r = dict(its=-1, reason=-99, setup=np.nan, solve=np.nan, total=np.nan, cpu=np.nan,
                             error=str(e).split("\n")[0])
                if name not in best or r["total"] < best[name]["total"]:
                    best[name] = r
        x_ref = direct_solution(pr.A, pr.b)
        for name in names:  # judged by error, untimed
            best[name].update(_run_judged(pr, name, SOLVERS[name], args.rtol, args.max_it, x_ref))
        x_ref.destroy()
        ref = best["hypre"] if "hypre" in best else None
        for name in names:
            r = best[name]
            ratio = r["total"] / ref["total"] if ref else np.nan
            ratio_cpu = r.get("cpu", np.nan) / ref["cpu"] if ref else np.nan
            PETSc.Sys.Print(f"{name:28s} {r['its']:5d} {r['reason']:6d} {r['its_err']:6d} {r['err_at_rtol']:9.1e} "
                            f"{r['setup']:8.3f} {r['solve']:8.3f} "
                            f"{r['total']:8.3f} {ratio:6.2f} {r.get('cpu', np.nan):8.3f} {ratio_cpu:6.2f}")
            results.append(dict(problem=problem, N=N, ranks=comm.size, solver=name, mode="single", ratio=ratio, **r))
        if not args.no_sequence:
            x = pr.coordinates
            L = comm.allreduce(float(x[:, 0].max()) if x.size else 0.0, op=MPI.MAX)
            # mobility per owned row; generators take a global array: gather
            allx = np.concatenate(comm.allgather(x[:, 0]))
            mobs = impes_mobility_sequence(allx[:, None], args.steps, length=L)
            mats = []
            for m in mobs:
                q = make(problem, args.n, args.contrast, mobility=m if problem != "fractures" else m,
                         discretisation=args.discretisation)
                mats.append((q.A, q.b))
            PETSc.Sys.Print(f"-- sequence of {args.steps} solves (mobility ratio 5, moving front)")
            PETSc.Sys.Print(f"{'solver':28s} {'its(mean)':>9s} {'its(max)':>8s} {'fails':>5s} "
                            f"{'total':>8s} {'ratio':>6s} {'cpu':>8s} {'ratio':>6s}")
            best = run_sequences(pr, mats, args.seq_solvers, args.rtol, args.max_it, args.seq_repeat)
            ref = best["hypre"] if "hypre" in best else None
            for name in args.seq_solvers:
                r = best[name]
                ratio = r["total"] / ref["total"] if ref else np.nan
                ratio_cpu = r["cpu"] / ref["cpu"] if ref else np.nan
                PETSc.Sys.Print(f"{name:28s} {r['its_mean']:9.1f} {r['its_max']:8d} {r['fails']:5d} "
                                f"{r['total']:8.3f} {ratio:6.2f} {r['cpu']:8.3f} {ratio_cpu:6.2f}")
                results.append(dict(problem=problem, N=N, ranks=comm.size, solver=name, mode="sequence",
                                    ratio=ratio, ratio_cpu=ratio_cpu, **r))
            PETSc.Sys.Print(f"load average {_load()}")
            for A, b in mats:
                A.destroy()
                b.destroy()
        pr.destroy()
    if comm.rank == 0:
        tag = "_".join(args.problems) + ("" if args.discretisation == "tpfa" else f"_{args.discretisation}") \
            + f"_np{comm.size}"
        with open(os.path.join(OUT, f"bench_{tag}.json"), "w") as fh:
            json.dump(results, fh, indent=1, default=float)


if __name__ == "__main__":
    main()
