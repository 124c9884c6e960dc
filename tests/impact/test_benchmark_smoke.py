"""Smallest case of comparisons/impact/benchmark.py (the benchmark itself is not collected)."""

import importlib.util
from pathlib import Path

import numba
import pytest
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


def _load_driver():
    path = ROOT / "comparisons" / "impact" / "compare_revisions.py"
    spec = importlib.util.spec_from_file_location("_cmp_compare_revisions", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.serial_only
def test_compare_revisions_smallest_case(tmp_path):
    """The before/after driver runs the benchmark from each tree in fresh processes, ABBA."""
    drv = _load_driver()
    out = drv.main([str(ROOT), str(ROOT), "--rounds", "2", "--json", str(tmp_path / "r.json"),
                    "--", "--cases", "impact_2d", "--n2d", "1000", "--steps", "2",
                    "--repeat", "1"])
    rec = out["ratios"]["impact_2d"]["cpu_1thread"]
    assert len(rec["per_round"]) == 2 and len(rec["before"]) == 2
    assert all(r > 0 for r in rec["per_round"])
    assert rec["median"] == pytest.approx(sorted(rec["per_round"])[0] / 2
                                          + sorted(rec["per_round"])[1] / 2)
    assert (tmp_path / "r.json").is_file()


@pytest.mark.serial_only
def test_compare_revisions_refuses_a_tree_without_the_package(tmp_path):
    drv = _load_driver()
    with pytest.raises(SystemExit, match="has no meshless_plugin"):
        drv.main([str(tmp_path), str(ROOT), "--", "--cases", "impact_2d"])
