"""The side-by-side comparison: every applicable method on each scene, error against run time.

For each scene the applicable methods are run over a sequence of refinements (the scene's ``n``
coarsened by powers of two; scenes with cell-wise data such as SPE10 at their own resolution):

* scalar permeability: corrected Brookshaw (4.28), Schwaiger (4.29), M-SPH (4.44), MMPFA Scheme III,
  TPFA, MPFA-O, FEM P1, P2 and RT0/DG0;
* tensor permeability: MMPFA Schemes II and III, TPFA (inconsistent for full tensors), MPFA-O, FEM;
* no exact solution (SPE10): every method is measured against a TPFA solve on the same cells, at the
  cell centres (:func:`.errors.difference_record`): ``l2_rel`` (``||u - u_TPFA|| / ||u_TPFA||``),
  ``l2_rel_4_81`` (Eq. (4.81), the L2 norm of the pointwise relative difference), ``max_rel`` (its
  maximum over the cells, the "maximum relative error" of Fig. 4.13) and ``max_diff_rel``
  (``max |u - u_TPFA| / max |u_TPFA|``);
* gmsh domains (the L-shape): M-SPH, Schwaiger and Scheme III on the mesh vertices, TPFA on its
  cells, FEM P1/P2 on the mesh; levels halve ``[domain] mesh_size``.

``results.json`` keeps one record per method and resolution (the run JSON keys plus ``label``,
``level``; every method is run once untimed at the coarsest level first, so no row pays for JIT
compilation or cache loading); ``report.md`` has the error-against-time table and the cost at which each method reaches
1e-2, 1e-3 and 1e-4 (log-log interpolation along its refinement path); the PNGs show error against run
time, convergence against unknowns, and the field of the finest meshless run.
"""

from __future__ import annotations

import copy
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..io import write_csv, write_json_atomic
from ..io.plots import plot_convergence, plot_error_vs_time, plot_particle_field
from .build import exact_solution_of
from .errors import difference_record
from .permeability import is_cellwise
from .runner import run_scene
from .scene import SceneError, load_scene, parse_scene, scene_dir

__all__ = ["run_comparison", "DEFAULT_SCENES", "methods_for", "cell_difference"]

#: the embedded default set (shipped in problems/scenes): (4.82), the anisotropic tensor, SPE10 layer 85,
#: and a gmsh L-shaped domain with its corner singularity
DEFAULT_SCENES = ("dirichlet_4_82", "aniso_2d", "spe10_layer85", "lshape_singular")
QUICK_SKIP = ("fem-rt",)


def methods_for(scene) -> list[str]:
    if scene.is_gmsh:
        return ["m-sph", "schwaiger", "mmpfa", "tpfa", "fem-p1", "fem-p2"]
    perm = scene.physics["permeability"]
    tensor = isinstance(perm, list)
    cellwise = is_cellwise(perm)
    refs = ["tpfa", "fem-p1", "fem-p2", "fem-rt"]
    try:
        from ..reference import mpfa  # noqa: F401

        if hasattr(mpfa, "assemble_mpfa"):
            refs.insert(1, "mpfa-o")
    except ImportError:  # pragma: no cover
        pass
    if cellwise:
        iso = ["m-sph-harmonic", "schwaiger"] if scene.dim == 2 and not _is_anisotropic_cells(scene) else []
        return ["tpfa"] + iso + ["mmpfa"] + [r for r in refs if r not in ("tpfa", "fem-p2", "fem-rt")]
    if tensor:
        return ["mmpfa", "mmpfa-scheme-ii"] + refs
    return ["brookshaw-corrected", "schwaiger", "m-sph", "mmpfa"] + refs


def _is_anisotropic_cells(scene) -> bool:
    from .permeability import cell_array

    a = cell_array(scene.physics["permeability"], scene)
    return a.ndim >= 2 and not np.allclose(a[..., 0], a[..., -1])


