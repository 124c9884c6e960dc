r"""Tables 4.1-4.8 and the patch tests of section 4.4.2 of [Thesis]_, rerun with our operators.

Two studies, selected with ``--part``:

``tables``
    Dirichlet problem (4.82) and mixed problem (4.83) on the unit square, solved with the corrected
    Brookshaw scheme (4.28), Schwaiger's scheme (4.29)-(4.32) and M-SPH (4.44)-(4.46), cubic
    spline, standard kernel gradient (2.31). Error: relative L2 norm of Eq. (4.81),

    .. math:: \|E_R\| = \Big[\sum_K V_K \big((u_K - \langle u_K\rangle)/u_K\big)^2 / \sum_K V_K\Big]^{1/2},

    over all particles (boundary ones included). Uniform lattices and, for Tables 4.3/4.4/4.7/4.8,
    ``--realisations`` random layouts (+-10 % of the spacing, mean +- std).
    DoF = particles including the boundary (``n x n``, ``n = 5, 10, 20, ...``).

``patch``
    Unit square centred at 2.5, 21 x 21 particles, h_p = 0.05, f = 1.2: the SPH Laplacian of
    ``x^s + y^s`` (s = 2..5), ``(xy)^m`` (m = 1..3) on the aligned and the 45-degree rotated lattice,
    for the four kernel gradients (2.31)-(2.34); error (4.77) and the cross-section y = 2.5 (PNG).

Writes CSV, JSON and markdown under ``--out`` (default ``comparisons/out/isotropic``)::

    python comparisons/isotropic/tables.py               # full (DoF up to 6400, 30 realisations)
    python comparisons/isotropic/tables.py --max-dof 25600
    python comparisons/isotropic/tables.py --quick       # seconds: DoF <= 100, 2 realisations
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin.cloud import create_box_cloud
from meshless_plugin.io import write_csv
from meshless_plugin.operators import assemble_isotropic
from meshless_plugin.problems.errors import l2_error, pointwise_relative_l2
from meshless_plugin.problems.exact import dirichlet_series, expression_solution, mixed_series

SCHEMES = {"brookshaw-corrected": "Brookshaw (4.28)", "schwaiger": "Schwaiger (4.29)-(4.32)",
           "m-sph": "M-SPH (4.44)-(4.46)"}
LABELS = dict(SCHEMES, tpfa="TPFA (thesis: MPFA)")
GRADIENTS = ["standard", "normalized-full", "normalized", "normalized-pair"]
DOFS = [25, 100, 400, 1600, 6400, 25600]

#: psi of the Dirichlet problem (4.82): not given in the thesis; our reading (see the report)
PSI_DIRICHLET = (150.0, 90.0, 150.0, 200.0)
#: psi of the mixed problem (4.83), section 4.4.4
PSI_MIXED = (150.0, 90.0, 150.0, 200.0)
_PSI = {"dirichlet": PSI_DIRICHLET}

# ---------------------------------------------------------------------------- thesis' figures
# {table: (problem, layout, f, {scheme: [(mean, std) per DoF 25..25600]})}; MPFA where printed.
_B, _S, _M = "brookshaw-corrected", "schwaiger", "m-sph"
THESIS = {
    "4.1": ("dirichlet", "uniform", 0.5005, {
        "mpfa": [1.318e-1, 3.296e-2, 8.233e-3, 2.058e-3, 5.318e-4, 3.007e-4],
        _B: [1.314e0, 3.925e-1, 1.105e-1, 3.025e-2, 8.152e-3, 2.193e-3],
        _S: [6.608e-2, 1.865e-2, 4.714e-3, 1.179e-3, 3.213e-4, 2.807e-4],
        _M: [6.608e-2, 1.865e-2, 4.714e-3, 1.179e-3, 3.213e-4, 2.807e-4]}),
    "4.2": ("dirichlet", "uniform", 1.001, {
        _B: [2.312e-1, 1.120e-1, 3.998e-2, 1.262e-2, 3.737e-3, 1.097e-3],
        _S: [1.091e-1, 2.698e-2, 6.737e-3, 1.684e-3, 4.418e-4, 2.919e-4],
        _M: [1.091e-1, 2.698e-2, 6.737e-3, 1.684e-3, 4.418e-4, 2.919e-4]}),
    "4.3": ("dirichlet", "random", 0.6006, {
        _B: [1.102e0, 3.361e-1, 9.576e-2, 2.640e-2, 7.185e-3, 1.944e-3],
        _S: [1.940e-1, 5.511e-2, 1.376e-2, 4.157e-3, 1.044e-3, 3.858e-4],
        _M: [3.707e-1, 9.074e-2, 2.299e-2, 5.912e-3, 1.406e-3, 4.960e-4]}),
    "4.4": ("dirichlet", "random", 1.2012, {
        _B: [3.578e-1, 1.261e-1, 4.224e-2, 1.299e-2, 3.862e-3, 1.133e-3],
        _S: [2.162e-1, 5.696e-2, 1.493e-2, 3.934e-3, 1.037e-3, 4.087e-4],
        _M: [1.842e-1, 4.596e-2, 1.157e-2, 2.889e-3, 7.507e-4, 3.475e-4]}),
    "4.5": ("mixed", "uniform", 0.5005, {
        "mpfa": [1.489e-1, 2.015e-2, 2.727e-3, 3.666e-4, 4.951e-5, 7.309e-6],
        _B: [1.489e6, 9.471e5, 5.378e5, 2.859e5, 1.473e5, 7.474e4],
        _S: [8.244e-1, 2.178e-1, 5.550e-2, 1.398e-2, 3.504e-3, 8.770e-4],
        _M: [8.244e-1, 2.178e-1, 5.550e-2, 1.398e-2, 3.504e-3, 8.770e-4]}),
    "4.6": ("mixed", "uniform", 1.001, {
        _B: [1.163e0, 1.208e0, 8.291e-1, 4.831e-1, 2.606e-1, 1.353e-1],
        _S: [1.078e-1, 1.488e-2, 2.244e-3, 4.215e-4, 9.858e-5, 2.502e-5],
        _M: [1.078e-1, 1.488e-2, 2.244e-3, 4.215e-4, 9.858e-5, 2.502e-5]}),
    "4.7": ("mixed", "random", 0.6006, {
        _B: [5.608e1, 3.769e1, 2.154e1, 1.159e1, 6.027e0, 3.054e0],
        _S: [8.815e-1, 3.454e-1, 8.454e-2, 2.245e-2, 1.104e-2, 4.123e-3],
        _M: [1.242e0, 4.361e-1, 1.525e-1, 4.563e-2, 1.848e-2, 5.879e-3]}),
    "4.8": ("mixed", "random", 1.2012, {
        _B: [5.177e-1, 5.160e-1, 4.349e-1, 2.745e-1, 1.508e-1, 7.958e-2],
        _S: [3.143e-1, 5.959e-2, 1.515e-2, 3.926e-3, 1.595e-3, 5.354e-4],
        _M: [4.302e-1, 1.106e-1, 3.015e-2, 1.133e-2, 3.187e-3, 9.201e-4]}),
}
#: smooth harmonic solution of the diagnostic tables (no corner singularity; u > 0)
SMOOTH = "3 + exp(x)*cos(y)"
#: diagnostic cases: same solver and error, smooth solution, Dirichlet or mixed (Neumann (4.85) rows)
DIAGNOSTIC = {"D1": ("smooth-dirichlet", "uniform", 1.2012, {}), "D2": ("smooth-mixed", "uniform", 1.2012, {}),
              "D3": ("smooth-dirichlet", "random", 1.2012, {}), "D4": ("smooth-mixed", "random", 1.2012, {})}
#: extra case of section 4.4.4 (f = 2.002, mixed, uniform) with no printed table
EXTRA = {"4.6b": ("mixed", "uniform", 2.002, {})}


# ---------------------------------------------------------------------------- solving
def solve(A: PETSc.Mat, b_owned: np.ndarray, comm, rtol: float = 1e-12) -> tuple[np.ndarray, int]:
    """GMRES + LU (exact preconditioner, so GMRES only polishes); raises if not converged."""
    b = A.createVecLeft()
    b.setArray(np.ascontiguousarray(b_owned, dtype=PETSc.ScalarType))
    x = A.createVecRight()
    ksp = PETSc.KSP().create(comm)
    ksp.setOperators(A)
    ksp.setType("gmres")
    ksp.getPC().setType("lu")
    if comm.size > 1:
        ksp.getPC().setFactorSolverType("mumps")
    ksp.setTolerances(rtol=rtol, atol=1e-300, max_it=200)
    ksp.solve(b, x)
    reason = ksp.getConvergedReason()
    out = np.array(x.getArray(readonly=True), copy=True)
    its = ksp.getIterationNumber()
    ksp.destroy(), b.destroy(), x.destroy()
    if reason <= 0:
        raise RuntimeError(f"KSP did not converge (reason {reason}, {its} iterations)")
    return out, its


def relative_l2(cloud, u_exact: np.ndarray, u_h: np.ndarray) -> float:
    """Eq. (4.81) over the owned particles where the exact solution does not vanish: points with
    ``|u| <= 1e-12 max(1, max |u|)`` (the corners of the (4.82) series) are left out, by an explicit mask
    (:func:`meshless_plugin.problems.errors.pointwise_relative_l2`)."""
    n = cloud.n_owned
    umax = cloud.comm.allreduce(float(np.max(np.abs(u_exact), initial=0.0)), op=MPI.MAX)
    keep = np.abs(u_exact) > 1e-12 * max(1.0, umax)
    err = pointwise_relative_l2(cloud.comm, u_h, u_exact, cloud.volume[:n], keep, zero_tol=1e-12)
    if err is None:
        raise ValueError("relative_l2: the exact solution vanishes at every particle")
    return err


def run_case(problem: str, n: int, f: float, scheme: str, perturbation: float, seed: int,
             comm=None, exact_cache: dict | None = None) -> dict:
    """Solve one problem on an n x n cloud of the unit square; returns the error and timings."""
    cloud = create_box_cloud([[0.0, 1.0], [0.0, 1.0]], [n, n], smoothing_factor=f,
                             perturbation=perturbation, seed=seed, comm=comm)
    no = cloud.n_owned
    X = cloud.x[:no]
    key = (problem, n, perturbation, seed)
    if problem.startswith("smooth"):
        ex = expression_solution(SMOOTH, 2)
    elif problem == "dirichlet":
        ex = dirichlet_series(psi=_PSI["dirichlet"])
    else:
        ex = mixed_series(psi=PSI_MIXED)
    if exact_cache is not None and key in exact_cache:
        ue = exact_cache[key]
    else:
        ue = ex.u(X)
        if exact_cache is not None:
            exact_cache[key] = ue
    b = np.zeros(no)
    if problem in ("dirichlet", "smooth-dirichlet"):
        dmask = cloud.boundary_mask()[:no]
        nmask = None
        b[dmask] = ue[dmask]
    else:
        dmask = cloud.boundary_mask("ymin")[:no]
        nmask = cloud.boundary_mask(["xmin", "xmax", "ymax"])[:no] & ~dmask
        b[dmask] = ue[dmask]
        b[nmask] = ex.flux(X[nmask], cloud.normal[:no][nmask]) / cloud.h[:no][nmask]
    t0 = time.perf_counter()
    op = assemble_isotropic(cloud, 1.0, scheme=scheme, kernel="cubic", gradient="standard",
                            dirichlet=dmask, neumann=nmask)
    t1 = time.perf_counter()
    uh, its = solve(op.A, b, cloud.comm)
    t2 = time.perf_counter()
    err = relative_l2(cloud, ue, uh)
    res = {"error": err, "iterations": its, "n_fallback": op.n_fallback, "nnz": op.nnz,
           "t_assemble": t1 - t0, "t_solve": t2 - t1}
    op.destroy()
    return res


def run_tpfa(problem: str, n: int, comm=None) -> dict:
    """Cell-centred TPFA (= MPFA on a uniform grid) on n x n cells, same problem and error (4.81)."""
    from meshless_plugin.reference.grids import create_cartesian_grid
    from meshless_plugin.reference.tpfa import assemble_tpfa

    comm = comm if comm is not None else PETSc.COMM_WORLD.tompi4py()
    grid = create_cartesian_grid([[0.0, 1.0], [0.0, 1.0]], [n, n])
    if problem == "dirichlet":
        p1, p2, p3, p4 = _PSI["dirichlet"]
        ex = dirichlet_series(psi=_PSI["dirichlet"])
        A, b = assemble_tpfa(grid, 1.0, dirichlet={"ymin": p1, "xmax": p2, "ymax": p3, "xmin": p4}, comm=comm)
    else:
        ex = mixed_series(psi=PSI_MIXED)
        q = lambda x, nrm: ex.flux(x, nrm)  # noqa: E731
        A, b = assemble_tpfa(grid, 1.0, dirichlet={"ymin": PSI_MIXED[0]},
                             neumann={"xmin": q, "xmax": q, "ymax": q}, comm=comm)
    r0, r1 = A.getOwnershipRange()
    xc = grid.cell_centres[r0:r1]
    V = grid.volumes[r0:r1]
    uh, _ = solve(A, np.array(b.getArray(readonly=True)), comm)
    A.destroy(), b.destroy()
    err = pointwise_relative_l2(comm, uh, ex.u(xc), V)  # Eq. (4.81); the cell centres avoid u = 0
    if err is None:
        raise ValueError("run_tpfa: the exact solution comes near zero at a cell centre; (4.81) is undefined")
    return {"error": err}


def fitted_order(dofs, errs) -> float:
    """Slope of log(err) against log(h), h = 1/(sqrt(DoF) - 1), by np.polyfit."""
    d = np.asarray(dofs, float)
    e = np.asarray(errs, float)
    ok = np.isfinite(e) & (e > 0)
    if ok.sum() < 2:
        return float("nan")
    h = 1.0 / (np.sqrt(d[ok]) - 1.0)
    return float(np.polyfit(np.log(h), np.log(e[ok]), 1)[0])


def run_tables(args) -> list[dict]:
    comm = PETSc.COMM_WORLD.tompi4py()
    dofs = [d for d in DOFS if d <= args.max_dof]
    tables = dict(THESIS)
    if args.with_extra:
        tables.update(EXTRA)
    if args.diagnostic:
        tables.update(DIAGNOSTIC)
    if args.tables:
        tables = {k: v for k, v in tables.items() if k in args.tables}
    rows = []
    cache: dict = {}
    for tab, (problem, layout, f, thesis) in tables.items():
        nreal = 1 if layout == "uniform" else args.realisations
        pert = 0.0 if layout == "uniform" else args.perturbation
        for scheme in SCHEMES:
            for k, dof in enumerate(dofs):
                n = int(round(np.sqrt(dof)))
                errs, fb, tt = [], [], 0.0
                for s in range(nreal):
                    try:
                        r = run_case(problem, n, f, scheme, pert, seed=s, comm=comm, exact_cache=cache)
                        errs.append(r["error"])
                        fb.append(r["n_fallback"])
                        tt += r["t_assemble"] + r["t_solve"]
                    except (RuntimeError, ValueError) as err:  # singular rows, solver failure
                        errs.append(float("nan"))
                        if comm.rank == 0:
                            print(f"  table {tab} {scheme} DoF {dof} seed {s}: {err}")
                e = np.asarray(errs)
                th = thesis.get(scheme)
                row = {"table": tab, "problem": problem, "layout": layout, "f": f, "scheme": scheme,
                       "dof": dof, "n": n, "realisations": nreal,
                       "error_mean": float(np.nanmean(e)) if np.isfinite(e).any() else float("nan"),
                       "error_std": float(np.nanstd(e)) if nreal > 1 and np.isfinite(e).any() else 0.0,
                       "n_failed": int(np.sum(~np.isfinite(e))), "n_fallback_mean": float(np.mean(fb)) if fb else 0.0,
                       "thesis": th[k] if th else float("nan"),
                       "thesis_mpfa": thesis["mpfa"][k] if "mpfa" in thesis else float("nan"),
                       "seconds": tt}
                rows.append(row)
                if comm.rank == 0:
                    print(f"table {tab} {problem:9s} {layout:7s} f={f:<6} {scheme:20s} DoF {dof:6d}: "
                          f"{row['error_mean']:.4e} +- {row['error_std']:.2e} (thesis {row['thesis']:.4e}) "
                          f"[{tt:.1f} s]", flush=True)
        if "mpfa" in thesis and not args.no_tpfa:
            for k, dof in enumerate(dofs):
                n = int(round(np.sqrt(dof)))
                t0 = time.perf_counter()
                try:
                    err = run_tpfa(problem, n, comm)["error"]
                except Exception as exc:  # the reference is new: report, do not stop the tables
                    err = float("nan")
                    if comm.rank == 0:
                        print(f"  TPFA failed: {exc}")
                rows.append({"table": tab, "problem": problem, "layout": layout, "f": f, "scheme": "tpfa",
                             "dof": dof, "n": n, "realisations": 1, "error_mean": err, "error_std": 0.0,
                             "n_failed": int(not np.isfinite(err)), "n_fallback_mean": 0.0,
                             "thesis": thesis["mpfa"][k], "thesis_mpfa": thesis["mpfa"][k],
                             "seconds": time.perf_counter() - t0})
                if comm.rank == 0:
                    print(f"table {tab} TPFA DoF {dof}: {err:.4e} (thesis MPFA {thesis['mpfa'][k]:.4e})")
    return rows


def write_tables(rows: list[dict], out: Path, command: str) -> None:
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "tables.csv", rows)
    lines = [f"<!-- generated by `{command}` -->", ""]
    orders = []
    for tab in dict.fromkeys(r["table"] for r in rows):
        rs = [r for r in rows if r["table"] == tab]
        problem, layout, f = rs[0]["problem"], rs[0]["layout"], rs[0]["f"]
        dofs = sorted({r["dof"] for r in rs})
        schemes = list(dict.fromkeys(r["scheme"] for r in rs))
        lines.append(f"### Table {tab}: {problem} problem, {layout} layout, f = {f}"
                     + (f" ({rs[0]['realisations']} realisations, mean +- std)" if layout == "random" else ""))
        lines.append("")
        head = "| DoF |" + "".join(f" {LABELS[s]} ours | thesis |" for s in schemes)
        lines += [head, "|---:|" + "---:|---:|" * len(schemes)]
        for d in dofs:
            cells = []
            for s in schemes:
                r = next(r for r in rs if r["scheme"] == s and r["dof"] == d)
                ours = f"{r['error_mean']:.3e}" + (f" +- {r['error_std']:.2e}" if layout == "random" else "")
                if r["n_failed"]:
                    ours += f" ({r['n_failed']} failed)"
                cells.append(f" {ours} | {r['thesis']:.3e} |")
            lines.append(f"| {d} |" + "".join(cells))
        cells = []
        for s in schemes:
            sel = [r for r in rs if r["scheme"] == s]
            o_ours = fitted_order([r["dof"] for r in sel], [r["error_mean"] for r in sel])
            o_th = fitted_order([r["dof"] for r in sel], [r["thesis"] for r in sel])
            orders.append({"table": tab, "scheme": s, "order_ours": o_ours, "order_thesis": o_th})
            cells.append(f" **{o_ours:.2f}** | **{o_th:.2f}** |")
        lines.append("| order |" + "".join(cells))
        cells = []
        for s in schemes:
            sel = [r for r in rs if r["scheme"] == s][-3:]
            o_ours = fitted_order([r["dof"] for r in sel], [r["error_mean"] for r in sel])
            o_th = fitted_order([r["dof"] for r in sel], [r["thesis"] for r in sel])
            cells.append(f" {o_ours:.2f} | {o_th:.2f} |")
        lines.append("| order, 3 finest |" + "".join(cells))
        lines.append("")
    (out / "tables.md").write_text("\n".join(lines) + "\n")
    (out / "tables.json").write_text(json.dumps({"command": command, "rows": rows, "orders": orders,
                                                 "psi_dirichlet": _PSI["dirichlet"], "psi_mixed": PSI_MIXED},
                                                indent=1))


# ---------------------------------------------------------------------------- patch tests
PATCH_FUNCTIONS = [f"x**{s} + y**{s}" for s in (2, 3, 4, 5)] + [f"(x*y)**{m}" for m in (1, 2, 3)]


def patch_laplacian(expr: str, scheme: str, gradient: str, rotation: float = 0.0, n: int = 21,
                    f: float = 1.2):
    """SPH Laplacian <L>u = -A u of ``expr`` on the patch of section 4.4.2 (all rows scheme rows)."""
    cloud = create_box_cloud([[2.0, 3.0], [2.0, 3.0]], [n, n], smoothing_factor=f, rotation=rotation,
                             comm=PETSc.COMM_SELF.tompi4py())
    ex = expression_solution(expr, 2)
    op = assemble_isotropic(cloud, 1.0, scheme=scheme, kernel="cubic", gradient=gradient)
    u = op.A.createVecRight()
    u.setArray(ex.u(cloud.x[: cloud.n_owned]))
    Au = op.A.createVecLeft()
    op.A.mult(u, Au)
    lap = -np.array(Au.getArray(readonly=True))
    u.destroy(), Au.destroy()
    fb = op.n_fallback
    op.destroy()
    exact = -ex.source(cloud.x[: cloud.n_owned])  # source = -div grad u
    return cloud, lap, exact, fb


def error_477(cloud, lap, exact) -> float:
    """Eq. (4.77): volume-weighted RMS of L[u] - <L>[u] (absolute), :func:`meshless_plugin.problems.errors.l2_error`."""
    return l2_error(cloud, exact - lap)


def run_patch(args) -> list[dict]:
    rows = []
    sections = {}
    for rot_name, rot in (("aligned", 0.0), ("rotated-45", np.pi / 4)):
        for expr in PATCH_FUNCTIONS:
            if rot_name == "rotated-45" and not expr.startswith("(x*y)") and expr != "x**3 + y**3":
                continue
            for scheme in SCHEMES:
                for grad in GRADIENTS:
                    cloud, lap, exact, fb = patch_laplacian(expr, scheme, grad, rot)
                    X = cloud.x[: cloud.n_owned]
                    bnd = _near_boundary(X, rot)
                    e = error_477(cloud, lap, exact)
                    scale = float(np.sqrt(np.mean(exact ** 2))) or 1.0
                    ei = float(np.max(np.abs((exact - lap)[~bnd]))) if (~bnd).any() else float("nan")
                    rows.append({"layout": rot_name, "function": expr, "scheme": scheme, "gradient": grad,
                                 "error_4_77": e, "relative": e / scale, "max_interior_error": ei,
                                 "n_fallback": fb})
                    on = np.abs(X[:, 1] - 2.5) < 1e-9
                    order = np.argsort(X[on, 0])
                    sections[(rot_name, expr, scheme, grad)] = (X[on, 0][order], lap[on][order],
                                                                exact[on][order])
    return rows, sections


def _near_boundary(X, rot, width=2.4 * 0.05 * 1.2 + 1e-9):
    """Particles whose support (2h, h = 1.2 * 0.05) reaches the boundary of the (rotated) patch."""
    d = X - 2.5
    if rot:
        c, s = np.cos(-rot), np.sin(-rot)
        d = np.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]], axis=1)
    return np.any(np.abs(d) > 0.5 - 2 * 1.2 * 0.05 + 1e-9, axis=1)


def write_patch(rows, sections, out: Path, command: str) -> None:
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "patch.csv", rows)
    (out / "patch.json").write_text(json.dumps({"command": command, "rows": rows}, indent=1))
    lines = [f"<!-- generated by `{command}` -->", "",
             "Error (4.77) of the SPH Laplacian (absolute; relative to the RMS of the exact Laplacian in "
             "brackets), cubic spline, 21 x 21 particles, h_p = 0.05, f = 1.2.", ""]
    for layout in ("aligned", "rotated-45"):
        lines += [f"#### {layout} lattice", "",
                  "| function | scheme | " + " | ".join(GRADIENTS) + " |",
                  "|---|---|" + "---:|" * len(GRADIENTS)]
        for expr in PATCH_FUNCTIONS:
            for s in SCHEMES:
                sel = {r["gradient"]: r for r in rows if r["layout"] == layout and r["function"] == expr
                       and r["scheme"] == s}
                if not sel:
                    continue
                lines.append(f"| `{expr}` | {s} | " + " | ".join(
                    f"{sel[g]['error_4_77']:.2e} ({sel[g]['relative']:.1e})" for g in GRADIENTS) + " |")
        lines.append("")
    lines += ["Largest interior error (particles whose support does not reach the boundary), "
              "standard gradient (2.31):", "", "| layout | function | " + " | ".join(SCHEMES) + " |",
              "|---|---|" + "---:|" * len(SCHEMES)]
    for layout in ("aligned", "rotated-45"):
        for expr in PATCH_FUNCTIONS:
            sel = {r["scheme"]: r for r in rows if r["layout"] == layout and r["function"] == expr
                   and r["gradient"] == "standard"}
            if sel:
                lines.append(f"| {layout} | `{expr}` | " + " | ".join(
                    f"{sel[s]['max_interior_error']:.1e}" for s in SCHEMES) + " |")
    (out / "patch.md").write_text("\n".join(lines) + "\n")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:  # pragma: no cover
        return
    for layout, expr, fname in (("aligned", "x**3 + y**3", "patch_x3y3.png"),
                                ("aligned", "(x*y)**2", "patch_xy2.png"),
                                ("rotated-45", "(x*y)**2", "patch_xy2_rotated.png")):
        fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), sharey=True)
        for ax, s in zip(axes, SCHEMES):
            for g, mk in zip(GRADIENTS, "os^v"):
                key = (layout, expr, s, g)
                if key not in sections:
                    continue
                x, lap, exact = sections[key]
                ax.plot(x, lap, mk + "-", ms=4, lw=0.8, label=g)
            ax.plot(x, exact, "k--", lw=1.2, label="exact")
            ax.set_title(f"{SCHEMES[s]}")
            ax.set_xlabel("x (y = 2.5)")
            ax.grid(alpha=0.3)
        axes[0].set_ylabel(f"Laplacian of {expr}")
        axes[0].legend(fontsize=8)
        fig.suptitle(f"Patch test, {layout} lattice, 21 x 21, f = 1.2 (cf. Fig. 4.5)")
        fig.tight_layout()
        fig.savefig(out / fname, dpi=110)
        plt.close(fig)


# ---------------------------------------------------------------------------- main
def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--part", choices=["tables", "patch", "all"], default="all")
    p.add_argument("--tables", nargs="*", help="subset of tables, e.g. 4.1 4.5")
    p.add_argument("--max-dof", type=int, default=6400)
    p.add_argument("--realisations", type=int, default=30)
    p.add_argument("--perturbation", type=float, default=0.1, help="fraction of the spacing")
    p.add_argument("--with-extra", action="store_true", help="also f = 2.002 (mixed, uniform)")
    p.add_argument("--psi-dirichlet", type=float, nargs=4, default=list(PSI_DIRICHLET),
                   help="psi_1..psi_4 of (4.82) on y=0, x=L, y=H, x=0")
    p.add_argument("--diagnostic", action="store_true",
                   help=f"also the smooth solution u = {SMOOTH} (tables D1-D4)")
    p.add_argument("--no-tpfa", action="store_true", help="skip the TPFA column of Tables 4.1/4.5")
    p.add_argument("--quick", action="store_true", help="DoF <= 100, 2 realisations")
    p.add_argument("--out", type=Path, default=Path("comparisons/out/isotropic"))
    args, _petsc = p.parse_known_args(argv)
    if args.quick:
        args.max_dof, args.realisations = min(args.max_dof, 100), min(args.realisations, 2)
    _PSI["dirichlet"] = tuple(args.psi_dirichlet)
    command = "python comparisons/isotropic/tables.py " + " ".join(argv if argv is not None else
                                                                   __import__("sys").argv[1:])
    rank = PETSc.COMM_WORLD.getRank()
    t0 = time.perf_counter()
    if args.part in ("tables", "all"):
        rows = run_tables(args)
        if rank == 0:
            write_tables(rows, args.out, command)
    if args.part in ("patch", "all") and rank == 0:
        prow, sec = run_patch(args)
        write_patch(prow, sec, args.out, command)
    if rank == 0:
        print(f"done in {time.perf_counter() - t0:.1f} s; outputs in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
