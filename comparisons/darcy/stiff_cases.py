"""Stiff and extreme cases for every method: monotonicity and maximum-principle diagnostics.

* Anisotropy: K = R(30 deg) diag(ratio, 1) R^T with ratio 1e2 and 1e3 on the unit square,
  ``-div(K grad u) = f``, f = 1 on the centre square [3/8, 5/8]^2, u = 0 on the boundary: the exact
  solution is >= 0 (discrete minimum principle: every negative nodal value is a violation).
  Meshless methods also on 10 % and 30 % perturbed clouds.
* Contrast: SPE10 layer 85, 60 x 60 cells (kx from 2e-3 to 2e4 mD: a 1e7 range across channels),
  unit pressure drop in J: the solution lies in [0, 1].

Reported per method and case: minimum (and maximum) of the solution, number of values outside the
admissible range (beyond 1e-8, the solver tolerance), and for the assembled matrices the share of non-Dirichlet rows
with the M-matrix sign pattern (positive diagonal, non-positive off-diagonals) and of rows that are
also weakly diagonally dominant. Writes CSV/JSON and a markdown table.

    ./setup.sh -- python comparisons/darcy/stiff_cases.py [--n 33]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from mpi4py import MPI

from meshless_plugin.io import write_csv
from meshless_plugin.problems import parse_scene, run_scene

SOURCE = "where((abs(x - 0.5) < 0.125) & (abs(y - 0.5) < 0.125), 1.0, 0.0)"


def rotated(ratio: float, deg: float = 30.0) -> list[list[float]]:
    t = np.deg2rad(deg)
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    K = R @ np.diag([ratio, 1.0]) @ R.T
    return [[float(K[0, 0]), float(K[0, 1])], [float(K[1, 0]), float(K[1, 1])]]


def sign_pattern(A, bc_rows=None) -> tuple[float, float]:
    ai, aj, av = A.getValuesCSR()
    r0 = A.getOwnershipRange()[0]
    rows = r0 + np.repeat(np.arange(len(ai) - 1), np.diff(ai))
    diag = np.zeros(len(ai) - 1)
    offpos = np.zeros(len(ai) - 1, bool)
    offsum = np.zeros(len(ai) - 1)
    isd = aj == rows
    np.add.at(diag, rows[isd] - r0, av[isd])
    np.logical_or.at(offpos, rows[~isd] - r0, av[~isd] > 1e-14 * np.abs(av).max())
    np.add.at(offsum, rows[~isd] - r0, np.abs(av[~isd]))
    keep = np.ones(len(diag), bool) if bc_rows is None else ~bc_rows
    keep &= offsum > 0
    comm = A.getComm().tompi4py()
    m = comm.allreduce(int(np.sum(keep & (diag > 0) & ~offpos)))
    dd = comm.allreduce(int(np.sum(keep & (diag > 0) & ~offpos & (diag >= offsum * (1 - 1e-12)))))
    tot = max(comm.allreduce(int(keep.sum())), 1)
    return m / tot, dd / tot


def matrix_of(scene_dict, method):
    """The assembled matrix of a method (None for FEM) and its BC row mask."""
    from meshless_plugin.operators import assemble_isotropic, assemble_mmpfa
    from meshless_plugin.problems.build import build_cloud
    from meshless_plugin.problems.permeability import permeability_at_particles

    sc = parse_scene(scene_dict)
    if method in ("tpfa", "mpfa-o"):
        from meshless_plugin.problems.reference_runner import (
            _bc,
            _permeability,
            reference_grid_shape,
        )
        from meshless_plugin.reference.grids import create_cartesian_grid

        grid = create_cartesian_grid(sc.domain["box"], reference_grid_shape(sc))
        K = _permeability(sc, grid.cell_centres)
        dirichlet, neumann = _bc(sc, None) if "solution" not in sc.exact else ({}, {})
        if method == "tpfa":
            from meshless_plugin.reference.tpfa import assemble_tpfa as asm
        else:
            from meshless_plugin.reference.mpfa import assemble_mpfa as asm
        A, b = asm(grid, K, dirichlet=dirichlet, neumann=neumann, comm=MPI.COMM_WORLD)
        b.destroy()
        return A, None
    if method.startswith("fem"):
        return None, None
    cloud = build_cloud(sc, MPI.COMM_WORLD)
    n = cloud.n_owned
    K = permeability_at_particles(sc, cloud)
    d = cloud.boundary_mask(sc.boundary["dirichlet"])[:n]
    nm = cloud.boundary_mask(sc.boundary["neumann"])[:n] & ~d if sc.boundary["neumann"] else None
    if method.startswith("mmpfa"):
        op = assemble_mmpfa(cloud, K, method, dirichlet=d, neumann=nm)
    else:
        Ks = K if K.ndim == 1 else K[:, 0, 0]
        op = assemble_isotropic(cloud, Ks, method, dirichlet=d, neumann=nm)
    return op.A, (op.row_kind != 0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=33, help="particles per direction (grid cells = n - 1)")
    ap.add_argument("--out", default="comparisons/out/darcy")
    args = ap.parse_args()
    comm = MPI.COMM_WORLD
    cases = []
    for ratio in (1e2, 1e3):
        for pert in (0.0, 0.1, 0.3):
            methods = ["mmpfa", "mmpfa-scheme-ii"] + (["tpfa", "mpfa-o", "fem-p1", "fem-p2"] if pert == 0 else [])
            part = {"layout": "perturbed" if pert else "grid", "n": [args.n, args.n], "smoothing_factor": 1.3}
            if pert:
                part.update(perturbation=pert, seed=1)
            cases.append((f"anisotropy {ratio:.0e}, 30 deg, perturbation {pert:.0%}", methods, {
                "name": "stiff", "domain": {"box": [[0, 1], [0, 1]]}, "particles": part,
                "physics": {"permeability": rotated(ratio), "source": SOURCE},
                "boundary": {"dirichlet": "all", "dirichlet_value": 0.0}}, (0.0, np.inf)))
    cases.append(("SPE10 layer 85 60x60 (1e7 range)",
                  ["m-sph-harmonic", "m-sph", "schwaiger", "mmpfa", "tpfa", "mpfa-o", "fem-p1"], {
                      "name": "stiff_spe10", "domain": {"box": [[0, 1], [0, 1]]},
                      "particles": {"layout": "cells", "n": [60, 60], "smoothing_factor": 0.5005},
                      "physics": {"permeability": "spe10:box:1:60:1:60:85:85"},
                      "boundary": {"dirichlet": ["ymin", "ymax"], "neumann": ["xmin", "xmax"],
                                   "dirichlet_value": "where(y < 0.5, 1.0, 0.0)", "neumann_value": 0.0}},
                  (0.0, 1.0)))
    records = []
    for label, methods, base, (lo, hi) in cases:
        for method in methods:
            d = json.loads(json.dumps(base))
            d["method"] = {"scheme": method}
            if method in ("tpfa", "mpfa-o") or method.startswith("fem"):
                d["particles"] = {**d["particles"]}
            try:
                res = run_scene(parse_scene(d), comm)
            except (ValueError, RuntimeError) as err:
                records.append({"case": label, "method": method, "failed": str(err)[:200]})
                continue
            rec, u = res.record, np.asarray(res.solution)
            umin = comm.allreduce(float(u.min()) if len(u) else np.inf, op=MPI.MIN)
            umax = comm.allreduce(float(u.max()) if len(u) else -np.inf, op=MPI.MAX)
            viol = comm.allreduce(int(np.sum((u < lo - 1e-8) | (u > hi + 1e-8))))  # beyond the solver tolerance
            A, bc = matrix_of(d, method)
            mm, dd = sign_pattern(A, bc) if A is not None else (float("nan"), float("nan"))
            if A is not None:
                A.destroy()
            r = {"case": label, "method": method, "n_dofs": rec["n_dofs"], "min": umin, "max": umax,
                 "violations": viol, "m_matrix_rows": mm, "m_matrix_dd_rows": dd,
                 "iterations": rec["solver"]["iterations"], "converged": rec["solver"]["converged"]}
            records.append(r)
            if comm.rank == 0:
                print(f"{label:45s} {method:16s} min {umin: .3e} max {umax: .3e} violations {viol:5d} "
                      f"M-pattern {mm:6.1%} (+dd {dd:6.1%})")
    if comm.rank == 0:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "stiff_cases.json").write_text(json.dumps(records, indent=1))
        write_csv(out / "stiff_cases.csv", records)
        lines = ["| case | method | unknowns | min u | max u | violations | M-pattern rows | + diag. dominant |",
                 "|---|---|---|---|---|---|---|---|"]
        for r in records:
            if "failed" in r:
                lines.append(f"| {r['case']} | {r['method']} | failed: {r['failed'][:60]} | | | | | |")
                continue
            lines.append(f"| {r['case']} | {r['method']} | {r['n_dofs']} | {r['min']:.2e} | {r['max']:.3f} | "
                         f"{r['violations']} | {r['m_matrix_rows']:.1%} | {r['m_matrix_dd_rows']:.1%} |")
        (out / "stiff_cases.md").write_text("\n".join(lines) + "\n")
        print(f"wrote {out}/stiff_cases.md")


if __name__ == "__main__":
    main()
