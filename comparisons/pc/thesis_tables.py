"""Trends of Tables 5.2-5.9 of the thesis: GMRES iterations with deflation spaces, MsMBM and ADMMS.

Islands (section 5.4.1, 100 x 100, 64 islands, contrast 1e6, rtol 1e-7; Tables 5.2-5.5) and the
fractured reservoir (section 5.4.2, rtol 1e-9; Tables 5.6-5.9) on the thesis-like model of
:data:`~meshless_plugin.problems.benchmarks.THESIS_FRACTURES` (30 fractures of 3-10 % of the domain
size on 100 x 100: 277 fracture cells, a 10277 x 10277 matrix as in the thesis, contrast 1e6).

Set-up (the thesis gives no more detail; our readings):

- GMRES right preconditioned, restart 500, classical Gram-Schmidt with refinement, at most
  ``--max-it`` (1000) iterations; a negative number = not converged in that many.
- The thesis' "classical GMRES" (500 iterations on the islands, 100 on the fractures) is read as
  GMRES + ILU(0) (ours: 480 and 214; without a PC or with Jacobi neither converges in 1000).
- "Deflation only" (Tables 5.2, 5.3, 5.6, 5.7): ``DeflationPC`` (ADEF2) with ``M`` = ILU(0), the
  ``M_3`` of Algorithm 2 (``--inner``; block Jacobi + ILU(0) on more than one rank).
- ``Z_t(k)``: the eigenvectors of the ``k`` smallest eigenvalues of ``A`` (scipy ``eigsh``,
  shift-invert at 0, on the gathered matrix).
- Fractured columns "f f g g": ``g = m x m`` square grid subdomains aligned with the cells (a
  fracture cell belongs to the subdomain of its host cell) and ``f`` fracture groups
  (:func:`~meshless_plugin.problems.benchmarks.fracture_groups`): ``f = 30`` the fractures themselves,
  ``f = 57`` the fracture pieces of the 10 x 10 partition (Fig. 5.6; ours: 56), ``f < 57`` those
  pieces merged into ``f`` sets. The groups do not depend on the column's ``g`` (Table 5.7 has
  "57 f 25 g"). ``Z_db-g``: the ``g`` subdomain indicators; ``Z_db-f``: the ``f`` group indicators;
  ``Z_db = [Z_db-g Z_db-f]``. ``Z_2`` of Table 5.7 is not defined in the thesis; two readings are
  run: ``Z2=Zdb-f`` and ``Z2=Z1+c`` (``Z_1`` plus one vector for the matrix cells; then
  ``[Z_2 Z_db-g]`` spans the same space as ``[Z_1 Z_db-g]``, as the thesis' identical rows suggest).
- MsMBM with ``f + g`` coarse points (Tables 5.8, 5.9, and ``Z_mms`` of 5.6/5.7): one coarse point
  per grid subdomain (the centroid of its matrix cells, first-order meshless ``P`` (5.33) on the
  matrix cells) and one per fracture group (piecewise constant on the group's fracture cells, the
  small-``h_C`` limit (5.24) of the meshless basis): ``P = diag(P_g, Z_db-f)``, ``R = P^T``;
  ILU(0) smoothing 1+1 (5.48), (5.51) (``--smoother``). Islands: coarse points = centroids of
  k-means subdomains, meshless ``P`` on all cells; Table 5.4 also with ``P = Z_db``, the limit
  (5.24) of the meshless basis when ``h_C`` keeps only the host subdomain ("MsMBM P=Zdb").
- D-ADMMS (5.44), Tables 5.5 and 5.9: ``ADMMSPC(variant="decoupled")`` with the printed formula
  (``level=coarse``, through ``R Z``) and beside it the fine-level reading
  ``P A_C^{-1} R + Z (Z^T A Z)^{-1} Z^T`` (``level=fine``), same smoothing as MsMBM.

Prints our number beside the thesis' for every entry and writes ``thesis_tables.json`` (a list of
rows ``{table, space, column, ours, thesis, ...}``) to ``--out`` (default ``comparisons/out/pc``).

    ./setup.sh -- python comparisons/pc/thesis_tables.py                      # everything
    ./setup.sh -- python comparisons/pc/thesis_tables.py --tables 5.6 5.8     # a part
    ./setup.sh -- python comparisons/pc/thesis_tables.py --quick              # tiny models, seconds
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any, Sequence

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin._parallel import local_csr, mat_from_local_csr
from meshless_plugin.pc import (
    ADMMSPC,
    DeflationPC,
    MultiscalePC,
    build_prolongation,
    mixed_vectors,
    partition_points,
    physics_vectors,
    subdomain_coarse_points,
    subdomain_vectors,
)
from meshless_plugin.problems.benchmarks import (
    THESIS_FRACTURES,
    create_fractured_problem,
    create_islands_problem,
    fracture_groups,
)

comm = MPI.COMM_WORLD
OUT = os.path.join(os.path.dirname(__file__), "..", "out", "pc")
ISLAND_TABLES = ("5.2", "5.3", "5.4", "5.5")
FRACTURE_TABLES = ("5.6", "5.7", "5.8", "5.9")
ALL_TABLES = ISLAND_TABLES + FRACTURE_TABLES


def _cols(names: str, *rows: tuple[str, Sequence[int]]) -> dict[str, dict[str, int]]:
    keys = names.split()
    return {space: dict(zip(keys, vals)) for space, vals in rows}


THESIS: dict[str, Any] = {
    "5.2": {"Zt(16)": 181, "Zt(32)": 142, "Zt(64)": 57, "Zt(65)": 51},
    "5.3": {"Z1": {16: 358, 32: 279, 64: 103}, "Zmms": {16: 238, 32: 193, 64: 37},
            "Zdb": {16: 285, 32: 256, 64: 59}, "[Z1 Zmms]": {16: 45, 32: 31, 64: 19},
            "[Z1 Zdb]": {16: 49, 32: 38, 64: 29}},
    "5.4": {16: 89, 32: 77, 48: 71, 64: 19},
    "5.5": {"Z1": {16: 37, 32: 28, 64: 14}, "Zmms": {16: 88, 32: 69, 64: 14},
            "Zdb": {16: 134, 32: 315, 64: 40},
            "[Z1 Zmms]": {16: 34, 32: 23, 64: 11}, "[Z1 Zdb]": {16: 36, 32: 28, 64: 12}},
    # fractured reservoir; "Zt(30)" and the unpreconditioned GMRES are quoted in the text
    "5.6": dict(_cols("30f25g 30f16g 21f16g 57f100g 16f100g",
                      ("Zmms", (40, 47, 45, 29, 31)), ("Zdb-f", (84, 84, 85, 85, 85)),
                      ("Zdb-g", (94, 96, 96, 78, 78)), ("Zdb", (59, 62, 63, 43, 48))),
                **{"Zt(30)": {"-": 48}}),
    "5.7": _cols("21f25g 16f100g 16f16g 57f25g 12f16g",
                 ("[Z1 Zmms]", (39, 28, 44, 38, 43)), ("[Z1 Zdb-g]", (60, 51, 64, 60, 64)),
                 ("[Z2 Zmms]", (45, 32, 50, 43, 50)), ("[Z2 Zdb-g]", (60, 51, 64, 60, 64))),
    "5.8": {"MsMBM": {"16f25g": 61, "21f16g": 60, "16f100g": 48, "12f16g": 36, "9f16g": 33, "9f25g": 25,
                      "9f100g": 20}},
    "5.9": _cols("9f16g 9f25g 9f100g",
                 ("Z1", (35, 29, 26)), ("Zmms", (25, 27, 14)), ("Zt(30)", (19, 18, 18)),
                 ("[Z1 Zmms]", (31, 25, 14)), ("[Z1 Zdb-g]", (35, 27, 23))),
}

QUICK = {"islands_n": 40, "fractures_n": 50, "subdomains": (16, 64), "columns": ("30f16g", "57f100g")}


def pc_name(name: str) -> str:
    """PETSc PC type: ILU(0) is block Jacobi + ILU(0) per rank in parallel (PCILU is serial)."""
    return "bjacobi" if name == "ilu" and comm.size > 1 else name


def gmres(A: PETSc.Mat, b: PETSc.Vec, ctx: Any, rtol: float, options: dict | None = None,
          max_it: int = 1000) -> int | None:
    """Right-preconditioned GMRES(500) iterations (negative: not converged; None: PETSc error)."""
    o = PETSc.Options()
    options = dict(options or {})
    options["ksp_gmres_cgs_refinement_type"] = "refine_always"
    for k, v in options.items():
        o[k] = v
    ksp = PETSc.KSP().create(comm=A.getComm())
    ksp.setOperators(A)
    ksp.setType("gmres")
    ksp.setGMRESRestart(500)
    ksp.setPCSide(PETSc.PC.Side.RIGHT)
    ksp.setTolerances(rtol=rtol, max_it=max_it)
    pc = ksp.getPC()
    if ctx is None:
        pc.setType("none")
    elif isinstance(ctx, str):
        pc.setType(pc_name(ctx))
    else:
        pc.setType("python")
        pc.setPythonContext(ctx)
    ksp.setFromOptions()
    x = b.duplicate()
    try:
        ksp.solve(b, x)
        its = ksp.getIterationNumber() if ksp.getConvergedReason() > 0 else -ksp.getIterationNumber()
    except PETSc.Error:
        its = None
    for k in options:
        o.delValue(k)
    ksp.destroy()
    x.destroy()
    return its


def eigvecs(A: PETSc.Mat, k: int) -> PETSc.Mat:
    """``Z_t(k)``: eigenvectors of the ``k`` smallest eigenvalues of the (symmetric) ``A``.

    The matrix is gathered on every rank and ``eigsh`` (shift-invert at 0) solved redundantly, so
    the rows of ``Z`` match the rows of ``A`` for any number of ranks.
    """
    loc = sp.csr_matrix(local_csr(A))
    M = sp.vstack(comm.allgather(loc)).tocsc() if comm.size > 1 else loc.tocsc()
    v0 = np.ones(M.shape[0])
    vals, vecs = spla.eigsh(M, k=k, sigma=0, which="LM", v0=v0)
    vecs = vecs[:, np.argsort(vals)]
    vecs *= np.sign(vecs.sum(axis=0) + 1e-300)  # deterministic sign
    r0, r1 = A.getOwnershipRange()
    return mat_from_local_csr(sp.csr_matrix(vecs[r0:r1]), k, comm)


class Run:
    """Collects the rows and prints ``ours`` beside ``thesis``."""

    def __init__(self, max_it: int, inner: str = "ilu", smoother: str = "ilu") -> None:
        self.rows: list[dict[str, Any]] = []
        self.max_it = max_it
        self.inner = inner
        self.smoother = smoother
        self._t = time.perf_counter()
        self.quick = False

    def add(self, table: str, space: str, column: Any, ours: Any, thesis: Any, **extra: Any) -> None:
        th = "-" if thesis is None else thesis
        lab = f"{space} ({column})" if column not in (None, "-") else space
        note = "  " + ", ".join(f"{k}={v}" for k, v in extra.items()) if extra else ""
        PETSc.Sys.Print(f"  {table:4s} {lab:34s} ours {str(ours):>6s}   thesis {str(th):>6s}{note}")
        t = time.perf_counter()
        self.rows.append(dict(table=table, space=space, column=column, ours=ours, thesis=thesis, **extra,
                              seconds=round(t - self._t, 3)))  # since the previous entry (set-up included)
        self._t = t


def defl(pr: Any, Z: PETSc.Mat, rtol: float, run: Run) -> int | None:
    return gmres(pr.A, pr.b, DeflationPC(Z=Z, variant="adef2"), rtol,
                 {"deflation_pc_type": pc_name(run.inner)}, max_it=run.max_it)


def msmbm(pr: Any, P: PETSc.Mat, rtol: float, run: Run) -> int | None:
    return gmres(pr.A, pr.b, MultiscalePC(P=P), rtol, {"ms_pc_type": pc_name(run.smoother)},
                 max_it=run.max_it)


def admms(pr: Any, Z: PETSc.Mat, P: PETSc.Mat, rtol: float, run: Run, level: str) -> int | None:
    return gmres(pr.A, pr.b, ADMMSPC(Z=Z, P=P, variant="decoupled", deflation_level=level), rtol,
                 {"admms_pc_type": pc_name(run.smoother)}, max_it=run.max_it)


def baselines(pr: Any, table: str, rtol: float, run: Run, thesis: int) -> None:
    """GMRES without deflation: the thesis' "classical GMRES" (which M it had is not said)."""
    for pc in ("ilu",) if run.quick else (None, "jacobi", "ilu"):
        run.add(table, f"GMRES {pc or 'no PC'}", "-", gmres(pr.A, pr.b, pc, rtol, max_it=run.max_it), thesis)