def _levels(scene, levels: int, quick: bool) -> list:
    if scene.is_gmsh:  # mesh sizes, coarse to fine
        ms = float(scene.domain.get("mesh_size", 0.1))
        out = [ms * 2 ** (levels - 1 - lev) for lev in range(levels)]
        return out[:2] if quick else out
    n = [int(k) for k in scene.particles["n"]]
    if is_cellwise(scene.physics["permeability"]):
        return [n]
    cells = scene.particles["layout"] == "cells"
    out = []
    for lev in range(levels - 1, -1, -1):
        f = 2 ** lev
        out.append([max(2, k // f) for k in n] if cells else [max(3, (k - 1) // f + 1) for k in n])
    return out[:2] if quick else out


def _threshold_costs(recs: list[dict], key: str = "l2_rel") -> dict[str, float | None]:
    """Cost to reach each tolerance: the cheapest of the runs that reach it and of the log-log
    interpolations between consecutive runs (by error) that bracket it; ``None`` if none reaches it."""
    out: dict[str, float | None] = {}
    pts = sorted(((r["error"][key], r["times"]["total"]) for r in recs
                  if r.get("error") and r["error"].get(key) is not None), key=lambda p: -p[0])
    for tol in (1e-2, 1e-3, 1e-4):
        costs = [t for e, t in pts if e <= tol]
        for (e0, t0), (e1, t1) in zip(pts, pts[1:]):
            if e0 >= tol >= e1 and e0 > 0 and e1 > 0 and e0 != e1 and t0 > 0 and t1 > 0:
                s = (math.log(tol) - math.log(e0)) / (math.log(e1) - math.log(e0))
                costs.append(math.exp(math.log(t0) + s * (math.log(t1) - math.log(t0))))
        out[f"{tol:.0e}"] = min(costs) if costs else None
    return out


def cell_difference(u: np.ndarray, ref: np.ndarray) -> dict[str, Any]:
    """Cell values ``u`` against a reference on the same (equal-volume) cells, where both are finite:
    :func:`.errors.difference_record` (``l2_rel``, ``l2_rel_4_81``, ``max_rel`` -- the "maximum
    relative error" of Fig. 4.13 --, ``max_diff_rel``, ``l2``, ``max_abs``).

    As in Fig. 4.13, the pointwise relative measures are taken wherever the reference is not zero
    (``zero_tol = 0``: the SPE10 pressures lie strictly inside the Dirichlet values 0 and 1 at the cell
    centres, the smallest being about h/2 next to the u = 0 side)."""
    from mpi4py import MPI

    ok = np.isfinite(u) & np.isfinite(ref)
    return difference_record(MPI.COMM_SELF, u, ref, np.ones(len(u)), ok, zero_tol=0.0)


def _gather_cells(comm, ids, vals, n_cells):
    ids = comm.allgather(np.asarray(ids))
    vals = comm.allgather(np.asarray(vals))
    out = np.full(n_cells, np.nan)
    for i, v in zip(ids, vals):
        out[i] = v
    return out


def run_comparison(scenes: list[str], out: str, levels: int | None = None, quick: bool = False) -> int:
    """Run the comparison; returns a process exit code."""
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    paths = scenes or [str(scene_dir() / f"{s}.toml") for s in DEFAULT_SCENES]
    outdir = Path(out)
    levels = levels or (2 if quick else 4)
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        tqdm = None
    jobs = []
    for p in paths:
        scene = load_scene(p)
        for lev, n in enumerate(_levels(scene, levels, quick)):
            for method in methods_for(scene):
                if quick and method in QUICK_SKIP:
                    continue
                jobs.append((scene, lev, n, method))
    bar = tqdm(total=len(jobs), desc="compare", disable=comm.rank != 0, file=sys.stderr) if tqdm else None
    records: list[dict[str, Any]] = []
    finest: dict[str, tuple] = {}
    refs: dict[tuple, np.ndarray] = {}
    for scene, lev, n, method in jobs:
        raw = copy.deepcopy(scene.raw)
        if scene.is_gmsh:
            raw["domain"]["mesh_size"] = n
        else:
            raw.setdefault("particles", {})["n"] = n
        raw.setdefault("method", {})["scheme"] = method
        if method.startswith("fem") or method in ("tpfa", "mpfa-o"):
            raw["solver"] = {}
        sc = parse_scene(raw, scene.path)
        if bar:
            bar.set_postfix_str(f"{scene.name} {method} n={n}")
        try:
            if lev == 0:  # warm-up (JIT, caches, first-touch memory): not timed
                run_scene(sc, comm)
            res = run_scene(sc, comm)
        except (SceneError, NotImplementedError, RuntimeError) as err:
            records.append({"scene": scene.name, "label": method, "failed": str(err), "n_dofs": 0})
            if bar:
                bar.update(1)
            continue
        rec = res.record
        if "solution" not in sc.exact and res.cell_ids is not None and not scene.is_gmsh:
            n_cells = int(np.prod(n))
            glob = _gather_cells(comm, res.cell_ids, res.cell_values, n_cells)
            key = (scene.name, lev)
            if method == "tpfa":
                refs[key] = glob
            ref = refs.get(key)
            if ref is not None:
                rec["error"] = {**cell_difference(glob, ref), "reference": "tpfa"}
        rec["label"] = method
        rec["level"] = lev
        rec["dim"] = sc.dim
        rec["scene_file"] = scene.path
        records.append(rec)
        if res.cloud is not None and res.solution is not None and res.cloud.dim == 2:
            finest[scene.name] = (res.cloud, res.solution, sc)
        if bar:
            bar.update(1)
    if bar:
        bar.close()
    for name, (cloud, uh, sc) in finest.items():
        ex = exact_solution_of(sc) if "solution" in sc.exact else None
        err = uh - ex.u(cloud.x[: cloud.n_owned]) if ex is not None else None
        plot_particle_field(str(outdir / f"{name}_field.png"), cloud, uh,
                            title=f"{name}: {sc.method['scheme']}", error=err)
    if comm.rank == 0:
        _write_report(outdir, records, comm.size)
    return 0


def _write_report(outdir: Path, records: list[dict], nranks: int) -> None:
    outdir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(outdir / "results.json", records)
    write_csv(outdir / "results.csv", [r for r in records if "failed" not in r])
    lines = ["# Side-by-side comparison: error against run time", "",
             f"Ranks: {nranks}. Errors (problems/errors.py) at each method's unknowns with their control "
             "volumes, Dirichlet unknowns left out: l2_rel = ||u_h - u|| / ||u|| (discrete L2), (4.81) = the "
             "thesis' pointwise relative norm ('-' where |u| comes near zero); against the exact solution, or "
             "against TPFA on the same cells where there is none (SPE10). Times in seconds; total = what the "
             "method costs (grid or cloud + coefficient + assemble + rhs + setup + solve).", ""]
    by_scene: dict[str, list[dict]] = {}
    for r in records:
        by_scene.setdefault(r["scene"], []).append(r)

    def fmt(v: Any) -> str:
        return "-" if v is None else f"{v:.3e}"

    for name, recs in by_scene.items():
        ok = [r for r in recs if "failed" not in r and "error" in r]
        positive = [r for r in ok if r["error"]["l2_rel"] > 0]
        plot_error_vs_time(str(outdir / f"{name}_error_vs_time.png"), positive, title=name)
        plot_convergence(str(outdir / f"{name}_convergence.png"), positive, title=name)
        lines += [f"## {name}", "", "| method | unknowns | l2_rel | (4.81) | max_abs | max_rel (vs TPFA) "
                  "| max diff / max ref (vs TPFA) | iterations | assemble | setup | solve | total |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in sorted(recs, key=lambda r: (r["label"], r["n_dofs"])):
            if "failed" in r:
                lines.append(f"| {r['label']} | - | failed: {r['failed'][:80]} | | | | | | | | | |")
                continue
            e = r.get("error", {})
            t = r["times"]
            lines.append(f"| {r['label']} | {r['n_dofs']} | {fmt(e.get('l2_rel'))} | {fmt(e.get('l2_rel_4_81'))} | "
                         f"{fmt(e.get('max_abs'))} | {fmt(e.get('max_rel'))} | {fmt(e.get('max_diff_rel'))} | "
                         f"{r['solver']['iterations']} | "
                         f"{t['assemble']:.3f} | {t['setup']:.3f} | {t['solve']:.3f} | {t['total']:.3f} |")
        lines += ["", "Cost in seconds (total) to reach a relative error (log-log interpolation along the "
                  "refinement path; '-' = not reached):", "",
                  "| method | 1e-2 | 1e-3 | 1e-4 | fitted order in h |", "|---|---|---|---|---|"]
        for method in sorted({r["label"] for r in ok}):
            mr = sorted([r for r in ok if r["label"] == method], key=lambda r: r["n_dofs"])
            c = _threshold_costs(mr)
            order = float("nan")
            if len(mr) >= 2 and all(r["error"]["l2_rel"] > 0 for r in mr):
                dim = int(mr[0]["dim"])
                h = np.array([r["n_dofs"] for r in mr], float) ** (-1.0 / dim)
                e = np.array([r["error"]["l2_rel"] for r in mr])
                order = float(np.polyfit(np.log(h), np.log(e), 1)[0])
            cells = [("-" if c[k] is None else f"{c[k]:.3g}") for k in ("1e-02", "1e-03", "1e-04")]
            lines.append(f"| {method} | " + " | ".join(cells) + f" | {order:.2f} |")
        lines += ["", f"![error vs time]({name}_error_vs_time.png) ![convergence]({name}_convergence.png)"
                  + (f" ![field]({name}_field.png)" if (outdir / f"{name}_field.png").exists() else ""), ""]
    (outdir / "report.md").write_text("\n".join(lines) + "\n")
    print(f"comparison written to {outdir.resolve()}/report.md ({len(records)} runs)")
