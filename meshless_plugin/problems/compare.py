"""The side-by-side comparison: every applicable method on each scene, error against run time.

For each scene, the meshless schemes (corrected Brookshaw, Schwaiger, M-SPH) are run over a sequence
of refinements (the scene's ``n`` halved/doubled), every record is kept in ``results.json``, and
``report.md`` holds the error-against-time table with the cost at which each method reaches 1e-2,
1e-3, 1e-4 (interpolated in log-log along its refinement path). Pictures: error against run time,
convergence against unknowns, and the solution/error field of the finest M-SPH run.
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
from .runner import run_scene
from .scene import load_scene, parse_scene

__all__ = ["run_comparison", "DEFAULT_SCENES", "MESHLESS_METHODS"]

MESHLESS_METHODS = ("brookshaw-corrected", "schwaiger", "m-sph")
#: the embedded default set (shipped in problems/scenes)
DEFAULT_SCENES = ("dirichlet_4_82", "mixed_4_83", "manufactured_heterogeneous")


def _levels(n: list[int], levels: int, quick: bool) -> list[list[int]]:
    base = [max(5, (k - 1) // (2 ** (levels - 1)) + 1) for k in n]
    out = []
    for lev in range(levels):
        out.append([(b - 1) * 2 ** lev + 1 for b in base])
    return out[:2] if quick else out


def _threshold_costs(recs: list[dict], key: str = "l2_rel") -> dict[str, float | None]:
    out: dict[str, float | None] = {}
    pts = sorted(((r["error"][key], r["times"]["total"]) for r in recs if r.get("error")), key=lambda p: -p[0])
    for tol in (1e-2, 1e-3, 1e-4):
        cost = None
        for (e0, t0), (e1, t1) in zip(pts, pts[1:]):
            if e0 >= tol >= e1 and e0 > 0 and e1 > 0 and e0 != e1:
                s = (math.log(tol) - math.log(e0)) / (math.log(e1) - math.log(e0))
                cost = math.exp(math.log(t0) + s * (math.log(t1) - math.log(t0)))
                break
        if cost is None and pts and pts[0][0] <= tol:
            cost = pts[0][1]
        out[f"{tol:.0e}"] = cost
    return out


def run_comparison(scenes: list[str], out: str, levels: int | None = None, quick: bool = False) -> int:
    """Run the comparison; returns a process exit code."""
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    from ..cli.main import scene_dir

    paths = scenes or [str(scene_dir() / f"{s}.toml") for s in DEFAULT_SCENES]
    outdir = Path(out)
    levels = levels or (2 if quick else 4)
    records: list[dict[str, Any]] = []
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        tqdm = None
    jobs = []
    for p in paths:
        scene = load_scene(p)
        for n in _levels(scene.particles["n"], levels, quick):
            for method in MESHLESS_METHODS:
                jobs.append((scene, n, method))
    bar = tqdm(total=len(jobs), desc="compare", disable=comm.rank != 0, file=sys.stderr) if tqdm else None
    finest: dict[str, tuple] = {}
    for scene, n, method in jobs:
        raw = copy.deepcopy(scene.raw)
        raw.setdefault("particles", {})["n"] = n
        raw.setdefault("method", {})["scheme"] = method
        sc = parse_scene(raw, scene.path)
        rec = run_scene(sc, comm)
        cloud = rec.pop("_cloud")
        uh = rec.pop("_solution", None)
        rec["label"] = method
        rec["scene_file"] = scene.path
        records.append(rec)
        if method == "m-sph" and uh is not None:
            finest[scene.name] = (cloud, uh, sc)
        if bar:
            bar.set_postfix_str(f"{scene.name} {method} n={n}")
            bar.update(1)
    if bar:
        bar.close()
    for name, (cloud, uh, sc) in finest.items():
        from .runner import exact_solution_of

        ex = exact_solution_of(sc)
        err = uh - ex.u(cloud.x[: cloud.n_owned]) if ex is not None else None
        plot_particle_field(str(outdir / f"{name}_field.png"), cloud, uh, title=f"{name}: M-SPH", error=err)
    if comm.rank == 0:
        outdir.mkdir(parents=True, exist_ok=True)
        write_json_atomic(outdir / "results.json", records)
        write_csv(outdir / "results.csv", records)
        lines = ["# Side-by-side comparison: error against run time", "",
                 f"Ranks: {comm.size}. Error: relative L2 of Eq. (4.81). Times in seconds "
                 "(total = cloud + assemble + setup + solve).", ""]
        by_scene: dict[str, list[dict]] = {}
        for r in records:
            by_scene.setdefault(r["scene"], []).append(r)
        for name, recs in by_scene.items():
            plot_error_vs_time(str(outdir / f"{name}_error_vs_time.png"), recs, title=name)
            plot_convergence(str(outdir / f"{name}_convergence.png"), recs, title=name)
            lines += [f"## {name}", "", "| method | unknowns | l2_rel | max_abs | iterations | assemble | solve | total |",
                      "|---|---|---|---|---|---|---|---|"]
            for r in sorted(recs, key=lambda r: (r["label"], r["n_dofs"])):
                e = r.get("error", {})
                lines.append(f"| {r['label']} | {r['n_dofs']} | {e.get('l2_rel', float('nan')):.3e} | "
                             f"{e.get('max_abs', float('nan')):.3e} | {r['solver']['iterations']} | "
                             f"{r['times']['assemble']:.3f} | {r['times']['solve']:.3f} | {r['times']['total']:.3f} |")
            lines += ["", "Cost (total seconds, log-log interpolation along the refinement path) to reach a relative error:", "",
                      "| method | 1e-2 | 1e-3 | 1e-4 | fitted order (h) |", "|---|---|---|---|---|"]
            for method in sorted({r["label"] for r in recs}):
                mr = sorted([r for r in recs if r["label"] == method], key=lambda r: r["n_dofs"])
                c = _threshold_costs(mr)
                order = float("nan")
                if len(mr) >= 2:
                    h = np.array([r["n_dofs"] for r in mr], float) ** (-1.0 / 2)
                    e = np.array([r["error"]["l2_rel"] for r in mr])
                    order = float(np.polyfit(np.log(h), np.log(e), 1)[0])
                cells = [("-" if c[k] is None else f"{c[k]:.3g}") for k in ("1e-02", "1e-03", "1e-04")]
                lines.append(f"| {method} | " + " | ".join(cells) + f" | {order:.2f} |")
            lines += ["", f"![error vs time]({name}_error_vs_time.png) ![convergence]({name}_convergence.png) "
                      f"![field]({name}_field.png)", ""]
        (outdir / "report.md").write_text("\n".join(lines) + "\n")
        print(f"comparison written to {outdir.resolve()}/report.md ({len(records)} runs)")
    return 0