# -- islands, Tables 5.2-5.5 ------------------------------------------------------------------
def islands_tables(run: Run, tables: Sequence[str], quick: bool) -> None:
    n = QUICK["islands_n"] if quick else 100
    pr = create_islands_problem(n, 1e6, comm)
    rtol = 1e-7
    PETSc.Sys.Print(f"Islands {n}x{n}, contrast 1e6, GMRES rtol 1e-7 (thesis: classical GMRES 500 its)")
    if "5.2" in tables:
        baselines(pr, "5.2", rtol, run, 500)
    if "5.2" in tables:
        PETSc.Sys.Print(f"Table 5.2: deflation with Z_t (eigenvectors of A), M = {run.inner}")
        for k in (16, 32, 64, 65):
            Z = eigvecs(pr.A, k)
            run.add("5.2", f"Zt({k})", "-", defl(pr, Z, rtol, run), THESIS["5.2"][f"Zt({k})"])
            Z.destroy()
    if not set(tables) & {"5.3", "5.4", "5.5"}:
        pr.destroy()
        return
    Z1 = physics_vectors(pr.labels, comm)
    for nd in QUICK["subdomains"] if quick else (16, 32, 48, 64):
        parts = partition_points(pr.coordinates, nd, comm, method="kmeans")
        Y = subdomain_coarse_points(pr.coordinates, parts, comm=comm)
        P = build_prolongation(pr.coordinates, Y, comm, order=1, h_factor=1.0)
        Zdb = subdomain_vectors(parts, comm)
        if "5.3" in tables and nd != 48:
            PETSc.Sys.Print(f"Table 5.3: deflation, {nd} subdomains, M = {run.inner}")
            for name, blocks in (("Z1", [Z1]), ("Zmms", [P]), ("Zdb", [Zdb]), ("[Z1 Zmms]", [Z1, P]),
                                 ("[Z1 Zdb]", [Z1, Zdb])):
                Z = blocks[0] if len(blocks) == 1 else mixed_vectors(blocks)
                run.add("5.3", name, nd, defl(pr, Z, rtol, run), THESIS["5.3"][name][nd], d=Z.getSize()[1])
                if len(blocks) > 1:
                    Z.destroy()
        if "5.4" in tables:
            PETSc.Sys.Print(f"Table 5.4: MsMBM, {nd} subdomains")
            run.add("5.4", "MsMBM", nd, msmbm(pr, P, rtol, run), THESIS["5.4"].get(nd))
            # the small-h_C limit of the meshless basis: the subdomain indicators (5.24)
            run.add("5.4", "MsMBM P=Zdb", nd, msmbm(pr, Zdb, rtol, run), THESIS["5.4"].get(nd))
        if "5.5" in tables and nd != 48:
            PETSc.Sys.Print(f"Table 5.5: D-ADMMS (5.44), {nd} subdomains; "
                            "coarse = as printed, fine = reading")
            for name, blocks in (("Z1", [Z1]), ("Zmms", [P]), ("Zdb", [Zdb]), ("[Z1 Zmms]", [Z1, P]),
                                 ("[Z1 Zdb]", [Z1, Zdb])):
                Z = blocks[0] if len(blocks) == 1 else mixed_vectors(blocks)
                for level in ("coarse", "fine"):
                    run.add("5.5", name, nd, admms(pr, Z, P, rtol, run, level), THESIS["5.5"][name][nd],
                            level=level)
                if len(blocks) > 1:
                    Z.destroy()
        P.destroy()
        Zdb.destroy()
    Z1.destroy()
    pr.destroy()


