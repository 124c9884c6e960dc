"""Seeded mutations of a small Darcy scene and of the command line (issue 14), shared by the regular
test suite (tests/test_fuzz_darcy.py, through hypothesis) and the longer seeded run (run_darcy_fuzz.py).

A case is a scene table and the extra command-line arguments; :func:`run_case` runs it through
``python -m meshless_plugin run`` in this process and classifies the outcome: exit code, whether a
traceback or an internal error escaped, whether a refusal names a key, the time, and the record.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import os
import re
import time
from pathlib import Path
from typing import Any

BASE: dict[str, Any] = {
    "name": "fuzz",
    "domain": {"box": [[0.0, 1.0], [0.0, 1.0]]},
    "particles": {"n": [7, 7]},
    "exact": {"solution": "1 + x + 2*y"},
}

EXPRESSIONS = ["1 + x + 2*y", "x", "x*y", "x**2 + y**2", "sin(pi*x)*sinh(pi*y)", "exp(x)*y", "x/0", "1/x", "log(x)",
               "sqrt(x - 2)", "9**9**9", "x**1000", "x > 0.5", "Heaviside(x - 0.5)", "where(x > 0.5, 1.0, 2.0)",
               "foo(x)", "(", "x +", "abs(x - 0.5)", "1e308*1e308", "-1", "0", "1 + x*y", "x**x**x", "nan",
               "x if y else 1",
               "np.exp(-x)", "__import__('os')", "1e999", "2.5", "x ^ 2", "tan(pi*x)", "cosh(100*x)"]
NUMBERS = [0, 1, -1, 2, 0.5, 1.2, 1e-300, 1e300, float("nan"), float("inf"), -float("inf"), 2**40, 2**63 - 1, 3.7]
SIDES = ["xmin", "xmax", "ymin", "ymax", "zmin", "zmax", "left"]
SCHEMES = ["m-sph", "m-sph-harmonic", "schwaiger", "brookshaw", "brookshaw-corrected", "mmpfa", "mmpfa-scheme-i",
           "mmpfa-scheme-ii", "mmpfa-divergence", "tpfa", "mpfa-o", "fem-p1", "sph"]
PETSC = {"ksp_type": ["gmres", "cg", "bcgs", "preonly", "richardson", "nonesuch", 3],
         "pc_type": ["lu", "jacobi", "none", "ilu", "icc", "hypre", "bogus", "sor"],
         "ksp_rtol": [1e-10, 1e-3, 0.0, -1.0, "abc", 1.0], "ksp_max_it": [1, 0, -1, 50, 2000],
         "ksp_rtoll": [1e-8], "ksp_gmres_restart": [0, 5, "x"], "ksp_atol": [1e-50, -1.0]}

#: section, key -> candidate values (the fuzzers draw from these and from generated numbers)
MUTATIONS: dict[tuple[str | None, str], list[Any]] = {
    (None, "task"): ["solve", "operator", "simulate", 1],
    (None, "name"): ["a", 3, ""],
    ("domain", "box"): [[[0.0, 1.0], [0.0, 1.0]], [[0.0, 1.0]], [[0.0, 1.0], [0.0, 1.0], [0.0, 1.0]],
                        [[1.0, 0.0], [0.0, 1.0]], [[0.0, 1e-300], [0.0, 1.0]], [[0.0, 1e20], [0.0, 1e20]],
                        [[0.0, 2.0], [0.0, 1.0]], "box", [[0, 1], [0, "a"]]],
    ("domain", "gmsh"): ["nope.geo", "square.geo"],
    ("particles", "n"): [[7, 7], [2, 2], [3, 1000], [1, 7], [-3, 5], [2**40, 2**40], [2**20, 2**20], [7], [7, 7, 7],
                         [9, 5], [7.5, 7], "7", [30, 30]],
    ("particles", "layout"): ["grid", "perturbed", "cells", "vertices", "hex"],
    ("particles", "perturbation"): [0.0, 0.2, 0.49, 0.5, -0.1, "0.1"],
    ("particles", "seed"): [0, 1, -1, 2**70, 1.5],
    ("particles", "smoothing_factor"): [1.2, 0.001, 0.5, 0.5005, 1.001, 2.0, 4.0, 4.5, 1000.0, 1e300, -1.0, "1.2"],
    ("particles", "rotation"): [0.0, 30.0, 1e300],
    ("particles", "boundary_layer"): ["faces", "mirror", "ghost"],
    ("physics", "permeability"): EXPRESSIONS + NUMBERS + [[1.0, 2.0], [[1.0, 0.1], [0.1, 1.0]], [1.0],
                                                         [[1.0, 2.0], [3.0]], "spe10:85", "k.npy",
                                                         [[1.0, 5.0], [5.0, 1.0]]],
    ("physics", "source"): EXPRESSIONS + NUMBERS,
    ("exact", "solution"): EXPRESSIONS + ["series-4.82", "series-4.83", "series-9"],
    ("exact", "psi"): [[1.0, 0.0, 0.0, 0.0], [1.0]],
    ("boundary", "dirichlet"): ["all", [], ["xmin"], ["xmin", "ymax"], ["zmax"], ["left"], "none"],
    ("boundary", "neumann"): [[], ["xmax"], ["ymin", "ymax"], "all"],
    ("boundary", "dirichlet_value"): EXPRESSIONS[:8] + NUMBERS[:9],
    ("boundary", "neumann_value"): EXPRESSIONS[:8] + NUMBERS[:9],
    ("method", "scheme"): SCHEMES,
    ("method", "kernel"): ["cubic", "quintic", "wendland-c2", "gauss"],
    ("method", "gradient"): ["standard", "normalized-full", "normalized", "normalized-pair", "2.35"],
    ("method", "normalization"): ["trace-inverse", "inverse-trace", "x"],
    ("method", "gamma_star_fallback"): ["keep-nt", "thesis", "no"],
    ("method", "diagonal_part"): ["consistent", "thesis"],
    ("output", "vtu"): ["{tmp}/u.vtu", "{tmp}/u.txt", "{tmp}/afile/u.vtu", "{tmp}/" + "a" * 300 + ".vtu", "{tmp}"],
    ("output", "png"): ["{tmp}/u.png", "{tmp}/afile/u.png", "{tmp}/u.jpg"],
    ("unknown", "key"): [1],
    ("method", "schemes"): ["m-sph"],
}
#: keys whose mutation makes the data inconsistent with [exact] (the error against it then says nothing)
INCONSISTENT = {("physics", "source"), ("boundary", "dirichlet_value"), ("boundary", "neumann_value")}

MUTATION_KEYS = sorted(MUTATIONS, key=lambda k: (k[0] or "", k[1]))
CLI_EXTRA = [[], ["--max-memory", "1M"], ["--max-memory", "none"], ["--time-limit", "30"], ["--time-limit", "0.000001"]]

#: a refusal names a key, a particle, a cell or the file/argument it is about
NAMED = re.compile(r"\[(domain|particles|physics|exact|boundary|method|solver|output)\]|\btask\b|\bname\b|"
                   r"particle \d+|cell \d+|gmsh file|--json|--max-memory|scene '|unknown key|missing key|"
                   r"(dirichlet|neumann|source)(_values)? ")


def apply(mutations: list[tuple[tuple[str | None, str], Any]], solver: dict[str, Any] | None,
          tmp: Path) -> dict[str, Any]:
    """The base scene with ``mutations`` applied (``{tmp}`` in a value becomes the case's folder)."""
    d = copy.deepcopy(BASE)
    for (sec, key), value in mutations:
        if isinstance(value, str):
            value = value.replace("{tmp}", str(tmp))
        if sec is None:
            d[key] = value
        else:
            d.setdefault(sec, {})[key] = value
    if solver is not None:
        d["solver"] = dict(solver)
    return d


def run_case(table: dict[str, Any], extra: list[str], folder: Path, comm: Any = None) -> dict[str, Any]:
    """Run one case through the command line in this process; the outcome (collective under MPI)."""
    from mpi4py import MPI

    from meshless_plugin.cli.main import main
    from meshless_plugin.io import write_scene_toml

    comm = comm or MPI.COMM_WORLD
    scene = folder / "scene.toml"
    out = folder / "r.json"
    if comm.rank == 0:
        for p in folder.iterdir():
            if p.name not in ("afile",) and p.is_file():
                p.unlink()
        (folder / "afile").write_text("a file, not a folder")
        write_scene_toml(scene, table)
    comm.Barrier()
    log = os.environ.get("MESHLESS_FUZZ_LOG")
    if log:
        with open(f"{log}.{comm.rank}", "a") as fh:
            fh.write(json.dumps({"table": table, "extra": extra}, default=str) + "\n")
    err, std = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    escaped = None
    code = None
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
            code = main(["run", str(scene), "--json", str(out), "--quiet", *extra])
    except SystemExit as e:  # argparse
        code = e.code
    except BaseException as e:  # noqa: BLE001 - what the fuzzer looks for
        escaped = f"{type(e).__name__}: {e}"
    elapsed = comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
    comm.Barrier()
    text = comm.bcast(err.getvalue() if comm.rank == 0 else None)
    record = None
    if out.exists():
        try:
            record = json.loads(out.read_text(), parse_constant=lambda t: (_ for _ in ()).throw(ValueError(t)))
        except ValueError as e:
            record = {"_unparsable": str(e)}
    comm.Barrier()
    return {"code": code, "escaped": escaped, "stderr": text, "time": elapsed, "record": record,
            "traceback": escaped is not None or "Traceback" in text or code == 4,
            "names_key": bool(NAMED.search(text)) if code == 2 else None}


def table_key(table: dict[str, Any]) -> str:
    return json.dumps(table, sort_keys=True, default=str)
