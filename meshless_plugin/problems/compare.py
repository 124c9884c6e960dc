"""The side-by-side comparison: every applicable method on each scene, error against run time, and a
verdict per problem (which method reaches 1e-2, 1e-3, 1e-4 in the least time).

For each scene the applicable methods (:func:`methods_for`, labels in :data:`METHOD_LABELS`) are run
over a refinement path (:func:`levels_for`): in 2D lattices up to 513 x 513 nodes (2.6e5 unknowns), in
3D up to 49^3 (1.2e5), gmsh domains down to ``mesh_size`` 0.0025 (2.8e5 vertices on the L-shape);
``quick`` keeps the old small sizes (the scene's ``n`` and ``n/2``). Scenes with cell-wise data (SPE10)
run at their own resolution against TPFA on the same cells (:func:`.errors.difference_record`).

Fair timing: every method solves with the same stated KSP, PC and tolerance (:data:`COMMON_SOLVER`;
the saddle-point RT0/DG0 system with its own, stated in the report), its total holds the same timed
steps (grid or cloud, coefficient, assemble, rhs, setup, solve -- never the exact solution or the error
evaluation), each run is repeated (``repeats`` times where it is small, see :data:`REPEAT_BELOW`) and the
minimum and median totals kept. Every method is run once untimed at the coarsest level first (JIT,
caches). A method stops refining when its next level is predicted to take longer than ``budget``
seconds (the report says where).

``results.json`` holds one record per method and resolution, every record of a scene with the same
keys (``None`` where a metric does not apply); ``report.md`` opens with the verdict table.
"""

from __future__ import annotations

import copy
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..io import atomic_write, write_csv, write_json_atomic
from ..io.plots import plot_convergence, plot_error_vs_time, plot_particle_field
from ..operators import DEFAULT_PETSC_OPTIONS
from .build import exact_solution_of
from .errors import difference_record
from .permeability import is_cellwise
from .runner import run_scene
from .scene import SceneError, load_scene, parse_scene, scene_dir

__all__ = ["run_comparison", "DEFAULT_SCENES", "METHOD_LABELS", "COMMON_SOLVER", "methods_for", "levels_for",
           "cell_difference", "verdict"]

#: the default set (shipped in problems/scenes): Poisson with a source, the full tensor (4.86), the
#: heterogeneous tensor (4.87) in 2D and 3D, SPE10 layer 85 on 60 x 60 cells as in Fig. 4.13 (the mirror
#: reading, one unknown per cell as TPFA, and the face layout beside it) and the gmsh L-shape
DEFAULT_SCENES = ("poisson_source_2d", "aniso_4_86_2d", "hetero_4_87_2d", "hetero_4_87",
                  "spe10_layer85_60x60_mirror", "spe10_layer85_60x60", "lshape_singular")
QUICK_SKIP = ("fem-rt",)

#: what each label is
METHOD_LABELS = {
    "brookshaw-corrected": "meshless: corrected Brookshaw Laplacian (4.28), scalar K",
    "schwaiger": "meshless: Schwaiger's Laplacian (4.29), scalar K",
    "m-sph": "meshless: M-SPH (4.44), scalar K",
    "m-sph-harmonic": "meshless: M-SPH (4.44) with harmonic means of K, scalar K",
    "mmpfa": "meshless: MMPFA Scheme III (tensor K)",
    "mmpfa-scheme-ii": "meshless: MMPFA Scheme II (tensor K)",
    "tpfa": "finite volume: two-point flux (cell centres; inconsistent for full tensors)",
    "mpfa-o": "finite volume: MPFA-O (cell centres)",
    "fem-p1": "FEM: P1 on right-diagonal triangles (tetrahedra in 3D)",
    "fem-q1": "FEM: Q1 on quadrilaterals (hexahedra in 3D)",
    "fem-p2": "FEM: P2 on right-diagonal triangles (tetrahedra in 3D)",
    "fem-q2": "FEM: Q2 on quadrilaterals (hexahedra in 3D)",
    "fem-rt": "FEM mixed: RT0/DG0 on quadrilaterals (RTCF1), pressure at cell centres",
}
MESHLESS = ("brookshaw-corrected", "schwaiger", "m-sph", "m-sph-harmonic", "mmpfa", "mmpfa-scheme-ii")