# -- fractured reservoir, Tables 5.6-5.9 -------------------------------------------------------
def parse_column(col: str) -> tuple[int, int]:
    """``"16f100g"`` -> ``(16, 100)``."""
    f, g = col.rstrip("g").split("f")
    return int(f), int(g)


def grid_parts(pr: Any, g: int) -> np.ndarray:
    """``g = m^2`` square grid subdomains of the domain (aligned with the cells); a fracture cell
    belongs to the subdomain of its host matrix cell (its midpoint lies in that cell)."""
    m = int(round(np.sqrt(g)))
    if m * m != g:
        raise ValueError(f"grid partition: {g} subdomains is not a square number")
    L = np.asarray(pr.extra["lengths"], float)
    ij = np.clip(np.floor(pr.coordinates / L * m).astype(np.int64), 0, m - 1)
    return ij[:, 0] * m + ij[:, 1]


class FracturedSpaces:
    """Grid/fracture partitions, ``Z_db-g``, ``Z_db-f`` and the MsMBM ``P`` of one column "f f g g"."""

    def __init__(self, pr: Any, f: int, g: int) -> None:
        self.parts = grid_parts(pr, g)
        if f == int(pr.extra.get("n_fractures", 30)):
            grp = fracture_groups(pr, n_groups="fractures")
        else:  # pieces of the 10 x 10 partition (Fig. 5.6: 57), merged into f sets if f < 57
            grp = fracture_groups(pr, grid_parts(pr, 100), None if f >= 57 else f)
        self.groups = grp
        self.f = int(comm.allreduce(int(grp.max()) + 1 if grp.size else 0, op=MPI.MAX))
        self.g = int(comm.allreduce(int(self.parts.max()) + 1, op=MPI.MAX))
        self.Zg = subdomain_vectors(self.parts, comm)
        self.Zf = physics_vectors(grp, comm)
        self.P = self._prolongation(pr)

    def _prolongation(self, pr: Any) -> PETSc.Mat:
        r0, r1 = pr.A.getOwnershipRange()
        mat = np.arange(r0, r1) < pr.n_matrix_cells
        Xm = pr.coordinates[mat]
        # coarse points: centroids of the matrix cells of every grid subdomain
        Y = subdomain_coarse_points(Xm, self.parts[mat], self.g, comm)
        Pg = build_prolongation(Xm, Y, comm, order=1, h_factor=1.0)  # Eq. (5.33), matrix cells
        Pgl = local_csr(Pg)
        Pg.destroy()
        Zfl = local_csr(self.Zf)[~mat]  # fracture groups: piecewise constant (5.24)
        loc = sp.bmat([[Pgl, None], [None, Zfl]], format="csr")
        return mat_from_local_csr(loc, self.g + self.f, comm)

    def destroy(self) -> None:
        for M in (self.Zg, self.Zf, self.P):
            M.destroy()


