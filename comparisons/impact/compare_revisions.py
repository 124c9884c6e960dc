"""Throughput of two source trees in one run: before/after ratios of a benchmark, interleaved.

Runs ``comparisons/impact/benchmark.py`` (``--bench impact``, one case per process) or
``comparisons/isotropic/assembly_benchmark.py`` (``--bench assembly``) alternately with the
package of each tree, in fresh processes with ``PYTHONPATH`` at the tree (each process checks
that it imported ``meshless_plugin`` from there), ``--rounds`` times in the order ABBA..., so
that a drift of the machine's load hits both trees alike. By default both trees run the
benchmark script of the ``after`` tree (the same measuring code; ``--script-from each`` runs each
tree's own). Prints, per case and figure, the ratio after/before of each round, their median
and the ratio of the best figures over all rounds, with the load average before and after::

    git worktree add --detach ../baseline HEAD      # the tree before the change
    python comparisons/impact/compare_revisions.py ../baseline . --bench impact --rounds 3 \\
        -- --cases impact_2d plate_impact_450_3d --steps 30 --repeat 5
    python comparisons/impact/compare_revisions.py ../baseline . --bench assembly --rounds 3 \\
        -- --sizes 250000 --repeat 3

Figures (larger is faster): ``impact``: particle-steps per second, wall clock and per CPU-second
of the process, on 1 and 2 numba threads; ``assembly``: unknowns per second of the M-SPH
assembly (search fused into the rows, plus the PETSc matrix) and, as a control that does not
depend on the package, of the dolfinx P1 assembly (its ratio shows the noise of the run).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

SCRIPTS = {"impact": "comparisons/impact/benchmark.py",
           "assembly": "comparisons/isotropic/assembly_benchmark.py"}

_RUNNER = """
import os, runpy, sys
import meshless_plugin
root = os.path.realpath(sys.argv[1])
got = os.path.realpath(meshless_plugin.__file__)
if not got.startswith(root + os.sep):
    raise SystemExit(f"compare_revisions: imported {got}, not from {root}")
sys.argv = sys.argv[2:]
runpy.run_path(sys.argv[0], run_name="__main__")
"""


def _figures_impact(out: dict, case: str) -> dict[str, float]:
    r = out[case]
    figs = {"wall_1thread": r["psps_1thread"], "cpu_1thread": r["psps_per_cpu_s_1thread"]}
    if r.get("psps_2threads") == r.get("psps_2threads"):  # not NaN: two threads were run
        figs["wall_2threads"] = r["psps_2threads"]
        figs["cpu_2threads"] = r["psps_per_cpu_s_2threads"]
    return figs


def _figures_assembly(out: dict) -> dict[str, dict[str, float]]:
    res = {}
    for rec in out["results"]:
        s, f = rec["sph"], rec["fem"]
        res[f"N={rec['N']}"] = {"sph_unknowns_per_s": s["n_global"] / s["t_total"],
                                "sph_rows_per_s": s["n_global"] / max(s["t_search_and_rows"],
                                                                      1e-12),
                                "fem_control_unknowns_per_s": f["n_global"] / f["t_total"]}
    return res


def run_once(bench: str, root: Path, script: Path, case: str | None, extra: list[str],
             tmp: Path) -> dict[str, dict[str, float]]:
    """One benchmark process with the package of ``root``; its figures per case."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(root) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH")
                                     else "")
    args = [sys.executable, "-c", _RUNNER, str(root), str(script)] + list(extra)
    if bench == "impact":
        out_json = tmp / "impact.json"
        args += ["--cases", case, "--json", str(out_json)]
    else:
        args += ["--out", str(tmp)]
    proc = subprocess.run(args, cwd=tmp, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"compare_revisions: {' '.join(args[:1] + args[3:])} failed "
                         f"({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}")
    if bench == "impact":
        return {case: _figures_impact(json.loads(out_json.read_text()), case)}
    (fname,) = tmp.glob("assembly_benchmark_np*.json")
    return _figures_assembly(json.loads(fname.read_text()))


