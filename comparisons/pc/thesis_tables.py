"""Trends of Tables 5.2-5.9 of the thesis: GMRES iterations with deflation spaces, MsMBM and ADMMS.

Islands (section 5.4.1, 100 x 100, 64 islands, contrast 1e6, rtol 1e-7) and the fractured reservoir
(section 5.4.2, 100 x 100 + fracture cells, 30 fractures, contrast 1e6, rtol 1e-9). GMRES, right
preconditioned, restart 500, classical Gram-Schmidt with refinement. "Deflation only" uses a Jacobi
scaling as ``M`` (the thesis' matrices are not given; without any scaling the deflated GMRES depends
on the units). MsMBM: coarse points = subdomain centroids, SOR 1+1. Prints the thesis' numbers
beside ours and writes ``comparisons/out/pc/thesis_tables.json``. Serial (``Z_t`` needs an
eigen-solve of the gathered matrix).

    ./setup.sh -- python comparisons/pc/thesis_tables.py
"""

from __future__ import annotations

import json
import os

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from mpi4py import MPI
from petsc4py import PETSc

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
from meshless_plugin.pc.testproblems import create_fractured_problem, create_islands_problem, mat_from_local_csr
from meshless_plugin.pc.transfer import local_csr

comm = MPI.COMM_WORLD
OUT = os.path.join(os.path.dirname(__file__), "..", "out", "pc")

THESIS = {
    "5.2": {"Zt(16)": 181, "Zt(32)": 142, "Zt(64)": 57, "Zt(65)": 51},
    "5.3": {"Z1": {16: 358, 32: 279, 64: 103}, "Zmms": {16: 238, 32: 193, 64: 37},
            "Zdb": {16: 285, 32: 256, 64: 59}, "[Z1 Zmms]": {16: 45, 32: 31, 64: 19},
            "[Z1 Zdb]": {16: 49, 32: 38, 64: 29}},
    "5.4": {16: 89, 32: 77, 48: 71, 64: 19},
    "5.5": {"Z1": {16: 37, 32: 28, 64: 14}, "Zmms": {16: 88, 32: 69, 64: 14}, "Zdb": {16: 134, 32: 315, 64: 40},
            "[Z1 Zmms]": {16: 34, 32: 23, 64: 11}, "[Z1 Zdb]": {16: 36, 32: 28, 64: 12}},
    "5.6": {"Zmms": {"16g": 47, "100g": 31}, "Zdb-f": {"16g": 84, "100g": 85}, "Zdb-g": {"16g": 96, "100g": 78},
            "Zdb": {"16g": 62, "100g": 48}},
    "5.8": {16: 60, 25: 25, 100: 20},
    "5.9": {"Z1": {16: 35, 25: 29, 100: 26}, "Zmms": {16: 25, 25: 27, 100: 14}, "Zt(30)": {16: 19, 25: 18, 100: 18}},
}


def gmres(A, b, ctx, rtol, options=None, max_it=1000):
    o = PETSc.Options()
    options = options or {}
    for k, v in options.items():
        o[k] = v
    ksp = PETSc.KSP().create(comm=A.getComm())
    ksp.setOperators(A)
    ksp.setType("gmres")
    ksp.setGMRESRestart(500)
    ksp.setPCSide(PETSc.PC.Side.RIGHT)
    ksp.setTolerances(rtol=rtol, max_it=max_it)
    o["ksp_gmres_cgs_refinement_type"] = "refine_always"
    pc = ksp.getPC()
    pc.setType("python")
    pc.setPythonContext(ctx)
    ksp.setFromOptions()
    x = b.duplicate()
    try:
        ksp.solve(b, x)
        its = ksp.getIterationNumber() if ksp.getConvergedReason() > 0 else -ksp.getIterationNumber()
    except PETSc.Error:
        its = None
    for k in list(options) + ["ksp_gmres_cgs_refinement_type"]:
        o.delValue(k)
    ksp.destroy()
    x.destroy()
    return its


def eigvecs(A, k):
    """``k`` eigenvectors of the smallest eigenvalues (Z_t), from the gathered matrix (serial tool)."""
    M = sp.csr_matrix(local_csr(A))
    vals, vecs = spla.eigsh(M, k=k, sigma=0, which="LM")
    return mat_from_local_csr(sp.csr_matrix(vecs[:, np.argsort(vals)]), k, comm)


def defl(pr, Z, rtol, inner="jacobi"):
    return gmres(pr.A, pr.b, DeflationPC(Z=Z, variant="adef2"), rtol, {"deflation_pc_type": inner})


def meshless_space(pr, parts):
    Y = subdomain_coarse_points(pr.coordinates, parts, comm=comm)
    P = build_prolongation(pr.coordinates, Y, comm, order=1, h_factor=1.0)
    return P, Y


def row(label, ours, thesis):
    PETSc.Sys.Print(f"  {label:22s} ours {str(ours):>6s}   thesis {str(thesis):>6s}")


