"""Smallest case of comparisons/pc/bench_solvers.py (the benchmark itself is not collected)."""

import importlib.util
from pathlib import Path

import pytest

from meshless_plugin.problems.benchmarks import create_islands_problem, impes_mobility_sequence

BENCH = Path(__file__).resolve().parents[2] / "comparisons" / "pc" / "bench_solvers.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_solvers", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_bench_single_and_sequence(bench):
    pr = create_islands_problem(32, 1e6, n_per_side=4)
    x_ref = bench.direct_solution(pr.A, pr.b)
    for name in ("hypre", "defl-physics+hypre", "defl-physics+gamg-sa-reuse", "msmbm-ilu"):
        r = bench._run_once(pr, name, bench.SOLVERS[name], 1e-8, 300)
        assert r["reason"] > 0 and r["its"] <= (15 if "hypre" in name else 150), (name, r)
        j = bench._run_judged(pr, name, bench.SOLVERS[name], 1e-8, 300, x_ref)
        # the judged run meets the same residual test, and the error 1e-6 (contrast 1e6)
        assert abs(j["its_rtol"] - r["its"]) <= 1 and 0 <= j["its_err"] <= r["its"] + 50, (name, r, j)
        assert j["err_at_rtol"] <= 1e-6, (name, j)
    x_ref.destroy()
    import numpy as np
    from mpi4py import MPI

    allx = np.concatenate(MPI.COMM_WORLD.allgather(pr.coordinates[:, 0]))
    mats = []
    for m in impes_mobility_sequence(allx[:, None], 3, length=10.0):
        q = create_islands_problem(32, 1e6, n_per_side=4, mobility=m)
        mats.append((q.A, q.b))
    for name in ("msmbm-ilu", "gamg-sa-reuse", "defl-physics+gamg-sa-reuse"):
        r = bench.run_sequence("islands", 32, 1e6, pr, mats, name, bench.SOLVERS[name], 1e-8, 300)
        assert r["fails"] == 0, (name, r)
    for A, b in mats:
        A.destroy()
        b.destroy()
    pr.destroy()
