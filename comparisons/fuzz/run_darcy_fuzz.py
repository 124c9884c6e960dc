"""The longer seeded fuzz run of issue 14 (Darcy scenes and the command line), beyond the regular
suite's hypothesis cases.

    ./setup.sh -- python comparisons/fuzz/run_darcy_fuzz.py --cases 1000 --seed 14 --out fuzz_out
    ./setup.sh -- mpirun -n 2 python comparisons/fuzz/run_darcy_fuzz.py --cases 200 --seed 15 --out fuzz_out2

Each case applies 1-3 mutations of comparisons/fuzz/darcy_mutations.py (and, for a third of the
cases, random [solver] options and a command-line flag) to the small base scene and runs it through
``python -m meshless_plugin run`` in this process. Totals printed and written to OUT/summary.json:
cases, tracebacks (or internal errors, exit 4), hangs (a case over 10 s), refusals and refusals that
name a key, exit 0 results, exit-0 results whose error against the exact solution exceeds 10x that of
the same scene with the default [particles] and [boundary] (``inaccurate``), and the distinct failing
cases (OUT/failures.json).
"""

from __future__ import annotations

import argparse
import json
import random
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from comparisons.fuzz.darcy_mutations import (  # noqa: E402
    BASE,
    CLI_EXTRA,
    INCONSISTENT,
    MUTATION_KEYS,
    MUTATIONS,
    PETSC,
    apply,
    run_case,
)


def draw(rng: random.Random):
    keys = rng.sample(MUTATION_KEYS, rng.randint(1, 3))
    muts = [(k, rng.choice(MUTATIONS[k])) for k in keys]
    solver = None
    extra: list[str] = []
    if rng.random() < 1 / 3:
        solver = {k: rng.choice(PETSC[k]) for k in rng.sample(sorted(PETSC), rng.randint(1, 3))}
        extra = rng.choice(CLI_EXTRA)
    return muts, solver, extra


def main() -> int:
    from mpi4py import MPI

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=14)
    ap.add_argument("--out", default="fuzz_out")
    args = ap.parse_args()
    comm = MPI.COMM_WORLD
    out = Path(args.out)
    work = out / "work"
    if comm.rank == 0:
        work.mkdir(parents=True, exist_ok=True)
    comm.Barrier()
    rng = random.Random(args.seed)
    tot = {"cases": 0, "tracebacks": 0, "hangs": 0, "refused": 0, "refused_naming_a_key": 0, "exit_0": 0,
           "exit_3": 0, "exit_124": 0, "other_exit": 0, "inaccurate": 0, "slowest_s": 0.0}
    failures: dict[str, dict] = {}
    base_err: dict[str, float | None] = {}
    for _ in range(args.cases):
        muts, solver, extra = draw(rng)
        table = apply(muts, solver, work)
        res = run_case(table, extra, work, comm)
        tot["cases"] += 1
        tot["slowest_s"] = max(tot["slowest_s"], res["time"])
        kind = None
        if res["traceback"]:
            tot["tracebacks"] += 1
            kind = "traceback"
        if res["time"] > 10.0:
            tot["hangs"] += 1
            kind = kind or "over 10 s"
        code = res["code"]
        if code == 2:
            tot["refused"] += 1
            tot["refused_naming_a_key"] += bool(res["names_key"])
            if not res["names_key"]:
                kind = kind or "refusal naming no key"
        elif code == 0:
            tot["exit_0"] += 1
            rec = res["record"] or {}
            l2 = (rec.get("error") or {}).get("l2_rel")
            if (rec.get("task", "solve") == "solve" and l2 is not None
                    and not INCONSISTENT & {k for k, _ in muts}):
                ref = {**table, "particles": dict(BASE["particles"]), "name": "ref"}
                ref.pop("boundary", None)
                ref.pop("output", None)
                key = json.dumps(ref, sort_keys=True, default=str)
                if key not in base_err:
                    r = run_case(ref, [], work, comm)
                    base_err[key] = ((r["record"] or {}).get("error") or {}).get("l2_rel") if r["code"] == 0 else None
                b = base_err[key]
                if b is not None and l2 > 10.0 * b and l2 > 1e-8:
                    tot["inaccurate"] += 1
                    kind = kind or f"exit 0 with l2_rel {l2:.3g} > 10 x {b:.3g}"
        elif code == 3:
            tot["exit_3"] += 1
        elif code == 124:
            tot["exit_124"] += 1
        else:
            tot["other_exit"] += 1
            kind = kind or f"exit {code}"
        if kind:
            failures.setdefault(kind + " | " + (res["stderr"] or res["escaped"] or "")[:160],
                                {"kind": kind, "table": table, "extra": extra, "stderr": res["stderr"][-2000:],
                                 "escaped": res["escaped"]})
    tot["distinct_failures"] = len(failures)
    tot["ranks"] = comm.size
    tot["seed"] = args.seed
    if comm.rank == 0:
        from meshless_plugin.io import write_json_atomic

        write_json_atomic(out / "summary.json", tot)
        write_json_atomic(out / "failures.json", list(failures.values()))
        print(json.dumps(tot, indent=1))
        for f in failures.values():
            print("FAILURE:", f["kind"], json.dumps(f["table"], default=str)[:300], f["extra"], f["stderr"][-300:])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