def islands_tables(res):
    pr = create_islands_problem(100, 1e6, comm)
    rtol = 1e-7
    PETSc.Sys.Print("Islands 100x100 (GMRES, rtol 1e-7). No preconditioner at all in the thesis: 500 its")
    PETSc.Sys.Print("Table 5.2: deflation with Z_t (eigenvectors), Jacobi scaling")
    for k in (16, 32, 64, 65):
        Z = eigvecs(pr.A, k)
        its = defl(pr, Z, rtol)
        Z.destroy()
        row(f"Zt({k})", its, THESIS["5.2"][f"Zt({k})"])
        res.append(dict(table="5.2", space=f"Zt({k})", ours=its, thesis=THESIS["5.2"][f"Zt({k})"]))
    PETSc.Sys.Print("Table 5.3: deflation by number of subdomains (16/32/64), Jacobi scaling")
    Z1 = physics_vectors(pr.labels, comm)
    for nd in (16, 32, 64):
        parts = partition_points(pr.coordinates, nd, comm, method="kmeans")
        P, _ = meshless_space(pr, parts)
        Zdb = subdomain_vectors(parts, comm)
        spaces = {"Z1": Z1, "Zmms": P, "Zdb": Zdb}
        for name, Z in list(spaces.items()) + [("[Z1 Zmms]", None), ("[Z1 Zdb]", None)]:
            if Z is None:
                Z = mixed_vectors([Z1, P if "mms" in name else Zdb])
                its = defl(pr, Z, rtol)
                Z.destroy()
            else:
                its = defl(pr, Z, rtol)
            row(f"{name} ({nd})", its, THESIS["5.3"][name][nd])
            res.append(dict(table="5.3", space=name, subdomains=nd, ours=its, thesis=THESIS["5.3"][name][nd]))
        PETSc.Sys.Print("Table 5.4 / 5.5 at this number of subdomains")
        its = gmres(pr.A, pr.b, MultiscalePC(P=P), rtol)
        row(f"MsMBM ({nd})", its, THESIS["5.4"][nd])
        res.append(dict(table="5.4", subdomains=nd, ours=its, thesis=THESIS["5.4"][nd]))
        for name, Z in (("Z1", Z1), ("Zmms", P), ("Zdb", Zdb)):
            its = gmres(pr.A, pr.b, ADMMSPC(Z=Z, P=P, variant="decoupled"), rtol)
            row(f"D-ADMMS {name} ({nd})", its, THESIS["5.5"][name][nd])
            res.append(dict(table="5.5", space=name, subdomains=nd, ours=its, thesis=THESIS["5.5"][name][nd]))
        P.destroy()
        Zdb.destroy()
    Z1.destroy()
    pr.destroy()


def fracture_tables(res):
    pr = create_fractured_problem(100, 1e6, comm)
    rtol = 1e-9
    nf = pr.extra["n_fracture_cells"]
    PETSc.Sys.Print(f"\nFractured 100x100 + {nf} fracture cells (thesis: 277), GMRES rtol 1e-9")
    Zt = eigvecs(pr.A, 30)
    its = defl(pr, Zt, rtol)
    row("Zt(30)", its, 48)
    res.append(dict(table="5.6", space="Zt(30)", ours=its, thesis=48))
    Z1 = physics_vectors(pr.labels, comm)
    for ng in (16, 25, 100):
        parts = partition_points(pr.coordinates, ng, comm, method="lattice")
        Zg = subdomain_vectors(parts, comm)
        # fracture-based: fracture cells grouped by the grid subdomain they lie in
        flab = np.where(pr.labels >= 0, parts, -1)
        Zf = physics_vectors(flab, comm)
        Zdb = mixed_vectors([Zg, Zf])
        P, _ = meshless_space(pr, parts)
        for name, Z in (("Zmms", P), ("Zdb-f", Zf), ("Zdb-g", Zg), ("Zdb", Zdb)):
            its = defl(pr, Z, rtol)
            th = THESIS["5.6"].get(name, {}).get(f"{ng}g", "-")
            row(f"{name} ({ng}g)", its, th)
            res.append(dict(table="5.6", space=name, grid_parts=ng, ours=its, thesis=th))
        its = gmres(pr.A, pr.b, MultiscalePC(P=P), rtol)
        row(f"MsMBM ({ng}g)", its, THESIS["5.8"].get(ng, "-"))
        res.append(dict(table="5.8", grid_parts=ng, ours=its, thesis=THESIS["5.8"].get(ng)))
        for name, Z in (("Z1", Z1), ("Zmms", P), ("Zt(30)", Zt)):
            its = gmres(pr.A, pr.b, ADMMSPC(Z=Z, P=P, variant="decoupled"), rtol)
            th = THESIS["5.9"][name].get(ng, "-")
            row(f"D-ADMMS {name} ({ng}g)", its, th)
            res.append(dict(table="5.9", space=name, grid_parts=ng, ours=its, thesis=th))
        for Z in (Zg, Zf, Zdb, P):
            Z.destroy()
    Z1.destroy()
    Zt.destroy()
    pr.destroy()


def main():
    if comm.size > 1:
        raise SystemExit("thesis_tables.py is a serial study (Z_t needs the gathered matrix)")
    os.makedirs(OUT, exist_ok=True)
    res: list = []
    islands_tables(res)
    fracture_tables(res)
    with open(os.path.join(OUT, "thesis_tables.json"), "w") as fh:
        json.dump(res, fh, indent=1, default=str)


if __name__ == "__main__":
    main()