#: the one solver of every method: GMRES(200) with BoomerAMG, relative tolerance 1e-10
#: (the package default, operators.DEFAULT_PETSC_OPTIONS); RT0/DG0 (a saddle point) keeps its own
COMMON_SOLVER = dict(DEFAULT_PETSC_OPTIONS)
#: runs with fewer unknowns than this are repeated ``repeats`` times (min and median kept)
REPEAT_BELOW = 20000


def methods_for(scene) -> list[str]:
    """The methods that apply to a scene, meshless first."""
    if scene.is_gmsh:
        return ["m-sph", "schwaiger", "mmpfa", "tpfa", "fem-p1", "fem-p2"]
    perm = scene.physics["permeability"]
    tensor = isinstance(perm, list)
    cellwise = is_cellwise(perm)
    refs = ["tpfa", "mpfa-o", "fem-p1", "fem-q1", "fem-p2", "fem-rt"]
    if cellwise:
        iso = ["m-sph-harmonic", "schwaiger"] if scene.dim == 2 and not _is_anisotropic_cells(scene) else []
        return ["tpfa"] + iso + ["mmpfa", "mpfa-o", "fem-q1"]
    if tensor:
        return ["mmpfa", "mmpfa-scheme-ii"] + refs
    return ["brookshaw-corrected", "schwaiger", "m-sph", "mmpfa"] + refs


def _is_anisotropic_cells(scene) -> bool:
    from .permeability import cell_array

    a = cell_array(scene.physics["permeability"], scene)
    return a.ndim >= 2 and not np.allclose(a[..., 0], a[..., -1])


#: refinement paths at scale: nodes per side (lattice layouts), cells per side ("cells"), gmsh mesh sizes
PATH_2D = (17, 33, 65, 129, 257, 513)
PATH_3D = (9, 17, 25, 33, 49)
PATH_GMSH = (0.1, 0.05, 0.025, 0.0125, 0.00625, 0.0025)


