"""python -m meshless_plugin: run a scene, compare methods, list the shipped scenes.

Exit codes (the one table; docs/exit_codes.md says the same): see :data:`EXIT_CODES`.
"""

from __future__ import annotations

import argparse
import math
import re
import signal
import sys
from typing import Any

__all__ = ["main", "build_parser", "EXIT_CODES"]

#: exit code -> meaning (the one place; the --help epilog and docs/exit_codes.md are made from it)
EXIT_CODES = {
    0: "a credible result: the solver converged, the true residual ||b - Ax||/||b|| is within tolerance, "
       "the solution is finite (JSON status 'ok')",
    2: "refused input: the scene or an input is refused before the run, the message names the key (or "
       "particle, cell) and the allowed range, nothing is written; also a wrong command line (usage)",
    3: "the run failed or its result is not credible (not converged, true residual too large, non-finite "
       "solution, out of memory, PETSc failure); the JSON (--json) is written with status 'failed' and the "
       "checks that failed",
    4: "an internal error (a bug): the message names the exception type; the JSON says status 'error'",
    124: "the wall-clock limit (--time-limit) stopped the run; the JSON says status 'stopped'",
    130: "SIGINT stopped the run; the JSON says status 'stopped'",
    143: "SIGTERM stopped the run; the JSON says status 'stopped'",
}

EPILOG = ("Exit codes: " + "; ".join(f"{k} {v.split(':')[0].split(';')[0].split(' (')[0]}"
                                      for k, v in EXIT_CODES.items())
          + ". Scenes are TOML files, given by path or by the name of a shipped scene (see the 'scenes' "
          "command).")

_STOP_CODES = {"time limit": 124, "SIGINT": 130, "SIGTERM": 143}


class _Failed(Exception):
    """A run that failed after the scene was accepted: exit 3, the JSON says why."""

    def __init__(self, message: str, record: dict[str, Any] | None = None) -> None:
        super().__init__(message)
        self.record = record


def _parse_size(text: str) -> float:
    """``"8G"``, ``"512M"``, ``"1.5e9"`` (bytes) or ``"none"`` (no bound) for --max-memory."""
    t = text.strip().lower()
    if t in ("none", "inf", "off"):
        return math.inf
    m = re.fullmatch(r"([0-9]*\.?[0-9]+(?:e[+-]?[0-9]+)?)\s*([kmgt]i?b?|b)?", t)
    if not m:
        raise argparse.ArgumentTypeError(f"expected a size such as 8G, 512M or 2e9 (bytes), or 'none'; got {text!r}")
    mult = {"": 1, "b": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}[(m.group(2) or "")[:1]]
    v = float(m.group(1)) * mult
    if not v > 0:
        raise argparse.ArgumentTypeError(f"expected a positive size, got {text!r}")
    return v


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return v


def _collective_ok(comm: Any, flag: bool) -> bool:
    from mpi4py import MPI

    return bool(comm.allreduce(bool(flag), op=MPI.LAND))


def _run(args: argparse.Namespace) -> int:
    import numpy as np
    from mpi4py import MPI

    from .._parallel import raise_collectively
    from ..io import write_json_atomic
    from ..io.scenes import read_scene_toml
    from ..operators.problem import check_petsc_options
    from ..problems import parse_scene, run_scene
    from ..problems.scene import check_output_paths

    comm = MPI.COMM_WORLD
    raw, path = read_scene_toml(args.scene)
    raise_collectively(comm, check_output_paths({"--json": args.json} if args.json else {}))
    if raw.get("task") == "impact":
        from ..impact.scene import run_impact_scene

        rec = run_impact_scene(raw, args.json, str(path))
        if comm.rank == 0 and not args.quiet:
            print(f"{raw.get('name', path.stem)}: {rec.get('status', 'done')}"
                  + (f"; wrote {args.json}" if args.json else ""))
        return 0 if rec.get("status", "ok") == "ok" else 3
    scene = parse_scene(raw, str(path), max_memory=args.max_memory)
    raise_collectively(comm, check_output_paths({f"[output] {k}": v for k, v in scene.output.items()}))
    if scene.task == "solve":
        check_petsc_options(scene.solver or None, comm)  # before anything is assembled
    args._scene_name = scene.name
    res = run_scene(scene, comm)
    rec = res.record
    s = rec["solver"]
    checks = dict(s.get("checks") or {"converged": bool(s["converged"])})
    if res.solution is not None:
        checks["finite"] = _collective_ok(comm, bool(np.all(np.isfinite(res.solution))))
    err = rec.get("error", {})
    errors_finite = all(v is None or math.isfinite(v) for v in err.values() if isinstance(v, (int, float)))
    checks["error_finite"] = _collective_ok(comm, errors_finite)
    failed = [k for k, ok in checks.items() if not ok]
    rec["checks"] = checks
    rec["status"] = "ok" if not failed else "failed"
    if failed:
        rec["failed_checks"] = failed
    if comm.rank == 0 and args.json:
        write_json_atomic(args.json, rec)  # the record first, then the bulky files
    if res.cloud is not None and res.solution is not None and not failed:
        if scene.output.get("vtu"):
            from ..io.fields import write_particles_vtu

            write_particles_vtu(scene.output["vtu"], res.cloud, {"u": res.solution})
        if scene.output.get("png"):
            from ..io.plots import plot_particle_field

            plot_particle_field(scene.output["png"], res.cloud, res.solution, title=scene.name)
    if comm.rank == 0 and not args.quiet:
        msg = ", ".join(f"{k} = {v:.4g}" for k, v in err.items() if isinstance(v, float))
        print(f"{scene.name}: {rec['method']['scheme']}, {rec['n_dofs']} unknowns, {msg}; "
              f"{s['iterations']} iterations ({s['reason']}), {rec['times']['total']:.3f} s"
              + (f"; wrote {args.json}" if args.json else ""))
    if failed:
        if comm.rank == 0:
            why = {"converged": f"the solver did not converge ({s['reason']} after {s['iterations']} iterations)",
                   "residual": f"the true residual ||b - Ax||/||b|| = {s.get('true_residual', float('nan')):.3g} "
                               f"exceeds {s.get('residual_tolerance', float('nan')):.3g}",
                   "finite": "the solution is not finite", "error_finite": "the error is not finite"}
            print("error: the result is not credible: " + "; ".join(why.get(k, k) for k in failed)
                  + (" (no VTU/PNG written)" if scene.output else ""), file=sys.stderr)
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
    p_run.add_argument("--max-memory", type=_parse_size, default=None, metavar="SIZE",
                       help="refuse a scene whose estimated memory exceeds SIZE (8G, 512M, bytes, or 'none'; "
                            "default: the physical memory of this machine)")
    p_run.add_argument("--time-limit", type=_positive_float, default=None, metavar="SECONDS",
                       help="stop the linear solve after SECONDS of wall time (exit 124, JSON status 'stopped')")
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