def _cases_of(extra: list[str]) -> list[str]:
    """The ``--cases`` of the impact benchmark's arguments (removed from ``extra``)."""
    if "--cases" not in extra:
        return ["plate_impact_450_3d", "impact_2d"]
    i = extra.index("--cases")
    j = i + 1
    while j < len(extra) and not extra[j].startswith("--"):
        j += 1
    cases = extra[i + 1:j]
    del extra[i:j]
    return cases


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("before", type=Path, help="source tree before the change")
    ap.add_argument("after", type=Path, help="source tree after the change")
    ap.add_argument("--bench", choices=sorted(SCRIPTS), default="impact")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--script-from", choices=["after", "each"], default="after")
    ap.add_argument("--json", type=Path, default=None, help="write the figures and ratios here")
    ap.epilog = "Arguments after '--' go to the benchmark."
    argv = list(sys.argv[1:] if argv is None else argv)
    cut = argv.index("--") if "--" in argv else len(argv)
    a = ap.parse_args(argv[:cut])
    extra = argv[cut + 1:]
    roots = {"before": a.before.resolve(), "after": a.after.resolve()}
    for name, root in roots.items():
        if not (root / "meshless_plugin" / "__init__.py").is_file():
            raise SystemExit(f"compare_revisions: {name} tree {root} has no meshless_plugin/")
    cases = _cases_of(extra) if a.bench == "impact" else [None]
    figs: dict[str, dict[str, dict[str, list[float]]]] = {"before": {}, "after": {}}
    load = [os.getloadavg()]
    print(f"load average {load[0][0]:.2f} {load[0][1]:.2f} {load[0][2]:.2f} on "
          f"{os.cpu_count()} cores; {a.rounds} rounds of {a.bench} {' '.join(extra)}", flush=True)
    with tempfile.TemporaryDirectory() as td:
        for r in range(a.rounds):
            order = ["before", "after"] if r % 2 == 0 else ["after", "before"]
            for case in cases:
                for name in order:
                    root = roots[name]
                    script = (roots["after"] if a.script_from == "after" else root) / SCRIPTS[a.bench]
                    tmp = Path(td) / f"{name}{r}{case or ''}"
                    tmp.mkdir()
                    got = run_once(a.bench, root, script, case, extra, tmp)
                    for c, fs in got.items():
                        for k, val in fs.items():
                            figs[name].setdefault(c, {}).setdefault(k, []).append(val)
                    print(f"round {r + 1} {name:6s} " + "; ".join(
                        f"{c}: " + ", ".join(f"{k} {v:.4g}" for k, v in fs.items())
                        for c, fs in got.items()) + f" (load {os.getloadavg()[0]:.2f})",
                        flush=True)
    load.append(os.getloadavg())
    summary: dict[str, dict[str, dict[str, float | list[float]]]] = {}
    print(f"ratios after/before (> 1: after is faster); load average at the end "
          f"{load[1][0]:.2f} {load[1][1]:.2f} {load[1][2]:.2f}")
    for c in figs["after"]:
        for k in figs["after"][c]:
            b, f = figs["before"][c][k], figs["after"][c][k]
            per_round = [x / y for x, y in zip(f, b)]
            rec = {"per_round": per_round, "median": statistics.median(per_round),
                   "best_over_best": max(f) / max(b), "before": b, "after": f}
            summary.setdefault(c, {})[k] = rec
            print(f"  {c:22s} {k:28s} median {rec['median']:.3f}  best/best "
                  f"{rec['best_over_best']:.3f}  rounds " + " ".join(f"{x:.3f}" for x in per_round))
    result = {"bench": a.bench, "extra": extra, "rounds": a.rounds, "loadavg": load,
              "ratios": summary}
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        tmpf = a.json.with_name(a.json.name + ".tmp")
        tmpf.write_text(json.dumps(result, indent=1))
        tmpf.replace(a.json)
    return result


if __name__ == "__main__":
    main()