def levels_for(scene, levels: int | None = None, quick: bool = False) -> list:
    """The refinement path of a scene, coarse to fine: ``n`` per direction (or gmsh mesh sizes).

    At scale (default) the paths :data:`PATH_2D`, :data:`PATH_3D`, :data:`PATH_GMSH` (the last
    ``levels`` of them if given); ``quick``: the scene's own ``n`` and ``n`` halved (today's small sizes).
    Scenes with cell-wise data (SPE10) have one level, their own grid."""
    if not scene.is_gmsh and is_cellwise(scene.physics["permeability"]):
        return [[int(k) for k in scene.particles["n"]]]
    if quick:
        if scene.is_gmsh:
            ms = float(scene.domain.get("mesh_size", 0.1))
            return [2 * ms, ms]
        n = [int(k) for k in scene.particles["n"]]
        cells = scene.particles["layout"] == "cells"
        return [[max(2, k // 2) for k in n] if cells else [max(3, (k - 1) // 2 + 1) for k in n], n]
    if scene.is_gmsh:
        out: list = list(PATH_GMSH)
    else:
        dim = scene.dim
        box = np.asarray(scene.domain["box"], float)
        ext = box[:, 1] - box[:, 0]
        cells = scene.particles["layout"] == "cells"
        out = []
        for k in (PATH_2D if dim == 2 else PATH_3D):
            per = [max(3, int(round((k - 1) * e / ext.max())) + 1) for e in ext]  # equal spacing
            out.append([p - 1 for p in per] if cells else per)
    return out[-levels:] if levels else out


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


def _variant(scene, n, method):
    """The scene at resolution ``n`` solved by ``method`` with the common solver."""
    raw = copy.deepcopy(scene.raw)
    if scene.is_gmsh:
        raw["domain"]["mesh_size"] = n
    else:
        raw.setdefault("particles", {})["n"] = n
    raw.setdefault("method", {})["scheme"] = method
    raw["solver"] = {} if method == "fem-rt" else dict(COMMON_SOLVER)
    return parse_scene(raw, scene.path)


def _unknowns_estimate(scene, n) -> float:
    if scene.is_gmsh:
        return 1.0 / float(n) ** scene.dim  # proportional to the vertices (the ratio is what is used)
    return float(np.prod(n))


def _timed_runs(sc, comm, repeats: int):
    """Run a scene ``repeats`` times: the result of the cheapest run, and every run's total."""
    best, totals = None, []
    for _ in range(repeats):
        res = run_scene(sc, comm)
        totals.append(res.record["times"]["total"])
        if best is None or totals[-1] < best.record["times"]["total"]:
            best = res
    return best, totals


def run_comparison(scenes: list[str], out: str, levels: int | None = None, quick: bool = False,
                   repeats: int = 3, budget: float = 25.0) -> int:
    """Run the comparison and write the report; returns a process exit code.

    Parameters
    ----------
    scenes : list of str
        Scene files (default: :data:`DEFAULT_SCENES`).
    out : str
        Output folder.
    levels : int, optional
        Keep only the finest ``levels`` of each refinement path.
    quick : bool
        Small sizes (the scene's ``n`` and ``n / 2``): a smoke run.
    repeats : int
        Timed runs of every resolution below :data:`REPEAT_BELOW` unknowns (min and median kept).
    budget : float
        A method stops refining when its next level is predicted (from the last level's time, scaled
        by the growth in unknowns) to take more than ``budget`` seconds.
    """
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    paths = scenes or [str(scene_dir() / f"{s}.toml") for s in DEFAULT_SCENES]
    outdir = Path(out)
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        tqdm = None
    jobs = []
    for p in paths:
        scene = load_scene(p)
        for lev, n in enumerate(levels_for(scene, levels, quick)):
            for method in methods_for(scene):
                if quick and method in QUICK_SKIP:
                    continue
                jobs.append((scene, lev, n, method))
    bar = tqdm(total=len(jobs), desc="compare", disable=comm.rank != 0, file=sys.stderr) if tqdm else None
    records: list[dict[str, Any]] = []
    skipped: list[dict[str, Any]] = []
    finest: dict[str, tuple] = {}
    refs: dict[tuple, np.ndarray] = {}
    last: dict[tuple, tuple[float, float]] = {}  # (scene, method) -> (unknowns, wall of the last level)
    t_run = time.perf_counter()
    for scene, lev, n, method in jobs:
        if bar:
            bar.set_postfix_str(f"{scene.name} {method} n={n}")
            bar.update(1)
        key_m = (scene.name, method)
        if key_m in last:
            n0, w0 = last[key_m]
            if n0 < 0:  # stopped or failed at a coarser level
                continue
            growth = _unknowns_estimate(scene, n) / max(n0, 1.0)
            predicted = w0 * growth ** 1.15
            if predicted > budget:
                skipped.append({"scene": scene.name, "label": method, "n": n, "predicted": predicted})
                last[key_m] = (-1.0, 0.0)
                continue
        try:
            sc = _variant(scene, n, method)
            if lev == 0:  # warm-up (JIT, caches, first-touch memory): not timed
                run_scene(sc, comm)
            t0 = time.perf_counter()
            small = _unknowns_estimate(scene, n) < REPEAT_BELOW
            res, totals = _timed_runs(sc, comm, repeats if small else 1)
            wall = comm.allreduce(time.perf_counter() - t0, op=MPI.MAX) / len(totals)
        except (SceneError, NotImplementedError, RuntimeError) as err:
            records.append({"scene": scene.name, "label": method, "failed": str(err), "n_dofs": 0})
            last[key_m] = (-1.0, 0.0)
            continue
        rec = res.record
        last[key_m] = (_unknowns_estimate(scene, n), wall)
        rec["times"]["total_median"] = float(statistics.median(comm.allreduce(t, op=MPI.MAX) for t in totals))
        rec["repeats"] = len(totals)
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
        rec["reference_run"] = "solution" not in sc.exact and method == "tpfa"
        records.append(rec)
        if res.cloud is not None and res.solution is not None and res.cloud.dim == 2:
            finest[scene.name] = (res.cloud, res.solution, sc, rec["n_dofs"])
    if bar:
        bar.close()
    for name, (cloud, uh, sc, n_dofs) in finest.items():
        ex = exact_solution_of(sc) if "solution" in sc.exact else None
        err = uh - ex.u(cloud.x[: cloud.n_owned]) if ex is not None else None
        cells = cloud.fields["is_cell"][: cloud.n_owned] if "is_cell" in cloud.fields else None
        plot_particle_field(str(outdir / f"{name}_field.png"), cloud, uh,
                            title=f"{name}: {sc.method['scheme']}, {n_dofs} unknowns", error=err, mask=cells)
    elapsed = time.perf_counter() - t_run
    if comm.rank == 0:
        _write_report(outdir, _same_shape(records), comm.size, skipped, elapsed, quick, budget, repeats)
    return 0


def _same_shape(records: list[dict]) -> list[dict]:
    """Every record of a scene with the same error keys (``None`` where a metric does not apply)."""
    keys: dict[str, set] = {}
    for r in records:
        if "failed" not in r:
            keys.setdefault(r["scene"], set()).update(r.get("error", {}))
    for r in records:
        if "failed" not in r:
            r["error"] = {k: r.get("error", {}).get(k) for k in sorted(keys[r["scene"]])}
    return records


TOLS = ("1e-02", "1e-03", "1e-04")


def _sig(v: float | None) -> str:
    return "-" if v is None else f"{v:#.3g}"


def _err(v: float | None) -> str:
    return "-" if v is None else f"{v:.2e}"


def verdict(records: list[dict]) -> dict[str, dict[str, dict[str, Any]]]:
    """Per scene and target error (``"1e-02"``, ...): the cheapest method to reach it (``method``,
    ``time``; the reference run of a scene without exact solution is left out) and the best meshless
    scheme (``meshless``, ``meshless_time``, ``ratio`` = its time over the cheapest); ``None`` values
    where no method (no meshless scheme) reaches the target."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    by: dict[str, dict[str, list[dict]]] = {}
    for r in records:
        if "failed" in r or not r.get("error") or r.get("reference_run") or r["error"].get("l2_rel") is None:
            continue
        by.setdefault(r["scene"], {}).setdefault(r["label"], []).append(r)
    for scene, methods in by.items():
        costs = {m: _threshold_costs(sorted(rs, key=lambda r: r["n_dofs"])) for m, rs in methods.items()}
        out[scene] = {}
        for tol in TOLS:
            reach = {m: c[tol] for m, c in costs.items() if c[tol] is not None}
            ml = {m: t for m, t in reach.items() if m in MESHLESS}
            best = min(reach, key=reach.get) if reach else None
            bml = min(ml, key=ml.get) if ml else None
            out[scene][tol] = {"method": best, "time": reach.get(best), "meshless": bml,
                               "meshless_time": ml.get(bml),
                               "ratio": ml[bml] / reach[best] if bml is not None and reach[best] > 0 else None}
    return out


def _order(mr: list[dict]) -> float | None:
    """Fitted order in h (h ~ unknowns^(-1/dim), the scene's dimension), ``None`` for fewer than two runs."""
    if len(mr) < 2 or not all((r["error"].get("l2_rel") or 0) > 0 for r in mr):
        return None
    dim = int(mr[0]["dim"])
    h = np.array([r["n_dofs"] for r in mr], float) ** (-1.0 / dim)
    e = np.array([r["error"]["l2_rel"] for r in mr])
    if np.ptp(np.log(h)) == 0:
        return None
    return float(np.polyfit(np.log(h), np.log(e), 1)[0])


def _write_report(outdir: Path, records: list[dict], nranks: int, skipped: list[dict], elapsed: float,
                  quick: bool, budget: float, repeats: int) -> None:
    outdir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(outdir / "results.json", records)
    write_csv(outdir / "results.csv", [r for r in records if "failed" not in r])
    v = verdict(records)
    solver = ", ".join(f"{k} = {val}" for k, val in COMMON_SOLVER.items())
    lines = ["# Side-by-side comparison: which method reaches an error in the least time", "",
             f"Ranks: {nranks}; {'quick (small sizes)' if quick else 'refinement paths at scale'}; "
             f"{elapsed:.0f} s in all.", "",
             "## Verdict", "",
             "Per problem and target relative error (l2_rel), the cheapest method to reach it and its time "
             "(total, minimum over the repeats, interpolated log-log along its refinement path), the best "
             "meshless scheme and its time over the cheapest's.", "",
             "| problem | target | cheapest method | time [s] | best meshless scheme | its time [s] "
             "| meshless / cheapest |", "|---|---|---|---|---|---|---|"]
    for scene, row in v.items():
        for tol in TOLS:
            c = row[tol]
            lines.append(f"| {scene} | {tol.replace('e-0', 'e-')} | {c['method'] or '- (a)'} | {_sig(c['time'])} | "
                         f"{c['meshless'] or '- (b)'} | {_sig(c['meshless_time'])} | {_sig(c['ratio'])} |")
    lines += ["", "(a) no method reaches the target on this path. (b) no meshless scheme reaches it (or none "
              "applies). On the SPE10 scenes the error is the difference from TPFA on the same cells, so "
              "TPFA itself is not ranked, and a method that is TPFA's linear system (named under the "
              "problem) reaches every target.", "",
              "## How it was measured", "",
              "* Error (problems/errors.py): l2_rel = ||u_h - u|| / ||u||, the discrete L2 norm at each "
              "method's own unknowns with their control volumes (particle volume, cell volume, lumped FEM "
              "mass), Dirichlet unknowns left out; (4.81) = the thesis' pointwise relative norm, only where "
              "min |u| > 1e-2 max |u|; l2_rel_fem = FEM's continuous L2 norm. Without an exact solution "
              "(SPE10) the same norms against TPFA on the same cells, plus max_rel (Fig. 4.13) and max diff "
              "/ max ref.",
              "* Time: total = cloud or grid + coefficient + assemble + rhs + setup + solve (never the exact "
              "solution or the error evaluation; TPFA, MPFA-O and FEM assemble the right-hand side with the "
              f"matrix, so their rhs is inside assemble). Runs below {REPEAT_BELOW} unknowns are repeated "
              f"{repeats} times: 'total' is the minimum, 'median' the median; larger runs once. Each method "
              "ran once untimed at the coarsest level first (JIT, caches).",
              f"* Solver, the same for every method: {solver}; RT0/DG0 (a saddle point) with its own "
              "direct solver (reference/fem.py DEFAULT_MIXED_OPTIONS).",
              f"* A method stops refining when its next level is predicted to take more than {budget:g} s "
              "(listed under each problem).", "",
              "Methods:", "", "| label | what it is |", "|---|---|"]
    labels = sorted({r["label"] for r in records}, key=lambda m: list(METHOD_LABELS).index(m)
                    if m in METHOD_LABELS else 99)
    lines += [f"| {m} | {METHOD_LABELS.get(m, m)} |" for m in labels] + [""]
    by_scene: dict[str, list[dict]] = {}
    for r in records:
        by_scene.setdefault(r["scene"], []).append(r)
    for name, recs in by_scene.items():
        ok = [r for r in recs if "failed" not in r and r.get("error")]
        vs_ref = any(r["error"].get("reference") for r in ok)
        positive = [r for r in ok if (r["error"].get("l2_rel") or 0) > 0 and not r.get("reference_run")]
        plot_error_vs_time(str(outdir / f"{name}_error_vs_time.png"), positive, title=name)
        plot_convergence(str(outdir / f"{name}_convergence.png"), positive, title=name)
        if vs_ref:
            ecols = [("l2_rel (vs TPFA)", "l2_rel"), ("max_rel (vs TPFA)", "max_rel"),
                     ("max diff / max ref (vs TPFA)", "max_diff_rel")]
        else:
            ecols = [("l2_rel", "l2_rel"), ("(4.81)", "l2_rel_4_81"), ("max_abs", "max_abs"),
                     ("l2_rel_fem", "l2_rel_fem")]
        tcols = ("cloud", "coefficient", "assemble", "rhs", "setup", "solve", "total", "total_median")
        head = ["method", "unknowns"] + [c for c, _ in ecols] + ["iterations"] + \
            [f"{'median' if t == 'total_median' else t} [s]" for t in tcols] + ["repeats"]
        lines += [f"## {name}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for r in sorted(recs, key=lambda r: (r["label"], r["n_dofs"])):
            if "failed" in r:
                lines.append(f"| {r['label']} | - | failed (c): {r['failed'][:80]} |" + " - |" * (len(head) - 3))
                continue
            e = r.get("error", {})
            t = r["times"]
            cells = [r["label"] + (" (reference)" if r.get("reference_run") else ""), str(r["n_dofs"])]
            cells += [_err(e.get(k)) for _, k in ecols] + [str(r["solver"]["iterations"])]
            cells += [_sig(t.get(k)) for k in tcols] + [str(r.get("repeats", 1))]
            lines.append("| " + " | ".join(cells) + " |")
        lines += ["", "'-': the metric does not apply ((4.81) where min |u| <= 1e-2 max |u|, l2_rel_fem for "
                  "non-FEM methods, (c) a failed run).", ""]
        if ok:
            big = max(ok, key=lambda r: r["n_dofs"])
            lines += [f"Largest run: {big['n_dofs']} unknowns ({big['label']}, total {_sig(big['times']['total'])} s).",
                      ""]
        same = sorted({r["label"] for r in ok if vs_ref and not r.get("reference_run")
                       and (r["error"].get("l2_rel") or 1.0) < 1e-8})
        if same:
            lines += [f"Equal to TPFA to 1e-8 (the same linear system on these cells): {', '.join(same)}.", ""]
        stop = [s for s in skipped if s["scene"] == name]
        if stop:
            lines += ["Stopped refining (predicted time over the budget): " + "; ".join(
                f"{s['label']} at n = {s['n']} ({s['predicted']:.0f} s)" for s in stop) + ".", ""]
        lines += ["Cost in seconds (total) to reach a relative error (l2_rel; '-' = not reached on the path):", "",
                  "| method | 1e-2 | 1e-3 | 1e-4 | fitted order in h |", "|---|---|---|---|---|"]
        for method in sorted({r["label"] for r in ok if not r.get("reference_run")}):
            mr = sorted([r for r in ok if r["label"] == method], key=lambda r: r["n_dofs"])
            c = _threshold_costs(mr)
            o = _order(mr)
            lines.append(f"| {method} | " + " | ".join(_sig(c[k]) for k in TOLS) +
                         f" | {'-' if o is None else f'{o:.2f}'} |")
        lines += ["", f"![error vs time]({name}_error_vs_time.png) ![convergence]({name}_convergence.png)"
                  + (f" ![field]({name}_field.png)" if (outdir / f"{name}_field.png").exists() else ""), ""]
    with atomic_write(outdir / "report.md") as fh:
        fh.write("\n".join(lines) + "\n")
    print(f"comparison written to {outdir.resolve()}/report.md ({len(records)} runs)")