def _write_status(args: argparse.Namespace, status: str, text: str, extra: dict[str, Any] | None = None) -> None:
    """The JSON of a run that did not finish (rank 0, atomic); only once the scene was accepted."""
    path = getattr(args, "json", None)
    name = getattr(args, "_scene_name", None)
    if not path or name is None:
        return
    from mpi4py import MPI

    from ..io import write_json_atomic

    if MPI.COMM_WORLD.rank == 0:
        try:
            write_json_atomic(path, {"scene": name, "status": status, "message": text, **(extra or {})})
        except OSError:
            pass


def _install_signal_handlers() -> dict[int, Any]:
    """SIGINT/SIGTERM: a running KSP stops at its next iteration on every rank; elsewhere the signal
    raises RunStopped at once."""
    from ..operators.problem import RunStopped, request_stop

    def handler(signum: int, frame: Any) -> None:
        name = signal.Signals(signum).name
        if not request_stop(name):
            raise RunStopped(name)

    old = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            old[sig] = signal.signal(sig, handler)
        except ValueError:  # not the main thread
            pass
    return old


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (:data:`EXIT_CODES`)."""
    args = build_parser().parse_args(argv)
    from ..operators.problem import RunStopped, request_stop, set_time_limit

    old = _install_signal_handlers()
    set_time_limit(getattr(args, "time_limit", None))
    try:
        return int(args.func(args))
    except RunStopped as err:
        code, text = _STOP_CODES.get(err.reason, 130), f"{err}"
        _write_status(args, "stopped", text, {"stopped_by": err.reason})
    except KeyboardInterrupt:
        code, text = 130, "the run was stopped: SIGINT"
        _write_status(args, "stopped", text, {"stopped_by": "SIGINT"})
    except MemoryError as err:
        code, text = 3, (f"out of memory ({err or 'MemoryError'}); the scene's estimate was below the limit: "
                         "reduce [particles] n or smoothing_factor")
        _write_status(args, "failed", text, {"failed_checks": ["memory"]})
    except (ValueError, OSError) as err:  # SceneError, scene files, the library's collective input errors
        code = 2
        text = (str(err) if isinstance(err, ValueError) or not getattr(err, "strerror", None)
                else f"{err.filename or ''}: {err.strerror}")
    except RuntimeError as err:  # a run that failed (non-finite state, solver breakdown), said on all ranks
        code, text = 3, str(err)
        _write_status(args, "failed", text, {"failed_checks": ["run"]})
    except Exception as err:  # a bug: say so, with the exception type, never a bare traceback
        import traceback

        code = 4
        where = traceback.extract_tb(err.__traceback__)[-1] if err.__traceback__ else None
        loc = f" at {where.filename.rsplit('meshless_plugin', 1)[-1].lstrip('/')}:{where.lineno}" if where else ""
        text = (f"internal error: {type(err).__name__}: {err}{loc}; this is a bug, please report it with the "
                "scene (run with MESHLESS_TRACEBACK=1 for the traceback)")
        import os

        if os.environ.get("MESHLESS_TRACEBACK"):
            traceback.print_exc()
        _write_status(args, "error", text, {"exception": type(err).__name__})
    finally:
        set_time_limit(None)
        request_stop(None)  # type: ignore[arg-type]
        for sig, h in old.items():
            signal.signal(sig, h)
    from mpi4py import MPI

    if MPI.COMM_WORLD.rank == 0:
        print(f"error: {text}", file=sys.stderr)
    return code
