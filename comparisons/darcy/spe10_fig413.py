"""SPE10 against TPFA, Fig. 4.13 of the thesis: face particles against mirrored ghost cells.

For layer 85 (60 x 60 cells on the unit square) and the box I, J, K = 1:n (n^3 cells on the unit cube),
f = 0.5005, unit pressure drop in J, no flow elsewhere, every meshless scheme is solved with the
default cell layout (``boundary_layer = "faces"``) and with mirrored ghost cells (``"mirror"``), and
compared with TPFA on the same cells: ``max_rel`` (the maximum of the pointwise relative difference,
the thesis' "maximum relative error"), ``l2_rel_4_81`` (Eq. (4.81)), ``max_diff_rel`` and ``l2_rel``
(``||u - u_TPFA|| / ||u_TPFA||``; see :func:`meshless_plugin.problems.errors.difference_record`).
Writes ``spe10_fig413.json`` and
``.csv`` and prints a markdown table.

Usage (from the repository root)::

    ./setup.sh -- python comparisons/darcy/spe10_fig413.py --box 30 60 --out comparisons/out/darcy

``--box 0`` skips the 3D cases; ``--layer-cells`` and ``--layers`` make smaller 2D cases (tests).
"""

from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path
from typing import Any

import numpy as np
from mpi4py import MPI

from meshless_plugin.io import write_csv, write_json_atomic
from meshless_plugin.problems import parse_scene
from meshless_plugin.problems.compare import _gather_cells, cell_difference
from meshless_plugin.problems.runner import run_scene


def layer_scene(n: int) -> dict[str, Any]:
    return {"name": f"spe10_layer85_{n}x{n}", "domain": {"box": [[0.0, 1.0], [0.0, 1.0]]},
            "particles": {"layout": "cells", "n": [n, n], "smoothing_factor": 0.5005},
            "physics": {"permeability": f"spe10:box:1:{n}:1:{n}:85:85"},
            "boundary": {"dirichlet": ["ymin", "ymax"], "neumann": ["xmin", "xmax"],
                         "dirichlet_value": "where(y < 0.5, 1.0, 0.0)", "neumann_value": 0.0}}


def box_scene(n: int) -> dict[str, Any]:
    return {"name": f"spe10_box{n}", "domain": {"box": [[0.0, 1.0]] * 3},
            "particles": {"layout": "cells", "n": [n, n, n], "smoothing_factor": 0.5005},
            "physics": {"permeability": f"spe10:box:1:{n}:1:{n}:1:{n}"},
            "boundary": {"dirichlet": ["ymin", "ymax"], "neumann": ["xmin", "xmax", "zmin", "zmax"],
                         "dirichlet_value": "where(y < 0.5, 1.0, 0.0)", "neumann_value": 0.0}}


def solve_cells(raw: dict[str, Any], comm) -> tuple[np.ndarray, dict[str, Any]]:
    sc = parse_scene(copy.deepcopy(raw))
    res = run_scene(sc, comm)
    n_cells = int(np.prod(sc.particles["n"]))
    return _gather_cells(comm, res.cell_ids, res.cell_values, n_cells), res.record


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--box", type=int, nargs="*", default=[30], help="n of the n^3 boxes (0: none)")
    ap.add_argument("--layer-cells", type=int, default=60, help="cells per direction of layer 85")
    ap.add_argument("--layouts", nargs="*", default=["faces", "mirror"])
    ap.add_argument("--out", default="comparisons/out/darcy")
    args = ap.parse_args(argv)
    comm = MPI.COMM_WORLD
    cases = [(layer_scene(args.layer_cells), [("m-sph-harmonic", {}), ("mmpfa", {}), ("schwaiger", {})])]
    for n in args.box:
        if n > 0:
            cases.append((box_scene(n), [("mmpfa", {}), ("mmpfa", {"diagonal_part": "thesis"})]))
    rows = []
    for raw, methods in cases:
        ref, ref_rec = solve_cells({**raw, "method": {"scheme": "tpfa"}}, comm)
        for layout in args.layouts:
            for scheme, extra in methods:
                r = copy.deepcopy(raw)
                r["particles"]["boundary_layer"] = layout
                r["method"] = {"scheme": scheme, **extra}
                u, rec = solve_cells(r, comm)
                diff = cell_difference(u, ref)
                label = scheme + ("" if not extra else " (" + ", ".join(f"{k}={v}" for k, v in extra.items()) + ")")
                rows.append({"case": raw["name"], "layout": layout, "method": label, "unknowns": rec["n_dofs"],
                             "tpfa_unknowns": ref_rec["n_dofs"], **diff,
                             "iterations": rec["solver"]["iterations"], "converged": rec["solver"]["converged"],
                             "total_s": rec["times"]["total"]})
    if comm.rank == 0:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(out / "spe10_fig413.json", rows)
        write_csv(out / "spe10_fig413.csv", rows)
        print("| case | layout | method | unknowns | max_rel (thesis) | l2_rel_4_81 (4.81) | max_diff_rel | "
              "l2_rel (norm) | iterations | total s |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r['case']} | {r['layout']} | {r['method']} | {r['unknowns']} | {r['max_rel']:.2e} | "
                  f"{r['l2_rel_4_81']:.2e} | {r['max_diff_rel']:.2e} | {r['l2_rel']:.2e} | {r['iterations']}"
                  f"{'' if r['converged'] else ' (not converged)'} | "
                  f"{r['total_s']:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
