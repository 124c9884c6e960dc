"""Seeded mutation fuzzer of the impact scenes (issue 14): every mutated scene must be refused by
``validate_scene`` with a message naming a key, or run (``max_steps`` short) to a strict JSON, or
stop non-finite with ``RuntimeError``; anything else (a traceback) is counted and printed.

    ./setup.sh -- python comparisons/impact/fuzz_scenes.py --seed 0 --validate 3000 --runs 60

The shipped scenes (``meshless_plugin/impact/scenes``) are the bases; each case replaces one or
two values anywhere in the scene (or adds a key) by one of a fixed list of awkward values.
Prints a JSON summary (cases, refused, accepted, ran, nonfinite, tracebacks).
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import random
import tempfile
import time
import traceback

from mpi4py import MPI

from meshless_plugin.impact.scene import SCENE_DIR, load_scene, run_impact_scene, validate_scene

VALUES = [0, -1, 1, 7, 0.0, -1e-4, 1e300, -1e300, math.inf, -math.inf, math.nan, "0.1", "x/0", True,
          False, [], [1], [1, 2], [1, 2, 3], [math.nan, 0], {}, {"a": 1}, 3e8, 1e-30, 2**40, "a/b",
          [[1, 0.0]], [[7, 0]]]
EXTRA_KEYS = ["extra", "axis", "every", "restart", "spacing"]


def _paths(d, pre=()):
    if isinstance(d, dict):
        for k, v in d.items():
            yield pre + (k,)
            yield from _paths(v, pre + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield pre + (i,)
            yield from _paths(v, pre + (i,))


def mutate(rng: random.Random, base: dict) -> tuple[dict, list]:
    sc = copy.deepcopy(base)
    what = []
    for _ in range(rng.randint(1, 2)):
        p = rng.choice(list(_paths(sc)))
        node = sc
        for k in p[:-1]:
            node = node[k]
        v = copy.deepcopy(rng.choice(VALUES))
        if rng.random() < 0.2 and isinstance(node, dict):
            p = p[:-1] + (rng.choice(EXTRA_KEYS),)
        node[p[-1]] = v
        what.append((".".join(map(str, p)), repr(v)[:40]))
    return sc, what


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--validate", type=int, default=3000, help="mutations only validated")
    ap.add_argument("--runs", type=int, default=60, help="accepted mutations also run")
    ap.add_argument("--max-steps", type=int, default=3)
    a = ap.parse_args()
    rng = random.Random(a.seed)
    bases = [load_scene(os.path.join(SCENE_DIR, f)) for f in sorted(os.listdir(SCENE_DIR))]
    count = {"cases": 0, "refused": 0, "refused_without_key": 0, "accepted": 0, "ran": 0,
             "nonfinite": 0, "tracebacks": 0}
    t0 = time.time()
    while count["cases"] < a.validate or count["ran"] < a.runs:
        sc, what = mutate(rng, rng.choice(bases))
        count["cases"] += 1
        try:
            msg = validate_scene(sc)
        except Exception as err:  # noqa: BLE001 - counting exactly these
            count["tracebacks"] += 1
            print("TRACEBACK in validate_scene", what, type(err).__name__, err)
            continue
        if msg is not None:
            count["refused"] += 1
            count["refused_without_key"] += "scene key" not in msg and "scene body" not in msg
            continue
        count["accepted"] += 1
        if count["ran"] >= a.runs:
            continue
        count["ran"] += 1
        d = tempfile.mkdtemp(prefix="impact_fuzz_")
        sc["max_steps"] = a.max_steps
        if isinstance(sc.get("output"), dict):
            sc["output"].update({"dir": d, "progress": False, "png": False})
            sc["output"].pop("restart", None)
        try:
            run_impact_scene(sc, os.path.join(d, "r.json"), comm=MPI.COMM_SELF)
            with open(os.path.join(d, "r.json")) as fh:
                json.load(fh, parse_constant=lambda t: (_ for _ in ()).throw(ValueError(t)))
        except RuntimeError as err:
            count["nonfinite"] += 1
            print("NONFINITE (exit 3)", what, str(err)[:160])
        except Exception as err:  # noqa: BLE001
            count["tracebacks"] += 1
            print("TRACEBACK in run", what, type(err).__name__, err)
            traceback.print_exc(limit=-2)
    count["seconds"] = round(time.time() - t0, 1)
    print(json.dumps(count, indent=1))


if __name__ == "__main__":
    main()