def fracture_tables(run: Run, tables: Sequence[str], quick: bool) -> None:
    n = QUICK["fractures_n"] if quick else 100
    pr = create_fractured_problem(n, 1e6, comm, **THESIS_FRACTURES)
    pr.extra["n_fractures"] = THESIS_FRACTURES["n_fractures"]
    rtol = 1e-9
    nf = pr.extra["n_fracture_cells"]
    PETSc.Sys.Print(f"\nFractured {n}x{n} + {nf} fracture cells (thesis 100x100 + 277), contrast 1e6, "
                    f"GMRES rtol 1e-9")
    if "5.6" in tables:
        baselines(pr, "5.6", rtol, run, 100)
    Z1 = physics_vectors(pr.labels, comm)
    Z1c = physics_vectors(pr.labels, comm, complement=True)  # Z_1 + the matrix as one region
    Zt = eigvecs(pr.A, 30) if {"5.6", "5.9"} & set(tables) else None
    if "5.6" in tables:
        run.add("5.6", "Zt(30)", "-", defl(pr, Zt, rtol, run), 48)
        run.add("5.6", "Z1", "-", defl(pr, Z1, rtol, run), None)
    plan: dict[str, list[str]] = {}
    for t in FRACTURE_TABLES:
        if t not in tables:
            continue
        cols = list(next(iter(THESIS[t].values())).keys()) if t != "5.8" else list(THESIS["5.8"]["MsMBM"])
        if quick:
            cols = [c for c in QUICK["columns"]]
        for c in cols:
            plan.setdefault(c, []).append(t)
    for col, ts in plan.items():
        f, g = parse_column(col)
        S = FracturedSpaces(pr, f, g)
        PETSc.Sys.Print(f"Column {col}: ours f = {S.f} fracture groups, g = {S.g} grid subdomains "
                        f"(tables {', '.join(ts)})")
        info = dict(f=S.f, g=S.g)
        if "5.6" in ts:
            Zdb = mixed_vectors([S.Zg, S.Zf])
            for name, Z in (("Zmms", S.P), ("Zdb-f", S.Zf), ("Zdb-g", S.Zg), ("Zdb", Zdb)):
                run.add("5.6", name, col, defl(pr, Z, rtol, run), THESIS["5.6"][name].get(col), **info)
            Zdb.destroy()
        if "5.7" in ts:
            for name, blocks, extra in (
                    ("[Z1 Zmms]", [Z1, S.P], {}), ("[Z1 Zdb-g]", [Z1, S.Zg], {}),
                    ("[Z2 Zmms]", [S.Zf, S.P], {"Z2": "Zdb-f"}),
                    ("[Z2 Zdb-g]", [S.Zf, S.Zg], {"Z2": "Zdb-f"}),
                    ("[Z2 Zmms]", [Z1c, S.P], {"Z2": "Z1+c"}),
                    ("[Z2 Zdb-g]", [Z1c, S.Zg], {"Z2": "Z1+c"})):
                Z = mixed_vectors(blocks)
                run.add("5.7", name, col, defl(pr, Z, rtol, run), THESIS["5.7"][name].get(col),
                        **extra, **info)
                Z.destroy()
        if "5.8" in ts:
            its = msmbm(pr, S.P, rtol, run)
            run.add("5.8", "MsMBM", col, its, THESIS["5.8"]["MsMBM"].get(col), **info)
        if "5.9" in ts:
            for name, blocks in (("Z1", [Z1]), ("Zmms", [S.P]), ("Zt(30)", [Zt]), ("[Z1 Zmms]", [Z1, S.P]),
                                 ("[Z1 Zdb-g]", [Z1, S.Zg])):
                Z = blocks[0] if len(blocks) == 1 else mixed_vectors(blocks)
                for level in ("coarse", "fine"):
                    run.add("5.9", name, col, admms(pr, Z, S.P, rtol, run, level),
                            THESIS["5.9"][name].get(col), level=level, **info)
                if len(blocks) > 1:
                    Z.destroy()
        S.destroy()
    Z1.destroy()
    Z1c.destroy()
    if Zt is not None:
        Zt.destroy()
    pr.destroy()


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", choices=("islands", "fractures", "all"), default="all")
    ap.add_argument("--tables", nargs="+", choices=ALL_TABLES, default=list(ALL_TABLES))
    ap.add_argument("--quick", action="store_true",
                    help=f"small models and few columns ({QUICK}), for the smoke test")
    ap.add_argument("--max-it", type=int, default=None, help="GMRES iterations (default 1000; --quick 400)")
    ap.add_argument("--inner", default="ilu", choices=("ilu", "jacobi", "sor", "none"),
                    help="M of the deflation-only runs (Algorithm 2's M_3; default ILU(0))")
    ap.add_argument("--smoother", default="ilu", choices=("ilu", "sor", "jacobi"),
                    help="smoother (5.48), (5.51) of MsMBM / D-ADMMS, 1+1 sweeps (default ILU(0))")
    ap.add_argument("--out", default=OUT)
    a = ap.parse_args(argv)
    tables = list(a.tables)
    run = Run(a.max_it or (400 if a.quick else 1000), a.inner, a.smoother)
    run.quick = a.quick
    PETSc.Sys.Print(f"deflation M = {a.inner}, MsMBM/ADMMS smoother = {a.smoother}, max_it {run.max_it}")
    t0 = time.perf_counter()
    if a.problem in ("islands", "all") and set(tables) & set(ISLAND_TABLES):
        islands_tables(run, tables, a.quick)
    if a.problem in ("fractures", "all") and set(tables) & set(FRACTURE_TABLES):
        fracture_tables(run, tables, a.quick)
    PETSc.Sys.Print(f"\n{len(run.rows)} entries in {time.perf_counter() - t0:.1f} s on {comm.size} rank(s)")
    if comm.rank == 0:
        os.makedirs(a.out, exist_ok=True)
        with open(os.path.join(a.out, "thesis_tables.json"), "w") as fh:
            json.dump(run.rows, fh, indent=1, default=str)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
