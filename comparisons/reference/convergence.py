"""Convergence orders of the reference discretizations (TPFA, MPFA-O, FEM P1/P2/Q1, RT0).

Problems
--------
* 2D: ``u = sin(pi x) cos(pi y) + x`` on the unit square, constant full tensor ``K = [[3, 1], [1, 2]]``,
  Dirichlet on xmin/xmax/ymin, Neumann ``n.K grad u`` on ymax.
* 3D: ``u = exp(x) sin(y) + z^2`` on the unit cube with the variable full tensor (4.87) of [Thesis]_,
  Dirichlet everywhere (TPFA and MPFA-O on Cartesian grids).
* SPE10 layer 85 (60 x 220, diagonal K in mD): TPFA and MPFA-O pressure drop x = 0 -> x = L, CG/GMRES
  iteration counts with BoomerAMG.

Errors: finite volumes, the volume-weighted discrete L2 norm at cell centres; FEM, the L2 norm.
Rates: least-squares slope of log(error) against log(h) over the levels.

Run::

    ./setup.sh -- python comparisons/reference/convergence.py [--levels 8 16 32] [--out comparisons/out/reference]
    ./setup.sh -- mpirun -n 2 python comparisons/reference/convergence.py

.. [Thesis] A. Lukyanov, Meshless numerical methods applied to multiphysics and multiscale
   problems, PhD thesis, TU Delft, 2019.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import sympy as sy
from mpi4py import MPI

from meshless_plugin.cloud import ownership_range
from meshless_plugin.io.spe10 import SPE10_CELL_SIZE_M, load_spe10_layer
from meshless_plugin.problems.errors import continuous_l2_error, weighted_norm
from meshless_plugin.reference import (
    SIDE_NAMES,
    assemble_mpfa,
    assemble_tpfa,
    create_cartesian_grid,
    create_distorted_grid,
    grid_to_dolfinx,
    solve_fem,
    solve_mixed_rt,
    solve_system,
)

comm = MPI.COMM_WORLD
LU = {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"}
K2 = np.array([[3.0, 1.0], [1.0, 2.0]])


def manufactured(dim: int):
    """Exact solution, source and Neumann flux (NumPy callables of (m, dim) points) via sympy."""
    X = sy.symbols("x0:%d" % dim)
    if dim == 2:
        u = sy.sin(sy.pi * X[0]) * sy.cos(sy.pi * X[1]) + X[0]
        K = sy.Matrix(K2.tolist())
    else:
        x, y, z = X
        u = sy.exp(x) * sy.sin(y) + z**2
        K = sy.Matrix(  # Eq. (4.87)
            [
                [10 + (x + 2) ** 2 + y**2, 2 + 2 * sy.sin(x * y), 1 + sy.cos(x * z)],
                [2 + 2 * sy.sin(x * y), 2, 1 + sy.sin(y * z)],
                [1 + sy.cos(x * z), 1 + sy.sin(y * z), 20 + (z + 2) ** 2 + y**2],
            ]
        )
    grad = sy.Matrix([sy.diff(u, xi) for xi in X])
    flux = K * grad
    f = -sum(sy.diff(flux[i], X[i]) for i in range(dim))
    N = sy.symbols("n0:%d" % dim)
    q = sum(N[i] * flux[i] for i in range(dim))
    lu, lf, lq = (sy.lambdify(X, e, "numpy") for e in (u, f, q))
    lqn = sy.lambdify(X + N, q, "numpy")
    lK = [[sy.lambdify(X, K[i, j], "numpy") for j in range(dim)] for i in range(dim)]

    def bc(fun):
        return lambda x: np.broadcast_to(fun(*x.T), (x.shape[0],)).astype(float)

    def Kfun(x):
        out = np.empty((x.shape[0], dim, dim))
        for i in range(dim):
            for j in range(dim):
                out[:, i, j] = np.broadcast_to(np.asarray(lK[i][j](*x.T), dtype=float), (x.shape[0],))
        return out

    del lq
    return bc(lu), bc(lf), (lambda x, n: lqn(*x.T, *n.T)), (K2 if dim == 2 else Kfun)


def fv_error(grid, x_owned, u):
    """``[sum_K |K| (u_K - u(x_K))^2]^(1/2)`` over the cells (:func:`meshless_plugin.problems.errors.weighted_norm`)."""
    r0, r1 = ownership_range(grid.num_cells, comm)
    return weighted_norm(comm, x_owned - u(grid.cell_centres[r0:r1]), grid.volumes[r0:r1])


def rate(h, e):
    return float(np.polyfit(np.log(h), np.log(e), 1)[0])


def run_fv(name, make_grid, assemble, levels, u, f, q, K, dim):
    hs, errs = [], []
    for n in levels:
        g = make_grid(n)
        sides = SIDE_NAMES[: 2 * dim]
        if dim == 2:
            A, b = assemble(g, K, {s: u for s in sides[:3]}, {"ymax": q}, f, comm)
        else:
            A, b = assemble(g, K, {s: u for s in sides}, None, f, comm)
        x, _ = solve_system(A, b, LU, f"conv_{name.replace(' ', '_')}_")
        A.destroy()
        b.destroy()
        hs.append(1.0 / n)
        errs.append(fv_error(g, x, u))
    return hs, errs


def run_fem(name, make_mesh, solver, levels, u, f, q, degree):
    hs, errs = [], []
    for n in levels:
        mesh = make_mesh(n)
        r = solver(mesh, K2, {s: u for s in SIDE_NAMES[:3]}, {"ymax": q}, f, degree=degree,
                   petsc_options_prefix=f"conv_{name.replace(' ', '_')}_")
        hs.append(1.0 / n)
        errs.append(continuous_l2_error(r.u, u))
    return hs, errs


def spe10_layer85(out):
    k = load_spe10_layer(85)  # (60, 220, 3) mD
    hx, hy, _ = SPE10_CELL_SIZE_M
    box = [[0.0, 60 * hx], [0.0, 220 * hy]]
    g = create_cartesian_grid(box, (60, 220))
    K = k[:, :, :2].reshape(-1, 2)  # x-slowest: c = i*220 + j
    rows = []
    for name, assemble, opts in (
        ("tpfa", assemble_tpfa, {"ksp_type": "cg", "pc_type": "hypre", "ksp_rtol": 1e-10}),
        ("mpfa", assemble_mpfa, {"ksp_type": "gmres", "pc_type": "hypre", "ksp_rtol": 1e-10}),
    ):
        t0 = time.perf_counter()
        A, b = assemble(g, K, {"xmin": 1.0, "xmax": 0.0}, None, None, comm)
        t1 = time.perf_counter()
        x, info = solve_system(A, b, opts, f"conv_spe10_{name}_")
        A.destroy()
        b.destroy()
        rows.append({"method": f"layer 85 {name}", "cells": g.num_cells, "assemble_s": t1 - t0, **info,
                     "min": comm.allreduce(float(x.min()), op=MPI.MIN),
                     "max": comm.allreduce(float(x.max()), op=MPI.MAX)})
    return rows


def spe10_box(n):
    """TPFA on the SPE10 box I, J, K = 1..n (section 4.5; n = 60 is the thesis' 3D case)."""
    from meshless_plugin.io.spe10 import load_spe10_box

    k = load_spe10_box(1, n, 1, n, 1, n)
    h = SPE10_CELL_SIZE_M
    g = create_cartesian_grid([[0.0, n * h[0]], [0.0, n * h[1]], [0.0, n * h[2]]], (n, n, n))
    t0 = time.perf_counter()
    A, b = assemble_tpfa(g, k.reshape(-1, 3), {"xmin": 1.0, "xmax": 0.0}, None, None, comm)
    t1 = time.perf_counter()
    x, info = solve_system(A, b, {"ksp_type": "cg", "pc_type": "hypre", "ksp_rtol": 1e-10}, "conv_spe10_box_")
    A.destroy()
    b.destroy()
    return {"method": f"box 1..{n} tpfa", "cells": g.num_cells, "assemble_s": t1 - t0, **info,
            "min": comm.allreduce(float(x.min()), op=MPI.MIN), "max": comm.allreduce(float(x.max()), op=MPI.MAX)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--levels", type=int, nargs="+", default=[8, 16, 32])
    ap.add_argument("--levels3d", type=int, nargs="+", default=[4, 8, 16])
    ap.add_argument("--out", default="comparisons/out/reference")
    ap.add_argument("--spe10-box", type=int, default=0, metavar="N",
                    help="also solve TPFA on the SPE10 box 1..N in I, J, K (N <= 60 with the shipped data)")
    args = ap.parse_args()
    import dolfinx.mesh as dm

    u2, f2, q2, _ = manufactured(2)
    u3, f3, _, K3 = manufactured(3)
    box2 = [[0.0, 1.0], [0.0, 1.0]]
    tri = lambda n: dm.create_rectangle(comm, [[0.0, 0.0], [1.0, 1.0]], [n, n], dm.CellType.triangle)  # noqa: E731
    cart = lambda n: create_cartesian_grid(box2, (n, n))  # noqa: E731
    smooth = lambda n: create_distorted_grid(box2, (n, n), 0.08, kind="smooth")  # noqa: E731
    rnd = lambda n: create_distorted_grid(box2, (n, n), 0.2, seed=n)  # noqa: E731
    cases = [
        ("TPFA cartesian", "fv", lambda L: run_fv("tpfa c", cart, assemble_tpfa, L, u2, f2, q2, K2, 2)),
        ("TPFA smooth-distorted", "fv", lambda L: run_fv("tpfa s", smooth, assemble_tpfa, L, u2, f2, q2, K2, 2)),
        ("MPFA-O cartesian", "fv", lambda L: run_fv("mpfa c", cart, assemble_mpfa, L, u2, f2, q2, K2, 2)),
        ("MPFA-O smooth-distorted", "fv", lambda L: run_fv("mpfa s", smooth, assemble_mpfa, L, u2, f2, q2, K2, 2)),
        ("MPFA-O random-distorted 0.2", "fv", lambda L: run_fv("mpfa r", rnd, assemble_mpfa, L, u2, f2, q2, K2, 2)),
        ("FEM P1 triangles", "fem", lambda L: run_fem("p1", tri, solve_fem, L, u2, f2, q2, 1)),
        ("FEM P2 triangles", "fem", lambda L: run_fem("p2", tri, solve_fem, L, u2, f2, q2, 2)),
        ("FEM Q1 smooth-distorted", "fem",
         lambda L: run_fem("q1", lambda n: grid_to_dolfinx(smooth(n), comm), solve_fem, L, u2, f2, q2, 1)),
        ("RT0/DG0 triangles (pressure)", "fem", lambda L: run_fem("rt", tri, solve_mixed_rt, L, u2, f2, q2, 1)),
    ]
    results = []
    for name, _, fun in cases:
        h, e = fun(args.levels)
        results.append({"case": name, "h": h, "errors": e, "rate": rate(h, e)})
    cube = [[0.0, 1.0]] * 3
    for name, assemble in (("TPFA 3D cartesian, K (4.87)", assemble_tpfa),
                           ("MPFA-O 3D cartesian, K (4.87)", assemble_mpfa)):
        h, e = run_fv(name, lambda n: create_cartesian_grid(cube, (n, n, n)), assemble, args.levels3d,
                      u3, f3, None, K3, 3)
        results.append({"case": name, "h": h, "errors": e, "rate": rate(h, e)})
    spe = spe10_layer85(args.out)
    if args.spe10_box:
        spe.append(spe10_box(args.spe10_box))
    if comm.rank == 0:
        heads = " ".join(f"{'err h=1/' + str(round(1 / x)):>14s}" for x in results[0]["h"])
        print(f"{'case':34s} " + heads + "   rate")
        for r in results:
            print(f"{r['case']:34s} " + " ".join(f"{v:14.4e}" for v in r["errors"]) + f"   {r['rate']:5.2f}")
        for r in spe:
            print(f"SPE10 {r['method']}: {r['cells']} cells, {r['iterations']} iterations, "
                  f"assemble {r['assemble_s']:.2f} s, solve {r['solve_time']:.2f} s, "
                  f"u in [{r['min']:.3f}, {r['max']:.3f}]")
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        record = {"ranks": comm.size, "cases": results, "spe10": spe}
        (out / "convergence.json").write_text(json.dumps(record, indent=1))
        print(f"wrote {out / 'convergence.json'}")


if __name__ == "__main__":
    main()
