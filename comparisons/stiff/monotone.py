r"""The monotone meshless scheme (``mmpfa-monotone``) beside Scheme III, TPFA, MPFA-O and FEM Q1 (issue 13).

Part ``principle``: q = 0, anisotropy ``a`` (1e2, 1e3, 1e4) rotated 30 degrees, Dirichlet data
``1 if x + 0.3 y < 0.5 else 0`` on the whole boundary (in [0, 1]); the number of unknowns outside
[0, 1], the worst overshoot, the M-matrix row fraction and the assembly time. Meshless schemes on a
lattice and on a 20 %-perturbed cloud of ``n^2`` particles, the references on ``(n-1)^2`` cells.

Part ``convergence``: the smooth full-tensor cases (4.86) (constant tensor, ``exp(x) sin(y) + 1``) and
(4.87) (variable tensor, ``sin(x) exp(y) + 2``): discrete relative L2 error at the unknowns (Dirichlet
unknowns left out), fitted order between resolutions, total time. Meshless: lattice and perturbed.

::

    ./setup.sh -- python comparisons/stiff/monotone.py [--part principle|convergence|both] [--n 41] [--ns 21 41 81]

Prints Markdown tables and the machine load (``uptime``) at the start and the end.
"""

from __future__ import annotations

import argparse
import subprocess
import time

import numpy as np
from mpi4py import MPI

from meshless_plugin.cloud import create_box_cloud
from meshless_plugin.operators import LinearProblem, data_range_diagnostics, matrix_diagnostics
from meshless_plugin.operators.monotone import certify_rows
from meshless_plugin.problems import parse_scene
from meshless_plugin.problems.exact import expression_function, expression_solution
from meshless_plugin.problems.runner import run_scene

COMM = MPI.COMM_SELF
LU = {"ksp_type": "preonly", "pc_type": "lu"}
STEP = "np.where(x + 0.3 * y < 0.5, 1.0, 0.0)"
CASES = {"4.86": ([[200.0, 50.0], [50.0, 200.0]], "np.exp(x) * np.sin(y) + 1"),
         "4.87": ([["10 + (x+2)**2 + y**2", "2 + 2*np.sin(x*y)"], ["2 + 2*np.sin(x*y)", "2"]],
                  "np.sin(x) * np.exp(y) + 2")}


def rotated(a: float, degrees: float = 30.0) -> np.ndarray:
    c, s = np.cos(np.deg2rad(degrees)), np.sin(np.deg2rad(degrees))
    R = np.array([[c, -s], [s, c]])
    return R @ np.diag([a, 1.0]) @ R.T


def tensor_at(perm, x: np.ndarray) -> np.ndarray:
    out = np.empty((len(x), 2, 2))
    for i in range(2):
        for j in range(2):
            v = perm[i][j]
            f = expression_function(v, "permeability", 2) if isinstance(v, str) else (lambda y, v=v: v)
            out[:, i, j] = np.broadcast_to(np.asarray(f(x), float), (len(x),))
    return out


def meshless(n, pert, perm, g, q=0.0, scheme="mmpfa-monotone"):
    """(cloud, solution, operator record) of a meshless solve on the unit square, Dirichlet everywhere."""
    cloud = create_box_cloud([[0, 1], [0, 1]], [n, n], smoothing_factor=1.3, perturbation=pert, seed=1, comm=COMM,
                             kernel_support=8.0)
    t0 = time.perf_counter()
    p = LinearProblem(cloud, tensor_at(perm, cloud.x), scheme=scheme, dirichlet="all", dirichlet_values=g,
                      source=q, petsc_options=LU)
    u = p.solve(as_function=False)
    t = time.perf_counter() - t0
    op = p.operator
    info = {"time": t, "assemble": p.times["assemble"], "kind": np.asarray(op.row_kind),
            **matrix_diagnostics(op.A, np.asarray(op.row_kind) == 1)}
    if scheme == "mmpfa-monotone":
        info.update(widened=op.n_widened, inconsistent=op.n_inconsistent,
                    certificate=certify_rows(op.A, op.row_kind)["ok"])
    else:
        info.update(repaired=op.n_repaired)
    p.destroy()
    return cloud, u, info


