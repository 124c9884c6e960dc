"""``python -m meshless_plugin``: run a scene, compare methods, list the shipped scenes.

Exit codes: 0 ok, 2 bad scene or bad input (the message names the key or particle), 3 the solver did
not converge or the run failed (the JSON is written and says so).
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path
from typing import Any

__all__ = ["main", "scene_dir"]


def scene_dir() -> Path:
    """Folder of the Darcy scenes shipped with the package."""
    return Path(__file__).resolve().parent.parent / "problems" / "scenes"


def impact_scene_dir() -> Path:
    """Folder of the impact scenes shipped with the package."""
    return Path(__file__).resolve().parent.parent / "impact" / "scenes"


def _resolve_scene_path(name: str) -> Path:
    p = Path(name)
    if p.exists():
        return p
    for d in (scene_dir(), impact_scene_dir()):
        cand = d / (name if name.endswith(".toml") else f"{name}.toml")
        if cand.exists():
            return cand
    return p


def _run(args: argparse.Namespace) -> int:
    from mpi4py import MPI

    from ..io import write_json_atomic
    from ..problems import SceneError, load_scene, run_scene

    comm = MPI.COMM_WORLD
    path = _resolve_scene_path(args.scene)
    try:
        raw = tomllib.loads(path.read_text())
    except OSError as err:
        raise SceneError(f"cannot read scene {str(path)!r}: {err.strerror}") from None
    except tomllib.TOMLDecodeError as err:
        raise SceneError(f"{path}: not valid TOML: {err}") from None
    if raw.get("task") == "impact":
        try:
            from ..impact.scene import run_impact_scene
        except ImportError as err:  # pragma: no cover
            raise SceneError(f"task = 'impact' needs meshless_plugin.impact: {err}") from None
        rec = run_impact_scene(raw, args.json, str(path))
        if comm.rank == 0 and not args.quiet:
            print(f"{raw.get('name', path.stem)}: done" + (f"; wrote {args.json}" if args.json else ""))
        return 0
    scene = load_scene(path)
    rec = run_scene(scene, comm)
    cloud = rec.pop("_cloud", None)
    uh = rec.pop("_solution", None)
    rec.pop("_points", None)
    if cloud is None:
        uh = None  # reference methods: no particle output
    if scene.output.get("vtu") and uh is not None:
        from ..io.fields import write_particles_vtu

        write_particles_vtu(scene.output["vtu"], cloud, {"u": uh})
    if scene.output.get("png") and uh is not None:
        from ..io.plots import plot_particle_field

        plot_particle_field(scene.output["png"], cloud, uh, title=scene.name)
    if comm.rank == 0:
        if args.json:
            write_json_atomic(args.json, rec)
        if not args.quiet:
            err = rec.get("error", {})
            msg = ", ".join(f"{k} = {v:.4g}" for k, v in err.items() if isinstance(v, float))
            s = rec["solver"]
            print(f"{scene.name}: {rec['method']['scheme']}, {rec['n_dofs']} dofs, {msg}; "
                  f"{s['iterations']} iterations ({s['reason']}), {rec['times']['total']:.3f} s"
                  + (f"; wrote {args.json}" if args.json else ""))
    if not rec["solver"]["converged"]:
        if comm.rank == 0:
            print(f"error: the solver did not converge: {rec['solver']['reason']} after "
                  f"{rec['solver']['iterations']} iterations", file=sys.stderr)
        return 3
    return 0


def _compare(args: argparse.Namespace) -> int:
    from ..problems.compare import run_comparison

    return run_comparison([str(_resolve_scene_path(s)) for s in args.scenes], args.out,
                          levels=args.levels, quick=args.quick)


def _list(args: argparse.Namespace) -> int:
    for p in sorted(scene_dir().glob("*.toml")) + sorted(impact_scene_dir().glob("*.toml")):
        first = next((ln for ln in p.read_text().splitlines() if ln.startswith("#")), "#")
        print(f"{p.stem:32s} {first.lstrip('# ').strip()}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m meshless_plugin", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p_run = sub.add_parser("run", help="solve one scene and write its JSON result")
    p_run.add_argument("scene", help="scene TOML file (or the name of a shipped scene)")
    p_run.add_argument("--json", help="write the result record here")
    p_run.add_argument("--quiet", action="store_true")
    p_run.set_defaults(func=_run)
    p_cmp = sub.add_parser("compare", help="run every method on scenes: error against run time")
    p_cmp.add_argument("scenes", nargs="*", help="scene files (default: the embedded default set)")
    p_cmp.add_argument("--out", default="out_compare", help="output folder (report.md, results.json, PNGs)")
    p_cmp.add_argument("--levels", type=int, default=None, help="number of refinement levels")
    p_cmp.add_argument("--quick", action="store_true", help="small sizes only (a smoke run)")
    p_cmp.set_defaults(func=_compare)
    p_ls = sub.add_parser("scenes", help="list the shipped scenes")
    p_ls.set_defaults(func=_list)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except ValueError as err:  # SceneError and the library's collective input errors
        from mpi4py import MPI

        if MPI.COMM_WORLD.rank == 0:
            print(f"error: {err}", file=sys.stderr)
        return 2
    except RuntimeError as err:  # a run that failed (non-finite state, solver breakdown), said on all ranks
        from mpi4py import MPI

        if MPI.COMM_WORLD.rank == 0:
            print(f"error: {err}", file=sys.stderr)
        return 3
