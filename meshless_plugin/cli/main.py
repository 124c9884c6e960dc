"""python -m meshless_plugin: run a scene, compare methods, list the shipped scenes.

Exit codes: 0 ok; 2 bad scene or bad input (the message names the key or particle); 3 the solver did
not converge or the run failed (the JSON is written and says so).
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["main", "build_parser"]

EPILOG = ("Exit codes: 0 ok; 2 bad scene or bad input (the message names the key); 3 the solver did not "
          "converge or the run failed. Scenes are TOML files, given by path or by the name of a shipped "
          "scene (see the 'scenes' command).")


def _run(args: argparse.Namespace) -> int:
    from mpi4py import MPI

    from ..io import write_json_atomic
    from ..io.scenes import read_scene_toml
    from ..problems import parse_scene, run_scene

    comm = MPI.COMM_WORLD
    raw, path = read_scene_toml(args.scene)
    if raw.get("task") == "impact":
        from ..impact.scene import run_impact_scene

        rec = run_impact_scene(raw, args.json, str(path))
        if comm.rank == 0 and not args.quiet:
            print(f"{raw.get('name', path.stem)}: {rec.get('status', 'done')}"
                  + (f"; wrote {args.json}" if args.json else ""))
        return 0 if rec.get("status", "ok") == "ok" else 3
    scene = parse_scene(raw, str(path))
    res = run_scene(scene, comm)
    rec = res.record
    if comm.rank == 0 and args.json:
        write_json_atomic(args.json, rec)  # the record first, then the bulky files
    if res.cloud is not None and res.solution is not None:
        if scene.output.get("vtu"):
            from ..io.fields import write_particles_vtu

            write_particles_vtu(scene.output["vtu"], res.cloud, {"u": res.solution})
        if scene.output.get("png"):
            from ..io.plots import plot_particle_field

            plot_particle_field(scene.output["png"], res.cloud, res.solution, title=scene.name)
    if comm.rank == 0 and not args.quiet:
        err = rec.get("error", {})
        msg = ", ".join(f"{k} = {v:.4g}" for k, v in err.items() if isinstance(v, float))
        s = rec["solver"]
        print(f"{scene.name}: {rec['method']['scheme']}, {rec['n_dofs']} unknowns, {msg}; "
              f"{s['iterations']} iterations ({s['reason']}), {rec['times']['total']:.3f} s"
              + (f"; wrote {args.json}" if args.json else ""))
    if not rec["solver"]["converged"]:
        if comm.rank == 0:
            print(f"error: the solver did not converge: {rec['solver']['reason']} after "
                  f"{rec['solver']['iterations']} iterations", file=sys.stderr)
        return 3
    return 0


def _compare(args: argparse.Namespace) -> int:
    from ..io.scenes import resolve_scene
    from ..problems.compare import run_comparison

    return run_comparison([str(resolve_scene(s, "darcy")) for s in args.scenes], args.out,
                          levels=args.levels, quick=args.quick)


def _list(args: argparse.Namespace) -> int:
    from ..io.scenes import shipped_scenes

    for p in shipped_scenes(args.kind):
        first = next((ln for ln in p.read_text().splitlines() if ln.startswith("#")), "#")
        print(f"{p.stem:32s} {first.lstrip('# ').strip()}")
    return 0


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m meshless_plugin`` (help text without markup)."""
    import meshless_plugin

    parser = argparse.ArgumentParser(
        prog="python -m meshless_plugin", epilog=EPILOG,
        description="Meshless (SPH) Darcy discretisations next to TPFA, MPFA-O and FEM: run a scene, "
                    "compare the methods, list the shipped scenes.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {meshless_plugin.__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                help="what to do (python -m meshless_plugin COMMAND --help for its options)")
    p_run = sub.add_parser("run", help="solve one scene and write its result record",
                           description="Solve one Darcy scene (or run an impact scene, task = 'impact') "
                                       "and print a one-line summary.", epilog=EPILOG)
    p_run.add_argument("scene", help="scene TOML file, or the name of a shipped scene (e.g. dirichlet_4_82)")
    p_run.add_argument("--json", metavar="FILE", help="write the result record (JSON) to FILE")
    p_run.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p_run.set_defaults(func=_run)
    p_cmp = sub.add_parser("compare", help="run every applicable method on scenes: error against run time",
                           description="Run every applicable method over a refinement path of each scene "
                                       "and write report.md, results.json, results.csv and the figures.",
                           epilog=EPILOG)
    p_cmp.add_argument("scenes", nargs="*", metavar="SCENE",
                       help="scene files or shipped scene names (default: the embedded default set)")
    p_cmp.add_argument("--out", default="out_compare", metavar="DIR",
                       help="output folder (default: out_compare)")
    p_cmp.add_argument("--levels", type=_positive_int, default=None, metavar="N",
                       help="number of refinement levels (default: 4, or 2 with --quick)")
    p_cmp.add_argument("--quick", action="store_true", help="small sizes only (a smoke run)")
    p_cmp.set_defaults(func=_compare)
    p_ls = sub.add_parser("scenes", help="list the shipped scenes",
                          description="List the shipped scenes with the first comment line of each.")
    p_ls.add_argument("--kind", choices=("darcy", "impact"), default=None,
                      help="only the Darcy or only the impact scenes (default: both)")
    p_ls.set_defaults(func=_list)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (ValueError, OSError) as err:  # SceneError, scene files, the library's collective input errors
        code, text = 2, str(err) if isinstance(err, ValueError) else f"{err.filename or ''}: {err.strerror}"
    except RuntimeError as err:  # a run that failed (non-finite state, solver breakdown), said on all ranks
        code, text = 3, str(err)
    from mpi4py import MPI

    if MPI.COMM_WORLD.rank == 0:
        print(f"error: {text}", file=sys.stderr)
    return code