def reference(scheme, n, perm, solution=None, dirichlet_value=None, source=None):
    sc = {"name": "stiff", "task": "solve", "domain": {"box": [[0.0, 1.0], [0.0, 1.0]]},
          "particles": {"layout": "grid", "n": [n, n], "smoothing_factor": 1.3},
          "physics": {"permeability": perm}, "boundary": {"dirichlet": "all"}, "method": {"scheme": scheme},
          "solver": LU}
    if solution:
        sc["exact"] = {"solution": solution}
    if dirichlet_value is not None:
        sc["boundary"]["dirichlet_value"] = dirichlet_value
    if source is not None:
        sc["physics"]["source"] = source
    return run_scene(parse_scene(sc), COMM).record


def principle(n: int) -> None:
    print(f"\n### q = 0, anisotropy rotated 30 degrees, data in [0, 1], n = {n}\n")
    print("| anisotropy | scheme | cloud | outside [0,1] | worst overshoot | M-matrix rows | rows widened / "
          "repaired | inconsistent rows | certificate | time (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    g = expression_function(STEP, "g", 2)
    for a in (1e2, 1e3, 1e4):
        K = rotated(a).tolist()
        for scheme in ("mmpfa-monotone", "mmpfa"):
            for pert in (0.0, 0.2):
                cloud, u, info = meshless(n, pert, K, g, scheme=scheme)
                r = data_range_diagnostics(COMM, u, g(cloud.x))
                print(f"| {a:.0e} | {scheme} | {'perturbed 20%' if pert else 'lattice'} | {r['n_outside_data_range']} "
                      f"| {r['worst_overshoot']:.2e} | {info['m_matrix_row_fraction']:.3f} | "
                      f"{info.get('widened', info.get('repaired'))} | {info.get('inconsistent', '-')} | "
                      f"{info.get('certificate', '-')} | {info['time']:.2f} |", flush=True)
        for scheme in ("tpfa", "mpfa-o", "fem-q1"):
            rec = reference(scheme, n, K, dirichlet_value=STEP, source=0.0)
            d = rec["diagnostics"]
            mm = d.get("m_matrix_row_fraction")
            print(f"| {a:.0e} | {scheme} | {n - 1}^2 cells | {d['n_outside_data_range']} | {d['worst_overshoot']:.2e} "
                  f"| {'-' if mm is None else f'{mm:.3f}'} | - | - | - | {rec['times']['total']:.2f} |", flush=True)


def convergence(ns) -> None:
    print("\n### smooth full-tensor cases: relative L2 error (order)\n")
    print("| case | scheme | cloud | " + " | ".join(f"n = {n}" for n in ns) + " | time at the largest (s) |")
    print("|---|---|---|" + "---|" * len(ns) + "---|")
    for case, (perm, sol) in CASES.items():
        ex = expression_solution(sol, 2, mobility=perm)
        rows = [(s, p) for s in ("mmpfa-monotone", "mmpfa") for p in (0.0, 0.2)]
        for scheme, pert in rows:
            errs, t = [], 0.0
            for n in ns:
                cloud, u, info = meshless(n, pert, perm, ex.u, q=ex.source, scheme=scheme)
                m = info["kind"] == 0
                x, V = cloud.x[: cloud.n_owned], cloud.volume[: cloud.n_owned]
                ue = ex.u(x)
                errs.append(np.sqrt(np.sum((u - ue)[m] ** 2 * V[m]) / np.sum(ue[m] ** 2 * V[m])))
                t = info["time"]
            print(f"| ({case}) | {scheme} | {'perturbed 20%' if pert else 'lattice'} | {_cells(errs, ns)} | {t:.2f} |",
                  flush=True)
        for scheme in ("mpfa-o", "fem-q1"):
            errs = []
            for n in ns:
                rec = reference(scheme, n, perm, solution=sol)
                errs.append(rec["error"]["l2_rel"])
            print(f"| ({case}) | {scheme} | cells | {_cells(errs, ns)} | {rec['times']['total']:.2f} |", flush=True)


def _cells(errs, ns) -> str:
    out = [f"{errs[0]:.2e}"]
    for k in range(1, len(errs)):
        o = np.log(errs[k - 1] / errs[k]) / np.log((ns[k] - 1) / (ns[k - 1] - 1))
        out.append(f"{errs[k]:.2e} ({o:.2f})")
    return " | ".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=("principle", "convergence", "both"), default="both")
    ap.add_argument("--n", type=int, default=41)
    ap.add_argument("--ns", type=int, nargs="+", default=[21, 41, 81])
    args = ap.parse_args()
    print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    if args.part in ("principle", "both"):
        principle(args.n)
    if args.part in ("convergence", "both"):
        convergence(args.ns)
    print("\nuptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())


if __name__ == "__main__":
    main()
