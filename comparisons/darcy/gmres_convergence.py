"""GMRES convergence on SPE10 for TPFA, M-SPH and Schwaiger, without preconditioner and with ILU
(the study of Figs. 4.14-4.15 of the thesis).

The 2D case is layer 85, cells I, J = 1:60 on the unit square; the 3D case the box I, J, K = 1:n
(``--n3d``, default 20: the 60^3 box takes minutes without a preconditioner). Unit pressure drop in
J, no flow elsewhere; particles at the cell centres plus boundary faces (``layout = "cells"``,
f = 0.5005: the same five/seven-point pattern as TPFA). For each matrix: GMRES(restart) to
``--rtol``, residual history, iterations, time; ILU(0) via PETSc. Writes CSV/JSON and the PNGs
``gmres_2d.png``, ``gmres_3d.png``.

    ./setup.sh -- python comparisons/darcy/gmres_convergence.py [--n3d 20] [--maxit 3000]
"""

from __future__ import annotations

import argparse
import copy
import json
import time
from pathlib import Path

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from meshless_plugin.io import write_csv
from meshless_plugin.operators import assemble_isotropic, assemble_mmpfa, create_vector
from meshless_plugin.problems import load_scene, parse_scene
from meshless_plugin.problems.build import build_cloud
from meshless_plugin.problems.permeability import permeability_at_particles

DIRICHLET_DIAGONAL: float | str = "auto"


def meshless_system(scene, scheme):
    cloud = build_cloud(scene, MPI.COMM_WORLD)
    n = cloud.n_owned
    K = permeability_at_particles(scene, cloud)
    d = cloud.boundary_mask(["ymin", "ymax"])[:n]
    nm = cloud.boundary_mask()[:n] & ~d
    if K.ndim == 3 and scheme != "tpfa":
        op = assemble_mmpfa(cloud, K, "mmpfa" if scheme == "m-sph" else "mmpfa-scheme-ii", dirichlet=d, neumann=nm,
                            dirichlet_diagonal=DIRICHLET_DIAGONAL)
    else:
        op = assemble_isotropic(cloud, K if K.ndim == 1 else K[:, 0, 0],
                                "m-sph-harmonic" if scheme == "m-sph" else scheme, dirichlet=d, neumann=nm,
                                dirichlet_diagonal=DIRICHLET_DIAGONAL)
    y = cloud.x[:n, 1]
    rhs = np.where(d, np.where(y < 0.5, 1.0, 0.0) * op.dirichlet_scale, 0.0)
    return op.A, create_vector(cloud.comm, rhs, cloud.n_global)


def tpfa_system(scene):
    from meshless_plugin.problems.permeability import cell_array
    from meshless_plugin.reference.grids import create_cartesian_grid
    from meshless_plugin.reference.tpfa import assemble_tpfa

    grid = create_cartesian_grid(scene.domain["box"], scene.particles["n"])
    K = cell_array(scene.physics["permeability"], scene)
    return assemble_tpfa(grid, K, dirichlet={"ymin": 1.0, "ymax": 0.0}, comm=MPI.COMM_WORLD)


def run(A, b, pc, rtol, maxit, restart):
    ksp = PETSc.KSP().create(A.getComm())
    ksp.setOperators(A)
    ksp.setType("gmres")
    ksp.setGMRESRestart(restart)
    ksp.getPC().setType(pc)
    ksp.setTolerances(rtol=rtol, atol=1e-50, max_it=maxit)
    ksp.setConvergenceHistory(length=maxit + 1)
    ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
    x = A.createVecRight()
    t = time.perf_counter()
    ksp.solve(b, x)
    t = time.perf_counter() - t
    hist = np.array(ksp.getConvergenceHistory())
    out = {"iterations": ksp.getIterationNumber(), "reason": int(ksp.getConvergedReason()), "time": t,
           "history": (hist / hist[0]).tolist() if len(hist) else []}
    ksp.destroy()
    x.destroy()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n3d", type=int, default=20)
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--maxit", type=int, default=3000)
    ap.add_argument("--restart", type=int, nargs="+", default=[30, 200])
    ap.add_argument("--out", default="comparisons/out/darcy")
    ap.add_argument("--dirichlet-diagonal", default="auto",
                    help="'auto' (Dirichlet rows scaled to the mean diagonal) or a number (1: identity rows)")
    args = ap.parse_args()
    global DIRICHLET_DIAGONAL
    dd = args.dirichlet_diagonal
    DIRICHLET_DIAGONAL = dd if dd == "auto" else float(dd)
    out = Path(args.out)
    comm = MPI.COMM_WORLD
    base = load_scene("spe10_layer85_60x60")
    raw3 = copy.deepcopy(load_scene("spe10_box60").raw)
    raw3["particles"]["n"] = [args.n3d] * 3
    raw3["particles"]["smoothing_factor"] = 0.5005
    raw3["physics"]["permeability"] = f"spe10:box:1:{args.n3d}:1:{args.n3d}:1:{args.n3d}"
    cases = {"2d": base, "3d": parse_scene(raw3, base.path)}
    records = []
    for case, scene in cases.items():
        for scheme in ("tpfa", "m-sph", "schwaiger"):
            A, b = tpfa_system(scene) if scheme == "tpfa" else meshless_system(scene, scheme)
            for pc in ("none", "ilu"):
                pc_use = "bjacobi" if (comm.size > 1 and pc == "ilu") else pc  # ILU(0) per block in parallel
                for restart in args.restart:
                    r = run(A, b, pc_use, args.rtol, args.maxit, restart)
                    r.update({"case": case, "scheme": scheme, "pc": pc_use, "restart": restart, "n": A.getSize()[0]})
                    records.append(r)
                    if comm.rank == 0:
                        print(f"{case} {scheme:10s} pc={pc_use:7s} GMRES({restart:3d}) n={r['n']:7d} iterations "
                              f"{r['iterations']:5d} reason {r['reason']:3d} time {r['time']:.3f} s")
            A.destroy()
            b.destroy()
    if comm.rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        (out / "gmres_convergence.json").write_text(json.dumps(records, indent=1))
        write_csv(out / "gmres_convergence.csv", [{k: v for k, v in r.items() if k != "history"} for r in records])
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        for case in cases:
            fig, ax = plt.subplots(figsize=(6.4, 4.6))
            styles = {"tpfa": "-", "m-sph": "--", "schwaiger": ":"}
            combos = sorted({(r["pc"], r["restart"]) for r in records})
            colours = {c: f"C{i}" for i, c in enumerate(combos)}
            for r in records:
                if r["case"] == case:
                    ax.semilogy(r["history"], styles[r["scheme"]], color=colours[(r["pc"], r["restart"])],
                                label=f"{r['scheme']}, {r['pc']}, GMRES({r['restart']})")
            ax.set_xlabel("GMRES iteration")
            ax.set_ylabel("relative residual")
            ax.set_title(f"SPE10 {case}: GMRES (cf. Figs. 4.14-4.15)")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
            fig.tight_layout()
            fig.savefig(out / f"gmres_{case}.png", dpi=110)
            plt.close(fig)
        print(f"wrote {out}/gmres_convergence.json, gmres_2d.png, gmres_3d.png")


if __name__ == "__main__":
    main()
