r"""The full-tensor targets of Figs. 4.8-4.9: (4.86) and (4.87), 2D and 3D, every method.

The thesis reports the relative L2 error (4.81) of the new scheme (4.69)-(4.72) as 5.945e-4 for
the constant tensor (4.86) and 1.958e-2 for the heterogeneous field (4.87), next to MPFA-O, TPFA
and mimetic figures, without giving the exact solution, the resolution or the boundary data. Our
reading (docs/reports/readings.md): (4.86) with its entry (1,1) read as 200 (the printed tensor is
indefinite), the 2D cases are the leading 2x2 blocks, smooth manufactured solutions, Dirichlet data
on the whole boundary, the shipped scenes' resolutions (41^2 in 2D, 13^3 in 3D). Every method of
``compare`` for a tensor scene runs on the same scene; the meshless Scheme III (``mmpfa``) row is
checked against the thesis figure. Writes JSON and a markdown table::

    ./setup.sh -- python comparisons/darcy/tensor_targets.py [--out comparisons/out/darcy]
    ./setup.sh -- mpirun -n 2 python comparisons/darcy/tensor_targets.py
"""

from __future__ import annotations

import argparse
import copy
import json
from pathlib import Path

from mpi4py import MPI

from meshless_plugin.problems import load_scene, parse_scene, run_scene

#: scene -> (equation, thesis figure for the new scheme, Fig.)
TARGETS = {
    "aniso_4_86_2d": ("(4.86) 2D", 5.945e-4, "4.8"),
    "aniso_4_86": ("(4.86) 3D", 5.945e-4, "4.8"),
    "hetero_4_87_2d": ("(4.87) 2D", 1.958e-2, "4.9"),
    "hetero_4_87": ("(4.87) 3D", 1.958e-2, "4.9"),
}
METHODS = ("mmpfa", "mmpfa-scheme-ii", "mpfa-o", "tpfa", "fem-p1")


def run(scenes=tuple(TARGETS), methods=METHODS, n=None, comm=MPI.COMM_WORLD) -> list[dict]:
    out = []
    for name in scenes:
        base = load_scene(name)
        for method in methods:
            raw = copy.deepcopy(base.raw)
            raw["method"]["scheme"] = method
            if n is not None:
                raw["particles"]["n"] = [n] * base.dim
            if method != "mmpfa" and not method.startswith("mmpfa"):
                raw["solver"] = {}
            rec = run_scene(parse_scene(raw, base.path), comm).record
            eq, thesis, fig = TARGETS[name]
            out.append({"scene": name, "case": eq, "fig": fig, "method": method, "n_dofs": rec["n_dofs"],
                        "l2_rel_4_81": rec["error"]["l2_rel_4_81"], "thesis_new_scheme": thesis,
                        "converged": rec["solver"]["converged"], "time_total": rec["times"]["total"]})
    return out


def table(rows: list[dict]) -> str:
    lines = ["| case | method | unknowns | l2_rel (4.81) | thesis, new scheme | reached |",
             "|---|---|---:|---:|---:|---|"]
    for r in rows:
        met = r["l2_rel_4_81"] <= r["thesis_new_scheme"]
        reached = ("**yes**" if met else "**no**") if r["method"] == "mmpfa" else ""
        lines.append(f"| {r['case']} (Fig. {r['fig']}) | {r['method']} | {r['n_dofs']} | {r['l2_rel_4_81']:.3e} | "
                     f"{r['thesis_new_scheme']:.3e} | {reached} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", type=Path, default=Path("comparisons/out/darcy"))
    p.add_argument("--n", type=int, default=None, help="particles per side (default: the scenes')")
    p.add_argument("--scenes", nargs="*", default=list(TARGETS))
    args = p.parse_args(argv)
    comm = MPI.COMM_WORLD
    rows = run(args.scenes, n=args.n, comm=comm)
    if comm.rank == 0:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / f"tensor_targets_np{comm.size}.json").write_text(json.dumps(rows, indent=1))
        md = table(rows)
        (args.out / f"tensor_targets_np{comm.size}.md").write_text(md + "\n")
        print(md)
    missed = [r for r in rows if r["method"] == "mmpfa" and not r["l2_rel_4_81"] <= r["thesis_new_scheme"]]
    return 1 if missed else 0


if __name__ == "__main__":
    raise SystemExit(main())
