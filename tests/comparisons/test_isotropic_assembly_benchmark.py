"""Smallest case of comparisons/isotropic/assembly_benchmark.py."""

import json

from mpi4py import MPI


def test_assembly_benchmark_smallest_case(tmp_path, comparison):
    bench = comparison("isotropic/assembly_benchmark")
    out = tmp_path / f"r{MPI.COMM_WORLD.rank}"
    assert bench.main(["--sizes", "2500", "--repeat", "1", "--out", str(out)]) == 0
    if MPI.COMM_WORLD.rank == 0:
        data = json.loads((out / f"assembly_benchmark_np{MPI.COMM_WORLD.size}.json").read_text())
        rec = data["results"][0]
        assert rec["sph"]["n_global"] == 2500 and rec["fem"]["n_global"] == 2500
        assert rec["throughput_ratio"] > 0
        s = rec["sph"]
        assert s["t_search_and_rows"] + s["t_petsc_create"] <= s["t_total"] * 1.5 + 1e-3
        assert s["nnz"] == s["neighbour_pairs"] + 2500  # the fused search found every stored pair
