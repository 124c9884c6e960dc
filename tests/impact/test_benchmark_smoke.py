"""Smallest case of comparisons/impact/benchmark.py (the benchmark itself is not collected)."""

import importlib.util
from pathlib import Path

import numba
from mpi4py import MPI

ROOT = Path(__file__).resolve().parents[2]


def _load():
    path = ROOT / "comparisons" / "impact" / "benchmark.py"
    spec = importlib.util.spec_from_file_location("_cmp_impact_benchmark", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_benchmark_smallest_case(tmp_path):
    bench = _load()
    threads = numba.get_num_threads()
    try:
        out = bench.main(["--n2d", "2000", "--steps", "2", "--repeat", "1",
                          "--cases", "impact_2d", "impact_2d_generic",
                          "--json", str(tmp_path / f"bench{MPI.COMM_WORLD.rank}.json")])
    finally:
        numba.set_num_threads(threads)
    rec = out["impact_2d"]
    assert rec["particles"] > 1500 and rec["psps_1thread"] > 0
    assert out["specialised_over_generic_per_cpu_s"] > 0
